"""Regression pin: the metrics of the four paper cases and of one user case.

The values in ``data/pinned_metrics.json`` were produced by the landed base (ISMC and DIARC,
before the run-specification refactor). Refactors of the application layer must leave every
number within 1e-12; a change of the physics or the laws must update the file on purpose,
with the reason in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import pytest

import auvctl

PINNED = json.loads((Path(__file__).parent / "data" / "pinned_metrics.json").read_text())


def _user_case():
    path = auvctl.reference.Trajectory(
        lambda t: (1.2 * t, 20 * ca.sin(0.02 * t), 10 + 0.01 * t), 300.0, name="pin")
    return auvctl.Scenario.for_trajectory(path, disturbance=2, deviation="random", seed=3)


def _cases():
    for key in sorted({k.split("/")[0] for k in PINNED}):
        if key == "user":
            yield key, _user_case
        else:
            traj, d = key.split("-d")
            yield key, (lambda t=traj, n=int(d): auvctl.Scenario.paper(t, disturbance=n))


@pytest.mark.parametrize("case,make", list(_cases()), ids=[k for k, _ in _cases()])
def test_metrics_are_pinned(case, make):
    sc = make()
    for controller in ("ismc", "diarc"):
        got = auvctl.simulate(sc, controller).metrics.to_dict()
        want = PINNED[f"{case}/{controller}"]
        assert got["total_mae"] == pytest.approx(want["total_mae"], abs=1e-12, rel=0)
        assert got["total_mse"] == pytest.approx(want["total_mse"], abs=1e-12, rel=0)
        for kind in ("mae", "mse"):
            for axis, v in want[kind].items():
                assert got[kind][axis] == pytest.approx(v, abs=1e-12, rel=0), (kind, axis)
