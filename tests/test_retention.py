"""Learning-trial retention: ``learn(keep_trials=K)`` keeps the series of a bounded set of
trials (the first ⌊K/2⌋ and the last ⌈K/2⌉) and the metrics of every trial, so memory does
not grow with the number of iterations; the learning itself is unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from auvctl.cli import main
from auvctl.errors import FieldError
from auvctl.learning import DEFAULT_KEEP_TRIALS, LearningError, learn
from auvctl.learning import driver as driver_mod
from auvctl.simulator import SimulationError
from auvctl.spec import RunSpec

# 110 s at dt = 0.05 s: past the metrics' window start (100 s), 2200 steps a trial
SHORT = ["--duration", "110", "--dt", "0.05", "--sim-path", "vm"]
SIGNALS = ("t", "state", "tau", "errors", "nu_d")


@pytest.fixture(scope="module")
def scenario():
    return RunSpec(controller=("larc",), duration=110.0, dt=0.05).build().scenario


@pytest.fixture(scope="module")
def every(scenario):
    return learn(scenario, 9, path="vm", keep_trials=None, name="larc")


@pytest.fixture(scope="module")
def bounded(scenario):
    return learn(scenario, 9, path="vm", keep_trials=4, name="larc")


def _its(runs):
    return [int(r.iteration) for r in runs]


def test_kept_trials_bounded(bounded):
    assert _its(bounded.trials) == [0, 1, 8, 9]              # first ⌊4/2⌋, last ⌈4/2⌉
    assert len(bounded.inputs) == 4
    assert bounded.info["kept_iterations"] == [0, 1, 8, 9]
    assert bounded.info["keep_trials"] == 4
    assert _its(bounded.history) == list(range(10))
    n = len(bounded.trials[0].t)
    assert n == 2200
    assert [len(r.t) for r in bounded.history] == [n, n, 0, 0, 0, 0, 0, 0, n, n]
    assert [r.info.get("series_kept", True) for r in bounded.history] == [
        True, True] + [False] * 6 + [True, True]
    for r in bounded.history[2:8]:
        assert r.state.shape == (0, 10) and r.errors.shape == (0, 5) and r.internals == {}
    assert "10 trial(s) (iterations 0-9, series of 4 kept)" in repr(bounded)


def test_metrics_of_every_trial_equal_keep_all(every, bounded):
    assert len(every.trials) == 10 and len(bounded.totals) == 10
    assert bounded.totals == every.totals
    assert bounded.totals_mse == every.totals_mse
    assert bounded.metrics_table() == every.metrics_table()
    for a, b in zip(every.history, bounded.history, strict=True):
        assert a.metrics.to_dict() == b.metrics.to_dict()
        assert a.violations == b.violations
        assert a.saturation_fraction() == b.saturation_fraction()
        assert a.info["divergence"] == b.info["divergence"]
        assert a.diverged == b.diverged
    for b in bounded.trials:                                 # kept series bit for bit
        a = every.trials[int(b.iteration)]
        assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in SIGNALS)
    for k, it in enumerate(bounded.info["kept_iterations"]):
        assert np.array_equal(bounded.inputs[k], every.inputs[it])


def test_feedforward_identical_to_keep_all(every, bounded):
    assert np.array_equal(bounded.feedforward, every.feedforward)
    assert bounded.info["update_s"] and len(bounded.info["update_s"]) == 10


def test_default_keeps_small_runs_whole(scenario):
    assert DEFAULT_KEEP_TRIALS == 10
    res = learn(scenario, 2, path="vm")
    assert _its(res.trials) == [0, 1, 2] and res.history == res.trials
    assert res.info["keep_trials"] == DEFAULT_KEEP_TRIALS


def test_keep_trials_validated(scenario):
    for bad in (1, 0, -3, 2.5, "4"):
        with pytest.raises(FieldError) as exc:
            learn(scenario, 1, path="vm", keep_trials=bad)
        assert exc.value.field == "keep_trials"


def test_resume_continues_after_the_last_trial(scenario, bounded, every):
    nxt = learn(scenario, 1, path="vm", init=bounded, keep_trials=2, name="larc")
    assert _its(nxt.trials) == [10, 11]
    ref = learn(scenario, 1, path="vm", init=every, keep_trials=None, name="larc")
    assert nxt.totals == ref.totals


def test_failed_run_keeps_the_latest_trials(scenario, monkeypatch):
    real = driver_mod.simulate

    def fails_at_6(*a, **k):
        if k.get("iteration") == 6:
            raise SimulationError("non-finite state (test)")
        return real(*a, **k)

    monkeypatch.setattr(driver_mod, "simulate", fails_at_6)
    with pytest.raises(LearningError) as exc:
        learn(scenario, 9, path="vm", keep_trials=4)
    done = exc.value.result
    assert "6 trials done" in str(exc.value)
    assert _its(done.history) == list(range(6))
    assert _its(done.trials) == [0, 1, 4, 5]                 # the head and the latest two
    assert [len(r.t) > 0 for r in done.history] == [True, True, False, False, True, True]


def _run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_writes_kept_trials_and_every_trials_metrics(capsys, tmp_path):
    out_dir = tmp_path / "ret"
    code, out, err = _run(capsys, "simulate", *SHORT, "--controller", "diarc,larc",
                          "--iterations", "5", "--keep-trials", "4", "--json", "--quiet",
                          "--out", out_dir)
    assert code == 0, err
    runs = json.loads(out)["runs"]
    want = [("diarc", 0)] + [("larc", j) for j in range(6)]
    assert [(r["controller"], r["iteration"]) for r in runs] == want
    saved = json.loads((out_dir / "metrics.json").read_text())["runs"]
    assert [(r["controller"], r["iteration"]) for r in saved] == want
    assert [r["metrics"] for r in saved] == [r["metrics"] for r in runs]
    with xr.open_dataset(out_dir / "timeseries.nc") as ds:
        assert ds["iteration"].values.tolist() == [0, 1, 4, 5]
        assert ds["ilc_shift"].sizes["iteration"] == 4
    cfg = json.loads((out_dir / "config.json").read_text())
    assert cfg["keep_trials"] == 4
    # the same metrics as a run that keeps every trial
    code, out, err = _run(capsys, "simulate", *SHORT, "--controller", "diarc,larc",
                          "--iterations", "5", "--keep-trials", "all", "--json", "--quiet")
    assert code == 0, err
    assert [r["metrics"] for r in json.loads(out)["runs"]] == [r["metrics"] for r in runs]


def test_cli_verdicts_of_trials_not_kept(capsys, monkeypatch):
    # a verdict that names each run and the samples it saw: a trial not kept is judged
    # on its series while it was in memory, not on its empty record
    import auvctl.cli.simulate as cli_sim
    monkeypatch.setattr(cli_sim, "verdicts",
                        lambda rs: [f"{r.controller} trial {r.iteration}: {len(r.t)} samples"
                                    for r in rs])
    code, _, err = _run(capsys, "simulate", *SHORT, "--controller", "larc", "--iterations",
                        "4", "--keep-trials", "2", "--json", "--quiet")
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if "samples" in ln]
    assert lines == [f"auvctl simulate: warning: larc trial {j}: 2200 samples"
                     for j in range(5)]


@pytest.mark.parametrize("bad", ["1", "0", "two", "-4"])
def test_cli_keep_trials_refused(capsys, bad):
    code, out, err = _run(capsys, "simulate", *SHORT, "--controller", "larc",
                          "--keep-trials", bad)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        f"auvctl simulate: error: --keep-trials: {bad}: must be an integer >= 2 (trial 0 and "
        "the last at least) or 'all'"]
