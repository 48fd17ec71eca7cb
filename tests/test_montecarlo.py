"""Monte Carlo: sampling rule, independence from the worker count, summary, LARC columns,
diverged runs apart from errors, start-up blend, CLI, Dask."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from auvctl import files
from auvctl import montecarlo as mc
from auvctl.cli import main
from auvctl.cli.montecarlo import format_table
from auvctl.errors import FieldError
from auvctl.learning import learn
from auvctl.metrics import AXES
from auvctl.scenarios import Scenario

BASE = dict(trajectory="helical", disturbance=1, duration=120.0, dt=0.02)


@pytest.fixture(scope="module")
def base():
    return Scenario.paper(**BASE)


@pytest.fixture(scope="module")
def serial(base):
    return mc.run_montecarlo(base, ("ismc", "diarc"), runs=4, seed=7, workers=1)


@pytest.fixture(scope="module")
def with_larc(base):
    return mc.run_montecarlo(base, runs=3, seed=7, workers=1)      # ismc, diarc, larc


def test_draws_follow_the_rule(base):
    d = mc.sample_draws(7, 3, 2)
    rng = np.random.default_rng([7, 3])
    assert d["belief_seed"] == int(rng.integers(0, 2**63 - 1))
    assert np.allclose(d["offset"], rng.uniform(-1, 1, 3))
    assert np.allclose(d["phase"], rng.uniform(0, 2 * math.pi, 2))
    scn = mc.sample_scenario(base, d)
    assert np.allclose(np.subtract(scn.x0[:3], base.x0[:3]), d["offset"])
    assert scn.x0[3:] == base.x0[3:]
    assert scn.disturbance.phase == d["phase"]
    # belief deviations within ±10 % (m11..m33) and ±30 % (the rest), restoring untouched
    t, b = base.true_params, scn.belief.params
    for name in ("m11", "m22", "m33"):
        assert abs(1 - getattr(b, name) / getattr(t, name)) <= 0.10
    for name in ("m55", "m66", "Xu", "Xuu", "Yv", "Yvv", "Zw", "Zww", "Mq", "Mqq", "Nr", "Nrr"):
        assert abs(1 - getattr(b, name) / getattr(t, name)) <= 0.30
    assert b.restoring == t.restoring
    # no phases are drawn for a disturbance that takes none
    assert mc.sample_draws(7, 3, 0)["phase"] == ()


def test_summary_and_wins(serial):
    res = serial
    assert res.controllers == ("ismc", "diarc") and res.runs == 4
    for c in res.controllers:
        assert res.total_mae[c].shape == (4,) and np.all(np.isfinite(res.total_mae[c]))
        assert np.allclose(res.mae[c].sum(axis=1), res.total_mae[c])
        assert np.allclose(res.mse[c].sum(axis=1), res.total_mse[c])
        s = res.summary[c]
        assert set(s) >= {"total_mae", "total_mse", "failed"}
        for m in ("total_mae", "total_mse"):
            assert set(s[m]) >= {"median", "p95", "worst"}
            x = getattr(res, m)[c]
            assert s[m]["median"] == pytest.approx(np.median(x))
            assert s[m]["p95"] == pytest.approx(np.percentile(x, 95))
            assert s[m]["worst"] == np.max(x)
        assert s["failed"] == 0
    w = res.wins
    assert w["ismc"]["diarc"] == np.mean(res.total_mae["ismc"] < res.total_mae["diarc"])
    assert w["ismc"]["diarc"] + w["diarc"]["ismc"] <= 1.0
    assert res.info["paths"] and json.dumps(res.to_dict())


def test_workers_do_not_change_results(base, serial):
    par = mc.run_montecarlo(base, ("ismc", "diarc"), runs=4, seed=7, workers=2)
    assert par.info["workers"] == 2
    for c in serial.controllers:
        assert np.array_equal(par.total_mae[c], serial.total_mae[c])
        assert np.array_equal(par.mse[c], serial.mse[c])
    assert par.draws == serial.draws


def test_samples_do_not_depend_on_study_size(base, serial):
    small = mc.run_montecarlo(base, ("diarc",), runs=2, seed=7)
    assert np.array_equal(small.total_mae["diarc"], serial.total_mae["diarc"][:2])


def test_quantiles_count_failures_as_worst():
    x = np.array([1.0, 2.0, 3.0, math.inf])
    assert mc._quantile(x, 0.5) == 2.5
    assert mc._quantile(x, 0.95) == math.inf
    assert mc._stats(x)["worst"] == math.inf
    assert files.jsonable({"a": math.inf}) == {"a": None}


@pytest.mark.parametrize("kw, match", [
    (dict(runs=0), "runs"), (dict(seed=-1), "seed"), (dict(workers=0), "workers"),
    (dict(controllers=("lqr",)), "controller"), (dict(path="gpu"), "path"),
    (dict(scheduler="localhost"), "scheduler"),
    (dict(controllers=("larc",), iterations=0), "iterations"),
    (dict(startup_time=0.0), "startup_time"), (dict(startup_blend="yes"), "startup_blend"),
    (dict(controllers=("larc", "larc")), "repeat"),
])
def test_bad_arguments(base, kw, match):
    with pytest.raises(ValueError, match=match):
        mc.run_montecarlo(base, **{"runs": 2, **kw})


def test_too_short_for_metrics():
    with pytest.raises(ValueError, match="100 s"):
        mc.run_montecarlo(Scenario.paper("helical", 1, duration=50.0), runs=1)


def _cli(argv):
    return main(argv)


def test_cli_json_and_out(tmp_path, capsys, serial):
    code = _cli(["montecarlo", "--runs", "4", "--seed", "7", "--duration", "120", "--dt",
                 "0.02", "--workers", "1", "--json", "--out", str(tmp_path / "mc")])
    out, err = capsys.readouterr()
    assert code == 0
    d = json.loads(out)
    assert d["summary"]["diarc"]["total_mae"]["median"] == pytest.approx(
        serial.summary["diarc"]["total_mae"]["median"], rel=0, abs=0)
    assert "4 samples in" in err
    # default columns ISMC, DIARC, LARC-1, LARC-2; LARC-k is controller "larc", iteration k
    assert [(r["controller"], r["iteration"], r["sample"]) for r in d["runs"]] == [
        (c, k, i) for i in range(4) for c, k in (("ismc", 0), ("diarc", 0), ("larc", 1),
                                                  ("larc", 2))]
    assert d["runs"][4]["metrics"]["total_mae"] == serial.total_mae["ismc"][1]
    assert all(r["diverged"] is False and r["error"] is None for r in d["runs"])
    assert all(r["startup_blend"] == 30.0 for r in d["runs"]) and d["startup_blend"] == 30.0
    assert d["controllers"] == ["ismc", "diarc", "larc-1", "larc-2"]
    assert set(d["ordering"]) == {"LARC-1 < DIARC < ISMC"}
    folder = tmp_path / "mc"
    assert json.loads((folder / "montecarlo.json").read_text())["n_samples"] == 4
    assert (folder / "montecarlo.json").stat().st_mode & 0o777 == (
        (folder / "montecarlo_samples.csv").stat().st_mode & 0o777)
    rows = list(csv.DictReader((folder / "montecarlo_samples.csv").open()))
    assert len(rows) == 4 and float(rows[0]["ismc_total_mae"]) == serial.total_mae["ismc"][0]
    assert {f"diarc_mae_{a}" for a in AXES} <= set(rows[0])
    assert rows[0]["larc-2_diverged"] == "0" and "larc-1_max_error_m" in rows[0]
    assert (folder / "montecarlo_box.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]


def test_cli_user_trajectory_file_reaches_workers(tmp_path, capsys):
    """A trajectory from FILE.py:FUNC travels to worker processes by value (cloudpickle)."""
    pytest.importorskip("cloudpickle")
    f = tmp_path / "line.py"
    f.write_text("import casadi as ca\n\ndef path(t):\n"
                 "    return 1.5 * t, 10 * ca.sin(0.02 * t), 10 + 0 * t\n")
    argv = ["montecarlo", "--runs", "2", "--trajectory", f"{f}:path", "--duration", "110",
            "--dt", "0.02", "--json"]
    results = []
    for workers in ("1", "2"):
        assert _cli([*argv, "--workers", workers]) == 0
        results.append(json.loads(capsys.readouterr()[0])["summary"])
    assert results[0] == results[1]
    assert math.isfinite(results[0]["ismc"]["total_mae"]["median"])


@pytest.mark.parametrize("argv", [
    ["--runs", "many"], ["--runs", "0"], ["--trajectory", "spiral"], ["--disturbance", "3"],
    ["--controllers", "ismc,lqr"], ["--dt", "0.5"], ["--duration", "50"],
    ["--scheduler", "nowhere"], ["--vary", "weather"], ["--vary", ","],
])
def test_cli_bad_input(capsys, argv):
    assert _cli(["montecarlo", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("auvctl montecarlo: error: ")


def test_dask_matches_local(base, serial):
    pytest.importorskip("distributed")
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        res = mc.run_montecarlo(base, ("ismc", "diarc"), runs=4, seed=7,
                                scheduler=cluster.scheduler_address)
    assert res.info["backend"] == "dask"
    for c in serial.controllers:
        assert np.array_equal(res.total_mae[c], serial.total_mae[c])


# ------------------------------------------------------------------ LARC, diverged, start-up

def test_larc_columns(base, with_larc, serial):
    res = with_larc
    assert res.controllers == ("ismc", "diarc", "larc-1", "larc-2")
    for c in res.controllers:
        assert np.all(np.isfinite(res.total_mae[c])) and res.summary[c]["diverged"] == 0
    # samples do not depend on the study: DIARC (= the learning's trial 0) and ISMC as before
    for c in ("ismc", "diarc"):
        assert np.array_equal(res.total_mae[c], serial.total_mae[c][:3])
    # LARC-1 and LARC-2 are learning trials on the *same* sample (phases fixed across trials)
    for i in range(3):
        scn = mc.sample_scenario(base, res.draws[i])
        ilc = learn(scn, 2, base="diarc", startup_time=30.0)
        assert [res.total_mae[c][i] for c in ("diarc", "larc-1", "larc-2")] == ilc.totals
    assert np.all(res.total_mae["larc-2"] < res.total_mae["larc-1"])
    assert np.all(res.total_mae["larc-1"] < res.total_mae["diarc"])
    tm = res.total_mae
    frac = np.mean((tm["larc-1"] < tm["diarc"]) & (tm["diarc"] < tm["ismc"]))
    assert res.ordering == {mc.ORDERING: frac}
    assert res.info["learning"]["iterations"] == 2 and res.info["learning"]["trial0_is"] == "diarc"
    recs = res.run_records()
    assert [(r["controller"], r["iteration"]) for r in recs[:4]] == [
        ("ismc", 0), ("diarc", 0), ("larc", 1), ("larc", 2)]
    assert recs[3]["metrics"]["total_mae"] == tm["larc-2"][0]


def test_workers_do_not_change_larc(base, with_larc):
    par = mc.run_montecarlo(base, runs=2, seed=7, workers=2)
    for c in with_larc.controllers:
        assert np.array_equal(par.total_mae[c], with_larc.total_mae[c][:2])
        assert np.array_equal(par.max_error[c], with_larc.max_error[c][:2])


def test_startup_blend_is_on_by_default_and_can_be_off(base, serial):
    assert serial.info["startup_blend"] == 30.0 and serial.startup_blend == (30.0,) * 4
    off = mc.run_montecarlo(base, ("diarc",), runs=2, seed=7, startup_blend=False)
    assert off.info["startup_blend"] is None and off.startup_blend == (None, None)
    assert not np.array_equal(off.total_mae["diarc"], serial.total_mae["diarc"][:2])


def test_classify_diverged():
    t = np.arange(0.0, 200.0, 0.5)
    err = np.zeros((t.size, 5))
    err[:, 0] = 3.0
    err[:, 1] = 4.0                                  # |η_1e| = 5 exactly: not beyond
    assert mc.classify(t, err) == {"diverged": False, "max_error": 5.0, "diverged_t": None}
    early = err.copy()
    early[t < 100, 2] = 50.0                         # the start-up does not count
    assert not mc.classify(t, early)["diverged"]
    late = err.copy()
    late[(t >= 150.0) & (t < 151.0), 2] = 2.0        # √29 > 5 m from t = 150 s
    got = mc.classify(t, late)
    assert got["diverged"] and got["diverged_t"] == 150.0
    assert got["max_error"] == pytest.approx(math.sqrt(29.0))
    assert mc.classify(t[:10], err[:10])["diverged"] is False     # never reaches 100 s


def test_why_ismc_leaves_the_path_on_seed0_sample13():
    """Seed 0, sample 13 (helical dive, Disturbance 1): ISMC leaves the path with or without
    the start-up blend. Its belief has m11/m33 = 0.986 (the truth 0.811): ν̇_d holds the
    previous τ (the algebraic loop, broken along the belief flow), and q̇_d's −α̈ feeds
    τ2_prev back with gain ≈ m11/m33 of that model (heave: m33 ẇ = m11 u q + …), so at this
    belief the pitch law is a near-integrator of its own output (1/(1 − g) ≈ 70 against 5.3
    at the truth) and chatters between the limits. A property of the shared kinematics law
    (guidance.kinematics_law), not of ISMC's surface or of the blend."""
    import casadi as ca

    from auvctl import controllers, startup
    from auvctl.simulator import Z_TAU_PREV, build_step, carried_state, simulate, world_vector

    base = Scenario.paper("helical", 1, duration=150.0)
    scn = mc.sample_scenario(base, mc.sample_draws(0, 13, len(base.disturbance.phase)))
    b, t = scn.belief.params, scn.true_params
    assert b.m11 / b.m33 == pytest.approx(0.9858, abs=1e-4) and t.m11 / t.m33 < 0.82
    law = controllers.make("ismc")
    step = build_step(scn, law)
    z = ca.SX.sym("z", step.size1_in(0))
    tau_next = step(z, 10.0, ca.DM.zeros(9), world_vector(scn))[0][Z_TAU_PREV]
    gain = ca.Function("g", [z], [tau_next, ca.jacobian(tau_next, z)[:, Z_TAU_PREV]])
    z0 = carried_state(scn, law)                      # on the path at t = 10 s, cruising,
    z0[0:3] = scn.trajectory.position(10.0)           # w = 0: u²/(u² + w²) = 1
    z0[3:5] = scn.trajectory.angles(10.0)[0:2]
    z0[5] = scn.trajectory.U_d(10.0)
    tau, J = (np.array(v) for v in gain(z0))
    tau_max = np.asarray(scn.limits.tau_max)
    assert 0 < tau[0, 0] < tau_max[0] and np.all(np.abs(tau[1:, 0]) < tau_max[1:])  # unsaturated
    assert J[1, 1] == pytest.approx(b.m11 / b.m33, abs=2e-3)
    assert J[2, 2] == pytest.approx(b.m11 / b.m22, abs=5e-3)      # yaw: ṙ_d's −β̈, the same
    assert J[0, :].tolist() == [0.0, 0.0, 0.0]        # surge has no such loop
    for blend in (None, startup.blend_input(scn)):
        run = simulate(scn, "ismc", ilc=blend)
        assert mc.classify(run.t, run.errors)["diverged"]


