"""Serial learning (auvctl.learning): the update law, its filter and window, and learn()."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from auvctl import Scenario, simulate  # noqa: E402
from auvctl.errors import FieldError  # noqa: E402
from auvctl.learning import (  # noqa: E402
    ILCResult,
    LearningError,
    SensorNoise,
    SerialILC,
    ilc_input,
    learn,
    phase_jitter,
    random_phases,
    serial_update,
    taper,
)
from auvctl.learning import driver as ilc_mod  # noqa: E402
from auvctl.simulator import SimulationError  # noqa: E402

DT = 0.01


@pytest.fixture(scope="module")
def short():
    return Scenario.paper("helical", 2, duration=300.0)


@pytest.fixture(scope="module")
def learned(short):
    return learn(short, iterations=2)


def _t(n=20000, dt=DT):
    return np.arange(n) * dt


# ------------------------------------------------------------------ configuration

def test_a_gain_above_one_is_accepted():
    """Whether L = 1.9 converges is the certificate's question, not a range check."""
    assert SerialILC(gains=(1.9, 1.9, 1.9)).gains == (1.9, 1.9, 1.9)


@pytest.mark.parametrize("kw, field", [
    ({"gains": (0.4, -1.5, 0.3)}, r"SerialILC\.gains: \(0\.4, -1\.5, 0\.3\): each must be a "
                                  r"finite number > 0"),
    ({"gains": (0.4, float("inf"), 0.3)}, r"SerialILC\.gains"),
    ({"gains": (0.0, 0.4, 0.3)}, r"SerialILC\.gains"),
    ({"gains": (0.4, 0.4)}, r"SerialILC\.gains"),
    ({"cutoff_hz": -1.0}, r"SerialILC\.cutoff_hz"),
    ({"cutoff_hz": float("nan")}, r"SerialILC\.cutoff_hz"),
    ({"order": 0}, r"SerialILC\.order"),
    ({"order": 2.5}, r"SerialILC\.order"),
    ({"window": (40.0, 10.0)}, r"SerialILC\.window"),
    ({"window": (-1.0, 10.0)}, r"SerialILC\.window"),
])
def test_validation_names_the_field(kw, field):
    with pytest.raises(FieldError, match=field):
        SerialILC(**kw)


def test_cutoff_must_be_below_nyquist():
    cfg = SerialILC(cutoff_hz=60.0)
    with pytest.raises(ValueError, match="cutoff_hz.*Nyquist"):
        cfg.validate_for(0.01)
    with pytest.raises(ValueError, match="cutoff_hz"):
        cfg.q_sos(0.01)
    cfg.validate_for(0.001)


def test_noise_validation():
    with pytest.raises(ValueError, match=r"SensorNoise\.position_std_m"):
        SensorNoise(position_std_m=-0.1)
    with pytest.raises(ValueError, match=r"SensorNoise\.seed"):
        SensorNoise(seed=-3)


def test_dict_round_trip():
    cfg = SerialILC(gains=(0.5, 0.3, 0.2), cutoff_hz=0.3, order=3, window=(5.0, 25.0))
    assert SerialILC.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="not an option"):
        SerialILC.from_dict({"gain": 1})


# ------------------------------------------------------------------ the update law

def test_update_sign_moves_toward_minus_error():
    cfg = SerialILC()
    n = 20000
    errors = np.zeros((n, 5))
    errors[:, 0:3] = [1.0, -2.0, 0.5]              # output − reference
    U = serial_update(np.zeros((n, 3)), errors, _t(n), cfg, DT)
    mid = slice(6000, 14000)
    np.testing.assert_allclose(U[mid], np.tile([-0.4, 0.8, -0.15], (8000, 1)), atol=1e-6)


def test_filter_is_zero_phase_and_squared():
    cfg = SerialILC(window=(0.0, 0.0))
    n = 40000
    t = _t(n)
    f = 0.2
    x = np.sin(2 * np.pi * f * t)
    U = np.column_stack([x, x, x])
    out = serial_update(U, np.zeros((n, 5)), t, cfg, DT)
    mid = slice(5000, 35000)
    gain = cfg.q_response(f, DT)[0]
    # no lag: the output is the input scaled by the real |Q0|², sample by sample
    np.testing.assert_allclose(out[mid, 0], gain * x[mid], atol=1e-6)
    lag = np.argmax(np.correlate(out[mid, 0], x[mid], "full")) - (30000 - 1)
    assert lag == 0
    # |Q| = |Q0|²: at the Butterworth cut-off |Q0| = 1/√2, so the two passes give 1/2
    assert cfg.q_response(cfg.cutoff_hz, DT)[0] == pytest.approx(0.5, abs=1e-9)
    xc = np.sin(2 * np.pi * cfg.cutoff_hz * t)
    outc = serial_update(np.column_stack([xc] * 3), np.zeros((n, 5)), t, cfg, DT)
    assert np.max(np.abs(outc[mid, 1])) == pytest.approx(0.5, abs=2e-3)


