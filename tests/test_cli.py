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
              "parameter_estimates_diarc.png", files.TIMESERIES_FILE,
              "metrics.json", "config.json"):
        assert f in names
    assert any(n.startswith("control_inputs") for n in names)
    assert not [n for n in names if n.endswith((".tmp", ".npz"))]
    ds = files.read_dataset(out_dir / files.TIMESERIES_FILE)
    n = ds.sizes["time"]
    assert n == len(range(0, 2200, 5))        # every 0.25 s at dt = 0.05 s (files.STORED_DT)
    assert list(ds["controller"].values) == ["ismc", "diarc"]
    assert ds["state"].shape == (2, 1, n, 10) and ds["tau"].shape == (2, 1, n, 3)
    assert ds["errors"].shape == (2, 1, n, 5) and ds["nu_d"].shape == (2, 1, n, 3)
    assert ds["internal_theta_hat1"].sel(controller="diarc").shape == (1, n, 5)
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
    # re-running a config after the file changed: refused unless --trust-config
    traj.write_text(TRAJ_PY + "\n# edited\n")
    code, out, err = run(capsys, "simulate", "--config", out_dir / "config.json", "--json",
                         "--sim-path", "vm")
    assert code == 2 and "--trust-config" in err and not out, err
    code, out, err = run(capsys, "simulate", "--config", out_dir / "config.json", "--json",
                         "--sim-path", "vm", "--trust-config")
    assert code == 0 and "changed since the run was saved" in err


def test_random_deviation_draws_and_records_a_seed(capsys):
    code, out, err = run(capsys, "simulate", *FAST, "--deviation", "random", "--json")
    assert code == 0, err
    doc = json.loads(out)
    seed = doc["spec"]["seed"]
    assert isinstance(seed, int) and f"drew seed {seed}" in err
    assert doc["case"]["seed"] == seed


# (a yaw moment beyond the limits under --strict is now refused before the run: exit 2,
# test_strict_prerun_warning_is_exit_2_before_any_simulation below)
@pytest.mark.parametrize("func,strict", [("blowup", False)])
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


# --------------------------------------- vehicle-aware defaults, pre-run checks and --strict

MODELS = Path(__file__).resolve().parent.parent / "examples" / "models"
TORPEDO = MODELS / "torpedo_like.py"
REMUS = MODELS / "remus100.py"
SWAY_PY = """
import casadi as ca

def gust(t, nu, params):
    # a sway force (no actuator, so no pre-run warning) from t = 101 s: bounds break then
    return 0, ca.if_else(t > 101, 1500, 0), 0, 0, 0
"""


def _never(*args, **kw):
    raise AssertionError("a simulation started")


@pytest.fixture
def no_simulation(monkeypatch):
    """Every command's entry into simulating or computing fails the test if called."""
    import auvctl.cli.ilc_check as ilc_check
    import auvctl.cli.ilc_design as ilc_design
    import auvctl.cli.montecarlo as mc
    import auvctl.cli.simulate as sim
    for module, name in ((sim, "simulate"), (sim, "learn"), (mc, "run_montecarlo"),
                         (ilc_check, "certify"), (ilc_design, "design")):
        monkeypatch.setattr(module, name, _never)


@pytest.mark.parametrize("command", [["simulate"], ["simulate", "--controller", "larc"],
                                     ["montecarlo", "--runs", "2"], ["ilc-check"],
                                     ["ilc-design"]])
def test_strict_prerun_warning_is_exit_2_before_any_simulation(capsys, no_simulation,
                                                               command):
    code, out, err = run(capsys, *command, "--model", TORPEDO, "--strict", "--quiet")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    name = command[0]
    assert lines[0].startswith(f"auvctl {name}: error: --gains: the paper's built-in gains: "
                               "D_max = (110, 50, 50) exceeds 0.5 × the input limits "
                               "(40, 5, 5)")


