"""``auvctl montecarlo``: compare controllers over random beliefs, phases and starts.

Defaults differ from ``simulate`` where a study needs it: ISMC, DIARC and LARC (LARC-1 and
LARC-2: two learning trials on DIARC per sample), and the start-up blend on
(:mod:`auvctl.startup`; ``--no-startup-blend`` turns it off).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import _deprecations, budget, files
from ..errors import FieldError
from ..montecarlo import (
    DIVERGED_AFTER,
    DIVERGED_M,
    SOURCES,
    StudyStopped,
    check_vary,
    run_montecarlo,
)
from ..report import montecarlo_lines, table
from ..spec import FIELD_DOC, LEARNING, RunSpec
from ..workers import connect, disconnect, silence_dask
from .common import (
    FLAGS,
    Progress,
    add_output_arguments,
    add_run_arguments,
    check_config_trust,
    check_out_dir,
    default_workers,
    given_fields,
    int_field,
    locks_out,
    one_line,
    print_warnings,
    report_verdicts,
    spec_from_args,
    use_agg,
)

NAME = "montecarlo"
# Every run-spec field reaches a study's base case except those a study draws or fixes per
# sample (belief seed, start, a resumed feedforward, the stored-series rate): a field added
# to RunSpec reaches Monte Carlo with no edit here. --strict is the study's: the pre-run
# checks exit 2, and a diverged or failed sample exits 1 after the summary.
PER_SAMPLE = ("deviation", "seed", "initial", "ilc_init", "log_dt")
BASE_FIELDS = tuple(f for f in RunSpec.fields() if f not in PER_SAMPLE)
# The study's own defaults on top of RunSpec's (shown in --help).
DEFAULTS = RunSpec(controller=("ismc", "diarc", *LEARNING), iterations=2, startup_blend=True)
WIDTH = 100        # the printed summary fits this many columns
STUDY_FILE = "montecarlo_study.json"       # the study as started: spec, runs, seed
JOURNAL_FILE = "montecarlo_journal.jsonl"  # every finished sample (auvctl.journal)
DEFAULT_RUNS, DEFAULT_SEED = "100", "0"


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="compare controllers over random beliefs, phases and starts",
        description="Monte Carlo study on a paper case or your own trajectory/disturbance: "
                    "each sample draws a random belief (±10 % inertia, ±30 % other), random "
                    "disturbance phases and a ±1 m initial offset (--vary picks which); "
                    "every controller runs on "
                    "the same samples (LARC learns over trials of the same sample). Runs "
                    "with |eta_1e| > 5 m after 100 s are counted as diverged, apart from "
                    "errors. Exit 0 ok; 1 an output could not be written, or with --strict a "
                    "sample diverged or stopped (after the summary); 2 bad input, or with "
                    "--strict a pre-run warning (gains or disturbance that do not fit the "
                    "vehicle; nothing is simulated).")
    add_run_arguments(p, BASE_FIELDS)
    _show_study_defaults(p)
    p.add_argument("--path", dest="old_path", default=None, help=argparse.SUPPRESS)
    p.add_argument("--runs", default=None,
                   help="number of samples (default 100; a study whose result cannot fit "
                        "this machine's memory is refused before it starts; with --resume, "
                        "the study's own unless given: sample i is the same in a study of "
                        "any size)")
    p.add_argument("--seed", default=None, help="study seed (default 0)")
    p.add_argument("--vary", default=None, metavar="SOURCES",
                   help="the sources of spread each sample draws: any of beliefs, offsets, "
                        "phases, comma-separated (default all three); the others stay the "
                        "case's own (the paper's belief, start and zero phases). Sample i "
                        "draws the same values whatever is varied, so studies of one seed "
                        "trace the spread to its source")
    p.add_argument("--resume", default=None, metavar="DIR",
                   help=f"continue the study a montecarlo --out DIR started (it keeps every "
                        f"finished sample in DIR/{JOURNAL_FILE} as it goes): runs only the "
                        "samples its journal lacks and writes the outputs into DIR, the same "
                        "numbers as an uninterrupted run. Only --runs, --workers, "
                        "--scheduler, --json, --quiet and --trust-config may be added")
    p.add_argument("--trust-config", action="store_true",
                   help=f"with --resume, run the Python files DIR/{STUDY_FILE} names even "
                        "when their SHA-256 differs from the recorded one (default: refuse; "
                        "see docs/security.md)")
    p.add_argument("--workers", default=None,
                   help="local worker processes (default: all available cores)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the samples on a Dask cluster instead of local processes (needs "
                        "pip install 'auvctl[dask]' here and on every worker machine). Start "
                        "the scheduler with 'dask scheduler' (it listens on port 8786) and one "
                        "or more workers with 'dask worker tcp://HOST:8786', then pass "
                        "--scheduler tcp://HOST:8786 (--workers is then ignored). A worker "
                        "that dies has its samples resubmitted (at most 3 tries a sample); "
                        "with no worker for 60 s, or the scheduler lost, the study stops "
                        "(exit 1) and --resume continues it")
    add_output_arguments(p, "folder for montecarlo.json, montecarlo_samples.csv and "
                            "montecarlo_box.png (auvctl plot DIR redraws the box plot from "
                            "the samples)")
    p.set_defaults(func=run)


def _show_study_defaults(p: argparse.ArgumentParser) -> None:
    """The help of the flags whose study default differs from RunSpec's says so."""
    shown = {"controller": ",".join(DEFAULTS.controller), "iterations": str(DEFAULTS.iterations)}
    for action in p._actions:
        if action.dest in shown:
            action.help = f"{FIELD_DOC[action.dest]} (default {shown[action.dest]})".replace(
                "%", "%%")
        elif action.dest == "startup_blend":
            action.help = f"{FIELD_DOC['startup_blend']} (default on in Monte Carlo)".replace(
                "%", "%%")


