"""auvctl.ilc_methods: the belief surrogate replays a trial, the FFT filter is exact, the
methods learn (model faster than serial), robust learns nothing from one trial, the design
is certified and its L inverts the belief loop. Short horizons (300 s)."""

from __future__ import annotations

import numpy as np
import pytest

from auvctl import ilc_methods as M
from auvctl.ilc import ILCResult, SerialILC, random_phases
from auvctl.scenarios import Scenario
from auvctl.simulator import simulate


@pytest.fixture(scope="module")
def sc():
    return Scenario.paper("helical", disturbance=1).replace(duration=300.0)


@pytest.fixture(scope="module")
def trial0(sc):
    return simulate(sc, "diarc")


def test_methods_table_and_bad_method(sc):
    assert {"serial", "model", "robust"} <= set(M.METHODS)
    with pytest.raises(ValueError, match="method must be one of"):
        M.learn_method(sc, 1, "nonsense")


def test_belief_scenario_uses_the_belief_only(sc):
    b = M.belief_scenario(sc)
    assert np.array_equal(b.true_params.to_vector(), sc.belief.params.to_vector())
    assert b.disturbance.name != sc.disturbance.name
    assert len(b.disturbance.phase) == 0


def test_surrogate_replays_the_recorded_trial(sc, trial0):
    d = M.estimate_disturbance(trial0, sc)
    e = M._surrogate(sc, "diarc").run(sc, np.zeros((sc.n_steps, 3)), d)
    # belief plant + estimated force reproduces the true trial; without the force it does not
    assert np.max(np.abs(e[:, :3] - trial0.errors[:, :3])) < 1e-3
    e0 = M._surrogate(sc, "diarc").run(sc, np.zeros((sc.n_steps, 3)), 0 * d)
    assert np.max(np.abs(e0[:, :3] - trial0.errors[:, :3])) > 0.05


def test_fft_filter_identity_and_delay():
    n, nfft = 1000, 4096
    x = np.random.default_rng(0).standard_normal((n, 3))
    w = 2 * np.pi * np.fft.rfftfreq(nfft, 0.01)
    H = np.broadcast_to(np.eye(3), (w.size, 3, 3)).astype(complex)
    assert np.allclose(M.apply_filter(x, H, nfft), x, atol=1e-12)
    # a pure one-sample delay e^{-jω dt} shifts the signal by one sample
    Hd = H * np.exp(-1j * w * 0.01)[:, None, None]
    y = M.apply_filter(x, Hd, nfft)
    assert np.allclose(y[1:], x[:-1], atol=1e-9)


def test_inverse_filter_inverts_the_belief_loop(sc):
    lins = M.belief_linearization(sc, "ismc")
    C = M.nominal_response(lins, [0.05, 0.3])
    L = M.inverse_filter(C)
    assert np.allclose(L @ C, np.eye(3), atol=1e-10)
    # the eigen-based response agrees with frequency.Linearization.response
    assert np.allclose(M._response(lins[2], [0.3]), lins[2].response([0.3]), atol=1e-9)


def test_model_learns_faster_than_serial(sc):
    s = M.learn_method(sc, 1, "serial", base="diarc")
    m = M.learn_method(sc, 1, "model", base="diarc")
    assert isinstance(m, ILCResult) and m.info["method"] == "model"
    assert s.totals[0] == pytest.approx(m.totals[0], rel=1e-12)     # same trial 0
    assert m.totals[1] < 0.5 * s.totals[1]
    assert m.totals[1] < 0.3 * m.totals[0]
    assert max(m.info["notes"]["replay_error"]) < 1e-3
    # serial through learn_method is the paper's law: same numbers as ilc.learn
    from auvctl.ilc import learn
    ref = learn(sc, 1, base="diarc", ilc=SerialILC())
    assert s.totals[1] == pytest.approx(ref.totals[1], rel=1e-12)


