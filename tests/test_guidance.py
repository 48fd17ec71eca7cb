"""Serret–Frenet errors (Eq. 5, 9), FFC-LOS (Eq. 13), the kinematics law (Eq. 11) and V̇1 (B)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from auvctl import guidance, model, reference
from auvctl.guidance import KinematicsGains
from auvctl.params import AUVParams, ParamSymbols, make_belief

finite = dict(allow_nan=False, allow_infinity=False)


# ------------------------------------------------------------------ CasADi functions, built once
@pytest.fixture(scope="module")
def sdr():
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = guidance.sin_diff_ratio(a, b)
    return ca.Function("sdr", [a, b], [f, ca.jacobian(f, a)], ["a", "b"], ["f", "df_da"])


@pytest.fixture(scope="module")
def wrap_f():
    a = ca.SX.sym("a")
    w = guidance.wrap(a)
    return ca.Function("wrap", [a], [w, ca.jacobian(w, a)], ["a"], ["w", "dw"])


@pytest.fixture(scope="module")
def rot_f():
    th, ps = ca.SX.sym("th"), ca.SX.sym("ps")
    return ca.Function("R", [th, ps], [guidance.rotation_F(th, ps)], ["theta_d", "psi_d"], ["R"])


def _path_errors_fn(traj):
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 10)
    e, te, pe, (thd, psd, Ud) = guidance.path_errors(t, x, traj)
    return ca.Function("pe", [t, x], [e, te, pe, thd, psd, Ud], ["t", "state"],
                       ["eta1e", "theta_e", "psi_e", "theta_d", "psi_d", "U_d"])


@pytest.fixture(scope="module")
def trajectories(eq33, eq36):
    out = {}
    for traj, ref in ((reference.combined(), eq33), (reference.helical(), eq36)):
        out[traj.name] = (traj, ref, _path_errors_fn(traj))
    return out


def sv(f, *args):
    return float(f(*args)[0])


# ------------------------------------------------------------------ Eq. 12: sin difference ratio
angles = st.floats(min_value=-10.0, max_value=10.0, **finite)


def test_sin_diff_ratio_limit(sdr):
    rng = np.random.default_rng(0)
    for a in rng.uniform(-6, 6, 20):
        assert sv(sdr, a, a) == pytest.approx(math.cos(a), abs=1e-15)
        assert math.isfinite(float(sdr(a, a)[1]))
        for k in range(1, 13):
            for sgn in (1, -1):
                d = sgn * 10.0 ** -k
                err = abs(sv(sdr, a, a + d) - math.cos(a))
                assert err <= abs(d) / 2 + d * d / 6 + 1e-15, (a, d, err)


@given(a=angles, b=angles)
def test_sin_diff_ratio_away_from_diagonal(sdr, a, b):
    assume(abs(a - b) >= 1e-2)
    want = (math.sin(a) - math.sin(b)) / (a - b)
    assert sv(sdr, a, b) == pytest.approx(want, rel=1e-9, abs=1e-12)


def _taylor_ratio(b, d):
    """(sin(b+d) − sin b)/d by Taylor in d, and its derivative in d (for |d| ≤ 1e-2)."""
    sb, cb = math.sin(b), math.cos(b)
    f = cb - sb * d / 2 - cb * d**2 / 6 + sb * d**3 / 24 + cb * d**4 / 120
    df = -sb / 2 - cb * d / 3 + sb * d**2 / 8 + cb * d**3 / 30
    return f, df


def test_sin_diff_ratio_smooth_across_diagonal(sdr):
    """Value and derivative in a are continuous through a = b and the series switch."""
    delta = 1e-6
    for b in (-2.5, -0.3, 0.0, 0.7, 1.9):
        ds = np.linspace(-6e-3, 6e-3, 241)
        fd = []
        for d in ds:
            a = b + d
            f, df = _taylor_ratio(b, d)
            assert sv(sdr, a, b) == pytest.approx(f, abs=1e-12)
            g = (sv(sdr, a + delta, b) - sv(sdr, a - delta, b)) / (2 * delta)
            assert g == pytest.approx(df, abs=1e-8), (b, d)
            assert float(sdr(a, b)[1]) == pytest.approx(df, abs=1e-10)
            fd.append(g)
        # no kink: the FD derivative's increments vary smoothly from sample to sample
        assert np.max(np.abs(np.diff(fd, 2))) < 1e-8


# ------------------------------------------------------------------ wrap
def _np_wrap(a):
    """numpy wrapping to (−π, π]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


