"""The figure kinds of the results' ``.plot(kind)`` methods, named as the files the commands
write (``res.plot("learned_signals")`` draws ``learned_signals.png``), and the one dispatch
behind :meth:`auvctl.SimResult.plot`, :meth:`auvctl.learning.ILCResult.plot`,
:meth:`auvctl.montecarlo.MonteCarloResult.plot` and :meth:`auvctl.frequency.Certificate.plot`.

The kinds of 0.3 that differ from the file stems ("signals", "box", "bound", "nyquist") still
work, with a DeprecationWarning (:data:`auvctl._deprecations.NAMES`), until 0.5.0.
"""

from __future__ import annotations

from .. import _deprecations
from ..errors import FieldError
from .certificate import (
    convergence_bound,
    loop_bode,
    loop_nyquist,
    nyquist_disc,
    singular_values,
)
from .learning import learned_signals, learning_curve
from .montecarlo import montecarlo_box
from .tracking import RESULT_KINDS, plot_result

#: The trial figures of a learning run: every trial drawn together (LARC-0 … LARC-k).
TRIAL_KINDS = ("trajectory_3d", "position_errors", "angle_errors", "control_inputs")

#: result type → the kinds its ``.plot()`` accepts (each the stem of the file a command
#: writes for it: ``control_inputs.png``, ``learning_curve.png``, ``montecarlo_box.png``,
#: ``ilc_certificate_bound.png`` …; ``parameter_estimates_<controller>.png`` for the last).
PLOT_KINDS: dict[str, tuple[str, ...]] = {
    "SimResult": RESULT_KINDS,
    "ILCResult": ("learning_curve", "learned_signals", *TRIAL_KINDS),
    "MonteCarloResult": ("montecarlo_box",),
    "Certificate": ("ilc_certificate_bound", "ilc_certificate_nyquist",
                    "ilc_certificate_sigma", "ilc_certificate_loops", "ilc_certificate_bode"),
}

#: (result type, the kind of 0.3) → the kind named like the file (deprecated until 0.5.0).
OLD_KINDS: dict[tuple[str, str], str] = {
    ("ILCResult", "signals"): "learned_signals",
    ("MonteCarloResult", "box"): "montecarlo_box",
    ("Certificate", "bound"): "ilc_certificate_bound",
    ("Certificate", "nyquist"): "ilc_certificate_nyquist",
}


def old_kind_name(owner: str, old: str) -> str:
    """The key of :data:`auvctl._deprecations.NAMES` for a deprecated kind."""
    return f'{owner}.plot("{old}")'


def figure_kind(owner: str, kind) -> str:
    """``kind`` checked for the result type ``owner`` (a key of :data:`PLOT_KINDS`): itself,
    or the file-stem kind of a deprecated one (warning once per call), else a FieldError
    listing the allowed kinds."""
    allowed = PLOT_KINDS[owner]
    if isinstance(kind, str) and kind in allowed:
        return kind
    if isinstance(kind, str) and (owner, kind) in OLD_KINDS:
        _deprecations.warn_name(old_kind_name(owner, kind), stacklevel=4)
        return OLD_KINDS[(owner, kind)]
    raise FieldError("kind", kind, f"unknown figure; allowed: {', '.join(allowed)} (the "
                     "figure files' names)", f"{owner}.plot")


def draw(owner: str, obj, kind, **kw):
    """Draw ``obj`` (of result type ``owner``) as ``kind``; keywords go to the figure's
    function. Returns the figure."""
    kind = figure_kind(owner, kind)
    if owner == "SimResult":
        return plot_result(obj, kind, **kw)
    if owner == "ILCResult":
        if kind == "learning_curve":
            return learning_curve(obj, **kw)
        if kind == "learned_signals":
            return learned_signals(obj, **kw)
        return _trial_figure(obj, kind, **kw)
    if owner == "MonteCarloResult":
        return montecarlo_box(obj, **kw)
    if kind == "ilc_certificate_bound":
        return convergence_bound(obj, **kw)
    if kind == "ilc_certificate_sigma":
        return singular_values(obj, **kw)
    if kind == "ilc_certificate_loops":
        return loop_nyquist(obj, **kw)
    if kind == "ilc_certificate_bode":
        return loop_bode(obj, **kw)
    return nyquist_disc(obj, **kw)


def _trial_figure(ilc_result, kind: str, **kw):
    from . import tracking
    trials = list(ilc_result.trials)
    if kind == "trajectory_3d":
        return tracking.trajectory_3d(trials, ilc_result.scenario.trajectory, **kw)
    return getattr(tracking, kind)(trials, **kw)
