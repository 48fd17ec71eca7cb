"""The ``auvctl`` command.

Usage::

    auvctl simulate [--trajectory {combined,helical,FILE.py:FUNC}]
                    [--disturbance {none,1,2,FILE.py:FUNC}] [--controller ismc[,diarc]]
                    [--duration S] [--dt S] [--deviation {paper,none,random}] [--seed N]
                    [--initial x,y,z] [--strict] [--out DIR] [--json] [--config FILE]
                    [--sim-path {auto,compiled,vm}]

Defaults: helical trajectory, Disturbance 1, controller ismc, 1000 s at dt = 0.01 s, the
paper's parameter deviation. ``--config DIR/config.json`` re-runs a saved run exactly; it
cannot be combined with the run flags (trajectory … strict), only with ``--out``, ``--json``
and ``--sim-path`` (which change where results go and how fast they come, not what they are).

A user trajectory file defines ``FUNC(t) -> (x_d, y_d, z_d)`` in CasADi operations (m, z
down); a user disturbance file defines ``FUNC(t, nu, params) -> (Du, Dv, Dw, Dq, Dr)``
(N, N, N, N·m, N·m; ``nu`` = [u, v, w, q, r], ``params.m11`` … the true vehicle).

Exit codes: 0 success; 1 the simulation failed (:class:`auvctl.SimulationError`: non-finite
state, or a bound violated under ``--strict``) or an output could not be written; 2 bad input
(one line on stderr naming the field, the value and what is allowed). Everything is validated
before the first step is simulated, and outputs are written only after every run succeeded,
each file atomically (:mod:`auvctl.io`).

Other modules can add subcommands: at parser build time each module in
:data:`EXTENSION_MODULES` that exists and defines ``register(subparsers)`` is called; it adds
its own subparser and sets ``func=`` through ``set_defaults``; ``func(args)`` returns the exit
code. :func:`add_run_arguments`, :func:`spec_from_args` and :func:`prepare_case` are there for
such commands to reuse.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import importlib.util
import inspect
import itertools
import math
import os
import re
import secrets
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from . import __version__
from . import io as run_io
from .simulator import SimulationError

EXTENSION_MODULES = ("auvctl.reproduce", "auvctl.montecarlo", "auvctl.bench")
PAPER_TRAJECTORIES = ("combined", "helical")
DISTURBANCES = ("none", "1", "2")
MAX_STEPS = 10_000_000        # 1e5 s at 0.01 s: beyond this the logs alone exceed several GB
MAX_DURATION = 100_000.0      # s
RUN_FLAGS = {"trajectory": "--trajectory", "disturbance": "--disturbance",
             "controller": "--controller", "duration": "--duration", "dt": "--dt",
             "deviation": "--deviation", "seed": "--seed", "initial": "--initial",
             "strict": "--strict"}
DEBUG_ENV = "AUVCTL_DEBUG"
SIM_PATHS = ("auto", "compiled", "vm")


class InputError(ValueError):
    """Bad input: exit code 2, one line on stderr."""


class _UsageError(Exception):
    """Raised by the argument parser instead of exiting."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of printing usage and exiting on errors."""

    def error(self, message):  # noqa: D401 - argparse API
        raise _UsageError(f"{self.prog}: error: {message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------- argument types

def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if v < 0 or v >= 2 ** 63:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**63), got {text!r}")
    return v


def _initial(text: str) -> list:
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(
            f"must be three finite numbers x,y,z in m (e.g. --initial=2,-2,5.5), got {text!r}")
    return vals


def _controllers(text: str) -> list:
    names = [c.strip().lower() for c in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"must be comma-separated names (ismc, diarc), got "
                                         f"{text!r}")
    return names


# --------------------------------------------------------------------------- parser

