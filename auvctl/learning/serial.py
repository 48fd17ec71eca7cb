"""The paper's serial learning law (Section 3.1, Eqs. 3-4): the LARC feedforward.

The serial structure shifts the reference that the kinematics law tracks (Eq. 5): in trial j
the loop follows η_1d + η_ILC,j, with η_ILC in the path frame {F} (along-track s, cross-track
h, vertical e). Between trials

    E_j = R − C[R + U_j]                                   # Eq. (3)
    U_{j+1} = Q[U_j + L·E_j]                               # Eq. (4)

where E_j is reference − output. auvctl's recorded errors are output − reference (η_1e), so
E_j = −η_1e; with the other sign every trial is worse than the one before. Learning happens
in {F}: a signal of t alone that means the same thing in every trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FieldError, check_number
from .base import LearningContext, LearningLaw, Trial
from .filters import WithQ, check_q, check_shift, check_window, taper

__all__ = ["SerialILC", "serial_update"]


@dataclass(frozen=True)
class SerialILC(WithQ, LearningLaw):
    """Configuration of the serial learning law (Eqs. 3-4).

    Parameters
    ----------
    gains : (float, float, float)
        Learning gain L per {F} axis (along, cross, vertical), each finite and > 0. Default
        the paper's 0.4, 0.4, 0.3. The paper assumes gains in (0, 1]; a larger gain may
        still converge (or not): ask the certificate (``auvctl ilc-check``).
    cutoff_hz : float
        Cut-off of the single-pass Butterworth low-pass Q0, Hz. Default 0.15 Hz.
    order : int
        Order of Q0 (the effective Q = |Q0|² rolls off at 2·order·20 dB/decade). Default 2.
    window : (float, float)
        Raised-cosine taper (t0, t1), s: the learned signal is 0 before t0, rises as
        ½(1 − cos π(t − t0)/(t1 − t0)) and is untouched after t1. Default (10, 40) s.

    Notes
    -----
    Why these defaults: measured on the four full 1000-s paper cases, DIARC base, paper gains,
    five learning trials; one default for every case, not tuned per case. Ratios are total MAE
    of trials 1 / 2 / 5 over trial 0 (range over the four cases):

    ==========================  ========================  ===========================
    Q0                          clean (repeating)         with 0.2 m white position noise
                                trials 1 / 2 / 5          helical-d1 / combined-d2,
                                                          trial 5 / trial 0
    ==========================  ========================  ===========================
    order 2, 0.05 Hz            0.79 / 0.71-0.72 /        —
                                0.66-0.69
    order 2, 0.10 Hz            0.63-0.64 / 0.43-0.45 /   0.23 / —
                                0.18-0.21
    order 2, 0.15 Hz (default)  0.61-0.63 / 0.40-0.43 /   0.23 / 0.21
                                0.12-0.17
    order 2, 0.25 Hz            0.61-0.62 / 0.39-0.43 /   0.36 / 0.37
                                0.11-0.16
    order 2, 0.5 / 1.0 Hz       as at 0.25 Hz             0.71 / — ; 1.73 / —
    order 1, 0.25 Hz            0.62-0.64 / 0.42-0.44 /   —
                                0.16-0.19
    order 4, 0.25 Hz            as order 2                —
    ==========================  ========================  ===========================

    * The paper's disturbances vary at 0.3 rad/s (0.048 Hz). Q = |Q0|² at a 0.05 Hz cut-off
      passes only ≈ 0.54 of that line and learning stalls near 0.66 of the baseline. From
      ≈ 0.15 Hz up the repeating cases barely improve, while white measurement noise passed
      by Q accumulates in U: at 0.5-1 Hz a 0.2 m noise makes learning useless or harmful.
      0.15 Hz (≈ 3× the disturbance line, Q(0.048 Hz) = 0.990) is the compromise. Input
      saturation stayed ≤ 0.1 % of the samples at every cut-off up to 1 Hz on these cases, so
      broad-band content through η̈_ILC was not the binding limit here; noise was.
    * Order 2: an effective 4th-order roll-off (−80 dB/decade) that more than covers the
      +40 dB/decade of the second difference, so Ü stays smooth; order 1 learns more slowly,
      order 4 is indistinguishable from 2.
    * Window (10, 40) s (swept at 0.25 Hz): without it the repeated start-up offset
      accumulates in U and the helical cases diverge (total MAE ×60-130 after five trials,
      inputs saturated on a quarter to a half of the samples); tapers from (0, 10) to
      (40, 80) s all learned equally well. (10, 40) keeps the bulk of the start-up transient
      out; the metrics start at 100 s.
    * Derivatives (at 0.25 Hz): with η̇_ILC and η̈_ILC left at zero learning barely moves
      (trial 3 / trial 0 ≈ 0.86-0.89 instead of 0.25-0.33); with η̈ = 0 but η̇ kept it is
      within ≈ 1 % of the full scheme. The full, consistent scheme is kept.
    """

    gains: tuple = (0.4, 0.4, 0.3)
    cutoff_hz: float = 0.15
    order: int = 2
    window: tuple = (10.0, 40.0)

    name = "serial"
    spec_options = {"ilc_gains": "gains", "ilc_cutoff": "cutoff_hz", "ilc_window": "window"}
    summary = "the paper's law, Eq. 4: U+ = Q[U + L E] with per-axis gains"

    def __post_init__(self) -> None:
        g = self.gains
        if not isinstance(g, (tuple, list, np.ndarray)) or len(g) != 3:
            raise FieldError("gains", g, "must be 3 numbers (along, cross, vertical)",
                             "SerialILC")
        gg = tuple(check_number(v, "gains", "SerialILC") for v in g)
        for v in gg:       # a gain above 1 is a question for the certificate (ilc-check)
            if not (0.0 < v and math.isfinite(v)):
                raise FieldError("gains", tuple(g), "each must be a finite number > 0",
                                 "SerialILC")
        object.__setattr__(self, "gains", gg)
        cutoff, order = check_q(self.cutoff_hz, self.order, "SerialILC")
        object.__setattr__(self, "cutoff_hz", cutoff)
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "window", check_window(self.window, "SerialILC"))

    def q_sos(self, dt: float) -> np.ndarray:
        """Second-order sections of the single-pass Q0 at sample time ``dt``."""
        return self.q.sos(dt)

    def apply_q(self, V: np.ndarray, dt: float) -> np.ndarray:
        """Q applied to the (n, k) signal ``V`` along time (:meth:`QFilter.apply`)."""
        return self.q.apply(V, dt)

    def q_response(self, freq_hz, dt: float) -> np.ndarray:
        """The effective (two-pass) Q = |Q0(e^{jωdt})|² at ``freq_hz``."""
        return self.q.response(freq_hz, dt)

    def to_dict(self) -> dict:
        return {"gains": list(self.gains), "cutoff_hz": self.cutoff_hz, "order": self.order,
                "window": list(self.window)}

    @classmethod
    def from_dict(cls, d: dict) -> SerialILC:
        if not isinstance(d, dict):
            raise FieldError("ilc", type(d).__name__, "must be a dict", "SerialILC")
        d = {k: v for k, v in d.items() if k != "method"}
        return cls.from_options(**d)

    def start(self, context: LearningContext) -> _SerialLearner:
        self.validate_for(context.dt)
        return _SerialLearner(self, context.dt)


class _SerialLearner:
    def __init__(self, cfg: SerialILC, dt: float) -> None:
        self.cfg, self.dt, self.info, self._w = cfg, dt, {}, None

    def update(self, trial: Trial) -> np.ndarray:
        if self._w is None or self._w.shape[0] != len(trial.t):   # the taper: once a run
            self._w = taper(trial.t, self.cfg.window)[:, None]
        return serial_update(trial.shift, trial.errors, trial.t, self.cfg, self.dt, self._w)


def serial_update(U: np.ndarray, errors: np.ndarray, t: np.ndarray, cfg: SerialILC,
                  dt: float, w: np.ndarray | None = None) -> np.ndarray:
    """One step of the serial learning law, Eq. (4): U_{j+1} = w·Q[w·(U_j + L·E_j)].

    Parameters
    ----------
    U : (n, 3)
        The shift η_ILC = (s, h, e) used in trial j, in {F}, m.
    errors : (n, 3) or (n, 5)
        Trial j's measured errors, output − reference; only the first three columns (x_e,
        y_e, z_e in {F}) are used. E_j = −errors, Eq. (3).
    t : (n,)
        Sample times, s.
    cfg : SerialILC
    dt : float
        Sample time, s (Q0 is designed at fs = 1/dt).
    w : (n, 1), optional
        The taper of ``cfg.window`` at ``t`` when already computed.

    Returns
    -------
    (n, 3) the shift for trial j + 1.

    Notes
    -----
    The taper w is applied before Q, so the start-up transient never reaches the filter, and
    after it, so U_{j+1}(t) = 0 exactly for t ≤ t0.
    """
    U = check_shift(U)
    errors = np.asarray(errors, dtype=float)
    if errors.ndim != 2 or errors.shape[0] != U.shape[0] or errors.shape[1] < 3:
        raise FieldError("errors", f"array of shape {errors.shape}",
                         f"must have shape ({U.shape[0]}, 3 or 5)")
    t = np.asarray(t, dtype=float).ravel()
    if t.shape != (U.shape[0],):
        raise FieldError("t", f"array of shape {t.shape}", f"must have shape ({U.shape[0]},)")
    w = taper(t, cfg.window)[:, None] if w is None else w
    # Eq. (4) inside Q: w·(U + L·E) with E = −errors (Eq. 3), in one pass over the (strided)
    # errors: errors·(−L) = L·E exactly (negation is exact)
    V = errors[:, 0:3] * -np.asarray(cfg.gains)[None, :]
    V += U
    V *= w
    return w * cfg.apply_q(V, dt)
