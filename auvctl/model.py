"""The 5-DOF underactuated AUV in CasADi: kinematics (Eq. 1) and dynamics (Eq. 2), written once.

State order everywhere: ``[x, y, z, theta, psi, u, v, w, q, r]`` (z positive down, NED);
inputs ``tau = [tau1, tau2, tau3]`` (surge thrust N, pitch and yaw torques N·m); disturbance
``D = [Du, Dv, Dw, Dq, Dr]``.

The equations of motion are the vehicle model's (:mod:`auvctl.vehicle`; the paper's vehicle,
:mod:`auvctl.vehicles.paper`, by default): its actuated channels are written in lumped
parameters θ_i (Eq. 21), so the regressors φ_i of Eq. 20 follow by differentiation, and the
plant substitutes θ_i(params): one expression serves both.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .errors import FieldError
from .params import AUVParams, ParamSymbols
from .vehicle import CHANNELS, NX, STATE_NAMES, State, Values
from .vehicles import PAPER

NU, ND = 3, 5
NU_INDEX = (5, 8, 9)    # u, q, r in the plant state: the actuated velocities
__all__ = ["NX", "NU", "ND", "NU_INDEX", "STATE_NAMES", "kinematics", "accelerations", "rhs",
           "regressors", "channel_forces", "rk4", "AUVModel"]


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


def _column(theta):
    return theta if isinstance(theta, (ca.SX, ca.MX, ca.DM)) else ca.vertcat(*theta)


def channel_forces(state, theta1, theta2, theta3, vehicle=None) -> tuple:
    """f_i of each actuated channel (Eq. 2 without τ and D) from its lumped θ_i (Eq. 21).

    Returns (f1, f2, f3) with Θ_i ν̇_i = f_i + τ_i + D_i, Θ_i the last entry of θ_i.
    """
    vehicle = PAPER if vehicle is None else vehicle
    return tuple(vehicle.channel_force(i)(state, _column(th))
                 for i, th in enumerate((theta1, theta2, theta3)))


def accelerations(state, tau, dist, p, theta=None):
    """Eq. (2) solved for ν̇ = [u̇, v̇, ẇ, q̇, ṙ]; ``p`` is AUVParams or ParamSymbols.

    The equations are the vehicle's (``p.vehicle``, :mod:`auvctl.vehicle`). ``theta`` =
    (θ1, θ2, θ3) replaces the lumped parameters of the actuated channels (a controller's
    current estimates); the unactuated sway and heave always use ``p``.
    """
    vehicle = p.vehicle
    values = vehicle.values(p)
    f = dict(vehicle.forces(State(state), Values(values)))
    inertia = {c: values[vehicle.inertia[c]] for c in CHANNELS}
    if theta is not None:
        forces = channel_forces(state, *theta, vehicle=vehicle)
        for c, fc, th in zip(vehicle.actuated, forces, theta, strict=True):
            f[c] = fc
            inertia[c] = _column(th)[-1]
    # Θ ν̇ = f + τ + D, summed left to right in every channel
    total = {"surge": f["surge"] + tau[0] + dist[0], "sway": f["sway"] + dist[1],
             "heave": f["heave"] + dist[2], "pitch": f["pitch"] + tau[1] + dist[3],
             "yaw": f["yaw"] + tau[2] + dist[4]}
    return ca.vertcat(*[total[c] / inertia[c] for c in CHANNELS])


def rhs(state, tau, dist, p, theta=None):
    """Full state derivative [Eq. 1; Eq. 2] (``theta`` as in :func:`accelerations`)."""
    return ca.vertcat(kinematics(state), accelerations(state, tau, dist, p, theta))


def regressors(state, nu_d_dot, vehicle=None):
    """φ1, φ2, φ3 of Eq. 20, derived by CasADi from the vehicle's equations.

    φ_i = ∂/∂θ_i [f_i(θ_i) − Θ_i ν̇_d,i] (:mod:`auvctl.vehicle`); the channels are linear in
    θ_i, so the Jacobian does not depend on θ_i.
    """
    return (PAPER if vehicle is None else vehicle).regressors(state, nu_d_dot)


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
        vehicle = params.vehicle
        x = ca.SX.sym("state", NX)
        tau = ca.SX.sym("tau", NU)
        d = ca.SX.sym("disturbance", ND)
        pv = ca.SX.sym("params", len(vehicle.names))
        nd = ca.SX.sym("nu_d_dot", 3)
        self._rhs = ca.Function("auv_rhs", [x, tau, d, pv],
                                [rhs(x, tau, d, ParamSymbols(pv, vehicle))],
                                ["state", "tau", "disturbance", "params"], ["state_dot"])
        phi = regressors(x, nd, vehicle)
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
        """φ1, φ2, φ3 at ``state`` with ν̇_d = ``nu_d_dot`` (3,); (5,), (5,), (4,) for the
        paper's vehicle (Eq. 20)."""
        out = self._phi(_vec(state, NX, "state"), _vec(nu_d_dot, 3, "nu_d_dot"))
        return tuple(o.full().ravel() for o in out)


def _vec(a, n: int, name: str) -> np.ndarray:
    try:
        flat = np.asarray(a, dtype=float).ravel()
    except (TypeError, ValueError):
        raise FieldError(name, a, f"must be {n} numbers", "AUVModel") from None
    if flat.shape != (n,):
        raise FieldError(name, a, f"must have {n} entries, got shape {flat.shape}", "AUVModel")
    return flat