def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The flags that define one run (trajectory … strict). Defaults are applied by
    :func:`spec_from_args`, so that the flags a user actually gave can be told apart."""
    S = argparse.SUPPRESS
    d = run_io.SPEC_DEFAULTS
    p.add_argument("--trajectory", default=S, metavar="{combined,helical,FILE.py:FUNC}",
                   help=f"reference: a paper trajectory (Eq. 33, Eq. 36) or FUNC(t) -> "
                        f"(x_d, y_d, z_d) from a Python file (default {d['trajectory']})")
    p.add_argument("--disturbance", default=S, metavar="{none,1,2,FILE.py:FUNC}",
                   help="external disturbance: none, the paper's 1 (Eq. 34) or 2 (Eq. 35), or "
                        "FUNC(t, nu, params) -> (Du, Dv, Dw, Dq, Dr) from a Python file "
                        f"(default {d['disturbance']})")
    p.add_argument("--controller", default=S, type=_controllers, metavar="NAME[,NAME]",
                   help="comma-separated dynamics laws: ismc, diarc (default ismc)")
    p.add_argument("--duration", default=S, type=_positive_seconds, metavar="S",
                   help=f"length of the run in s (default {d['duration']:g})")
    p.add_argument("--dt", default=S, type=_positive_seconds, metavar="S",
                   help=f"sample time in s, at most 0.1 (default {d['dt']:g})")
    p.add_argument("--deviation", default=S, choices=run_io.DEVIATIONS,
                   help="controller's parameter belief: paper (true x (1 - delta)), none "
                        "(exact), random (uniform, needs or draws a seed) (default paper)")
    p.add_argument("--seed", default=S, type=_seed, metavar="N",
                   help="seed of the random deviation (drawn and reported when omitted)")
    p.add_argument("--initial", default=S, type=_initial, metavar="x,y,z",
                   help="initial position in m (write --initial=-1,2,3 for a negative first "
                        "value); default: the paper's initial state, or the first reference "
                        "point of a user trajectory")
    p.add_argument("--strict", default=S, action="store_true",
                   help="stop with exit code 1 when a pitch or velocity bound is violated "
                        "(default: record and report violations)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="auvctl", description="Trajectory tracking of underactuated AUVs "
                     "(Guo et al., J. Mar. Sci. Eng. 2025, 13, 1151).")
    parser.add_argument("--version", action="version", version=f"auvctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser(
        "simulate", help="run controllers on one case and report the paper's metrics",
        description="Run one or more controllers on one case; print MAE/MSE laid out like the "
                    "paper's Tables 1-4 (t >= 100 s; positions in m, angles in deg), bound "
                    "violations and input saturation. Exit 0 ok, 1 simulation failed, 2 bad "
                    "input.")
    add_run_arguments(p)
    p.add_argument("--out", metavar="DIR",
                   help="write figures (PNG), time series (NPZ), metrics.json and config.json")
    p.add_argument("--sim-path", default="auto", choices=SIM_PATHS,
                   help="evaluation path: auto (compiled C when a compiler works, else "
                        "CasADi's VM), compiled (fail without a compiler), vm (default auto; "
                        "results are the same, only speed differs)")
    p.add_argument("--json", action="store_true",
                   help="print exactly one JSON object on stdout; logs go to stderr")
    p.add_argument("--config", metavar="FILE",
                   help="re-run a saved config.json exactly (only --out, --json and --sim-path "
                        "may be added)")
    p.set_defaults(func=cmd_simulate)
    _load_extensions(sub)
    return parser


def _load_extensions(subparsers) -> None:
    for name in EXTENSION_MODULES:
        try:
            mod = importlib.import_module(name)
        except ImportError as exc:
            if exc.name == name:      # the module itself is absent: nothing to register
                continue
            raise
        register = getattr(mod, "register", None)
        if callable(register):
            register(subparsers)


# --------------------------------------------------------------------------- the case

@dataclass
class Case:
    """A validated run: the scenario, the controllers and the spec that rebuilds them."""

    spec: dict
    scenario: object
    controllers: list
    files: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def spec_from_args(args: argparse.Namespace) -> dict:
    """The run spec from parsed flags, with the command's defaults for flags not given."""
    spec = dict(run_io.SPEC_DEFAULTS)
    for key in RUN_FLAGS:
        if hasattr(args, key):
            spec[key] = getattr(args, key)
    return spec


_USER_MODULES = itertools.count()


