"""Adjoint (gradient) ILC on the nonlinear trial map of the belief closed loop.

a_{k+1} = a_k + β*·P·Jᵀ(w²E_k), E_k = −η_1e, a the coefficients of cubic B-splines every 2 s,
Jᵀ(·) the exact vector-Jacobian product of the whole trial by CasADi reverse mode through the
loop in chunks, β* the exact line search by forward mode; no finite differences.
"""

from __future__ import annotations

import math
import resource
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import simulator
from ..caches import Cache
from ..errors import FieldError, check_bool, check_int, check_number
from ..scenarios import Scenario
from ..simulator import LOG_ERR, N_D, N_ILC
from .base import LearningContext, LearningLaw, Trial
from .filters import check_window, ilc_input, taper
from .surrogate import estimate_disturbance

__all__ = ["GradientILC", "TrialMap"]

ALONG = ("model", "trial")


@dataclass(frozen=True)
class GradientILC(LearningLaw):
    """Adjoint (gradient) ILC on the nonlinear trial map of the belief closed loop.

    The shift is U = w·(B a): a (m × 3) coefficients of cubic B-splines on knots every
    ``knot_s`` s, w the start-up taper; the held input is ``ilc_input(U)`` (U, U̇, Ü by central
    differences, a linear map of a). One update per trial:

        a_{k+1} = a_k + β·β*·P·Jᵀ(w²·E_k),   E_k = −η_1e of trial k (Eq. 3),

    Jᵀ(·) the exact vector-Jacobian product of the whole trial (belief plant, kinematics law,
    dynamics law with its estimator, saturation) w.r.t. a, by CasADi reverse mode through the
    loop in chunks of ``chunk`` samples (states kept only at chunk boundaries); P the
    preconditioner below (identity with ``precondition=False``); β* = ⟨g, p⟩/‖w·J p‖² the exact
    line search of the linearised trial map along p = P g, J p by forward mode.

    Parameters
    ----------
    beta : float
        Multiplier > 0 on the line-search step. Default 1.
    knot_s : float
        Knot spacing of the learning grid, s (> 0). Default 2 s.
    window : tuple
        Start-up taper (t0, t1), s, as :class:`SerialILC`.
    along : {"model", "trial"}
        The trajectory the Jacobian is taken along: ``"model"`` (default) the belief plant
        alone, no disturbance; ``"trial"`` the belief plant driven by the force d̂ estimated
        from the recorded trial, which reproduces the recorded trajectory. Measured
        (helical-d1, 300 s): on ISMC both work (trial 1 / trial 0 = 0.035 model, 0.11 trial);
        on DIARC ``"trial"`` fails — the line search takes steps of ≈ 0.008 and learning
        barely moves (0.95) — while ``"model"`` gives 0.24: along the disturbed trajectory
        DIARC's local derivatives (its projection and robust terms in their active regime)
        do not describe a finite step of the shift. The consequence of ``"model"``: J is the
        sensitivity of an undisturbed loop, so the way DIARC's estimates respond to the
        shift under the real disturbance is not in it.
    chunk : int
        Samples per differentiated chunk (≥ 1). Default 500.
    precondition : bool
        Search along p = (BᵀB + εI)⁻¹·Jᵀ(w²E) (the gradient in the metric of the learned
        signal U = B·a rather than of the coefficients) instead of the raw gradient; the step
        is still the exact line search along p. Default True.
    """

    beta: float = 1.0
    knot_s: float = 2.0
    window: tuple = (10.0, 40.0)
    along: str = "model"
    chunk: int = 500
    precondition: bool = True

    name = "gradient"
    spec_options = {"ilc_window": "window"}
    summary = "adjoint ILC on the belief model's trial map (exact gradients by CasADi)"

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("beta", check_number(self.beta, "beta", "GradientILC", positive=True))
        set_("knot_s", check_number(self.knot_s, "knot_s", "GradientILC", positive=True))
        set_("window", check_window(self.window, "GradientILC"))
        if self.along not in ALONG:
            raise FieldError("along", self.along, f"allowed: {', '.join(ALONG)}",
                             "GradientILC")
        set_("chunk", check_int(self.chunk, "chunk", "GradientILC", minimum=1))
        set_("precondition", check_bool(self.precondition, "precondition", "GradientILC"))

    def start(self, context: LearningContext) -> _GradientLearner:
        return _GradientLearner(self, context)


def _bspline_basis(t: np.ndarray, h: float):
    """Sparse (n × m) cubic B-spline design matrix on uniform knots every h s covering t."""
    from scipy.interpolate import BSpline
    k = 3
    T = t[-1] + 1e-9
    nk = int(math.ceil(T / h))
    knots = np.arange(-k, nk + k + 1) * h
    return BSpline.design_matrix(t, knots, k, extrapolate=True).tocsr()


