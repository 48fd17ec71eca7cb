"""Dynamics laws sharing one interface (:class:`~auvctl.controllers.base.DynamicsLaw`)."""

from ..errors import FieldError
from .base import DynamicsLaw, LawContext
from .diarc import DIARC, DIARCGains
from .ismc import ISMC, ISMCGains
from .tunable import Tunable

REGISTRY = {"ismc": ISMC, "diarc": DIARC}


def make(spec) -> DynamicsLaw:
    """A controller from its lower-case name (``"ismc"``, ``"diarc"``) or an instance."""
    if isinstance(spec, DynamicsLaw):
        return spec
    if isinstance(spec, str) and spec.lower() in REGISTRY:
        return REGISTRY[spec.lower()]()
    raise FieldError("controller", spec, f"allowed: {', '.join(sorted(REGISTRY))} (any case) or "
                     "a DynamicsLaw instance", "controllers.make")


__all__ = ["Tunable", "DynamicsLaw", "LawContext", "DIARC", "DIARCGains", "ISMC", "ISMCGains",
           "make", "REGISTRY"]
