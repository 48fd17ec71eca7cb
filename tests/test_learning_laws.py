"""The learning laws behind one interface (auvctl.learning): the registry, validated configs,
the belief surrogate replays a trial, the FFT filter is exact, each law learns (model faster
than serial), robust learns nothing from one trial, the design holds, the gradient is the exact
adjoint, a law sees the belief and the measurements only, and a law from a user's file runs.
Short horizons (≤ 300 s)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import auvctl
from auvctl import learning as L
from auvctl.errors import FieldError
from auvctl.learning import gradient as G
from auvctl.learning.base import LearningContext, Trial
from auvctl.learning.filters import apply_filter, inverse_filter
from auvctl.learning.surrogate import (
    Surrogate,
    belief_linearization,
    estimate_disturbance,
    nominal_response,
)
from auvctl.scenarios import Scenario
from auvctl.simulator import simulate


@pytest.fixture(scope="module")
def sc():
    return Scenario.paper("helical", disturbance=1).replace(duration=300.0)


@pytest.fixture(scope="module")
def trial0(sc):
    return simulate(sc, "diarc")


def _trial(res, shift=None) -> Trial:
    n = len(res.t)
    return Trial(iteration=0, t=res.t, shift=np.zeros((n, 3)) if shift is None else shift,
                 state=res.state, tau=res.tau, errors=res.errors)


# ------------------------------------------------------------------ registry and configs

def test_registry_lists_every_law_and_resolves_them():
    assert L.law_names()[:4] == ("serial", "model", "robust", "gradient")
    for name in ("serial", "model", "robust", "gradient"):
        cls = L.law_class(name)
        assert issubclass(cls, L.LearningLaw) and cls.name == name and cls.summary
        assert set(cls.spec_options) <= {"ilc_gains", "ilc_cutoff", "ilc_window"}
    with pytest.raises(FieldError, match="unknown learning law") as e:
        L.law_class("nonsense")
    assert e.value.field == "ilc_method"


@pytest.mark.parametrize("cls, kw, field", [
    (L.ModelILC, {"gain": -5}, "gain"), (L.ModelILC, {"cutoff_hz": -1}, "cutoff_hz"),
    (L.ModelILC, {"virtual": -3}, "virtual"), (L.ModelILC, {"virtual": 1.5}, "virtual"),
    (L.ModelILC, {"diagonal": "yes"}, "diagonal"), (L.ModelILC, {"window": (5, 1)}, "window"),
    (L.RobustILC, {"kappa": 0}, "kappa"), (L.RobustILC, {"smooth_bins": -1}, "smooth_bins"),
    (L.GradientILC, {"beta": float("nan")}, "beta"), (L.GradientILC, {"knot_s": 0}, "knot_s"),
    (L.GradientILC, {"along": "nowhere"}, "along"), (L.GradientILC, {"chunk": 0}, "chunk"),
    (L.SerialILC, {"order": 9}, "order"), (L.SerialILC, {"gains": (1, 1)}, "gains"),
])
def test_bad_configs_are_field_errors(cls, kw, field):
    with pytest.raises(FieldError) as e:
        cls(**kw)
    assert e.value.field == field and e.value.owner == cls.__name__


def test_options_build_a_config_and_unknown_ones_are_refused():
    assert L.make_law("model", virtual=0, gain=0.5) == L.ModelILC(gain=0.5, virtual=0)
    with pytest.raises(FieldError, match="not an option of the model learning law"):
        L.make_law("model", gains=(0.4, 0.4, 0.3))
    cfg = L.ModelILC()
    assert L.make_law(cfg) is cfg


# ------------------------------------------------------------------ the belief model

def test_belief_scenario_uses_the_belief_only(sc):
    b = L.belief_scenario(sc)
    assert np.array_equal(b.true_params.to_vector(), sc.belief.params.to_vector())
    assert b.disturbance.name != sc.disturbance.name
    assert len(b.disturbance.phase) == 0


def test_surrogate_replays_the_recorded_trial(sc, trial0):
    bs = L.belief_scenario(sc)
    d = estimate_disturbance(_trial(trial0), bs)
    sur = Surrogate(bs, "diarc")
    e = sur.run(np.zeros((sc.n_steps, 3)), d)
    # belief plant + estimated force reproduces the true trial; without the force it does not
    assert np.max(np.abs(e[:, :3] - trial0.errors[:, :3])) < 1e-3
    e0 = sur.run(np.zeros((sc.n_steps, 3)), 0 * d)
    assert np.max(np.abs(e0[:, :3] - trial0.errors[:, :3])) > 0.05


def test_fft_filter_identity_and_delay():
    n, nfft = 1000, 4096
    x = np.random.default_rng(0).standard_normal((n, 3))
    w = 2 * np.pi * np.fft.rfftfreq(nfft, 0.01)
    H = np.broadcast_to(np.eye(3), (w.size, 3, 3)).astype(complex)
    assert np.allclose(apply_filter(x, H, nfft), x, atol=1e-12)
    # a pure one-sample delay e^{-jω dt} shifts the signal by one sample
    Hd = H * np.exp(-1j * w * 0.01)[:, None, None]
    y = apply_filter(x, Hd, nfft)
    assert np.allclose(y[1:], x[:-1], atol=1e-9)


def test_inverse_filter_inverts_the_belief_loop(sc):
    lins = belief_linearization(L.belief_scenario(sc), "ismc")
    C = nominal_response(lins, [0.05, 0.3])
    assert np.allclose(inverse_filter(C) @ C, np.eye(3), atol=1e-10)
    # one C(jω): the mean of the certificate's own responses
    assert np.allclose(C, np.mean([lin.response([0.05, 0.3]) for lin in lins], axis=0))


# ------------------------------------------------------------------ the laws learn

def test_model_learns_faster_than_serial(sc):
    s = auvctl.learn(sc, 1, base="diarc", method="serial")
    m = auvctl.learn(sc, 1, base="diarc", method="model")
    assert isinstance(m, L.ILCResult) and m.info["method"] == "model"
    assert s.totals[0] == pytest.approx(m.totals[0], rel=1e-12)     # same trial 0
    assert m.totals[1] < 0.5 * s.totals[1]
    assert m.totals[1] < 0.3 * m.totals[0]
    assert max(m.info["notes"]["replay_error"]) < 1e-3
    assert len(m.info["update_s"]) == 2 and m.feedforward.shape == (sc.n_steps, 3)


def test_robust_learns_nothing_from_one_trial_then_learns(sc):
    r = auvctl.learn(sc, 2, base="diarc", method="robust")
    assert np.all(r.inputs[1] == 0.0)             # one trial: no spread, no learning
    assert r.totals[1] == pytest.approx(r.totals[0], rel=1e-12)
    assert r.totals[2] < 0.5 * r.totals[0]        # repeating trials: it learns


@pytest.mark.slow
def test_robust_does_no_harm_with_fresh_phases(sc):
    make = L.random_phases(sc, seed=3)
    r = auvctl.learn(sc, 3, base="diarc", method="robust", trial_scenario=make)
    base = [simulate(make(j), "diarc").metrics.total_mae for j in range(4)]
    ratio = np.array(r.totals) / np.array(base)
    assert ratio[1] == pytest.approx(1.0, abs=1e-9)
    assert ratio[1:].mean() <= 1.10


def test_design_holds_and_format(sc):
    d = L.design(sc, base="ismc", gains=(0.5,), cutoffs_hz=(0.15,), n_random=0,
                 trims=("helix",))
    assert d.holds and d.sup < 0.9
    assert max(d.predicted.values()) < 0.6
    txt = d.format()
    assert "certificate HOLDS" in txt and "Ĉ(jω)⁻¹" in txt
    # γ = 1 contracts faster but the error may settle back up to its fixed point (about 1 %
    # of trial 0) in the candidate plants: the monotone rows refuse it, the contraction rows
    # do not
    fast = L.design(sc, base="ismc", gains=(1.0,), cutoffs_hz=(0.15,), n_random=0,
                    trims=("helix",))
    rows = fast.certificate.entries
    assert max(e["sup"] for e in rows if e["check"] == "contraction") < 0.9
    assert not fast.holds and max(e["sup"] for e in rows if e["check"] == "monotone") > 0.9
    # a too-wide Q is not certified
    wide = L.design(sc, base="ismc", gains=(1.0,), cutoffs_hz=(5.0,), n_random=0,
                    trims=("helix",))
    assert wide.sup > d.sup


def test_gradient_vjp_is_the_exact_adjoint():
    sc = Scenario.paper("helical", disturbance=1).replace(duration=40.0)
    bs = L.belief_scenario(sc)
    m = L.GradientILC().start(LearningContext(bs, auvctl.DIARC()))
    rng = np.random.default_rng(0)
    a = 0.05 * rng.standard_normal(m.a.shape)
    held = L.ilc_input(m.shift(a), sc.dt)
    seed = rng.standard_normal((sc.n_steps, 3))
    e, lam, zs = m.map.vjp(bs, held, None, seed)
    g = m._vjp_a(lam)
    p = rng.standard_normal(m.a.shape)
    Jp = m.map.jvp(bs, held, None, L.ilc_input(m.shift(p), sc.dt), zs, e)
    # <seed, J p> = <Jᵀ seed, p> (reverse against forward mode), and a finite-difference
    # check of J p (verification only: the law itself uses no finite differences)
    assert np.sum(seed * Jp) == pytest.approx(np.sum(g * p), rel=1e-9)
    e2, _, _ = m.map.vjp(bs, L.ilc_input(m.shift(a + 1e-6 * p), sc.dt), None, seed)
    assert np.sum(seed * (e2 - e) / 1e-6) == pytest.approx(np.sum(g * p), rel=1e-4)
    # the belief run with no shift and no force is the belief scenario's own simulation
    e0, _, _ = m.map.vjp(bs, 0 * held, None, seed)
    ref = simulate(bs, "diarc")
    assert np.max(np.abs(e0 - ref.errors[:, :3])) < 1e-9


def test_gradient_operator_is_numpy_gradient():
    x = np.random.default_rng(1).standard_normal((50, 3))
    assert np.allclose(G._gradient_operator(50, 0.01) @ x, np.gradient(x, 0.01, axis=0),
                       atol=1e-10)


def test_gradient_learns_on_ismc(sc):
    r = auvctl.learn(sc, 1, base="ismc", method="gradient", feedforward=False)
    n = r.info["notes"]
    assert r.totals[1] < 0.2 * r.totals[0]
    assert 0.0 < n["predicted_drop"][0] < 0.2          # the linearised map predicted it
    assert n["n_coefficients"] == 3 * G._bspline_basis(r.trials[0].t, 2.0).shape[1]
    assert len(r.info["update_s"]) == 1               # no update after the last trial


# ------------------------------------------------------------------ what a law knows

def _truth_changed(sc):
    """The same belief, bounds and trajectory; another true vehicle and disturbance."""
    true = sc.true_params.scaled({"m11": 1.05, "Xu": 1.2})
    return sc.replace(true_params=true, disturbance=auvctl.disturbance.resolve(2))


@pytest.mark.parametrize("method", ["serial", "model", "robust",
                                    pytest.param("gradient", marks=pytest.mark.slow)])
def test_a_law_uses_the_belief_and_the_measurements_only(sc, trial0, method):
    """Change the truth, keep the belief and the recorded trial: identical shifts."""
    short = sc.replace(duration=120.0)
    rec = simulate(short, "diarc")
    shifts = []
    for world in (short, _truth_changed(short)):
        law = L.make_law(method, **({"virtual": 1} if method == "model" else {}))
        learner = law.start(LearningContext(L.belief_scenario(world), auvctl.DIARC()))
        out = [learner.update(dataclasses.replace(_trial(rec), iteration=j)) for j in (0, 1)]
        shifts.append(out[-1])
    np.testing.assert_array_equal(shifts[0], shifts[1])
    assert np.any(shifts[0] != 0.0)


# ------------------------------------------------------------------ noise and options

def test_noise_reaches_every_law(sc):
    noisy = auvctl.learn(sc, 1, method="model", noise=L.SensorNoise(0.05, 0.0, 1),
                         feedforward=False, virtual=0)
    clean = auvctl.learn(sc, 1, method="model", feedforward=False, virtual=0)
    assert noisy.totals[0] == clean.totals[0]          # the loop is the same ...
    assert noisy.totals[1] != clean.totals[1]          # ... the law saw the noise
    assert noisy.info["noise"]["position_std_m"] == 0.05


def test_learn_takes_strict_and_noise_for_every_law_with_a_spec(sc):
    spec = auvctl.RunSpec(duration=120.0, controller=("larc",), ilc_method="robust")
    r = auvctl.learn(spec, noise=L.SensorNoise(0.01), method="model", virtual=0)
    assert r.info["method"] == "model" and len(r.trials) == 2
    assert r.info["noise"]["position_std_m"] == 0.01
    assert auvctl.learn(spec).info["method"] == "robust"
    # strict judges t >= 100 s: the paper start's q spike at 0.19 s does not stop the run
    assert len(auvctl.learn(spec.replace(strict=True)).trials) == 2
    # ... a yaw-rate bound below the helix's own rate does, for every law's trials
    tight = sc.replace(duration=120.0, limits=dataclasses.replace(sc.limits, qr_max=0.01))
    for method in ("robust", "gradient"):
        with pytest.raises(L.LearningError, match="strict"):
            auvctl.learn(tight, 1, method=method, strict=True)


def test_a_law_from_an_installed_package_is_registered(monkeypatch, capsys):
    """The entry-point group auvctl.learning_laws: a package's law is a registered name."""
    from auvctl.learning import base

    class EntryPoint:                       # what importlib.metadata gives for one entry
        name, value = "halfserial", "pkg.laws:HalfSerial"

        def load(self):
            @dataclasses.dataclass(frozen=True)
            class HalfSerial(L.SerialILC):
                name = "halfserial"
                summary = "the serial law at half the paper's gains"
                gains: tuple = (0.2, 0.2, 0.15)
            return HalfSerial

    monkeypatch.setattr(base, "_entry_points", lambda: {"halfserial": EntryPoint()})
    assert L.law_names()[-1] == "halfserial"
    assert ("halfserial", "from pkg.laws:HalfSerial") in L.describe()
    spec = auvctl.RunSpec(controller=("larc",), ilc_method="halfserial", ilc_cutoff=0.1)
    law = spec.learning_law()
    assert law.gains == (0.2, 0.2, 0.15) and law.cutoff_hz == 0.1
    assert spec.build().files["ilc_method"]["entry_point"] == "halfserial = pkg.laws:HalfSerial"


