"""Tracking figures of simulation runs (the kinds of the paper's Figures 3–6): the path in
3-D with the error tube, position and angle errors, control inputs, parameter estimates, and
the standard set ``auvctl simulate --out`` writes."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.ndimage import maximum_filter1d

from ..columns import Column
from ..conventions import OMEGA_DIST
from ..errors import FieldError
from ..metrics import T_START, errors_in_units
from ..params import AUVParams, Belief, lumped, vehicle_from_record
from ._figure import _as_list, _axes, _new_figure, _step
from .style import (
    MAX_POINTS,
    REFERENCE_STYLE,
    _colour,
    _label,
    case_title,
    result_tags,
    theta_labels,
)

TUBE_WINDOW = 21.0        # s: ≈ 2π/ω0 = 20.9 s, one period of the disturbance line ω0 = 0.3 rad/s
STARTUP_SPAN = 1.5        # the start-up panels show 0 ≤ t ≤ 1.5·t_min (150 s)


def _min_z_span(ax, ref: np.ndarray, states: list, fraction: float = 0.25) -> None:
    """Keep the depth axis at least ``fraction`` of the horizontal extent, so a constant-depth
    path (Eq. 33) is not drawn as centimetre ripples blown up to the full axis."""
    pts = np.vstack([ref] + [s[:, :3] for s in states])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = max(hi[0] - lo[0], hi[1] - lo[1])
    if hi[2] - lo[2] < fraction * span:
        mid, half = 0.5 * (lo[2] + hi[2]), 0.5 * fraction * span
        ax.set_zlim(mid - half, mid + half)


def _break_wraps(e: np.ndarray) -> np.ndarray:
    """Angle columns (3, 4) with NaN where the wrapped angle jumps by more than 180°, so the
    plot shows a break instead of a vertical line across the axes."""
    e = np.array(e, dtype=float, copy=True)
    for j in (3, 4):
        jump = np.abs(np.diff(e[:, j])) > 180.0
        e[1:, j][jump] = np.nan
    return e


def _window(t: np.ndarray, t_min: float) -> np.ndarray:
    """Samples with t ≥ t_min, or all of them when the run ends before t_min."""
    mask = t >= t_min - 1e-9
    return mask if mask.any() else np.ones_like(t, dtype=bool)


def _window_note(results, t_min: float) -> str:
    if all(r.t[-1] >= t_min - 1e-9 for r in results):
        return f"t ≥ {t_min:g} s"
    return f"whole run (it ends before t = {t_min:g} s)"


def _reference_points(trajectory, t: np.ndarray, owner: str = "") -> np.ndarray:
    """The reference η_1d at times ``t``: from a Trajectory (or Scenario), or an (n, 3)
    array already sampled at those times (as read back from a saved dataset)."""
    if _is_array(trajectory):
        return np.asarray(trajectory, dtype=float)
    trajectory = getattr(trajectory, "trajectory", trajectory)
    if not hasattr(trajectory, "position"):
        raise FieldError("trajectory", trajectory, f"must be a Trajectory, a Scenario or an "
                         f"(n, 3) array of reference positions, got {type(trajectory).__name__}",
                         owner)
    return np.asarray(trajectory.position(t))


def _is_array(x) -> bool:
    return isinstance(x, np.ndarray) or (isinstance(x, (list, tuple)) and np.ndim(x) == 2)


def trajectory_3d(results, trajectory, ax=None, fig=None, max_points: int = MAX_POINTS,
                  tube: bool = True, t_min: float = T_START):
    """Reference path against each controller's path in 3-D (cf. the paper's Figure 3).

    At the scale of the path (100 m) the controllers' paths overlap (their errors are cm), so
    without ``ax`` the figure adds two panels that tell them apart: the *error tube*, the
    cross-section of the path-frame error (y_e cross-track against z_e vertical, Eq. 5) for
    t ≥ ``t_min``, and the distance from the reference |η_1e| against time on a log scale,
    with the line t = ``t_min`` where the metrics start.

    Parameters
    ----------
    results : SimResult or sequence of SimResult
        Runs on the same case.
    trajectory : auvctl.reference.Trajectory, Scenario or (n, 3) array
        The original reference η_1d(t) (a Scenario's ``trajectory`` is used); an array holds
        the reference at the longest result's sample times.
    ax : 3-D Axes, optional
        Draw only the 3-D view there.
    fig : Figure, optional
    tube : bool
        Add the error-tube and distance panels (ignored with ``ax``).
    t_min : float
        Start of the metrics window, s (the tube shows t ≥ t_min).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The 3-D Axes first (one line for the reference, one per result; z, positive down
        in NED, inverted so that depth increases downwards), then the tube and distance
        Axes.
    """
    owner = "plots.trajectory_3d"
    results = _as_list(results, owner)
    longest = max(results, key=lambda r: r.t[-1])
    extra = []
    if ax is None:
        fig = _new_figure(fig, (12.0, 6.2) if tube else (7.5, 6.0))
        if tube:
            grid = fig.add_gridspec(2, 2, width_ratios=(1.55, 1.0))
            ax = fig.add_subplot(grid[:, 0], projection="3d")
            extra = [fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])]
        else:
            ax = fig.add_subplot(projection="3d")
    elif not hasattr(ax, "zaxis"):
        raise FieldError("ax", ax, "needs a 3-D Axes (projection='3d')", owner)
    fig = ax.figure
    k = _step(len(longest.t), max_points, owner)
    if _is_array(trajectory):
        ref_all = _reference_points(trajectory, longest.t, owner)
        if ref_all.shape != (len(longest.t), 3):
            raise FieldError("trajectory", ref_all.shape, f"a reference array must have shape "
                             f"({len(longest.t)}, 3) (one row per sample of the longest "
                             "result)", owner)
        ref = np.vstack([ref_all[::k], ref_all[-1:]])
    else:
        ref = _reference_points(trajectory, np.append(longest.t[::k], longest.t[-1]), owner)
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label="reference", **REFERENCE_STYLE)
    for i, r in enumerate(results):
        k = _step(len(r.t), max_points)
        s = r.state[::k]
        ax.plot(s[:, 0], s[:, 1], s[:, 2], color=_colour(r, i), linewidth=1.0, label=_label(r))
    ax.scatter([ref[0, 0]], [ref[0, 1]], [ref[0, 2]], color="black", marker="o", s=18,
               label="reference start")
    _min_z_span(ax, ref, [r.state for r in results])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (down)")
    if not ax.zaxis_inverted():
        ax.invert_zaxis()
    ax.legend(loc="upper left", fontsize="small")
    title = f"Trajectory tracking — {case_title(results[0].scenario)}"
    if extra:
        _error_tube(results, extra[0], extra[1], t_min, max_points)
        fig.suptitle(title, fontsize="medium")
    else:
        ax.set_title(title, fontsize="medium")
    return fig


def _error_tube(results, ax_tube, ax_dist, t_min: float, max_points: int) -> None:
    """The cross-section of the path-frame error (y_e, z_e) after ``t_min`` and |η_1e| over
    time (log scale), one colour per result."""
    for i, r in enumerate(results):
        col = _colour(r, i)
        mask = _window(r.t, t_min)
        k = _step(int(mask.sum()), max_points)
        e = r.errors[mask][::k]
        ax_tube.plot(100 * e[:, 1], 100 * e[:, 2], color=col, linewidth=0.5, alpha=0.75,
                     label=_label(r))
        dist = np.linalg.norm(r.errors[:, 0:3], axis=1)
        if len(r.t) > 1:        # the tube's radius: max |η_1e| over a sliding window
            w = max(1, int(round(TUBE_WINDOW / (r.t[1] - r.t[0]))))
            dist = maximum_filter1d(dist, size=w, mode="nearest")
        k = _step(len(r.t), max_points)
        ax_dist.semilogy(r.t[::k], np.maximum(dist[::k], 1e-6), color=col, linewidth=1.2)
    ax_tube.plot([0], [0], "k+", markersize=10)
    ax_tube.set_aspect("equal", adjustable="datalim")
    ax_tube.invert_yaxis()                                # z_e positive down
    ax_tube.set_xlabel(r"cross-track $y_e$ [cm]")
    ax_tube.set_ylabel(r"vertical $z_e$ [cm] (down)")
    ax_tube.set_title(f"error tube: path-frame cross-section, {_window_note(results, t_min)}",
                      fontsize="small")
    ax_tube.grid(True, alpha=0.3)
    ax_tube.legend(loc="upper right", fontsize="x-small")
    ax_dist.axvline(t_min, color="0.3", linestyle=":", linewidth=1.0)
    ax_dist.text(t_min, 0.97, f"metrics start: t = {t_min:g} s ", fontsize="x-small",
                 color="0.3", va="top", ha="right", transform=ax_dist.get_xaxis_transform())
    ax_dist.set_xlabel("t [s]")
    ax_dist.set_ylabel(rf"max $|\eta_{{1e}}|$ over {TUBE_WINDOW:g} s [m]")
    ax_dist.set_title(f"tube radius: max distance over a sliding {TUBE_WINDOW:g}-s window\n"
                      f"(≈ 2π/ω0, one period of the ω0 = {OMEGA_DIST:g} rad/s disturbance)",
                      fontsize="small")
    ax_dist.grid(True, which="both", alpha=0.3)


def _error_panels(results, ax, fig, t_min, max_points, columns, labels, figsize, title,
                  to_units, startup: bool = True, owner: str = ""):
    """Stacked panels, one per error column, one line per result, for t ≥ ``t_min``; with
    ``startup`` (and no ``ax``) a narrow left column shows 0 ≤ t ≤ 1.5·t_min on its own
    scale, the part before ``t_min`` shaded and the line t = ``t_min`` marked."""
    results = _as_list(results, owner)
    if ax is not None or not startup:
        fig, axes = _axes(ax, fig, len(columns), figsize, owner, sharex=True)
        left = []
    else:
        # the metrics-window panels are created first, so fig.axes[:n] are them (as
        # without the start-up column) and fig.axes[n:] the start-up panels
        fig = _new_figure(fig, (figsize[0] + 3.5, figsize[1]))
        n = len(columns)
        grid = fig.add_gridspec(n, 2, width_ratios=(1.0, 2.6))
        axes, left = [], []
        for i in range(n):
            axes.append(fig.add_subplot(grid[i, 1], sharex=axes[0] if axes else None))
        for i in range(n):
            left.append(fig.add_subplot(grid[i, 0], sharex=left[0] if left else None))
        for a in axes[:-1] + left[:-1]:
            a.tick_params(labelbottom=False)
    for i, r in enumerate(results):
        mask = _window(r.t, t_min)
        k = _step(int(mask.sum()), max_points, owner)
        e = to_units(r.errors[mask][::k])
        for a, j in zip(axes, columns, strict=True):
            a.plot(r.t[mask][::k], e[:, j], color=_colour(r, i), linewidth=0.9,
                   label=_label(r))
        if left:
            early = r.t <= STARTUP_SPAN * t_min + 1e-9
            k = _step(int(early.sum()), max_points)
            e = to_units(r.errors[early][::k])
            for a, j in zip(left, columns, strict=True):
                a.plot(r.t[early][::k], e[:, j], color=_colour(r, i), linewidth=0.9)
    for a, lab in zip(axes, labels, strict=True):
        a.set_ylabel(lab)
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize="small", ncol=min(len(results), 4))
    note = _window_note(results, t_min)
    if left:
        for a in left:
            a.axvspan(0.0, t_min, color="0.85", alpha=0.5, linewidth=0)
            a.axvline(t_min, color="0.3", linestyle=":", linewidth=1.0)
            a.grid(True, alpha=0.3)
        left[0].set_title(f"start-up (shaded: t < {t_min:g} s, not in the metrics)",
                          fontsize="small")
        left[-1].set_xlabel("t [s]")
        axes[0].set_title(f"{note}: the metrics window, on its own scale", fontsize="small")
        fig.suptitle(f"{title} — {case_title(results[0].scenario)}", fontsize="medium")
    else:
        fig.suptitle(f"{title}, {note} — {case_title(results[0].scenario)}",
                     fontsize="medium")
    return fig


def position_errors(results, ax=None, fig=None, t_min: float = T_START,
                    max_points: int = MAX_POINTS, startup: bool = True):
    """x_e, y_e, z_e (path frame, Eq. 5) against time for t ≥ ``t_min`` (cf. Figure 4).

    With ``startup`` (and no ``ax``), a narrow column on the left shows the start-up,
    0 ≤ t ≤ 1.5·t_min, on its own scale, with t < ``t_min`` shaded and the line t = ``t_min``
    (where the metrics start) marked.

    Returns
    -------
    Figure: ``fig.axes[:3]`` the stacked metrics-window Axes (along-track, cross-track,
    vertical), one line per result; with ``startup``, ``fig.axes[3:]`` the start-up Axes.
    """
    labels = (r"$x_e$ (along-track) [m]", r"$y_e$ (cross-track) [m]",
              r"$z_e$ (vertical) [m]")
    return _error_panels(results, ax, fig, t_min, max_points, (0, 1, 2), labels, (8.0, 6.5),
                         "Position tracking errors", lambda e: e, startup,
                         "plots.position_errors")


def angle_errors(results, ax=None, fig=None, t_min: float = T_START,
                 max_points: int = MAX_POINTS, startup: bool = True):
    """θ_e and ψ_e (Eq. 9) in degrees, wrapped to (−180°, 180°], for t ≥ ``t_min`` (Figure 5).

    ``startup`` as in :func:`position_errors`.

    Returns
    -------
    Figure: ``fig.axes[:2]`` the stacked metrics-window Axes (θ_e, ψ_e), one line per result;
    with ``startup``, ``fig.axes[2:]`` the start-up Axes.
    """
    return _error_panels(results, ax, fig, t_min, max_points, (3, 4),
                         (r"$\theta_e$ [deg]", r"$\psi_e$ [deg]"), (8.0, 5.0), "Angle errors",
                         lambda e: _break_wraps(errors_in_units(e)), startup,
                         "plots.angle_errors")


def _tau_max(limits, result, owner: str = "") -> tuple:
    if limits is None:
        sc = result.scenario
        limits = sc.get("limits") if isinstance(sc, dict) else sc.limits
    if isinstance(limits, dict):
        limits = limits.get("tau_max")
    tm = getattr(limits, "tau_max", limits)
    try:
        tm = tuple(float(v) for v in tm)
    except TypeError:
        raise FieldError("limits", limits, "must be a Limits, a dict with 'tau_max' or 3 "
                         "numbers", owner) from None
    if len(tm) != 3:
        raise FieldError("limits", tm, "tau_max must have 3 values", owner)
    return tm


STARTUP_ZOOM = 20.0       # s: the start-up inset of the control inputs (where they saturate)

INPUT_LABELS = (r"$\tau_1$ surge force [N]", r"$\tau_2$ pitch moment [N·m]",
                r"$\tau_3$ yaw moment [N·m]")
INPUT_UNITS = ("N", "N·m", "N·m")


def _pick_reference(results, reference, owner: str = "") -> int:
    """Index of the run the difference panels subtract: ``reference`` as an index or a label
    ("DIARC", "LARC-1"); by default the base law of the learning runs when it is among the
    results (LARC − DIARC shows what the feedforward changed), else the first run."""
    labels = [_label(r) for r in results]
    if reference is None:
        cols = [Column.of(r) for r in results]
        bases = {c.base for c in cols if c.learns}
        for i, c in enumerate(cols):
            if not c.learns and c.controller in bases:
                return i
        return 0
    if isinstance(reference, (int, np.integer)) and not isinstance(reference, bool):
        if -len(results) <= int(reference) < len(results):
            return int(reference) % len(results)
    elif isinstance(reference, str):
        low = [lab.lower() for lab in labels]
        if reference.lower() in low:
            return low.index(reference.lower())
    raise FieldError("reference", reference, f"must be the index (0..{len(results) - 1}) or "
                     f"the label of one of the runs: {', '.join(labels)}", owner)


def _on_grid(r, t_ref: np.ndarray) -> np.ndarray:
    """``r.tau`` at the times ``t_ref``: the array itself on the same grid, else linear
    interpolation (NaN outside ``r``'s time span)."""
    if len(r.t) == len(t_ref) and np.allclose(r.t, t_ref, rtol=0, atol=1e-9):
        return np.asarray(r.tau, dtype=float)
    out = np.full((len(t_ref), 3), np.nan)
    inside = (t_ref >= r.t[0] - 1e-9) & (t_ref <= r.t[-1] + 1e-9)
    for j in range(3):
        out[inside, j] = np.interp(t_ref[inside], r.t, r.tau[:, j])
    return out


def input_differences(results, reference=None) -> tuple:
    """(t, {label: τ − τ_reference (n, 3)}, reference label): every run's applied inputs
    minus the reference run's, on the reference's time grid (what the difference panels of
    :func:`control_inputs` draw). ``reference`` as in :func:`control_inputs`."""
    owner = "plots.input_differences"
    results = _as_list(results, owner)
    i0 = _pick_reference(results, reference, owner)
    ref = results[i0]
    t = np.asarray(ref.t, dtype=float)
    tau0 = np.asarray(ref.tau, dtype=float)
    out = {_label(r): _on_grid(r, t) - tau0 for i, r in enumerate(results) if i != i0}
    return t, out, _label(ref)


def _limit_lines(a, bounds, unit: str, legend: bool, text: bool = True) -> None:
    for b in bounds:
        a.axhline(b, color="0.25", linestyle="--", linewidth=0.9,
                  label="input limits (Assumption 2)" if legend and b == bounds[0] else None)
        if text:
            a.annotate(f"{b:g} {unit}", (1.0, b), xycoords=("axes fraction", "data"),
                       xytext=(3, 0), textcoords="offset points", va="center",
                       fontsize="x-small", color="0.25", annotation_clip=False)


def control_inputs(results, limits=None, ax=None, fig=None, max_points: int = MAX_POINTS,
                   reference=None, zoom: float | None = STARTUP_ZOOM, difference: bool = True):
    """Applied τ1 (surge force), τ2 (pitch moment), τ3 (yaw moment) of every run overlaid,
    one panel per channel, with the limits dashed and labelled (cf. Figure 6;
    0 ≤ τ1 ≤ τ1max, |τ2| ≤ τ2max, |τ3| ≤ τ3max, Assumption 2).

    At full scale the runs' inputs lie on top of each other (they track the same path), so
    each channel panel holds an inset of the start-up, 0 ≤ t ≤ ``zoom`` (where the inputs
    saturate), and, with two runs or more, a difference panel beside it shows each run
    minus the ``reference`` run.

    Parameters
    ----------
    results : SimResult or sequence of SimResult
        Runs on one case.
    limits : auvctl.Limits, dict or 3 numbers, optional
        Input limits; defaults to the first run's ``scenario.limits``.
    ax : sequence of 3 (overlay panels) or 6 Axes (overlay, then difference panels), optional
    fig : Figure, optional
    max_points : int
        Decimation of the full-scale lines (the inset is decimated on its own span).
    reference : int or str, optional
        The run the differences subtract: an index into ``results`` or a label ("DIARC");
        default the base law of the learning runs when it is among them (LARC − DIARC), else
        the first run.
    zoom : float or None
        Span of the start-up inset, s (None: no inset).
    difference : bool
        Draw the difference panels (with one run there is nothing to subtract: none).

    Returns
    -------
    Figure: ``fig.axes[:3]`` the channel panels (one line per run, then the two limit
    lines; the inset of each is in its ``child_axes``), ``fig.axes[3:6]`` the difference
    panels (one line per run other than the reference, :func:`input_differences`).
    """
    owner = "plots.control_inputs"
    results = _as_list(results, owner)
    if zoom is not None and not (isinstance(zoom, (int, float)) and zoom > 0):
        raise FieldError("zoom", zoom, "must be a positive number of seconds or None", owner)
    tm = _tau_max(limits, results[0], owner)
    diff = difference and len(results) > 1
    if ax is not None:
        given = list(np.ravel(np.asarray(ax if isinstance(ax, (list, tuple, np.ndarray))
                                         else [ax], dtype=object)))
        if len(given) not in (3, 6):
            raise FieldError("ax", given, f"must be a sequence of 3 Axes (the channels) or 6 "
                             f"(channels, then differences), got {len(given)}", owner)
        fig, axes = given[0].figure, given[:3]
        daxes = given[3:] if diff else []
    else:
        fig = _new_figure(fig, (13.0, 7.6) if diff else (8.5, 7.0))
        if diff:
            grid = fig.add_gridspec(3, 2, width_ratios=(1.6, 1.0))
            axes, daxes = [], []
            for j in range(3):
                axes.append(fig.add_subplot(grid[j, 0], sharex=axes[0] if axes else None))
            for j in range(3):
                daxes.append(fig.add_subplot(grid[j, 1], sharex=daxes[0] if daxes else None))
        else:
            axes = list(fig.subplots(3, 1, sharex=True, squeeze=False)[:, 0])
            daxes = []
    bounds = ((0.0, tm[0]), (-tm[1], tm[1]), (-tm[2], tm[2]))
    insets = []
    for j, a in enumerate(axes):
        span = bounds[j][1] - bounds[j][0]
        for i, r in enumerate(results):
            k = _step(len(r.t), max_points, owner)
            a.plot(r.t[::k], r.tau[::k, j], color=_colour(r, i), linewidth=0.8,
                   alpha=0.85, label=_label(r))
        _limit_lines(a, bounds[j], INPUT_UNITS[j], legend=(j == 0))
        a.set_ylabel(INPUT_LABELS[j])
        a.grid(True, alpha=0.3)
        # room above the limits for the inset, which sits in the upper right corner
        a.set_ylim(bounds[j][0] - 0.08 * span, bounds[j][1] + 0.95 * span)
        if zoom is not None:
            insets.append(_startup_inset(a, results, j, bounds[j], zoom, max_points))
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    axes[-1].set_xlabel("t [s]")
    handles, labs = axes[0].get_legend_handles_labels()
    axes[0].legend(handles, labs, loc="upper left", fontsize="x-small",
                   ncol=min(len(labs), 3), framealpha=0.9)
    if daxes:
        t, d, ref_label = input_differences(results, reference)
        k = _step(len(t), max_points, owner)
        others = [(i, r) for i, r in enumerate(results) if _label(r) in d]
        for j, a in enumerate(daxes):
            for i, r in others:
                a.plot(t[::k], d[_label(r)][::k, j], color=_colour(r, i), linewidth=0.8,
                       alpha=0.85, label=f"{_label(r)} − {ref_label}")
            a.axhline(0.0, color="black", linewidth=0.6)
            a.set_ylabel(rf"$\Delta\tau_{j + 1}$ [{INPUT_UNITS[j]}]")
            a.grid(True, alpha=0.3)
            if zoom is not None:
                _clip_startup(a, t, [d[_label(r)][:, j] for _, r in others], zoom)
        for a in daxes[:-1]:
            a.tick_params(labelbottom=False)
        daxes[0].set_title(f"difference: each run minus {ref_label}", fontsize="small")
        daxes[0].legend(loc="upper right", fontsize="x-small")
        daxes[-1].set_xlabel("t [s]")
    if zoom is not None:
        axes[0].set_title(f"all runs overlaid; inset: start-up 0 ≤ t ≤ {zoom:g} s",
                          fontsize="small")
    names = ", ".join(_label(r) for r in results)
    fig.suptitle(f"Control inputs, {names} — {case_title(results[0].scenario)}",
                 fontsize="medium")
    return fig


def _clip_startup(a, t, diffs, zoom) -> None:
    """Scale a difference panel to t > ``zoom``: the start-up differences (up to the whole
    limit range, shown in the insets) would flatten the rest; that span is shaded and
    labelled as clipped."""
    late = t > zoom
    if not late.any():
        return
    peak = max(float(np.nanmax(np.abs(d[late]), initial=0.0)) for d in diffs)
    full = max(float(np.nanmax(np.abs(d), initial=0.0)) for d in diffs)
    if peak > 0 and full > 1.15 * peak:
        a.set_ylim(-1.15 * peak, 1.15 * peak)
        a.axvspan(0.0, zoom, color="0.85", alpha=0.6, linewidth=0,
                  label=f"t ≤ {zoom:g} s: clipped (see the insets)")


def _startup_inset(a, results, j, bounds, zoom, max_points):
    """Inset of channel ``j`` over 0 ≤ t ≤ ``zoom`` in the upper right of ``a``, its span
    outlined on ``a`` (no connector lines)."""
    from matplotlib.patches import Rectangle
    ins = a.inset_axes([0.45, 0.55, 0.5, 0.43])
    for i, r in enumerate(results):
        early = r.t <= zoom + 1e-9
        k = _step(int(early.sum()), max_points)
        ins.plot(r.t[early][::k], r.tau[early][::k, j], color=_colour(r, i), linewidth=0.8,
                 alpha=0.85)
    _limit_lines(ins, bounds, "", legend=False, text=False)
    span = bounds[1] - bounds[0]
    ins.set_xlim(0.0, zoom)
    ins.set_ylim(bounds[0] - 0.06 * span, bounds[1] + 0.06 * span)
    ins.tick_params(labelsize="xx-small", pad=1)
    ins.set_xlabel("t [s]", fontsize="xx-small", labelpad=0)
    ins.set_title(f"start-up, first {zoom:g} s", fontsize="xx-small", pad=2)
    ins.grid(True, alpha=0.3)
    ins.set_facecolor("white")
    ins.set_zorder(3)
    a.add_patch(Rectangle((0.0, bounds[0] - 0.04 * span), zoom, 1.08 * span, fill=False,
                          edgecolor="0.4", linewidth=0.8, zorder=2))
    return ins


def control_inputs_compare(results, limits=None, fig=None, max_points: int = MAX_POINTS):
    """Control inputs of several runs side by side, (a), (b), … (cf. the paper's Figure 6:
    (a) LARC, (b) DIARC; Figure 18: (a) LARC-1, (b) LARC-2), each column as
    :func:`control_inputs`.

    Returns
    -------
    Figure with 3 × len(results) Axes, column by column.
    """
    results = _as_list(results, "plots.control_inputs_compare")
    n = len(results)
    fig = _new_figure(fig, (5.2 * n, 6.5))
    grid = fig.add_gridspec(3, n)
    for c, r in enumerate(results):
        col = [fig.add_subplot(grid[0, c])]
        col += [fig.add_subplot(grid[i, c], sharex=col[0]) for i in (1, 2)]
        control_inputs(r, limits, ax=col, max_points=max_points)
        col[0].set_title(f"({chr(ord('a') + c)}) {_label(r)}", fontsize="medium")
        for a in col[:-1]:
            a.tick_params(labelbottom=False)
        if c:
            for a in col:
                a.set_ylabel("")
    fig.suptitle(f"Control inputs — {case_title(results[0].scenario)}", fontsize="medium")
    return fig


def _truth_and_bounds(result, scenario, owner: str = ""):
    """True lumped θ (Eq. 21) and the bounds of Ω_θ, from a Scenario or the result's record."""
    if scenario is None:
        scenario = result.scenario
    if isinstance(scenario, dict):
        try:
            vehicle = vehicle_from_record(scenario.get("vehicle"))
            true = AUVParams(vehicle, **scenario["true_params"])
            b = scenario["belief"]
            belief = Belief(params=AUVParams(vehicle, **b["params"]), lo=tuple(b["lo"]),
                            hi=tuple(b["hi"]), mode=b.get("mode", "paper"), seed=b.get("seed"))
        except (KeyError, TypeError) as exc:
            raise FieldError("scenario", scenario.get("name"), f"the record lacks the "
                             f"parameters and bounds: {exc}", owner) from None
    else:
        true, belief = scenario.true_params, scenario.belief
    truth = [np.asarray(th, dtype=float) for th in lumped(true)]
    lo, hi = belief.theta_bounds()
    return truth, lo, hi, true.vehicle


def parameter_estimates(result, scenario=None, ax=None, fig=None,
                        max_points: int = MAX_POINTS // 5):
    """DIARC's estimates θ̂_1..3 against the true lumped parameters and the bounds of Ω_θ.

    One small subplot per parameter θ11…θ34 (Eq. 21: θ1 = [m22, m33, Xu, Xu|u|, m11],
    θ2 = [m33 − m11, Mq, Mq|q|, zG·W − zB·B, m55], θ3 = [m22 − m11, Nr, Nr|r|, m66]), or the
    entries of the run's own vehicle model (one row per actuated channel).

    Parameters
    ----------
    result : SimResult
        A run whose ``internals`` hold ``theta_hat1``, ``theta_hat2``, ``theta_hat3``.
    scenario : Scenario or dict, optional
        Source of the true parameters and bounds; defaults to ``result.scenario``.
    ax : sequence of Axes, one per θ entry (14 for the paper's vehicle), optional

    Returns
    -------
    Figure with one Axes per θ entry, each with 4 lines: estimate, true value, lower and
    upper bound.
    """
    owner = "plots.parameter_estimates"
    results = _as_list(result, owner, "result")
    if len(results) != 1:
        raise FieldError("result", f"{len(results)} results", "parameter_estimates draws one "
                         "result", owner)
    r = results[0]
    keys = ("theta_hat1", "theta_hat2", "theta_hat3")
    missing = [k for k in keys if k not in (r.internals or {})]
    if missing:
        raise FieldError("result", r.controller, f"the controller records no parameter "
                         f"estimates ({', '.join(missing)} missing): parameter_estimates needs "
                         "DIARC or LARC results", owner)
    truth, lo, hi, vehicle = _truth_and_bounds(r, scenario, owner)
    labels = theta_labels(vehicle)
    if ax is not None:
        fig, axes = _axes(ax, None, vehicle.n_theta, None, owner)
    else:
        ncol = max(vehicle.sizes)
        fig = _new_figure(fig, (2.6 * ncol, 7.5))
        grid = fig.subplots(3, ncol, sharex=True, squeeze=False)
        axes = []
        for i, n in enumerate(vehicle.sizes):
            axes += [grid[i, j] for j in range(n)]
            for j in range(n, ncol):
                grid[i, j].remove()
    k = _step(len(r.t), max_points, owner)
    t = r.t[::k]
    n = 0
    for i, key in enumerate(keys):
        est = np.asarray(r.internals[key])[::k]
        for j, (sym, unit) in enumerate(labels[i]):
            a = axes[n]
            n += 1
            a.plot(t, est[:, j], color=_colour(r, 0), linewidth=1.0, label="estimate")
            a.axhline(truth[i][j], color="black", linestyle="--", linewidth=1.0, label="true")
            a.axhline(lo[i][j], color="gray", linestyle=":", linewidth=1.0, label="bounds")
            a.axhline(hi[i][j], color="gray", linestyle=":", linewidth=1.0)
            # Shade Ω_θ so a bound stays visible where it coincides with the true value
            # (the paper deviation makes the upper bound of most entries the truth).
            a.axhspan(lo[i][j], hi[i][j], color="gray", alpha=0.08, linewidth=0)
            a.set_title(rf"$\hat\theta_{{{i + 1}{j + 1}}}$: ${sym}$", fontsize="small")
            a.set_ylabel(f"[{unit}]", fontsize="small")
            a.tick_params(labelsize="x-small")
            a.grid(True, alpha=0.3)
    for a in axes[-5:]:
        a.set_xlabel("t [s]", fontsize="small")
        a.xaxis.set_tick_params(labelbottom=True)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize="small", frameon=True,
               bbox_to_anchor=(0.97, 0.08))
    fig.suptitle(f"Parameter estimates, {_label(r)} — {case_title(r.scenario)}",
                 fontsize="medium")
    return fig


def standard_figures(results: Sequence, scenario) -> dict:
    """The figure set ``auvctl simulate --out`` writes, as {file stem: Figure}.

    trajectory_3d, position_errors, angle_errors, control_inputs (every result overlaid,
    with the start-up inset and the differences), and parameter_estimates_<controller> for
    results that record θ̂.
    """
    results = _as_list(results, "plots.standard_figures")
    figs = {"trajectory_3d": trajectory_3d(results, scenario.trajectory),
            "position_errors": position_errors(results),
            "angle_errors": angle_errors(results),
            "control_inputs": control_inputs(results, scenario.limits)}
    for r, tag in zip(results, result_tags(results), strict=True):
        if "theta_hat1" in (r.internals or {}):
            figs[f"parameter_estimates_{tag}"] = parameter_estimates(r, scenario)
    return figs


RESULT_KINDS = ("trajectory_3d", "position_errors", "angle_errors", "control_inputs",
                "parameter_estimates")


def plot_result(result, kind: str = "position_errors", **kw):
    """One figure of one result by name (behind :meth:`auvctl.SimResult.plot`)."""
    if kind not in RESULT_KINDS:
        raise FieldError("kind", kind, f"unknown figure; allowed: {', '.join(RESULT_KINDS)}",
                         "plots.plot_result")
    if kind == "trajectory_3d":
        return trajectory_3d([result], result.scenario.trajectory, **kw)
    return globals()[kind](result if kind in ("control_inputs", "parameter_estimates")
                           else [result], **kw)

