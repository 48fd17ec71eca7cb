"""Reference trajectories: Eq. 33 (x_d block first, docs/paper.md) and Eq. 36, path angles."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from auvctl import reference
from auvctl.reference import Trajectory

C = 0.01 * math.pi
H = 1e-4  # central finite-difference step, s


@pytest.fixture(scope="module")
def combined():
    return reference.combined()


@pytest.fixture(scope="module")
def helical():
    return reference.helical()


@pytest.fixture(scope="module")
def cases(combined, helical, eq33, eq36):
    return {"combined": (combined, eq33), "helical": (helical, eq36)}


def _smooth_times(joints, n=40, seed=0, margin=0.05):
    rng = np.random.default_rng(seed)
    ts = rng.uniform(0.1, 999.9, 4 * n)
    ok = [t for t in ts if all(abs(t - j) > margin for j in joints)]
    return np.array(ok[:n])


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


# ------------------------------------------------------------------ positions
POS_TIMES = [0.0, 37.0, 99.5, 100.0, 150.0, 199.0, 250.0, 333.0, 400.0, 475.0, 512.5,
             650.0, 725.0, 800.0, 888.0, 950.0, 999.0]


@pytest.mark.parametrize("name", ["combined", "helical"])
def test_positions_match_paper(cases, name):
    traj, ref = cases[name]
    for t in POS_TIMES:
        np.testing.assert_allclose(traj.position(t), ref.pos(t), rtol=1e-12, atol=1e-10,
                                   err_msg=f"t = {t}")


def test_combined_spot_values(combined):
    """Hand-computed points of the lawn-mower path (z_d = 15 m, first leg along +x)."""
    np.testing.assert_allclose(combined.position(0.0), [0, 0, 15], atol=1e-12)
    np.testing.assert_allclose(combined.position(100.0), [150, 0, 15], atol=1e-12)
    np.testing.assert_allclose(combined.position(150.0), [200, -50, 15], atol=1e-10)
    np.testing.assert_allclose(combined.position(200.0), [150, -100, 15], atol=1e-10)
    np.testing.assert_allclose(combined.position(300.0), [0, -100, 15], atol=1e-10)
    np.testing.assert_allclose(combined.position(350.0), [-50, -150, 15], atol=1e-10)
    np.testing.assert_allclose(combined.position(400.0), [0, -200, 15], atol=1e-10)


def test_combined_is_continuous_at_joints(combined):
    for j in range(100, 1000, 100):
        left = combined.position(j - 1e-7)
        np.testing.assert_allclose(left, combined.position(float(j)), atol=1e-5,
                                   err_msg=f"jump at t = {j}")


def test_helical_spot_values(helical):
    np.testing.assert_allclose(helical.position(0.0), [0, 0, 5], atol=1e-12)
    np.testing.assert_allclose(helical.position(50.0), [50, 50, 10], atol=1e-10)
    np.testing.assert_allclose(helical.position(100.0), [0, 100, 15], atol=1e-10)


# ------------------------------------------------------------------ derivatives
@pytest.mark.parametrize("name", ["combined", "helical"])
def test_velocity_acceleration_against_paper_and_fd(cases, name):
    traj, ref = cases[name]
    ts = _smooth_times(ref.joints)
    vel, acc = traj.velocity(ts), traj.acceleration(ts)
    fd_v = (traj.position(ts + H) - traj.position(ts - H)) / (2 * H)
    fd_a = (traj.velocity(ts + H) - traj.velocity(ts - H)) / (2 * H)
    np.testing.assert_allclose(vel, fd_v, atol=1e-6)
    np.testing.assert_allclose(acc, fd_a, atol=1e-6)
    for k, t in enumerate(ts):
        np.testing.assert_allclose(vel[k], ref.vel(t), rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(acc[k], ref.acc(t), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", ["combined", "helical"])
def test_angles_and_angles_dot(cases, name):
    traj, ref = cases[name]
    ts = _smooth_times(ref.joints, seed=1)
    ang = traj.angles(ts)
    for k, t in enumerate(ts):
        want = ref.angles(t)
        assert ang[k, 0] == pytest.approx(want[0], abs=1e-12)
        assert _wrap(ang[k, 1] - want[1]) == pytest.approx(0.0, abs=1e-12)
        assert ang[k, 2] == pytest.approx(want[2], rel=1e-12)
    dang = traj.angles_dot(ts)
    ap, am = traj.angles(ts + H), traj.angles(ts - H)
    fd = (ap - am) / (2 * H)
    fd[:, 1] = _wrap(ap[:, 1] - am[:, 1]) / (2 * H)
    np.testing.assert_allclose(dang, fd, atol=1e-6)


def test_path_angle_definitions(combined, helical):
    """θ_d = atan(−ż/√(ẋ²+ẏ²)), ψ_d = atan2(ẏ, ẋ) from the library's own velocity too."""
    for traj in (combined, helical):
        ts = np.linspace(1.0, 990.0, 37)
        v = traj.velocity(ts)
        a = traj.angles(ts)
        np.testing.assert_allclose(a[:, 0], np.arctan(-v[:, 2] / np.hypot(v[:, 0], v[:, 1])),
                                   atol=1e-14)
        np.testing.assert_allclose(_wrap(a[:, 1] - np.arctan2(v[:, 1], v[:, 0])), 0, atol=1e-14)
        np.testing.assert_allclose(a[:, 2], np.linalg.norm(v, axis=1), rtol=1e-14)
        np.testing.assert_allclose(traj.theta_d(ts), a[:, 0])
        np.testing.assert_allclose(traj.psi_d(ts), a[:, 1])
        np.testing.assert_allclose(traj.U_d(ts), a[:, 2])


