"""Output folders: the lock, the manifest written last, an earlier run's files replaced,
write failures as one line (exit 1, no temporary), ``auvctl plot`` on incomplete folders,
and the pre-run warning on a coarse --dt (auvctl.prerun.DT_MEASURED)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import threading
from pathlib import Path

import pytest

from auvctl import files, prerun
from auvctl.cli import main
from auvctl.files import LOCK_FILE, FolderInUse, WriteError

DEAD_PID = 999_999_999          # no such process
RUN = ["simulate", "--controller", "diarc", "--duration", "5", "--dt", "0.04",
       "--sim-path", "vm", "--disturbance", "none", "--quiet"]


def _lines(err: str) -> list:
    lines = [x for x in err.splitlines() if x.strip()]
    assert "Traceback" not in err and "internal error" not in err, err
    return lines


def _tmps(folder: Path) -> list:
    return [p.name for p in folder.rglob("*.tmp")]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("folders") / "run"
    assert main([*RUN, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def saved(run_folder):
    """A saved run's results and config, to write again with files.save_run."""
    from auvctl import RunSpec, simulate

    spec = RunSpec(controller=("diarc",), duration=5.0, dt=0.04, disturbance="none")
    res = simulate(spec.build().scenario, "diarc", path="vm")
    return [res], files.make_config(spec, [res])


# --------------------------------------------------------------------------- --dt warning

