"""The ``auvctl`` command, run in-process through ``auvctl.cli.main``.

Short horizons throughout (metrics need t >= 100 s, so most runs report none); CasADi's VM
path (``--sim-path vm``) so no test waits on a C compiler.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auvctl import Scenario, files, paper
from auvctl.cli import main
from auvctl.report import format_report
from auvctl.spec import RunSpec

FAST = ["--duration", "5", "--dt", "0.05", "--sim-path", "vm"]
RUN_KEYS = {"controller", "iteration", "metrics", "violations", "saturation", "case"}
BOUNDS = {"pitch", "u", "v", "w", "q", "r"}

TRAJ_PY = """
import casadi as ca

def leg(t):
    # a straight leg along x at 1.5 m/s with a gentle depth change (m, z down)
    return 1.5 * t, 0 * t, 10 + 2 * ca.sin(0.02 * t)

def two(t):
    return t, t

def boom(t):
    raise RuntimeError("boom")

def steep(t):
    return 0.1 * t, 0 * t, t

def hover(t):
    return 0 * t, 0 * t, 5 + 0 * t

NOT_A_FUNCTION = 3
"""

DIST_PY = """
import casadi as ca

def current(t, nu, params):
    return 5 * ca.sin(0.2 * t), 0, 0, 0.1 * params.m55 * ca.cos(0.1 * t), 2 * nu[4]

def four(t, nu, params):
    return 0, 0, 0, 0

def nan(t, nu, params):
    return float("nan"), 0, 0, 0, 0

def spin(t, nu, params):
    return 0, 0, 0, 0, 2000          # a yaw moment far beyond the 200 N·m of the rudder

def blowup(t, nu, params):
    return 1e300 * ca.exp(t), 0, 0, 0, 0   # finite at t = 0, overflows the plant soon
