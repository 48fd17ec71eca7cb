"""Learning of what repeats, for trials that do not repeat exactly.

From each trial the disturbance-equivalent error d̂_j = e_j − Ĉ·U_j (Ĉ the belief loop's
linearised C) is formed per frequency bin; the shift targets only the part of d̂ that
repeats, −Ĉ⁻¹·g·r_j with r_j the mean of d̂ over the trials so far and
g = max(0, 1 − κ·var/(J·|r|²)) a Wiener-type shrinkage from the measured trial-to-trial
spread (smoothed over neighbouring bins). With one trial there is no spread and nothing is
learned (a shift given to resume from is kept as it is).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import check_int, check_number
from .base import LearningContext, LearningLaw, Trial
from .filters import WithQ, check_q, check_window, taper
from .surrogate import filter_bank

__all__ = ["RobustILC"]


@dataclass(frozen=True)
class RobustILC(WithQ, LearningLaw):
    """Learning of what repeats (see the module docstring).

    Parameters
    ----------
    kappa : float
        Safety factor κ > 0 on the estimated non-repeating variance in
        g = max(0, 1 − κ·s²/(J|r|²)). Default 8.
    smooth_bins : int
        Half-width ≥ 0 of the moving average over FFT bins of |r|² and s². Default 3.
    cutoff_hz, order, window
        Q and the taper, as :class:`SerialILC`.
    """

    kappa: float = 8.0
    smooth_bins: int = 3
    cutoff_hz: float = 0.15
    order: int = 2
    window: tuple = (10.0, 40.0)

    name = "robust"
    spec_options = {"ilc_cutoff": "cutoff_hz", "ilc_window": "window"}
    summary = "learns only what repeats from trial to trial (non-repeating disturbances)"

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("kappa", check_number(self.kappa, "kappa", "RobustILC", positive=True))
        set_("smooth_bins", check_int(self.smooth_bins, "smooth_bins", "RobustILC",
                                      minimum=0))
        cutoff, order = check_q(self.cutoff_hz, self.order, "RobustILC")
        set_("cutoff_hz", cutoff)
        set_("order", order)
        set_("window", check_window(self.window, "RobustILC"))

    def start(self, context: LearningContext) -> _RobustLearner:
        self.validate_for(context.dt)
        return _RobustLearner(self, context)


class _RobustLearner:
    def __init__(self, cfg: RobustILC, context: LearningContext) -> None:
        self.cfg, self.dt = cfg, context.dt
        self.bank = filter_bank(context.scenario, context.base, 1.0, cfg.cutoff_hz,
                                cfg.order, False)
        self.D = []                                    # rfft of d̂_j per trial (nf, 3)
        self.info = {"gain_at_lines": []}

    def update(self, trial: Trial) -> np.ndarray:
        from scipy.ndimage import uniform_filter1d
        b, cfg, U = self.bank, self.cfg, trial.shift
        w = taper(trial.t, cfg.window)[:, None]
        e = np.asarray(trial.errors)[:, 0:3]
        d = w * (e - b.C_apply(U))                     # disturbance-equivalent error
        self.D.append(np.fft.rfft(d, b.nfft, axis=0))
        D = np.array(self.D)                           # (J, nf, 3)
        J = D.shape[0]
        if J < 2:            # one trial: no spread, nothing new learned; keep the shift given
            return np.array(U, dtype=float, copy=True)
        r = D.mean(axis=0)
        s2 = (np.abs(D - r) ** 2).sum(axis=0) / (J - 1)
        k = 2 * cfg.smooth_bins + 1
        r2 = uniform_filter1d(np.abs(r) ** 2, k, axis=0)
        s2 = uniform_filter1d(s2, k, axis=0)
        g = np.clip(1.0 - cfg.kappa * s2 / (J * np.maximum(r2, 1e-300)), 0.0, 1.0)
        lines = [int(np.argmin(np.abs(b.omega - om))) for om in (0.1, 0.3)]
        self.info["gain_at_lines"].append(g[lines].tolist())
        target = -np.einsum("fij,fj->fi", b.L, g * r)            # −Ĉ⁻¹ g r
        Ut = np.fft.irfft(target, b.nfft, axis=0)[:U.shape[0]]
        return w * cfg.q.apply(w * Ut, self.dt)
