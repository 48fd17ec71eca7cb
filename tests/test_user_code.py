"""User code contained (issue 18): sys.exit()/Ctrl-C in user files, --config runs only the
files it recorded, plot executes nothing, and the output-folder defects (--out '', JSON null
for --gains/--vehicle, a NaN trajectory, stale temporaries of killed runs)."""

import json
import os

import pytest

from auvctl import files
from auvctl.cli import main

DIST = """\
import sys


def exits(t, nu, params):
    sys.exit(0)


def interrupts(t, nu, params):
    raise KeyboardInterrupt


def calm(t, nu, params):
    return (0.0, 0.0, 0.0, 0.0, 0.0)
"""

MODEL = """\
from auvctl.vehicles.paper import PaperAUV


class Exits(PaperAUV):
    name = "exits"

    def forces(self, s, p):
        import sys
        sys.exit(0)
"""

QUIET_MODEL = """\
from auvctl.vehicles.paper import PaperAUV


class Quiet(PaperAUV):
    name = "quiet"
"""

SHORT = ["--duration", "1", "--controller", "diarc"]


def _run(capsys, *argv):
    code = main(list(argv))
    err = capsys.readouterr().err
    return code, err


def _one_line(err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def dist_file(tmp_path):
    path = tmp_path / "dist.py"
    path.write_text(DIST)
    return path


def test_sys_exit_in_a_disturbance_is_bad_input_naming_the_function(capsys, dist_file):
    code, err = _run(capsys, "simulate", "--disturbance", f"{dist_file}:exits", *SHORT)
    assert code == 2
    line = _one_line(err)
    assert f"{dist_file}:exits" in line and "sys.exit(0)" in line


def test_keyboard_interrupt_in_a_disturbance_exits_130_naming_the_function(capsys, dist_file):
    code, err = _run(capsys, "simulate", "--disturbance", f"{dist_file}:interrupts", *SHORT)
    assert code == 130
    line = _one_line(err)
    assert "interrupted" in line and f"{dist_file}:interrupts" in line


@pytest.mark.parametrize("command", [["simulate", *SHORT], ["regressors"]])
def test_sys_exit_in_a_models_forces_is_bad_input(capsys, tmp_path, command):
    model = tmp_path / "exits_model.py"
    model.write_text(MODEL)
    code, err = _run(capsys, *command, "--model", str(model))
    assert code == 2
    line = _one_line(err)
    assert f"{model}:forces" in line


def test_config_runs_a_changed_file_only_with_trust_config(capsys, tmp_path, dist_file):
    out = tmp_path / "run"
    code, _ = _run(capsys, "simulate", "--disturbance", f"{dist_file}:calm", *SHORT,
                   "--out", str(out))
    assert code == 0
    config = str(out / "config.json")
    assert _run(capsys, "simulate", "--config", config)[0] == 0       # unchanged: runs
    marker = tmp_path / "MARKER"
    dist_file.write_text(DIST + f"\nimport pathlib\npathlib.Path({str(marker)!r})"
                         ".write_text('x')\n")
    code, err = _run(capsys, "simulate", "--config", config)
    assert code == 2
    line = _one_line(err)
    assert str(dist_file) in line and "--trust-config" in line and "SHA-256" in line
    assert not marker.exists()                                        # nothing executed
    code, err = _run(capsys, "simulate", "--config", config, "--trust-config")
    assert code == 0
    assert marker.exists() and "--trust-config: executing" in err


def test_config_naming_an_unrecorded_file_is_refused(capsys, tmp_path, dist_file):
    out = tmp_path / "run"
    assert _run(capsys, "simulate", *SHORT, "--out", str(out))[0] == 0
    cfg = json.loads((out / "config.json").read_text())
    cfg["spec"]["disturbance"] = f"{dist_file}:calm"                   # a hand edit
    (out / "config.json").write_text(json.dumps(cfg))
    code, err = _run(capsys, "simulate", "--config", str(out / "config.json"))
    assert code == 2
    assert "not recorded" in _one_line(err)
    code, err = _run(capsys, "simulate", "--config", str(out / "config.json"), "--trust-config")
    assert code == 0, err
    assert "library defaults" not in err and "disturbance file(s) it names" in err


def test_plot_executes_no_model_file(capsys, tmp_path):
    model = tmp_path / "quiet_model.py"
    model.write_text(QUIET_MODEL)
    out = tmp_path / "case"
    assert _run(capsys, "simulate", "--model", str(model), *SHORT, "--out", str(out))[0] == 0
    marker = tmp_path / "MARKER"
    model.write_text(QUIET_MODEL + f"\nimport pathlib\npathlib.Path({str(marker)!r})"
                     ".write_text('x')\n")
    assert _run(capsys, "plot", str(out))[0] == 0
    assert not marker.exists()


def test_empty_out_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _run(capsys, "simulate", *SHORT, "--out", "")
    assert code == 2
    assert "--out" in _one_line(err) and "empty" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flag", ["--gains", "--vehicle"])
def test_json_null_is_refused_naming_the_flag(capsys, tmp_path, flag):
    path = tmp_path / "null.json"
    path.write_text("null")
    code, err = _run(capsys, "simulate", *SHORT, flag, str(path))
    assert code == 2
    assert _one_line(err).startswith(f"auvctl simulate: error: {flag}:")


def test_nan_trajectory_is_blamed_on_trajectory(capsys, tmp_path):
    path = tmp_path / "nan_traj.py"
    path.write_text("import math\n\n\ndef traj(t):\n"
                    "    return (math.nan + 0 * t, 0 * t, 0 * t)\n")
    code, err = _run(capsys, "simulate", "--trajectory", f"{path}:traj", *SHORT)
    assert code == 2
    line = _one_line(err)
    assert "--trajectory" in line and "--initial" not in line


def test_stale_temporaries_of_killed_runs_are_cleaned(tmp_path):
    target = tmp_path / "config.json"
    dead = tmp_path / ".config.json.999999999.abc123.tmp"       # its process is gone
    alive = tmp_path / f".config.json.{os.getppid()}.def456.tmp"  # still being written
    old = tmp_path / ".config.json.ghi789.tmp"                  # no pid, a day old
    other = tmp_path / ".config.json.bak.999999999.jkl.tmp"     # another file's
    for p in (dead, alive, old, other):
        p.write_text("partial")
    os.utime(old, (1e9, 1e9))
    files.atomic_write_text(target, "{}")
    assert target.read_text() == "{}"
    assert not dead.exists() and not old.exists()
    assert alive.exists() and other.exists()
    assert not [p for p in tmp_path.glob(f".config.json.{os.getpid()}.*.tmp")]
