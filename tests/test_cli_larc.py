"""``auvctl simulate --controller larc``: learning trials through the run specification."""

from __future__ import annotations

import json

import pytest

from auvctl import Scenario, simulate
from auvctl import ilc as ilc_mod
from auvctl.cli import main
from auvctl.ilc import SerialILC, learn
from auvctl.simulator import SimulationError
from auvctl.spec import RunSpec

SHORT = ["--duration", "150", "--dt", "0.05"]


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_has_one_run_per_trial_and_learning_helps(capsys, tmp_path):
    out_dir = tmp_path / "larc"
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "diarc,larc",
                         "--iterations", "2", "--json", "--out", out_dir)
    assert code == 0, err
    runs = json.loads(out)["runs"]
    assert [(r["controller"], r["iteration"]) for r in runs] == [
        ("diarc", 0), ("larc", 0), ("larc", 1), ("larc", 2)]
    totals = [r["metrics"]["total_mae"] for r in runs]
    assert totals[1] == pytest.approx(totals[0], abs=1e-12)      # trial 0 is plain DIARC
    assert totals[3] < totals[2] < totals[1]
    names = {p.name for p in out_dir.iterdir()}
    assert {"learning_curve.png", "learned_signals.png", "ilc_feedforward.npz"} <= names
    cfg = json.loads((out_dir / "config.json").read_text())
    assert cfg["spec"]["iterations"] == 2 and cfg["spec"]["ilc_gains"] == [0.4, 0.4, 0.3]

    # resume from the saved feedforward: equals learning one trial further from scratch
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", "--iterations",
                         "1", "--ilc-init", out_dir / "ilc_feedforward.npz", "--json")
    assert code == 0, err
    resumed = json.loads(out)["runs"]
    sc = RunSpec(duration=150.0, dt=0.05).build().scenario
    direct = learn(sc, 4, base="diarc", ilc=SerialILC())
    assert resumed[0]["metrics"]["total_mae"] == pytest.approx(direct.totals[3], rel=1e-9)
    assert resumed[1]["metrics"]["total_mae"] == pytest.approx(direct.totals[4], rel=1e-9)


@pytest.mark.parametrize("args,flag", [
    (["--ilc-gains", "0.4,1.5,0.3"], "--ilc-gains"), (["--ilc-gains", "0.4,0.4"], "--ilc-gains"),
    (["--ilc-gains", "0,0.4,0.3"], "--ilc-gains"), (["--ilc-cutoff", "10"], "--ilc-cutoff"),
    (["--iterations", "0"], "--iterations"), (["--iterations", "1.5"], "--iterations"),
    (["--base", "pid"], "--base"), (["--ilc-window", "40,10"], "--ilc-window"),
    (["--ilc-init", "nope.npz"], "--ilc-init"),
])
def test_bad_learning_flags_exit_2(capsys, args, flag):
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", *args)
    assert code == 2 and out == ""
    assert err.startswith(f"auvctl simulate: error: {flag}: ") and err.count("\n") == 1, err


def test_a_failing_trial_keeps_the_trials_done(capsys, tmp_path, monkeypatch):
    calls = {"n": 0}
    real = ilc_mod.simulate

    def flaky(*a, **k):                 # the second learning trial blows up
        calls["n"] += 1
        if calls["n"] == 3:
            raise SimulationError("non-finite value at t = 12.00 s (forced)")
        return real(*a, **k)

    monkeypatch.setattr(ilc_mod, "simulate", flaky)
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "ismc,larc",
                         "--iterations", "3", "--out", out_dir, "--json")
    assert code == 1
    assert "learning trial 2" in err and "written" in err and "Traceback" not in err
    runs = json.loads(out)["runs"]
    assert [(r["controller"], r["iteration"]) for r in runs] == [
        ("ismc", 0), ("larc", 0), ("larc", 1)]                    # kept and written
    assert (out_dir / "timeseries_larc_it1.npz").is_file()
    assert (out_dir / "ilc_feedforward.npz").is_file()


def test_learning_on_ismc_is_available():
    sc = Scenario.paper("helical", 1, duration=150.0, dt=0.05)
    res = learn(sc, 1, base="ismc")
    assert res.base == "ismc"
    assert res.totals[0] == pytest.approx(simulate(sc, "ismc").metrics.total_mae, abs=1e-12)
    assert res.totals[1] < res.totals[0]


def test_ilc_check_exit_codes(capsys):
    code, out, err = run(capsys, "ilc-check", "--base", "ismc", "--json")
    assert code == 0, err
    cert = json.loads(out)["certificate"]
    assert cert["holds"] and cert["sup"] < 1
    code, out, _ = run(capsys, "ilc-check", "--base", "ismc", "--ilc-cutoff", "3")
    assert code == 1 and "DOES NOT HOLD" in out        # too wide a Q: the bound passes 1
    code, _, err = run(capsys, "ilc-check", "--ilc-cutoff", "80")
    assert code == 2 and err.startswith("auvctl ilc-check: error: --ilc-cutoff: ")


def test_ilc_method_model_learns_fast_and_design_is_certified(capsys):
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", "--ilc-method",
                         "model", "--iterations", "1", "--json")
    assert code == 0, err
    totals = [r["metrics"]["total_mae"] for r in json.loads(out)["runs"]]
    assert totals[1] < 0.5 * totals[0]
    code, out, err = run(capsys, "ilc-design", "--base", "ismc", "--json")
    assert code == 0, err
    design = json.loads(out)["design"]
    assert design["certified"] and design["sup"] <= 1 - design["margin"]


@pytest.mark.parametrize("args,flag", [
    (["--ilc-method", "newton"], "--ilc-method"),
    (["--ilc-method", "model", "--ilc-init", "x.npz"], "--ilc-init"),
])
def test_bad_ilc_method_flags(capsys, args, flag):
    code, _, err = run(capsys, "simulate", *SHORT, "--controller", "larc", *args)
    assert code == 2 and err.startswith(f"auvctl simulate: error: {flag}: "), err


def test_spec_methods_match_the_library():
    from auvctl import ilc_methods, spec
    assert set(spec.ILC_METHODS) == set(ilc_methods.METHODS)


def test_top_level_learn_takes_a_spec_or_a_scenario():
    import auvctl
    spec = auvctl.RunSpec(duration=150.0, dt=0.05, controller=("larc",), iterations=1,
                          ilc_gains=(0.5, 0.5, 0.5))
    from_spec = auvctl.learn(spec)
    sc = spec.build().scenario
    direct = learn(sc, 1, ilc=SerialILC(gains=(0.5, 0.5, 0.5)))
    assert from_spec.totals == pytest.approx(direct.totals, abs=1e-12)
    assert from_spec.totals[0] == pytest.approx(simulate(sc, "diarc").metrics.total_mae,
                                                abs=1e-12)
    with pytest.raises(ValueError, match="RunSpec or a Scenario"):
        auvctl.learn("helical")
