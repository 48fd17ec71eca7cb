"""Issue 18: the divergence verdict (one rule, computed once in the library, shown in the
tables, used by --strict) and every file the CLI reads refused in one line (exit 2)."""

from __future__ import annotations

import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from auvctl import files
from auvctl.cli import main
from auvctl.errors import FieldError
from auvctl.metrics import DIVERGED_M, divergence, merge_divergence
from auvctl.montecarlo import classify

PUSH = """
def push(t, nu, params):
    return (0.0, 500.0, 500.0, 0.0, 0.0)
"""
# 120 s at dt = 0.1 (1200 steps, the VM path): a huge sway/heave push throws ISMC off the path
OFF_PATH = ["simulate", "--controller", "ismc", "--duration", "120", "--dt", "0.1",
            "--sim-path", "vm"]


def _one_line(err: str) -> None:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err


# --------------------------------------------------------------------------- the rule

def test_divergence_rule_window_and_non_finite():
    t = np.arange(0.0, 200.0, 1.0)
    e = np.zeros((t.size, 5))
    e[50, 1] = 100.0                       # before 100 s: the start-up does not count
    assert not divergence(t, e)["diverged"]
    e[150, 2] = DIVERGED_M + 0.1
    d = divergence(t, e)
    assert d["diverged"] and d["diverged_t"] == 150.0
    assert d == classify(t, e)             # Monte Carlo's classify is the same rule
    e2 = np.zeros((t.size, 5))
    e2[120, 0] = np.nan                    # a non-finite error is a divergence
    d2 = divergence(t, e2)
    assert d2["diverged"] and d2["diverged_t"] == 120.0 and d2["max_error"] == np.inf
    assert not divergence(t[:50], e[:50])["diverged"]      # ends before 100 s


def test_merge_divergence_is_the_whole_run():
    t = np.arange(0.0, 300.0, 0.5)
    e = np.zeros((t.size, 5))
    e[t >= 180, 1] = 9.0
    e[t >= 250, 1] = 1.0
    whole = divergence(t, e)
    acc = None
    for lo in range(0, t.size, 37):
        acc = merge_divergence(acc, divergence(t[lo:lo + 37], e[lo:lo + 37]))
    assert acc == whole and whole["diverged_t"] == 180.0


# --------------------------------------------------------------------------- the verdict

@pytest.fixture
def push_file(tmp_path):
    p = tmp_path / "push.py"
    p.write_text(PUSH)
    return f"{p}:push"


def test_simulator_records_divergence(push_file):
    from auvctl import RunSpec, simulate

    sc = RunSpec(controller=("ismc",), duration=120.0, dt=0.1,
                 disturbance=push_file).build().scenario
    res = simulate(sc, "ismc", path="vm")
    d = res.info["divergence"]
    assert d["diverged"] and res.diverged and d["diverged_t"] >= 100.0
    assert files.run_summary(res)["diverged_t"] == d["diverged_t"]


def test_simulate_table_shows_divergence_and_strict_exits_1(push_file, capsys):
    # --dt 0.04: at 0.1 s the pre-run dt warning (auvctl.prerun.DT_MEASURED) is exit 2
    code = main(OFF_PATH + ["--dt", "0.04", "--disturbance", push_file, "--strict"])
    out, err = capsys.readouterr()
    assert code == 1
    assert "ISMC: DIVERGED at t = " in out
    assert "error: ismc: DIVERGED at t = " in err and "(--strict)" in err


def test_divergence_is_a_warning_without_strict(push_file, capsys):
    code = main(OFF_PATH + ["--disturbance", push_file, "--no-strict"])
    out, err = capsys.readouterr()
    assert code == 0
    assert "ISMC: DIVERGED at t = " in out
    assert "warning: ismc: DIVERGED at t = " in err


def test_on_path_run_has_no_divergence(capsys):
    code = main(["simulate", "--controller", "diarc", "--duration", "110", "--dt", "0.04",
                 "--sim-path", "vm", "--strict", "--disturbance", "none"])
    out, err = capsys.readouterr()
    assert "DIVERGED" not in out + err
    assert code == 0, err


# --------------------------------------------------------------------------- reading files

