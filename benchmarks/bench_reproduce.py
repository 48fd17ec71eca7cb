"""Budget of ``auvctl reproduce --out DIR``: wall time, peak memory, bytes written.

Usage: ``python benchmarks/bench_reproduce.py [--json] [--repeats N] [--no-cold]``.

What is measured (each in a fresh subprocess, so the interpreter and every import count):

* **warm**: ``auvctl reproduce --out DIR --quiet`` with the user's compile cache (the
  compiled loops and the cached ILC certificate are there after the first run; one untimed
  run first makes sure of it); the minimum wall time over ``--repeats``;
* **cold**: the same with ``AUVCTL_CACHE_DIR`` set to an empty temporary folder: every loop
  is compiled and the ILC certificate computed (~20 s of it);
* **full**: ``--full`` (every sample stored), once, for the size and memory it costs.

Peak memory is ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` read after each subprocess
(the largest child so far, so each measurement runs in its own child of a fresh helper).
The budget of issue 10: warm ≤ 30 s on 2 cores, peak ≤ 250 MB, ≤ 25 MB written by default.
These are numbers to report, never asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BUDGET = {"wall_s": 30.0, "peak_mb": 250.0, "written_mb": 25.0}

_CHILD = r"""
import json, os, resource, subprocess, sys, time
args, env = json.loads(sys.argv[1]), dict(os.environ)
env.update(json.loads(sys.argv[2]))
t0 = time.perf_counter()
p = subprocess.run([sys.executable, "-m", "auvctl.cli", *args], env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
print(json.dumps({"rc": p.returncode, "wall_s": wall, "peak_mb": peak,
                  "stderr": p.stderr[-2000:]}))
"""


def folder_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 1e6


def measure(extra_args=(), env=None) -> dict:
    """One ``auvctl reproduce --out <tmp>`` in a fresh helper process."""
    with tempfile.TemporaryDirectory(prefix="auvctl-bench-repro-") as tmp:
        out = Path(tmp) / "out"
        args = ["reproduce", "--out", str(out), "--quiet", *extra_args]
        p = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(args),
                            json.dumps(env or {})], capture_output=True, text=True, check=True)
        res = json.loads(p.stdout)
        if res["rc"] != 0:
            raise RuntimeError(f"auvctl reproduce failed ({res['rc']}): {res['stderr']}")
        res["written_mb"] = folder_mb(out)
        res["files"] = sum(1 for p in out.rglob("*") if p.is_file())
        res.pop("stderr")
        return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=2, help="warm repeats (minimum reported)")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-cache run")
    ap.add_argument("--no-full", action="store_true", help="skip the --full run")
    args = ap.parse_args(argv)
    report = {"cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0],
              "budget": BUDGET}
    t0 = time.perf_counter()
    measure()                                           # makes the cache warm (untimed)
    warm = [measure() for _ in range(max(1, args.repeats))]
    report["warm"] = min(warm, key=lambda r: r["wall_s"])
    report["warm_all_wall_s"] = [round(r["wall_s"], 2) for r in warm]
    if not args.no_cold:
        with tempfile.TemporaryDirectory(prefix="auvctl-bench-cache-") as cache:
            report["cold"] = measure(env={"AUVCTL_CACHE_DIR": cache})
    if not args.no_full:
        report["full"] = measure(["--full"])
    report["bench_s"] = time.perf_counter() - t0
    w = report["warm"]
    report["within_budget"] = {"wall_s": w["wall_s"] <= BUDGET["wall_s"],
                               "peak_mb": w["peak_mb"] <= BUDGET["peak_mb"],
                               "written_mb": w["written_mb"] <= BUDGET["written_mb"]}
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"auvctl reproduce --out DIR (all cases, all columns, figures); {report['cpus']} "
          f"CPUs, load average {report['load_avg_1min']:.2f}")
    print(f"{'run':<6}{'wall s':>9}{'peak MB':>10}{'written MB':>12}{'files':>7}")
    for name in ("warm", "cold", "full"):
        r = report.get(name)
        if r:
            print(f"{name:<6}{r['wall_s']:>9.1f}{r['peak_mb']:>10.1f}{r['written_mb']:>12.1f}"
                  f"{r['files']:>7d}")
    print(f"warm wall times: {report['warm_all_wall_s']} s; budget: wall ≤ "
          f"{BUDGET['wall_s']:g} s, peak ≤ {BUDGET['peak_mb']:g} MB, written ≤ "
          f"{BUDGET['written_mb']:g} MB -> "
          + ", ".join(f"{k} {'ok' if v else 'OVER'}" for k, v in
                      report["within_budget"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