"""


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def user_files(tmp_path):
    traj = tmp_path / "traj.py"
    traj.write_text(TRAJ_PY)
    dist = tmp_path / "dist.py"
    dist.write_text(DIST_PY)
    (tmp_path / "broken.py").write_text("def f(t):\n    return (\n")
    return traj, dist


# --------------------------------------------------------------------------- happy paths

def test_json_stdout_is_one_object(capsys):
    code, out, err = run(capsys, "simulate", *FAST, "--controller", "ismc,diarc", "--json")
    assert code == 0, err
    doc = json.loads(out)                      # the whole of stdout is one JSON object
    assert isinstance(doc, dict) and out.strip().startswith("{")
    assert [r["controller"] for r in doc["runs"]] == ["ismc", "diarc"]
    for r in doc["runs"]:
        assert RUN_KEYS <= set(r)
        assert r["iteration"] == 0
        assert r["metrics"] is None            # 5 s < 100 s: no metrics
        assert set(r["violations"]) == BOUNDS
        assert all(set(v) == {"count", "first_t"} for v in r["violations"].values())
        assert len(r["saturation"]) == 3 and all(0 <= s <= 1 for s in r["saturation"])
        assert r["case"] == "helical-d1"
    assert doc["case"]["trajectory"] == "helical" and doc["case"]["disturbance"] == "1"
    assert doc["case"]["n_steps"] == 100
    # logs on stderr only (stderr is not a TTY here: no bar, one summary line)
    assert "2 run(s)" in err and "Traceback" not in err


def test_short_run_prints_note_instead_of_table(capsys):
    code, out, err = run(capsys, "simulate", *FAST)
    assert code == 0, err
    assert "no metrics" in out and "t ≥ 100 s" in out
    assert "Total MAE" not in out
    assert "Bound violations" in out and "Inputs on their limits" in out


def test_table_out_folder_and_config_rerun(capsys, tmp_path):
    out_dir = tmp_path / "run"
    code, out, err = run(capsys, "simulate", "--duration", "110", "--dt", "0.05",
                         "--controller", "ismc,diarc", "--sim-path", "vm", "--out", out_dir)
    assert code == 0, err
    rows = ["Total MAE", "Total MSE", "MAE(x_e) [m]", "MSE(x_e) [m²]", "MAE(y_e) [m]",
            "MSE(y_e) [m²]", "MAE(z_e) [m]", "MSE(z_e) [m²]", "MAE(ψ_e) [deg]",
            "MSE(ψ_e) [deg²]", "MAE(θ_e) [deg]", "MSE(θ_e) [deg²]"]
    lines = out.splitlines()
    positions = [next(i for i, ln in enumerate(lines) if ln.startswith(r)) for r in rows]
    assert positions == sorted(positions)      # the paper's row order
    header = next(ln for ln in lines if ln.startswith("Performance index"))
    assert "ISMC" in header and "DIARC" in header
    assert "paper" not in header               # 110 s is not a paper case

    names = {p.name for p in out_dir.iterdir()}
    for f in ("trajectory_3d.png", "position_errors.png", "angle_errors.png",
              "control_inputs_ismc.png", "control_inputs_diarc.png",
              "parameter_estimates_diarc.png", "timeseries_ismc.npz", "timeseries_diarc.npz",
              "metrics.json", "config.json"):
        assert f in names
    assert not [n for n in names if n.endswith(".tmp")]
    with np.load(out_dir / "timeseries_diarc.npz") as npz:
        n = len(npz["t"])
        assert n == 2200
        assert npz["state"].shape == (n, 10) and npz["tau"].shape == (n, 3)
        assert npz["errors"].shape == (n, 5) and npz["nu_d"].shape == (n, 3)
        assert npz["internal_theta_hat1"].shape == (n, 5)
    cfg = files.load_config(out_dir / "config.json")
    assert cfg["spec"].controller == ("ismc", "diarc")
    assert cfg["spec"].duration == 110.0 and cfg["spec"].dt == 0.05
    assert {"auvctl", "casadi", "numpy", "python"} <= set(cfg["versions"])
    assert cfg["scenario"]["name"] == "helical-d1"
    assert set(cfg["simulation_path"]) == {"ismc", "diarc"}
    saved = json.loads((out_dir / "metrics.json").read_text())

    code, out2, err2 = run(capsys, "simulate", "--config", out_dir / "config.json",
                           "--sim-path", "vm", "--json")
    assert code == 0, err2
    rerun = json.loads(out2)
    assert [r["metrics"] for r in rerun["runs"]] == [r["metrics"] for r in saved["runs"]]
    assert all(r["metrics"]["total_mae"] > 0 for r in rerun["runs"])
    assert "differs" not in err2


def test_user_trajectory_and_disturbance_files_run(capsys, tmp_path, user_files, monkeypatch):
    traj, dist = user_files
    out_dir = tmp_path / "user"
    code, out, err = run(capsys, "simulate", "--trajectory", f"{traj}:leg",
                         "--disturbance", f"{dist}:current", *FAST, "--json",
                         "--out", out_dir)
    assert code == 0, err
    doc = json.loads(out)
    case = doc["case"]
    assert doc["runs"][0]["case"] == "traj.leg"
    assert case["trajectory"] == "traj.leg" and case["disturbance"] == "dist.current"
    assert case["x0"][:3] == [0.0, 0.0, 10.0]            # the first reference point
    cfg = files.load_config(out_dir / "config.json")
    assert cfg["spec"].trajectory == f"{traj.resolve()}:leg"
    assert len(cfg["files"]["trajectory"]["sha256"]) == 64
    # a relative FILE path and --initial work too
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "simulate", "--trajectory", "traj.py:leg", "--initial=-1,2,3",
                         *FAST, "--json")
    assert code == 0, err
    assert json.loads(out)["case"]["x0"][:3] == [-1.0, 2.0, 3.0]
    # re-running a config after the file changed warns on stderr
    traj.write_text(TRAJ_PY + "\n# edited\n")
    code, out, err = run(capsys, "simulate", "--config", out_dir / "config.json", "--json",
                         "--sim-path", "vm")
    assert code == 0 and "changed since the run was saved" in err


def test_random_deviation_draws_and_records_a_seed(capsys):
    code, out, err = run(capsys, "simulate", *FAST, "--deviation", "random", "--json")
    assert code == 0, err
    doc = json.loads(out)
    seed = doc["spec"]["seed"]
    assert isinstance(seed, int) and f"drew seed {seed}" in err
    assert doc["case"]["seed"] == seed


@pytest.mark.parametrize("func,strict", [("spin", True), ("blowup", False)])
def test_simulation_error_is_exit_1_without_outputs(capsys, tmp_path, user_files, func,
                                                    strict):
    _, dist = user_files
    out_dir = tmp_path / "failed"
    code, out, err = run(capsys, "simulate", "--disturbance", f"{dist}:{func}", *FAST,
                         *(["--strict"] if strict else []), "--out", out_dir, "--json")
    assert code == 1
    assert "simulation failed" in err and "Traceback" not in err
    assert ("strict" in err) if strict else ("non-finite" in err)
    assert not out_dir.exists() and out == ""


def test_help_version_and_missing_command(capsys):
    assert run(capsys, "--version")[0] == 0
    code, out, _ = run(capsys, "simulate", "--help")
    assert code == 0 and "--trajectory" in out and "--config" in out
    code, _, err = run(capsys)
    assert code == 2 and "missing command" in err


# --------------------------------------------------------------------------- bad inputs

BAD = [
    (["--duration", "0"], "--duration"),
    (["--duration", "-5"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--duration", "inf"], "--duration"),
    (["--duration", "ten"], "--duration"),
    (["--dt", "0"], "--dt"),
    (["--dt", "-0.01"], "--dt"),
    (["--dt", "nan"], "--dt"),
    (["--dt", "0.5"], "--dt"),
    (["--duration", "0.01", "--dt", "0.05"], "--duration"),
    (["--duration", "1e12"], "--duration"),
    (["--trajectory", "spiral"], "--trajectory"),
    (["--trajectory", "{dir}/traj.py"], "--trajectory"),          # FILE without :FUNC
    (["--trajectory", "{dir}/nope.py:leg"], "--trajectory"),      # missing file
    (["--trajectory", "{dir}/traj.py:missing"], "--trajectory"),  # module lacks FUNC
    (["--trajectory", "{dir}/traj.py:NOT_A_FUNCTION"], "--trajectory"),
    (["--trajectory", "{dir}/traj.py:boom"], "--trajectory"),     # FUNC raises
    (["--trajectory", "{dir}/traj.py:two"], "--trajectory"),      # wrong shape
    (["--trajectory", "{dir}/traj.py:steep"], "--trajectory"),    # fails check(): pitch
    (["--trajectory", "{dir}/traj.py:hover"], "--trajectory"),    # fails check(): speed
    (["--trajectory", "{dir}/broken.py:f"], "--trajectory"),      # syntax error
    (["--trajectory", "{dir}/traj.py:"], "--trajectory"),
    (["--disturbance", "3"], "--disturbance"),
    (["--disturbance", "{dir}/dist.py:four"], "--disturbance"),
    (["--disturbance", "{dir}/dist.py:nan"], "--disturbance"),
    (["--disturbance", "{dir}/dist.py"], "--disturbance"),
    (["--controller", "lqr"], "--controller"),
    (["--controller", "ismc,ismc"], "--controller"),
    (["--controller", "ismc,"], "--controller"),
    (["--deviation", "half"], "--deviation"),
    (["--seed", "x"], "--seed"),
    (["--seed", "-1"], "--seed"),
    (["--initial", "1,2"], "--initial"),
    (["--initial", "1,2,nan"], "--initial"),
    (["--sim-path", "gpu"], "--sim-path"),
    (["--config", "{dir}/nope.json"], "--config"),
    (["--config", "{dir}/traj.py"], "--config"),
    (["--config", "{dir}/cfg.json", "--dt", "0.05"], "--config"),
    (["--out", "{dir}/traj.py"], "--out"),                         # a file, not a folder
    (["--frobnicate"], "--frobnicate"),
]


@pytest.mark.parametrize("args,field", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_exit_2_with_one_line(capsys, tmp_path, user_files, args, field):
    (tmp_path / "cfg.json").write_text("{}")
    args = [a.replace("{dir}", str(tmp_path)) for a in args]
    before = set(tmp_path.iterdir())
    code, out, err = run(capsys, "simulate", *args)
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert field in err
    if field != "--frobnicate":                        # argparse's own message otherwise
        assert err.startswith(f"auvctl simulate: error: {field}: "), err
    assert set(tmp_path.iterdir()) == before          # nothing written


def test_bad_input_with_out_creates_nothing(capsys, tmp_path):
    out_dir = tmp_path / "never"
    code, _, _ = run(capsys, "simulate", "--dt", "0.5", "--out", out_dir)
    assert code == 2 and not out_dir.exists()


def test_load_config_errors(tmp_path):
    p = tmp_path / "c.json"
    p.write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match="UTF-8"):
        files.load_config(p)
    p.write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        files.load_config(p)
    p.write_text(json.dumps({"format": files.CONFIG_FORMAT, "version": 1}))
    with pytest.raises(ValueError, match="missing key"):
        files.load_config(p)
    p.write_text(json.dumps({"format": files.CONFIG_FORMAT, "version": 1,
                             "spec": {"trajectory": "helical", "colour": "red"}}))
    with pytest.raises(ValueError, match="unknown key"):
        files.load_config(p)
    spec = dict(RunSpec().to_dict(), duration="long")
    p.write_text(json.dumps({"format": files.CONFIG_FORMAT, "version": 2, "spec": spec}))
    with pytest.raises(ValueError, match="duration"):
        files.load_config(p)
    with pytest.raises(ValueError, match="does not exist"):
        files.load_config(tmp_path / "absent.json")


# --------------------------------------------------------------------------- paper column

def test_paper_case_detection_and_values():
    assert paper.paper_table_key(Scenario.paper("combined", 1)) == "table1"
    assert paper.paper_table_key(Scenario.paper("combined", 2)) == "table2"
    assert paper.paper_table_key(Scenario.paper("helical", 1)) == "table3"
    assert paper.paper_table_key(Scenario.paper("helical", 2)) == "table4"
    assert paper.paper_case(Scenario.paper("helical", 2)) == "helical-d2"
    assert paper.paper_table_key(Scenario.paper("helical", 1, duration=110.0)) is None
    assert paper.paper_table_key(Scenario.paper("helical", 1, "none")) is None
    assert paper.paper_table_key(Scenario.paper("helical", None)) is None
    assert paper.paper_values("table3", "ismc")["total_mae"] == 3.0078
    assert paper.paper_values("table4", "larc", 0) is None                 # plain DIARC
    assert paper.paper_values("table4", "larc", 1)["total_mae"] == 1.5504   # LARC-1
    assert paper.paper_values("table4", "larc", 2)["total_mae"] == 1.0766   # LARC-2
    assert paper.paper_values("table3", "larc", 1)["total_mae"] == paper.paper_tables()[
        "table3"]["LARC"]["total_mae"]
    assert paper.paper_values(None, "ismc") is None
    assert paper.case_label("helical-d1") == "helical-d1 (Table 3)"


def test_report_has_a_paper_column_for_paper_cases():
    scenario = Scenario.paper("helical", 1)
    values = paper.paper_values("table3", "diarc")
    run = {"controller": "diarc", "iteration": 0, "metrics": values, "paper": values,
           "violations": {b: {"count": 0, "first_t": None} for b in BOUNDS},
           "saturation": [0.0, 0.0, 0.0]}
    summary = {"case": files.case_dict(scenario), "runs": [run]}
    text = format_report(summary, scenario)
    header = next(ln for ln in text.splitlines() if ln.startswith("Performance index"))
    assert "DIARC (paper)" in header and "Table 3" in text
    row = next(ln for ln in text.splitlines() if ln.startswith("MAE(ψ_e)"))
    assert row.split()[-2:] == ["1.2420", "1.2420"]


def test_config_v1_files_still_run(capsys, tmp_path):
    """A config written by auvctl 0.1 (spec without vehicle/gains/sim_path) re-runs."""
    v1 = {"trajectory": "helical", "disturbance": "1", "controller": ["ismc"],
          "duration": 5.0, "dt": 0.05, "deviation": "paper", "seed": None, "initial": None,
          "strict": False}
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"format": files.CONFIG_FORMAT, "version": 1, "spec": v1}))
    code, out, err = run(capsys, "simulate", "--config", path, "--sim-path", "vm", "--json")
    assert code == 0, err
    assert json.loads(out)["spec"]["duration"] == 5.0


def test_reserved_controller_says_so(capsys, monkeypatch):
    from auvctl import spec
    monkeypatch.setitem(spec.RESERVED_CONTROLLERS, "nmpc", "is reserved for a future NMPC law")
    code, _, err = run(capsys, "simulate", *FAST, "--controller", "nmpc")
    assert code == 2 and "reserved" in err and "allowed now" in err


# --------------------------------------------------------------------------- fuzz

TOKENS = ["simulate", "--trajectory", "--disturbance", "--controller", "--duration", "--dt",
          "--deviation", "--seed", "--initial", "--strict", "--json", "--sim-path", "helical",
          "combined", "none", "1", "2", "3", "ismc", "diarc", "ismc,diarc", "diarc,",
          "paper", "random", "vm", "0", "-1", "nan", "inf", "1e9", "0.05", "x.py", "x.py:f",
          "1,2,3", "--", "-", ""]


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.one_of(st.sampled_from(TOKENS), st.text(max_size=8)), max_size=8))
def test_fuzz_arguments_never_escape(capsys, args):
    if args and args[0] == "simulate":
        # keep runs that do validate short (last flag wins in argparse)
        args = args + ["--duration", "2", "--dt", "0.05", "--sim-path", "vm"]
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            code = main(args)
        finally:
            os.chdir(cwd)
    _, err = capsys.readouterr()
    assert code in (0, 1, 2)
    assert "Traceback" not in err and "internal error" not in err


JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True),
              st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=6)
SMALL_TIMES = st.sampled_from([0, -1, 0.05, 2, 2.0, "2", None, True, float("nan"),
                               float("inf"), 1e300])


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(raw=st.binary(max_size=200),
       spec_changes=st.dictionaries(
           st.sampled_from(["trajectory", "disturbance", "controller", "deviation", "seed",
                            "initial", "strict", "extra"]), JSON_VALUES, max_size=3),
       duration=SMALL_TIMES, dt=st.sampled_from([0.05, 0, -0.05, 0.5, "x", None]),
       drop=st.sampled_from([None, "spec", "format", "version", "dt"]))
def test_fuzz_config_files_never_escape(capsys, raw, spec_changes, duration, dt, drop):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.json"
        path.write_bytes(raw)                                   # random bytes
        code = main(["simulate", "--config", str(path), "--sim-path", "vm"])
        _, err = capsys.readouterr()
        assert code == 2 and "Traceback" not in err
        spec = dict(RunSpec().to_dict(), duration=duration, dt=dt, **spec_changes)
        cfg = {"format": files.CONFIG_FORMAT, "version": 1, "spec": spec}
        if drop == "spec" or drop in ("format", "version"):
            cfg.pop(drop)
        elif drop == "dt":
            spec.pop("dt")
        path.write_text(json.dumps(cfg))                        # malformed structure
        code = main(["simulate", "--config", str(path), "--sim-path", "vm", "--json"])
        out, err = capsys.readouterr()
    assert code in (0, 1, 2)
    assert "Traceback" not in err and "internal error" not in err
    if code == 0:
        json.loads(out)