def _fake_record(sample, total, diverged=False, error=None):
    if error is not None:
        rec = mc._failed(error)
    else:
        rec = {"total_mae": total, "total_mse": total, "mae": [total / 5] * 5,
               "mse": [total / 5] * 5, "violations": {"pitch": 0}, "error": None,
               "path": "compiled", "diverged": diverged,
               "max_error": 12.0 if diverged else 0.2, "diverged_t": 130.0 if diverged else None}
    return rec


def test_diverged_counted_apart_from_errors(base):
    """A diverged run keeps its (finite) score and is listed under diverged; an error is +inf
    and listed under failures; the table shows both columns."""
    cols = ("ismc", "diarc", "larc-1")
    records = []
    for i, (d_div, d_err) in enumerate([(False, None), (True, None), (False, "non-finite"),
                                        (False, None)]):
        res = {"ismc": _fake_record(i, 1.0), "diarc": _fake_record(i, 40.0 if d_div else 1.2,
                                                                   d_div, d_err),
               "larc-1": _fake_record(i, 0.5)}
        records.append({"draws": mc.sample_draws(7, i, 2), "results": res, "startup_blend": 30.0})
    r = mc._assemble(base, cols, 4, 7, records, {"wall_s": 1.0, "startup_blend": 30.0})
    s = r.summary["diarc"]
    assert (s["failed"], s["diverged"]) == (1, 1)
    assert r.failures["diarc"] == ((2, "non-finite"),)
    assert r.diverged["diarc"] == ((1, 130.0, 12.0),)
    assert r.total_mae["diarc"][1] == 40.0 and math.isinf(r.total_mae["diarc"][2])
    assert r.summary["ismc"]["diverged"] == 0 == r.summary["ismc"]["failed"]
    # LARC-1 < DIARC < ISMC: never (DIARC is worse than ISMC in every sample here)
    assert r.ordering == {mc.ORDERING: 0.0}
    recs = {(x["controller"], x["sample"]): x for x in r.run_records()}
    assert recs[("diarc", 1)]["diverged"] is True and recs[("diarc", 1)]["error"] is None
    assert recs[("diarc", 2)]["diverged"] is None and recs[("diarc", 2)]["metrics"] is None
    assert recs[("diarc", 2)]["error"] == "non-finite"
    assert recs[("larc", 0)]["iteration"] == 1
    assert [row["diarc_diverged"] for row in r.rows()] == [0, 1, -1, 0]
    text = format_table(r)
    header = next(line for line in text.splitlines() if line.startswith("controller"))
    assert header.split()[-2:] == ["errors", "diverged"]
    diarc_row = next(line for line in text.splitlines() if line.startswith("DIARC "))
    assert diarc_row.split()[-2:] == ["1", "1"]
    assert "diverged DIARC (1): samples 1" in text and "errors DIARC (1): samples 2" in text
    assert "LARC-1 < DIARC < ISMC (total MAE) in 0.0 % of samples" in text
    assert max(len(line) for line in text.splitlines()) <= 100


