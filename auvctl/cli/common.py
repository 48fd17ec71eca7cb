"""What every ``auvctl`` command shares: the flag table, the run arguments built from the run
specification, the one error style, progress bars and output folders.

Error style (one line on stderr, exit status 2)::

    auvctl <command>: error: --flag: <value>: <why and what is allowed>
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path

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
    "ilc_init": "--ilc-init", "ilc_method": "--ilc-method", "ilc_design": "--ilc-design",
    "startup_blend": "--startup-blend",
    "startup_time": "--startup-time", "log_dt": "--log-dt",
    # study and output options
    "runs": "--runs", "workers": "--workers", "scheduler": "--scheduler", "cases": "--cases",
    "out": "--out", "config": "--config", "resume": "--resume", "trust_config": "--trust-config",
    "keep_trials": "--keep-trials", "data": "--data", "data_trials": "--data-trials",
    "margin": "--margin", "vary": "--vary", "trims": "--trims",
}
METAVARS = {
    "trajectory": "{combined,helical,FILE.py:FUNC}", "disturbance": "{none,1,2,model,FILE.py:FUNC}",
    "duration": "S", "dt": "S", "deviation": "{paper,none,random}", "seed": "N",
    "initial": "x,y,z", "model": "FILE.py", "vehicle": "FILE.json", "gains": "FILE.json",
    "sim_path": "{auto,compiled,vm}", "iterations": "N", "base": "{diarc,ismc}",
    "ilc_gains": "Lx,Ly,Lz", "ilc_cutoff": "HZ", "ilc_window": "T0,T1", "ilc_init": "DIR|FILE",
    "ilc_design": "FILE.json",
    # the registry's laws (those of installed packages included), then a user's file
    "ilc_method": "{" + ",".join(law_names()) + ",FILE.py:Class}",
    "startup_time": "S", "log_dt": "S",
}
# Flags that may be added to --config (they change where results go or how fast they come).
CONFIG_COMPATIBLE = ("sim_path",)
DEBUG_ENV = "AUVCTL_DEBUG"


class UsageError(Exception):
    """Raised by the argument parser instead of exiting."""


# Sphinx/reStructuredText markup in a text that argparse shows (module docstrings as
# descriptions, FIELD_DOC): :func:`x`, :class:`~a.b.C`, :doc:`title <target>`, ``x``, `x`.
_ROLE = re.compile(r":(?:[a-z]+:)?[a-z]+:`(~?)([^`<]*?)\s*(?:<([^>`]+)>)?`")
_LITERAL = re.compile(r"``(.+?)``|(?<![\w`])`([^`]+)`(?![\w`])")
_STRONG = re.compile(r"\*\*(\S(?:.*?\S)?)\*\*")


def plain(text: str) -> str:
    """``text`` without Sphinx roles or reStructuredText inline markup, as the terminal shows
    it: ``:func:`auvctl.frequency.certify``` → auvctl.frequency.certify, ````x```` → x."""
    def role(m):
        tilde, title, target = m.group(1), m.group(2).strip(), m.group(3)
        if target:                                   # :doc:`title <target>`
            return title or target
        return title.rsplit(".", 1)[-1] if tilde else title
    text = _ROLE.sub(role, text)
    text = _LITERAL.sub(lambda m: m.group(1) or m.group(2), text)
    return _STRONG.sub(r"\1", text)


class PlainFormatter(argparse.HelpFormatter):
    """Help as plain text: every description and help string through :func:`plain`."""

    def _format_text(self, text):
        return super()._format_text(plain(text))

    def _expand_help(self, action):
        return plain(super()._expand_help(action))


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of printing usage and exiting on errors, and
    shows its help as plain text (:class:`PlainFormatter`)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", PlainFormatter)
        super().__init__(*args, **kwargs)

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


def add_run_arguments(p: argparse.ArgumentParser, fields=None, helps=None) -> None:
    """One flag per RunSpec field (all, or ``fields``), help from :data:`FIELD_DOC` (or
    ``helps[name]``, the whole text, where a command uses the field its own way).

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
        if helps and name in helps:
            help_ = helps[name]
        help_ = help_.replace("%", "%%")         # argparse formats help with %
        if isinstance(default, bool):            # --flag / --no-flag
            p.add_argument(flag, dest=name, default=S, action=argparse.BooleanOptionalAction,
                           help=(FIELD_DOC[name] + f" (default {'on' if default else 'off'})"
                                 ).replace("%", "%%"))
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
    p.add_argument("--quiet", action="store_true",
                   help="no plan line and no progress (bar on a terminal, a line every "
                        "10 s otherwise)")


