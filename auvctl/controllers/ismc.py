"""Integral sliding-mode control (ISMC) baseline on the shared kinematics law.

Global integral sliding surface (Jiang, Guo & Yu, CCDC 2018) per velocity channel:

    S_i = e_i + λ ∫ e_i dt − e_i(0)

with a nominal-model equivalent control (the controller's belief, never the truth) and a
boundary-layer switching term (Slotine & Li 1991):

    τ_i = −φ_iᵀθ_belief,i − Θ_belief,i λ e_i − k_i S_i − η_i sat(S_i / b_i),

with φ_i the regressor of Eq. 20 and b_i the boundary-layer width.

Gain rule (docs/protocol.md, "Comparing fairly"): k_i equals DIARC's linear gain, η_i equals
DIARC's robust bound h_i (Eq. 27, same D_max and d_cmax), and the layer b_i = 4ε_i/h_i so that
inside it the switching term equals DIARC's robust term −h_i² e_i/(4ε_i). The rule does not
equalise the proportional action: −Θλe adds Θ_i·λ to ISMC's (``auvctl loops``);
``lam_in_equivalent=False`` drops that term (the ``matched`` protocol).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from ..errors import check_bool, check_number, check_sequence
from .base import DynamicsLaw, LawContext, robust_bound


@dataclass(frozen=True)
class ISMCGains:
    """ISMC gains; the defaults follow the rule above from DIARC's paper gains."""

    k: tuple = (2.0, 90.0, 12.5)
    lam: float = 0.1                 # λ, 1/s (Jiang, Guo & Yu)
    eps: tuple = (3000.0, 3000.0, 3000.0)
    D_max: tuple = (110.0, 50.0, 50.0)
    dc_max: tuple = (10.0, 20.0, 10.0)
    lam_in_equivalent: bool = True   # −Θλe in the equivalent control (False: matched protocol)

    def __post_init__(self) -> None:
        for name in ("k", "eps", "D_max", "dc_max"):
            zero_ok = name in ("D_max", "dc_max")
            object.__setattr__(self, name, check_sequence(
                getattr(self, name), name, 3, "ISMCGains",
                what="finite numbers (surge, pitch, yaw)", positive=not zero_ok,
                nonnegative=zero_ok))
        check_number(self.lam, "lam", "ISMCGains", positive=True, note="1/s")
        object.__setattr__(self, "lam_in_equivalent", check_bool(
            self.lam_in_equivalent, "lam_in_equivalent", "ISMCGains"))

    @classmethod
    def from_diarc(cls, g, lam: float = 0.1) -> ISMCGains:
        """The stated rule: same k, ε, D_max, d_cmax as the DIARC gains ``g``."""
        return cls(k=g.k, lam=lam, eps=g.eps, D_max=g.D_max, dc_max=g.dc_max)


# Named layout of the controller state: ∫e, the latched e(0), and a flag set after sample 0.
INTEGRAL, E0, STARTED = slice(0, 3), slice(3, 6), 6
STATE_SIZE = 7


class ISMC(DynamicsLaw):
    """Integral sliding-mode dynamics law. State: [∫e (3), e(0) (3), started (1)]."""

    name = "ismc"

    def __init__(self, gains: ISMCGains | None = None) -> None:
        self.gains = gains or ISMCGains()

    def state_size(self) -> int:
        return STATE_SIZE

    def initial_state(self, belief) -> np.ndarray:
        return np.zeros(STATE_SIZE)

    def _surface(self, ctx: LawContext, c):
        e0 = ca.if_else(c[STARTED] > 0.5, c[E0], ctx.e)   # e(0) latched at the first sample
        return ctx.e + self.gains.lam * c[INTEGRAL] - e0, e0

    def control(self, ctx: LawContext, c):
        g = self.gains
        S, _ = self._surface(ctx, c)
        tau = []
        for i in range(3):
            phi, th = ctx.phi[i], ctx.theta_belief[i]
            inertia = th[th.numel() - 1]       # Θ_i is θ_i's last entry (auvctl.vehicle)
            h = robust_bound(phi, ctx.theta_lo[i], ctx.theta_hi[i], g.D_max[i], g.dc_max[i])
            layer = 4 * g.eps[i] / h
            switch = h * ca.fmin(ca.fmax(S[i] / layer, -1), 1)
            lam_e = inertia * g.lam * ctx.e[i] if g.lam_in_equivalent else 0
            tau.append(-ca.dot(phi, th) - lam_e - g.k[i] * S[i] - switch)
        return ca.vertcat(*tau)

    def update(self, ctx: LawContext, c, tau):
        _, e0 = self._surface(ctx, c)
        return ca.vertcat(c[INTEGRAL] + ctx.dt * ctx.e, e0, 1)

    def log(self, c):
        return c[INTEGRAL]

    def unpack(self, log: np.ndarray) -> dict:
        return {"integral_e": log[:, 0:3]}     # the log holds ∫e only

    def to_dict(self) -> dict:
        return {"name": self.name, "gains": asdict(self.gains)}
