"""The paper's figures of one case, numbered as in the paper (Figures 3–18), and the runs
they show."""

from __future__ import annotations

from typing import Sequence

from ..columns import Column
from ..errors import FieldError
from ..paper import CASES, paper_tables
from ._figure import _as_list
from .learning import learning_curve
from .tracking import angle_errors, control_inputs, position_errors, trajectory_3d

PAPER_FIGURE_KINDS = ("trajectory_3d", "position_errors", "angle_errors", "control_inputs")


def paper_figure_numbers(case: str) -> dict:
    """{kind: the paper's figure number} of a paper case: Figures 3–6 for combined-d1,
    7–10 combined-d2, 11–14 helical-d1, 15–18 helical-d2 (Section 4)."""
    names = list(CASES)
    if case not in names:
        raise FieldError("case", case, f"not a paper case; allowed: {', '.join(names)}",
                         "plots.paper_figure_numbers")
    first = 3 + 4 * names.index(case)
    return {kind: first + k for k, kind in enumerate(PAPER_FIGURE_KINDS)}


def paper_runs(results: Sequence, case: str | None) -> tuple:
    """The runs the paper's figures of ``case`` show, and the pair of its control-input
    figure: every plain law and the LARC columns of the case's table (Tables 1–3: LARC after
    one learning trial; Table 4: LARC-1 and LARC-2), LARC-0 (the base law alone) left out.
    Control inputs: (a) LARC, (b) DIARC; Table 4 (Figure 18): (a) LARC-1, (b) LARC-2."""
    results = _as_list(results, "plots.paper_runs")
    table = paper_tables().get(CASES[case][2], {}) if case in CASES else {}
    larc_its = [k for k in (1, 2) if f"LARC-{k}" in table] or [1]
    cols = [Column.of(r) for r in results]
    shown = [r for r, c in zip(results, cols, strict=True)
             if not c.learns or c.iteration in larc_its]
    larc = [r for r in shown if Column.of(r).learns]
    diarc = [r for r in shown if Column.of(r).key == "diarc"]
    pair = larc[:2] if len(larc) >= 2 else (larc + diarc)[:2]
    return shown, (pair or shown[:1])


def paper_figures(results: Sequence, scenario, reference=None, case: str | None = None,
                  learning=None, others: dict | None = None, paper: dict | None = None,
                  lazy: bool = False) -> dict:
    """The paper's figures of one case as {file stem: Figure}: ``figNN_trajectory_3d``,
    ``figNN_position_errors``, ``figNN_angle_errors``, ``figNN_control_inputs`` (NN the
    paper's number, :func:`paper_figure_numbers`; stems without it for a case that is not
    the paper's), and ``learning_curve`` when ``learning`` is given.

    Parameters
    ----------
    results : sequence of SimResult (or results read back from a file)
    scenario : Scenario or dict
        The case (its ``to_dict()`` record works: names and input limits are taken from it).
    reference : (n, 3) array, optional
        The reference at the longest result's sample times; default from
        ``scenario.trajectory``.
    case : str, optional
        The paper case name; default ``scenario``'s name.
    learning : ILCResult or sequence of trial results, optional
    others, paper : dict, optional
        Drawn on the learning curve (:func:`learning_curve` ``reference`` and ``paper``).
    lazy : bool
        Return {stem: zero-argument callable that draws the figure} instead, so that a
        writer can draw, save and close one figure at a time.
    """
    name = case or (scenario.get("name") if isinstance(scenario, dict) else scenario.name)
    numbers = paper_figure_numbers(name) if name in CASES else {}
    stem = {k: (f"fig{numbers[k]:02d}_{k}" if numbers else k) for k in PAPER_FIGURE_KINDS}
    shown, _ = paper_runs(results, name)
    limits = scenario.get("limits") if isinstance(scenario, dict) else scenario.limits
    ref = reference if reference is not None else scenario.trajectory
    figs = {stem["trajectory_3d"]: lambda: trajectory_3d(shown, ref),
            stem["position_errors"]: lambda: position_errors(shown),
            stem["angle_errors"]: lambda: angle_errors(shown),
            stem["control_inputs"]: lambda: control_inputs(shown, limits)}
    if learning is not None:
        figs["learning_curve"] = lambda: learning_curve(learning, reference=others,
                                                        paper=paper)
    return figs if lazy else {k: draw() for k, draw in figs.items()}


