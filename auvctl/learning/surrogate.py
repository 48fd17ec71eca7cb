"""The belief model as the model-based laws use it: its linearised trial map Ĉ(jω), learning
filters on the FFT grid, the force that explains a recorded trial, and the trial replayed on
the belief closed loop (the *surrogate*).

Everything here is built from the learning context (plant = belief, no disturbance) and the
recorded trials; never from the true parameters or disturbance.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .. import frequency as freq
from .. import model, simulator
from ..caches import Cache
from ..conventions import TRIMS
from ..errors import FieldError
from ..params import ParamSymbols
from ..scenarios import Scenario
from ..simulator import LOG_ERR, N_D, N_ILC
from .base import Trial
from .filters import QFilter, apply_filter, fft_grid, ilc_input, inverse_filter

__all__ = ["belief_linearization", "nominal_response", "FilterBank", "filter_bank",
           "estimate_disturbance", "Surrogate"]

_LINS = Cache("belief_linearizations", 16)


def belief_linearization(scenario: Scenario, base="diarc", trims=TRIMS) -> list:
    """Linearisations (:func:`auvctl.frequency.linearize`, ``operating="trim"``) of the
    belief closed loop at ``trims``; ``scenario`` is a learning context's (plant = belief, no
    disturbance). Cached."""
    from ..controllers import make
    key = (*simulator.loop_key(scenario, make(base)), repr(scenario.to_dict()), tuple(trims))
    return _LINS.get(key, lambda: [freq.linearize(tr, base, scenario, operating="trim")
                                   for tr in trims])


def nominal_response(lins, omega) -> np.ndarray:
    """Ĉ(jω) (nω, 3, 3): the mean over trims of the belief loop's C
    (:meth:`auvctl.frequency.Linearization.response`); ω = 0 is evaluated at 1e-6 rad/s (A
    has eigenvalues at 1: integrating controller states)."""
    omega = np.maximum(np.atleast_1d(np.asarray(omega, dtype=float)), 1e-6)
    return np.mean([lin.response(omega) for lin in lins], axis=0)


class FilterBank:
    """L = gain·Ĉ⁻¹ and Ĉ on the FFT grid of one learning context, within Q's band (L = 0
    where the two-pass Q < ``f_max_q``)."""

    def __init__(self, scenario: Scenario, base, gain, cutoff_hz: float, order: int,
                 diagonal: bool, f_max_q: float = 1e-4) -> None:
        n, dt = scenario.n_steps, scenario.dt
        pad = int(math.ceil(3.0 / (cutoff_hz * dt)))
        self.nfft, w = fft_grid(n, dt, pad)
        q = QFilter(cutoff_hz, order).response(w / (2 * np.pi), dt)
        band = q > f_max_q
        self.lins = belief_linearization(scenario, base)
        Ch = np.zeros((w.size, 3, 3), dtype=complex)
        Ch[band] = nominal_response(self.lins, w[band])
        L = np.zeros_like(Ch)
        L[band] = inverse_filter(Ch[band], gain, diagonal)
        self.C_hat, self.L, self.omega, self.band = Ch, L, w, band

    def L_apply(self, E):
        return apply_filter(E, self.L, self.nfft)

    def C_apply(self, U):
        return apply_filter(U, self.C_hat, self.nfft)


_BANKS = Cache("filter_banks", 16)


def filter_bank(scenario, base, gain, cutoff_hz, order, diagonal) -> FilterBank:
    """The cached :class:`FilterBank` of a learning context and design."""
    from ..controllers import make
    key = (*simulator.loop_key(scenario, make(base)), repr(scenario.to_dict()),
           tuple(np.broadcast_to(gain, (3,))), cutoff_hz, order, diagonal)
    return _BANKS.get(key, lambda: FilterBank(scenario, base, gain, cutoff_hz, order,
                                              diagonal))


def _force_estimator(dt: float, vehicle) -> ca.Function:
    """(x, τ, d, p) -> (ν_next, ∂ν_next/∂d) of one RK4 sample of the belief plant."""
    x = ca.SX.sym("x", 10)
    tau = ca.SX.sym("tau", 3)
    d = ca.SX.sym("d", N_D)
    pv = ca.SX.sym("p", len(vehicle.names))
    p = ParamSymbols(pv, vehicle)
    xn = model.rk4(lambda tt, xx: model.rhs(xx, tau, d, p), x, dt, 0.0)
    nu = xn[5:10]
    return ca.Function("force_est", [x, tau, d, pv], [nu, ca.jacobian(nu, d)])


def estimate_disturbance(trial: Trial, scenario: Scenario, iterations: int = 2) -> np.ndarray:
    """d̂ (n, 5): per sample, the held generalised force with which one RK4 step of the
    belief plant (Eq. 2, belief coefficients) from the recorded x_k under the recorded τ_k
    reaches the recorded velocities ν_{k+1} (Gauss-Newton, ``iterations`` steps; the last
    sample repeats the one before). Needs every sample of the trial."""
    X, tau = np.asarray(trial.state), np.asarray(trial.tau)
    n = X.shape[0]
    if n != scenario.n_steps:
        raise FieldError("trial", f"{n} samples", f"needs every sample ({scenario.n_steps})",
                         "estimate_disturbance")
    f = _force_estimator(scenario.dt, scenario.vehicle).map(n - 1)
    pv = scenario.belief.params.to_vector()
    D = np.zeros((n - 1, N_D))
    target = X[1:, 5:10]
    for _ in range(iterations):
        nu, J = f(X[:-1].T, tau[:-1].T, D.T, pv)
        nu = np.asarray(nu).T
        J = np.asarray(J).reshape(N_D, N_D, n - 1, order="F").transpose(2, 0, 1)
        D = D + np.linalg.solve(J, (target - nu)[..., None])[..., 0]
    return np.vstack([D, D[-1:]])


class Surrogate:
    """The belief closed loop driven by a recorded force d̂: a trial replayed on the model
    (the simulator's :class:`~auvctl.simulator.Loop` with ``plant="belief"``).

    ``run(U, d_hat)`` -> errors (n, 5) like ``SimResult.errors``; ``offset`` (n, 9) is added
    to the held input of every replay (the start-up blend).
    """

    def __init__(self, scenario: Scenario, base="diarc", path: str = "auto",
                 offset: np.ndarray | None = None) -> None:
        from ..controllers import make
        self.scenario, self.offset = scenario, offset
        self.loop = simulator.loop_for(scenario, make(base), path, plant="belief")
        self.law, self.step, self.path = self.loop.law, self.loop.step, self.loop.path

    def run(self, U: np.ndarray, d_hat: np.ndarray) -> np.ndarray:
        sc = self.scenario
        held = np.empty((sc.n_steps, N_ILC + N_D))
        held[:, :N_ILC] = ilc_input(U, sc.dt)
        if self.offset is not None:
            held[:, :N_ILC] += self.offset
        held[:, N_ILC:] = d_hat
        _, log = self.loop.run(sc, held)
        return np.ascontiguousarray(log[:, LOG_ERR])
