"""Learning over repeated trials: one law interface, one registry, one trial driver.

* :mod:`~auvctl.learning.base` — :class:`Trial` (what the vehicle measured),
  :class:`LearningLaw` (a validated configuration that starts a learner whose
  ``update(trial)`` gives the next shift), the registry of laws.
* :mod:`~auvctl.learning.driver` — :func:`learn`, the one trial driver, and
  :class:`ILCResult`.
* :mod:`~auvctl.learning.filters` — the Q filter, the start-up taper, the held input
  [U, U̇, Ü], FFT filters.
* The laws: :mod:`~auvctl.learning.serial` (the paper's, Eq. 4), :mod:`~.model`
  (model-based with virtual trials), :mod:`~.robust` (what repeats), :mod:`~.gradient`
  (adjoint of the belief trial map); :mod:`~.surrogate` (the belief model they use) and
  :mod:`~.design` (the model-based filter chosen by the certificate).

The modules above :mod:`auvctl.frequency` in the layers (surrogate, model, robust, gradient,
design) are imported when one of their names is first asked for, so that importing the
driver — as :mod:`auvctl.frequency` does — never runs them: no import circle through this
package's ``__init__``.
"""

import importlib as _importlib

from .base import (
    ENTRY_POINT_GROUP,
    LAWS,
    LearningContext,
    LearningLaw,
    Trial,
    describe,
    law_class,
    law_names,
    law_record,
    make_law,
)
from .driver import (
    DEFAULT_KEEP_TRIALS,
    ILCResult,
    LearningError,
    SensorNoise,
    belief_scenario,
    learn,
    metrics_only,
    phase_jitter,
    random_phases,
)
from .filters import QFilter, ilc_input, taper
from .serial import SerialILC, serial_update

# name -> submodule, imported on first use (the laws that use the belief model)
_LAZY = {"Surrogate": "surrogate", "estimate_disturbance": "surrogate", "ModelILC": "model",
         "RobustILC": "robust", "GradientILC": "gradient", "Design": "design",
         "design": "design"}


def __getattr__(name):
    if name in _LAZY:
        value = getattr(_importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["Trial", "LearningContext", "LearningLaw", "LAWS", "ENTRY_POINT_GROUP", "law_names",
           "law_class", "law_record", "make_law", "describe", "QFilter", "ilc_input", "taper",
           "SerialILC", "serial_update", "ModelILC", "RobustILC", "GradientILC", "ILCResult",
           "LearningError", "SensorNoise", "belief_scenario", "learn", "phase_jitter",
           "random_phases", "DEFAULT_KEEP_TRIALS", "metrics_only", "Surrogate",
           "estimate_disturbance", "Design", "design"]
