"""What every ``auvctl`` command shares: the flag table, the run arguments built from the run
specification, the one error style, progress bars and output folders.

Error style (one line on stderr, exit status 2)::

    auvctl <command>: error: --flag: <value>: <why and what is allowed>
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from .. import _deprecations
from ..errors import FieldError
from ..learning import law_names
from ..spec import FIELD_DOC, RunSpec

# field → flag: the one table that puts a flag's name on a library message.
FLAGS = {
    "trajectory": "--trajectory", "disturbance": "--disturbance", "controller": "--controller",
    "duration": "--duration", "dt": "--dt", "deviation": "--deviation", "seed": "--seed",
    "initial": "--initial", "strict": "--strict", "model": "--model", "vehicle": "--vehicle",
    "gains": "--gains",
    "sim_path": "--sim-path", "iterations": "--iterations", "base": "--base",
    "ilc_gains": "--ilc-gains", "ilc_cutoff": "--ilc-cutoff", "ilc_window": "--ilc-window",
    "ilc_init": "--ilc-init", "ilc_method": "--ilc-method", "startup_blend": "--startup-blend",
    "startup_time": "--startup-time", "log_dt": "--log-dt",
    # study and output options
    "runs": "--runs", "workers": "--workers", "scheduler": "--scheduler", "cases": "--cases",
    "out": "--out", "config": "--config",
}
METAVARS = {
    "trajectory": "{combined,helical,FILE.py:FUNC}", "disturbance": "{none,1,2,FILE.py:FUNC}",
    "duration": "S", "dt": "S", "deviation": "{paper,none,random}", "seed": "N",
    "initial": "x,y,z", "model": "FILE.py", "vehicle": "FILE.json", "gains": "FILE.json",
    "sim_path": "{auto,compiled,vm}", "iterations": "N", "base": "{diarc,ismc}",
    "ilc_gains": "Lx,Ly,Lz", "ilc_cutoff": "HZ", "ilc_window": "T0,T1", "ilc_init": "FILE.npz",
    # the registry's laws (those of installed packages included), then a user's file
    "ilc_method": "{" + ",".join(law_names()) + ",FILE.py:Class}",
    "startup_time": "S", "log_dt": "S",
}
# Flags that may be added to --config (they change where results go or how fast they come).
CONFIG_COMPATIBLE = ("sim_path",)
DEBUG_ENV = "AUVCTL_DEBUG"


class UsageError(Exception):
    """Raised by the argument parser instead of exiting."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of printing usage and exiting on errors."""

    def error(self, message):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: error: {message} (see '{self.prog} --help')")


def one_line(text) -> str:
    return " ".join(str(text).split())


def field_message(command: str, exc: FieldError) -> str:
    """``auvctl <command>: error: --flag: <value>: <why>``."""
    name = FLAGS.get(exc.field, exc.field)
    value = exc.value if isinstance(exc.value, str) else repr(exc.value)
    return f"auvctl {command}: error: {name}: {one_line(value)}: {one_line(exc.why)}"


def error_message(command: str, text: str) -> str:
    return f"auvctl {command}: error: {one_line(text)}"


def add_run_arguments(p: argparse.ArgumentParser, fields=None) -> None:
    """One flag per RunSpec field (all, or ``fields``), help from :data:`FIELD_DOC`.

    Values stay text until :func:`spec_from_args` hands them to :meth:`RunSpec.parse`, so the
    library validates every value once; defaults are RunSpec's, shown in the help.
    """
    S = argparse.SUPPRESS
    defaults = RunSpec()
    for name in fields or RunSpec.fields():
        flag = FLAGS[name]
        default = getattr(defaults, name)
        shown = ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in default) \
            if isinstance(default, tuple) else default
        help_ = FIELD_DOC[name] + (f" (default {shown})" if default not in (None, False) else "")
        if isinstance(default, bool):            # --flag / --no-flag
            p.add_argument(flag, dest=name, default=S, action=argparse.BooleanOptionalAction,
                           help=FIELD_DOC[name] + f" (default {'on' if default else 'off'})")
        elif name == "controller":
            p.add_argument(flag, "--controllers", dest=name, default=S, metavar="NAME[,NAME]",
                           help=help_)
        else:
            p.add_argument(flag, dest=name, default=S, help=help_,
                           metavar=METAVARS.get(name, name.upper()))


def add_output_arguments(p: argparse.ArgumentParser, out_help: str) -> None:
    """``--out DIR``, ``--json`` and ``--quiet``, the same on every command that runs."""
    p.add_argument("--out", default=None, metavar="DIR", help=out_help)
    p.add_argument("--json", action="store_true",
                   help="print exactly one JSON object on stdout; logs go to stderr")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def given_fields(args: argparse.Namespace) -> list:
    return [name for name in RunSpec.fields() if hasattr(args, name)]


def spec_from_args(args: argparse.Namespace, base: RunSpec | None = None) -> RunSpec:
    """The RunSpec of the flags given, on top of ``base`` (default ``RunSpec()``)."""
    values = {name: RunSpec.parse(name, getattr(args, name)) for name in given_fields(args)}
    return (base or RunSpec()).replace(**values)


def warn_deprecated(command: str, old: str) -> None:
    """A renamed option still works, with a warning on stderr (``auvctl._deprecations``
    ``NAMES["auvctl <command> <old>"]`` gives the new name and the removal version)."""
    text = _deprecations.name_message(f"auvctl {command} {old}")
    print(f"auvctl {command}: warning: {text}", file=sys.stderr)
    warnings.warn(text, DeprecationWarning, stacklevel=2)


def check_out_dir(out: str) -> Path:
    """An output folder that exists and is writable, or can be created."""
    path = Path(out).expanduser()
    if path.exists() and not path.is_dir():
        raise FieldError("out", out, "exists and is not a directory")
    anc = path
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir() or not os.access(anc, os.W_OK | os.X_OK):
        raise FieldError("out", out, f"cannot be created or written (no write permission in "
                         f"{str(anc)!r})")
    return path


def use_agg() -> None:
    """Select Agg for the CLI's figures unless pyplot is already in use (never switches an
    interactive session's backend)."""
    if "matplotlib.pyplot" not in sys.modules:
        import matplotlib
        matplotlib.use("Agg")


class Progress:
    """A tqdm progress bar with ETA on stderr over ``total`` units; silent when stderr is not
    a terminal or when ``quiet``. Call it as ``progress(done, total)``."""

    def __init__(self, label: str, total: int, unit: str = "step", quiet: bool = False,
                 stream=None) -> None:
        from tqdm import tqdm

        self.stream = stream or sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.bar = tqdm(total=total, desc=label, unit=unit, unit_scale=True, leave=False,
                        file=self.stream, disable=quiet or not tty, dynamic_ncols=True)
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int | None = None) -> None:
        self.bar.update(done - self.bar.n)

    def set_label(self, label: str) -> None:
        self.bar.set_description(label, refresh=False)

    def close(self) -> float:
        self.bar.close()
        return time.perf_counter() - self.t0