@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("verdict-run") / "run"
    assert main(["simulate", "--controller", "ismc", "--duration", "5", "--dt", "0.1",
                 "--sim-path", "vm", "--disturbance", "none", "--quiet",
                 "--out", str(out)]) == 0
    return out


def _foreign(p: Path) -> None:
    p.unlink(missing_ok=True)
    with netCDF4.Dataset(p, "w") as n:
        n.createDimension("x", 3)
        n.createVariable("a", "f8", ("x",))[:] = [1.0, 2.0, 3.0]


def _no_format(p: Path) -> None:
    with netCDF4.Dataset(p, "a") as n:
        n.delncattr("format")


def _hdf_damage(p: Path) -> None:
    b = bytearray(p.read_bytes())
    for i in range(200, len(b) // 2):
        b[i] = (b[i] * 7 + 13) % 256
    p.write_bytes(bytes(b))


DAMAGE = {
    "empty": lambda p: p.write_bytes(b""),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "header-only": lambda p: p.write_bytes(p.read_bytes()[:8]),
    "text": lambda p: p.write_text("not netcdf\n"),
    "foreign": _foreign,
    "no-format": _no_format,
    "hdf-damaged": _hdf_damage,
}


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_plot_damaged_timeseries_one_line_exit_2(case, run_folder, tmp_path, capsys):
    d = tmp_path / case
    shutil.copytree(run_folder, d)
    DAMAGE[case](d / files.TIMESERIES_FILE)
    code = main(["plot", str(d)])
    _, err = capsys.readouterr()
    assert code == 2, err
    _one_line(err)
    assert files.TIMESERIES_FILE in err
    with pytest.raises(FieldError):
        files.read_case(d)


@pytest.mark.parametrize("case", ["empty", "truncated", "foreign", "text"])
def test_plot_damaged_certificate_one_line_exit_2(case, run_folder, tmp_path, capsys):
    d = tmp_path / case
    d.mkdir()
    p = d / files.CERTIFICATE_FILE
    shutil.copy(run_folder / files.TIMESERIES_FILE, p)       # a netCDF-4 file to damage
    DAMAGE[case](p)
    code = main(["plot", str(d)])
    _, err = capsys.readouterr()
    assert code == 2, err
    _one_line(err)
    assert files.CERTIFICATE_FILE in err


def test_plot_damaged_montecarlo_json_one_line_exit_2(tmp_path, capsys):
    d = tmp_path / "mc"
    d.mkdir()
    (d / files.MONTECARLO_FILE).write_text("[" * 100000 + "]" * 100000)
    (d / files.MONTECARLO_SAMPLES).write_text("")
    code = main(["plot", str(d)])
    _, err = capsys.readouterr()
    assert code == 2, err
    _one_line(err)


def _npy(p: Path) -> None:
    np.save(p, np.zeros((20, 3)))


@pytest.mark.parametrize("case", ["empty", "npy", "not-zip"])
def test_ilc_init_bad_file_one_line_exit_2(case, tmp_path, capsys):
    p = tmp_path / ("u.npy" if case == "npy" else "u.npz")
    {"empty": lambda: p.write_bytes(b""), "npy": lambda: _npy(p),
     "not-zip": lambda: p.write_bytes(b"PK\x03\x04garbage")}[case]()
    if case == "npy":
        p = p.with_suffix(".npy")
    code = main(["simulate", "--controller", "larc", "--iterations", "1", "--duration", "2",
                 "--dt", "0.1", "--sim-path", "vm", "--ilc-init", str(p)])
    _, err = capsys.readouterr()
    assert code == 2, err
    _one_line(err)
    assert "--ilc-init" in err


@pytest.mark.parametrize("flag", ["--gains", "--vehicle"])
@pytest.mark.parametrize("text", ["[" * 100000 + "]" * 100000,
                                  '{"a":' * 50000 + "1" + "}" * 50000])
def test_deep_json_one_line_exit_2(flag, text, tmp_path, capsys):
    p = tmp_path / "deep.json"
    p.write_text(text)
    code = main(["simulate", flag, str(p), "--duration", "2", "--dt", "0.1"])
    _, err = capsys.readouterr()
    assert code == 2, err
    _one_line(err)
    assert "nested too deeply" in err
