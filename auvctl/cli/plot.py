"""``auvctl plot DIR``: redraw every figure of a saved ``auvctl reproduce`` folder (or of one
case folder) from its time series, without simulating."""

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
        NAME, help="redraw the figures of a saved reproduce folder without simulating",
        description="Redraw every figure of a folder written by 'auvctl reproduce --out DIR' "
                    "(each case folder's timeseries.nc, and the ILC certificate's "
                    f"{files.CERTIFICATE_FILE}) without simulating; DIR may also be one case "
                    "folder.")
    p.add_argument("dir", metavar="DIR", help="the folder to redraw")
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNGs (default 110)")
    p.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    root = Path(args.dir).expanduser()
    if not root.is_dir():
        raise FieldError("DIR", args.dir, "is not a folder")
    if not 20 <= args.dpi <= 600:
        raise FieldError("dpi", args.dpi, "allowed: 20 to 600")
    cases = sorted(p.parent for p in root.glob(f"*/{files.TIMESERIES_FILE}"))
    if (root / files.TIMESERIES_FILE).is_file():
        cases.insert(0, root)
    cert = root / files.CERTIFICATE_FILE
    if not cases and not cert.is_file():
        raise FieldError("DIR", args.dir, f"holds no {files.TIMESERIES_FILE} (nor one in a "
                         f"sub-folder) and no {files.CERTIFICATE_FILE}: not a folder written "
                         "by auvctl reproduce --out")
    use_agg()
    written = []
    for folder in cases:
        written += files.replot_case(folder, dpi=args.dpi)
    if cert.is_file():
        c = files.read_certificate(cert)
        written += files.write_payloads(root, files.figure_payloads(
            files.certificate_figures(c), dpi=args.dpi))
    if not args.quiet:
        print(f"auvctl {NAME}: redrew {len(written)} figures in {root} "
              f"({len(cases)} case folders)", file=sys.stderr)
    return 0