@given(a=st.floats(min_value=-1e4, max_value=1e4, **finite))
def test_wrap_against_numpy(wrap_f, a):
    w, dw = (float(v) for v in wrap_f(a))
    assert -math.pi <= w <= math.pi
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-10          # differs from a by a multiple of 2π
    ref = float(_np_wrap(a))
    if abs(abs(ref) - math.pi) > 1e-8:
        assert w == pytest.approx(ref, abs=1e-9)
    assert dw == pytest.approx(1.0, abs=1e-12)


def test_wrap_fixed_points(wrap_f):
    for a in (0.0, 1.0, -1.0, 3.0, -3.0, math.pi):
        assert float(wrap_f(a)[0]) == pytest.approx(a, abs=1e-15)
    assert float(wrap_f(3 * math.pi / 2)[0]) == pytest.approx(-math.pi / 2, abs=1e-14)
    assert float(wrap_f(-3 * math.pi / 2)[0]) == pytest.approx(math.pi / 2, abs=1e-14)


# ------------------------------------------------------------------ Eq. 5 rotation
def R_eq5(th, ps):
    """The rotation matrix of Eq. 5, from the paper's text."""
    ct, s_t, cp, sp = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    return np.array([[cp * ct, -sp, cp * s_t],
                     [sp * ct, cp, sp * s_t],
                     [-s_t, 0.0, ct]])


@given(th=st.floats(min_value=-math.pi / 2, max_value=math.pi / 2, **finite),
       ps=st.floats(min_value=-2 * math.pi, max_value=2 * math.pi, **finite),
       v=st.lists(st.floats(min_value=-1e3, max_value=1e3, **finite), min_size=3, max_size=3))
def test_rotation_orthonormal_round_trip(rot_f, th, ps, v):
    R = rot_f(th, ps).full()
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
    v = np.array(v)
    np.testing.assert_allclose(R.T @ (R @ v), v, atol=1e-11)
    np.testing.assert_allclose(R, R_eq5(th, ps), atol=1e-15)
    # first column: the unit tangent of a path with pitch θ (z down) and heading ψ
    np.testing.assert_allclose(R[:, 0], [math.cos(ps) * math.cos(th),
                                         math.sin(ps) * math.cos(th), -math.sin(th)], atol=1e-15)


# ------------------------------------------------------------------ Eq. 5 and Eq. 9
def _random_state(rng, ref, t):
    pos = ref.pos(t) + rng.normal(0, 3, 3)
    psi_d = ref.angles(t)[1]
    return np.array([*pos, rng.uniform(-0.4, 0.4), psi_d + rng.uniform(-1.5, 1.5),
                     rng.uniform(0.2, 3.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                     rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)])


@pytest.mark.parametrize("name", ["combined", "helical"])
def test_path_errors_match_eq5_eq9(trajectories, name):
    traj, ref, f = trajectories[name]
    rng = np.random.default_rng(1)
    for t in rng.uniform(0, 999, 40):
        s = _random_state(rng, ref, t)
        e, te, pe, thd, psd, Ud = (o.full().ravel() for o in f(t, s))
        th_d, ps_d, U_d = ref.angles(t)
        R = R_eq5(th_d, ps_d)
        eta1e = R.T @ (s[0:3] - ref.pos(t))
        u, v, w = s[5:8]
        alpha = math.atan(-w / u)
        beta = math.atan(v / math.sqrt(u * u + w * w))
        theta_e = s[3] + alpha - th_d
        psi_e = float(_np_wrap(s[4] + beta - ps_d))
        np.testing.assert_allclose(e, eta1e, atol=1e-9)
        assert te[0] == pytest.approx(theta_e, abs=1e-12)
        assert -math.pi <= pe[0] <= math.pi
        assert float(_np_wrap(pe[0] - psi_e)) == pytest.approx(0.0, abs=1e-12)
        assert thd[0] == pytest.approx(th_d, abs=1e-12)
        assert float(_np_wrap(psd[0] - ps_d)) == pytest.approx(0.0, abs=1e-12)
        assert Ud[0] == pytest.approx(U_d, rel=1e-12)