def given_fields(args: argparse.Namespace) -> list:
    return [name for name in RunSpec.fields() if hasattr(args, name)]


def spec_from_args(args: argparse.Namespace, base: RunSpec | None = None) -> RunSpec:
    """The RunSpec of the flags given, on top of ``base`` (default ``RunSpec()``)."""
    if hasattr(args, "ilc_design") and str(getattr(args, "ilc_method", "")).strip() == "serial":
        raise FieldError("ilc_design", args.ilc_design, "is a design of the model law; it "
                         "cannot configure --ilc-method serial (drop --ilc-method, or give "
                         "--ilc-method model)")
    with warnings.catch_warnings(record=True) as caught:     # a deprecated spelling in a
        warnings.simplefilter("always", DeprecationWarning)  # file (gains "nu"): said on
        values = {name: RunSpec.parse(name, getattr(args, name))            # stderr
                  for name in given_fields(args)}
        spec = (base or RunSpec()).replace(**values)
    command = getattr(args, "command", None) or "?"
    for w in caught:
        if issubclass(w.category, DeprecationWarning) and "auvctl" in str(w.message):
            print(f"auvctl {command}: warning: {one_line(w.message)}", file=sys.stderr)
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return spec


def int_field(name: str, text: str, minimum: int) -> int:
    """A whole number ≥ ``minimum`` given as text, or a FieldError naming ``name``."""
    try:
        v = int(text, 10)
    except (TypeError, ValueError):
        raise FieldError(name, text, f"must be an integer >= {minimum}") from None
    if v < minimum:
        raise FieldError(name, text, f"must be an integer >= {minimum}")
    return v


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def add_workers_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--workers", default=None, metavar="N",
                   help=f"processes for {what} (default: the available cores, at most 2; "
                        "the numbers do not depend on it)")


def workers_from(args: argparse.Namespace, cap: int = 2) -> int:
    if getattr(args, "workers", None) is None:
        return max(1, min(cap, default_workers()))
    return int_field("workers", args.workers, 1)


