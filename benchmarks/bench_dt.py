"""The sample time against the paper's metrics: where does a coarser --dt change the result?

Usage::

    python benchmarks/bench_dt.py [--dts 0.01,0.02,0.025,0.04,0.05,0.08,0.1]
                                  [--controllers ismc,diarc] [--duration 1000] [--json]

Runs the paper's four cases (combined and helical, Disturbances 1 and 2, the paper's
deviation, no start-up blend: the CLI's default) for each controller at each dt and prints
the total MAE (t >= 100 s) relative to the first dt of the list (0.01 s, the paper's), with
the divergence verdict of :func:`auvctl.metrics.divergence`. The largest dt whose totals stay
within 10 % of the first on every case and law is printed last: the measured limit behind
:data:`auvctl.prerun.DT_MEASURED` (a pre-run warning beyond it).

Numbers to report, not assertions. ``--json`` prints only JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

CASES = (("combined", 1), ("combined", 2), ("helical", 1), ("helical", 2))
TOLERANCE = 0.10


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dts", default="0.01,0.02,0.025,0.04,0.05,0.08,0.1")
    ap.add_argument("--controllers", default="ismc,diarc")
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from auvctl import Scenario, simulate

    dts = [float(v) for v in args.dts.split(",")]
    laws = [c.strip() for c in args.controllers.split(",")]
    rows, t0 = [], time.perf_counter()
    for traj, dist in CASES:
        for law in laws:
            ref = None
            for dt in dts:
                sc = Scenario.paper(traj, dist, duration=args.duration, dt=dt)
                r = simulate(sc, law, log_every=None)
                total = r.metrics.total_mae if r.metrics is not None else float("nan")
                ref = total if ref is None else ref
                rows.append({"case": f"{traj}-d{dist}", "controller": law, "dt": dt,
                             "total_mae": total, "ratio": total / ref,
                             "diverged_t": r.info["divergence"]["diverged_t"],
                             "run_s": r.info["run_s"]})
                if not args.json:
                    d = rows[-1]
                    print(f"{d['case']:12s} {law:6s} dt={dt:<6g} total MAE {total:10.4f} "
                          f"ratio {d['ratio']:7.3f}"
                          + (f"  DIVERGED at t = {d['diverged_t']:.2f} s"
                             if d["diverged_t"] is not None else ""), flush=True)
    ok = [dt for dt in dts
          if all(abs(r["ratio"] - 1.0) <= TOLERANCE and r["diverged_t"] is None
                 for r in rows if r["dt"] <= dt)]
    limit = max(ok) if ok else None
    out = {"rows": rows, "tolerance": TOLERANCE, "largest_dt_within": limit,
           "wall_s": time.perf_counter() - t0}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"largest dt within {100 * TOLERANCE:g} % of dt = {dts[0]:g} on every case and "
              f"law: {limit} (wall {out['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
