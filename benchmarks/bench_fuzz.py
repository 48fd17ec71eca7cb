"""The long fuzz run of the ``auvctl`` command (tests/fuzz_harness.py): generated bad inputs,
bad files and injected faults for every command, each in a subprocess, classified against
the exit-code contract.

Usage::

    python benchmarks/bench_fuzz.py [--cases 500] [--seed 0] [--jobs 2] [--timeout 120]
                                    [--commands simulate,plot] [--id ID ...] [--no-timing]
                                    [--workdir DIR] [--json]

Printed: the machine, the counts per class (ok, wrong-exit, traceback, internal, multi-line,
bad-shape, bad-json, bad-help, timeout) overall and per command, then every failing case with
its id, a reproducer (the auvctl command line; DIR is its folder under --workdir, whose files
are kept there) and the first lines of its stderr. Cases listed in
``fuzz_harness.KNOWN`` are marked "known". Numbers to report, not assertions: the exit code
is 0 whatever the counts (2 on a bad option of this script). ``--json`` prints only JSON on
stdout (progress on stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import fuzz_harness as fh  # noqa: E402
from _common import positive  # noqa: E402


def _commands(text: str) -> tuple:
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [c for c in names if c not in fh.COMMANDS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: allowed: {', '.join(fh.COMMANDS)}")
    return names


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=positive, default=500, help="cases to run (default 500)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.add_argument("--jobs", type=positive, default=2, help="cases at a time (default 2)")
    p.add_argument("--timeout", type=float, default=120.0,
                   help="seconds before a case is killed (default 120)")
    p.add_argument("--commands", type=_commands, default=None,
                   help=f"only these commands (comma-separated among {', '.join(fh.COMMANDS)})")
    p.add_argument("--id", dest="ids", action="append", default=None,
                   help="only the generated case with this id (repeatable), e.g. to re-run "
                        "the failures of a run")
    p.add_argument("--no-timing", action="store_true",
                   help="skip the cases whose outcome depends on timing (SIGINT at start-up)")
    p.add_argument("--workdir", default=None,
                   help="where the case folders go (default a new temporary folder, kept)")
    p.add_argument("--json", action="store_true", help="print only JSON on stdout")
    return p.parse_args(argv)


def failure_record(o: fh.Outcome, workdir: Path) -> dict:
    folder = str(workdir / fh.re.sub(r"[^\w.-]+", "_", o.case.id)[:120])
    return {"id": o.case.id, "class": o.klass, "exit": o.code,
            "allowed": sorted(o.case.expect), "known": o.case.known(),
            "reproducer": o.case.reproducer(folder), "detail": o.detail,
            "stderr": [fh._short(ln, 400) for ln in o.stderr.splitlines() if ln.strip()][:6],
            "seconds": round(o.seconds, 2)}


def report(doc: dict) -> str:
    lines = [f"auvctl fuzz: {doc['cases']} cases, seed {doc['seed']}, "
             f"{doc['wall_s']:.0f} s on {doc['machine']['cores']} cores "
             f"(load {doc['machine']['load_before']} -> {doc['machine']['load_after']})"]
    t = doc["tally"]
    lines.append("by class: " + ", ".join(f"{k} {v}" for k, v in t["by_class"].items() if v))
    lines.append("by command:")
    for cmd, row in sorted(t["by_command"].items()):
        n = sum(row.values())
        lines.append(f"  {cmd:<11} {n:>4}  " + ", ".join(f"{k} {v}" for k, v in
                                                         sorted(row.items())))
    fails = doc["failures"]
    lines.append(f"failing cases: {len(fails)} ({t['known']} known); folders in "
                 f"{doc['workdir']}")
    for f in fails:
        tag = f" [known: {f['known']}]" if f["known"] else ""
        lines.append(f"- {f['id']}: {f['class']}, exit {f['exit']} (allowed "
                     f"{f['allowed']}){tag}")
        lines.append(f"    $ {f['reproducer']}")
        lines.append(f"    $ python benchmarks/bench_fuzz.py --cases {doc['cases_drawn']} "
                     f"--seed {doc['seed']} --id {shlex.quote(f['id'])}")
        for ln in f["stderr"][:3]:
            lines.append(f"    | {ln[:300]}")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = parse_args(argv)
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="auvctl-fuzz-")).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("AUVCTL_CACHE_DIR", str(workdir / ".cache"))
    cases = fh.generate(args.cases, args.seed, args.commands)
    if args.ids:
        wanted = set(args.ids)
        cases = [c for c in cases if c.id in wanted]
    if args.no_timing:
        cases = [c for c in cases if not c.timing]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    done = [0]

    def progress(o):
        done[0] += 1
        if o.klass != "ok" or done[0] % 25 == 0:
            print(f"[{done[0]}/{len(cases)}] {o.klass}: {o.case.id} ({o.seconds:.1f} s)",
                  file=sys.stderr, flush=True)

    outcomes = fh.run_cases(cases, workdir / "cases", fh.Base(workdir / "base"),
                            jobs=args.jobs, timeout=args.timeout, progress=progress)
    doc = {"cases": len(outcomes), "cases_drawn": args.cases, "seed": args.seed,
           "wall_s": time.perf_counter() - t0,
           "machine": {"cores": os.cpu_count(), "python": platform.python_version(),
                       "load_before": round(load0, 2),
                       "load_after": round(os.getloadavg()[0], 2)},
           "workdir": str(workdir / "cases"), "tally": fh.tally(outcomes),
           "seconds": {"median": sorted(o.seconds for o in outcomes)[len(outcomes) // 2],
                       "max": max(o.seconds for o in outcomes)},
           "failures": [failure_record(o, workdir / "cases") for o in outcomes
                        if o.klass != "ok"]}
    if args.json:
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")
    else:
        print(report(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