def test_helical_angles(helical):
    ts = np.linspace(0.0, 1000.0, 51)
    np.testing.assert_allclose(helical.U_d(ts), math.sqrt((0.5 * math.pi) ** 2 + 0.01),
                               rtol=1e-13)
    np.testing.assert_allclose(helical.theta_d(ts), math.atan(-0.1 / (0.5 * math.pi)),
                               rtol=1e-13)
    assert helical.theta_d(0.0) < 0   # descending (z down) means nose-down path
    dang = helical.angles_dot(ts)
    np.testing.assert_allclose(dang[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(dang[:, 1], C, rtol=1e-10)
    np.testing.assert_allclose(dang[:, 2], 0.0, atol=1e-12)
    assert helical.psi_d(0.0) == pytest.approx(0.0, abs=1e-15)   # ψ(0) = 0, as the vehicle


def test_combined_angles(combined):
    # straight legs: U_d = 1.5, ψ_d ∈ {0, π}; arcs: U_d = 0.5π, |ψ̇_d| = 0.01π; θ_d = 0
    legs = {50.0: 0.0, 250.0: math.pi, 450.0: 0.0, 650.0: math.pi, 850.0: 0.0}
    for t, psi in legs.items():
        a = combined.angles(t)
        assert a[2] == pytest.approx(1.5, rel=1e-13)
        assert abs(_wrap(a[1] - psi)) < 1e-12
        np.testing.assert_allclose(combined.angles_dot(t), 0.0, atol=1e-12)
    arcs = {150.0: -C, 350.0: C, 550.0: -C, 750.0: C, 950.0: -C}
    for t, rate in arcs.items():
        assert combined.U_d(t) == pytest.approx(0.5 * math.pi, rel=1e-13)
        d = combined.angles_dot(t)
        assert d[1] == pytest.approx(rate, rel=1e-10)
        assert d[0] == pytest.approx(0.0, abs=1e-14) and d[2] == pytest.approx(0.0, abs=1e-12)
    ts = np.linspace(0.0, 999.0, 200)
    np.testing.assert_allclose(combined.theta_d(ts), 0.0, atol=1e-15)
    assert combined.psi_d(0.0) == pytest.approx(0.0, abs=1e-15)


# ------------------------------------------------------------------ joints: right-sided
def test_right_sided_derivatives_at_joints(combined, eq33):
    # t = 100: the arc starting at 100 applies (ẋ = 50·0.01π, not the leg's 1.5)
    np.testing.assert_allclose(combined.velocity(100.0), [50 * C, 0, 0], atol=1e-12)
    np.testing.assert_allclose(combined.acceleration(100.0), [0, -50 * C ** 2, 0], atol=1e-12)
    # t = 200: the leg starting at 200 applies (ẋ = −1.5, no acceleration)
    np.testing.assert_allclose(combined.velocity(200.0), [-1.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(combined.acceleration(200.0), [0, 0, 0], atol=1e-12)
    # ψ̇_d at 100 is the arc's, at 200 the leg's
    assert combined.angles_dot(100.0)[1] == pytest.approx(-C, rel=1e-10)
    assert combined.angles_dot(200.0)[1] == pytest.approx(0.0, abs=1e-12)
    for j in eq33.joints:
        np.testing.assert_allclose(combined.velocity(j), eq33.vel(j), atol=1e-12,
                                   err_msg=f"t = {j}")
        np.testing.assert_allclose(combined.acceleration(j), eq33.acc(j), atol=1e-12)
        # one-sided difference from the right agrees to O(h)
        fd = (combined.position(j + 1e-5) - combined.position(j)) / 1e-5
        np.testing.assert_allclose(combined.velocity(j), fd, atol=1e-4)
        # and the left-hand branch is different wherever leg meets arc
        left = combined.velocity(j - 1e-6)
        assert np.linalg.norm(left - combined.velocity(j)) > 0.05


# ------------------------------------------------------------------ shapes
def test_shapes(combined):
    assert combined.position(10.0).shape == (3,)
    assert combined.velocity(10.0).shape == (3,)
    assert combined.acceleration(10.0).shape == (3,)
    assert combined.angles(10.0).shape == (3,)
    assert combined.angles_dot(10.0).shape == (3,)
    assert isinstance(combined.theta_d(10.0), float)
    ts = np.linspace(0, 10, 7)
    for fn in (combined.position, combined.velocity, combined.acceleration, combined.angles,
               combined.angles_dot):
        assert fn(ts).shape == (7, 3)
    assert combined.U_d(ts).shape == (7,)
    # rows of the batched call equal the scalar calls
    batch = combined.position(ts)
    for k, t in enumerate(ts):
        np.testing.assert_array_equal(batch[k], combined.position(t))


def test_expr_is_symbolic(combined):
    t = ca.SX.sym("t")
    e = combined.expr(t)
    assert e.shape == (3, 1)
    f = ca.Function("p", [t], [e])
    np.testing.assert_allclose(f(150.0).full().ravel(), combined.position(150.0), atol=1e-12)


# ------------------------------------------------------------------ validation
def test_paper_references_pass_check(combined, helical):
    combined.check()
    helical.check()


def test_check_rejects_steep_dive():
    traj = Trajectory(lambda t: (t, 0 * t, 2 * t), 50.0, name="steep")
    with pytest.raises(ValueError, match="Assumption 1"):
        traj.check()
    # a dive at 20° passes
    ok = Trajectory(lambda t: (t, 0 * t, math.tan(math.radians(20)) * t), 50.0)
    ok.check()


def test_check_rejects_zero_horizontal_speed():
    traj = Trajectory(lambda t: (0 * t + 1, 0 * t, 0.1 * t), 50.0, name="vertical")
    with pytest.raises(ValueError, match="horizontal"):
        traj.check()
    hover = Trajectory(lambda t: (0 * t, 0 * t, 0 * t + 3), 50.0, name="hover")
    with pytest.raises(ValueError):
        hover.check()


def test_trajectory_rejects_bad_functions():
    with pytest.raises(ValueError):
        Trajectory(lambda t: (t, t), 10.0)
    with pytest.raises(ValueError):
        Trajectory(lambda t: (t, t, t, t), 10.0)
    with pytest.raises(ValueError):
        Trajectory(lambda t: t, 10.0)
    def broken(t):
        raise RuntimeError("boom")

    with pytest.raises(ValueError, match="boom"):
        Trajectory(broken, 10.0)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="duration"):
            Trajectory(lambda t: (t, 0 * t, 0 * t), bad)


# --- numpy functions on the CasADi time symbol (issue 17, item 8) -------------------------

def _np_wave(t):
    return 1.5 * t, 10 * np.sin(0.01 * t) + np.sqrt(t * t + 1.0), 5.0 + np.exp(0.0 * t)


def _ca_wave(t):
    return 1.5 * t, 10 * ca.sin(0.01 * t) + ca.sqrt(t * t + 1.0), 5.0 + ca.exp(0.0 * t)


def test_numpy_functions_on_the_time_symbol_work_without_casadi_notice():
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")                 # CasADi's notice would show here
        traj = Trajectory(_np_wave, 100.0, name="np")
        expr = traj.expr(ca.SX.sym("t"))
    assert not [w for w in caught if "casadi" in str(w.message)], [str(w.message) for w in caught]
    assert expr.shape == (3, 1)
    ref = Trajectory(_ca_wave, 100.0, name="ca")
    ts = np.linspace(0.0, 100.0, 11)
    np.testing.assert_allclose(traj.position(ts), ref.position(ts), rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.angles(ts), ref.angles(ts), rtol=0, atol=1e-12)


def test_a_numpy_array_or_casadi_column_is_three_outputs():
    ts = np.array([0.0, 3.0])
    want = Trajectory(lambda t: (t, 0 * t + 2.0, 0 * t + 5.0), 10.0).position(ts)
    for f in (lambda t: np.array([t, 0 * t + 2.0, 5.0]), lambda t: ca.vertcat(t, 2.0, 5.0)):
        np.testing.assert_array_equal(Trajectory(f, 10.0).position(ts), want)


@pytest.mark.parametrize("func, why", [
    (lambda t: (t, np.polyval([0.001, 0.0], t), 5.0),
     "calls numpy.polyval on the CasADi time symbol, and CasADi has no equivalent"),
    (lambda t: (t, math.sin(0.01 * t), 5.0), "gives y_d = NaN for the CasADi time symbol"),
    (lambda t: (t, 1.0 if t > 10 else 0.0, 5.0), "use ca.if_else(condition, a, b)"),
])
def test_what_casadi_cannot_take_is_one_clear_line(func, why):
    from auvctl.errors import FieldError
    with pytest.raises(FieldError) as info:
        Trajectory(func, 10.0, name="mine")
    text = str(info.value)
    assert info.value.field == "trajectory" and why in text and "\n" not in text
    assert "FutureWarning" not in text and len(text) < 400
