"""Figures of serial learning over trials: the learning curve and the learned signals."""

from __future__ import annotations

import numpy as np

from ..metrics import AXES
from ._figure import _as_list, _axes
from .style import LEARNING_COLOURS, MAX_POINTS, _vehicle_suffix

AXIS_LABELS = {"x": r"$x_e$ [m]", "y": r"$y_e$ [m]", "z": r"$z_e$ [m]",
               "theta": r"$\theta_e$ [deg]", "psi": r"$\psi_e$ [deg]"}
# The learned shift η_ILC = (s, h, e) in the path frame {F} (Eq. 5): s along-track, h
# cross-track, e vertical (auvctl.learning.serial), named as the python-control inputs.
SIGNAL_LABELS = ("$U_{along}$: $s$ [m]\n(along-track)", "$U_{cross}$: $h$ [m]\n(cross-track)",
                 "$U_{vertical}$: $e$ [m]\n(vertical)")


def _learning_title(result, base=None) -> str:
    sc = getattr(result, "scenario", None)
    if isinstance(sc, dict):
        name = sc.get("name", "scenario") + _vehicle_suffix(sc)
    else:
        name = getattr(sc, "label", "scenario")
    base = str(base or getattr(result, "base", "diarc")).upper()
    method = (getattr(result, "info", None) or {}).get("method", "serial")
    return f"{method} learning on {base}, {name}"


def _learning_rows(ilc_result, owner: str = "") -> list:
    """[{"iteration", "total_mae", "mae_<axis>", …}] from an ILCResult or a sequence of trial
    results (SimResults or results read back from a file) that carry ``metrics``."""
    if hasattr(ilc_result, "metrics_table"):
        return ilc_result.metrics_table()
    rows = []
    for r in _as_list(ilc_result, owner, "ilc_result"):
        m = r.metrics
        row = {"iteration": int(r.iteration),
               "total_mae": m.total_mae if m else float("nan"),
               "total_mse": m.total_mse if m else float("nan")}
        for a in AXES:
            row[f"mae_{a}"] = m.mae[a] if m else float("nan")
            row[f"mse_{a}"] = m.mse[a] if m else float("nan")
        rows.append(row)
    return rows


def learning_curve(ilc_result, ax=None, fig=None, base=None, reference: dict | None = None,
                   paper: dict | None = None):
    """Total MAE and each axis's MAE (t ≥ 100 s) against iteration, log y scale.

    Parameters
    ----------
    ilc_result : ILCResult or sequence of trial results
        Trials 0..k of one learning run (trial 0: the base law alone); results read back
        from a saved folder work too.
    ax : Axes, optional
    fig : Figure, optional
    base : str, optional
        Name of the base law for the title (default ``ilc_result.base``, else DIARC).
    reference : dict, optional
        {label: total MAE} drawn as horizontal lines (e.g. the other controllers of the case).
    paper : dict, optional
        {iteration: the paper's total MAE} drawn as crosses.

    Returns
    -------
    matplotlib.figure.Figure
    """
    owner = "plots.learning_curve"
    fig, (a,) = _axes(ax, fig, 1, (6.4, 4.2), owner)
    rows = _learning_rows(ilc_result, owner)
    it = [r["iteration"] for r in rows]
    a.plot(it, [r["total_mae"] for r in rows], "k-o", lw=2, label="total")
    for name in AXES:
        a.plot(it, [r[f"mae_{name}"] for r in rows], "-o", ms=3, lw=1,
               label=AXIS_LABELS[name])
    styles = iter(((0, (4, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)), (0, (2, 3))))
    for label, value in (reference or {}).items():
        if value is not None and np.isfinite(value):
            a.axhline(value, color="0.35", lw=1, ls=next(styles, "--"),
                      label=f"{label} (total)")
    marks = {int(k): v for k, v in (paper or {}).items() if v is not None}
    if marks:
        a.plot(list(marks), list(marks.values()), "x", color="black", ms=9, mew=2,
               label="paper, total")
    a.set_yscale("log")
    a.set_xlabel("iteration (trial 0: the base law alone)")
    a.set_ylabel("MAE [m or deg]; total [m + deg]")
    a.set_xticks(it)
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize="x-small", ncol=2, loc="best")
    first = ilc_result.trials[0] if hasattr(ilc_result, "trials") else _as_list(ilc_result)[0]
    a.set_title(_learning_title(first if not hasattr(ilc_result, "base") else ilc_result,
                                base), fontsize="medium")
    return fig


def _shift(ff):
    """The (n, 3) array of a feedforward (an array, or an object holding it as ``U``)."""
    return getattr(ff, "U", ff)


def learned_signals(ilc_result, ax=None, fig=None, trials=None, max_points: int = MAX_POINTS):
    """The learned shift η_ILC = (s, h, e) in the path frame (s along-track, h cross-track,
    e vertical; Eq. 5) over time, one line per trial (the shift it held), the shift learned
    for the next trial dashed and the law's start-up taper window shaded.

    Parameters
    ----------
    ilc_result : ILCResult
    ax : sequence of 3 Axes, optional
    fig : Figure, optional
    trials : sequence of int, optional
        Indices into ``ilc_result.inputs`` to draw (default all; trial 0 without ``init`` is
        zero). The learned signal for the next trial (``feedforward``) is drawn dashed.
    max_points : int
        Decimation for drawing (every k-th sample).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = _axes(ax, fig, 3, (7.5, 6.4), "plots.learned_signals", sharex=True)
    t = np.asarray(ilc_result.trials[0].t)
    step = max(1, int(np.ceil(len(t) / max_points)))
    idx = range(len(ilc_result.inputs)) if trials is None else trials
    for i in idx:
        u = np.asarray(ilc_result.inputs[i])
        it = ilc_result.trials[i].iteration
        colour = LEARNING_COLOURS[min(it, len(LEARNING_COLOURS) - 1)]
        for k, a in enumerate(axes):
            a.plot(t[::step], u[::step, k], lw=1, color=colour, label=f"held in trial {it}")
    nxt = ilc_result.trials[-1].iteration + 1
    ff = np.asarray(_shift(ilc_result.feedforward))
    window = getattr(ilc_result.config, "window", None)
    for k, a in enumerate(axes):
        a.plot(t[::step], ff[::step, k], "k--", lw=0.8,
               label=f"learned for trial {nxt} (feedforward)")
        a.set_ylabel(SIGNAL_LABELS[k])
        a.grid(True, alpha=0.3)
        if window is not None and window[1] > 0:
            a.axvspan(float(window[0]), float(window[1]), color="0.85", alpha=0.5, lw=0,
                      label=f"taper {window[0]:g}–{window[1]:g} s: the shift rises from 0"
                      if k == 0 else None)
    axes[0].legend(fontsize="x-small", ncol=3, loc="lower left", bbox_to_anchor=(0.0, 1.01),
                   borderaxespad=0.0, frameon=False)
    fig.suptitle(_learning_title(ilc_result) + r": learned shift $\eta_{ILC}$ in the path "
                 "frame", fontsize="medium")
    axes[-1].set_xlabel("t [s]")
    return fig


