"""``auvctl reproduce``: the paper's four cases (Tables 1–4) beside the paper's numbers, its
figures, the learning curves and the ILC certificate.

Output folder (``--out DIR``)::

    tables.md, tables.json        Tables 1–4, ours beside the paper's, with the ratios; the
                                  protocol rows and the DIARC ablation (auvctl.protocols)
    summary.txt                   the printed summary
    summary.json                  every run as simulate --json gives it, and "outputs" (the
                                  case folders and files of this run); the manifest, written
                                  last: a folder without it is incomplete
    ilc_certificate.nc/.json/.png the serial-ILC convergence certificate (cached on disk)
    <case>/                       timeseries.nc (controller × iteration × time, every
                                  LOG_EVERY-th sample unless --full), figNN_*.png (the
                                  paper's Figures 3–18), learning_curve.png, metrics.json,
                                  config.json (the case's manifest, last)

While it runs the folder holds .auvctl.lock (the pid): a second run into it is refused (exit
2). Re-running into a folder replaces the earlier run: its files (and the case folders of
cases not run now) are removed before the first new file is written; other files are kept.
A failed write is one line naming the file, exit 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import files, protocols
from ..errors import FieldError
from ..paper import CASES, case_label
from ..report import format_report, summary_table, table_doc, tables_markdown
from ..reproduce import LEARNING, LOG_EVERY, PAPER_ITERATIONS, iter_cases, release_memory
from ..spec import FIELD_DOC, RunSpec
from .common import (
    Progress,
    add_output_arguments,
    check_out_dir,
    default_workers,
    locks_out,
    print_warnings,
    report_verdicts,
    use_agg,
    verdicts,
)

NAME = "reproduce"


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="run the paper's four cases and print them beside Tables 1-4",
        description="Run the paper's four cases (" + ", ".join(case_label(c) for c in CASES)
                    + ") under the frozen protocol and print each beside the paper's table; "
                    "with --out, write the tables, the paper's figures, the learning curves, "
                    "the ILC certificate and the time series (netCDF). Exit 0 ok; 1 a "
                    "simulation failed or an output could not be written, or with --strict "
                    "a bound violated after t = 100 s or a divergence (after every case is "
                    "reported and written); 2 bad input.")
    p.add_argument("--controller", "--controllers", dest="controller",
                   default="ismc,diarc,larc", metavar="NAME[,NAME]",
                   help="comma-separated controllers (default ismc,diarc,larc: every column "
                        "of the paper's tables)")
    p.add_argument("--cases", default="all",
                   help="'all' or a comma-separated subset of " + ", ".join(CASES))
    p.add_argument("--full", action="store_true",
                   help=f"store every sample of the time series (default every "
                        f"{LOG_EVERY}th, {LOG_EVERY * 0.01:g} s; the metrics always use every "
                        "sample)")
    p.add_argument("--no-certificate", dest="certificate", action="store_false",
                   help="skip the ILC certificate (its first computation takes ~20 s; it is "
                        "cached on disk after that)")
    p.add_argument("--no-protocols", dest="protocols", action="store_false",
                   help="skip the protocol rows (paper, matched_gain, matched_flow, matched: "
                        "DIARC against ISMC under each) and the DIARC ablation, "
                        f"{protocols.n_runs(CASES)} more runs on the four cases (run only when "
                        "both ismc and diarc are among the controllers)")
    p.add_argument("--strict", action="store_true",
                   help=FIELD_DOC["strict"] + " (the paper's cases have no pre-run warning)")
    add_output_arguments(p, "write the tables, figures and one folder per case here (an "
                            "earlier run's files there are replaced, summary.json written "
                            "last; a folder another run is writing is refused)")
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


@locks_out(NAME)
def run(args: argparse.Namespace) -> int:
    spec = RunSpec(controller=RunSpec.parse("controller", args.controller),
                   iterations=PAPER_ITERATIONS, strict=args.strict)
    cases = _cases(args.cases)
    out_dir = check_out_dir(args.out) if args.out is not None else None
    built = spec.build()
    print_warnings(NAME, built)
    found = []                       # the after-run verdicts (warnings; --strict: exit 1)
    laws = [LEARNING if built.learns(k) else law for k, law in enumerate(built.laws)]
    every = 1 if args.full else LOG_EVERY
    n_runs = len(cases) * sum(PAPER_ITERATIONS + 1 if law == LEARNING else 1 for law in laws)
    run_protocols = args.protocols and {"ismc", "diarc"} <= set(spec.controller)
    if run_protocols:
        n_runs += protocols.n_runs(cases)
    bar = Progress(NAME, n_runs, unit="run", quiet=args.quiet)
    state = {"label": None, "k": -1, "base": 0}

    def progress(label, done, total):       # fractional runs: the bar moves within a run
        if label != state["label"]:
            state["label"], state["base"] = label, state["k"] + 1
            bar.set_label(label)
        learning = label.startswith(LEARNING)
        state["k"] = state["base"] + (done - 1 if learning else 0)
        bar(state["base"] + (done if learning else done / total))

    if out_dir is not None:
        use_agg()
    runs, case_docs, docs, written, root = [], [], {}, [], []   # root: its files written
    paper_totals, compared = {}, None
    started = False
    try:
        todo = iter_cases(laws, cases, progress=progress, ilc=spec.learning_law(),
                          base=spec.base, log_every=every)
        if out_dir is not None and not args.full:
            # Simulate every case first, then draw and write: the decimated runs of all
            # cases are small (~6 MB a case), and no full-rate learning trial is then held
            # beside the plotting and netCDF libraries (the memory budget). With --full,
            # each case is written and dropped before the next runs.
            todo = list(todo)
        for case in _drain(todo):
            sc, results = case.scenario, case.results
            case_spec = spec.replace(trajectory=sc.trajectory.name,
                                     disturbance=sc.disturbance.name)
            summ = files.summary(results, case_spec)
            found += [f"{sc.name}: {v}" for v in verdicts(results)]
            runs += summ["runs"]
            case_docs.append(summ["case"])
            key, doc = table_doc(sc.name, results)
            docs[key] = doc
            if run_protocols:
                paper_totals[sc.name] = {r.controller: float(r.metrics.total_mae)
                                         for r in results if r.controller in ("ismc", "diarc")}
            if out_dir is not None:
                if not started:       # the first write: the earlier run's files go first
                    files.start_reproduce_folder(out_dir, cases)
                    started = True
                bar.set_label(f"writing {sc.name}")
                cfg = files.make_config(case_spec, results, command=NAME,
                                        extra={"log_every": every,
                                               "log_dt": every * sc.dt})
                written += files.save_case(Path(out_dir) / sc.name, case, cfg)
                release_memory()
            if not args.json:
                bar.bar.clear()
                print(format_report(summ, sc))
                print()
            del case, results
        del todo
        if run_protocols:
            compared = protocols.run_protocols(paper_totals, progress=progress)
        cert_note = None
        if out_dir is not None and args.certificate and LEARNING in laws:
            bar.set_label("ILC certificate")
            bar.bar.refresh()
            cert, source = files.cached_certificate(workers=min(2, default_workers()))
            root.append(files.write_netcdf(Path(out_dir) / files.CERTIFICATE_FILE,
                                           files.certificate_layout(cert)))
            root += files.write_payloads(out_dir, [
                ("ilc_certificate.json", files.to_json(cert.to_dict(), indent=1) + "\n")]
                + files.figure_payloads(files.certificate_figures(cert, worst_case=False),
                                        dpi=110))
            how = "read from the cache" if source == "cache" else "computed"
            verdict = "holds" if cert.holds else "DOES NOT HOLD"
            cert_note = f"ILC certificate ({how}): sup = {cert.sup:.4f}, {verdict}"
    finally:
        wall = bar.close()
    table = summary_table(docs)
    if out_dir is not None:
        rate = ("every sample" if every == 1
                else f"every {every}th sample ({every * 0.01:g} s)")
        note = (f"Time series stored at {rate}; metrics from every sample (dt = 0.01 s)."
                + (f" {cert_note}." if cert_note else ""))
        md = tables_markdown(docs, wall_s=wall, note=note)
        if compared is not None:
            md += "\n" + protocols.markdown(compared)
        root += [files.atomic_write_text(Path(out_dir) / "tables.md", md),
                 files.atomic_write_text(Path(out_dir) / "tables.json", files.to_json(
                     docs_for_json(docs, compared), indent=1) + "\n"),
                 files.atomic_write_text(Path(out_dir) / "summary.txt", table + "\n")]
        # the manifest last: a folder without summary.json is incomplete (auvctl plot says so)
        files.finish_reproduce_folder(out_dir, [*cases, *root],
                                      {"runs": runs, "cases": case_docs})
        size = sum(p.stat().st_size for p in Path(out_dir).rglob("*") if p.is_file())
        print(f"auvctl {NAME}: wrote {len(docs)} case folders, tables.md, tables.json and "
              f"the figures to {out_dir} ({size / 1e6:.1f} MB)", file=sys.stderr)
    if args.json:
        sys.stdout.write(files.to_json({"runs": runs, "cases": case_docs,
                                        "tables": docs_for_json(docs, compared)}) + "\n")
    else:
        print("Summary (totals over t ≥ 100 s; ours beside the paper's):")
        print(table)
        if compared is not None:
            print()
            print(protocols.markdown(compared))
        if cert_note:
            print(cert_note)
    if not args.quiet:
        print(f"auvctl {NAME}: {n_runs} runs in {wall:.1f} s", file=sys.stderr)
    sys.stdout.flush()
    return report_verdicts(NAME, found, args.strict)


def _drain(todo):
    """Items of a list, each dropped from it once taken (its memory freed after use), or
    of an iterator."""
    if isinstance(todo, list):
        while todo:
            yield todo.pop(0)
    else:
        yield from todo


def docs_for_json(docs: dict, compared: dict | None = None) -> dict:
    """tables.json: {"tableN": {"ours": {column: metrics}, "paper": {…}, "ratios": {"ours",
    "paper"}}} — exactly those keys per table, in table order; with the protocol rows also
    "protocols" ({name: {"statement", "cases": {case: {"ismc", "diarc",
    "diarc_over_ismc"}}}}) and "ablation" ({case: {row: total}})."""
    out = {key: {"ours": d["ours"], "paper": d["paper"], "ratios": d["ratios"]}
           for key, d in sorted(docs.items())}
    if compared is not None:
        out |= {"protocols": compared["protocols"], "ablation": compared["ablation"]}
    return out
