"""DIARC dynamics law (Section 3.4, Eqs. 14–30).

τ = U_s1 + U_a1 + U_s2 + U_a2 (Eq. 22) per channel i (surge, pitch, yaw):

    U_s1 = −k_i e_i                       linear feedback (Eq. 23)
    U_a1 = −φ_iᵀθ̂_i                      adjustable model compensation (Eq. 23)
    U_s2 = −h_i² e_i / (4ε_i)             nonlinear robust feedback (Eq. 27)
    U_a2 = −d̂_ci                          fast dynamic compensation (Eqs. 24–25)

θ̂_i is driven by projected, rate-limited least squares (Eqs. 15, 28–30) on the filtered
regression 0 = ψ_iᵀθ_i + τ_i + D_i, ψ_i = [φ_i without its −ν̇_d entry; −ν̇_i] filtered by
H_f(s) = 1/(τ_f s + 1) (docs/paper.md on Eq. 28); the filtered acceleration is −(ν_i − H_f ν_i)/τ_f,
so no measured signal is differentiated.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from .. import adaptation
from ..errors import FieldError, check_bool, check_choice, check_number, check_sequence
from ..model import NU_INDEX  # u, q, r in the state vector
from ..params import LUMPED_SIZES as SIZES  # (5, 5, 4): θ1, θ2, θ3 of Eq. 21
from ..params import lumped
from .base import DynamicsLaw, LawContext, robust_bound


@dataclass(frozen=True)
class DIARCGains:
    """The paper's DIARC gains (Section 4) and the values it leaves out.

    Not in the paper, chosen here: ``D_max`` (covers Disturbances 1 and 2 for u ≤ 2 m/s,
    |q|, |r| ≤ 0.5 rad/s), ``rho_M`` = 1000 (Eq. 30's bound, tested on trace Γ_i ≥ λ_max
    before each step, so one step can overshoot it by α_i·dt·trace Γ_i), ``tau_f`` = 0.2 s
    (regression filter, well above dt and below the vehicle's time constants of several
    seconds), ``adapt`` (False freezes θ̂ at the belief and d̂ at 0:
    the fixed-model law). ``nu_norm`` (ν_i of Eq. 29, a normalisation constant, not the
    velocity vector ν) must be > 0: with ν_i = 0 the explicit covariance step can make Γ
    indefinite. ``tau_f`` is the time constant of the regression filter H_f; the filtered
    applied input it produces is the state block ``tau_filt``.

    ``adapt`` is one bool for all three channels or three (surge, pitch, yaw): False for a
    channel freezes its θ̂_i and Γ_i (the scalar False also freezes d̂, as before 0.4.3).
    ``fast`` = False removes the fast dynamic compensation U_a2 = −d̂ (d̂ stays 0; d_cmax still
    enters h_i). ``flow`` chooses the model of the kinematics law's derivative flow:
    ``"estimate"`` (default: the θ̂ DIARC compensates with) or ``"belief"`` (the fixed belief,
    as ISMC's; the ``matched`` protocol, docs/protocol.md). These three are the ablations and
    protocols of ``auvctl reproduce``.

    ``nu=`` (the spelling of 0.2) was removed in 0.4.0: write ``nu_norm=``.

    With the paper's α, ν and Γ(0), Γ_i grows to trace ρ_M within seconds and Eq. 30 then
    freezes it, so the estimator acts as a fixed-gain normalised gradient that tracks the
    disturbance through θ̂ rather than converging to θ (see README, "DIARC").
    """

    k: tuple = (2.0, 90.0, 12.5)                 # k_su, k_sq, k_sr
    eps: tuple = (3000.0, 3000.0, 3000.0)        # ε_i
    dc_max: tuple = (10.0, 20.0, 10.0)           # d_cimax
    nu_norm: tuple = (10.0, 10.0, 10.0)          # ν_i (normalisation, Eq. 29)
    alpha: tuple = (10.0, 1.0, 1.0)              # α_i forgetting factors (Eq. 30)
    gamma0: tuple = (1.0, 1.0, 1.0)              # Γ_i(0) = γ0_i · I
    rate_max: tuple = (10.0, 10.0, 10.0)         # θ̇_Mi
    gamma_dc: tuple = (10.0, 1.0, 1.0)           # Γ_dci
    rate_max_dc: tuple = (50.0, 50.0, 100.0)     # θ̇_Mci
    D_max: tuple = (110.0, 50.0, 50.0)           # D_imax (chosen, see above)
    rho_M: tuple = (1000.0, 1000.0, 1000.0)      # ρ_Mi (chosen)
    tau_f: float = 0.2                           # H_f time constant, s (chosen)
    adapt: bool | tuple = True                   # all channels, or (surge, pitch, yaw)
    fast: bool = True                            # U_a2 = −d̂ on
    flow: str = "estimate"                       # kinematics flow model: estimate, belief

    def __post_init__(self) -> None:
        for name in ("k", "eps", "dc_max", "nu_norm", "alpha", "gamma0", "rate_max", "gamma_dc",
                     "rate_max_dc", "D_max", "rho_M"):
            zero_ok = name in ("dc_max", "alpha", "D_max")
            object.__setattr__(self, name, check_sequence(
                getattr(self, name), name, 3, "DIARCGains",
                what="finite numbers (surge, pitch, yaw)", positive=not zero_ok,
                nonnegative=zero_ok))
        check_number(self.tau_f, "tau_f", "DIARCGains", positive=True, note="s")
        if isinstance(self.adapt, (list, tuple)):
            if len(self.adapt) != 3:
                raise FieldError("adapt", self.adapt, "must be True, False or three of them "
                                 "(surge, pitch, yaw)", "DIARCGains")
            object.__setattr__(self, "adapt", tuple(
                check_bool(a, "adapt", "DIARCGains") for a in self.adapt))
        else:
            object.__setattr__(self, "adapt", check_bool(self.adapt, "adapt", "DIARCGains"))
        object.__setattr__(self, "fast", check_bool(self.fast, "fast", "DIARCGains"))
        check_choice(self.flow, "flow", FLOWS, "DIARCGains")

    def adapts(self, i: int) -> bool:
        """Whether channel i's θ̂_i adapts."""
        return self.adapt[i] if isinstance(self.adapt, tuple) else self.adapt

    @property
    def adapts_dc(self) -> bool:
        """Whether d̂ adapts (off with the scalar ``adapt=False`` or ``fast=False``)."""
        return self.fast and self.adapt is not False


FLOWS = ("estimate", "belief")


def _layout(sizes=SIZES):
    """Offsets of the controller state blocks: θ̂_i, Γ_i, d̂, ψ_f,i, ν_f, H_f τ, for θ_i of
    ``sizes`` entries (the paper's vehicle by default)."""
    off, blocks = 0, {}
    for i, n in enumerate(sizes):
        blocks[f"theta{i}"] = (off, off + n); off += n
    for i, n in enumerate(sizes):
        blocks[f"Gamma{i}"] = (off, off + n * n); off += n * n
    blocks["d_hat"] = (off, off + 3); off += 3
    for i, n in enumerate(sizes):
        blocks[f"psi_f{i}"] = (off, off + n - 1); off += n - 1
    blocks["nu_f"] = (off, off + 3); off += 3
    blocks["tau_filt"] = (off, off + 3); off += 3
    return blocks, off


BLOCKS, STATE_SIZE = _layout()     # the paper's vehicle


class DIARC(DynamicsLaw):
    """Integrated direct/indirect adaptive robust control (the paper's dynamics law)."""

    name = "diarc"

    def __init__(self, gains: DIARCGains | None = None, sizes: tuple = SIZES) -> None:
        self.gains = gains or DIARCGains()
        self.sizes = tuple(int(n) for n in sizes)     # entries of θ1, θ2, θ3
        self.blocks, self._state_size = _layout(self.sizes)

    def for_vehicle(self, vehicle) -> DIARC:
        """DIARC with its state blocks sized for ``vehicle``'s θ_i."""
        return self if vehicle.sizes == self.sizes else DIARC(self.gains, vehicle.sizes)

    def state_size(self) -> int:
        return self._state_size

    def initial_state(self, belief) -> np.ndarray:
        """θ̂_i(0) = the belief's θ_i (inside Ω_θ), Γ_i(0) = γ0_i I, filters and d̂ at 0."""
        law = self.for_vehicle(belief.vehicle)
        c = np.zeros(law.state_size())
        for i, th in enumerate(lumped(belief.params)):
            a, b = law.blocks[f"theta{i}"]
            c[a:b] = th
            a, b = law.blocks[f"Gamma{i}"]
            c[a:b] = (self.gains.gamma0[i] * np.eye(law.sizes[i])).ravel()
        return c

    def _get(self, c, name):
        a, b = self.blocks[name]
        return c[a:b]

    def model_theta(self, c, theta_belief):
        """DIARC compensates with θ̂, so its belief flow uses θ̂ too (``flow="belief"``: the
        fixed belief)."""
        if self.gains.flow == "belief":
            return theta_belief
        return tuple(self._get(c, f"theta{i}") for i in range(3))

    def control(self, ctx: LawContext, c):
        g = self.gains
        d_hat = self._get(c, "d_hat")
        tau = []
        for i in range(3):
            phi = ctx.phi[i]
            theta_hat = self._get(c, f"theta{i}")
            h = robust_bound(phi, ctx.theta_lo[i], ctx.theta_hi[i], g.D_max[i], g.dc_max[i])
            tau.append(-g.k[i] * ctx.e[i]                      # U_s1, Eq. 23
                       - ca.dot(phi, theta_hat)                 # U_a1, Eq. 23
                       - h ** 2 * ctx.e[i] / (4 * g.eps[i])     # U_s2, Eq. 27
                       - (d_hat[i] if g.fast else 0))           # U_a2, Eq. 24
        return ca.vertcat(*tau)

    def regression(self, ctx: LawContext, c):
        """Filtered regressors ψ_if of Eq. 28 from the filter states (one per channel)."""
        nu_f = self._get(c, "nu_f")
        out = []
        for i in range(3):
            nu_i = ctx.state[NU_INDEX[i]]
            acc_f = (nu_i - nu_f[i]) / self.gains.tau_f       # H_f ν̇_i, not differentiated
            out.append(ca.vertcat(self._get(c, f"psi_f{i}"), -acc_f))
        return out

    def update(self, ctx: LawContext, c, tau):
        g = self.gains
        dt = ctx.dt
        a = dt / g.tau_f
        tau_filt = self._get(c, "tau_filt")     # H_f τ, the filtered applied input
        psi_f = self.regression(ctx, c)
        parts = {}
        for i, n in enumerate(self.sizes):
            theta_hat = self._get(c, f"theta{i}")
            Gamma = ca.reshape(self._get(c, f"Gamma{i}"), n, n)
            if g.adapts(i):
                theta_next, Gamma_next, _ = adaptation.ls_update(
                    theta_hat, Gamma, psi_f[i], tau_filt[i], ctx.theta_lo[i],
                    ctx.theta_hi[i], g.rate_max[i], g.nu_norm[i], g.alpha[i], g.rho_M[i], dt)
            else:
                theta_next, Gamma_next = theta_hat, Gamma
            parts[f"theta{i}"] = theta_next
            parts[f"Gamma{i}"] = ca.reshape(Gamma_next, n * n, 1)
            # H_f on φ_i without its −ν̇_d entry (explicit Euler, dt ≪ τ_f)
            pf = self._get(c, f"psi_f{i}")
            parts[f"psi_f{i}"] = pf + a * (ctx.phi[i][0:n - 1] - pf)
        d_hat = self._get(c, "d_hat")
        parts["d_hat"] = ca.vertcat(*[
            adaptation.dc_update(d_hat[i], ctx.e[i], g.gamma_dc[i], g.dc_max[i],
                                 g.rate_max_dc[i], dt) if g.adapts_dc else d_hat[i]
            for i in range(3)])
        nu = ca.vertcat(*[ctx.state[j] for j in NU_INDEX])
        nu_f = self._get(c, "nu_f")
        parts["nu_f"] = nu_f + a * (nu - nu_f)
        parts["tau_filt"] = tau_filt + a * (tau - tau_filt)
        return ca.vertcat(*[parts[name] for name in self.blocks])

    def log(self, c):
        """θ̂1, θ̂2, θ̂3 (the paper's: 5, 5, 4 entries), d̂_c (3)."""
        d = self.blocks["d_hat"]
        return ca.vertcat(c[0:self.blocks["theta2"][1]], c[d[0]:d[1]])

    def unpack(self, log: np.ndarray) -> dict:
        ends = np.cumsum((0, *self.sizes))
        out = {f"theta_hat{i + 1}": log[:, ends[i]:ends[i + 1]] for i in range(len(self.sizes))}
        out["d_hat"] = log[:, ends[-1]:ends[-1] + 3]
        return out

    def to_dict(self) -> dict:
        return {"name": self.name, "gains": asdict(self.gains)}
