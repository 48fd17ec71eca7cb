"""Model-based ILC with virtual trials on the belief surrogate.

From the recorded trial j the belief model (Eq. 2 with the belief's coefficients) gives,
sample by sample, the generalised force d̂_j(t) that makes the belief plant reproduce the
recorded velocities: everything the belief does not explain (current, parameter error). The
belief closed loop (belief plant + d̂_j, kinematics law, the same dynamics law with its
adaptation, saturation) — the *surrogate* — replays trial j; ``virtual`` learning iterations
are then run on the surrogate, each with the designed learning filter L (an inverse of the
belief loop's linearised C within the learning bandwidth, applied by FFT) and Q, and the
result is the shift of the real trial j + 1. The surrogate contains DIARC's estimator, so
the way the estimates respond to the learned shift is anticipated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import check_bool, check_int, check_number
from ..metrics import T_START
from .base import LearningContext, LearningLaw, Trial
from .filters import QFilter, WithQ, check_q, check_window, taper
from .surrogate import FilterBank, Surrogate, estimate_disturbance, filter_bank

__all__ = ["ModelILC", "filtered_update"]


@dataclass(frozen=True)
class ModelILC(WithQ, LearningLaw):
    """Model-based ILC with virtual trials on the belief surrogate.

    Parameters
    ----------
    gain : float
        Scale γ > 0 of L = γ·Ĉ⁻¹ (3×3 inverse of the belief loop's C, mean of the three
        trims of :mod:`auvctl.frequency`). Default 1 (the inverse).
    cutoff_hz, order, window
        Q (Butterworth, forward-backward) and the start-up taper, as :class:`SerialILC`.
    virtual : int
        Learning iterations on the surrogate per real trial, ≥ 0 (0: L and Q applied to the
        real error directly, the linear design alone). Default 2.
    diagonal : bool
        Invert only the diagonal of Ĉ. Default False (full 3×3 inverse).
    """

    gain: float = 1.0
    cutoff_hz: float = 0.15
    order: int = 2
    window: tuple = (10.0, 40.0)
    virtual: int = 2
    diagonal: bool = False

    name = "model"
    spec_options = {"ilc_cutoff": "cutoff_hz", "ilc_window": "window"}
    summary = ("model-based, L = gain x inverse of the belief loop, with virtual trials on "
               "the belief model")

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("gain", check_number(self.gain, "gain", "ModelILC", positive=True))
        cutoff, order = check_q(self.cutoff_hz, self.order, "ModelILC")
        set_("cutoff_hz", cutoff)
        set_("order", order)
        set_("window", check_window(self.window, "ModelILC"))
        set_("virtual", check_int(self.virtual, "virtual", "ModelILC", minimum=0))
        set_("diagonal", check_bool(self.diagonal, "diagonal", "ModelILC"))

    def start(self, context: LearningContext) -> _ModelLearner:
        self.validate_for(context.dt)
        return _ModelLearner(self, context)


def filtered_update(U, errors, t, q: QFilter, window, dt, bank: FilterBank) -> np.ndarray:
    """Eq. (4) with a dynamic L: U_{j+1} = w·Q[w·(U_j + L(jω)·E_j)], L applied by FFT."""
    E = -np.asarray(errors, dtype=float)[:, 0:3]              # Eq. (3)
    w = taper(t, window)[:, None]
    V = w * (U + bank.L_apply(w * E))                          # Eq. (4), inside Q
    return w * q.apply(V, dt)


class _ModelLearner:
    def __init__(self, cfg: ModelILC, context: LearningContext) -> None:
        self.cfg, self.scenario = cfg, context.scenario
        self.bank = filter_bank(context.scenario, context.base, cfg.gain, cfg.cutoff_hz,
                                cfg.order, cfg.diagonal)
        self.sur = Surrogate(context.scenario, context.base, context.path, context.offset) \
            if cfg.virtual > 0 else None
        self.info = {"replay_error": [], "virtual_totals": []}

    def update(self, trial: Trial) -> np.ndarray:
        cfg, dt, t, U = self.cfg, self.scenario.dt, trial.t, trial.shift
        if self.sur is None:
            return filtered_update(U, trial.errors, t, cfg.q, cfg.window, dt, self.bank)
        d_hat = estimate_disturbance(trial, self.scenario)
        e = self.sur.run(U, d_hat)
        m = t >= T_START                      # the metrics' window; a shorter run: all of it
        if not m.any():
            m = np.ones_like(t, dtype=bool)
        self.info["replay_error"].append(
            float(np.max(np.abs(e[m, :3] - trial.errors[m, :3]))))
        # the first virtual update uses the recorded error (identical up to the replay error)
        Uv = filtered_update(U, trial.errors, t, cfg.q, cfg.window, dt, self.bank)
        tot = []
        for _ in range(cfg.virtual - 1):
            ev = self.sur.run(Uv, d_hat)
            tot.append(float(np.abs(ev[m]).mean(axis=0).sum()))
            Uv = filtered_update(Uv, ev, t, cfg.q, cfg.window, dt, self.bank)
        self.info["virtual_totals"].append(tot)
        return Uv
