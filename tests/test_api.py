"""The result objects as a user meets them: short reprs (the data behind ``.to_xarray()``) and
the learned feedforward with its time (issue 17, item 8)."""

from __future__ import annotations

import numpy as np
import pytest

import auvctl

LIMIT = 300                  # characters: a repr is a line, not a data dump


@pytest.fixture(scope="module")
def scenario():
    return auvctl.Scenario.paper("helical", 1).replace(duration=110.0)


@pytest.fixture(scope="module")
def learned(scenario):
    return auvctl.learn(scenario, 1, path="vm", name="larc")


def test_scenario_and_simresult_reprs_are_short_with_key_numbers(scenario):
    text = repr(scenario)
    assert len(text) <= LIMIT and "\n" not in text
    assert "helical-d1" in text and "11000 steps" in text and "dt = 0.01 s" in text
    r = auvctl.simulate(scenario, "diarc", path="vm")
    text = repr(r)
    assert len(text) <= LIMIT and "\n" not in text
    assert text.startswith("SimResult(DIARC on helical-d1: 11000 samples")
    assert f"total MAE {r.metrics.total_mae:.4g}" in text and ".to_xarray()" in text
    bad = sorted(k for k, v in r.violations.items() if v["count"])
    assert f"bounds violated: {', '.join(bad) or 'none'}" in text


def test_ilcresult_repr_and_feedforward_time(learned, scenario):
    text = repr(learned)
    assert len(text) <= LIMIT and "\n" not in text
    assert text.startswith("ILCResult(serial on diarc, helical-d1: 2 trial(s)")
    totals = learned.totals
    assert f"{totals[0]:.4g} -> {totals[1]:.4g}" in text
    ff, t = learned.feedforward, learned.feedforward_t
    assert isinstance(ff, np.ndarray) and ff.shape == (scenario.n_steps, 3)   # as before
    assert t.shape == (scenario.n_steps,)
    np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.dt)
    # the shift is zero before the start-up taper's t0 = 10 s and not after it
    assert np.all(ff[t < 10.0] == 0.0) and np.any(ff[t > 40.0] != 0.0)


def test_ilcresult_feedforward_time_is_full_rate_when_trials_are_decimated(scenario):
    res = auvctl.learn(scenario, 1, path="vm", log_every=10)
    assert len(res.trials[0].t) == -(-scenario.n_steps // 10)
    assert res.feedforward.shape[0] == res.feedforward_t.shape[0] == scenario.n_steps


def test_montecarlo_repr_is_short_with_each_columns_median(scenario):
    mc = auvctl.run_montecarlo(scenario, ("ismc", "diarc"), runs=2, seed=0, path="vm")
    text = repr(mc)
    assert len(text) <= LIMIT and "\n" not in text
    assert text.startswith("MonteCarloResult(2 samples of helical-d1, seed 0")
    for c in mc.controllers:
        label = next(col.label for col in mc.columns if col.key == c)
        assert f"{label} {mc.summary[c]['total_mae']['median']:.4g}" in text


def test_design_repr_is_short(scenario):
    from auvctl.frequency import Certificate
    from auvctl.learning.design import Design
    cert = Certificate(gains=(), cutoff_hz=0.1, order=2, dt=0.01, scenario="helical-d1",
                       draws=["scenario"] * 4, omega=np.linspace(0.01, 10, 300),
                       entries=[{"controller": "diarc", "trim": tr, "axis": ax, "sup": 0.5,
                                 "omega_peak": 0.3, "at_omega0": 0.2, "draw": "scenario"}
                                for tr in ("straight", "turn", "helix")
                                for ax in ("along", "cross", "vertical", "coupled")],
                       required=0.9)
    d = Design(scenario="helical-d1", base="diarc", gain=0.75, cutoff_hz=0.1, order=2,
               margin=0.1, certificate=cert, predicted={"along": 0.1, "cross": 0.3,
                                                        "vertical": 0.2},
               candidates=[{"gain": g} for g in range(6)])
    text = repr(d)
    assert len(text) <= LIMIT and "\n" not in text
    assert "L = 0.75·Ĉ⁻¹" in text and "holds (sup 0.5000, required < 0.9)" in text
    assert "predicted contraction 0.3000" in text and "6 candidates" in text
