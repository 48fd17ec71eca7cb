"""``auvctl reproduce``: the paper's four cases (Tables 1–4) beside the paper's numbers."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import results as files
from ..errors import FieldError
from ..paper import CASES, case_label
from ..report import format_report, paper_summary
from ..reproduce import LEARNING, PAPER_ITERATIONS, run_cases
from ..spec import RunSpec
from .common import Progress, add_output_arguments, check_out_dir, use_agg

NAME = "reproduce"


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="run the paper's four cases and print them beside Tables 1-4",
        description="Run the paper's four cases (" + ", ".join(case_label(c) for c in CASES)
                    + ") under the frozen protocol and print each beside the paper's table.")
    p.add_argument("--controller", "--controllers", dest="controller",
                   default="ismc,diarc,larc", metavar="NAME[,NAME]",
                   help="comma-separated controllers (default ismc,diarc,larc: every column "
                        "of the paper's tables)")
    p.add_argument("--cases", default="all",
                   help="'all' or a comma-separated subset of " + ", ".join(CASES))
    add_output_arguments(p, "write one folder per case (figures, time series, configs) "
                            "and the summary here")
    p.set_defaults(func=run)


def _cases(text: str) -> tuple:
    if text == "all":
        return tuple(CASES)
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [n for n in names if n not in CASES]
    if bad or not names:
        raise FieldError("cases", text, "allowed: all or a comma-separated subset of "
                         + ", ".join(CASES))
    return names


def run(args: argparse.Namespace) -> int:
    spec = RunSpec(controller=RunSpec.parse("controller", args.controller),
                   iterations=PAPER_ITERATIONS)
    cases = _cases(args.cases)
    out_dir = check_out_dir(args.out) if args.out is not None else None
    built = spec.build()
    laws = [LEARNING if built.learns(k) else law for k, law in enumerate(built.laws)]
    n_runs = len(cases) * sum(PAPER_ITERATIONS + 1 if law == LEARNING else 1 for law in laws)
    bar = Progress(NAME, n_runs, unit="run", quiet=args.quiet)
    state = {"label": None, "k": -1, "base": 0}

    def progress(label, done, total):       # fractional runs: the bar moves within a run
        if label != state["label"]:
            state["label"], state["base"] = label, state["k"] + 1
            bar.set_label(label)
        learning = label.startswith(LEARNING)
        state["k"] = state["base"] + (done - 1 if learning else 0)
        bar(state["base"] + (done if learning else done / total))

    try:
        cases_run = run_cases(laws, cases, progress=progress, ilc=spec.learning(),
                              base=spec.base)
    finally:
        wall = bar.close()
    runs, case_docs = [], []
    for sc, results in cases_run:
        case_spec = spec.replace(trajectory=sc.trajectory.name,
                                 disturbance=sc.disturbance.name)
        summ = files.summary(results, case_spec)
        runs += summ["runs"]
        case_docs.append(summ["case"])
        if out_dir is not None:
            use_agg()
            files.save_run(Path(out_dir) / sc.name, results,
                           files.make_config(case_spec, results, command=NAME))
        if not args.json:
            print(format_report(summ, sc))
            print()
    table = paper_summary(cases_run)
    if out_dir is not None:
        files.atomic_write_text(Path(out_dir) / "summary.txt", table + "\n")
        files.atomic_write_text(Path(out_dir) / "summary.json",
                                files.to_json({"runs": runs, "cases": case_docs}, indent=1)
                                + "\n")
        print(f"auvctl {NAME}: wrote {len(cases_run)} case folders and summary files to "
              f"{out_dir}", file=sys.stderr)
    if args.json:
        sys.stdout.write(files.to_json({"runs": runs, "cases": case_docs}) + "\n")
    else:
        print("Summary (totals over t ≥ 100 s; ours beside the paper's):")
        print(table)
    if not args.quiet:
        print(f"auvctl {NAME}: {n_runs} runs in {wall:.1f} s", file=sys.stderr)
    return 0