def _load_user_function(flag: str, value: str, kind: str):
    """``FILE.py:FUNC`` → (callable, absolute spec string, file record)."""
    file_part, sep, func_name = value.rpartition(":")
    if not sep or not file_part:
        raise InputError(f"{flag}: {value!r} is not a known name and not FILE.py:FUNC "
                         f"(a {kind} file needs ':FUNC', e.g. {value}:my_{kind})"
                         if value.endswith(".py") else
                         f"{flag}: unknown value {value!r}; allowed: "
                         + (", ".join(PAPER_TRAJECTORIES) if kind == "trajectory"
                            else ", ".join(DISTURBANCES)) + " or FILE.py:FUNC")
    if not func_name.isidentifier():
        raise InputError(f"{flag}: {func_name!r} in {value!r} is not a Python function name "
                         "(expected FILE.py:FUNC)")
    path = Path(file_part).expanduser()
    if not path.is_file():
        raise InputError(f"{flag}: file {file_part!r} does not exist (expected FILE.py:FUNC)")
    path = path.resolve()
    try:
        source = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{flag}: file {file_part!r} cannot be read: {exc.strerror}") from None
    mod_name = f"_auvctl_user_{kind}_{next(_USER_MODULES)}"
    try:
        spec = importlib.util.spec_from_file_location(mod_name, path)
        if spec is None or spec.loader is None:
            raise ImportError("not a loadable Python file")
        module = importlib.util.module_from_spec(spec)
        # Kept in sys.modules for the life of the process: the simulator caches compiled
        # loops by id(func), so the function must never be garbage collected (id reuse).
        sys.modules[mod_name] = module
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        raise InputError(f"{flag}: loading {file_part!r} raised {type(exc).__name__}: "
                         f"{_one_line(str(exc))}") from None
    func = getattr(module, func_name, None)
    if func is None:
        raise InputError(f"{flag}: {file_part!r} defines no function {func_name!r}")
    if not callable(func):
        raise InputError(f"{flag}: {func_name!r} in {file_part!r} is not callable "
                         f"(got {type(func).__name__})")
    record = {"path": str(path), "function": func_name,
              "sha256": hashlib.sha256(source).hexdigest()}
    return func, f"{path}:{func_name}", record


def _check_numbers(spec: dict) -> None:
    dur, dt = spec["duration"], spec["dt"]
    if dt > 0.1:
        raise InputError(f"--dt: {dt:g} s is too coarse for the sampled-data laws; allowed: "
                         "0 < dt <= 0.1 s")
    if dur < dt:
        raise InputError(f"--duration: {dur:g} s is shorter than one step (dt = {dt:g} s)")
    if dur > MAX_DURATION:
        raise InputError(f"--duration: {dur:g} s is too long; allowed: up to "
                         f"{MAX_DURATION:g} s")
    n = round(dur / dt)
    if n > MAX_STEPS:
        raise InputError(f"--duration/--dt: {dur:g} s at dt = {dt:g} s is {n} steps; allowed: "
                         f"at most {MAX_STEPS} (use a larger --dt or a shorter --duration)")


