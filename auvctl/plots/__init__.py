"""Figures from results (the kinds of the paper's Figures 3–6 and more), one module per kind.

- :mod:`auvctl.plots.style`: colours, labels and titles shared by every figure;
- :mod:`auvctl.plots.tracking`: figures of simulation runs (path, errors, inputs, estimates);
- :mod:`auvctl.plots.paper`: the paper's figures of one case, numbered as in the paper;
- :mod:`auvctl.plots.learning`: serial learning over trials;
- :mod:`auvctl.plots.certificate`: the ILC design and its convergence certificate;
- :mod:`auvctl.plots.montecarlo`: a Monte Carlo study;
- :mod:`auvctl.plots.loops`: the cascade of :mod:`auvctl.loops` (python-control Bode, step);
- :mod:`auvctl.plots.kinds`: the kinds of the results' ``.plot(kind)``, named as the files.

Every figure is reached from here too (``auvctl.plots.position_errors``).

Computing and plotting apart: every function takes finished :class:`~auvctl.SimResult`
objects (several controllers on one case), draws, and returns the
:class:`matplotlib.figure.Figure`. Nothing here simulates, and nothing calls ``plt.show()``.

Each function accepts ``fig=None`` and ``ax=None``. With neither, a new figure is made through
pyplot (so ``plt.show()`` works in an interactive session; close it with ``plt.close(fig)``).
With ``fig``, the axes are added to that figure. With ``ax`` (one Axes, or a sequence of the
right length for the multi-panel figures), the plot goes there and the returned figure is
``ax``'s. pyplot is imported lazily, so importing this package never chooses a backend; the
``auvctl`` command selects Agg before drawing. A bad argument raises
:class:`~auvctl.errors.FieldError` naming it.

Long series are decimated for drawing (at most ``max_points`` samples per line, every k-th
sample; 1000 s at 0.01 s gives every 10th), which keeps PNGs light. The metrics are computed
from the full series elsewhere (:mod:`auvctl.metrics`), never from the plotted points.
"""

from __future__ import annotations

from ..conventions import OMEGA_DIST, PATH_AXES
from ..metrics import AXES, T_START
from . import loops
from .certificate import (
    AXIS_STYLE,
    contraction,
    convergence_bound,
    loop_bode,
    loop_nyquist,
    model_vs_data,
    nyquist_disc,
    q_weight,
    singular_values,
    weighted_nyquist,
)
from .kinds import OLD_KINDS, PLOT_KINDS, TRIAL_KINDS, draw, figure_kind
from .learning import AXIS_LABELS, SIGNAL_LABELS, learned_signals, learning_curve
from .montecarlo import montecarlo_box
from .paper import PAPER_FIGURE_KINDS, paper_figure_numbers, paper_figures, paper_runs
from .style import (
    COLOURS,
    LEARNING_COLOURS,
    MAX_POINTS,
    REFERENCE_STYLE,
    case_title,
    result_tags,
    theta_labels,
)
from .tracking import (
    INPUT_LABELS,
    RESULT_KINDS,
    STARTUP_SPAN,
    STARTUP_ZOOM,
    TUBE_WINDOW,
    angle_errors,
    control_inputs,
    control_inputs_compare,
    input_differences,
    parameter_estimates,
    plot_result,
    position_errors,
    standard_figures,
    trajectory_3d,
)

__all__ = [
    "loops",
    # style
    "MAX_POINTS", "COLOURS", "LEARNING_COLOURS", "REFERENCE_STYLE", "theta_labels",
    "case_title", "result_tags",
    # tracking
    "TUBE_WINDOW", "STARTUP_SPAN", "STARTUP_ZOOM", "INPUT_LABELS", "RESULT_KINDS",
    "trajectory_3d", "position_errors", "angle_errors", "control_inputs",
    "control_inputs_compare", "input_differences", "parameter_estimates",
    "standard_figures", "plot_result",
    # the paper's figures
    "PAPER_FIGURE_KINDS", "paper_figure_numbers", "paper_runs", "paper_figures",
    # learning
    "AXIS_LABELS", "SIGNAL_LABELS", "learning_curve", "learned_signals",
    # certificate
    "AXIS_STYLE", "convergence_bound", "nyquist_disc", "model_vs_data", "contraction",
    "q_weight", "weighted_nyquist", "singular_values", "loop_nyquist",
    "loop_bode",
    # the results' .plot(kind)
    "PLOT_KINDS", "OLD_KINDS", "TRIAL_KINDS", "draw", "figure_kind",
    # Monte Carlo
    "montecarlo_box",
    # conventions the figures label with (defined in auvctl.conventions and auvctl.metrics)
    "PATH_AXES", "OMEGA_DIST", "AXES", "T_START",
]
