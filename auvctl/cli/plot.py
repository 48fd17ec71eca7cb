"""``auvctl plot DIR``: redraw every figure of a saved folder (``auvctl simulate --out``,
``auvctl montecarlo --out``, ``auvctl reproduce --out`` or one of its case folders) from
what the folder holds, without simulating and without loading any model or user file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import files
from ..errors import FieldError
from ..paper import CASES
from .common import locks_out, use_agg
from .montecarlo import JOURNAL_FILE, STUDY_FILE

NAME = "plot"


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="redraw the figures of a saved simulate, montecarlo or reproduce folder",
        description="Redraw every figure of a folder written by 'auvctl simulate --out DIR', "
                    "'auvctl montecarlo --out DIR' or 'auvctl reproduce --out DIR' from what "
                    f"it holds, without simulating: the {files.TIMESERIES_FILE} of a run "
                    "folder or of each case folder (the figures that command wrote), "
                    f"{files.MONTECARLO_SAMPLES} of a Monte Carlo folder (the box plot), "
                    f"and {files.CERTIFICATE_FILE} (the ILC certificate figures). DIR may "
                    "also be one case folder of a reproduce folder. No model file or other "
                    "user file is loaded. A folder of NPZ time series (auvctl 0.3) is refused "
                    "with the command that re-runs it. An empty, truncated, damaged or "
                    "foreign file is refused in one line naming it (exit 2). A run, case or "
                    "Monte Carlo folder whose run did not finish writing (no config.json or "
                    "montecarlo.json, the manifest written last, or no data) is incomplete: "
                    "one warning line each on stderr, not redrawn; a reproduce folder without "
                    "its summary.json gets a warning line too. The complete folders are "
                    "redrawn (exit 0); exit 1 when nothing could be redrawn. A folder another "
                    "auvctl run is writing is refused (exit 2); a failed write is one line "
                    "naming the file, exit 1.")
    p.add_argument("dir", metavar="DIR", help="the folder to redraw")
    p.add_argument("--dpi", type=int, default=None,
                   help="resolution of the PNGs (default as written: 110, the Monte Carlo box "
                        "plot 120)")
    p.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(func=run)


def _kind(folder: Path, root: bool = False) -> str | None:
    """What ``folder`` holds: "case" (a run or case folder, complete or not), "montecarlo",
    "old" (NPZ time series of auvctl 0.3), or None."""
    if (folder / files.TIMESERIES_FILE).is_file():
        return "case"
    if (folder / files.MONTECARLO_FILE).is_file():
        return "montecarlo"
    if files.old_npz_message(folder):
        return "old"
    if any((folder / n).is_file() for n in (files.RUN_MANIFEST, "metrics.json")) \
            or (not root and folder.name in CASES):
        return "case"
    if any((folder / n).is_file() for n in (files.MONTECARLO_SAMPLES, STUDY_FILE,
                                            JOURNAL_FILE)):
        return "montecarlo"
    return None


def incomplete(folder: Path, kind: str) -> str | None:
    """Why a folder is incomplete (its run did not finish writing), or None."""
    need = ((files.TIMESERIES_FILE, files.RUN_MANIFEST) if kind == "case" else
            (files.MONTECARLO_SAMPLES, files.MONTECARLO_FILE))
    missing = [n for n in need if not (folder / n).is_file()]
    if not missing:
        return None
    again = ("auvctl montecarlo --resume DIR continues it" if kind == "montecarlo"
             and (folder / STUDY_FILE).is_file() else "re-run it")
    return (f"incomplete: no {' and no '.join(missing)} (its run did not finish writing; "
            f"{again}); not redrawn")


def _root_notes(root: Path, folders) -> list:
    """Warnings on a reproduce folder: no manifest (summary.json), or a case folder it
    lists missing."""
    cases = [p for p, k in folders if k == "case" and p != root and p.name in CASES]
    man = root / files.REPRODUCE_MANIFEST
    if not cases and not (root / "tables.md").is_file():
        return []
    if not man.is_file():
        return [f"{root}: incomplete: no {files.REPRODUCE_MANIFEST} (the reproduce run "
                "did not finish writing; its tables may be missing or an earlier run's)"]
    listed = [n for n in files.listed_outputs(man) if n in CASES]
    return [f"{root / n}: incomplete: listed in {files.REPRODUCE_MANIFEST} but missing"
            for n in listed if not (root / n).is_dir()]


@locks_out(NAME, field="DIR", attr="dir", create=False)
def run(args: argparse.Namespace) -> int:
    root = Path(args.dir).expanduser()
    if not root.is_dir():
        raise FieldError("DIR", args.dir, "is not a folder")
    if args.dpi is not None and (not isinstance(args.dpi, int) or not 20 <= args.dpi <= 600):
        raise FieldError("dpi", args.dpi, "allowed: 20 to 600")
    folders = [(root, _kind(root, root=True))] + [(p, _kind(p)) for p in sorted(root.iterdir())
                                                  if p.is_dir()]
    folders = [(p, k) for p, k in folders if k is not None]
    old = [p for p, k in folders if k == "old"]
    todo = [(p, k) for p, k in folders if k != "old"]
    cert = root / files.CERTIFICATE_FILE
    if old and not todo:
        raise FieldError("DIR", str(old[0]), files.old_npz_message(old[0]))
    if not todo and not cert.is_file():
        raise FieldError("DIR", args.dir, f"holds no {files.TIMESERIES_FILE}, "
                         f"{files.MONTECARLO_FILE} or {files.CERTIFICATE_FILE} (nor one in a "
                         "sub-folder): not a folder written by auvctl simulate, montecarlo or "
                         "reproduce --out")
    for p in old:
        print(f"auvctl {NAME}: note: {p}: {files.old_npz_message(p)}", file=sys.stderr)
    notes = _root_notes(root, todo)
    notes += [f"{p}: {why}" for p, k in todo if (why := incomplete(p, k))]
    todo = [(p, k) for p, k in todo if not incomplete(p, k)]
    for text in notes:
        print(f"auvctl {NAME}: warning: {text}", file=sys.stderr)
    if notes and not todo and not cert.is_file():
        print(f"auvctl {NAME}: error: {root}: nothing to redraw (every folder is "
              "incomplete)", file=sys.stderr)
        return 1
    use_agg()
    written = []
    for folder, kind in todo:
        if kind == "montecarlo":
            written += files.replot_montecarlo(folder, dpi=args.dpi or 120)
        else:
            written += files.replot_case(folder, dpi=args.dpi or 110)
    if cert.is_file():
        c = files.read_certificate(cert)
        written += files.write_payloads(root, files.figure_payloads(
            files.certificate_figures(c), dpi=args.dpi or 110))
    if not args.quiet:
        print(f"auvctl {NAME}: redrew {len(written)} figures in {root} "
              f"({len(todo)} folders)", file=sys.stderr)
    return 0
