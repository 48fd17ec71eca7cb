"""``auvctl reproduce``: the paper's four cases (Tables 1–4) beside the paper's numbers.

Each case is ``Scenario.paper(trajectory, disturbance)`` with the paper's initial state and
parameter deviations, 1000 s at dt = 0.01 s, run for every requested controller under the
frozen protocol (shared kinematics gains, DIARC's paper gains, ISMC's gain rule).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

CASES = (("combined", 1), ("combined", 2), ("helical", 1), ("helical", 2))
CASE_NAMES = {f"{t}-{d}": (t, d) for t, d in CASES}


def run_cases(controllers=("ismc", "diarc"), cases=CASES, duration: float = 1000.0,
              progress_stream=None) -> list:
    """Simulate ``controllers`` on each case; returns [(scenario, [SimResult, ...]), ...]."""
    from .cli import _Progress
    from .scenarios import Scenario
    from .simulator import simulate

    out = []
    for traj, dist in cases:
        sc = Scenario.paper(traj, disturbance=dist, duration=duration)
        results = []
        for name in controllers:
            prog = _Progress(f"{name} on {sc.name}", sc.n_steps, progress_stream or sys.stderr)
            try:
                results.append(simulate(sc, name, progress=prog))
            except BaseException:
                prog.finish(ok=False)
                raise
            prog.finish()
        out.append((sc, results))
    return out


def summary_table(runs: list) -> str:
    """Totals per case and controller, ours beside the paper's, and the DIARC/ISMC ratio."""
    from . import io as run_io
    from .cli import _table

    header = ["Case", "Table"]
    ctrls = [r.controller for r in runs[0][1]]
    for c in ctrls:
        header += [f"{c.upper()} MAE", "paper", f"{c.upper()} MSE", "paper"]
    both = "ismc" in ctrls and "diarc" in ctrls
    if both:
        header += ["DIARC/ISMC MAE", "paper", "DIARC/ISMC MSE", "paper"]
    rows = []
    for sc, results in runs:
        key = run_io.paper_table_key(sc)
        row = [sc.name, key.replace("table", "") if key else "—"]
        ours, paper = {}, {}
        for r in results:
            p = run_io.paper_values(key, r.controller)
            m = r.metrics
            ours[r.controller], paper[r.controller] = m, p
            row += [_fmt(m.total_mae if m else None), _fmt(p and p["total_mae"]),
                    _fmt(m.total_mse if m else None), _fmt(p and p["total_mse"])]
        if both:
            for attr in ("total_mae", "total_mse"):
                a, b = ours["diarc"], ours["ismc"]
                row.append(_fmt(getattr(a, attr) / getattr(b, attr)) if a and b else "—")
                pa, pb = paper["diarc"], paper["ismc"]
                row.append(_fmt(pa[attr] / pb[attr]) if pa and pb else "—")
        rows.append(row)
    return _table(header, rows)


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.4f}"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce", help="run the paper's four cases and print them beside Tables 1–4",
        description=__doc__.split("\n\n")[0])
    p.add_argument("--controllers", default="ismc,diarc",
                   help="comma-separated controllers (default: ismc,diarc)")
    p.add_argument("--cases", default="all",
                   help="'all' or a comma-separated subset of " + ", ".join(CASE_NAMES))
    p.add_argument("--out", default=None, help="write figures, time series and configs here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_reproduce)


def _parse(args) -> tuple:
    from .cli import InputError, _controllers

    ctrls = _controllers(args.controllers)
    if args.cases == "all":
        cases = CASES
    else:
        names = [c.strip() for c in args.cases.split(",") if c.strip()]
        bad = [n for n in names if n not in CASE_NAMES]
        if bad or not names:
            raise InputError(f"--cases: unknown case(s) {bad or [args.cases]}; allowed: all or "
                             f"a comma-separated subset of {', '.join(CASE_NAMES)}")
        cases = tuple(CASE_NAMES[n] for n in names)
    return ctrls, cases


def cmd_reproduce(args: argparse.Namespace) -> int:
    from . import io as run_io
    from .cli import _check_out_dir, _use_agg, format_report

    ctrls, cases = _parse(args)
    out_dir = _check_out_dir(args.out) if args.out is not None else None
    runs = run_cases(ctrls, cases)
    docs = []
    for sc, results in runs:
        traj, dist = sc.trajectory.name, sc.disturbance.name
        spec = dict(run_io.SPEC_DEFAULTS, trajectory=traj, disturbance=dist,
                    controller=list(ctrls))
        summ = run_io.summary(results, sc, spec)
        docs.append(summ)
        if out_dir is not None:
            _use_agg()
            run_io.save_run(Path(out_dir) / sc.name, results, sc, {"spec": spec})
        if not args.json:
            print(format_report(summ, sc))
            print()
    table = summary_table(runs)
    if out_dir is not None:
        run_io.atomic_write_text(Path(out_dir) / "summary.txt", table + "\n")
        run_io.atomic_write_text(Path(out_dir) / "summary.json",
                                 run_io.to_json({"cases": docs}, indent=1) + "\n")
        print(f"auvctl: wrote {len(runs)} case folders and summary files to {out_dir}",
              file=sys.stderr)
    if args.json:
        sys.stdout.write(run_io.to_json({"cases": docs}) + "\n")
    else:
        print("Summary (totals over t ≥ 100 s; ours beside the paper's):")
        print(table)
    return 0
