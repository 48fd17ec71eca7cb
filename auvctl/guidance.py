"""Serret–Frenet errors (Eq. 5), FFC-LOS guidance (Eq. 13) and the kinematics law (Eq. 11).

Everything is a CasADi expression of the sample's time ``t``, plant state ``x``, the held ILC
inputs (η_ILC, η̇_ILC, η̈_ILC in the path frame {F}) and the controller's belief.

The algebraic loop (docs/paper.md): q_d needs α̇ and r_d needs β̇, both functions of ν̇; q̇_d, ṙ_d
need α̈, β̈. We take every time derivative as a Lie derivative along the *belief* flow —
Eq. 1 exactly, Eq. 2 with the controller's model, D = 0 and the previous sample's τ held (so
d/dt τ = 0) — plus ∂/∂t of the reference and the ILC inputs' own derivatives. The
Serret–Frenet error rates are therefore those of Eq. 5 along Eq. 1, not Eq. 10's approximation.

"The controller's model" for the actuated channels is the one its dynamics law compensates
with (DIARC: the current θ̂). This matters: ṙ_d contains −β̈ ≈ (m11/m22)·ṙ, so the
model-compensation term Θ̂·ṙ_d feeds back the previous τ with gain
≈ (Θ̂/Θ_flow)·(m11/m22). With a fixed flow model and an estimate Θ̂ that has grown toward
the true inertia, that gain exceeds 1 and the one-sample loop diverges into bang-bang
saturation; with the same model on both sides it is m11/m22 ≈ 0.81 < 1.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca

from . import model
from .errors import check_number
from .reference import path_angles


@dataclass(frozen=True)
class KinematicsGains:
    """Gains of the kinematics law (Eq. 11) and FFC-LOS guidance (Eq. 13), shared by all laws.

    Not given by the paper. Frozen by the tuning protocol in ``examples/tune_kinematics.py``
    (a straight leg with a depth step and a turn, not one of the paper's cases; the grid's
    best sum of ISMC and DIARC total MAE), before any paper case was scored; see README.
    """

    k1: float = 4.0        # along-track gain, 1/s
    k2: float = 8.0        # pitch-error gain, 1/s
    k3: float = 8.0        # yaw-error gain, 1/s
    delta_y: float = 1.0   # lateral look-ahead Δ_y, m
    delta_z: float = 1.0   # vertical look-ahead Δ_z, m

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            check_number(value, name, "KinematicsGains", positive=True)

    def to_dict(self) -> dict:
        return asdict(self)


def rotation_F(theta_d, psi_d):
    """Rotation {F} → {I} of Eq. 5 (columns: along-track, cross-track, vertical)."""
    ct, st, cp, sp = ca.cos(theta_d), ca.sin(theta_d), ca.cos(psi_d), ca.sin(psi_d)
    return ca.vertcat(ca.horzcat(cp * ct, -sp, cp * st),
                      ca.horzcat(sp * ct, cp, sp * st),
                      ca.horzcat(-st, 0, ct))


def wrap(a):
    """Angle wrapped to (−π, π], smooth in a away from the cut (d/da = 1)."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def sin_diff_ratio(a, b):
    """(sin a − sin b)/(a − b) with its limit cos a at a = b (Eq. 12), smooth everywhere.

    Uses sin a − sin b = 2 cos((a+b)/2) sin((a−b)/2), and a Taylor series of sin(x)/x near 0.
    """
    h = (a - b) / 2
    sinc = ca.if_else(ca.fabs(h) < 1e-3, 1 - h ** 2 / 6 + h ** 4 / 120, ca.sin(h) / h)
    return ca.cos((a + b) / 2) * sinc


def flow_angles(state):
    """Attack angle α = atan(−w/u), sideslip β = atan(v/√(u²+w²)) and speed U (Section 2.2)."""
    u, v, w = state[5], state[6], state[7]
    alpha = ca.atan2(-w, u)
    beta = ca.atan2(v, ca.sqrt(u ** 2 + w ** 2))
    U = ca.sqrt(u ** 2 + v ** 2 + w ** 2)
    return alpha, beta, U


