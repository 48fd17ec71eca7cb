"""The CasADi plant against an independent numpy transcription of Eqs. 1, 2, 19–21."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from auvctl import model
from auvctl.model import AUVModel
from auvctl.params import FIELDS, AUVParams, ParamSymbols, lumped

N_SAMPLES = 60


# ----------------------------------------------------------------- independent transcription
def eq1(state):
    """Eq. (1), from the paper's text."""
    x, y, z, th, ps, u, v, w, q, r = state
    return np.array([
        u * math.cos(ps) * math.cos(th) - v * math.sin(ps) + w * math.cos(ps) * math.sin(th),
        u * math.sin(ps) * math.cos(th) + v * math.cos(ps) + w * math.sin(ps) * math.sin(th),
        -u * math.sin(th) + w * math.cos(th),
        q,
        r / math.cos(th),
    ])


def eq2(state, tau, D, p: AUVParams):
    """Eq. (2) solved for [u̇, v̇, ẇ, q̇, ṙ], from the paper's text."""
    _, _, _, th, _, u, v, w, q, r = state
    t1, t2, t3 = tau
    Du, Dv, Dw, Dq, Dr = D
    udot = (p.m22 * v * r - p.m33 * w * q - p.Xu * u - p.Xuu * u * abs(u) + t1 + Du) / p.m11
    vdot = (-p.m11 * u * r - p.Yv * v - p.Yvv * v * abs(v) + Dv) / p.m22
    wdot = (p.m11 * u * q - p.Zw * w - p.Zww * w * abs(w) + Dw) / p.m33
    qdot = ((p.m33 - p.m11) * u * w - p.Mq * q - p.Mqq * q * abs(q)
            - p.restoring * math.sin(th) + t2 + Dq) / p.m55
    rdot = (-(p.m22 - p.m11) * u * v - p.Nr * r - p.Nrr * r * abs(r) + t3 + Dr) / p.m66
    return np.array([udot, vdot, wdot, qdot, rdot])


def eq20(state, nu_d_dot):
    """Eq. (20) regressors, from the paper's text."""
    _, _, _, th, _, u, v, w, q, r = state
    ud, qd, rd = nu_d_dot
    phi1 = np.array([v * r, -w * q, -u, -u * abs(u), -ud])
    phi2 = np.array([u * w, -q, -q * abs(q), -math.sin(th), -qd])
    phi3 = np.array([-u * v, -r, -r * abs(r), -rd])
    return phi1, phi2, phi3


def random_state(rng):
    return np.array([
        *rng.uniform(-500, 500, 3),
        rng.uniform(-1.2, 1.2),            # θ away from ±π/2
        rng.uniform(-4, 4),
        rng.uniform(-3, 3), *rng.uniform(-1, 1, 2), *rng.uniform(-1, 1, 2),
    ])


def random_inputs(rng):
    tau = rng.uniform([-100, -300, -300], [900, 300, 300])
    D = rng.uniform(-80, 80, 5)
    return tau, D


def random_params(rng) -> AUVParams:
    base = AUVParams.nominal()
    return base.scaled({f: float(rng.uniform(0.3, 3.0)) for f in FIELDS})


PARAM_SETS = {
    "nominal": AUVParams.nominal(),
    "scaled": random_params(np.random.default_rng(123)),
    "scaled2": random_params(np.random.default_rng(456)),
}


@pytest.fixture(scope="module", params=list(PARAM_SETS))
def plant(request):
    p = PARAM_SETS[request.param]
    return p, AUVModel(p)


# ----------------------------------------------------------------- Eqs. 1 and 2
def test_rhs_matches_eq1_eq2(plant):
    p, m = plant
    rng = np.random.default_rng(1)
    for _ in range(N_SAMPLES):
        s = random_state(rng)
        tau, D = random_inputs(rng)
        want = np.concatenate([eq1(s), eq2(s, tau, D, p)])
        got = m.rhs(s, tau, D)
        assert got.shape == (10,)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_rhs_symbolic_with_param_symbols(plant):
    """The symbolic rhs with a parameter vector symbol equals the numeric model."""
    p, m = plant
    x, tau, d, pv = ca.SX.sym("x", 10), ca.SX.sym("tau", 3), ca.SX.sym("d", 5), ca.SX.sym("p", 16)
    f = ca.Function("f", [x, tau, d, pv], [model.rhs(x, tau, d, ParamSymbols(pv))])
    rng = np.random.default_rng(2)
    for _ in range(10):
        s = random_state(rng)
        tu, D = random_inputs(rng)
        want = np.concatenate([eq1(s), eq2(s, tu, D, p)])
        np.testing.assert_allclose(f(s, tu, D, p.to_vector()).full().ravel(), want,
                                   rtol=1e-12, atol=1e-12)


def test_rhs_shape_validation():
    m = AUVModel(AUVParams.nominal())
    with pytest.raises(ValueError, match="state"):
        m.rhs(np.zeros(9), np.zeros(3), np.zeros(5))
    with pytest.raises(ValueError, match="tau"):
        m.rhs(np.zeros(10), np.zeros(2), np.zeros(5))


