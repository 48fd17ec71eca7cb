"""``auvctl simulate --controller larc``: learning trials through the run specification."""

from __future__ import annotations

import json

import pytest

from auvctl import simulate
from auvctl.cli import main
from auvctl.learning import SerialILC, learn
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
    assert cfg["spec"]["iterations"] == 2 and cfg["spec"]["ilc_gains"] is None

    # resume from the saved feedforward: equals learning one trial further from scratch
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", "--iterations",
                         "1", "--ilc-init", out_dir / "ilc_feedforward.npz", "--json")
    assert code == 0, err
    resumed = json.loads(out)["runs"]
    sc = RunSpec(duration=150.0, dt=0.05).build().scenario
    direct = learn(sc, 4, base="diarc", method=SerialILC())
    assert resumed[0]["metrics"]["total_mae"] == pytest.approx(direct.totals[3], rel=1e-9)
    assert resumed[1]["metrics"]["total_mae"] == pytest.approx(direct.totals[4], rel=1e-9)


@pytest.mark.parametrize("args,flag,why", [
    (["--ilc-method", "newton"], "--ilc-method", "unknown learning law"),
    (["--ilc-method", "model", "--ilc-init", "x.npz"], "--ilc-init", "no such file"),
    (["--ilc-method", "model", "--ilc-gains", "0.5,0.5,0.5"], "--ilc-gains",
     "not used by ilc_method model (it takes: ilc_cutoff, ilc_window)"),
    (["--ilc-method", "gradient", "--ilc-cutoff", "0.5"], "--ilc-cutoff",
     "not used by ilc_method gradient (it takes: ilc_window)"),
    (["--ilc-method", "model", "--ilc-cutoff", "60"], "--ilc-cutoff", "Nyquist"),
])
def test_bad_ilc_method_flags(capsys, args, flag, why):
    code, _, err = run(capsys, "simulate", *SHORT, "--controller", "larc", *args)
    assert code == 2 and err.startswith(f"auvctl simulate: error: {flag}: "), err
    assert why in err and "Traceback" not in err and err.count("\n") == 1


@pytest.mark.slow
def test_an_option_a_law_takes_reaches_it_and_is_recorded(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", "--ilc-method",
                         "model", "--ilc-cutoff", "0.1", "--iterations", "1", "--out",
                         tmp_path, "--json")
    assert code == 0, err
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["spec"]["ilc_cutoff"] == 0.1 and cfg["spec"]["ilc_gains"] is None
    spec = RunSpec.from_dict(cfg["spec"])
    assert spec.learning_law().cutoff_hz == 0.1


def test_help_lists_the_registered_laws(capsys):
    from auvctl.learning import law_names
    assert main(["simulate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--ilc-method {" + ",".join(law_names()) + ",FILE.py:Class}" in text
    for name in law_names():
        assert RunSpec(ilc_method=name).learning_law().name == name


def test_a_config_of_0_2_with_every_default_still_loads():
    """0.2 wrote ilc_gains/ilc_cutoff/ilc_window for every law; they meant the law's default."""
    old = {"controller": ["larc"], "ilc_method": "gradient", "ilc_gains": [0.4, 0.4, 0.3],
           "ilc_cutoff": 0.15, "ilc_window": [10.0, 40.0]}
    spec = RunSpec.from_dict(old)
    assert spec.ilc_gains is None and spec.ilc_cutoff is None
    assert spec.ilc_window == (10.0, 40.0)                # the gradient law takes a window
    with pytest.raises(ValueError, match="not used by ilc_method gradient"):
        RunSpec.from_dict({**old, "ilc_gains": [0.5, 0.5, 0.5]})   # a given value: refused


def test_top_level_learn_takes_a_spec_or_a_scenario():
    import auvctl
    spec = auvctl.RunSpec(duration=150.0, dt=0.05, controller=("larc",), iterations=1,
                          ilc_gains=(0.5, 0.5, 0.5))
    from_spec = auvctl.learn(spec)
    sc = spec.build().scenario
    direct = learn(sc, 1, method=SerialILC(gains=(0.5, 0.5, 0.5)))
    assert from_spec.totals == pytest.approx(direct.totals, abs=1e-12)
    assert from_spec.totals[0] == pytest.approx(simulate(sc, "diarc").metrics.total_mae,
                                                abs=1e-12)
    with pytest.raises(ValueError, match="RunSpec or a Scenario"):
        auvctl.learn("helical")