def test_dt_beyond_the_measured_limit_warns_and_strict_exits_2(capsys):
    assert prerun.DT_MEASURED == 0.04
    args = [a if a != "0.04" else "0.05" for a in RUN]
    assert main(args) == 0
    (line,) = [x for x in _lines(capsys.readouterr().err) if "warning" in x]
    assert line.startswith("auvctl simulate: warning: --dt: 0.05: above 0.04 s the totals "
                           "change")
    assert "within 10 %" in line and "benchmarks/bench_dt.py" in line and "0.08 s" in line
    assert main([*args, "--strict"]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert line.startswith("auvctl simulate: error: --dt: 0.05: above 0.04 s")


def test_dt_at_the_measured_limit_has_no_warning(capsys):
    assert main([*RUN, "--strict"]) == 0
    assert "warning" not in capsys.readouterr().err


# --------------------------------------------------------------------------- the lock

def test_folder_in_use_is_refused_naming_folder_and_pid(run_folder, tmp_path, capsys):
    d = tmp_path / "busy"
    shutil.copytree(run_folder, d)
    (d / LOCK_FILE).write_text(f"{os.getppid()}\n")            # a live process
    before = sorted(p.name for p in d.iterdir())
    assert main(["plot", str(d)]) == 2
    (line,) = _lines(capsys.readouterr().err)
    assert line.startswith(f"auvctl plot: error: DIR: {d}: is in use by another auvctl run "
                           f"(pid {os.getppid()};")
    assert sorted(p.name for p in d.iterdir()) == before      # its lock kept, nothing written


def test_a_stale_lock_is_taken_over_and_removed(run_folder, tmp_path, capsys):
    d = tmp_path / "stale"
    shutil.copytree(run_folder, d)
    (d / LOCK_FILE).write_text(f"{DEAD_PID}\n")
    assert main(["plot", str(d)]) == 0, capsys.readouterr().err
    assert not (d / LOCK_FILE).exists()


def test_lock_is_reentrant_in_a_thread_and_refused_in_another(tmp_path):
    d = tmp_path / "new" / "out"
    seen = []
    with files.folder_lock(d) as held:
        assert (d / LOCK_FILE).read_text().strip() == str(os.getpid())
        with files.folder_lock(held):                # the writers lock it again
            pass
        assert (d / LOCK_FILE).exists()

        def other():
            try:
                with files.folder_lock(d):
                    seen.append("entered")
            except FolderInUse as exc:
                seen.append(exc)
        t = threading.Thread(target=other)
        t.start()
        t.join()
        with files.folder_lock(d / "case"):           # inside the folder this thread holds
            pass
    assert isinstance(seen[0], FolderInUse) and seen[1:] == []
    assert not (tmp_path / "new").exists()           # the folders it created, empty: removed


def test_a_folder_inside_one_another_run_holds_is_refused(tmp_path):
    (tmp_path / LOCK_FILE).write_text(f"{os.getppid()}\n")
    with pytest.raises(FolderInUse, match=f"pid {os.getppid()}"), \
            files.folder_lock(tmp_path / "helical-d1"):
        pass
    assert not (tmp_path / "helical-d1").exists()


def test_failed_command_leaves_no_folder_it_created(tmp_path, capsys):
    out = tmp_path / "a" / "b"
    assert main(["plot", str(out)]) == 2                   # not a folder: nothing created
    assert main(["reproduce", "--cases", "nope", "--out", str(out)]) == 2
    capsys.readouterr()
    assert not (tmp_path / "a").exists()


# --------------------------------------------------------------------------- manifest, re-runs

def test_manifest_last_lists_outputs_and_earlier_files_are_removed(saved, tmp_path):
    results, cfg = saved
    d = tmp_path / "again"
    d.mkdir()
    (d / "config.json").write_text(json.dumps({"format": files.CONFIG_FORMAT,
                                               "outputs": ["notes.txt"]}))
    for name in ("learning_curve.png", "notes.txt"):
        (d / name).write_text("from an earlier run")
    order = []
    real = files.atomic_path

    def recording(path):
        order.append(Path(path).name)
        return real(path)
    try:
        files.atomic_path = recording
        written = files.save_run(d, results, cfg)
    finally:
        files.atomic_path = real
    assert order[-1] == "config.json" and order[0] == files.TIMESERIES_FILE
    assert [p.name for p in written] == order
    manifest = json.loads((d / "config.json").read_text())
    assert manifest["outputs"] == order[:-1]
    # the earlier run's figure is gone; a file auvctl never writes stays (even if listed)
    assert sorted(p.name for p in d.iterdir()) == sorted(order + ["notes.txt"])


def test_reproduce_folder_rerun_drops_cases_not_run(run_folder, tmp_path):
    root = tmp_path / "repro"
    for case in ("helical-d1", "combined-d2"):
        shutil.copytree(run_folder, root / case)
    (root / "combined-d2" / "mine.txt").write_text("kept")
    (root / "summary.json").write_text(json.dumps({"outputs": ["helical-d1", "combined-d2",
                                                               "tables.md"]}))
    for name in ("tables.md", "ilc_certificate_bound.png", "readme.txt"):
        (root / name).write_text("x")
    files.start_reproduce_folder(root, ("helical-d1",))
    assert sorted(p.name for p in root.iterdir()) == ["combined-d2", "helical-d1",
                                                      "readme.txt"]
    assert [p.name for p in (root / "combined-d2").iterdir()] == ["mine.txt"]
    assert (root / "helical-d1" / "config.json").exists()   # rewritten by save_case itself
    shutil.rmtree(root / "combined-d2")
    (root / "helical-d1" / "x.png").write_text("x")
    files.start_reproduce_folder(root, ("helical-d1",))
    assert not (root / "combined-d2").exists()


# --------------------------------------------------------------------------- write failures

def _enospc(*a, **k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_is_a_write_error_without_half_a_folder(saved, tmp_path, monkeypatch):
    results, cfg = saved
    d = tmp_path / "full"
    monkeypatch.setattr(files.os, "fsync", _enospc)          # the first PNG's flush
    with pytest.raises(WriteError) as info:
        files.save_run(d, results, cfg)
    exc = info.value
    assert isinstance(exc, OSError) and exc.errno == errno.ENOSPC
    assert str(exc) == (f"{exc.path}: cannot write: No space left on device (the disk is "
                        "full)")
    assert exc.path.parent == d and exc.path.suffix == ".png"
    assert not d.exists() or sorted(p.name for p in d.iterdir()) == []   # undone, no temp


def test_hdf_error_is_a_write_error_naming_the_file(saved, tmp_path, monkeypatch):
    import netCDF4

    results, cfg = saved

    def hdf(*a, **k):
        raise RuntimeError("NetCDF: HDF error")
    monkeypatch.setattr(netCDF4, "Dataset", hdf)
    d = tmp_path / "hdf"
    d.mkdir()
    (d / "config.json").write_text("{}")                   # an earlier run's manifest
    with pytest.raises(WriteError, match=r"timeseries\.nc: cannot write: NetCDF: HDF error$"):
        files.save_run(d, results, cfg)
    assert sorted(p.name for p in d.iterdir()) == []        # no manifest, no temporary


def test_a_bug_while_writing_stays_a_bug(tmp_path):
    with pytest.raises(KeyError), files.atomic_path(tmp_path / "x.txt"):
        raise KeyError("a bug in what is written")
    assert list(tmp_path.iterdir()) == []


def test_plot_on_a_full_disk_is_one_line_exit_1(run_folder, tmp_path, monkeypatch, capsys):
    d = tmp_path / "plotfull"
    shutil.copytree(run_folder, d)
    monkeypatch.setattr(files.os, "fsync", _enospc)
    assert main(["plot", str(d)]) == 1
    (line,) = _lines(capsys.readouterr().err)
    assert line.startswith(f"auvctl plot: error: {d}/") and line.endswith(
        ".png: cannot write: No space left on device (the disk is full)")
    assert _tmps(d) == [] and not (d / LOCK_FILE).exists()


def test_reproduce_hdf_error_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    import netCDF4

    import auvctl.cli.reproduce as cli_reproduce
    from auvctl.reproduce import iter_cases

    monkeypatch.setattr(cli_reproduce, "iter_cases",
                        lambda *a, **k: iter_cases(*a, **{**k, "duration": 2.0}))

    def hdf(*a, **k):
        raise RuntimeError("NetCDF: HDF error")
    monkeypatch.setattr(netCDF4, "Dataset", hdf)
    out = tmp_path / "repro"
    code = main(["reproduce", "--controller", "diarc", "--cases", "helical-d1",
                 "--no-certificate", "--quiet", "--out", str(out)])
    (line,) = [x for x in _lines(capsys.readouterr().err) if "error" in x]
    assert code == 1
    assert line == (f"auvctl reproduce: error: {out / 'helical-d1' / files.TIMESERIES_FILE}: "
                    "cannot write: NetCDF: HDF error")
    assert _tmps(tmp_path) == [] and not (out / "summary.json").exists()


# --------------------------------------------------------------------------- plot, incomplete

def test_plot_names_incomplete_case_folders_and_draws_the_rest(run_folder, tmp_path, capsys):
    root = tmp_path / "repro"
    for case in ("helical-d1", "helical-d2", "combined-d1"):
        shutil.copytree(run_folder, root / case)
    (root / "helical-d2" / "config.json").unlink()            # killed before its manifest
    (root / "combined-d1" / files.TIMESERIES_FILE).unlink()
    for p in (root / "helical-d1").glob("*.png"):
        p.unlink()
    assert main(["plot", str(root)]) == 0
    warn = [x for x in _lines(capsys.readouterr().err) if "warning" in x]
    assert warn == [
        f"auvctl plot: warning: {root}: incomplete: no summary.json (the reproduce run did "
        "not finish writing; its tables may be missing or an earlier run's)",
        f"auvctl plot: warning: {root / 'combined-d1'}: incomplete: no timeseries.nc (its "
        "run did not finish writing; re-run it); not redrawn",
        f"auvctl plot: warning: {root / 'helical-d2'}: incomplete: no config.json (its run "
        "did not finish writing; re-run it); not redrawn"]
    assert list((root / "helical-d1").glob("*.png"))


def test_plot_with_nothing_complete_exits_1(run_folder, tmp_path, capsys):
    d = tmp_path / "half"
    shutil.copytree(run_folder, d)
    (d / "config.json").unlink()
    assert main(["plot", str(d)]) == 1
    lines = _lines(capsys.readouterr().err)
    assert lines == [f"auvctl plot: warning: {d}: incomplete: no config.json (its run did not "
                     "finish writing; re-run it); not redrawn",
                     f"auvctl plot: error: {d}: nothing to redraw (every folder is "
                     "incomplete)"]


def _short_cases(monkeypatch):
    import auvctl.cli.reproduce as cli_reproduce
    from auvctl.reproduce import iter_cases

    monkeypatch.setattr(cli_reproduce, "iter_cases",
                        lambda *a, **k: iter_cases(*a, **{**k, "duration": 2.0}))


def test_reproduce_rerun_replaces_the_earlier_run_and_plot_is_clean(tmp_path, monkeypatch,
                                                                     capsys):
    _short_cases(monkeypatch)
    out = tmp_path / "repro"
    args = ["reproduce", "--controller", "diarc", "--no-certificate", "--quiet", "--out",
            str(out)]
    assert main([*args, "--cases", "helical-d1"]) == 0
    assert main([*args, "--cases", "helical-d2"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["helical-d2", "summary.json",
                                                     "summary.txt", "tables.json", "tables.md"]
    doc = json.loads((out / "summary.json").read_text())
    assert doc["outputs"] == ["helical-d2", "tables.md", "tables.json", "summary.txt"]
    assert [c["name"] for c in doc["cases"]] == ["helical-d2"]
    assert main(["plot", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err
    assert _tmps(out) == [] and not list(out.rglob(LOCK_FILE))


def test_plot_on_an_unfinished_study_says_resume(tmp_path, capsys):
    from auvctl.cli.montecarlo import STUDY_FILE

    d = tmp_path / "study"
    d.mkdir()
    (d / STUDY_FILE).write_text("{}")
    assert main(["plot", str(d)]) == 1
    warn, error = _lines(capsys.readouterr().err)
    assert warn == (f"auvctl plot: warning: {d}: incomplete: no montecarlo_samples.csv and no "
                    "montecarlo.json (its run did not finish writing; auvctl montecarlo "
                    "--resume DIR continues it); not redrawn")
    assert error.startswith(f"auvctl plot: error: {d}: nothing to redraw")
