"""Bring your own vehicle, path and current, and compare ISMC with DIARC on it.

The vehicle is the paper's with a 20 % heavier hull and more drag, the path a figure-eight
with a slow depth oscillation, the disturbance a steady current plus a wave-like yaw moment.
Writes the paper-style figures, time series and the configuration to ``--out``. (For a
vehicle with equations of its own, a model file, see ``own_vehicle.py``.)

Run:  python examples/custom_vehicle.py [--duration 600] [--out out/custom]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca

import auvctl
from auvctl import files
from auvctl.spec import RunSpec


def figure_eight(t):
    """A 120 m × 60 m figure-eight at about 1.4 m/s, depth 20 ± 3 m (|θ_d| ≈ 5°)."""
    w = 0.012
    return 60 * ca.sin(w * t), 30 * ca.sin(2 * w * t), 20 + 3 * ca.sin(0.01 * t)


def current(t, nu, params):
    """A steady 0.2 m/s-equivalent head current and a wave-like yaw moment (N, N·m)."""
    u = nu[0]
    drag = params.Xuu * ((u + 0.2) * ca.fabs(u + 0.2) - u * ca.fabs(u))
    return -drag, 8 * ca.sin(0.2 * t), 4, 5 * ca.cos(0.25 * t), 15 * ca.sin(0.2 * t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--out", default="out/custom")
    args = ap.parse_args(argv)

    vehicle = auvctl.AUVParams.nominal().scaled({"m11": 1.2, "m22": 1.2, "m33": 1.2,
                                                 "Xu": 1.3, "Xuu": 1.3})
    # One run specification: the functions by reference (this file), the vehicle inline, so
    # `auvctl simulate --config OUT/config.json` re-runs exactly this study.
    here = Path(__file__).resolve()
    spec = RunSpec(trajectory=f"{here}:figure_eight", disturbance=f"{here}:current",
                   controller=("ismc", "diarc"), duration=args.duration, deviation="random",
                   seed=7, vehicle=vehicle.to_dict())
    run = spec.build()
    results = [auvctl.simulate(run.scenario, law) for law in run.laws]
    for r in results:
        m = r.metrics
        text = "no metrics (run ≤ 100 s)" if m is None else \
            f"total MAE {m.total_mae:.4f}, total MSE {m.total_mse:.4f}"
        print(f"{r.controller}: {text}")
    import matplotlib
    matplotlib.use("Agg")
    config = files.make_config(run.spec, results, run.files, command="simulate")
    written = files.save_run(args.out, results, config)
    print(f"wrote {len(written)} files to {args.out} (re-run: auvctl simulate --config "
          f"{Path(args.out) / 'config.json'})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
