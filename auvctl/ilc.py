"""Deprecated (0.3.0): the serial learning law moved to :mod:`auvctl.learning`; this alias is
removed in 0.5.0 (``auvctl._deprecations``)."""

from . import _deprecations
from .learning import (  # noqa: F401 - re-exported names of 0.2
    ILCResult,
    LearningError,
    SensorNoise,
    SerialILC,
    ilc_input,
    learn,
    phase_jitter,
    random_phases,
    serial_update,
    taper,
)

_deprecations.warn("ilc", stacklevel=2)

__all__ = ["SerialILC", "SensorNoise", "ILCResult", "LearningError", "serial_update", "ilc_input",
           "taper", "learn", "phase_jitter", "random_phases"]