def prepare_case(spec: dict) -> Case:
    """Validate a run spec completely and build its Scenario (nothing is simulated).

    Raises
    ------
    InputError (a ValueError)
        With a one-line message naming the flag, the value and what is allowed.
    """
    from . import controllers as ctrl_mod
    from . import disturbance as dist_mod
    from . import reference
    from .scenarios import Limits, Scenario

    try:
        spec = run_io.normalize_spec(spec)
    except ValueError as exc:       # name the flag, not the spec key
        raise InputError(re.sub(r"\bspec\.(\w+)", r"--\1", str(exc))) from None
    notes: list = []
    files: dict = {}

    names = spec["controller"]
    allowed = sorted(ctrl_mod.REGISTRY)
    for name in names:
        if name not in ctrl_mod.REGISTRY:
            raise InputError(f"--controller: unknown controller {name!r}; allowed: "
                             f"{', '.join(allowed)} (comma-separated, e.g. ismc,diarc)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"--controller: {', '.join(dup)} given more than once in "
                         f"{','.join(names)!r}")
    _check_numbers(spec)

    if spec["deviation"] != "random" and spec["seed"] is not None:
        notes.append(f"--seed {spec['seed']} has no effect with --deviation "
                     f"{spec['deviation']} (only random deviations are drawn)")
    if spec["deviation"] == "random" and spec["seed"] is None:
        spec["seed"] = secrets.randbelow(2 ** 31)
        notes.append(f"deviation random: drew seed {spec['seed']} (pass --seed "
                     f"{spec['seed']} to repeat this run)")

    # Disturbance first: it does not depend on the trajectory.
    dval = spec["disturbance"]
    if dval in DISTURBANCES:
        dist = None if dval == "none" else int(dval)
    else:
        func, spec["disturbance"], files["disturbance"] = _load_user_function(
            "--disturbance", dval, "disturbance")
        dist = dist_mod.user(func, name=f"{Path(files['disturbance']['path']).stem}."
                                        f"{files['disturbance']['function']}")

    tval = spec["trajectory"]
    kw = {"dt": spec["dt"]}
    try:
        if tval in PAPER_TRAJECTORIES:
            if spec["initial"] is not None:
                x, y, z = spec["initial"]
                kw["x0"] = (x, y, z, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)
            scenario = Scenario.paper(tval, dist, spec["deviation"], spec["seed"],
                                      duration=spec["duration"], **kw)
        else:
            func, spec["trajectory"], files["trajectory"] = _load_user_function(
                "--trajectory", tval, "trajectory")
            name = f"{Path(files['trajectory']['path']).stem}.{files['trajectory']['function']}"
            try:
                traj = reference.Trajectory(func, spec["duration"], name=name)
                traj.check(max_pitch_deg=Limits().pitch_max_deg)
            except Exception as exc:       # user code: any failure is bad input
                raise InputError(f"--trajectory: {tval!r}: {_one_line(str(exc))}") from None
            scenario = Scenario.for_trajectory(traj, dist, spec["deviation"], spec["seed"],
                                               initial=spec["initial"], **kw)
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(_one_line(str(exc))) from None

    try:
        scenario.trajectory.check(max_pitch_deg=scenario.limits.pitch_max_deg)
    except Exception as exc:
        raise InputError(f"--trajectory: {_one_line(str(exc))}") from None
    try:
        d0 = scenario.disturbance.evaluate(0.0, scenario.x0[5:10], scenario.true_params)
    except Exception as exc:
        raise InputError(f"--disturbance: {dval!r}: {_one_line(str(exc))}") from None
    if d0.shape != (5,) or not all(math.isfinite(v) for v in d0):
        raise InputError(f"--disturbance: {dval!r} gives {[float(v) for v in d0]} at t = 0 s; "
                         "allowed: five finite values (Du, Dv, Dw, Dq, Dr)")
    return Case(spec=spec, scenario=scenario, controllers=names, files=files, notes=notes)


# --------------------------------------------------------------------------- reporting

class _Progress:
    """A progress line on a TTY; start/finish lines otherwise."""

    def __init__(self, label: str, total: int, stream) -> None:
        self.label, self.total, self.stream = label, total, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        if self.tty:
            self(0, total)
        else:
            self._line(f"auvctl: {label}: simulating {total} steps ...")

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def __call__(self, done: int, total: int) -> None:
        if self.tty:
            frac = done / total if total else 1.0
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label}: [{bar:<30}] {100 * frac:5.1f}% "
                              f"({done}/{total} steps)")
            self.stream.flush()

    def finish(self, ok: bool = True) -> None:
        dt = time.perf_counter() - self.t0
        if self.tty:
            self.stream.write("\n")
        self._line(f"auvctl: {self.label}: {'done' if ok else 'FAILED'} in {dt:.1f} s")


ROWS = (("Total MAE", "total_mae", None), ("Total MSE", "total_mse", None),
        ("MAE(x_e) [m]", "mae", "x"), ("MSE(x_e) [m²]", "mse", "x"),
        ("MAE(y_e) [m]", "mae", "y"), ("MSE(y_e) [m²]", "mse", "y"),
        ("MAE(z_e) [m]", "mae", "z"), ("MSE(z_e) [m²]", "mse", "z"),
        ("MAE(ψ_e) [deg]", "mae", "psi"), ("MSE(ψ_e) [deg²]", "mse", "psi"),
        ("MAE(θ_e) [deg]", "mae", "theta"), ("MSE(θ_e) [deg²]", "mse", "theta"))


def _value(m: dict, key: str, axis):
    return m[key] if axis is None else m[key][axis]


def _table(header: list, rows: list) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    lines = []
    for k, r in enumerate([header] + rows):
        cells = [str(r[0]).ljust(widths[0])] + [str(c).rjust(w) for c, w in
                                                 zip(r[1:], widths[1:], strict=True)]
        lines.append("  ".join(cells).rstrip())
        if k == 0:
            lines.append("-" * len(lines[0]))
    return "\n".join(lines)


