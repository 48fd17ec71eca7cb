"""Wall time of every command whose duration the README states, with the machine and its load.

Usage: ``python benchmarks/bench_readme.py [--json] [--long] [--only NAME[,NAME]]``.

Each command runs in a fresh subprocess (the interpreter and every import count), its output
sent to a temporary folder. "warm" runs use the user's compile cache after one untimed run
has filled it; "cold" runs set ``AUVCTL_CACHE_DIR`` to an empty folder, so every loop is
compiled and every cached certificate recomputed. The 1-minute load average is read before
and after each command: a figure measured with a load above the core count is not a quiet
machine's and is flagged (the load before it starts: a command's own workers raise the load
after). ``--long`` adds the commands that take minutes (``ilc-design``,
``analysis/ilc_methods.py``). These are numbers to report, never asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AUVCTL = [sys.executable, "-m", "auvctl.cli"]

# name: (what the README says, command (OUT is replaced by a fresh folder), cache, long)
COMMANDS = {
    "reproduce-warm": ("29 s warm", [*AUVCTL, "reproduce", "--out", "OUT", "--quiet"],
                       "warm", False),
    "reproduce-cold": ("74 s the first time",
                       [*AUVCTL, "reproduce", "--out", "OUT", "--quiet"], "cold", False),
    "ilc-check-warm": ("about 20 s", [*AUVCTL, "ilc-check", "--quiet"], "warm", False),
    "ilc-check-cold": ("about 20 s", [*AUVCTL, "ilc-check", "--quiet"], "cold", False),
    "larc-5-trials": ("about 1 s warm (5 trials)",
                      [*AUVCTL, "simulate", "--controller", "larc", "--iterations", "5",
                       "--quiet"], "warm", False),
    "diarc-evidence": ("about a minute", [sys.executable, "examples/diarc_evidence.py"],
                       "warm", False),
    "larc-nonrepeating": ("about 25 s", [sys.executable, "examples/larc_nonrepeating.py"],
                          "warm", False),
    "ilc-design": ("about 2 min", [*AUVCTL, "ilc-design", "--quiet"], "warm", True),
    "ilc-methods": ("about 15 min", [sys.executable, "analysis/ilc_methods.py", "--out",
                                     "OUT"], "warm", True),
}


def run_once(cmd: list, env: dict) -> dict:
    with tempfile.TemporaryDirectory(prefix="auvctl-bench-readme-") as tmp:
        args = [str(Path(tmp) / "out") if a == "OUT" else a for a in cmd]
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        p = subprocess.run(args, cwd=tmp if "OUT" not in cmd else ROOT, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t0
        if p.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(args)} exited {p.returncode}: {p.stderr[-1500:]}")
        return {"wall_s": wall, "rc": p.returncode, "load_before": load0,
                "load_after": os.getloadavg()[0]}


def measure(name: str, repeats: int) -> dict:
    claim, cmd, cache, _ = COMMANDS[name]
    cmd = [str(ROOT / a) if a.startswith(("examples/", "analysis/")) else a for a in cmd]
    env = dict(os.environ)
    if cache == "cold":
        with tempfile.TemporaryDirectory(prefix="auvctl-bench-cache-") as c:
            env["AUVCTL_CACHE_DIR"] = c
            runs = [run_once(cmd, env)]
    else:
        run_once(cmd, env)                                   # fills the cache (untimed)
        runs = [run_once(cmd, env) for _ in range(repeats)]
    best = min(runs, key=lambda r: r["wall_s"])
    return {"readme": claim, **best, "all_wall_s": [round(r["wall_s"], 2) for r in runs]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    ap.add_argument("--long", action="store_true", help="also the commands that take minutes")
    ap.add_argument("--only", default=None, metavar="NAME[,NAME]",
                    help="only these (" + ", ".join(COMMANDS) + ")")
    ap.add_argument("--repeats", type=int, default=2, help="warm repeats (minimum reported)")
    args = ap.parse_args(argv)
    names = [n for n, c in COMMANDS.items() if args.long or not c[3]]
    if args.only:
        wanted = args.only.split(",")
        bad = [n for n in wanted if n not in COMMANDS]
        if bad:
            ap.error(f"--only: {','.join(bad)}: allowed: {', '.join(COMMANDS)}")
        names = wanted
    cpus = os.cpu_count() or 1
    report = {"machine": f"{platform.machine()}, {cpus} CPUs, {platform.python_version()}",
              "cpus": cpus, "results": {}}
    for name in names:
        r = measure(name, max(1, args.repeats))
        # quiet: nothing else was running when it started (its own workers raise the load)
        r["quiet"] = r["load_before"] < cpus
        report["results"][name] = r
        if not args.json:
            print(f"{name:<18} {r['wall_s']:7.1f} s  (README: {r['readme']}; load "
                  f"{r['load_before']:.2f} -> {r['load_after']:.2f}"
                  f"{'' if r['quiet'] else ', NOT QUIET'})", flush=True)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(f"machine: {report['machine']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
