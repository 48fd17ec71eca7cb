"""The ``auvctl`` command: one module per subcommand; the only place that parses arguments.

Exit codes: 0 success; 1 a simulation failed or an output could not be written (one line
``auvctl <command>: error: FILE: cannot write: reason``); 2 bad input
(one line on stderr: ``auvctl <command>: error: --flag: <value>: <why>``), 130 interrupted.
Set ``AUVCTL_DEBUG=1`` for a traceback on an internal error.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback

from .._version import __version__
from ..compiled import CompileError
from ..errors import FieldError
from ..files import WriteError
from ..simulator import SimulationError
from . import (
    bench,
    cache,
    ilc_check,
    ilc_design,
    loops,
    montecarlo,
    plot,
    regressors,
    reproduce,
    simulate,
)
from .common import DEBUG_ENV, Parser, UsageError, error_message, field_message, one_line

COMMANDS = (simulate, reproduce, plot, montecarlo, ilc_check, ilc_design, loops, regressors,
            bench, cache)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="auvctl", description="Trajectory tracking of underactuated AUVs "
                    "(Guo et al., J. Mar. Sci. Eng. 2025, 13, 1151).")
    parser.add_argument("--version", action="version", version=f"auvctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv=None) -> int:
    """Run the ``auvctl`` command; returns the exit code."""
    err = sys.stderr
    command = "?"
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:     # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        command = args.command or "?"
        if getattr(args, "func", None) is None:
            names = ", ".join(m.NAME for m in COMMANDS)
            raise UsageError(f"auvctl: error: missing command; choose from {names} "
                             "(see 'auvctl --help')")
        code = args.func(args)
        return int(code) if code is not None else 0
    except UsageError as exc:
        print(one_line(exc), file=err)
        return 2
    except FieldError as exc:
        print(field_message(command, exc), file=err)
        return 2
    except ValueError as exc:          # any other ValueError of the library: still bad input
        print(error_message(command, str(exc)), file=err)
        return 2
    except SimulationError as exc:
        print(f"auvctl {command}: simulation failed: {one_line(exc)}", file=err)
        return 1
    except WriteError as exc:          # FILE: cannot write: reason (full disk, permission)
        print(error_message(command, str(exc)), file=err)
        return 1
    except OSError as exc:             # any other file failure: name the file and reason
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(error_message(command, f"{where}{exc.strerror or exc}"), file=err)
        # a path that cannot name a file is bad input; a file that failed is not
        return 2 if exc.errno in (errno.ENAMETOOLONG, errno.ELOOP) else 1
    except CompileError as exc:
        print(f"auvctl {command}: error: --sim-path: compiled: {one_line(exc)}", file=err)
        return 1
    except KeyboardInterrupt as exc:
        where = user_frame(exc)
        print(f"auvctl {command}: interrupted" + (f" in {where}" if where else ""), file=err)
        return 130
    except SystemExit as exc:          # sys.exit() in user code (a disturbance, forces(), ...)
        where = user_frame(exc) or "user code"
        print(f"auvctl {command}: error: {where} called sys.exit({exc.code!r}) (raised "
              "SystemExit); user functions must return values, not exit", file=err)
        return 2
    except Exception as exc:           # a bug: say so in one line, traceback on request
        if os.environ.get(DEBUG_ENV):
            traceback.print_exc(file=err)
        print(f"auvctl {command}: internal error: {type(exc).__name__}: {one_line(exc)} "
              f"(set {DEBUG_ENV}=1 for a traceback)", file=err)
        return 1


USER_MODULES = ("_auvctl_user_", "_auvctl_model_")   # sys.modules names of loaded user files


def user_frame(exc: BaseException) -> str | None:
    """``FILE:FUNCTION`` of the innermost frame of ``exc``'s traceback that runs a user file
    (a trajectory, disturbance, model or learning-law file), or None."""
    found, tb = None, exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if str(frame.f_globals.get("__name__", "")).startswith(USER_MODULES):
            found = f"{frame.f_code.co_filename}:{frame.f_code.co_name}"
        tb = tb.tb_next
    return found


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
