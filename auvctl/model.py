"""The 5-DOF underactuated AUV in CasADi: kinematics (Eq. 1) and dynamics (Eq. 2), written once.

State order everywhere: ``[x, y, z, theta, psi, u, v, w, q, r]`` (z positive down, NED);
inputs ``tau = [tau1, tau2, tau3]`` (surge thrust N, pitch and yaw torques N·m); disturbance
``D = [Du, Dv, Dw, Dq, Dr]``.

The actuated channels (surge, pitch, yaw) are written in the paper's lumped parameters θ_i
(Eq. 21), so the regressors φ_i of Eq. 20 follow by differentiation, and the plant substitutes
θ_i(params): one expression serves both.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .params import FIELDS, AUVParams, ParamSymbols, lumped

NX, NU, ND = 10, 3, 5
STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")


def kinematics(state):
    """Eq. (1): η̇ = J(η) ν for η = [x, y, z, θ, ψ], ν = [u, v, w, q, r]."""
    _, _, _, th, ps, u, v, w, q, r = (state[i] for i in range(NX))
    return ca.vertcat(
        u * ca.cos(ps) * ca.cos(th) - v * ca.sin(ps) + w * ca.cos(ps) * ca.sin(th),
        u * ca.sin(ps) * ca.cos(th) + v * ca.cos(ps) + w * ca.sin(ps) * ca.sin(th),
        -u * ca.sin(th) + w * ca.cos(th),
        q,
        r / ca.cos(th),
    )


def channel_forces(state, theta1, theta2, theta3):
    """Forces of the actuated channels of Eq. 2 without τ and D, in lumped parameters (Eq. 21).

    Returns f1, f2, f3 with Θ_i ν̇_i = f_i + τ_i + D_i, Θ = [θ15, θ25, θ34].
    """
    th = state[3]
    u, v, w, q, r = (state[i] for i in range(5, 10))
    f1 = theta1[0] * v * r - theta1[1] * w * q - theta1[2] * u - theta1[3] * u * ca.fabs(u)
    f2 = (theta2[0] * u * w - theta2[1] * q - theta2[2] * q * ca.fabs(q)
          - theta2[3] * ca.sin(th))
    f3 = -theta3[0] * u * v - theta3[1] * r - theta3[2] * r * ca.fabs(r)
    return f1, f2, f3


def accelerations(state, tau, dist, p, theta=None):
    """Eq. (2) solved for ν̇ = [u̇, v̇, ẇ, q̇, ṙ]; ``p`` is AUVParams or ParamSymbols.

    ``theta`` = (θ1, θ2, θ3) replaces the lumped parameters of the actuated channels (a
    controller's current estimates); the unactuated sway and heave always use ``p``.
    """
    u, v, w, q, r = (state[i] for i in range(5, 10))
    t1, t2, t3 = lumped(p) if theta is None else theta
    f1, f2, f3 = channel_forces(state, t1, t2, t3)
    fv = -p.m11 * u * r - p.Yv * v - p.Yvv * v * ca.fabs(v)   # Eq. 2, sway (unactuated)
    fw = p.m11 * u * q - p.Zw * w - p.Zww * w * ca.fabs(w)    # Eq. 2, heave (unactuated)
    return ca.vertcat(
        (f1 + tau[0] + dist[0]) / t1[4],
        (fv + dist[1]) / p.m22,
        (fw + dist[2]) / p.m33,
        (f2 + tau[1] + dist[3]) / t2[4],
        (f3 + tau[2] + dist[4]) / t3[3],
    )


def rhs(state, tau, dist, p, theta=None):
    """Full state derivative [Eq. 1; Eq. 2] (``theta`` as in :func:`accelerations`)."""
    return ca.vertcat(kinematics(state), accelerations(state, tau, dist, p, theta))


def regressors(state, nu_d_dot, theta_syms=None):
    """φ1, φ2, φ3 of Eq. 20 by CasADi differentiation.

    φ_i = ∂/∂θ_i [f_i(θ_i) − Θ_i ν̇_d,i], evaluated symbolically; the channels are linear in
    θ_i so the Jacobian does not depend on θ_i.
    """
    if theta_syms is None:
        theta_syms = (ca.SX.sym("th1", 5), ca.SX.sym("th2", 5), ca.SX.sym("th3", 4))
    t1, t2, t3 = theta_syms
    f1, f2, f3 = channel_forces(state, t1, t2, t3)
    out = []
    for f, th, inertia, nd in ((f1, t1, t1[4], nu_d_dot[0]), (f2, t2, t2[4], nu_d_dot[1]),
                               (f3, t3, t3[3], nu_d_dot[2])):
        out.append(ca.jacobian(f - inertia * nd, th).T)
    return out[0], out[1], out[2]


def rk4(f, x, dt, t):
    """One classical RK4 step of ẋ = f(t, x) with inputs held."""
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class AUVModel:
    """Numeric access to the symbolic model for one parameter set.

    Examples
    --------
    >>> m = AUVModel(AUVParams.nominal())
    >>> m.rhs(np.zeros(10), np.zeros(3), np.zeros(5)).shape
    (10,)
    """

    def __init__(self, params: AUVParams) -> None:
        self.params = params
        x = ca.SX.sym("state", NX)
        tau = ca.SX.sym("tau", NU)
        d = ca.SX.sym("disturbance", ND)
        pv = ca.SX.sym("params", len(FIELDS))
        nd = ca.SX.sym("nu_d_dot", 3)
        self._rhs = ca.Function("auv_rhs", [x, tau, d, pv], [rhs(x, tau, d, ParamSymbols(pv))],
                                ["state", "tau", "disturbance", "params"], ["state_dot"])
        phi = regressors(x, nd)
        self._phi = ca.Function("regressors", [x, nd], list(phi),
                                ["state", "nu_d_dot"], ["phi1", "phi2", "phi3"])
        self._pvec = params.to_vector()

    def rhs(self, state, tau, disturbance) -> np.ndarray:
        """ẋ for numpy ``state`` (10,), ``tau`` (3,), ``disturbance`` (5,); returns (10,)."""
        state = _vec(state, NX, "state")
        tau = _vec(tau, NU, "tau")
        disturbance = _vec(disturbance, ND, "disturbance")
        return self._rhs(state, tau, disturbance, self._pvec).full().ravel()

    def regressors(self, state, nu_d_dot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """φ1 (5,), φ2 (5,), φ3 (4,) of Eq. 20 at ``state`` with ν̇_d = ``nu_d_dot`` (3,)."""
        out = self._phi(_vec(state, NX, "state"), _vec(nu_d_dot, 3, "nu_d_dot"))
        return tuple(o.full().ravel() for o in out)


def _vec(a, n: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float).ravel()
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {a.shape}")
    return a