def test_path_errors_psi_e_is_wrapped(trajectories):
    traj, ref, f = trajectories["combined"]
    t = 50.0  # ψ_d = 0
    s = np.array([*ref.pos(t), 0.0, 2 * math.pi + 0.25, 1.0, 0, 0, 0, 0])
    assert float(f(t, s)[2]) == pytest.approx(0.25, abs=1e-12)
    s[4] = math.pi + 0.5
    assert float(f(t, s)[2]) == pytest.approx(-math.pi + 0.5, abs=1e-12)


def test_kinematics_gains_validated():
    with pytest.raises(ValueError, match="k1"):
        KinematicsGains(k1=0.0)
    with pytest.raises(ValueError, match="delta_y"):
        KinematicsGains(delta_y=math.nan)


# ------------------------------------------------------------------ Appendix B: V̇1
GAINS = KinematicsGains()


@pytest.fixture(scope="module")
def v1_law():
    """kinematics_law on the combined path (θ_d = 0) and V̇1 along the same belief flow."""
    traj = reference.combined()
    belief = make_belief(AUVParams.nominal(), "paper").params
    bp = ParamSymbols(ca.DM(belief.to_vector()))
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 10)
    ilc, tau = ca.SX.sym("ilc", 9), ca.SX.sym("tau_prev", 3)
    kin = guidance.kinematics_law(t, x, ilc, bp, tau, traj, GAINS)
    flow = model.rhs(x, tau, ca.DM.zeros(5), bp)
    L = guidance.LieDerivative(t, x, ilc, flow)
    V1dot = L(kin["V1"])
    return ca.Function(
        "v1", [t, x, ilc, tau],
        [kin["nu_d"], V1dot, kin["V1"], kin["eta1e"], kin["theta_e"], kin["psi_e"],
         kin["theta_los"], kin["psi_los"]],
        ["t", "state", "ilc", "tau_prev"],
        ["nu_d", "V1dot", "V1", "eta1e", "theta_e", "psi_e", "theta_los", "psi_los"])


def _fixed_point(f, t, s, ilc, tau, iters=300):
    """u, q, r ← ν_d until they stop moving (the kinematics law contracts here)."""
    s = s.copy()
    for _ in range(iters):
        nu_d = f(t, s, ilc, tau)[0].full().ravel()
        new = s.copy()
        new[[5, 8, 9]] = nu_d
        step = np.max(np.abs(new - s))
        s = new
        if step < 1e-14:
            return s, True
    return s, bool(step < 1e-11)


def _psi_d_dot(ref, t):
    v, a = ref.vel(t), ref.acc(t)
    return (v[0] * a[1] - v[1] * a[0]) / (v[0] ** 2 + v[1] ** 2)


def _evaluate(f, t, s, ilc, tau):
    out = [o.full().ravel() for o in f(t, s, ilc, tau)]
    _, V1dot, V1, eta1e, te, pe, tl, pl = out
    xp, yp, zp = eta1e - ilc[:3]
    # Eq. 13 (own transcription) against the library's LOS angles
    th_los = math.atan(zp / GAINS.delta_z)
    ps_los = math.atan(-yp / GAINS.delta_y)
    assert tl[0] == pytest.approx(th_los, abs=1e-13)
    assert pl[0] == pytest.approx(ps_los, abs=1e-13)
    # Eq. A1
    V1_want = 0.5 * (xp**2 + yp**2 + zp**2 + (te[0] - th_los) ** 2 + (pe[0] - ps_los) ** 2)
    assert V1[0] == pytest.approx(V1_want, rel=1e-12)
    U = math.sqrt(s[5] ** 2 + s[6] ** 2 + s[7] ** 2)
    A2 = (-GAINS.k1 * xp**2 - GAINS.k2 * (te[0] - th_los) ** 2
          - GAINS.k3 * (pe[0] - ps_los) ** 2
          + yp * U * math.cos(te[0]) * math.sin(ps_los) - zp * U * math.sin(th_los))
    return V1dot[0], A2, np.array([xp, yp, zp])


def _v1_samples(eq33, seed, n):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        t = rng.uniform(0.5, 999.5)
        if min(abs(t - j) for j in eq33.joints) < 0.5:
            continue
        pos = eq33.pos(t) + rng.normal(0, 2.0, 3)
        s = np.array([*pos, rng.uniform(-0.3, 0.3), eq33.angles(t)[1] + rng.uniform(-0.6, 0.6),
                      1.0, 0.0, rng.uniform(-0.2, 0.2), 0.0, 0.0])
        tau = rng.uniform([0.0, -100.0, -100.0], [600.0, 100.0, 100.0])
        eta_ilc = rng.normal(0, 1.5, 3)
        yield rng, t, s, eta_ilc, tau


