"""Deprecated (0.3.0): the learning laws beyond the paper moved to :mod:`auvctl.learning`; this
alias is removed in 0.5.0 (``auvctl._deprecations``)."""

from . import _deprecations
from .learning import (  # noqa: F401 - re-exported names of 0.2
    LAWS,
    Design,
    GradientILC,
    ModelILC,
    RobustILC,
    Surrogate,
    belief_scenario,
    design,
    estimate_disturbance,
    learn,
)
from .learning.filters import apply_filter, inverse_filter  # noqa: F401
from .learning.surrogate import belief_linearization  # noqa: F401

_deprecations.warn("ilc_methods", stacklevel=2)

METHODS = dict.fromkeys(LAWS)      # the registered names (0.2's METHODS keys)


def learn_method(scenario, iterations: int = 1, method: str = "model", base="diarc",
                 config=None, **kw):
    """0.2's entry: :func:`auvctl.learning.learn` with ``method`` or ``config``."""
    return learn(scenario, iterations, base=base,
                 method=config if config is not None else method, **kw)


__all__ = ["METHODS", "ModelILC", "RobustILC", "GradientILC", "Surrogate", "Design",
           "learn_method", "design", "belief_scenario", "belief_linearization",
           "inverse_filter", "apply_filter", "estimate_disturbance"]