def test_robust_learns_nothing_from_one_trial_then_learns(sc):
    r = M.learn_method(sc, 2, "robust", base="diarc")
    assert np.all(r.inputs[1] == 0.0)             # one trial: no spread, no learning
    assert r.totals[1] == pytest.approx(r.totals[0], rel=1e-12)
    assert r.totals[2] < 0.5 * r.totals[0]        # repeating trials: it learns


def test_robust_does_no_harm_with_fresh_phases(sc):
    make = random_phases(sc, seed=3)
    r = M.learn_method(sc, 3, "robust", base="diarc", trial_scenario=make)
    base = [simulate(make(j), "diarc").metrics.total_mae for j in range(4)]
    ratio = np.array(r.totals) / np.array(base)
    assert ratio[1] == pytest.approx(1.0, abs=1e-9)
    assert ratio[1:].mean() <= 1.10


def test_design_is_certified_and_format(sc):
    d = M.design(sc, base="ismc", gains=(1.0,), cutoffs_hz=(0.15,), n_random=0,
                 trims=("helix",))
    assert d.certified and d.sup < 0.9
    assert max(d.predicted.values()) < 0.1
    txt = d.format()
    assert "CERTIFIED" in txt and "Ĉ(jω)⁻¹" in txt
    # a too-wide Q is not certified
    wide = M.design(sc, base="ismc", gains=(1.0,), cutoffs_hz=(5.0,), n_random=0,
                    trims=("helix",))
    assert wide.sup > d.sup


def test_gradient_vjp_is_the_exact_adjoint():
    sc = Scenario.paper("helical", disturbance=1).replace(duration=40.0)
    from auvctl.ilc import ilc_input
    m = M._GradientMethod(sc, "diarc")
    rng = np.random.default_rng(0)
    a = 0.05 * rng.standard_normal(m.a.shape)
    held = ilc_input(m.shift(a), sc.dt)
    seed = rng.standard_normal((sc.n_steps, 3))
    e, lam, zs = m.map.vjp(sc, held, None, seed)
    g = m._vjp_a(lam)
    p = rng.standard_normal(m.a.shape)
    Jp = m.map.jvp(sc, held, None, ilc_input(m.shift(p), sc.dt), zs, e)
    # <seed, J p> = <Jᵀ seed, p> (reverse against forward mode), and a finite-difference
    # check of J p (verification only: the method itself uses no finite differences)
    assert np.sum(seed * Jp) == pytest.approx(np.sum(g * p), rel=1e-9)
    e2, _, _ = m.map.vjp(sc, ilc_input(m.shift(a + 1e-6 * p), sc.dt), None, seed)
    assert np.sum(seed * (e2 - e) / 1e-6) == pytest.approx(np.sum(g * p), rel=1e-4)
    # the belief run with no shift and no force is the belief scenario's own simulation
    e0, _, _ = m.map.vjp(sc, 0 * held, None, seed)
    ref = simulate(M.belief_scenario(sc), "diarc")
    assert np.max(np.abs(e0 - ref.errors[:, :3])) < 1e-9


def test_gradient_operator_is_numpy_gradient():
    x = np.random.default_rng(1).standard_normal((50, 3))
    G = M._gradient_operator(50, 0.01)
    assert np.allclose(G @ x, np.gradient(x, 0.01, axis=0), atol=1e-10)


def test_gradient_learns_on_ismc(sc):
    r = M.learn_method(sc, 1, "gradient", base="ismc")
    n = r.info["notes"]
    assert r.totals[1] < 0.2 * r.totals[0]
    assert 0.0 < n["predicted_drop"][0] < 0.2          # the linearised map predicted it
    assert n["n_coefficients"] == 3 * M._bspline_basis(r.trials[0].t, 2.0).shape[1]
    with pytest.raises(ValueError, match="along"):
        M.learn_method(sc, 1, "gradient", base="ismc", along="nowhere")