def _resumed(args: argparse.Namespace) -> tuple:
    """(spec, runs, seed, folder) of the study ``--resume DIR`` continues."""
    given = [FLAGS[f] for f in given_fields(args) if f in BASE_FIELDS] + [
        flag for flag, v in (("--seed", args.seed), ("--out", args.out)) if v is not None]
    if given:
        raise FieldError("resume", args.resume, f"cannot be combined with {', '.join(given)} "
                         "(the study fixes them; only --runs, --workers, --scheduler, --json, "
                         "--quiet and --trust-config may be added)")
    folder = check_out_dir(args.resume)
    path = folder / STUDY_FILE
    if not path.is_file():
        raise FieldError("resume", args.resume, f"holds no {STUDY_FILE} (a study started by "
                         "auvctl montecarlo --out DIR writes it first)")
    check_config_trust(NAME, "resume", path, args.trust_config)
    try:
        cfg = files.load_config(path)
    except FieldError as exc:
        raise FieldError("resume", str(path), exc.why) from None
    study = cfg.get("montecarlo") or {}
    try:
        runs = int_field("runs", args.runs, 1) if args.runs is not None else int(study["runs"])
        seed = int(study["seed"])
        vary = check_vary(study.get("vary", SOURCES))     # 0.4.1 studies varied all three
    except (KeyError, TypeError, ValueError):
        raise FieldError("resume", str(path), "has no valid 'montecarlo' record (runs, "
                         "seed, vary)") from None
    return cfg["spec"], runs, seed, vary, folder


def _connect(address: str):
    """A client on the scheduler. Dask's own log lines are off for the rest of the command
    (its client logs a lost scheduler as a traceback, until closed): the command says what
    happens to its cluster in one line."""
    silence_dask()
    try:
        return connect(address)
    except ImportError as exc:
        raise FieldError("scheduler", address, str(exc).splitlines()[0]) from None


def _start_study(out_dir: Path, spec: RunSpec, built, runs: int, seed: int,
                 vary: tuple) -> None:
    """The study file, written before the first sample (``--resume`` reads it)."""
    journal = out_dir / JOURNAL_FILE
    if journal.exists():
        print(f"auvctl {NAME}: note: {journal}: replacing the journal of an earlier study "
              "(--resume DIR continues a study instead)", file=sys.stderr)
    cfg = files.make_config(spec, files=built.files, command=NAME,
                            extra={"montecarlo": {"runs": runs, "seed": seed,
                                                  "vary": list(vary)}})
    out_dir.mkdir(parents=True, exist_ok=True)
    # an earlier study's outputs go first (its manifest first): the folder reads as
    # incomplete until this study's montecarlo.json is written last
    files.start_folder(out_dir, files.MONTECARLO_FILE, files.MONTECARLO_OUTPUTS)
    files.atomic_write_text(out_dir / STUDY_FILE, files.to_json(cfg))