def test_the_same_warning_comes_before_the_run_without_strict(capsys, monkeypatch):
    import auvctl.cli.simulate as sim
    from auvctl.simulator import SimulationError

    def marked(*args, **kw):
        print("SIMULATING", file=__import__("sys").stderr)
        raise SimulationError("stopped by the test")
    monkeypatch.setattr(sim, "simulate", marked)
    code, _, err = run(capsys, "simulate", "--model", TORPEDO, "--quiet")
    _, _, strict_err = run(capsys, "simulate", "--model", TORPEDO, "--strict", "--quiet")
    assert code == 1
    first, *rest = err.splitlines()
    assert first == strict_err.strip().replace("simulate: error: ", "simulate: warning: ", 1)
    assert rest[0] == "SIMULATING"


def test_strict_disturbance_beyond_the_limits_is_exit_2(capsys, tmp_path, user_files,
                                                        no_simulation):
    _, dist = user_files
    code, _, err = run(capsys, "simulate", "--disturbance", f"{dist}:spin", *FAST,
                       "--strict", "--out", tmp_path / "o")
    assert code == 2 and not (tmp_path / "o").exists()
    assert err.startswith("auvctl simulate: error: --disturbance: dist.spin: the disturbance "
                          "peaks at (0, 0, 2000) along the reference, above 0.5 × the input "
                          "limits (800, 200, 200) in yaw")


def test_strict_after_run_verdicts_are_exit_1(capsys, tmp_path):
    gust = tmp_path / "sway.py"
    gust.write_text(SWAY_PY)
    args = ["simulate", "--disturbance", f"{gust}:gust", "--controller", "diarc",
            "--duration", "110", "--dt", "0.04", "--sim-path", "vm", "--quiet"]
    code, out, err = run(capsys, *args)
    assert code == 0 and "Metrics" in out
    assert "auvctl simulate: warning: diarc: bound on v violated after t = 100 s" in err
    code, out, strict_err = run(capsys, *args, "--strict", "--out", tmp_path / "o")
    assert code == 1 and "Metrics" in out and (tmp_path / "o" / "config.json").exists()
    assert "auvctl simulate: error: diarc: bound on v violated after t = 100 s" in strict_err
    # the paper's start-up transient (q beyond 0.5 rad/s at t = 0.19 s) is not a verdict
    code, _, err = run(capsys, "simulate", "--controller", "diarc", "--duration", "110",
                       "--strict", "--quiet")
    assert code == 0 and "warning" not in err and "error" not in err


def test_model_default_gains_are_used_and_recorded(capsys, tmp_path):
    out_dir = tmp_path / "remus"
    code, _, err = run(capsys, "simulate", "--model", REMUS, "--controller", "diarc", *FAST,
                       "--dt", "0.04", "--strict", "--out", out_dir, "--json")
    assert code == 0, err
    assert "note: gains: the model file's (remus100_gains.json)" in err
    assert "warning" not in err
    cfg = json.loads((out_dir / "config.json").read_text())
    assert cfg["spec"]["gains"] == json.loads((MODELS / "remus100_gains.json").read_text())
    assert cfg["spec"]["disturbance"] == f"{REMUS.resolve()}:current"
    assert cfg["files"]["disturbance"]["function"] == "current"


# --------------------------------------------------------------------------- one output format
# (issue 17: simulate, montecarlo and reproduce write one netCDF layout; auvctl plot redraws
# any of them from the folder; DIARC is not simulated twice beside LARC)

OUT_SHORT = ["--duration", "20", "--dt", "0.05"]