def test_v1dot_equals_A2_with_fixed_ilc_offset(v1_law, eq33):
    """ν = ν_d, v = 0, θ_d = 0: V̇1 = Eq. A2 ≤ 0.

    The ILC offset is held fixed in {I} (its {F}-frame derivative is S_Fᵀη_ILC), which is what
    Eq. 10's term S_Fᵀ(η_1e − η_ILC) assumes; on the straight legs (ψ̇_d = 0) that is simply zero
    ILC derivatives.
    """
    checked = 0
    for _rng, t, s, eta_ilc, tau in _v1_samples(eq33, seed=2, n=40):
        r = _psi_d_dot(eq33, t)
        eta_dot = np.array([r * eta_ilc[1], -r * eta_ilc[0], 0.0])   # S_Fᵀ η_ILC, θ_d = 0
        ilc = np.concatenate([eta_ilc, eta_dot, np.zeros(3)])
        s, ok = _fixed_point(v1_law, t, s, ilc, tau)
        if not ok:
            continue
        V1dot, A2, _ = _evaluate(v1_law, t, s, ilc, tau)
        assert V1dot == pytest.approx(A2, abs=1e-10, rel=1e-10), t
        assert V1dot <= 1e-12
        checked += 1
    assert checked >= 25


def test_v1dot_equals_A2_zero_ilc_derivatives_on_legs_or_zero_offset(v1_law, eq33):
    """Zero ILC derivatives: V̇1 = A2 wherever ψ̇_d = 0 (legs), and everywhere when η_ILC = 0."""
    checked = 0
    for _rng, t, s, eta_ilc, tau in _v1_samples(eq33, seed=3, n=40):
        if _psi_d_dot(eq33, t) != 0.0:
            eta_ilc = np.zeros(3)
        ilc = np.concatenate([eta_ilc, np.zeros(6)])
        s, ok = _fixed_point(v1_law, t, s, ilc, tau)
        if not ok:
            continue
        V1dot, A2, _ = _evaluate(v1_law, t, s, ilc, tau)
        assert V1dot == pytest.approx(A2, abs=1e-10, rel=1e-10), t
        assert V1dot <= 1e-12
        checked += 1
    assert checked >= 25


def test_v1dot_general_ilc_derivatives(v1_law, eq33):
    """Any held η_ILC, η̇_ILC: V̇1 = A2 + η'ᵀ(S_Fᵀη_ILC − η̇_ILC) (exact d/dt of Eq. 5)."""
    checked = 0
    for rng, t, s, eta_ilc, tau in _v1_samples(eq33, seed=4, n=40):
        eta_dot = rng.normal(0, 0.05, 3)
        ilc = np.concatenate([eta_ilc, eta_dot, rng.normal(0, 0.01, 3)])
        s, ok = _fixed_point(v1_law, t, s, ilc, tau)
        if not ok:
            continue
        V1dot, A2, eta_p = _evaluate(v1_law, t, s, ilc, tau)
        r = _psi_d_dot(eq33, t)
        extra = eta_p @ (np.array([r * eta_ilc[1], -r * eta_ilc[0], 0.0]) - eta_dot)
        assert V1dot == pytest.approx(A2 + extra, abs=1e-10, rel=1e-10), t
        checked += 1
    assert checked >= 25


def test_v1dot_identity_needs_nu_equal_nu_d(v1_law, eq33):
    """Sanity: off the fixed point (u ≠ u_d) the A2 identity does not hold."""
    for _rng, t, s, _eta, tau in _v1_samples(eq33, seed=5, n=5):
        ilc = np.zeros(9)
        s, ok = _fixed_point(v1_law, t, s, ilc, tau)
        assert ok
        s[5] += 0.2
        V1dot, A2, _ = _evaluate(v1_law, t, s, ilc, tau)
        assert abs(V1dot - A2) > 1e-4


