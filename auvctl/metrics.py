"""MAE and MSE exactly as the paper's Tables 1–4 use them (docs/paper.md, "Metrics").

Errors: x_e, y_e, z_e are the along-track, cross-track and vertical components of
η_1e = R(θ_d, ψ_d)ᵀ(η_1 − η_1d) (Eq. 5) against the *original* reference; θ_e, ψ_e follow Eq. 9,
wrapped to (−180°, 180°]. Samples with t ≥ ``t_start`` (100 s) count. Positions in m, angles
in degrees. Totals are plain sums over the five axes (the paper's metric: metres plus degrees);
the two subtotals keep the units apart: position = x_e + y_e + z_e [m], angle = θ_e + ψ_e
[deg] (:func:`subtotals`, the one place they are computed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FieldError, check_number

AXES = ("x", "y", "z", "theta", "psi")
POSITION_AXES = AXES[:3]     # m
ANGLE_AXES = AXES[3:]        # deg
# subtotal name -> the axes it sums (positions in m, angles in degrees)
SUBTOTALS = (("position", POSITION_AXES), ("angle", ANGLE_AXES))
SUBTOTAL_KEYS = ("position_mae", "angle_mae", "position_mse", "angle_mse")
T_START = 100.0


def _sum_axes(values, axes):
    out = values[axes[0]]
    for a in axes[1:]:
        out = out + values[a]
    return out if isinstance(out, np.ndarray) else float(out)


def subtotals(mae, mse=None) -> dict:
    """``position_mae``, ``angle_mae``, ``position_mse``, ``angle_mse`` from per-axis values
    (mappings axis -> value, floats or arrays): position = x + y + z (m, m²), angle =
    θ + ψ (deg, deg²), summed in that order. Without ``mse``, the MAE subtotals only."""
    out = {}
    for kind, values in (("mae", mae), ("mse", mse)):
        if values is not None:
            for name, axes in SUBTOTALS:
                out[f"{name}_{kind}"] = _sum_axes(values, axes)
    return {k: out[k] for k in SUBTOTAL_KEYS if k in out}


def with_subtotals(doc: dict | None) -> dict | None:
    """A metrics dict (``mae``, ``mse`` per axis, ``total_mae``, ``total_mse``, as
    :meth:`Metrics.to_dict` or the paper's tables give it) with the subtotals beside the
    totals: mae, mse, total_mae, position_mae, angle_mae, total_mse, position_mse, angle_mse
    (other keys kept after them). None stays None."""
    if doc is None:
        return None
    sub = subtotals(doc["mae"], doc["mse"])
    out = {"mae": doc["mae"], "mse": doc["mse"]}
    for kind in ("mae", "mse"):
        out[f"total_{kind}"] = doc[f"total_{kind}"]
        for name, _ in SUBTOTALS:
            out[f"{name}_{kind}"] = sub[f"{name}_{kind}"]
    out.update({k: v for k, v in doc.items() if k not in out})
    return out


@dataclass(frozen=True)
class Metrics:
    mae: dict
    mse: dict
    total_mae: float
    total_mse: float
    t_start: float = T_START

    @property
    def position_mae(self) -> float:
        """MAE(x_e) + MAE(y_e) + MAE(z_e), m."""
        return subtotals(self.mae, self.mse)["position_mae"]

    @property
    def angle_mae(self) -> float:
        """MAE(θ_e) + MAE(ψ_e), deg."""
        return subtotals(self.mae, self.mse)["angle_mae"]

    @property
    def position_mse(self) -> float:
        """MSE(x_e) + MSE(y_e) + MSE(z_e), m²."""
        return subtotals(self.mae, self.mse)["position_mse"]

    @property
    def angle_mse(self) -> float:
        """MSE(θ_e) + MSE(ψ_e), deg²."""
        return subtotals(self.mae, self.mse)["angle_mse"]

    def to_dict(self) -> dict:
        """mae, mse per axis; total_mae, position_mae, angle_mae; total_mse, position_mse,
        angle_mse (:func:`with_subtotals`)."""
        return with_subtotals({"mae": dict(self.mae), "mse": dict(self.mse),
                               "total_mae": self.total_mae, "total_mse": self.total_mse})


def wrap_deg(a):
    """Wrap angles in degrees to (−180, 180]."""
    a = np.asarray(a, dtype=float)
    x = a + 180.0
    # fmod is exact, so mod(x, 360) = x for 0 ≤ x < 360: the usual case skips the mod, with
    # the same result bit for bit (NaN fails both tests and takes the mod)
    inside = x.size > 0 and x.min() >= 0.0 and x.max() < 360.0
    w = (x if inside else np.mod(x, 360.0)) - 180.0
    return np.where(w == -180.0, 180.0, w)


def errors_in_units(errors: np.ndarray) -> np.ndarray:
    """(n, 5) errors [x_e, y_e, z_e (m), θ_e, ψ_e (rad)] → positions in m, angles in degrees."""
    out = np.array(errors, dtype=float, copy=True)
    out[:, 3:5] = wrap_deg(np.degrees(out[:, 3:5]))
    return out


class RunningMetrics:
    """The metrics of :func:`compute`, accumulated block by block in bounded memory.

    Each :meth:`add` reduces one block of samples (e.g. one simulator chunk at full rate) with
    the same numpy reductions :func:`compute` uses on a whole run (pairwise sums per axis of
    |e| and e²); the per-block sums are carried in Neumaier-compensated running totals, so the
    result does not drift with the number of blocks. One block gives exactly :func:`compute`'s
    numbers (``compute`` is this class on one block); many blocks agree with one to rounding
    (≈ 1e-16 relative).

    Parameters
    ----------
    t_start : float
        Samples with t ≥ t_start (less 1e-9 s of rounding slack) count.
    """

    def __init__(self, t_start: float = T_START) -> None:
        self.t_start = check_number(t_start, "t_start", "RunningMetrics", note="s")
        self.count = 0
        self.t_last: float | None = None
        # running sums of |e| and e² per axis, each with its Neumaier compensation term
        self._sum = np.zeros((2, len(AXES)))
        self._comp = np.zeros((2, len(AXES)))

    def add(self, t: np.ndarray, errors: np.ndarray) -> RunningMetrics:
        """Add a block: sample times ``t`` (m,) and raw errors (m, 5) in m and rad."""
        t = np.asarray(t, dtype=float)
        if t.size:
            self.t_last = float(t[-1])
        # the samples with t ≥ t_start: a tail of the block when t increases (a simulator's
        # blocks), else a mask
        thr = self.t_start - 1e-9
        if t.size and np.all(t[1:] >= t[:-1]):
            sel = slice(int(np.searchsorted(t, thr, side="left")), None)
            m = t.size - sel.start
        else:
            sel = t >= thr
            m = int(sel.sum())
        if not m:
            return self
        # one copy, rows are axes (each sum one contiguous reduction); angles to wrapped
        # degrees in place (the operations of errors_in_units, in its order)
        e = np.array(np.asarray(errors, dtype=float)[sel].T, order="C")
        ang = e[3:5]
        np.degrees(ang, out=ang)
        ang[:] = wrap_deg(ang)
        block = np.stack([np.add.reduce(np.abs(e), axis=1), np.add.reduce(e ** 2, axis=1)])
        s = self._sum + block                       # Neumaier (improved Kahan) summation
        big = np.abs(self._sum) >= np.abs(block)
        self._comp += np.where(big, (self._sum - s) + block, (block - s) + self._sum)
        self._sum = s
        self.count += m
        return self

    def result(self) -> Metrics:
        """MAE and MSE per axis (mean over the counted samples) and their totals (sums)."""
        if not self.count:
            raise FieldError("t_start", self.t_start, f"no samples with t >= {self.t_start} s "
                             f"(the run ends at {self.t_last or 0:.2f} s); metrics need a "
                             "longer duration or a smaller t_start", "RunningMetrics")
        total = self._sum + self._comp
        mae = {a: float(total[0, i]) / self.count for i, a in enumerate(AXES)}
        mse = {a: float(total[1, i]) / self.count for i, a in enumerate(AXES)}
        return Metrics(mae=mae, mse=mse, total_mae=float(sum(mae.values())),
                       total_mse=float(sum(mse.values())), t_start=self.t_start)


def compute(t: np.ndarray, errors: np.ndarray, t_start: float = T_START) -> Metrics:
    """Metrics from sample times ``t`` (n,) and raw errors (n, 5) in m and rad.

    The same numbers as ``np.mean`` over the samples with t ≥ t_start; :class:`RunningMetrics`
    on one block.
    """
    return RunningMetrics(t_start).add(t, errors).result()


# --------------------------------------------------------------------------- divergence

DIVERGED_M = 5.0            # m: |η_1e| beyond this in the metrics' window is a diverged run


def divergence(t: np.ndarray, errors: np.ndarray, limit: float = DIVERGED_M,
               after: float = T_START) -> dict:
    """Whether a run diverged: |η_1e| > ``limit`` (or a non-finite error) at any sample with
    t ≥ ``after`` — the one divergence rule (Monte Carlo's :func:`auvctl.montecarlo.classify`,
    :func:`auvctl.simulator.simulate`'s ``info["divergence"]``, the CLI's verdicts).

    Parameters
    ----------
    t : (n,) sample times, s
    errors : (n, 3) or (n, 5)
        ``SimResult.errors``; columns 0-2 are η_1e in {F} (Eq. 5), m.

    Returns
    -------
    dict
        ``diverged`` (bool), ``max_error`` (max |η_1e| over t ≥ ``after``, m; NaN when the run
        ends before ``after``, inf when an error is non-finite) and ``diverged_t`` (first time
        beyond ``limit``, s, or None).
    """
    t = np.asarray(t, dtype=float)
    window = t >= after
    if not window.any():
        return {"diverged": False, "max_error": float("nan"), "diverged_t": None}
    # a run's times increase: the window is a tail (a view, no copy), else a mask
    sel = slice(int(np.argmax(window)), None) if np.all(t[1:] >= t[:-1]) else window
    e = np.asarray(errors, dtype=float)[sel, 0:3]
    p2 = e[:, 0] ** 2 + e[:, 1] ** 2 + e[:, 2] ** 2     # |η_1e|², compared without roots
    beyond = ~(p2 <= limit * limit)                     # NaN counts as beyond
    tw = t[sel]
    top = float(np.sqrt(np.max(p2))) if np.isfinite(p2).all() else float("inf")
    return {"diverged": bool(beyond.any()), "max_error": top,
            "diverged_t": float(tw[np.argmax(beyond)]) if beyond.any() else None}


def merge_divergence(a: dict | None, b: dict) -> dict:
    """The :func:`divergence` of two consecutive blocks of one run (``a`` first)."""
    if a is None:
        return dict(b)
    top = np.nanmax([a["max_error"], b["max_error"]]) \
        if not (np.isnan(a["max_error"]) and np.isnan(b["max_error"])) else float("nan")
    return {"diverged": a["diverged"] or b["diverged"], "max_error": float(top),
            "diverged_t": a["diverged_t"] if a["diverged"] else b["diverged_t"]}


def divergence_of(result, after: float = T_START) -> dict:
    """A run's :func:`divergence`: ``info["divergence"]`` when the simulator recorded it (every
    sample), else from the stored samples (a run read back from a file)."""
    info = getattr(result, "info", None) or {}
    d = info.get("divergence")
    return dict(d) if d else divergence(result.t, result.errors, after=after)
