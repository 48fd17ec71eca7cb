"""Freeze the shared kinematics gains on a case that is not one of the paper's four.

Protocol (docs/protocol.md, "Comparing fairly"): one grid search, on a tuning mission that the
paper never runs — a straight leg with a 10 m depth step, then a 60 m-radius turn — with
Disturbance 1 at phases the paper does not use, the paper's parameter deviations and the
paper's start-up (u = 0.01 m/s, a 1.5/1.0/0.5 m offset). The objective is the sum of ISMC's
and DIARC's total MAE (t ≥ 100 s), so neither dynamics law is favoured; gains that saturate
an input on more than 1 % of the samples after 100 s or break a state bound after 100 s are
rejected (the start-up from 0.01 m/s is allowed its transient, as in the paper's figures).
k2 = k3 and Δ_y = Δ_z keep the grid small. The winner becomes ``KinematicsGains()``'s defaults.

Run:  python examples/tune_kinematics.py [--out DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import casadi as ca
import numpy as np

import auvctl
import auvctl.simulator
from auvctl import disturbance, reference
from auvctl.guidance import KinematicsGains

GRID = {"k1": (0.5, 1.0, 2.0, 4.0), "k23": (1.0, 2.0, 3.0, 5.0, 8.0), "delta": (1.0, 2.0, 3.0, 5.0)}
SMOKE_GRID = {"k1": (4.0,), "k23": (5.0, 8.0), "delta": (1.0,)}


def tuning_path(t):
    """Straight leg along +x at 1.5 m/s, depth step 10 → 20 m over 50–100 s, turn from 150 s."""
    z = reference.piecewise(t, [50, 100], [10 + 0 * t,
                                           15 - 5 * ca.cos(ca.pi * (t - 50) / 50), 20 + 0 * t])
    x = reference.piecewise(t, [150], [1.5 * t, 225 + 60 * ca.sin(1.5 * (t - 150) / 60)])
    y = reference.piecewise(t, [150], [0 * t, 60 - 60 * ca.cos(1.5 * (t - 150) / 60)])
    return x, y, z


def tuning_scenario(gains: KinematicsGains, duration: float = 300.0) -> auvctl.Scenario:
    traj = reference.Trajectory(tuning_path, duration, name="tuning")
    return auvctl.Scenario.for_trajectory(
        traj, disturbance=disturbance.paper(1, phase=(1.0, 2.0)), deviation="paper",
        initial=(1.5, 1.0, 10.5), kinematics=gains, name="tuning")


def score(gains: KinematicsGains, duration: float = 300.0) -> dict:
    row = {"gains": gains.to_dict(), "total_mae": {}, "ok": True}
    for ctrl in ("ismc", "diarc"):
        sc = tuning_scenario(gains, duration)
        try:
            # the VM: each grid point bakes other gains into the step, and compiling 2 × 80
            # C libraries would cost more than it saves
            r = auvctl.simulate(sc, controller=ctrl, path="vm")
        except auvctl.SimulationError as exc:
            row["ok"], row["reason"] = False, f"{ctrl}: {exc}"
            return row
        late = r.t >= 100
        sat = max(np.mean(np.abs(r.tau[late, i]) >= sc.limits.tau_max[i]) for i in range(3))
        late_viol = auvctl.simulator.violations(r.t[late], r.state[late], sc.limits)
        broken = [k for k, v in late_viol.items() if v["count"]]
        row["total_mae"][ctrl] = r.metrics.total_mae
        if sat > 0.01 or broken or not np.isfinite(r.metrics.total_mae):
            row["ok"], row["reason"] = False, f"{ctrl}: saturation {sat:.3f}, bounds {broken}"
    row["objective"] = sum(row["total_mae"].values()) if row["ok"] else float("inf")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/tuning")
    ap.add_argument("--duration", type=float, default=300.0,
                    help="length of each tuning run, s (metrics need > 100 s)")
    ap.add_argument("--smoke", action="store_true", help="a two-point grid, for tests")
    args = ap.parse_args(argv)
    if not 100.0 < args.duration <= 300.0:
        ap.error(f"--duration must be in (100, 300] s, got {args.duration}")
    grid = SMOKE_GRID if args.smoke else GRID
    rows = []
    for k1, k23, delta in itertools.product(grid["k1"], grid["k23"], grid["delta"]):
        g = KinematicsGains(k1=k1, k2=k23, k3=k23, delta_y=delta, delta_z=delta)
        row = score(g, args.duration)
        rows.append(row)
        maes = " ".join(f"{c}={v:8.3f}" for c, v in row["total_mae"].items())
        print(f"k1={k1:<4} k2=k3={k23:<4} Δ={delta:<4} {maes} "
              f"{'' if row['ok'] else 'REJECTED: ' + row.get('reason', '')}", file=sys.stderr)
    best = min(rows, key=lambda r: r["objective"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuning.json").write_text(json.dumps({"grid": grid, "duration": args.duration,
                                                 "rows": rows, "best": best}, indent=1))
    print(json.dumps({"best": best["gains"], "objective": best["objective"],
                      "total_mae": best["total_mae"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
