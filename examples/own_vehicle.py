"""Bring your own vehicle: two model files through the path the paper's vehicle takes.

1. ``models/paper_with_yaw_lift.py``: the paper's vehicle plus a yaw moment −N_ur·u·r that
   Eq. 2 does not have. auvctl derives its fifth yaw regressor entry (−u·r); DIARC and LARC
   (serial ILC on DIARC, the paper's gains) track the helical dive under Disturbance 1 with it.
2. ``models/remus100.py``: a REMUS-100-like torpedo with Prestero's (2001) coefficients, its own
   input limits, a disturbance sized for it (``remus100.py:current``) and DIARC gains scaled
   from the paper's (``models/remus100_gains.json``: k and ε by the ratio of the channel
   inertias, 0.15 in surge and 0.10 in pitch and yaw; d_cmax and the rate limits by 1/10, as
   the coefficients are about ten times smaller; D_max covering the disturbance's peak 2.4 N
   and 0.7 N·m). ISMC follows the stated rule from those gains.

For each model it prints the derived regressors, runs DIARC, ISMC and LARC (5 learning trials)
on the helical dive, prints total MAE per trial and writes, per model, the folder ``auvctl
simulate --out`` writes: the figures, ``timeseries.nc`` and ``config.json`` (``auvctl simulate
--config OUT/<model>/config.json`` re-runs it; ``auvctl plot OUT/<model>`` redraws it).
The same runs from the command line::

    auvctl regressors --model examples/models/remus100.py
    auvctl simulate --model examples/models/remus100.py \
        --gains examples/models/remus100_gains.json \
        --disturbance examples/models/remus100.py:current --controller diarc,ismc,larc \
        --iterations 5 --out out/remus100

Run:  python examples/own_vehicle.py [--duration 1000] [--iterations 5] [--out out/own_vehicle]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import auvctl  # noqa: E402
from auvctl import files  # noqa: E402
from auvctl.spec import RunSpec  # noqa: E402
from auvctl.vehicle import describe  # noqa: E402

MODELS = Path(__file__).resolve().parent / "models"


def studies() -> dict:
    """name → the RunSpec fields of each model's study (besides duration and iterations)."""
    remus = MODELS / "remus100.py"
    return {
        "paper_with_yaw_lift": dict(model=str(MODELS / "paper_with_yaw_lift.py"),
                                    disturbance="1"),
        "remus100": dict(model=str(remus), disturbance=f"{remus}:current",
                         gains=json.loads((MODELS / "remus100_gains.json").read_text())),
    }


def run_study(name: str, fields: dict, duration: float, iterations: int, out: Path) -> dict:
    spec = RunSpec(trajectory="helical", controller=("diarc", "ismc", "larc"),
                   duration=duration, iterations=iterations, **fields)
    run = spec.build()
    print(describe(run.scenario.vehicle))
    # stored every 0.25 s, as auvctl simulate --out stores them (the metrics use every sample)
    every = files.stored_every(run.scenario.dt)
    results = [auvctl.simulate(run.scenario, law, log_every=every) for law in run.laws[:2]]
    # trial 0 is DIARC itself (written once), then the learning trials
    larc = auvctl.learn(spec, name="larc", log_every=every)
    results += larc.trials
    totals = {r.controller: r.metrics.total_mae for r in results[:2]}
    totals["larc"] = [float(v) for v in larc.totals]
    print(f"  {name}: total MAE  DIARC {totals['diarc']:.4f}  ISMC {totals['ismc']:.4f}  "
          f"LARC per trial {' '.join(f'{v:.4f}' for v in totals['larc'])}")
    config = files.make_config(run.spec, results, run.files, command="simulate")
    files.save_run(out / name, results, config, learning=[larc])
    return totals


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--out", default="out/own_vehicle")
    a = ap.parse_args(argv)
    if a.duration <= 100.0 or a.iterations < 1:
        print("--duration must exceed 100 s (the metrics start at 100 s) and --iterations "
              "must be >= 1", file=sys.stderr)
        return 2
    out = Path(a.out)
    summary = {name: run_study(name, fields, a.duration, a.iterations, out)
               for name, fields in studies().items()}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