def check_config_trust(command: str, field: str, path, trust: bool) -> None:
    """Refuse a saved config (``--config``, a study's ``--resume``) that names a Python file
    whose SHA-256 is not the recorded one (it would be executed), unless ``trust``
    (--trust-config); then say which file runs. Imports nothing."""
    from ..spec import untrusted_config_files
    try:
        raw = json.loads(Path(path).read_text("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return                         # files.load_config says what is wrong with it
    for name, file, why in untrusted_config_files(raw):
        flag = "--" + name.replace("_", "-")
        if not trust:
            raise FieldError(field, str(path), f"names {file!r} ({flag}), which would be "
                             f"executed, but {why}; check the file and pass --trust-config "
                             "to run it anyway")
        print(f"auvctl {command}: note: --trust-config: executing {file!r} ({flag}): {why}",
              file=sys.stderr)


def check_out_dir(out: str) -> Path:
    """An output folder that exists and is writable, or can be created."""
    if not str(out).strip():
        raise FieldError("out", out, "empty; give a folder name (--out . for the current "
                         "folder)")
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


def write_message(command: str, exc) -> str:
    """``auvctl <command>: error: FILE: cannot write: reason`` (a failed write, exit 1)."""
    return error_message(command, str(exc))


def locks_out(command: str, field: str = "out", attr: str = "out", create: bool = True):
    """Decorate a command's ``run(args)``: the output folder ``args.<attr>`` (when given) is
    checked (:func:`check_out_dir`) and held for the whole command
    (:func:`auvctl.files.folder_lock`: a folder another run is writing is refused, exit 2,
    naming it and that run's pid), and a failed write (:class:`auvctl.files.WriteError`)
    is one line, exit 1. One line to adopt: ``@locks_out(NAME)`` above ``def run``.
    With ``create=False`` (``auvctl plot DIR``) a folder is held only if it exists, and is
    not checked here (the command refuses a missing one itself)."""
    def decorate(run):
        @functools.wraps(run)
        def locked(args):
            from .. import files

            out = getattr(args, attr, None)
            try:
                if out is None or (not create and not Path(out).expanduser().is_dir()):
                    return run(args)
                path = check_out_dir(out) if create else Path(out).expanduser()
                with files.folder_lock(path, field):
                    return run(args)
            except files.WriteError as exc:
                print(write_message(command, exc), file=sys.stderr)
                return 1
        return locked
    return decorate


def use_agg() -> None:
    """Select Agg for the CLI's figures unless pyplot is already in use (never switches an
    interactive session's backend)."""
    if "matplotlib.pyplot" not in sys.modules:
        import matplotlib
        matplotlib.use("Agg")


class Progress:
    """A tqdm progress bar with ETA on stderr over ``total`` units when stderr is a terminal;
    off a terminal, one line ``auvctl <label>: 3/11 run (27 %), 12 s elapsed, ≈ 33 s left``
    at most every :attr:`EVERY` s (``clock`` gives the time, for tests). Silent when
    ``quiet``. Call it as ``progress(done, total)``."""

    EVERY = 10.0        # s between two progress lines off a terminal

    def __init__(self, label: str, total: int, unit: str = "step", quiet: bool = False,
                 stream=None, clock=time.monotonic) -> None:
        from tqdm import tqdm

        self.stream = stream or sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.bar = tqdm(total=total, desc=label, unit=unit, unit_scale=True, leave=False,
                        file=self.stream, disable=quiet or not tty, dynamic_ncols=True)
        self.t0 = time.perf_counter()
        self.lines = not quiet and not tty      # the off-terminal progress lines
        self.name, self.total, self.unit, self.clock = label, total, unit, clock
        self.start = self.last = clock()

    def __call__(self, done: int, total: int | None = None) -> None:
        self.bar.update(done - self.bar.n)
        if self.lines:
            now = self.clock()
            if now - self.last >= self.EVERY:
                self.last = now
                self._line(done, now - self.start)

    def _line(self, done, elapsed: float) -> None:
        total = self.total or 0
        frac = min(1.0, done / total) if total else 0.0
        left = f", ≈ {elapsed * (1 - frac) / frac:.0f} s left" if frac > 0 else ""
        print(f"auvctl {self.name}: {int(done)}/{total:g} {self.unit} ({100 * frac:.0f} %), "
              f"{elapsed:.0f} s elapsed{left}", file=self.stream, flush=True)

    def set_label(self, label: str) -> None:
        self.bar.set_description(label, refresh=False)

    def close(self) -> float:
        self.bar.close()
        return time.perf_counter() - self.t0


# ------------------------------------------------------------------ warnings and --strict
# --strict means one thing on every command: every warning becomes an error. The pre-run
# checks (auvctl.prerun, raised by RunSpec.build under strict) exit 2 before anything runs;
# the after-run verdicts below exit 1 once the results are reported and written.

def warning_message(command: str, exc: FieldError) -> str:
    """``auvctl <command>: warning: --flag: <value>: <why>``: a pre-run check's finding, the
    error line of the same run under --strict."""
    return field_message(command, exc).replace(f"auvctl {command}: error: ",
                                               f"auvctl {command}: warning: ", 1)


def print_warnings(command: str, run) -> None:
    """A built run's pre-run warnings (``Run.warnings``), one line each on stderr."""
    for w in run.warnings:
        print(warning_message(command, w), file=sys.stderr)


def verdicts(results) -> list:
    """The after-run verdicts of finished runs, one text each: a pitch or velocity bound
    violated at t ≥ 100 s (the metrics' window; counted on the stored samples, every sample
    unless --log-dt), or a divergence (|η_1e| > 5 m there, Monte Carlo's rule)."""
    from ..metrics import DIVERGED_M, T_START, divergence_of
    from ..simulator import violations

    out = []
    for r in results:
        who = r.controller + (f" trial {r.iteration}" if r.iteration else "")
        tail = r.t >= T_START
        if tail.any():
            for name, v in violations(r.t[tail], r.state[tail], r.scenario.limits).items():
                if v["count"]:
                    out.append(f"{who}: bound on {name} violated after t = {T_START:g} s "
                               f"({v['count']} samples from t = {v['first_t']:.2f} s)")
        c = divergence_of(r)            # the library's verdict (every sample), one rule
        if c["diverged"]:
            out.append(f"{who}: DIVERGED at t = {c['diverged_t']:.2f} s "
                       f"(|eta_1e| > {DIVERGED_M:g} m after {T_START:g} s)")
    return out


def report_verdicts(command: str, found: list, strict: bool) -> int:
    """Print the verdicts as warnings, or under --strict as errors; the exit code (1 when
    strict and any)."""
    kind = "error" if strict else "warning"
    for text in found:
        print(f"auvctl {command}: {kind}: {text}" + (" (--strict)" if strict else ""),
              file=sys.stderr)
    return 1 if strict and found else 0
