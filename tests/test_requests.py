"""Requests bounded up front (issue 18): a request that cannot fit the machine's memory is
refused before anything is simulated; a long one says its plan on stderr; off a terminal the
progress is a line at most every 10 s; Monte Carlo draws are made as they are used."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from auvctl import budget
from auvctl.cli import main
from auvctl.cli.common import Progress
from auvctl.montecarlo import _Draws, sample_draws

GB = 10**9


@pytest.fixture
def machine(monkeypatch):
    """A 24 GB machine, whatever this one has."""
    monkeypatch.setattr(budget, "machine_memory", lambda: 24 * GB)


@pytest.fixture
def no_simulation(monkeypatch):
    """Fails the test if anything is simulated."""
    def boom(*a, **k):
        raise AssertionError("simulated although the request should have been refused")
    import auvctl.cli.montecarlo as cli_mc
    import auvctl.cli.simulate as cli_sim
    monkeypatch.setattr(cli_sim, "simulate", boom)
    monkeypatch.setattr(cli_sim, "learn", boom)
    monkeypatch.setattr(cli_mc, "run_montecarlo", boom)


def _one_error_line(capsys, flag):
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == ""
    assert len(lines) == 1, err
    assert lines[0].startswith("auvctl ") and f"error: {flag}:" in lines[0]
    assert "needs ≈" in lines[0] and "this machine has 24 GB" in lines[0]
    assert "Traceback" not in err
    return lines[0]


def test_iterations_10000_keeping_every_trial_refused(machine, no_simulation, capsys):
    assert main(["simulate", "--controller", "larc", "--iterations", "10000",
                 "--keep-trials", "all"]) == 2
    line = _one_error_line(capsys, "--iterations")
    assert "480 GB" in line and "1e9 steps" in line


def test_iterations_10000_runs_in_bounded_memory(machine, monkeypatch, capsys):
    # kept trials bounded (learn's keep_trials): the plan is below 2 GB and the run starts
    # (stopped here at its first trial); time still follows the iterations
    seen = {}

    def first_trial(*a, **k):
        seen.update(k)
        raise KeyboardInterrupt
    import auvctl.cli.simulate as cli_sim
    monkeypatch.setattr(cli_sim, "learn", first_trial)
    assert main(["simulate", "--controller", "larc", "--iterations", "10000"]) == 130
    assert seen["keep_trials"] == 10
    plan = [ln for ln in capsys.readouterr().err.splitlines() if ": plan: " in ln]
    assert plan == ["auvctl simulate: plan: 1e9 steps, ≈ 33 min, ≈ 758 MB"]


def test_learning_estimate_follows_retention():
    n = 100_001
    few, many = (budget.estimate_runs(n, runs, kept=10) for runs in (101, 10_001))
    assert (few.steps, many.steps) == (101 * n, 10_001 * n)
    assert many.seconds == pytest.approx(99.02 * few.seconds, rel=1e-3)
    # memory: ten trials' series plus the one running, and a record per trial not kept
    assert many.bytes == (budget.BASE_BYTES + 11 * n * budget.BYTES_PER_STEP
                          + 9_991 * budget.BYTES_PER_RECORD)
    assert many.bytes - few.bytes == 9_900 * budget.BYTES_PER_RECORD < 0.1 * GB
    assert many.bytes < 2 * GB
    assert budget.estimate_runs(n, 3, kept=10).bytes == budget.estimate_runs(n, 3).bytes


def test_long_duration_refused_names_duration(machine, no_simulation, capsys):
    assert main(["simulate", "--controller", "larc", "--iterations", "50",
                 "--duration", "100000"]) == 2
    _one_error_line(capsys, "--duration")


def test_runs_1e9_refused_before_simulating(machine, no_simulation, capsys):
    assert main(["montecarlo", "--runs", str(10**9)]) == 2
    _one_error_line(capsys, "--runs")


def test_estimate_and_limit():
    est = budget.estimate_runs(100_001, 10_001)
    assert est.steps == 100_001 * 10_001
    assert est.bytes == budget.BASE_BYTES + (est.steps + 100_001) * budget.BYTES_PER_STEP
    # stored every 25th sample (--out): the kept trials shrink, the one running does not
    low = budget.estimate_runs(100_001, 10_001, every=25)
    assert low.steps == est.steps
    assert low.bytes == budget.BASE_BYTES + (10_001 * 4001 + 100_001) * budget.BYTES_PER_STEP
    budget.check_fits(budget.estimate_runs(100_001, 2), "duration", 1000.0, memory=24 * GB)
    with pytest.raises(budget.FieldError) as exc:
        budget.check_fits(est, "iterations", 10000, memory=24 * GB)
    assert exc.value.field == "iterations" and "24 GB" in exc.value.why
    budget.check_fits(est, "iterations", 10000, memory=0)        # unknown memory: not refused
    assert budget.machine_memory() > 0
    assert budget.format_count(10**8) == "1e8" and budget.format_count(250_000) == "2.5e5"


def test_plan_line_on_stderr_and_one_json_on_stdout(machine, monkeypatch, capsys):
    # a short run made "long" by a slow per-step figure: the plan line is printed
    monkeypatch.setattr(budget, "SECONDS_PER_STEP", {"compiled": 1.0, "vm": 1.0})
    assert main(["simulate", "--duration", "2", "--json"]) == 0
    out, err = capsys.readouterr()
    json.loads(out)                                   # exactly one JSON document
    assert out.count("\n") == 1
    plan = [ln for ln in err.splitlines() if ln.startswith("auvctl simulate: plan: ")]
    assert len(plan) == 1 and "steps, ≈ " in plan[0] and "B" in plan[0], err
    assert main(["simulate", "--duration", "2", "--json", "--quiet"]) == 0
    out, err = capsys.readouterr()
    json.loads(out)
    assert "plan:" not in err


def test_progress_off_terminal_every_10_s():
    now = [0.0]
    stream = io.StringIO()                # not a terminal
    bar = Progress("simulate", 10, unit="run", stream=stream, clock=lambda: now[0])
    for t, done in ((3, 1), (9.9, 2), (10, 3), (15, 4), (19.9, 5), (20, 6), (25, 7), (31, 8)):
        now[0] = t
        bar(done, 10)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert [ln.split(" (")[0] for ln in lines] == ["auvctl simulate: 3/10 run",
                                                  "auvctl simulate: 6/10 run",
                                                  "auvctl simulate: 8/10 run"]
    assert "30 %" in lines[0] and "10 s elapsed" in lines[0] and "s left" in lines[0]


def test_progress_quiet_is_silent():
    now = [0.0]
    stream = io.StringIO()
    bar = Progress("simulate", 10, stream=stream, quiet=True, clock=lambda: now[0])
    for t in range(0, 100, 5):
        now[0] = float(t)
        bar(t / 10, 10)
    bar.close()
    assert stream.getvalue() == ""


def test_draws_lazy_and_identical(monkeypatch):
    draws = _Draws(7, 10**9, 3)                       # instant: nothing drawn yet
    assert len(draws) == 10**9
    same = [sample_draws(7, i, 3) for i in range(4)]
    for a, b in zip(list(_Draws(7, 4, 3)), same, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k])
    assert draws[-1]["sample"] == 10**9 - 1
    assert [d["sample"] for d in draws[2:5]] == [2, 3, 4]
    with pytest.raises(IndexError):
        draws[10**9]


def test_study_draws_bit_identical():
    from auvctl.montecarlo import run_montecarlo
    from auvctl.spec import RunSpec

    sc = RunSpec(controller=("ismc",), duration=101.0).build().scenario
    res = run_montecarlo(sc, ["ismc"], runs=2, seed=3, workers=1, startup_blend=False)
    n_phase = len(sc.disturbance.phase)
    for got, i in zip(res.draws, range(2), strict=True):
        want = sample_draws(3, i, n_phase)
        assert got.keys() == want.keys()
        for k in want:
            assert np.array_equal(got[k], want[k])