def format_report(summary: dict, scenario) -> str:
    """The human-readable report: metrics table (with the paper's values for a paper case),
    bound violations, input saturation."""
    from .plots import case_title

    runs = summary["runs"]
    case = summary["case"]
    out = [f"Case: {case_title(scenario.to_dict())} — {case['duration']:g} s at dt = "
           f"{case['dt']:g} s ({case['n_steps']} steps)"]
    names = [r["controller"].upper() + (f" (it {r['iteration']})" if r["iteration"] else "")
             for r in runs]
    if all(r["metrics"] is None for r in runs):
        t_end = (case["n_steps"] - 1) * case["dt"]
        out.append(f"Note: no metrics — they average over t ≥ 100 s and this run ends at "
                   f"t = {t_end:.2f} s (use --duration above 100 s).")
    else:
        header = ["Performance index"]
        cols = []
        for name, r in zip(names, runs, strict=True):
            header.append(name)
            cols.append(r["metrics"])
            if r["paper"] is not None:
                header.append(f"{name} (paper)")
                cols.append(r["paper"])
        rows = [[label] + ["—" if m is None else f"{_value(m, key, axis):.4f}" for m in cols]
                for label, key, axis in ROWS]
        src = (f"; paper: {case['paper_table'].replace('table', 'Table ')}"
               if case["paper_table"] else "")
        out.append(f"Metrics over t ≥ 100 s (totals are sums of the five axes{src}):")
        out.append(_table(header, rows))
    lim = scenario.limits
    bounds = (("pitch", f"pitch |θ| > {lim.pitch_max_deg:g}°"),
              ("u", f"u ∉ [0, {lim.u_max:g}] m/s"),
              ("v", f"|v| > {lim.vw_max:g} m/s"), ("w", f"|w| > {lim.vw_max:g} m/s"),
              ("q", f"|q| > {lim.qr_max:g} rad/s"), ("r", f"|r| > {lim.qr_max:g} rad/s"))
    rows = []
    for key, desc in bounds:
        row = [desc]
        for r in runs:
            v = r["violations"].get(key, {})
            row.append("none" if not v.get("count") else
                       f"{v['count']} (first t = {v['first_t']:.2f} s)")
        rows.append(row)
    out.append("")
    out.append("Bound violations (samples beyond the bound, recorded; --strict stops on them):")
    out.append(_table(["Bound"] + names, rows))
    tm = lim.tau_max
    sat = ((f"τ1 ∈ [0, {tm[0]:g}] N"), (f"|τ2| ≤ {tm[1]:g} N·m"), (f"|τ3| ≤ {tm[2]:g} N·m"))
    rows = [[desc] + [f"{100 * r['saturation'][j]:.1f} %" for r in runs]
            for j, desc in enumerate(sat)]
    out.append("")
    out.append("Inputs on their limits (fraction of samples):")
    out.append(_table(["Input"] + names, rows))
    return "\n".join(out)


# --------------------------------------------------------------------------- simulate

def _check_out_dir(out: str) -> Path:
    path = Path(out).expanduser()
    if path.exists() and not path.is_dir():
        raise InputError(f"--out: {out!r} exists and is not a directory")
    anc = path
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if not anc.is_dir() or not os.access(anc, os.W_OK | os.X_OK):
        raise InputError(f"--out: cannot create or write {out!r} (no write permission in "
                         f"{str(anc)!r})")
    return path


def _compare_record(cfg: dict, case: Case) -> list:
    """Warnings where a re-run from ``cfg`` may differ from the recorded run."""
    warnings = []
    old = cfg.get("scenario")
    if isinstance(old, dict):
        new = run_io._jsonable(case.scenario.to_dict())
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if diff:
            warnings.append(f"the rebuilt scenario differs from the recorded one in {diff} "
                            "(library defaults changed since the run was saved?)")
    for kind, rec in case.files.items():
        old_rec = (cfg.get("files") or {}).get(kind) or {}
        if old_rec.get("sha256") and old_rec["sha256"] != rec["sha256"]:
            warnings.append(f"{kind} file {rec['path']!r} changed since the run was saved")
    old_v = cfg.get("versions") or {}
    now_v = run_io.versions()
    changed = [f"{k} {old_v[k]} -> {now_v[k]}" for k in now_v
               if k in old_v and old_v[k] != now_v[k]]
    if changed:
        warnings.append("versions differ from the recorded run: " + ", ".join(changed))
    return warnings


