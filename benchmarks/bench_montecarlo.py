"""What a Monte Carlo sample of ISMC, DIARC, LARC-1 and LARC-2 costs, and where the time goes.

Usage::

    python benchmarks/bench_montecarlo.py [--samples 10] [--runs 1000] [--workers 2] [--json]

1. **Per sample, one core**: ``--samples`` samples of the paper's helical dive under
   Disturbance 1 (1000 s, dt = 0.01 s; the study's defaults: the start-up blend on, two
   serial learning trials on DIARC, DIARC's run reused as the learning's trial 0), in this
   process after one warm-up sample. The time inside the compiled closed loop (every call of
   the generated C, :class:`auvctl.compiled.BufferedFunction`) is measured apart; the
   *overhead* is the rest (metrics and bound tallies, non-finite checks, the start-up blend,
   the learning updates, the records), reported as a fraction of the sample's wall time.
2. **A study**: ``auvctl montecarlo --runs N`` on ``--workers`` processes (default 2), wall
   time from the command line (``--runs 0`` skips it).

Numbers to report, not assertions; the compile cache is the user's (warm after the first run).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time


def per_sample(samples: int) -> dict:
    import auvctl
    from auvctl import compiled, montecarlo
    base = auvctl.Scenario.paper("helical", disturbance=1)
    montecarlo.run_montecarlo(base, runs=1, seed=0)               # build and load the loops
    spent = {"s": 0.0, "calls": 0}
    real = compiled.BufferedFunction.__call__

    def timed(self, args, outs):
        t0 = time.perf_counter()
        real(self, args, outs)
        spent["s"] += time.perf_counter() - t0
        spent["calls"] += 1

    compiled.BufferedFunction.__call__ = timed
    try:
        t0 = time.perf_counter()
        res = montecarlo.run_montecarlo(base, runs=samples, seed=0)
        wall = time.perf_counter() - t0
    finally:
        compiled.BufferedFunction.__call__ = real
    per = wall / samples
    sim = spent["s"] / samples
    return {"samples": samples, "columns": list(res.controllers), "sample_s": per,
            "simulation_s": sim, "overhead_s": per - sim,
            "overhead_fraction": (per - sim) / per, "compiled_calls": spent["calls"],
            "study_setup_s": res.info.get("warm_cache_s")}


def study(runs: int, workers: int) -> dict:
    cmd = [sys.executable, "-m", "auvctl.cli", "montecarlo", "--runs", str(runs),
           "--workers", str(workers), "--quiet", "--json"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"auvctl montecarlo failed: {p.stderr.strip()}")
    doc = json.loads(p.stdout)
    summary = doc.get("summary", {})
    return {"runs": runs, "workers": workers, "wall_s": wall, "samples_per_s": runs / wall,
            "median_total_mae": {c: s["total_mae"]["median"] for c, s in summary.items()},
            "diverged": {c: s["diverged"] for c, s in summary.items()},
            "ordering": doc.get("ordering")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=10, help="samples timed in-process")
    ap.add_argument("--runs", type=int, default=0, help="samples of the CLI study (0: skip)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = {"per_sample": per_sample(a.samples)}
    if a.runs:
        out["study"] = study(a.runs, a.workers)
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    p = out["per_sample"]
    print(f"one sample (ISMC, DIARC, LARC-1, LARC-2; 1000 s each), one core, mean of "
          f"{p['samples']}: {p['sample_s']:.3f} s; in the compiled loop {p['simulation_s']:.3f} s;"
          f" overhead {p['overhead_s']:.3f} s = {100 * p['overhead_fraction']:.1f} % of the "
          "sample")
    if "study" in out:
        s = out["study"]
        print(f"auvctl montecarlo --runs {s['runs']} --workers {s['workers']}: "
              f"{s['wall_s']:.0f} s ({s['samples_per_s']:.2f} samples/s); diverged "
              f"{s['diverged']}; ordering {s['ordering']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
