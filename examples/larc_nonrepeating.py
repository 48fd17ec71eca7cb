"""What serial learning does when trials do not repeat, when the measurement is noisy, and on
a path and current the paper does not use.

Repetition is ILC's assumption. This script runs LARC (serial ILC on DIARC, the paper's gains
and the default Q) for ``--iterations`` learning trials on:

1. helical-d1 and combined-d2 with the disturbance's phases jittered from trial to trial
   (N(0, σ²) per trial, σ = 0.05, 0.2, 0.5 rad) and drawn afresh each trial;
2. the same cases with white position noise (0.05, 0.2, 0.5 m) in what the learning law sees;
3. a path of our own (straight leg, 10 m depth step, 90° turn of 100 m radius, 800 s, started
   off the path) under Disturbance 1 and under a current of our own (0.2 and 0.5 rad/s
   sinusoids), on DIARC and on ISMC.

It prints total MAE per trial (trial 0 = the base law alone) and writes ``nonrepeating.json``
to ``--out``.

Run:  python examples/larc_nonrepeating.py [--iterations 5] [--duration 1000] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import casadi as ca

import auvctl
from auvctl.learning import SensorNoise, learn, phase_jitter, random_phases


def own_path(duration: float) -> auvctl.Trajectory:
    """Straight leg along x at 1.5 m/s, a smooth 10 m depth step near 250 s, then from 400 s a
    90° turn of 100 m radius and a straight leg along y (tangent-continuous joints)."""
    speed, radius, t_turn = 1.5, 100.0, 400.0
    t_out = t_turn + radius * (ca.pi / 2) / speed          # end of the turn

    def f(t):
        a = speed * (t - t_turn) / radius
        x_turn, y_turn = speed * t_turn + radius * ca.sin(a), radius * (1 - ca.cos(a))
        x = ca.if_else(t < t_turn, speed * t,
                       ca.if_else(t < t_out, x_turn, speed * t_turn + radius))
        y = ca.if_else(t < t_turn, 0 * t,
                       ca.if_else(t < t_out, y_turn, radius + speed * (t - t_out)))
        z = 10 + 5 * (1 + ca.tanh((t - 250) / 30))
        return x, y, z

    return auvctl.Trajectory(f, duration, name="own-path")


def own_current(t, nu, params):
    """A current of our own: surge and yaw sinusoids at 0.2 and 0.5 rad/s (N, N·m)."""
    return 30 * ca.sin(0.2 * t), 10 * ca.sin(0.5 * t), 5, 8 * ca.cos(0.2 * t), \
        20 * ca.sin(0.5 * t + 1)


def _row(res) -> list:
    return [round(v, 4) for v in res.totals]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--out", default="out/nonrepeating")
    a = ap.parse_args(argv)
    if a.duration <= 100.0:
        print("--duration must exceed 100 s (the metrics start at 100 s)", file=sys.stderr)
        return 2
    out: dict = {}
    for traj, dist in (("helical", 1), ("combined", 2)):
        sc = auvctl.Scenario.paper(traj, disturbance=dist, duration=a.duration)
        rows = {"repeating": _row(learn(sc, a.iterations))}
        for std in (0.05, 0.2, 0.5):
            rows[f"phase jitter {std} rad"] = _row(
                learn(sc, a.iterations, trial_scenario=phase_jitter(sc, std, seed=1)))
        rows["fresh random phases"] = _row(
            learn(sc, a.iterations, trial_scenario=random_phases(sc, seed=1)))
        for std in (0.05, 0.2, 0.5):
            rows[f"position noise {std} m"] = _row(
                learn(sc, a.iterations, noise=SensorNoise(position_std_m=std, seed=1)))
        out[sc.name] = rows
    path = own_path(min(a.duration, 800.0))
    for label, dist in (("d1", 1), ("own current", own_current)):
        sc = auvctl.Scenario.for_trajectory(path, disturbance=dist, initial=(1.0, -1.0, 10.5),
                                            name=f"own-path, {label}")
        out[sc.name] = {base: _row(learn(sc, a.iterations, base=base))
                        for base in ("diarc", "ismc")}
    for case, rows in out.items():
        print(f"{case}: total MAE per trial (trial 0 = base law alone)")
        for name, vals in rows.items():
            print(f"  {name:<24s} " + " ".join(f"{v:.4f}" for v in vals))
    folder = Path(a.out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "nonrepeating.json").write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
