"""Studies that keep their work: the journal, --resume, lost local and Dask workers, a lost or
unreachable scheduler (issue 18)."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auvctl import Scenario
from auvctl.cli import main
from auvctl.errors import FieldError
from auvctl.journal import Journal, read_journal
from auvctl.montecarlo import StudyStopped, run_montecarlo
from auvctl.workers import MAX_ATTEMPTS, run_pool

LAWS = ("ismc", "diarc")
# a short study: 101 s (the metrics need t >= 100 s) at dt = 0.04 s
CLI = ["montecarlo", "--duration", "101", "--dt", "0.04", "--controller", "ismc,diarc",
       "--quiet"]


@pytest.fixture(scope="module")
def base():
    return Scenario.paper("helical", 1, duration=101.0, dt=0.04)


@pytest.fixture(scope="module")
def reference(base):
    """The uninterrupted study, in this process."""
    return run_montecarlo(base, LAWS, runs=6, seed=3, workers=1)


# --------------------------------------------------------------------------- the journal

def test_journal_keeps_samples_and_drops_a_line_cut_short(tmp_path):
    path = tmp_path / "j.jsonl"
    with Journal(path, {"seed": 1}) as book:
        for i in range(3):
            book.append({"draws": {"sample": i, "offset": [0.1, 0.2, 0.3], "phase": []},
                         "results": {"x": {"total_mae": float("inf"), "mae": [float("nan")]}},
                         "span": [0.0, 1.0], "startup_blend": None})
    whole = path.read_bytes()
    path.write_bytes(whole[:-25])                  # the last line cut by a kill
    header, records, valid = read_journal(path)
    assert header["fingerprint"] and sorted(records) == [0, 1]
    assert records[0]["draws"]["offset"] == (0.1, 0.2, 0.3)       # tuples, as made
    assert records[0]["results"]["x"]["total_mae"] == float("inf")
    assert valid == len(whole[:-25].rsplit(b"\n", 1)[0]) + 1     # up to record 1
    again = Journal(path, {"seed": 1}, resume=True)
    again.append({"draws": {"sample": 2, "offset": [0, 0, 0], "phase": []}, "results": {},
                  "span": [0, 1], "startup_blend": None})
    again.close()
    assert sorted(read_journal(path)[1]) == [0, 1, 2]


def test_journal_damaged_inside_or_foreign_is_refused(tmp_path):
    path = tmp_path / "j.jsonl"
    with Journal(path, {"seed": 1}) as book:
        for i in range(2):
            book.append({"draws": {"sample": i, "offset": [0, 0, 0], "phase": []},
                         "results": {}, "span": [0, 1], "startup_blend": None})
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "{oops", lines[2]]) + "\n")
    with pytest.raises(FieldError, match="line 2 is damaged"):
        read_journal(path)
    path.write_text('{"format": "something else"}\n')
    with pytest.raises(FieldError, match="not an auvctl study journal"):
        read_journal(path)
    with Journal(path, {"seed": 1, "path": "vm"}):
        pass
    with pytest.raises(FieldError, match=r"another study \(seed differ"):
        Journal(path, {"seed": 2, "path": "vm"}, resume=True)


def test_resume_gives_the_uninterrupted_result(base, reference, tmp_path):
    path = tmp_path / "j.jsonl"
    full = run_montecarlo(base, LAWS, runs=6, seed=3, workers=1, journal=path)
    assert full.rows() == reference.rows()
    lines = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join(lines[:3]) + b"\n" + lines[3][:40])   # killed in sample 2
    seen = []
    again = run_montecarlo(base, LAWS, runs=6, seed=3, workers=1, journal=path, resume=True,
                           progress=lambda done, total: seen.append(done))
    assert again.info["resumed"] == 2 and seen[0] == 2 and seen[-1] == 6
    assert again.rows() == reference.rows() and again.summary == reference.summary
    assert sorted(read_journal(path)[1]) == list(range(6))        # each sample once
    with pytest.raises(FieldError, match="another study"):
        run_montecarlo(base, LAWS, runs=6, seed=4, workers=1, journal=path, resume=True)


# --------------------------------------------------------------------------- lost workers

def test_a_killed_local_worker_loses_no_sample(base, reference):
    killed, notes = [], []

    def kill_one(done, total):
        if done == 1 and not killed:
            child = mp.active_children()[0]
            os.kill(child.pid, signal.SIGKILL)
            killed.append(child.pid)

    res = run_montecarlo(base, LAWS, runs=6, seed=3, workers=2, progress=kill_one,
                         log=notes.append)
    assert killed and res.info["pool_restarts"] == 1 and res.info["resubmitted"] >= 1
    assert "a worker process died" in notes[0]
    assert res.rows() == reference.rows()           # every sample exactly once, same numbers


def test_a_sample_that_always_kills_its_worker_stops_the_study():
    """os._exit(item) in the worker: the sample is tried MAX_ATTEMPTS times, then the study
    stops with the samples finished kept by the caller."""
    got = []
    with pytest.raises(StudyStopped, match=f"sample 7 was lost with its worker {MAX_ATTEMPTS}"):
        run_pool(os._exit, (), [7], 1, got.append, key=lambda i: i,
                 mp_context=mp.get_context("forkserver"))
    assert got == []


# --------------------------------------------------------------------------- the CLI

def _run(argv):
    return subprocess.run([sys.executable, "-m", "auvctl", *argv], capture_output=True,
                          text=True, timeout=300)


def _lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def test_cli_killed_study_resumes_to_the_same_files(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    args = CLI + ["--runs", "30", "--seed", "5", "--workers", "2"]
    done = _run(args + ["--out", str(whole)])
    assert done.returncode == 0, done.stderr
    proc = subprocess.Popen([sys.executable, "-m", "auvctl", *args, "--out", str(cut)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    journal = cut / "montecarlo_journal.jsonl"
    t0 = time.monotonic()
    while _lines(journal) < 4 and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)             # the job and its workers, at once
    proc.wait()
    kept = _lines(journal) - 1
    assert 3 <= kept < 30 and not (cut / "montecarlo.json").exists()
    res = _run(["montecarlo", "--resume", str(cut), "--workers", "1", "--quiet"])
    assert res.returncode == 0, res.stderr
    assert (cut / "montecarlo_samples.csv").read_bytes() == \
        (whole / "montecarlo_samples.csv").read_bytes()
    a, b = (json.loads((d / "montecarlo.json").read_text()) for d in (whole, cut))
    assert a["summary"] == b["summary"] and b["info"]["resumed"] == kept
    assert sorted(read_journal(journal)[1]) == list(range(30))


def test_cli_resume_refuses_what_the_study_fixes(tmp_path, capsys):
    assert main(CLI + ["--runs", "1", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    for extra, word in ((["--duration", "200"], "--duration"), (["--seed", "1"], "--seed"),
                        (["--out", str(tmp_path)], "--out")):
        assert main(["montecarlo", "--resume", str(tmp_path), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"auvctl montecarlo: error: --resume: {tmp_path}: cannot be "
                              f"combined with {word}") and "\n" not in err
    assert main(["montecarlo", "--resume", str(tmp_path / "none")]) == 2
    assert "holds no montecarlo_study.json" in capsys.readouterr().err
    assert main(["montecarlo", "--trust-config", "--runs", "1"]) == 2
    assert "only applies with --resume" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_bad_input_within_10_s(tmp_path):
    with socket.socket() as s:          # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    res = _run(CLI + ["--runs", "2", "--scheduler", f"tcp://127.0.0.1:{port}",
                      "--out", str(tmp_path / "out")])
    took = time.monotonic() - t0
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"auvctl montecarlo: error: --scheduler: tcp://127.0.0.1:{port}: no Dask scheduler "
        "answers there within 5 s")
    assert took < 15 and not (tmp_path / "out").exists()    # nothing written


# --------------------------------------------------------------------------- Dask

@pytest.mark.slow
def test_dask_workers_killed_lose_no_sample(base, reference):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_both(done, total):
            if done == 2 and not killed:
                for pid in pids:              # both at once; the nannies restart them
                    os.kill(pid, signal.SIGKILL)
                killed.append(pids)

        res = run_montecarlo(base, LAWS, runs=6, seed=3, scheduler=client, progress=kill_both)
        assert killed and res.rows() == reference.rows()
    finally:
        client.close()
        cluster.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_dask_scheduler_killed_study_stops_in_one_line_and_resumes(tmp_path):
    pytest.importorskip("distributed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    py_m = [sys.executable, "-m"]
    sched = subprocess.Popen([*py_m, "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        time.sleep(3)
        worker = subprocess.Popen([*py_m, "distributed.cli.dask_worker", addr,
                                   "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(4)
        out = tmp_path / "study"
        args = CLI + ["--runs", "200", "--seed", "2"]
        proc = subprocess.Popen([sys.executable, "-m", "auvctl", *args, "--scheduler", addr,
                                 "--out", str(out)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        journal = out / "montecarlo_journal.jsonl"
        t0 = time.monotonic()
        while _lines(journal) < 4 and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        sched.kill()
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 1 and "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith("auvctl montecarlo: error: study stopped: lost the Dask "
                               "scheduler") and f"--resume {out}" in last
        kept = _lines(journal) - 1
        assert 3 <= kept < 200
    finally:
        sched.kill()
        if worker is not None:
            worker.kill()
    # continue locally, on fewer samples: the first 20 are those of a 20-sample study
    res = _run(["montecarlo", "--resume", str(out), "--runs", "20", "--workers", "1",
                "--quiet"])
    assert res.returncode == 0, res.stderr
    whole = _run(CLI + ["--runs", "20", "--seed", "2", "--workers", "1",
                              "--out", str(tmp_path / "whole")])
    assert whole.returncode == 0, whole.stderr
    assert (out / "montecarlo_samples.csv").read_bytes() == \
        (tmp_path / "whole" / "montecarlo_samples.csv").read_bytes()


@pytest.mark.slow
def test_a_dask_cluster_without_workers_stops_the_study():
    distributed = pytest.importorskip("distributed")
    from auvctl.workers import run_dask
    cluster = distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        t0 = time.monotonic()
        with pytest.raises(StudyStopped, match="no Dask worker for 2 s"):
            run_dask(abs, (), [-1, -2], client, [].append, key=lambda i: i,
                     workerless_wait=2.0)
        assert time.monotonic() - t0 < 30
    finally:
        client.close()
        cluster.close()


def test_a_study_folder_in_use_is_refused_and_a_new_study_replaces_the_old(tmp_path, capsys):
    d = tmp_path / "study"
    assert main(CLI + ["--runs", "1", "--out", str(d)]) == 0
    assert (d / "montecarlo.json").exists()
    (d / ".auvctl.lock").write_text(f"{os.getppid()}\n")         # a live process holds it
    for argv in (CLI + ["--runs", "1", "--out", str(d)], ["montecarlo", "--resume", str(d)]):
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "is in use by another auvctl run" in err and "\n" not in err
    (d / ".auvctl.lock").unlink()
    assert main(CLI + ["--runs", "1", "--out", str(d), "--scheduler",
                       "tcp://127.0.0.1:1"]) == 2    # refused before anything is touched
    assert (d / "montecarlo.json").exists()
    assert main(CLI + ["--runs", "2", "--seed", "9", "--out", str(d)]) == 0
    doc = json.loads((d / "montecarlo.json").read_text())
    assert doc["seed"] == 9 and doc["study"] == {"file": "montecarlo_study.json",
                                                "journal": "montecarlo_journal.jsonl"}
    assert sorted(read_journal(d / "montecarlo_journal.jsonl")[1]) == [0, 1]


def test_ctrl_c_keeps_the_samples_and_says_how_to_resume(tmp_path):
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "auvctl", *CLI, "--runs", "40",
                             "--workers", "2", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    journal = out / "montecarlo_journal.jsonl"
    t0 = time.monotonic()
    while _lines(journal) < 3 and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err
    assert f"continue with: auvctl montecarlo --resume {out}" in err
    assert err.strip().splitlines()[-1] == "auvctl montecarlo: interrupted"
    assert _lines(journal) - 1 >= 2                     # the samples done are on disk