def _pngs(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.png"))}


@pytest.fixture(scope="module")
def learning_folder(tmp_path_factory):
    """simulate --controller ismc,diarc,larc --iterations 2 --out DIR (20 s at dt = 0.05 s)."""
    out = tmp_path_factory.mktemp("sim") / "run"
    code = main(["simulate", *OUT_SHORT, "--controller", "ismc,diarc,larc", "--iterations",
                 "2", "--out", str(out), "--quiet", "--json"])
    assert code == 0
    return out


def test_simulate_writes_one_netcdf_and_plot_redraws_it(learning_folder, capsys,
                                                        monkeypatch):
    names = {p.name for p in learning_folder.iterdir()}
    assert files.TIMESERIES_FILE in names and "config.json" in names
    assert not [n for n in names if n.endswith(".npz")]
    ds = files.read_dataset(learning_folder / files.TIMESERIES_FILE)
    assert ds.attrs["command"] == "simulate" and ds.attrs["format"] == files.LAYOUT_FORMAT
    assert list(ds["controller"].values) == ["ismc", "diarc", "larc"]
    assert list(ds["iteration"].values) == [0, 1, 2]
    # LARC-0 is DIARC's run: stored once (its slot empty), read back as DIARC's series
    assert np.all(np.isnan(ds["state"].sel(controller="larc", iteration=0).values))
    assert json.loads(ds.attrs["learning_json"])["larc"]["trial0"] == "diarc"
    case = files.read_case(learning_folder)
    runs = {(r.controller, r.iteration): r for r in case.runs}
    assert set(runs) == {("ismc", 0), ("diarc", 0), ("larc", 0), ("larc", 1), ("larc", 2)}
    np.testing.assert_array_equal(runs[("larc", 0)].state, runs[("diarc", 0)].state)
    assert not np.array_equal(runs[("larc", 1)].state, runs[("diarc", 0)].state)
    # redrawn from the file alone: no simulation, the same PNGs byte for byte
    import auvctl.learning.driver
    import auvctl.simulator

    def boom(*a, **k):
        raise AssertionError("auvctl plot must not simulate")

    for mod in (auvctl.simulator, auvctl.learning.driver):
        monkeypatch.setattr(mod, "simulate", boom)
    before = _pngs(learning_folder)
    assert {"learning_curve.png", "learned_signals.png", "trajectory_3d.png"} <= set(before)
    for p in learning_folder.glob("*.png"):
        p.unlink()
    code, _, err = run(capsys, "plot", learning_folder)
    assert code == 0, err
    assert _pngs(learning_folder) == before


def test_default_output_keeps_shift_and_path_error_at_4_hz(learning_folder):
    """What the certificate work reads from a learning run: each trial's learned shift U and
    its measured path error, at >= 4 Hz in the default output."""
    ds = files.read_dataset(learning_folder / files.TIMESERIES_FILE)
    t = ds["time"].values
    assert np.max(np.diff(t)) <= files.STORED_DT + 1e-12 and ds.attrs["log_dt"] <= 0.25
    case = files.read_case(learning_folder)
    lrn = case.learning["larc"]
    assert [r.iteration for r in lrn.trials] == [0, 1, 2]
    for trial, shift in zip(lrn.trials, lrn.inputs, strict=True):
        assert shift.shape == (len(t), 3) and np.all(np.isfinite(shift))
        assert trial.errors.shape == (len(t), 5) and np.all(np.isfinite(trial.errors))
    assert np.all(lrn.inputs[0] == 0) and np.any(lrn.inputs[2] != 0)
    # the shift for the next trial is kept at every sample (to resume from)
    assert lrn.feedforward_full.shape == (int(20 / 0.05), 3)


def test_ilc_init_reads_a_folder_its_netcdf_and_old_npz(learning_folder, tmp_path):
    from auvctl.spec import load_feedforward

    n = int(20 / 0.05)
    U, rec = load_feedforward(str(learning_folder), n)
    U2, rec2 = load_feedforward(str(learning_folder / files.TIMESERIES_FILE), n)
    np.testing.assert_array_equal(U, U2)
    assert rec["path"] == rec2["path"] and rec["path"].endswith(files.TIMESERIES_FILE)
    np.testing.assert_array_equal(U, files.read_case(learning_folder).learning["larc"]
                                  .feedforward_full)
    old = tmp_path / "ilc_feedforward.npz"
    np.savez(old, U=U, t=np.arange(n) * 0.05)        # the 0.3 file
    U3, _ = load_feedforward(str(old), n)
    np.testing.assert_array_equal(U, U3)
    U4, rec4 = load_feedforward(str(tmp_path), n)
    np.testing.assert_array_equal(U, U4)
    assert rec4["path"].endswith("ilc_feedforward.npz")


def _count_simulations(monkeypatch) -> list:
    import auvctl.cli.simulate as cli_sim
    import auvctl.learning.driver as driver

    calls = []
    for mod in (cli_sim, driver):
        real = mod.simulate

        def counted(*a, _real=real, **k):
            calls.append(getattr(a[1], "name", a[1]) if len(a) > 1 else k.get("controller"))
            return _real(*a, **k)
        monkeypatch.setattr(mod, "simulate", counted)
    return calls


def test_diarc_beside_larc_is_simulated_once(capsys, monkeypatch, learning_folder):
    calls = _count_simulations(monkeypatch)
    code, out, err = run(capsys, "simulate", *OUT_SHORT, "--controller", "diarc,larc",
                         "--iterations", "1", "--json")
    assert code == 0, err
    assert len(calls) == 2                       # LARC-0 (= DIARC) and LARC-1; not 3
    runs = json.loads(out)["runs"]
    assert [(r["controller"], r["iteration"], r["label"]) for r in runs] == [
        ("diarc", 0, "DIARC"), ("larc", 0, "LARC-0"), ("larc", 1, "LARC-1")]
    assert runs[0]["violations"] == runs[1]["violations"]
    assert runs[0]["saturation"] == runs[1]["saturation"]
    # with a resumed feedforward trial 0 is not DIARC: both run
    calls.clear()
    code, out, err = run(capsys, "simulate", *OUT_SHORT, "--controller", "larc,diarc",
                         "--iterations", "1", "--ilc-init", learning_folder, "--json")
    assert code == 0, err
    assert len(calls) == 3
    assert [(r["controller"], r["iteration"]) for r in json.loads(out)["runs"]] == [
        ("larc", 0), ("larc", 1), ("diarc", 0)]


@pytest.mark.parametrize("blend", [False, True])
def test_larc_trial0_is_the_base_run_bit_for_bit(blend):
    """The identity the reuse above rests on, with and without the start-up blend, at a
    decimated stored rate: trial 0 of learning on DIARC equals DIARC alone, every array."""
    from auvctl import learn
    from auvctl.simulator import simulate
    from auvctl.startup import blend_info, blend_input

    spec = RunSpec(controller=("diarc", "larc"), iterations=1, duration=110.0, dt=0.05,
                   initial=(1.0, -0.5, 0.3) if blend else None, startup_blend=blend)
    built = spec.build()
    sc = built.scenario
    T = blend_info(sc, spec.startup_time) if blend else None
    assert (T is not None) == blend
    plain = simulate(sc, built.laws[0], ilc=blend_input(sc, T) if T else None, log_every=5)
    trial0 = learn(sc, **{**built.learning_arguments(1), "log_every": 5}, name="larc").trials[0]
    for k in ("t", "state", "tau", "errors", "nu_d"):
        np.testing.assert_array_equal(getattr(plain, k), getattr(trial0, k))
    assert set(plain.internals) == set(trial0.internals)
    for k, v in plain.internals.items():
        np.testing.assert_array_equal(v, trial0.internals[k])
    assert plain.metrics == trial0.metrics and plain.violations == trial0.violations
    assert plain.info["saturation_fraction"] == trial0.info["saturation_fraction"]


def test_full_keeps_every_sample_and_refuses_log_dt(capsys, tmp_path):
    out = tmp_path / "full"
    code, _, err = run(capsys, "simulate", *OUT_SHORT, "--controller", "diarc", "--full",
                       "--out", out, "--quiet")
    assert code == 0, err
    ds = files.read_dataset(out / files.TIMESERIES_FILE)
    assert ds.sizes["time"] == 400 and ds.attrs["log_every"] == 1
    # --dt 0.025: no pre-run dt warning (auvctl.prerun.DT_MEASURED) beside the one error
    code, _, err = run(capsys, "simulate", *OUT_SHORT, "--dt", "0.025", "--full", "--log-dt",
                       "0.1", "--out", tmp_path / "x")
    assert code == 2 and err.count("\n") == 1 and "--log-dt" in err and "--full" in err
    assert not (tmp_path / "x").exists()


def test_plot_montecarlo_folder_redraws_box_from_samples(capsys, tmp_path, monkeypatch):
    out = tmp_path / "mc"
    code, stdout, err = run(capsys, "montecarlo", "--runs", "2", "--duration", "101", "--dt",
                            "0.05", "--controller", "ismc,diarc", "--workers", "1", "--out", out,
                            "--quiet", "--json")
    assert code == 0, err
    records = json.loads(stdout)["runs"]
    box = (out / "montecarlo_box.png").read_bytes()
    saved = files.read_montecarlo(out)
    assert saved.controllers == ("ismc", "diarc") and saved.runs == 2
    assert [c.label for c in saved.columns] == ["ISMC", "DIARC"]
    for c in saved.controllers:       # the saved samples, exactly
        assert saved.total_mae[c].tolist() == [r["metrics"]["total_mae"] for r in records
                                               if r["controller"] == c]
    import auvctl.montecarlo

    monkeypatch.setattr(auvctl.montecarlo, "run_montecarlo", None)     # nothing re-runs
    (out / "montecarlo_box.png").unlink()
    code, _, err = run(capsys, "plot", out)
    assert code == 0, err
    assert (out / "montecarlo_box.png").read_bytes() == box


def test_plot_refuses_old_npz_folder_in_one_line(capsys, tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    np.savez(old / "timeseries_diarc.npz", t=np.arange(3.0))
    (old / "config.json").write_text("{}")
    code, _, err = run(capsys, "plot", old)
    assert code == 2 and err.count("\n") == 1
    assert f"auvctl simulate --config {old / 'config.json'} --out" in err
    with pytest.raises(ValueError, match="NPZ time series"):
        files.read_case(old)


@pytest.mark.slow
def test_default_output_size_budget(capsys, tmp_path):
    """The budget: simulate --controller larc --iterations 5 --out DIR writes <= 10 MB of data
    files (1000 s at dt = 0.01 s, 6 trials). Checked at its rate on 120 s: data bytes per
    simulated second per trial below 10 MB / (6 x 1000 s)."""
    out = tmp_path / "b"
    code, _, err = run(capsys, "simulate", "--controller", "larc", "--iterations", "5",
                       "--duration", "120", "--out", out, "--quiet")
    assert code == 0, err
    data = sum(p.stat().st_size for p in out.iterdir() if p.suffix != ".png")
    assert data / (6 * 120.0) < 10e6 / (6 * 1000.0)


# --- commands and help (issue 17, item 7): bench flags, plain help, --ilc-design ----------

def _parsers():
    """Every parser of the auvctl command: the top level and one per subcommand."""
    import argparse

    from auvctl.cli import build_parser
    top = build_parser()
    subs = [a for a in top._actions if isinstance(a, argparse._SubParsersAction)]
    return {"auvctl": top, **subs[0].choices}


def test_bench_passes_its_flags_and_json_is_alone_on_stdout(capfd, monkeypatch):
    from auvctl.cli import bench
    script = bench.load_script()
    seen = {}

    def fake_bench(quick=False, log=None):           # talks on stdout, as compilers may
        seen["quick"] = quick
        print("noise from print")
        os.write(1, b"noise at the file descriptor\n")
        log("a progress line")
        return {"quick": quick, "checks": {}}

    monkeypatch.setattr(script, "run_bench", fake_bench)
    assert main(["bench", "--quick", "--json"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out) == {"quick": True, "checks": {}}          # only the JSON
    assert out.count("\n") == 1 and seen == {"quick": True}
    assert "noise from print" in err and "noise at the file descriptor" in err
    assert "bench: a progress line" in err
    monkeypatch.setattr(script, "bench_memory", lambda c, quick: print("x") or [{"q": quick}])
    assert main(["bench", "--memory", "--json"]) == 0
    out, _ = capfd.readouterr()
    assert json.loads(out) == [{"q": False}]


def test_bench_flags_are_the_scripts():
    from auvctl.cli import bench
    script_flags = {s for a in bench.load_script().build_parser()._actions
                    for s in a.option_strings} - {"-h", "--help"}
    assert script_flags == set(bench.OPTIONS)
    cli_flags = {s for a in _parsers()["bench"]._actions for s in a.option_strings}
    assert cli_flags - {"-h", "--help"} == set(bench.OPTIONS)


def test_bench_outside_a_checkout_is_one_line(capsys, monkeypatch, tmp_path):
    from auvctl.cli import bench
    monkeypatch.setattr(bench, "SCRIPT", tmp_path / "missing.py")
    code, out, err = run(capsys, "bench", "--quick")
    assert code == 2 and not out and err.count("\n") == 1 and "source checkout" in err


def test_every_help_text_is_plain():
    import re

    from auvctl.cli.common import plain
    for name, parser in _parsers().items():
        text = parser.format_help()
        assert not re.search(r":[a-z]+:`|``|`[^`\s]", text), (name, text)
    assert plain(":func:`auvctl.frequency.certify`") == "auvctl.frequency.certify"
    assert plain(":class:`~auvctl.learning.SerialILC` and ``x``") == "SerialILC and x"
    assert plain(":doc:`the reference <api>` `y` **z** |Q|·|1 − L·C|") == \
        "the reference y z |Q|·|1 − L·C|"


def test_help_says_how_to_use_dask_and_which_bases_ilc_check_certifies():
    parsers = _parsers()
    mc = " ".join(parsers["montecarlo"].format_help().split())
    for needed in ("dask scheduler", "dask worker tcp://HOST:8786", "pip install "
                   "'auvctl[dask]'", "--scheduler tcp://HOST:8786"):
        assert needed in mc
    check = " ".join(parsers["ilc-check"].format_help().split())
    base = check[check.index("--base {diarc,ismc}", check.index("options:")):]
    assert "default: both" in base[:200] and "default diarc" not in base[:200]


def _design_file(tmp_path, gain=0.75, cutoff_hz=0.1, base="diarc", holds=True, name="d.json"):
    """A design.json as auvctl ilc-design --out writes it (Design.to_dict)."""
    from auvctl.frequency import Certificate
    from auvctl.learning.design import Design
    cert = Certificate(gains=(), cutoff_hz=cutoff_hz, order=2, dt=0.01, scenario="helical-d1",
                       draws=["scenario"], omega=np.array([0.01, 1.0]),
                       entries=[{"controller": base, "trim": "helix", "axis": "along",
                                 "sup": 0.4 if holds else 1.2, "omega_peak": 0.3,
                                 "at_omega0": 0.2, "draw": "scenario"}], required=0.9)
    d = Design(scenario="helical-d1", base=base, gain=gain, cutoff_hz=cutoff_hz, order=2,
               margin=0.1, certificate=cert, predicted={"along": 0.1, "cross": 0.2,
                                                        "vertical": 0.1})
    path = tmp_path / name
    path.write_text(files.to_json(d.to_dict(), indent=1))
    return path


def test_ilc_design_file_sets_the_model_law_and_is_recorded(tmp_path):
    import hashlib

    from auvctl.learning import ModelILC
    path = _design_file(tmp_path)
    spec = RunSpec(controller=("larc",), ilc_design=str(path), duration=120.0)
    assert spec.ilc_method == "model"                          # the law the design is for
    law = spec.learning_law()
    assert isinstance(law, ModelILC)
    assert (law.gain, law.cutoff_hz, law.order) == (0.75, 0.1, 2)
    assert spec.replace(ilc_window=(5.0, 30.0)).learning_law().window == (5.0, 30.0)
    built = spec.build()
    rec = built.files["ilc_design"]
    assert rec == {"path": str(path.resolve()),
                   "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    assert built.spec.ilc_design == str(path.resolve())
    assert RunSpec.from_dict(built.spec.to_dict()) == built.spec      # config.json re-reads it
    assert built.learning_arguments()["method"] == law
    assert not any("ilc_design" in n for n in built.notes)          # its own case and dt
    other = spec.replace(trajectory="combined").build()
    assert any("does not cover" in n for n in other.notes)
    bad = _design_file(tmp_path, holds=False, name="bad.json")
    assert any("does not hold" in n for n in spec.replace(ilc_design=str(bad)).build().notes)


@pytest.mark.parametrize("extra, why", [
    (["--ilc-gains", "0.1,0.1,0.1"], "give either it or ilc_gains (--ilc-gains)"),
    (["--ilc-cutoff", "0.2"], "ilc_cutoff (--ilc-cutoff)"),
    (["--ilc-method", "serial"], "cannot configure --ilc-method serial"),
    (["--ilc-method", "robust"], "ilc_method robust cannot use it"),
    (["--base", "ismc"], "designed and certified for base diarc"),
])
def test_ilc_design_conflicts_are_one_line(capsys, tmp_path, extra, why):
    path = _design_file(tmp_path)
    code, out, err = run(capsys, "simulate", "--controller", "larc", "--ilc-design", path,
                         *extra, *FAST)
    assert code == 2 and not out and err.count("\n") == 1, err
    assert err.startswith(f"auvctl simulate: error: --ilc-design: {path}: ") and why in err


def test_ilc_design_bad_files_are_one_line(capsys, tmp_path):
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps({"format": files.CONFIG_FORMAT, "spec": {}}))
    cert = tmp_path / "certificate.json"
    cert.write_text(json.dumps({"kind": "auvctl.certificate", "sup": 0.5}))
    broken = _design_file(tmp_path, name="broken.json")
    broken.write_text(broken.read_text().replace('"gain": 0.75', '"gain": -1'))
    for path, why in ((tmp_path / "none.json", "no such file (expected design.json written "
                                               "by auvctl ilc-design --out DIR)"),
                      (cfg, "not a design of auvctl ilc-design (it holds keys format, spec"),
                      (cert, "(it holds kind 'auvctl.certificate'; expected design.json"),
                      (broken, "holds a bad design (gain = -1: must be")):
        code, out, err = run(capsys, "simulate", "--controller", "larc", "--ilc-design", path,
                             *FAST)
        assert code == 2 and not out and err.count("\n") == 1, err
        assert err.startswith(f"auvctl simulate: error: --ilc-design: {path}: ") and why in err


def test_gains_error_lists_no_deprecated_name_and_nu_is_refused(capsys, tmp_path):
    import re
    bogus = tmp_path / "bogus.json"
    bogus.write_text(json.dumps({"diarc": {"bogus": 1}}))
    code, _, err = run(capsys, "simulate", "--gains", bogus, *FAST)
    assert code == 2 and "nu_norm" in err and not re.search(r"\bnu\b(?!_)", err), err
    old = tmp_path / "old.json"               # 0.2's spelling, removed in 0.4.0
    old.write_text(json.dumps({"diarc": {"nu": [1.0, 2.0, 3.0]}}))
    code, _, err = run(capsys, "simulate", "--gains", old, "--controller", "diarc", *FAST)
    assert code == 2 and "was removed in auvctl 0.4.0; use nu_norm (rename the key)" in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.slow
def test_simulate_with_ilc_design_records_it_in_config_json(capsys, tmp_path):
    import hashlib
    path = _design_file(tmp_path)
    out = tmp_path / "run"
    code, _, err = run(capsys, "simulate", "--controller", "larc", "--ilc-design", path,
                       "--duration", "110", "--sim-path", "vm", "--out", out, "--quiet")
    assert code == 0, err
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["spec"]["ilc_method"] == "model" and cfg["spec"]["ilc_design"] == str(path)
    assert cfg["files"]["ilc_design"] == {
        "path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
