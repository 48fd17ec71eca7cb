"""Start-up from off the path: the Monte Carlo study with and without the start-up blend.

The study of ``auvctl montecarlo --runs 100 --seed 2 --trajectory helical --disturbance 1``
(random ±10 %/±30 % beliefs, random disturbance phases, ±1 m initial offsets; ISMC, DIARC,
LARC-1, LARC-2) run twice: with the start-up blend of :mod:`auvctl.startup` (the default in
Monte Carlo) and without it (``--no-startup-blend``). Prints per controller the median / p95 /
worst total MAE, errors and diverged runs (|η_1e| > 5 m after 100 s), the fraction of samples
with LARC-1 < DIARC < ISMC, and the samples that diverge without the blend with their largest
error after 100 s with it.

The blend removes the cross-track and vertical initial errors only (:mod:`auvctl.startup`
says why not the along-track one). For the counts over seeds 0-9 with the median over seeds
see ``python benchmarks/bench_seeds.py``.

Run:  python examples/montecarlo_startup.py [--quick] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import auvctl
from auvctl.montecarlo import ORDERING, column_label, run_montecarlo


def study(runs: int, duration: float, workers: int, blend: bool):
    base = auvctl.Scenario.paper("helical", 1, duration=duration)
    return run_montecarlo(base, runs=runs, seed=2, workers=workers, startup_blend=blend)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="6 samples of 150 s (a smoke test)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    runs, duration = (6, 150.0) if args.quick else (100, 1000.0)
    res = {blend: study(runs, duration, args.workers, blend) for blend in (True, False)}
    print(f"helical dive, Disturbance 1, seed 2, {runs} samples of {duration:g} s")
    print(f"{'controller':11s}{'blend':>6s}{'median':>9s}{'p95':>9s}{'worst':>9s}"
          f"{'errors':>8s}{'diverged':>10s}")
    for c in res[True].controllers:
        for blend in (True, False):
            s = res[blend].summary[c]
            a = s["total_mae"]
            print(f"{column_label(c):11s}{'on' if blend else 'off':>6s}{a['median']:9.4g}"
                  f"{a['p95']:9.4g}{a['worst']:9.4g}{s['failed']:8d}{s['diverged']:10d}")
    for blend in (True, False):
        r = res[blend]
        print(f"blend {'on ' if blend else 'off'}: {ORDERING} in "
              f"{100 * r.ordering.get(ORDERING, float('nan')):.0f} % of samples; "
              f"wall {r.info['wall_s']:.1f} s")
    for c in res[False].controllers:
        samples = [s for s, *_ in res[False].diverged[c]]
        if samples:
            worst_on = np.max(res[True].max_error[c][samples])
            print(f"{column_label(c)} diverges without the blend in samples {samples}; with it "
                  f"their largest |eta_1e| after 100 s is {worst_on:.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