def test_kinematics_law_on_path(v1_law, eq33):
    """On the path, aligned, v = w = 0, no ILC: u_d = U_d, q_d = 0, and r_d = ψ̇_d − β̇.

    The turn makes the vehicle sideslip: v̇ = −m11·u·r/m22 (Eq. 2, belief model, D = 0), so
    β̇ = v̇/u and the fixed point of r = r_d is r = ψ̇_d·m22/(m22 − m11).
    """
    b = make_belief(AUVParams.nominal(), "paper").params
    for t in (50.0, 150.0, 250.0, 350.0):
        psi_d = eq33.angles(t)[1]
        s = np.array([*eq33.pos(t), 0.0, psi_d, 1.0, 0, 0, 0, 0])
        s, ok = _fixed_point(v1_law, t, s, np.zeros(9), np.zeros(3))
        assert ok
        nu_d = v1_law(t, s, np.zeros(9), np.zeros(3))[0].full().ravel()
        r_want = _psi_d_dot(eq33, t) * b.m22 / (b.m22 - b.m11)
        np.testing.assert_allclose(nu_d, [eq33.angles(t)[2], 0.0, r_want], atol=1e-10)
        assert float(v1_law(t, s, np.zeros(9), np.zeros(3))[1]) == pytest.approx(0, abs=1e-12)


# ------------------------------------------------------------------ exact derivatives of ν_d
@pytest.fixture(scope="module")
def nu_d_law():
    belief = make_belief(AUVParams.nominal(), "paper").params
    bp = ParamSymbols(ca.DM(belief.to_vector()))
    out = {}
    for traj in (reference.combined(), reference.helical()):
        t, x = ca.SX.sym("t"), ca.SX.sym("x", 10)
        ilc, tau = ca.SX.sym("ilc", 9), ca.SX.sym("tau_prev", 3)
        kin = guidance.kinematics_law(t, x, ilc, bp, tau, traj, GAINS)
        out[traj.name] = ca.Function("nu", [t, x, ilc, tau], [kin["nu_d"], kin["nu_d_dot"]],
                                     ["t", "state", "ilc", "tau_prev"], ["nu_d", "nu_d_dot"])
    return belief, out


def _ilc_at(dt, e0, e1, e2):
    """Held ILC inputs advanced by dt with η̈_ILC constant."""
    return np.concatenate([e0 + e1 * dt + 0.5 * e2 * dt**2, e1 + e2 * dt, e2])


def _belief_step(plant, s0, tau, t0, dt):
    """One RK4 step of the belief flow (τ held, D = 0); dt may be negative."""
    return model.rk4(lambda _t, x: plant.rhs(x, tau, np.zeros(5)), s0, dt, t0)


@pytest.mark.parametrize("name", ["combined", "helical"])
def test_nu_d_dot_is_derivative_along_belief_flow(nu_d_law, eq33, eq36, name):
    """ν̇_d equals the central difference of ν_d along the belief flow (τ held, D = 0) with the
    ILC inputs advancing by their held derivatives (η̈_ILC constant)."""
    belief, laws = nu_d_law
    f = laws[name]
    ref = {"combined": eq33, "helical": eq36}[name]
    plant = model.AUVModel(belief)
    rng = np.random.default_rng(6)
    h = 1e-4
    checked = 0
    while checked < 8:
        t0 = rng.uniform(1.0, 999.0)
        if ref.joints and min(abs(t0 - j) for j in ref.joints) < 0.01:
            continue
        s0 = np.array([*(ref.pos(t0) + rng.normal(0, 2, 3)), rng.uniform(-0.2, 0.2),
                       ref.angles(t0)[1] + rng.uniform(-0.5, 0.5), rng.uniform(0.5, 2.0),
                       rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1),
                       rng.uniform(-0.1, 0.1)])
        tau = rng.uniform([0.0, -50.0, -50.0], [400.0, 50.0, 50.0])
        e0, e1, e2 = rng.normal(0, 1, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.01, 3)

        ilc = [_ilc_at(dt, e0, e1, e2) for dt in (h, -h, 0.0)]
        states = [_belief_step(plant, s0, tau, t0, dt) for dt in (h, -h)]
        nu_p = f(t0 + h, states[0], ilc[0], tau)[0].full().ravel()
        nu_m = f(t0 - h, states[1], ilc[1], tau)[0].full().ravel()
        fd = (nu_p - nu_m) / (2 * h)
        exact = f(t0, s0, ilc[2], tau)[1].full().ravel()
        np.testing.assert_allclose(exact, fd, rtol=1e-5, atol=1e-6, err_msg=f"t = {t0}")
        checked += 1