def _ridge_lu(A):
    """Sparse LU of AᵀA + εI, ε = 1e-9·max diag(AᵀA): the normal equations of a fit on the
    B-spline coefficients, regularised where the columns carry (almost) nothing."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu
    N = (A.T @ A).tocsc()
    eps = 1e-9 * float(N.diagonal().max())
    return splu((N + eps * sp.identity(N.shape[0])).tocsc())


def _gradient_operator(n: int, dt: float):
    """Sparse matrix G with G @ x == np.gradient(x, dt) (edge_order 1)."""
    import scipy.sparse as sp
    rows = np.r_[0, 0, np.repeat(np.arange(1, n - 1), 2), n - 1, n - 1]
    cols = np.r_[0, 1, np.column_stack([np.arange(0, n - 2), np.arange(2, n)]).ravel(),
                 n - 2, n - 1]
    vals = np.r_[-1.0, 1.0, np.tile([-0.5, 0.5], n - 2), -1.0, 1.0] / dt
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


class TrialMap:
    """The belief closed loop over a trial in chunks, with its reverse- and forward-mode
    derivatives w.r.t. the held ILC input (VM), differentiating the step of the belief
    :class:`~auvctl.simulator.Loop`."""

    def __init__(self, scenario: Scenario, base, chunk: int) -> None:
        from ..controllers import make
        loop = simulator.loop_for(scenario, make(base), "vm", plant="belief")
        step = loop.step
        nz, nw = step.size1_in(0), step.size1_in(3)
        z, t = ca.SX.sym("z", nz), ca.SX.sym("t")
        u, d, w = ca.SX.sym("u", N_ILC), ca.SX.sym("d", N_D), ca.SX.sym("w", nw)
        zn, log = step(z, t, ca.vertcat(u, d), w)
        g = ca.Function("g", [z, t, u, d, w], [zn, log[LOG_ERR][0:3]])
        acc = g.mapaccum("acc", chunk, [0], [0])
        Z0, T = ca.MX.sym("z0", nz), ca.MX.sym("T", 1, chunk)
        U, D, W = ca.MX.sym("U", N_ILC, chunk), ca.MX.sym("D", N_D, chunk), ca.MX.sym("W", nw)
        Zs, E = acc(Z0, T, U, D, ca.repmat(W, 1, chunk))
        self.F = ca.Function("F", [Z0, T, U, D, W], [Zs[:, -1], E])
        self.R = self.F.reverse(1)
        self.Fw = self.F.forward(1)
        self.law, self.m, self.nz = loop.law, chunk, nz

    def _inputs(self, scenario, held, d_hat):
        n, m, dt = scenario.n_steps, self.m, scenario.dt
        nn = n + (-n) % m
        U = np.zeros((N_ILC, nn))
        U[:, :n] = held.T
        D = np.zeros((N_D, nn))
        if d_hat is not None:
            D[:, :n] = d_hat.T
        T = np.arange(nn) * dt
        world = simulator.world_vector(scenario)
        z0 = simulator.carried_state(scenario, self.law)
        return n, nn, U, D, T, world, z0

    def vjp(self, scenario, held, d_hat, seed):
        """(errors (n, 3) of the belief run, λ (n, 9) = Jᵀ seed w.r.t. the held input)."""
        n, nn, U, D, T, world, z0 = self._inputs(scenario, held, d_hat)
        m = self.m
        S = np.zeros((3, nn))
        S[:, :n] = seed.T
        zs, Es, z = [], [], z0
        for k in range(0, nn, m):                       # forward: boundary states only
            zs.append(z)
            ze, E = self.F(z, T[k:k + m].reshape(1, -1), U[:, k:k + m], D[:, k:k + m], world)
            Es.append(np.asarray(E))
            z = np.asarray(ze).ravel()
        lam = np.zeros((N_ILC, nn))
        adj = np.zeros(self.nz)
        for c in range(len(zs) - 1, -1, -1):            # reverse, chunk by chunk
            k = c * m
            ze = zs[c + 1] if c + 1 < len(zs) else z
            out = self.R(zs[c], T[k:k + m].reshape(1, -1), U[:, k:k + m], D[:, k:k + m], world,
                         ze, Es[c], adj, S[:, k:k + m])
            adj = np.asarray(out[0]).ravel()
            lam[:, k:k + m] = np.asarray(out[2])
        return np.hstack(Es)[:, :n].T, lam[:, :n].T, zs

    def jvp(self, scenario, held, d_hat, dheld, zs, Es):
        """J·δ (n, 3): the change of the belief run's errors for a change δ of the input."""
        n, nn, U, D, T, world, _ = self._inputs(scenario, held, d_hat)
        m = self.m
        dU = np.zeros((N_ILC, nn))
        dU[:, :n] = dheld.T
        Es = np.hstack([Es.T, np.zeros((3, nn - n))])
        out_e = np.zeros((3, nn))
        fz = np.zeros(self.nz)
        for c, k in enumerate(range(0, nn, m)):
            ze = zs[c + 1] if c + 1 < len(zs) else zs[-1]
            out = self.Fw(zs[c], T[k:k + m].reshape(1, -1), U[:, k:k + m], D[:, k:k + m], world,
                          ze, Es[:, k:k + m], fz, np.zeros((1, m)), dU[:, k:k + m],
                          np.zeros((N_D, m)), np.zeros(world.size))
            fz = np.asarray(out[0]).ravel()
            out_e[:, k:k + m] = np.asarray(out[1])
        return out_e[:, :n].T


