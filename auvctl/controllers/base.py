"""The shared dynamics-law interface.

A dynamics law holds gains only. Its state (integrators, estimates, covariances, filters) is
an explicit vector that the simulator carries beside the plant; the law maps
(context, state) → τ and (context, state, applied τ) → next state, one explicit step per
sample (a sampled-data controller). A fresh trial is a fresh state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass
class LawContext:
    """Symbolic quantities one sample offers every dynamics law.

    Attributes
    ----------
    t : SX
        Sample time, s.
    state : SX (10)
        Plant state [x, y, z, θ, ψ, u, v, w, q, r].
    e : SX (3)
        Velocity errors e = [u − u_d, q − q_d, r − r_d] (Eq. 18).
    nu_d, nu_d_dot : SX (3)
        Kinematics-law output and its derivative along the belief flow.
    phi : tuple of SX
        Regressors φ_i of Eq. 20 at this sample ((5), (5), (4) for the paper's vehicle; the
        vehicle model's sizes otherwise, Θ_i's entry −ν̇_d,i always last).
    theta_belief : tuple of SX
        The belief's lumped parameters θ_i (Eq. 21) — the nominal model.
    theta_lo, theta_hi : tuple of SX
        Bounds of Ω_θ (Eq. 17).
    dt : float
        Sample time, s.
    gain_inputs : SX, optional
        The gains a :class:`~auvctl.controllers.tunable.Tunable` law reads from the step's
        ``world`` input (None for every other law).
    """

    t: Any
    state: Any
    e: Any
    nu_d: Any
    nu_d_dot: Any
    phi: tuple
    theta_belief: tuple
    theta_lo: tuple
    theta_hi: tuple
    dt: float
    gain_inputs: Any = None




def robust_bound(phi, lo, hi, D_max, dc_max):
    """h_i of Eq. 27: |φ_i|ᵀ|θ_imax − θ_imin| + |D_imax| + d_cimax."""
    return ca.dot(ca.fabs(phi), ca.fabs(hi - lo)) + abs(D_max) + dc_max


class DynamicsLaw:
    """Base class: subclasses define ``name``, ``state_size``, ``initial_state``,
    ``control``, ``update`` and may define ``unpack`` for logged internals."""

    name = "base"

    def state_size(self) -> int:
        raise NotImplementedError

    def for_vehicle(self, vehicle) -> DynamicsLaw:
        """This law sized for ``vehicle``'s θ_i (:mod:`auvctl.vehicle`); the simulator calls
        it before building a loop. Laws whose state does not depend on the sizes return self."""
        return self

    def initial_state(self, belief) -> np.ndarray:
        raise NotImplementedError

    def model_theta(self, c, theta_belief):
        """Lumped (θ1, θ2, θ3) of the model this law compensates with; used for the belief
        flow of the algebraic loop (see auvctl.guidance). Default: the fixed belief."""
        return theta_belief

    def control(self, ctx: LawContext, c):
        """Commanded τ (3×1) before saturation."""
        raise NotImplementedError

    def update(self, ctx: LawContext, c, tau):
        """Controller state at the next sample, given the applied (saturated) τ."""
        raise NotImplementedError

    def log(self, c):
        """Internals worth recording each sample (SX column); empty by default."""
        return ca.SX(0, 1)

    def unpack(self, log: np.ndarray) -> dict:
        """Named internals from the (n_steps, n_log) history of :meth:`log`."""
        return {}

    def to_dict(self) -> dict:
        raise NotImplementedError
