"""Closed loop: saturation, the NaN stop, recorded violations, boundedness, determinism."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import auvctl
from auvctl import Limits, Scenario, SimulationError, simulate
from auvctl.metrics import errors_in_units
from auvctl.simulator import saturate


def short(traj="helical", dist=1, duration=20.0, **kw):
    return Scenario.paper(traj, disturbance=dist, duration=duration, **kw)


@pytest.mark.parametrize("controller", ["ismc", "diarc"])
def test_saturation_holds_and_binds(controller):
    lim = Limits(tau_max=(60.0, 5.0, 5.0))
    r = simulate(short(limits=lim), controller)
    tau = r.tau
    assert tau[:, 0].min() >= 0.0 and tau[:, 0].max() <= 60.0
    assert np.abs(tau[:, 1]).max() <= 5.0 and np.abs(tau[:, 2]).max() <= 5.0
    # the limits are tight enough to bind somewhere (so the test can fail)
    assert np.isclose(tau[:, 0], 60.0).any()
    assert np.isclose(np.abs(tau[:, 2]), 5.0).any()


def test_nan_stops_run_with_time_and_state():
    def bad(t, nu, params):
        return ca.if_else(t > 1.0, float("nan"), 0.0), 0, 0, 0, 0

    with pytest.raises(SimulationError) as exc:
        simulate(short(dist=bad, duration=5.0), "ismc")
    msg = str(exc.value)
    assert "t = 1.0" in msg and "x=" in msg and "Likely cause" in msg


def test_violations_recorded_and_strict_raises():
    lim = Limits(qr_max=0.01)
    r = simulate(short(limits=lim), "ismc")
    v = r.violations["r"]
    assert v["count"] > 0 and 0.0 <= v["first_t"] < 20.0
    assert r.violations["pitch"]["count"] == 0
    with pytest.raises(SimulationError, match="bound on"):
        simulate(short(limits=lim), "ismc", strict=True)


@pytest.mark.parametrize("traj,dist", [("combined", 1), ("combined", 2), ("helical", 1),
                                       ("helical", 2)])
@pytest.mark.parametrize("controller", ["ismc", "diarc"])
def test_closed_loop_bounded_on_paper_cases(traj, dist, controller):
    r = simulate(Scenario.paper(traj, disturbance=dist, duration=150.0), controller)
    assert np.isfinite(r.state).all()
    late = r.t >= 100.0
    e = errors_in_units(r.errors[late])
    assert np.abs(e[:, 0:3]).max() < 1.0          # metres
    assert np.abs(e[:, 3:5]).max() < 15.0         # degrees
    assert r.violations["pitch"]["count"] == 0
    assert r.metrics is not None and r.metrics.total_mae < 5.0


def test_repeat_is_bit_identical():
    sc = short(duration=10.0)
    a, b = simulate(sc, "diarc"), simulate(sc, "diarc")
    assert np.array_equal(a.state, b.state) and np.array_equal(a.tau, b.tau)


def test_result_shapes_and_time_grid():
    sc = short(duration=3.0)
    r = simulate(sc, "diarc")
    n = sc.n_steps
    assert r.t.shape == (n,) and r.state.shape == (n, 10) and r.tau.shape == (n, 3)
    assert r.errors.shape == (n, 5) and r.nu_d.shape == (n, 3)
    assert np.allclose(np.diff(r.t), sc.dt)
    assert r.internals["theta_hat1"].shape == (n, 5)
    assert r.metrics is None            # no sample with t >= 100 s
    assert np.allclose(r.state[0], sc.x0)


def test_ilc_input_shape_is_checked():
    sc = short(duration=1.0)
    with pytest.raises(ValueError, match="ilc input must have shape"):
        simulate(sc, "ismc", ilc=np.zeros((5, 9)))


def test_constant_ilc_shift_moves_the_vehicle():
    """A constant cross-track shift h_ILC moves the converged path by that amount (Eq. 5)."""
    sc = Scenario.paper("combined", disturbance=None, deviation="none", duration=80.0)
    ilc = np.zeros((sc.n_steps, 9))
    ilc[:, 1] = 0.5
    r = simulate(sc, "ismc", ilc=ilc)
    late = (r.t > 60) & (r.t < 80)            # straight first leg
    assert np.allclose(r.errors[late, 1], 0.5, atol=0.02)


def test_unknown_controller_is_rejected():
    with pytest.raises(ValueError, match="controller must be one of"):
        simulate(short(duration=1.0), "pid")


def test_public_api_controller_object():
    g = auvctl.DIARCGains(k=(4.0, 90.0, 12.5))
    r = simulate(short(duration=2.0), auvctl.DIARC(g))
    assert r.controller == "diarc" and r.info["controller"]["gains"]["k"][0] == 4.0




finite = st.floats(-1e6, 1e6, allow_nan=False)
limit = st.floats(1e-3, 1e4, allow_nan=False)


@given(st.tuples(finite, finite, finite), st.tuples(limit, limit, limit))
def test_saturation_property(tau_cmd, tau_max):
    out = np.array(saturate(ca.DM(tau_cmd), tau_max)).ravel()
    assert 0.0 <= out[0] <= tau_max[0]
    assert abs(out[1]) <= tau_max[1] and abs(out[2]) <= tau_max[2]
    again = np.array(saturate(ca.DM(out), tau_max)).ravel()
    assert np.array_equal(again, out)                       # idempotent
    inside = (0 <= tau_cmd[0] <= tau_max[0] and abs(tau_cmd[1]) <= tau_max[1]
              and abs(tau_cmd[2]) <= tau_max[2])
    if inside:
        assert np.array_equal(out, np.array(tau_cmd))