def test_window_keeps_start_out():
    cfg = SerialILC()
    n = 10000
    t = _t(n)
    errors = np.zeros((n, 5))
    errors[:, 0:3] = 3.0 * np.exp(-t / 5.0)[:, None]      # a large start-up offset
    U = serial_update(np.zeros((n, 3)), errors, t, cfg, DT)
    assert np.all(U[t <= cfg.window[0]] == 0.0)
    assert U[0].tolist() == [0.0, 0.0, 0.0]
    w = taper(t, cfg.window)
    assert w[0] == 0 and w[-1] == 1 and np.all(np.diff(w) >= 0)


def test_derivatives_consistent():
    n = 20000
    t = _t(n)
    w = 2 * np.pi * 0.05
    U = np.column_stack([np.sin(w * t), np.cos(w * t), 0.1 * t ** 2 / 200])
    u9 = ilc_input(U, DT)
    assert u9.shape == (n, 9)
    inner = slice(2, n - 2)
    np.testing.assert_allclose(u9[inner, 3], w * np.cos(w * t[inner]), atol=1e-5)
    np.testing.assert_allclose(u9[inner, 4], -w * np.sin(w * t[inner]), atol=1e-5)
    np.testing.assert_allclose(u9[inner, 6], -w ** 2 * np.sin(w * t[inner]), atol=1e-5)
    np.testing.assert_allclose(u9[inner, 8], 0.001, atol=1e-9)
    # the rate integrates back to the shift
    integ = U[0, 0] + np.concatenate([[0], np.cumsum(0.5 * (u9[1:, 3] + u9[:-1, 3]) * DT)])
    np.testing.assert_allclose(integ, U[:, 0], atol=1e-5)


# ------------------------------------------------------------------ learn()

def test_trial0_equals_simulate(short, learned):
    ref = simulate(short, "diarc")
    r0 = learned.trials[0]
    np.testing.assert_allclose(r0.state, ref.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r0.errors, ref.errors, rtol=0, atol=1e-12)
    assert r0.iteration == 0 and [r.iteration for r in learned.trials] == [0, 1, 2]
    assert not learned.inputs[0].any()


def test_learning_reduces_total_mae(short, learned):
    tot = learned.totals
    assert tot[1] < 0.75 * tot[0] and tot[2] < tot[1]
    assert len(learned.inputs) == 3 and learned.feedforward.shape == (short.n_steps, 3)
    table = learned.metrics_table()
    assert table[1]["total_mae"] == tot[1] and "mae_psi" in table[0]
    np.testing.assert_allclose(learned.inputs[1][:, 0:3],
                               serial_update(np.zeros((short.n_steps, 3)),
                                             learned.trials[0].errors, learned.trials[0].t,
                                             learned.config, short.dt))


def test_resume_reproduces_continuing(short, learned):
    first = learn(short, iterations=0)
    resumed = learn(short, iterations=1, init=first)
    assert [r.iteration for r in resumed.trials] == [1, 2]
    for a, b in zip(resumed.trials, learned.trials[1:], strict=True):
        np.testing.assert_allclose(a.errors, b.errors, rtol=0, atol=1e-12)
    np.testing.assert_allclose(resumed.feedforward, learned.feedforward, rtol=0, atol=1e-12)
    as_array = learn(short, iterations=0, init=first.feedforward)
    np.testing.assert_allclose(as_array.trials[0].errors, learned.trials[1].errors, atol=1e-12)


def test_blow_up_raises_learning_error_with_done_trials(short, monkeypatch):
    n = short.n_steps
    t = np.arange(n) * short.dt
    huge = np.zeros((n, 3))
    huge[:, 1] = 500.0 * np.sin(2 * np.pi * 0.5 * t)
    with pytest.raises(LearningError, match="trial 0") as info:
        learn(short, iterations=2, init=huge, strict=True)
    assert info.value.result.trials == []
    np.testing.assert_array_equal(info.value.result.feedforward, huge)

    calls = {"n": 0}
    real = ilc_mod.simulate

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise SimulationError("forced")
        return real(*a, **k)

    monkeypatch.setattr(ilc_mod, "simulate", flaky)
    with pytest.raises(LearningError, match="trial 2") as info:
        learn(short, iterations=3)
    done = info.value.result
    assert isinstance(done, ILCResult) and len(done.trials) == 2 and len(done.inputs) == 2
    assert done.totals[1] < done.totals[0]


def test_progress_and_base_name(short):
    seen = []
    r = learn(short.replace(duration=120.0), iterations=1, base="ismc",
              progress=lambda d, n: seen.append((d, n)))
    assert seen == [(1, 2), (2, 2)] and r.base == "ismc"
    with pytest.raises(ValueError, match="iterations"):
        learn(short, iterations=-1)
    with pytest.raises(ValueError, match="init"):
        learn(short, init=np.zeros((5, 3)))


