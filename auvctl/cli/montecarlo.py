"""``auvctl montecarlo``: compare controllers over random beliefs, phases and starts."""

from __future__ import annotations

import argparse
import os
import sys

from .. import results as files
from ..errors import FieldError
from ..montecarlo import run_montecarlo
from ..report import montecarlo_table
from ..spec import RunSpec
from .common import (
    Progress,
    add_output_arguments,
    add_run_arguments,
    check_out_dir,
    spec_from_args,
    use_agg,
    warn_deprecated,
)

NAME = "montecarlo"
# The run-spec fields a study's base case takes (belief, start and phases are drawn).
BASE_FIELDS = ("trajectory", "disturbance", "controller", "duration", "dt", "vehicle", "gains",
               "sim_path")


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="compare controllers over random beliefs, phases and starts",
        description="Monte Carlo study on a paper case or your own trajectory/disturbance: "
                    "each sample draws a random belief (±10 %% inertia, ±30 %% other), random "
                    "disturbance phases and a ±1 m initial offset; every controller runs on "
                    "the same samples.")
    add_run_arguments(p, BASE_FIELDS)
    p.add_argument("--path", dest="old_path", default=None, help=argparse.SUPPRESS)
    p.add_argument("--runs", default="100", help="number of samples (default 100)")
    p.add_argument("--seed", default="0", help="study seed (default 0)")
    p.add_argument("--workers", default=None,
                   help="local worker processes (default: all available cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler tcp://HOST:PORT")
    add_output_arguments(p, "folder for montecarlo.json, montecarlo_samples.csv and "
                            "montecarlo_box.png")
    p.set_defaults(func=run)


def _int(name: str, text: str, minimum: int) -> int:
    try:
        v = int(text, 10)
    except (TypeError, ValueError):
        raise FieldError(name, text, f"must be an integer >= {minimum}") from None
    if v < minimum:
        raise FieldError(name, text, f"must be an integer >= {minimum}")
    return v


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run(args: argparse.Namespace) -> int:
    if args.old_path is not None:
        warn_deprecated(NAME, "--path", "--sim-path")
        if not hasattr(args, "sim_path"):
            args.sim_path = args.old_path
    spec = spec_from_args(args, RunSpec(controller=("ismc", "diarc")))
    runs, seed = _int("runs", args.runs, 1), _int("seed", args.seed, 0)
    workers = _int("workers", args.workers, 1) if args.workers is not None else _default_workers()
    if args.scheduler is not None and "://" not in args.scheduler:
        raise FieldError("scheduler", args.scheduler, "must look like tcp://HOST:PORT")
    out_dir = check_out_dir(args.out) if args.out is not None else None
    built = spec.build()
    bar = Progress(NAME, runs, unit="sample", quiet=args.quiet)
    try:
        res = run_montecarlo(built.scenario, built.laws, runs=runs, seed=seed, workers=workers,
                             scheduler=args.scheduler, progress=bar, path=spec.sim_path)
    except ImportError as exc:
        raise FieldError("scheduler", args.scheduler, str(exc).splitlines()[0]) from None
    finally:
        wall = bar.close()
    if not args.quiet:
        print(f"auvctl {NAME}: {runs} samples in {wall:.1f} s", file=sys.stderr)
    extra = {"spec": spec.to_dict(), "files": built.files}
    written = None
    if out_dir is not None:
        use_agg()
        try:
            written = files.write_montecarlo(res, out_dir, extra)
        except OSError as exc:
            print(f"auvctl {NAME}: error: --out: {out_dir}: cannot write: {exc}", file=sys.stderr)
            return 1
    if args.json:
        doc = {"runs": res.run_records(), **res.to_dict(), **extra}
        if written:
            doc["written"] = written
        sys.stdout.write(files.to_json(doc) + "\n")
    else:
        print(montecarlo_table(res))
        if written:
            print("wrote " + ", ".join(written.values()))
    return 0