_MAPS = Cache("trial_maps", 4)


def _rss_mb() -> float:
    """Peak resident set size of this process so far, MB (Linux: ru_maxrss in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class _GradientLearner:
    def __init__(self, cfg: GradientILC, context: LearningContext) -> None:
        from ..controllers import make
        self.cfg, self.scenario, self.context = cfg, context.scenario, context
        sc, dt, n = context.scenario, context.dt, context.n
        key = (*simulator.loop_key(sc, make(context.base), "belief"), cfg.chunk)
        self.map = _MAPS.get(key, lambda: TrialMap(sc, context.base, cfg.chunk))
        t = np.arange(n) * dt
        self.B = _bspline_basis(t, cfg.knot_s)
        self.G = _gradient_operator(n, dt)
        self.w = taper(t, cfg.window)
        self.a = np.zeros((self.B.shape[1], 3))
        # predicted_drop: ‖w(e + β J p)‖² / ‖w e‖², the linearised prediction of the update
        self.info = {"step": [], "predicted_drop": [], "seconds": [], "peak_rss_mb": [],
                     "rss_before_mb": [], "n_coefficients": int(self.B.shape[1] * 3)}

    def shift(self, a):
        return self.w[:, None] * (self.B @ a)

    def _solve_normal(self, g):
        """(BᵀB + εI)⁻¹ g, by one sparse LU kept for the run."""
        if not hasattr(self, "_lu"):
            self._lu = _ridge_lu(self.B)
        return self._lu.solve(np.asarray(g))

    def _precondition(self, g):
        """p = (BᵀB + εI)⁻¹ g with ``precondition``, else g (plain steepest descent)."""
        return self._solve_normal(g) if self.cfg.precondition else g

    def _vjp_a(self, lam):
        lu = lam[:, 0:3] + self.G.T @ lam[:, 3:6] + self.G.T @ (self.G.T @ lam[:, 6:9])
        return self.B.T @ (self.w[:, None] * lu)

    def _resume_from(self, U: np.ndarray) -> None:
        """Coefficients of the shift a run resumes from: the least-squares fit w·(B a) ≈ U
        (the ridge fixes the coefficients the taper hides), its relative error recorded."""
        import scipy.sparse as sp
        A = (sp.diags(self.w) @ self.B).tocsc()
        self.a = _ridge_lu(A).solve(np.asarray(A.T @ np.asarray(U, dtype=float)))
        fit = self.shift(self.a)
        self.info["init_fit_error"] = float(np.linalg.norm(fit - U) /
                                            max(np.linalg.norm(U), 1e-300))

    def update(self, trial: Trial) -> np.ndarray:
        t0 = time.perf_counter()
        if not self.info["step"] and np.any(trial.shift != 0) and not np.any(self.a):
            self._resume_from(trial.shift)              # a run resumed from a shift
        self.info["rss_before_mb"].append(_rss_mb())
        sc, dt = self.scenario, self.scenario.dt
        held = self.context.held(self.shift(self.a))
        d_hat = estimate_disturbance(trial, sc) if self.cfg.along == "trial" else None
        wE = self.w[:, None] ** 2 * (-np.asarray(trial.errors)[:, 0:3])   # w²·E, Eq. (3)
        e_model, lam, zs = self.map.vjp(sc, held, d_hat, wE)
        g = self._vjp_a(lam)                                   # Jᵀ(w² E) w.r.t. a
        p = self._precondition(g)
        dheld = ilc_input(self.shift(p), dt)
        Jp = self.map.jvp(sc, held, d_hat, dheld, zs, e_model)
        beta = self.cfg.beta * float((g * p).sum() / ((self.w[:, None] * Jp) ** 2).sum())
        self.a = self.a + beta * p
        e_meas = np.asarray(trial.errors)[:, 0:3] * self.w[:, None]
        self.info["predicted_drop"].append(float(
            ((e_meas + beta * self.w[:, None] * Jp) ** 2).sum() / (e_meas ** 2).sum()))
        self.info["step"].append(beta)
        self.info["seconds"].append(time.perf_counter() - t0)
        self.info["peak_rss_mb"].append(_rss_mb())
        return self.shift(self.a)