@locks_out(NAME)
@locks_out(NAME, field="resume", attr="resume", create=False)
def run(args: argparse.Namespace) -> int:
    if args.old_path is not None:
        raise FieldError("--path", args.old_path,
                         _deprecations.removed_message("auvctl montecarlo --path"))
    if args.trust_config and args.resume is None:
        raise FieldError("trust_config", True, "only applies with --resume DIR")
    if args.resume is not None:
        if args.vary is not None:
            raise FieldError("vary", args.vary, "cannot be combined with --resume (the study "
                             "fixes its sources of spread)")
        spec, runs, seed, vary, out_dir = _resumed(args)
    else:
        vary = check_vary(args.vary if args.vary is not None else SOURCES)
        spec = spec_from_args(args, DEFAULTS)
        runs = int_field("runs", args.runs if args.runs is not None else DEFAULT_RUNS, 1)
        seed = int_field("seed", args.seed if args.seed is not None else DEFAULT_SEED, 0)
        out_dir = check_out_dir(args.out) if args.out is not None else None
    workers = (int_field("workers", args.workers, 1) if args.workers is not None
               else default_workers())
    if args.scheduler is not None and "://" not in args.scheduler:
        raise FieldError("scheduler", args.scheduler, "must look like tcp://HOST:PORT")
    built = spec.build()
    print_warnings(NAME, built)
    controllers = [built.spec.controller[k] if built.learns(k) else law
                   for k, law in enumerate(built.laws)]
    larc_base = next((law for k, law in enumerate(built.laws) if built.learns(k)), spec.base)
    # refused up front when the study's result cannot fit this machine's memory
    n_learn = sum(1 for k in range(len(built.laws)) if built.learns(k))
    cols = len(built.laws) - n_learn + n_learn * spec.iterations
    per = len(built.laws) - n_learn + n_learn * (spec.iterations + 1)
    est = budget.estimate_study(built.scenario.n_steps, runs, per, cols,
                                1 if args.scheduler else workers, spec.sim_path)
    budget.check_fits(est, "runs", runs)
    if est.long and not args.quiet:
        print(f"auvctl {NAME}: plan: {est.plan()}", file=sys.stderr)
    # a scheduler is reached before any file is written (a bad address is bad input)
    client = None if args.scheduler is None else _connect(args.scheduler)
    if out_dir is not None and args.resume is None:
        _start_study(out_dir, spec, built, runs, seed, vary)
    bar = Progress(NAME, runs, unit="sample", quiet=args.quiet)
    try:
        res = run_montecarlo(built.scenario, controllers, runs=runs, seed=seed, workers=workers,
                             scheduler=client, progress=bar, path=spec.sim_path,
                             startup_blend=spec.startup_blend, startup_time=spec.startup_time,
                             iterations=spec.iterations, law=spec.learning_law(),
                             larc_base=larc_base,
                             journal=None if out_dir is None else out_dir / JOURNAL_FILE,
                             resume=args.resume is not None, vary=vary,
                             log=lambda text: print(f"auvctl {NAME}: note: {text}",
                                                    file=sys.stderr))
    except KeyboardInterrupt:
        if out_dir is not None:
            print(f"auvctl {NAME}: note: the finished samples are kept in "
                  f"{out_dir / JOURNAL_FILE}; continue with: auvctl montecarlo --resume "
                  f"{out_dir}", file=sys.stderr)
        raise
    except StudyStopped as exc:
        again = (f"; continue it with: auvctl montecarlo --resume {out_dir}" if out_dir
                 else "; with --out DIR the finished samples are kept for --resume")
        print(f"auvctl {NAME}: error: study stopped: {one_line(exc)}{again}", file=sys.stderr)
        return 1
    finally:
        wall = bar.close()
        if client is not None:
            disconnect(client)
    if res.info.get("resumed") and not args.quiet:
        print(f"auvctl {NAME}: resumed: {res.info['resumed']} of {runs} samples from "
              f"{out_dir / JOURNAL_FILE}", file=sys.stderr)
    if not args.quiet:
        varied = "" if vary == SOURCES else f" (varying {', '.join(vary)} only)"
        print(f"auvctl {NAME}: {runs} samples in {wall:.1f} s{varied}", file=sys.stderr)
    # the spec as resolved: the gains, disturbance and model file the study used
    extra = {"spec": built.spec.to_dict(), "files": built.files}
    written = None
    if out_dir is not None:
        use_agg()
        extra["study"] = {"file": STUDY_FILE, "journal": JOURNAL_FILE}
        written = files.write_montecarlo(res, out_dir, extra)     # WriteError: exit 1
    if args.json:
        doc = {"runs": res.run_records(), **res.to_dict(), **extra}
        if written:
            doc["written"] = written
        sys.stdout.write(files.to_json(doc) + "\n")
    else:
        print(format_table(res))
        if written:
            print("wrote " + ", ".join(written.values()))
    sys.stdout.flush()
    bad = [f"{label}: {len(per[c])} sample(s) {kind}"
           for kind, per in (("diverged", res.diverged), ("stopped (errors)", res.failures))
           for c, label in zip(res.controllers, (col.label for col in res.columns), strict=True)
           if per.get(c)]
    return report_verdicts(NAME, bad, True) if spec.strict else 0