def test_cli_table_shows_diverged_and_blend(capsys):
    argv = ["montecarlo", "--runs", "2", "--seed", "7", "--duration", "120", "--dt", "0.02",
            "--workers", "1", "--controller", "ismc,diarc", "--quiet"]
    assert _cli(argv) == 0
    out = capsys.readouterr()[0]
    assert "errors" in out and "diverged" in out.splitlines()[2]
    assert "start-up blend: on" in out
    assert _cli([*argv, "--no-startup-blend"]) == 0
    assert "start-up blend: off" in capsys.readouterr()[0]
    assert max(len(line) for line in out.splitlines()) <= 100


def test_result_to_xarray_and_plot(with_larc):
    ds = with_larc.to_xarray()
    assert list(ds["column"].values) == list(with_larc.controllers)
    assert list(ds["label"].values) == [c.label for c in with_larc.columns]
    c = with_larc.controllers[-1]
    np.testing.assert_array_equal(ds["total_mae"].sel(column=c).values, with_larc.total_mae[c])
    assert ds.attrs["seed"] == with_larc.seed
    fig = with_larc.plot()
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels[-1].startswith("LARC-")


def test_any_registered_law_runs_in_a_study(base):
    res = mc.run_montecarlo(base, ("diarc", "larc"), runs=2, law="model", iterations=1)
    assert res.info["learning"]["method"] == "model"
    assert np.all(res.total_mae["larc-1"] < res.total_mae["diarc"])


