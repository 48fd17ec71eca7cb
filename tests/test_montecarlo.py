"""Monte Carlo: sampling rule, independence from the worker count, summary, CLI, Dask."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from auvctl import montecarlo as mc
from auvctl import results
from auvctl.cli import main
from auvctl.metrics import AXES
from auvctl.scenarios import Scenario

BASE = dict(trajectory="helical", disturbance=1, duration=120.0, dt=0.02)


@pytest.fixture(scope="module")
def base():
    return Scenario.paper(**BASE)


@pytest.fixture(scope="module")
def serial(base):
    return mc.run_montecarlo(base, ("ismc", "diarc"), runs=4, seed=7, workers=1)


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
    assert results.jsonable({"a": math.inf}) == {"a": None}


@pytest.mark.parametrize("kw, match", [
    (dict(runs=0), "runs"), (dict(seed=-1), "seed"), (dict(workers=0), "workers"),
    (dict(controllers=("lqr",)), "controller"), (dict(path="gpu"), "path"),
    (dict(scheduler="localhost"), "scheduler"),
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
    assert [(r["controller"], r["sample"]) for r in d["runs"]] == [
        (c, i) for i in range(4) for c in ("ismc", "diarc")]
    assert d["runs"][2]["metrics"]["total_mae"] == serial.total_mae["ismc"][1]
    folder = tmp_path / "mc"
    assert json.loads((folder / "montecarlo.json").read_text())["n_samples"] == 4
    assert (folder / "montecarlo.json").stat().st_mode & 0o777 == (
        (folder / "montecarlo_samples.csv").stat().st_mode & 0o777)
    rows = list(csv.DictReader((folder / "montecarlo_samples.csv").open()))
    assert len(rows) == 4 and float(rows[0]["ismc_total_mae"]) == serial.total_mae["ismc"][0]
    assert {f"diarc_mae_{a}" for a in AXES} <= set(rows[0])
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
    ["--scheduler", "nowhere"],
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
