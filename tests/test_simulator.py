"""Closed loop: saturation, the NaN stop, recorded violations, boundedness, determinism,
the stored rate (log_every) against full-rate metrics."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import auvctl
from auvctl import Limits, Scenario, SimulationError, simulate
from auvctl.errors import FieldError
from auvctl.metrics import compute, errors_in_units
from auvctl.simulator import (
    MAX_STORED_SAMPLES,
    _saturation_masks,
    auto_log_every,
    saturate,
    violations,
)
from auvctl.spec import RunSpec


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
    with pytest.raises(SimulationError, match="bound on [qr] violated after t = 5 s"):
        simulate(short(limits=lim), "ismc", strict=True, t_start=5.0)
    # strict judges the metrics' window only: a violation before t_start is recorded
    early = simulate(short(limits=lim), "ismc", strict=True, t_start=1e3)
    assert early.violations["r"]["count"] == v["count"]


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
    with pytest.raises(ValueError, match=r"ilc: .*must have shape"):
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
    with pytest.raises(FieldError, match="allowed: diarc, ismc") as exc:
        simulate(short(duration=1.0), "pid")
    assert (exc.value.field, exc.value.value) == ("controller", "pid")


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


# --------------------------------------------------------------------- stored rate (log_every)

def _same_series(a, b, every=1) -> bool:
    """``a`` stores exactly rows 0, every, 2 every, … of the full-rate ``b``."""
    return (np.array_equal(a.t, b.t[::every]) and np.array_equal(a.state, b.state[::every])
            and np.array_equal(a.tau, b.tau[::every])
            and np.array_equal(a.errors, b.errors[::every])
            and np.array_equal(a.nu_d, b.nu_d[::every])
            and a.internals.keys() == b.internals.keys()
            and all(np.array_equal(a.internals[k], b.internals[k][::every])
                    for k in a.internals))


@pytest.mark.parametrize("path", ["auto", "vm"])
def test_log_every_stores_every_kth_sample_and_keeps_full_rate_metrics(path):
    """Decimated runs: the stored rows are the full run's, metrics/violations are unchanged."""
    # 2537 steps: two full chunks and a partial one; tight rate bounds so violations occur
    sc = short(duration=25.37, limits=Limits(qr_max=0.01, vw_max=0.05))
    ref = simulate(sc, "diarc", path=path, t_start=5.0)
    assert ref.info["log_every"] == 1 and len(ref.t) == sc.n_steps == 2537
    assert ref.violations["r"]["count"] > 0
    for every in (2, 7, 1000, 1500, 5000):
        r = simulate(sc, "diarc", path=path, t_start=5.0, log_every=every)
        assert r.info["log_every"] == every and r.info["n_steps"] == sc.n_steps
        assert len(r.t) == -(-sc.n_steps // every)          # ceil: sample 0 always
        assert r.t[0] == 0.0 and np.allclose(np.diff(r.t), every * sc.dt)
        assert _same_series(r, ref, every)
        assert r.metrics.to_dict() == ref.metrics.to_dict()      # bit for bit
        assert r.violations == ref.violations
        assert r.saturation_fraction() == ref.saturation_fraction()


def test_full_rate_metrics_are_those_of_the_stored_series():
    """At log_every=1 the chunk-by-chunk metrics, violations and saturation are the
    whole-array definitions (metrics.compute, violations) on the stored series."""
    sc = short(duration=130.0, limits=Limits(qr_max=0.02))
    r = simulate(sc, "ismc")
    want = compute(r.t, r.errors).to_dict()
    got = r.metrics.to_dict()
    for kind in ("mae", "mse"):
        for axis in want[kind]:
            assert got[kind][axis] == pytest.approx(want[kind][axis], abs=1e-12, rel=0)
    assert got["total_mae"] == pytest.approx(want["total_mae"], abs=1e-12, rel=0)
    assert r.violations == violations(r.t, r.state, sc.limits)
    assert r.violations["r"]["count"] > 0
    stored = [float(np.mean(m)) for m in _saturation_masks(r.tau, sc.limits.tau_max)]
    assert r.saturation_fraction() == stored and max(stored) > 0
    assert r.saturation_fraction(Limits(tau_max=(1e6, 1e6, 1e6))) == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("t_bad,when", [(1.0, "t = 1.01"), (9.995, "t = 9.99")])
def test_nan_stop_checks_every_sample_when_decimated(t_bad, when):
    """The non-finite stop reports the same time and last finite state whatever the stored
    rate: inside a chunk, and on the last sample of one (state after the chunk non-finite)."""
    def bad(t, nu, params):
        return ca.if_else(t > t_bad, float("nan"), 0.0), 0, 0, 0, 0

    msgs = []
    for every in (1, 7, 1000):
        with pytest.raises(SimulationError) as exc:
            simulate(short(dist=bad, duration=15.0), "ismc", log_every=every)
        msgs.append(str(exc.value))
    assert when in msgs[0] and "x=" in msgs[0] and msgs[1] == msgs[0] and msgs[2] == msgs[0]


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "2"])
def test_log_every_is_checked(bad):
    with pytest.raises(ValueError, match=r"log_every: .*must be a positive integer"):
        simulate(short(duration=1.0), "ismc", log_every=bad)


def test_auto_log_every_bounds_the_stored_samples(monkeypatch):
    assert auto_log_every(1) == 1 and auto_log_every(MAX_STORED_SAMPLES) == 1
    assert auto_log_every(MAX_STORED_SAMPLES + 1) == 2
    assert auto_log_every(10 ** 8) == 100
    for n in (1, 999, 1000, 1001, 123_457):
        k = auto_log_every(n, 1000)
        assert -(-n // k) <= 1000 and (k == 1 or -(-n // (k - 1)) > 1000)   # smallest such k
    sc = short(duration=12.34)
    r = simulate(sc, "ismc", log_every=None)          # short run: every sample, no note
    assert r.info["log_every"] == 1 and "notes" not in r.info and len(r.t) == sc.n_steps
    monkeypatch.setattr(auvctl.simulator, "MAX_STORED_SAMPLES", 500)
    r = simulate(sc, "ismc", log_every=None)
    assert r.info["log_every"] == 3 and len(r.t) == 412 <= 500
    assert "every 3 samples" in r.info["notes"][0]


def test_runspec_log_every_and_step_cap():
    assert RunSpec().log_every is None
    assert RunSpec(log_dt=0.1).log_every == 10 and RunSpec(dt=0.02, log_dt=0.06).log_every == 3
    long = RunSpec(duration=604_800.0)                   # a week at 0.01 s: 6.0e7 steps
    assert round(long.duration / long.dt) > 10 ** 7
    with pytest.raises(FieldError) as exc:
        RunSpec(duration=604_800.0, controller=("larc",))
    assert exc.value.field == "duration" and "learning" in exc.value.why
    with pytest.raises(FieldError):
        RunSpec(duration=2e6)
    with pytest.raises(FieldError):
        RunSpec(duration=9e5, dt=0.001)                  # 9e8 steps