# --------------------------------------------------------------------------- the printed table

def _g(v: float) -> str:
    return "inf" if v == float("inf") else f"{v:.4g}"


def _wrap(head: str, items: list, width: int = WIDTH) -> list:
    """``head`` then ``items`` joined by ", ", wrapped at ``width`` with an indent."""
    lines, line = [], head
    for k, item in enumerate(items):
        piece = item + ("," if k < len(items) - 1 else "")
        if len(line) + 1 + len(piece) > width and line.strip():
            lines.append(line)
            line = "    " + piece
        else:
            line = f"{line} {piece}" if line else piece
    lines.append(line)
    return lines


def format_table(res) -> str:
    """The printed summary of a Monte Carlo study (fits :data:`WIDTH` columns).

    Total MAE and MSE (median, 95th percentile, worst) per column; ``errors``: runs stopped
    by an exception (scored +inf); ``diverged``: finished runs with |η_1e| > 5 m after
    100 s. Then the LARC-1 < DIARC < ISMC fraction, the pairwise wins, and the samples that
    erred or diverged.
    """
    blend = res.info.get("startup_blend")
    head = [f"Monte Carlo: {res.scenario.label}, {res.runs} samples, seed {res.seed}, "
            f"{res.info.get('wall_s', 0):.1f} s",
            "start-up blend: " + (f"on (initial cross-track and vertical error removed over "
                                  f"{blend:g} s, every controller)" if blend else "off")]
    label = {c: col.label for c, col in zip(res.controllers, res.columns, strict=True)}
    rows = []
    for c in res.controllers:
        s = res.summary[c]
        a, b = s["total_mae"], s["total_mse"]
        rows.append([label[c], _g(a["median"]), _g(a["p95"]), _g(a["worst"]),
                     _g(b["median"]), _g(b["p95"]), _g(b["worst"]), str(s["failed"]),
                     str(s["diverged"])])
    body = table(["controller", "median MAE", "p95 MAE", "worst MAE", "median MSE", "p95 MSE",
                  "worst MSE", "errors", "diverged"], rows)
    lines = head + [body,
                    f"diverged: |eta_1e| > {DIVERGED_M:g} m after {DIVERGED_AFTER:g} s; "
                    "errors: the run stopped (non-finite), scored as +inf"]
    lines += montecarlo_lines(res)     # the learning columns named; position/angle MAE
    for name, frac in res.ordering.items():
        lines.append(f"{name} (total MAE) in {100 * frac:.1f} % of samples")
    labels = [label[c] for c in res.controllers]
    if len(labels) > 1:
        lines.append("row beats column (lower total MAE), % of samples:")
        wins = [[label[a]] + ["—" if a == b else f"{100 * res.wins[a][b]:.0f}"
                                     for b in res.controllers] for a in res.controllers]
        lines.append(table([""] + labels, wins))
    for kind, per in (("errors", res.failures), ("diverged", res.diverged)):
        for c in res.controllers:
            if per.get(c):
                items = [str(entry[0]) for entry in per[c]]
                lines += _wrap(f"{kind} {label[c]} ({len(items)}): samples", items)
    return "\n".join(lines)