def test_vary_applies_only_the_chosen_sources(base):
    d = mc.sample_draws(7, 3, 2)
    only_phases = mc.sample_scenario(base, d, ("phases",))
    assert only_phases.belief == base.belief and only_phases.x0 == base.x0
    assert only_phases.disturbance.phase == d["phase"]
    only_beliefs = mc.sample_scenario(base, d, mc.check_vary("beliefs"))
    assert only_beliefs.belief == mc.sample_scenario(base, d).belief != base.belief
    assert only_beliefs.x0 == base.x0 and only_beliefs.disturbance.phase == base.disturbance.phase
    assert mc.check_vary(" Phases ,beliefs") == ("beliefs", "phases")
    with pytest.raises(FieldError, match="beliefs, offsets, phases"):
        mc.check_vary("beliefs,weather")


def test_vary_is_recorded_and_a_resume_keeps_it(tmp_path, capsys, base):
    res = mc.run_montecarlo(base, ("ismc",), runs=2, seed=7, workers=1, vary="offsets")
    assert res.vary == ("offsets",) and res.to_dict()["info"]["vary"] == ["offsets"]
    rows = res.rows()
    assert all(r["belief_seed"] is None for r in rows) and any(r["dx"] != 0 for r in rows)
    assert res.to_xarray().attrs["vary"] == "offsets"
    out = tmp_path / "study"
    args = ["montecarlo", "--controller", "ismc", "--runs", "2", "--duration", "120",
            "--dt", "0.02", "--vary", "beliefs", "--out", str(out), "--quiet", "--workers", "1"]
    assert _cli(args) == 0
    study = json.loads((out / "montecarlo_study.json").read_text())
    assert study["montecarlo"]["vary"] == ["beliefs"]
    saved = json.loads((out / "montecarlo.json").read_text())
    assert saved["info"]["vary"] == ["beliefs"]
    capsys.readouterr()
    assert _cli(["montecarlo", "--resume", str(out), "--vary", "phases"]) == 2
    assert "--vary" in capsys.readouterr().err
    assert _cli(["montecarlo", "--resume", str(out), "--quiet", "--workers", "1"]) == 0
    again = json.loads((out / "montecarlo.json").read_text())
    assert again["info"]["vary"] == ["beliefs"] and again["summary"] == saved["summary"]