def test_non_repeating_helpers_and_noise(short):
    jit = phase_jitter(short, 0.1, seed=3)
    a, b = jit(1), jit(1)
    assert a.disturbance.phase == b.disturbance.phase != jit(2).disturbance.phase
    assert all(abs(p) < 1.0 for p in a.disturbance.phase)
    rnd = random_phases(short, seed=1)
    assert all(0 <= p < 2 * np.pi for p in rnd(0).disturbance.phase)
    noise = SensorNoise(position_std_m=0.05, angle_std_rad=0.0, seed=7)
    e = np.zeros((100, 5))
    d1, d2 = noise.apply(e, 1), noise.apply(e, 1)
    np.testing.assert_array_equal(d1, d2)
    assert 0.03 < d1[:, 0:3].std() < 0.07
    assert not np.array_equal(noise.apply(e, 2), d1)
    sc = short.replace(duration=150.0)
    r = learn(sc, iterations=1, trial_scenario=phase_jitter(sc, 0.05, seed=0), noise=noise)
    assert r.info["non_repeating"] and np.isfinite(r.totals).all()


def test_plots(learned):
    fig = learned.plot("learning_curve")
    assert isinstance(fig, Figure) and fig.axes[0].get_yscale() == "log"
    assert len(fig.axes[0].lines) == 6
    fig2 = learned.plot("learned_signals")
    assert len(fig2.axes) == 3 and len(fig2.axes[0].lines) == len(learned.inputs) + 1
    _, ax = plt.subplots()
    assert learned.plot("learning_curve", ax=ax) is ax.figure
    with pytest.raises(ValueError, match="kind"):
        learned.plot("nope")
    plt.close("all")


# ------------------------------------------------------------------ start-up blend

@pytest.fixture(scope="module")
def off_path():
    """The helical dive from 1.2 m beside the paper's start (not a paper case), short."""
    sc = Scenario.paper("helical", 1, duration=120.0, dt=0.02)
    return sc.replace(x0=(2.7, -1.2, 6.3) + sc.x0[3:])


def test_startup_blend_is_added_to_every_trial(off_path):
    from auvctl.startup import blend_input
    blend = blend_input(off_path, 30.0)
    res = learn(off_path, iterations=1, startup_time=30.0)
    assert res.info["startup_blend"] == 30.0
    assert [r.info["startup_blend"] for r in res.trials] == [30.0, 30.0]
    # trial 0 is the base law with the blend alone
    ref0 = simulate(off_path, "diarc", ilc=blend)
    np.testing.assert_array_equal(res.trials[0].errors, ref0.errors)
    # trial 1 holds learned input + blend; the learned U never contains the blend
    U1 = serial_update(np.zeros((off_path.n_steps, 3)), ref0.errors, ref0.t, SerialILC(),
                       off_path.dt)
    assert not res.inputs[0].any()
    np.testing.assert_array_equal(res.inputs[1], ilc_input(U1, off_path.dt))
    ref1 = simulate(off_path, "diarc", ilc=ilc_input(U1, off_path.dt) + blend)
    np.testing.assert_array_equal(res.trials[1].errors, ref1.errors)
    assert res.trials[1].metrics.total_mae < res.trials[0].metrics.total_mae
    # without the blend the runs differ (the blend is really applied)
    plain = learn(off_path, iterations=0)
    assert plain.info["startup_blend"] is None
    assert not np.array_equal(plain.trials[0].errors, res.trials[0].errors)


def test_startup_blend_leaves_paper_starts_alone():
    sc = Scenario.paper("helical", 1, duration=120.0, dt=0.02)
    a = learn(sc, iterations=1)
    b = learn(sc, iterations=1, startup_time=30.0)
    assert b.info["startup_blend"] is None and b.trials[1].info["startup_blend"] is None
    assert a.totals == b.totals
    with pytest.raises(ValueError, match="startup_time"):
        learn(sc, iterations=0, startup_time=-1.0)


@pytest.mark.parametrize("n", [2, 3, 7, 1000])
def test_ilc_input_rates_are_numpy_gradient_bit_for_bit(n):
    U = np.random.default_rng(n).standard_normal((n, 3))
    out = ilc_input(U, 0.01)
    Ud = np.gradient(U, 0.01, axis=0)
    np.testing.assert_array_equal(out[:, 0:3], U)
    np.testing.assert_array_equal(out[:, 3:6], Ud)
    np.testing.assert_array_equal(out[:, 6:9], np.gradient(Ud, 0.01, axis=0))


def test_results_to_xarray(learned):
    ds = learned.to_xarray()
    assert list(ds["trial"].values) == [0, 1, 2]
    np.testing.assert_array_equal(ds["total_mae"].values, learned.totals)
    np.testing.assert_array_equal(ds["errors"].sel(trial=1).values, learned.trials[1].errors)
    np.testing.assert_array_equal(ds["ilc_input"].sel(trial=2).values, learned.inputs[2])
    one = learned.trials[1].to_xarray()
    np.testing.assert_array_equal(one["state"].values, learned.trials[1].state)
    assert one.attrs["label"] == "DIARC-1" and one.attrs["total_mae"] == learned.totals[1]