def test_rest_is_equilibrium():
    """At rest, level, with no inputs: nothing moves (Eq. 2 has no bias at ν = 0, θ = 0)."""
    m = AUVModel(AUVParams.nominal())
    s = np.array([3.0, -2.0, 15.0, 0.0, 1.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(m.rhs(s, np.zeros(3), np.zeros(5)), np.zeros(10))


# ----------------------------------------------------------------- regressors (Eqs. 19–21)
def test_regressor_entries_match_eq20(plant):
    _, m = plant
    rng = np.random.default_rng(3)
    for _ in range(N_SAMPLES):
        s = random_state(rng)
        nd = rng.uniform(-2, 2, 3)
        got = m.regressors(s, nd)
        for g, w, n in zip(got, eq20(s, nd), (5, 5, 4), strict=True):
            assert g.shape == (n,)
            np.testing.assert_allclose(g, w, rtol=1e-14, atol=1e-15)


def test_regressor_identity(plant):
    """φ_iᵀθ_i + τ_i + D_i = Θ_i (ν̇_i − ν̇_d,i), Θ = [θ15, θ25, θ34], ν̇ from Eq. 2."""
    p, m = plant
    th1, th2, th3 = (np.asarray(t, float) for t in lumped(p))
    Theta = np.array([th1[4], th2[4], th3[3]])
    rng = np.random.default_rng(4)
    for _ in range(N_SAMPLES):
        s = random_state(rng)
        tau, D = random_inputs(rng)
        nd = rng.uniform(-2, 2, 3)
        acc = eq2(s, tau, D, p)
        nu_dot = acc[[0, 3, 4]]           # u̇, q̇, ṙ
        D_act = D[[0, 3, 4]]               # D_u, D_q, D_r
        phi = m.regressors(s, nd)
        lhs = np.array([phi[i] @ th for i, th in enumerate((th1, th2, th3))]) + tau + D_act
        rhs = Theta * (nu_dot - nd)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-11, atol=1e-9 * np.abs(lhs).max())


def test_channel_forces_linear_in_theta():
    rng = np.random.default_rng(5)
    for _ in range(20):
        s = ca.DM(random_state(rng))
        th = [ca.DM(rng.normal(0, 100, n)) for n in (5, 5, 4)]
        thp = [ca.DM(rng.normal(0, 100, n)) for n in (5, 5, 4)]
        a, b = rng.normal(0, 3, 2)
        comb = [a * t + b * tp for t, tp in zip(th, thp, strict=True)]
        f = [float(v) for v in model.channel_forces(s, *th)]
        fp = [float(v) for v in model.channel_forces(s, *thp)]
        fc = [float(v) for v in model.channel_forces(s, *comb)]
        want = a * np.array(f) + b * np.array(fp)
        np.testing.assert_allclose(fc, want, rtol=1e-10, atol=1e-9 * np.abs(want).max())
        # zero parameters give zero force (no affine part)
        zero = [ca.DM.zeros(n) for n in (5, 5, 4)]
        assert [float(v) for v in model.channel_forces(s, *zero)] == [0.0, 0.0, 0.0]


def test_channel_forces_plus_tau_give_eq2():
    """Θ_i ν̇_i = f_i + τ_i + D_i with f_i from channel_forces at the true lumped θ."""
    p = PARAM_SETS["scaled"]
    rng = np.random.default_rng(6)
    th = [ca.DM(np.asarray(t, float)) for t in lumped(p)]
    Theta = np.array([p.m11, p.m55, p.m66])
    for _ in range(20):
        s = random_state(rng)
        tau, D = random_inputs(rng)
        f = np.array([float(v) for v in model.channel_forces(ca.DM(s), *th)])
        acc = eq2(s, tau, D, p)[[0, 3, 4]]
        np.testing.assert_allclose(f + tau + D[[0, 3, 4]], Theta * acc, rtol=1e-11,
                                   atol=1e-9)


# ----------------------------------------------------------------- RK4
def _ode(t, x):
    # ẋ1 = x2, ẋ2 = −x1 − 0.1 cos(t) x2 (time-varying, smooth); ẋ3 = cos(t) x3
    return np.array([x[1], -x[0] - 0.1 * math.cos(t) * x[1], math.cos(t) * x[2]])


def _integrate(dt, T=4.0, x0=(1.0, 0.0, 1.0)):
    x = np.array(x0)
    n = int(round(T / dt))
    for k in range(n):
        x = model.rk4(_ode, x, dt, k * dt)
    return x


def test_rk4_fourth_order():
    ref = _integrate(1e-3)
    # an exact component: x3 = exp(sin t)
    assert ref[2] == pytest.approx(math.exp(math.sin(4.0)), rel=1e-12)
    errs = [np.linalg.norm(_integrate(dt) - ref) for dt in (0.2, 0.1, 0.05)]
    for e_big, e_small in zip(errs, errs[1:], strict=False):
        ratio = e_big / e_small
        assert 13.0 < ratio < 19.0, (errs, ratio)


def test_rk4_exact_component_error_ratio():
    exact = math.exp(math.sin(4.0))
    e = [abs(_integrate(dt)[2] - exact) for dt in (0.2, 0.1, 0.05, 0.025)]
    ratios = [a / b for a, b in zip(e, e[1:], strict=False)]
    assert all(13.0 < r < 19.0 for r in ratios), ratios


def test_rk4_on_casadi_model_step():
    """rk4 with the CasADi rhs (held τ) agrees with the same step on the numpy transcription."""
    p = AUVParams.nominal()
    m = AUVModel(p)
    rng = np.random.default_rng(7)
    s = random_state(rng)
    tau, D = random_inputs(rng)
    got = model.rk4(lambda t, x: m.rhs(x, tau, D), s, 0.01, 0.0)
    want = model.rk4(lambda t, x: np.concatenate([eq1(x), eq2(x, tau, D, p)]), s, 0.01, 0.0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