# ------------------------------------------------------------------ review mends

def test_the_model_law_runs_on_a_trial_shorter_than_the_metrics_window():
    r = auvctl.learn(auvctl.RunSpec(duration=30.0, dt=0.05), method="model", virtual=2)
    assert len(r.trials) == 2 and len(r.info["notes"]["replay_error"]) == 2


@pytest.mark.parametrize("method", ["robust", "gradient"])
def test_resuming_keeps_the_shift_for_every_law(sc, method):
    short = sc.replace(duration=150.0)
    first = auvctl.learn(short, 1, method=method)
    again = auvctl.learn(short, 1, method=method, init=first)
    assert again.trials[0].iteration == 2
    # trial 2 runs the shift learned after trial 1; the resumed law does not drop it
    np.testing.assert_array_equal(again.inputs[0][:, 0:3], first.feedforward)
    if method == "robust":                  # one trial of its own: keeps what it was given
        np.testing.assert_array_equal(again.inputs[1][:, 0:3], first.feedforward)
    else:                                   # the fit of the given shift on its B-splines
        assert again.info["notes"]["init_fit_error"] < 1e-3
        assert again.totals[1] < again.totals[0] * 1.2


def test_options_go_on_top_of_the_spec_law():
    spec = auvctl.RunSpec(duration=120.0, controller=("larc",), ilc_method="model",
                          ilc_cutoff=0.1)
    r = auvctl.learn(spec, virtual=0, feedforward=False)
    assert r.config == L.ModelILC(cutoff_hz=0.1, virtual=0)
    r2 = auvctl.learn(spec, method="model", feedforward=False, virtual=0)
    assert r2.config.cutoff_hz == 0.1
    assert auvctl.learn(spec, method="serial", feedforward=False).config == L.SerialILC()
    with pytest.raises(FieldError, match="noise"):
        auvctl.learn(spec, seed=3)


def test_a_run_of_another_law_is_labelled_and_has_no_paper_column():
    from auvctl.columns import Column
    from auvctl.paper import paper_values
    sc = auvctl.Scenario.paper("helical", disturbance=1).replace(duration=0.5)
    r = auvctl.learn(sc, 1, method="robust", name="larc", feedforward=False)
    col = Column.of(r.trials[1])
    assert col.method == "robust" and col.label == "LARC-1 (robust)" and not col.paper_like
    assert paper_values("table3", col) is None
    assert paper_values("table3", Column("larc", 1, "diarc", "serial"))["total_mae"] > 0
    assert Column("larc", 1, "ismc", "model").label == "LARC-1 (ISMC, model)"


@pytest.mark.parametrize("kw, field", [({"gains": "abc"}, "gains"), ({"cutoff_hz": "x"},
                                       "cutoff_hz"), ({"order": 1.5}, "order"),
                                      ({"gains": (0.4, 0.4)}, "gains")])
def test_certify_checks_its_design(kw, field):
    from auvctl.frequency import certify
    with pytest.raises(FieldError) as e:
        certify(**kw)
    assert e.value.field == field
