"""``auvctl plot DIR``: redraw every figure of a saved folder (``auvctl simulate --out``,
``auvctl montecarlo --out``, ``auvctl reproduce --out`` or one of its case folders) from
what the folder holds, without simulating and without loading any model or user file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import files
from ..errors import FieldError
from .common import use_agg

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
                    "foreign file is refused in one line naming it (exit 2).")
    p.add_argument("dir", metavar="DIR", help="the folder to redraw")
    p.add_argument("--dpi", type=int, default=None,
                   help="resolution of the PNGs (default as written: 110, the Monte Carlo box "
                        "plot 120)")
    p.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(func=run)


def _kind(folder: Path) -> str | None:
    if (folder / files.TIMESERIES_FILE).is_file():
        return "case"
    if (folder / files.MONTECARLO_FILE).is_file():
        return "montecarlo"
    if files.old_npz_message(folder):
        return "old"
    return None


def run(args: argparse.Namespace) -> int:
    root = Path(args.dir).expanduser()
    if not root.is_dir():
        raise FieldError("DIR", args.dir, "is not a folder")
    if args.dpi is not None and not 20 <= args.dpi <= 600:
        raise FieldError("dpi", args.dpi, "allowed: 20 to 600")
    folders = [(root, _kind(root))] + [(p, _kind(p)) for p in sorted(root.iterdir())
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