def path_errors(t, state, trajectory):
    """η_1e = R(θ_d, ψ_d)ᵀ(η_1 − η_1d) (Eq. 5) and θ_e, ψ_e (Eq. 9, ψ_e wrapped).

    Also returns the reference quantities (θ_d, ψ_d, U_d).
    """
    pos_d = trajectory.expr(t)
    vel_d = ca.jacobian(pos_d, t)
    theta_d, psi_d, U_d = path_angles(vel_d)
    R = rotation_F(theta_d, psi_d)
    eta1e = R.T @ (state[0:3] - pos_d)
    alpha, beta, _ = flow_angles(state)
    theta_e = state[3] + alpha - theta_d
    psi_e = wrap(state[4] + beta - psi_d)
    return eta1e, theta_e, psi_e, (theta_d, psi_d, U_d)


class LieDerivative:
    """d/dt of an expression in (t, x, η_ILC, η̇_ILC) along a given state flow.

    ``flow`` is ẋ (10×1); the ILC inputs advance by their own held derivatives (η̈_ILC's
    derivative is dropped, as are τ's).
    """

    def __init__(self, t, state, ilc, flow) -> None:
        self.z = ca.vertcat(t, state, ilc[0:6])
        self.zdot = ca.vertcat(1, flow, ilc[3:9])

    def __call__(self, expr):
        return ca.jtimes(expr, self.z, self.zdot)


def kinematics_law(t, state, ilc, belief_p, tau_prev, trajectory, gains: KinematicsGains,
                   model_theta=None):
    """The kinematics law of Eq. 11 with FFC-LOS (Eq. 13), and ν̇_d for the dynamics law.

    Parameters
    ----------
    t, state : SX
        Sample time (s) and plant state (10×1).
    ilc : SX (9×1)
        [s_ILC, h_ILC, e_ILC, their first derivatives, their second derivatives] in {F}.
    belief_p : ParamSymbols
        The controller's belief (used only for the accelerations of the algebraic loop).
    tau_prev : SX (3×1)
        τ applied over the previous sample.
    model_theta : tuple of SX, optional
        Lumped parameters (θ1, θ2, θ3) of the dynamics law's own model for the actuated
        channels of the flow (DIARC: its current θ̂); the belief's when omitted.

    Returns
    -------
    dict of SX
        ``eta1e`` (3), ``theta_e``, ``psi_e`` (against the original reference),
        ``nu_d`` = [u_d, q_d, r_d], ``nu_d_dot``, ``theta_los``, ``psi_los``, ``V1`` (Eq. A1).
    """
    k1, k2, k3 = gains.k1, gains.k2, gains.k3
    eta1e, theta_e, psi_e, (theta_d, psi_d, U_d) = path_errors(t, state, trajectory)
    # Eq. 5: the adjusted error η'_1e = η_1e − η_ILC, all in {F}.
    xe, ye, ze = eta1e[0] - ilc[0], eta1e[1] - ilc[1], eta1e[2] - ilc[2]
    alpha, beta, U = flow_angles(state)
    theta_los = ca.atan(ze / gains.delta_z)    # Eq. 13
    psi_los = ca.atan(-ye / gains.delta_y)     # Eq. 13

    flow = model.rhs(state, tau_prev, ca.DM.zeros(5), belief_p, model_theta)
    L = LieDerivative(t, state, ilc, flow)

    u_d = (-k1 * xe + U_d) * ca.cos(alpha) * ca.cos(beta) / (ca.cos(theta_e) * ca.cos(psi_e))
    q_d = (-L(alpha) + L(theta_d) + L(theta_los) - k2 * (theta_e - theta_los)
           + ze * U * sin_diff_ratio(theta_e, theta_los))
    r_d = ca.cos(state[3]) * (-L(beta) + L(psi_d) + L(psi_los) - k3 * (psi_e - psi_los)
                              - ye * U * ca.cos(theta_e) * sin_diff_ratio(psi_e, psi_los))
    nu_d = ca.vertcat(u_d, q_d, r_d)   # Eq. 11
    V1 = 0.5 * (xe ** 2 + ye ** 2 + ze ** 2 + (theta_e - theta_los) ** 2
                + (psi_e - psi_los) ** 2)  # Eq. A1
    return {
        "eta1e": eta1e, "theta_e": theta_e, "psi_e": psi_e,
        "nu_d": nu_d, "nu_d_dot": L(nu_d),
        "theta_los": theta_los, "psi_los": psi_los, "V1": V1,
    }
