"""auvctl — 3-D trajectory tracking of underactuated AUVs (Guo et al., JMSE 2025, 13, 1151)."""

from .compiled import CompileError
from .controllers import DIARC, ISMC, DIARCGains, ISMCGains
from .guidance import KinematicsGains
from .params import AUVParams, make_belief
from .reference import Trajectory
from .scenarios import Limits, Scenario
from .simulator import SimResult, SimulationError, simulate

__version__ = "0.1.0"
__all__ = ["AUVParams", "make_belief", "Trajectory", "Scenario", "Limits", "KinematicsGains",
           "simulate", "SimResult", "SimulationError", "DIARC", "DIARCGains", "ISMC",
           "ISMCGains", "CompileError", "__version__"]
