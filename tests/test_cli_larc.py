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
    assert {"learning_curve.png", "learned_signals.png", "timeseries.nc"} <= names
    cfg = json.loads((out_dir / "config.json").read_text())
    assert cfg["spec"]["iterations"] == 2 and cfg["spec"]["ilc_gains"] is None

    # resume from the saved feedforward: equals learning one trial further from scratch
    code, out, err = run(capsys, "simulate", *SHORT, "--controller", "larc", "--iterations",
                         "1", "--ilc-init", out_dir, "--json")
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


PAPER_LEN = ["--duration", "1000", "--dt", "0.05"]     # the paper's case (Table 3), coarse


def _header(text: str, start: str) -> list:
    """The column names of the table whose header line starts with ``start`` (split on two
    or more spaces), every block of a wrapped table joined."""
    import re
    cols = []
    for line in text.splitlines():
        if line.startswith(start):
            cols += re.split(r"\s{2,}", line.strip())[1:]
    return cols


def test_every_trial_in_every_table_with_the_subtotals(capsys):
    args = ["simulate", "--duration", "120", "--dt", "0.05", "--controller", "ismc,larc",
            "--iterations", "3"]
    code, out, err = run(capsys, *args)
    assert code == 0, err
    cols = ["ISMC", "LARC-0", "LARC-1", "LARC-2", "LARC-3"]
    for start in ("Performance index", "Bound", "Input"):
        assert _header(out, start) == cols, (start, out)
    learning = out[out.index("Learning trials of LARC"):]
    trials = [ln.split()[0] for ln in learning.splitlines() if ln.startswith("LARC-")]
    assert trials == cols[1:]                                 # the learning table
    # the law and its base named in the legend and in every table's title
    assert ("LARC-0 … LARC-3: trials 0–3 of LARC, the serial law (Eq. 4) learning on DIARC "
            "(the paper's LARC)") in out
    text = " ".join(out.split())
    assert "trial 0 is DIARC alone" in text and "the base law alone" not in text
    assert text.count("LARC: serial law on DIARC):") == 3       # metrics, bounds, inputs
    assert "Learning trials of LARC (serial law on DIARC; trial 0 is DIARC alone;" in text
    labels = [ln.split("  ")[0] for ln in out.splitlines()]
    assert labels.index("Total MSE") < labels.index("Position MAE [m]") < labels.index(
        "Angle MAE [deg]") < labels.index("MAE(x_e) [m]")

    code, js, err = run(capsys, *args, "--json")
    assert code == 0, err
    runs = json.loads(js)["runs"]
    assert [r["label"] for r in runs] == cols
    for r in runs:                     # the subtotals are the sums of the per-axis values
        m = r["metrics"]
        for kind in ("mae", "mse"):
            assert m[f"position_{kind}"] == m[kind]["x"] + m[kind]["y"] + m[kind]["z"]
            assert m[f"angle_{kind}"] == m[kind]["theta"] + m[kind]["psi"]
        row = next(ln for ln in out.splitlines() if ln.startswith("Position MAE [m]"))
        k = cols.index(r["label"])
        assert row.split()[3 + k] == f"{m['position_mae']:.4f}"
        assert r["init"] is None


@pytest.mark.parametrize("flags, label, law", [
    ([], "LARC-1", "LARC: serial law on DIARC"),
    (["--base", "ismc"], "LARC-1 (ISMC)", "LARC: serial law on ISMC"),
    (["--ilc-method", "model"], "LARC-1 (model)", "LARC: model law on DIARC"),
    (["--ilc-gains", "0.5,0.5,0.5"], "LARC-1", "LARC: serial law on DIARC"),
])
def test_the_paper_value_only_beside_the_paper_larc(capsys, flags, label, law):
    code, out, err = run(capsys, "simulate", *PAPER_LEN, "--controller", "diarc,larc",
                         "--iterations", "1", *flags)
    assert code == 0, err
    header = _header(out, "Performance index")
    assert "paper: Table 3" in out and "DIARC (paper)" in header and label in header
    assert law in " ".join(out.split())
    paper_larc = not flags
    assert (f"{label} (paper)" in header) is paper_larc
    assert ("(the paper's LARC)" in out) is paper_larc
    assert ("not the paper's LARC: no paper values beside it" in " ".join(out.split())) is (
        not paper_larc)
    learning_rows = [ln for ln in out.splitlines() if ln.startswith(label + " ")]
    assert learning_rows and learning_rows[-1].split()[-1] == ("1.4609" if paper_larc else "—")


def test_ilc_init_header_says_trial_0_has_the_loaded_feedforward(capsys, tmp_path):
    import numpy as np
    first = learn(RunSpec(duration=1000.0, dt=0.05, controller=("larc",), iterations=1))
    ff = tmp_path / "ilc_feedforward.npz"                  # as a larc run saves it
    np.savez(ff, U=first.feedforward)
    code, out, err = run(capsys, "simulate", *PAPER_LEN, "--controller", "larc", "--iterations",
                         "1", "--ilc-init", ff)
    assert code == 0, err
    text = " ".join(out.split())
    assert "trial 0 is DIARC alone" not in text and "the base law alone" not in text
    assert f"trial 0 is DIARC with the feedforward loaded from {ff} (--ilc-init)" in text
    assert f"trial 0 is DIARC with the feedforward of {ff};" in text     # learning table
    assert "(paper)" not in " ".join(_header(out, "Performance index"))  # not the paper's LARC
    code, js, err = run(capsys, "simulate", *PAPER_LEN, "--controller", "larc", "--iterations",
                        "1", "--ilc-init", ff, "--json")
    runs = json.loads(js)["runs"]
    assert [r["init"] for r in runs] == [str(ff)] * 2 and all(r["paper"] is None for r in runs)
