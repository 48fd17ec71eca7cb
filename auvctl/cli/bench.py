"""auvctl bench: a thin entry to the speed and scale measurements in benchmarks/.

The measurement code is not part of the installed package (it is not what users import); it
lives in the source checkout as benchmarks/bench.py, which this command loads and runs with
the flags given here (the same flags as ``python benchmarks/bench.py``; a test keeps the two
lists equal).
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from ..errors import FieldError

NAME = "bench"
SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench.py"
# flag -> help: the flags of benchmarks/bench.py (tests/test_cli.py checks they are the same)
OPTIONS = {
    "--json": "print exactly one JSON object on stdout; progress goes to stderr",
    "--quick": "fewer repeats, VM timed on 100 s, no 100-sample study (about 1 min on a quiet "
               "2-core machine)",
    "--memory": "only the peak memory against simulated time (1e3 to 1e5 s)",
}
_LOADED: dict = {}


def register(sub) -> None:
    p = sub.add_parser(NAME, help="speed and scale measurements (runs benchmarks/bench.py)",
                       description="Speed and scale measurements from a source checkout "
                       "(runs benchmarks/bench.py): one 1000-s run compiled and on CasADi's "
                       "VM, the plain-C floor, Monte Carlo throughput, peak memory and a numpy "
                       "reference, against targets. Exit 0 when measured, 1 when a "
                       "measurement failed, 2 outside a source checkout.")
    for flag, text in OPTIONS.items():
        p.add_argument(flag, action="store_true", help=text)
    p.set_defaults(func=run)


def load_script():
    """benchmarks/bench.py as a module (loaded once per process)."""
    if not SCRIPT.is_file():
        raise FieldError("bench", str(SCRIPT), "not found: the benchmarks live in the source "
                         "checkout (git clone, then auvctl bench or python benchmarks/bench.py)")
    if "module" not in _LOADED:
        spec = importlib.util.spec_from_file_location("auvctl_benchmarks_bench", SCRIPT)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _LOADED["module"] = module
    return _LOADED["module"]


def run(args: argparse.Namespace) -> int:
    argv = [flag for flag in OPTIONS if getattr(args, flag[2:])]
    return int(load_script().main(argv) or 0)
