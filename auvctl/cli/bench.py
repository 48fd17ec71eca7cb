"""``auvctl bench``: a thin entry to the speed and scale measurements in ``benchmarks/``.

The measurement code is not part of the installed package (it is not what users import); it
lives in the source checkout as ``benchmarks/bench.py``, which this command runs.
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

from ..errors import FieldError

NAME = "bench"
SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench.py"


def register(sub) -> None:
    p = sub.add_parser(NAME, help="speed and scale measurements (runs benchmarks/bench.py)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("rest", nargs=argparse.REMAINDER,
                   help="arguments of benchmarks/bench.py (--json, --quick)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not SCRIPT.is_file():
        raise FieldError("bench", str(SCRIPT), "not found: the benchmarks live in the source "
                         "checkout (git clone, then python benchmarks/bench.py)")
    argv = sys.argv
    sys.argv = [str(SCRIPT), *args.rest]
    try:
        runpy.run_path(str(SCRIPT), run_name="__main__")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    finally:
        sys.argv = argv
    return 0
