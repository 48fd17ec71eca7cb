"""auvctl — 3-D trajectory tracking of underactuated AUVs (Guo et al., JMSE 2025, 13, 1151).

After ``import auvctl`` every module of the package is reachable as an attribute
(``auvctl.files``, ``auvctl.report``, ``auvctl.reproduce`` …): those not imported yet are
imported on first use (pyplot is imported only when a figure is drawn). The deprecated
aliases (``auvctl.results``, ``auvctl.ilc``, ``auvctl.ilc_methods``, ``auvctl.io``) warn and
give the module that replaced them (:mod:`auvctl._deprecations`).
"""

from . import _deprecations, disturbance, learning, loops, plots, protocols, reference
from ._version import __version__
from .caches import clear_caches
from .columns import Column
from .compiled import CompileError
from .controllers import DIARC, ISMC, DIARCGains, ISMCGains
from .errors import FieldError
from .frequency import Certificate, certify
from .guidance import KinematicsGains
from .learning import (
    GradientILC,
    ILCResult,
    LearningError,
    LearningLaw,
    ModelILC,
    RobustILC,
    SensorNoise,
    SerialILC,
    Trial,
    learn,
)
from .montecarlo import MonteCarloResult, run_montecarlo
from .params import AUVParams, make_belief
from .reference import Trajectory
from .scenarios import Limits, Scenario
from .simulator import SimResult, SimulationError, simulate
from .spec import RunSpec
from .vehicle import ModelError, Parameter, Vehicle, load_vehicle

__all__ = ["AUVParams", "make_belief", "Trajectory", "Scenario", "Limits", "KinematicsGains",
           "simulate", "SimResult", "SimulationError", "DIARC", "DIARCGains", "ISMC",
           "ISMCGains", "CompileError", "FieldError", "RunSpec", "learn", "LearningLaw",
           "Trial", "SerialILC", "ModelILC", "RobustILC", "GradientILC", "ILCResult",
           "LearningError", "SensorNoise", "run_montecarlo", "MonteCarloResult", "certify",
           "Certificate", "Column", "clear_caches", "Vehicle", "Parameter", "ModelError",
           "load_vehicle", "reference", "disturbance", "learning", "loops", "plots", "protocols",
           "__version__"]

# Renamed modules reached through __getattr__ (no file of their own): old name -> new. The
# removal versions, and the aliases that are files (auvctl/results.py), are in _deprecations.
_RENAMED = {old: _deprecations.RENAMED[old][0] for old in ("io",)}


def _submodules() -> frozenset:
    """The package's own modules and subpackages (auvctl/*.py, auvctl/*/), public ones."""
    import pkgutil
    return frozenset(m.name for m in pkgutil.iter_modules(__path__)
                     if not m.name.startswith("_"))


def __getattr__(name):
    import importlib
    if name in _RENAMED:
        _deprecations.warn(name, stacklevel=2)
        return importlib.import_module(f".{_RENAMED[name]}", __name__)
    if name in _deprecations.RENAMED:    # an alias file (auvctl/results.py): its warning,
        import warnings  # pointed at the caller's line
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            module = importlib.import_module(f".{name}", __name__)
        _deprecations.warn(name, stacklevel=2)
        return module
    if name in _submodules():             # a module not imported yet
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'auvctl' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | _submodules())