def _use_agg() -> None:
    """Select Agg for the CLI's figures unless pyplot is already in use (never switches an
    interactive session's backend)."""
    if "matplotlib.pyplot" not in sys.modules:
        import matplotlib
        matplotlib.use("Agg")


def cmd_simulate(args: argparse.Namespace) -> int:
    from .simulator import simulate

    err = sys.stderr
    cfg = None
    if args.config is not None:
        given = [flag for key, flag in RUN_FLAGS.items() if hasattr(args, key)]
        if given:
            raise InputError(f"--config: cannot be combined with {', '.join(given)} (the config "
                             "fixes the run; only --out, --json and --sim-path may be added)")
        try:
            cfg = run_io.load_config(args.config)
        except ValueError as exc:
            raise InputError(f"--config: {_one_line(str(exc))}") from None
        spec = cfg["spec"]
    else:
        spec = spec_from_args(args)
    case = prepare_case(spec)
    out_dir = _check_out_dir(args.out) if args.out is not None else None
    warnings = list(case.notes)
    if cfg is not None:
        warnings += _compare_record(cfg, case)
    for w in warnings:
        print(f"auvctl: note: {w}", file=err)

    scenario = case.scenario
    sim_kw = {}
    if "path" in inspect.signature(simulate).parameters:
        sim_kw["path"] = args.sim_path
    elif args.sim_path != "auto":
        raise InputError(f"--sim-path: {args.sim_path!r} is not supported by this auvctl "
                         "(its simulator has one path); allowed: auto")
    results = []
    for name in case.controllers:
        prog = _Progress(f"{name} on {scenario.name}", scenario.n_steps, err)
        try:
            results.append(simulate(scenario, name, strict=case.spec["strict"], progress=prog,
                                    **sim_kw))
        except BaseException:
            prog.finish(ok=False)
            raise
        prog.finish()

    summary = run_io.summary(results, scenario, case.spec)
    written = []
    if out_dir is not None:
        _use_agg()
        config = {"spec": case.spec, "files": case.files, "sim_path": args.sim_path}
        try:
            written = run_io.save_run(out_dir, results, scenario, config)
        except OSError as exc:
            print(f"auvctl: error: --out: cannot write {str(out_dir)!r}: {exc}", file=err)
            return 1
        print(f"auvctl: wrote {len(written)} files to {out_dir}", file=err)
    if args.json:
        doc = {"runs": summary["runs"], "case": summary["case"], "spec": case.spec,
               "out": str(out_dir) if out_dir is not None else None,
               "files": [p.name for p in written], "notes": warnings}
        sys.stdout.write(run_io.to_json(doc) + "\n")
    else:
        print(format_report(summary, scenario))
    sys.stdout.flush()
    return 0


# --------------------------------------------------------------------------- entry point

def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv=None) -> int:
    """Run the ``auvctl`` command; returns the exit code (0 ok, 1 run failed, 2 bad input)."""
    err = sys.stderr
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:     # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        func = getattr(args, "func", None)
        if func is None:
            commands = [c for a in parser._actions
                        if isinstance(a, argparse._SubParsersAction) for c in a.choices]
            raise _UsageError(f"auvctl: error: missing command; choose from "
                              f"{', '.join(commands)} (see 'auvctl --help')")
        code = func(args)
        return int(code) if code is not None else 0
    except _UsageError as exc:
        print(_one_line(str(exc)), file=err)
        return 2
    except ValueError as exc:          # InputError and any ValueError of the library
        msg = _one_line(str(exc))
        print(msg if msg.startswith("auvctl") else f"auvctl: error: {msg}", file=err)
        return 2
    except SimulationError as exc:
        print(f"auvctl: simulation failed: {_one_line(str(exc))}", file=err)
        return 1
    except KeyboardInterrupt:
        print("auvctl: interrupted", file=err)
        return 130
    except Exception as exc:           # a bug: say so in one line, traceback on request
        if type(exc).__name__ == "CompileError":      # auvctl.compiled, --sim-path compiled
            print(f"auvctl: error: --sim-path compiled: {_one_line(str(exc))}", file=err)
            return 1
        if os.environ.get(DEBUG_ENV):
            traceback.print_exc(file=err)
        print(f"auvctl: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
              f"(set {DEBUG_ENV}=1 for a traceback)", file=err)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
