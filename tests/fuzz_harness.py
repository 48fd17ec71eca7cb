"""A seeded fuzz harness for the ``auvctl`` command: generated bad inputs, bad files and
injected faults for every command, run and classified against the CLI's exit-code contract.

The contract (auvctl/cli/__init__.py): bad input exits 2 with one line on stderr,
``auvctl CMD: error: ...`` (argparse's own errors read ``auvctl[ CMD]: error: ...`` too, as
the parser raises instead of printing usage); a failed write exits 1 with one line; Ctrl-C
exits 130 with ``auvctl CMD: interrupted``; success exits 0; with ``--json`` stdout is empty
or exactly one JSON document; no ``Traceback`` anywhere, and no ``internal error`` line (the
CLI's name for a bug). Lines ``auvctl CMD: note|warning|plan: ...`` and the run summary may
precede the one error line: they are the CLI's own, documented, structured lines.

:func:`generate` draws cases from ``random.Random(seed)``; each :class:`Case` is an argv,
the files to create first (bad JSON, netCDF and Python files, damaged copies of a real run
folder), an environment, an optional fault (a file-size limit, SIGINT) and the set of exit
codes allowed. :func:`run_case` runs one in a subprocess (``python -m auvctl.cli``) or in
this process (``auvctl.cli.main``, for cases that need no fault or environment) inside its
own temporary folder, and :func:`classify` names the outcome: ``ok``, ``wrong-exit``,
``traceback``, ``internal``, ``multi-line``, ``bad-shape``, ``bad-json``, ``bad-help`` or
``timeout``.

Cases are cheap by construction: every run-like command gets ``--duration 2 --dt 0.04
--sim-path vm --quiet`` (Monte Carlo: one 101-s sample), so that an input which is
wrongly accepted still finishes in seconds; the fuzzed flag comes last, where argparse's
last-wins rule makes it the one that counts.

Used by tests/test_fuzz.py (a short run) and benchmarks/bench_fuzz.py (the long run).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import resource
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

# -------------------------------------------------------------------------------- contract

ERROR_RE = re.compile(r"^auvctl(?: [a-z-]+)?: (?:error|simulation failed|interrupted)\b")
INFO_RE = re.compile(r"^auvctl [a-z-]+: (?:note|warning|plan|wrote|\d+ (?:run|sample)s?)\b")
INTERNAL_RE = re.compile(r"^auvctl(?: [a-z-]+)?: internal error:")
CLASSES = ("ok", "wrong-exit", "traceback", "internal", "multi-line", "bad-shape", "bad-json",
           "bad-help", "timeout")
COMMANDS = ("simulate", "montecarlo", "reproduce", "plot", "ilc-check", "ilc-design",
            "regressors", "bench", "cache", "auvctl")

VERDICT_COMMANDS = ("ilc-check", "ilc-design")    # exit 1: the certificate does not hold
BAD, MAYBE, OK = frozenset({2}), frozenset({0, 2}), frozenset({0})

# Cheap settings: a wrongly accepted input still finishes in seconds.
CHEAP = {
    "simulate": ["--duration", "2", "--dt", "0.04", "--sim-path", "vm", "--quiet",
                 "--controller", "ismc"],
    "montecarlo": ["--duration", "101", "--dt", "0.04", "--sim-path", "vm", "--quiet",
                   "--runs", "1", "--workers", "1", "--controller", "ismc"],
    "ilc-check": ["--dt", "0.04", "--quiet", "--base", "diarc"],
    "ilc-design": ["--dt", "0.04", "--quiet", "--base", "diarc"],
    "reproduce": ["--quiet", "--cases", "combined-d1", "--controller", "ismc"],
}
LEARNING = ["--controller", "larc", "--iterations", "1"]

# Known failures: case id prefix -> what is wrong (listed in the closing note; the short test
# run skips them, the benchmark reports them apart).
KNOWN = {
    "simulate/sigint/startup/": "Ctrl-C while Python imports auvctl (before main() runs): "
    "a KeyboardInterrupt traceback, killed by SIGINT",
}


@dataclass
class Case:
    """One fuzz case.

    Attributes
    ----------
    id : str
        ``command/generator/detail``, unique within a run.
    argv : list
        The arguments after ``auvctl``; ``{dir}`` is the case's folder, ``{base}`` the
        folder of the real runs built once (:class:`Base`). An item may be ``bytes``
        (subprocess only: an argument that is not UTF-8).
    expect : frozenset
        The exit codes allowed.
    files : dict
        ``name -> bytes``, or ``name -> callable(path, base)`` that creates it.
    env : dict
        Extra environment (subprocess only); values may hold ``{dir}``.
    fault : str
        ``""``, ``"fsize:N"`` (writes beyond N bytes fail) or ``"sigint:marker"`` /
        ``"sigint:T"`` (Ctrl-C once the file ``marker`` exists, or after T s).
    timing : bool
        The outcome depends on timing (SIGINT at a moment): benchmark only.
    """

    id: str
    argv: list
    expect: frozenset = BAD
    files: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    fault: str = ""
    timing: bool = False

    @property
    def command(self) -> str:
        return self.id.split("/", 1)[0]

    @property
    def subprocess_only(self) -> bool:
        return bool(self.env or self.fault or any(isinstance(a, bytes) for a in self.argv))

    def known(self) -> str | None:
        return next((why for key, why in KNOWN.items() if self.id.startswith(key)), None)

    def reproducer(self, folder: str = "DIR") -> str:
        """A shell line that re-runs the case (its files under ``folder``)."""
        import shlex
        env = " ".join(f"{k}={shlex.quote(v.replace('{dir}', folder))}"
                       for k, v in self.env.items())
        args = " ".join(shlex.quote(_short(_fill(a, folder, "BASE")) if isinstance(a, str)
                                    else repr(a)) for a in self.argv)
        fault = f"  # fault {self.fault}" if self.fault else ""
        return f"{env + ' ' if env else ''}auvctl {args}{fault}"


@dataclass
class Outcome:
    case: Case
    code: int | None
    stdout: str
    stderr: str
    seconds: float
    klass: str = "ok"
    detail: str = ""


def _short(arg: str, most: int = 120) -> str:
    """``arg``, or its head and length when longer than ``most`` (huge fuzzed values)."""
    return arg if len(arg) <= most else f"{arg[:40]}...<{len(arg)} chars>"


def _fill(text: str, folder: str, base: str) -> str:
    return text.replace("{dir}", folder).replace("{base}", base)


# -------------------------------------------------------------------------------- classify

def classify(case: Case, code: int | None, out: str, err: str) -> tuple:
    """(class, detail) of one outcome against the contract (see the module docstring)."""
    if code is None:
        return "timeout", ""
    if "Traceback (most recent call last)" in err + out:
        return "traceback", _first_lines(err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if any(INTERNAL_RE.match(ln) for ln in lines):
        return "internal", next(ln for ln in lines if INTERNAL_RE.match(ln))
    if code not in case.expect:
        return "wrong-exit", f"exit {code}, allowed {sorted(case.expect)}: {_first_lines(err)}"
    if "--json" in case.argv and out.strip():
        try:
            json.loads(out)
        except ValueError as exc:
            return "bad-json", f"stdout is not one JSON document ({exc})"
    if code == 0:
        if "--help" in case.argv and "'option_strings'" in out:
            return "bad-help", "a help text shows argparse's internals (a bare % in it)"
        return "ok", ""
    errors = [ln for ln in lines if ERROR_RE.match(ln)]
    if not errors and code == 1 and case.command in VERDICT_COMMANDS:
        return "ok", ""                 # "the certificate does not hold": a result on stdout
    if not errors:
        return "bad-shape", _first_lines(err)
    if len(errors) != 1 or lines[-1] != errors[0]:
        return "multi-line", _first_lines(err)
    if any(not INFO_RE.match(ln) for ln in lines[:-1]):
        return "multi-line", _first_lines(err)
    want = {2: "error", 130: "interrupted"}.get(code)
    if want and f": {want}" not in errors[0]:
        return "bad-shape", errors[0]
    return "ok", ""


def _first_lines(text: str, n: int = 3) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return " | ".join(ln[:300] for ln in lines[:n]) + (" | ..." if len(lines) > n else "")


# ---------------------------------------------------------------------------- base folders

class Base:
    """Real run folders the damaged-file cases copy, built once in ``root`` (in-process):
    ``run`` (simulate ISMC, 2 s, --out) and ``larc`` (simulate LARC, one learning trial,
    --full, so that its feedforward is a valid --ilc-init for the cheap run)."""

    def __init__(self, root) -> None:
        self.root = Path(root)
        self._built = False

    def build(self) -> Path:
        if self._built:
            return self.root
        from auvctl.cli import main
        self.root.mkdir(parents=True, exist_ok=True)
        for name, extra in (("run", []), ("larc", [*LEARNING, "--full"])):
            if (self.root / name / "timeseries.nc").is_file():
                continue
            with contextlib.redirect_stderr(io.StringIO()) as err, \
                    contextlib.redirect_stdout(io.StringIO()):
                code = main(["simulate", *CHEAP["simulate"], *extra,
                             "--out", str(self.root / name)])
            if code != 0:
                raise RuntimeError(f"base folder {name}: exit {code}: {err.getvalue()}")
        self._built = True
        return self.root


# ------------------------------------------------------------------------------ file pools

def _json(obj) -> bytes:
    return json.dumps(obj).encode()


JSON_POOL = {       # name -> content of a JSON file that no JSON-reading flag accepts
    "empty": b"",
    "blank": b"  \n",
    "truncated": b'{"kinematics": {"k1": 4.0, ',
    "deep-list": b"[" * 100_000,
    "deep-object": b'{"a":' * 30_000,
    "null": b"null",
    "list": b"[1, 2, 3]",
    "string": b'"gains"',
    "number": b"42",
    "true": b"true",
    "nan-top": b"NaN",
    "non-utf8": b'\xff\xfe{"k": 1}',
    "bom": b'\xef\xbb\xbf{}',
    "random-bytes": None,           # drawn per case
    "huge-int": b'{"k1": 1' + b"0" * 5000 + b"}",
    "nul": b'{"a": 1}\x00',
}
# leaf values no field accepts
BAD_LEAVES = [None, "x", "", [], {}, True, float("nan"), float("inf"), -float("inf"),
              [1, 2], {"a": 1}, "1e400", 1e308 * 10]


def _leaf_paths(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaf_paths(v, (*path, k))
    elif isinstance(obj, list) and obj and not all(isinstance(x, (int, float)) for x in obj):
        for i, v in enumerate(obj):
            yield from _leaf_paths(v, (*path, i))
    else:
        yield path


def _set(obj, path, value):
    obj = json.loads(json.dumps(obj))
    if not path:
        return value
    cur = obj
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return obj


VALID_GAINS = {"vehicle": "paper",
               "kinematics": {"k1": 4.0, "k2": 8.0, "k3": 8.0, "delta_y": 1.0, "delta_z": 1.0},
               "diarc": {"k": [2.0, 90.0, 12.5], "eps": [3000.0, 3000.0, 3000.0],
                         "tau_f": 0.2, "adapt": True},
               "ismc": {"k": [2.0, 90.0, 12.5], "lam": 0.1}}
VALID_VEHICLE = {"m11": 215.0, "m22": 265.0, "m33": 265.0, "m55": 80.0, "m66": 80.0,
                 "Xu": 70.0, "Nr": 50.0, "restoring": 36.26}
VALID_DESIGN = {"kind": "auvctl.design", "law": "model", "scenario": "helical-d1",
                "base": "diarc", "L": "0.5·Ĉ⁻¹(jω)", "gain": 0.5, "cutoff_hz": 0.1, "order": 2,
                "margin": 0.1, "sup": 0.9, "holds": True, "certificate": {"dt": 0.04}}

# Python files: name -> (source, allowed exit codes); {def} is the function's signature
PY_POOL = {
    "syntax-error": ("def f(:\n", BAD),
    "raises-on-import": ("raise RuntimeError('boom at import')\n", BAD),
    "exit-on-import": ("import sys\nsys.exit(0)\n", BAD),
    "exit3-on-import": ("import sys\nsys.exit('bye')\n", BAD),
    "ctrl-c-on-import": ("raise KeyboardInterrupt\n", frozenset({130})),
    "empty": ("", BAD),
    "not-callable": ("{name} = 3\n", BAD),
    "other-name": ("def other{sig}:\n    return 0\n", BAD),
    "raises": ("def {name}{sig}:\n    raise ValueError('bad value inside')\n", BAD),
    "type-error": ("def {name}{sig}:\n    return 1 + 'a'\n", BAD),
    "exits": ("import sys\n\n\ndef {name}{sig}:\n    sys.exit(0)\n", BAD),
    "ctrl-c": ("def {name}{sig}:\n    raise KeyboardInterrupt\n", frozenset({130})),
    "recursion": ("def {name}{sig}:\n    return {name}{call}\n", BAD),
    "returns-none": ("def {name}{sig}:\n    return None\n", BAD),
    "returns-str": ("def {name}{sig}:\n    return 'abc'\n", BAD),
    "wrong-arity": ("def {name}():\n    return 0\n", BAD),
    "numpy-on-symbol": ("import numpy as np\n\n\ndef {name}{sig}:\n"
                        "    return np.interp(t, [0, 1], [0, 1])\n", BAD),
    "non-utf8": (b"# \xff\xfe\ndef {name}{sig}:\n    return 0\n", BAD),
    "null-byte": (b"def {name}{sig}:\x00\n    return 0\n", BAD),
}
SIGS = {"trajectory": ("traj", "(t)", "(t)"), "disturbance": ("dist", "(t, nu, params)",
                                                              "(t, nu, params)"),
        "ilc_method": ("Law", "(self)", "()"), "model": ("Model", "(self)", "()")}
# kind-specific bad returns
PY_KIND = {
    "trajectory": {"short-tuple": ("def traj(t):\n    return (t, t)\n", BAD),
                   "nan": ("def traj(t):\n    return (t, float('nan'), 5.0)\n",
                           frozenset({1, 2})),
                   "if-on-symbol": ("def traj(t):\n    return (t, 0.0, 5.0) if t > 3 else "
                                    "(0.0, 0.0, 5.0)\n", BAD)},
    "disturbance": {"short-tuple": ("def dist(t, nu, params):\n    return (0.0, 0.0)\n", BAD),
                    "strings": ("def dist(t, nu, params):\n    return ('a',) * 5\n", BAD),
                    "nan": ("def dist(t, nu, params):\n    return (float('nan'),) * 5\n",
                            frozenset({1, 2}))},
    "model": {"no-vehicle": ("class Model:\n    pass\n", BAD),
              "forces-raise": ("from auvctl.vehicles.paper import PaperAUV\n\n\n"
                               "class Model(PaperAUV):\n    name = 'm'\n\n"
                               "    def forces(self, s, p):\n        raise ValueError('x')\n",
                               BAD),
              "forces-none": ("from auvctl.vehicles.paper import PaperAUV\n\n\n"
                              "class Model(PaperAUV):\n    name = 'm'\n\n"
                              "    def forces(self, s, p):\n        return None\n", BAD),
              "bad-parameters": ("from auvctl.vehicles.paper import PaperAUV\n\n\n"
                                 "class Model(PaperAUV):\n    name = 'm'\n"
                                 "    parameters = (1, 2)\n", BAD),
              "forces-ctrl-c": ("from auvctl.vehicles.paper import PaperAUV\n\n\n"
                                "class Model(PaperAUV):\n    name = 'm'\n\n"
                                "    def forces(self, s, p):\n        raise KeyboardInterrupt\n",
                                frozenset({130}))},
    "ilc_method": {"not-a-law": ("class Law:\n    pass\n", BAD),
                   "init-raises": ("import dataclasses\n\nfrom auvctl.learning import "
                                   "LearningLaw\n\n\n@dataclasses.dataclass\n"
                                   "class Law(LearningLaw):\n    def __post_init__(self):\n"
                                   "        raise ValueError('no')\n", BAD),
                   "plain-dataclass": ("import dataclasses\n\n\n@dataclasses.dataclass\n"
                                       "class Law:\n    gain: float = 1.0\n", BAD)},
}


def _random_bytes(rng: random.Random, n: int | None = None) -> bytes:
    return bytes(rng.getrandbits(8) for _ in range(n or rng.randint(1, 4096)))


# ---------------------------------------------------------------------------- netCDF files

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


def _write_nc(path: Path, build) -> None:
    import netCDF4
    with netCDF4.Dataset(path, "w") as nc:
        build(nc)


def _foreign(nc) -> None:                           # another program's netCDF file
    nc.createDimension("x", 4)
    nc.createVariable("temperature", "f8", ("x",))[:] = [1.0, 2.0, 3.0, 4.0]
    nc.title = "not auvctl"


def _feedforward_no_attrs(nc) -> None:              # the names --ilc-init looks for, no attrs
    nc.createDimension("controller", 1)
    nc.createDimension("time", 3)
    nc.createDimension("axis", 3)
    v = nc.createVariable("controller", str, ("controller",))
    v[0] = "larc"
    nc.createVariable("ilc_feedforward", "f8", ("controller", "time", "axis"))[:] = 0.0


def _feedforward_list_attr(nc) -> None:
    _feedforward_no_attrs(nc)
    nc.learning_json = "[1, 2]"


def _feedforward_nan(nc) -> None:
    _feedforward_no_attrs(nc)
    nc["ilc_feedforward"][:] = float("nan")
    nc.learning_json = "{}"


def _auvctl_format_only(nc) -> None:                # the format attribute, nothing else
    from auvctl import files
    nc.format = files.LAYOUT_FORMAT


def _copy_nc(src: Path, dst: Path, **attrs) -> None:
    shutil.copyfile(src, dst)
    if attrs:
        import netCDF4
        with netCDF4.Dataset(dst, "a") as nc:
            for k, v in attrs.items():
                if v is None:
                    nc.delncattr(k)
                else:
                    nc.setncattr(k, v)


def _truncate(src: Path, dst: Path, rng: random.Random) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[:rng.randint(1, len(data) - 1)])


def _flip(src: Path, dst: Path, rng: random.Random) -> None:
    data = bytearray(src.read_bytes())
    for _ in range(rng.randint(1, 64)):
        data[rng.randrange(len(data))] = rng.getrandbits(8)
    dst.write_bytes(bytes(data))


def nc_variants(rng: random.Random) -> dict:
    """name -> (creator(path, base), exit codes): damaged, foreign or half-valid netCDF files
    that a reader of auvctl time series must refuse in one line."""
    seed = rng.getrandbits(32)

    def r():
        return random.Random(seed)

    def real(base):
        return Path(base.build()) / "larc" / "timeseries.nc"

    return {
        "empty": (lambda p, b: p.write_bytes(b""), BAD),
        "random": (lambda p, b: p.write_bytes(_random_bytes(r())), BAD),
        "hdf5-magic-junk": (lambda p, b: p.write_bytes(HDF5_MAGIC + _random_bytes(r())), BAD),
        "truncated": (lambda p, b: _truncate(real(b), p, r()), BAD),
        "bytes-flipped": (lambda p, b: _flip(real(b), p, r()), frozenset({0, 2})),
        "foreign": (lambda p, b: _write_nc(p, _foreign), BAD),
        "ff-no-attrs": (lambda p, b: _write_nc(p, _feedforward_no_attrs), BAD),
        "ff-list-attr": (lambda p, b: _write_nc(p, _feedforward_list_attr), BAD),
        "ff-nan": (lambda p, b: _write_nc(p, _feedforward_nan), BAD),
        "format-only": (lambda p, b: _write_nc(p, _auvctl_format_only), BAD),
        "scenario-junk": (lambda p, b: _copy_nc(real(b), p, scenario_json="{"), BAD),
        "scenario-list": (lambda p, b: _copy_nc(real(b), p, scenario_json="[1]"), BAD),
        "learning-junk": (lambda p, b: _copy_nc(real(b), p, learning_json="{x"), BAD),
        "learning-list": (lambda p, b: _copy_nc(real(b), p, learning_json="[]"), BAD),
        "theta-junk": (lambda p, b: _copy_nc(real(b), p, theta_json='{"names": 3}'), BAD),
        "log-every-text": (lambda p, b: _copy_nc(real(b), p, log_every="x"), BAD),
        "no-format": (lambda p, b: _copy_nc(real(b), p, format=None), BAD),
        "valid": (lambda p, b: _copy_nc(real(b), p), OK),
        "ismc-run": (lambda p, b: _copy_nc(Path(b.build()) / "run" / "timeseries.nc", p),
                     BAD),
    }


# ------------------------------------------------------------------------------ generators

NUMBER_FLAGS = {     # command -> {flag: kind}; kind: pos (> 0), nonneg, int, int1 (>= 1)
    "simulate": {"--duration": "pos", "--dt": "pos", "--seed": "nonneg-int",
                 "--iterations": "int1", "--ilc-cutoff": "pos", "--startup-time": "pos",
                 "--log-dt": "pos"},
    "montecarlo": {"--duration": "pos", "--dt": "pos", "--runs": "int1", "--seed": "nonneg-int",
                   "--workers": "int1", "--iterations": "int1", "--ilc-cutoff": "pos",
                   "--startup-time": "pos"},
    "ilc-check": {"--dt": "pos", "--seed": "nonneg-int", "--ilc-cutoff": "pos"},
    "ilc-design": {"--dt": "pos", "--seed": "nonneg-int", "--margin": "unit"},
    "plot": {"--dpi": "dpi"},
}
ANY_BAD = ["", " ", "nan", "NaN", "inf", "-inf", "+inf", "1e400", "-1e400", "abc", "1,5",
           "0x10", "1e", "--", "None", "true", "½", "²", "٣٫٥x", "1 2", "\u00a0", "9" * 5000,
           "1e-400x", "🐟"]
KIND_BAD = {"pos": ["0", "-1", "-0.0", "1e300", "1e-300", "-1e-9", "5e-324"],
            "nonneg-int": ["-1", "1.5", "2.0", "1e3", "-0"],
            "int1": ["0", "-1", "1.5", "2.0", "1e3", "9" * 30],
            "unit": ["1", "-0.1", "1.0", "2"],
            "dpi": ["0", "5", "601", "-1", "1e3", "99999999999999999999"]}
KIND_MAYBE = {"pos": [" 2 ", "２", "+2", "2e0", "1_0"], "nonneg-int": [" 3 ", "３", "+3", "1_0"],
              "int1": [" 1 ", "１", "+1"], "unit": [" 0.2 ", "０.２"], "dpi": [" 50 ", "٥٠"]}

VECTOR_FLAGS = {"simulate": ["--initial", "--ilc-gains", "--ilc-window"],
                "montecarlo": ["--ilc-gains", "--ilc-window"], "ilc-check": ["--ilc-gains"]}
VECTOR_BAD = {"--initial": ["1,2", "1,2,3,4", "a,b,c", "nan,0,0", "0,inf,0", "1e400,0,0",
                            "", ",,", "1;2;3", "1 2 3", "(1,2,3)"],
              "--ilc-gains": ["0,0,0", "2,2,2", "-1,0.5,0.5", "nan,0.5,0.5", "0.5,0.5",
                              "0.5,0.5,0.5,0.5", "a,b,c", "", "inf,0.5,0.5"],
              "--ilc-window": ["5,1", "-1,2", "nan,1", "1", "1,2,3", "a,b", "", "1e400,1e401"]}

CHOICE_FLAGS = {
    "simulate": ["--trajectory", "--disturbance", "--controller", "--deviation", "--sim-path",
                 "--base", "--ilc-method", "--model"],
    "montecarlo": ["--trajectory", "--disturbance", "--controller", "--sim-path", "--base",
                   "--ilc-method", "--scheduler", "--model"],
    "ilc-check": ["--trajectory", "--disturbance", "--deviation", "--base", "--model"],
    "ilc-design": ["--trajectory", "--disturbance", "--deviation", "--base", "--model"],
    "reproduce": ["--controller", "--cases"],
    "regressors": ["--model", "--format"],
}
CHOICE_BAD = ["", " ", "bogus", "ISMC,", ",", "ismc,,diarc", "none,none", "héliçal", "🐟",
              "x" * 10_000, "-", "FILE.py", "nofile.py:f", "{dir}:f", ":f", "a.py:", "a.py:1x",
              "/dev/null:f", "{dir}/missing.py:f", "paper.py", "../..", "\t"]
CHOICE_SPECIFIC = {"--controller": ["larc,larc", "diarc,ismc,foo", "LARC-1"],
                   "--cases": ["all,combined-d1", "combined-d3", "ALL", "combined-d1,,"],
                   "--scheduler": ["localhost:8786", "tcp:/x", "8786"],
                   "--deviation": ["Paper", "random,paper"],
                   "--sim-path": ["VM", "compiled,vm", "c"],
                   "--base": ["larc", "DIARC"],
                   "--format": ["TEXT", "yaml"],
                   "--ilc-method": ["serial,model", "Serial", "robust:"]}

JSON_FLAGS = {"simulate": ["--gains", "--vehicle", "--ilc-design", "--config"],
              "montecarlo": ["--gains", "--vehicle", "--ilc-design"],
              "ilc-check": ["--gains", "--vehicle"], "ilc-design": ["--gains", "--vehicle"]}
PY_FLAGS = {"simulate": ["--trajectory", "--disturbance", "--model", "--ilc-method"],
            "montecarlo": ["--trajectory", "--disturbance", "--model", "--ilc-method"],
            "ilc-check": ["--trajectory", "--disturbance", "--model"],
            "ilc-design": ["--trajectory", "--disturbance", "--model"],
            "regressors": ["--model"]}


def _base_argv(command: str, flag: str = "") -> list:
    argv = [command] if command != "auvctl" else []
    argv += CHEAP.get(command, [])
    if flag in ("--ilc-method", "--ilc-design", "--iterations"):    # used by a learner only
        argv += LEARNING
    return argv


def _with(argv: list, flag: str, value, rng: random.Random) -> list:
    """``argv`` + the flag and its value (``--flag=value`` or two words, drawn)."""
    if isinstance(value, str) and (rng.random() < 0.5 or value.startswith("-")):
        return [*argv, f"{flag}={value}"]
    return [*argv, flag, value]


def _copy_run(path: Path, base: Base) -> None:
    shutil.copytree(base.build() / "run", path)


def gen_number(rng, command, n):
    flag, kind = rng.choice(sorted(NUMBER_FLAGS[command].items()))
    if rng.random() < 0.15 and command not in ("ilc-check", "ilc-design"):   # those two
        value, expect = rng.choice(KIND_MAYBE[kind]), MAYBE     # would compute for a minute
    else:
        value, expect = rng.choice(ANY_BAD + KIND_BAD[kind]), BAD
        if flag == "--startup-time" and value in ("1e300", "1e-300", "5e-324"):
            expect = MAYBE          # finite and > 0: any length of blend is one
        if value == "-0":           # the seed 0; ilc-check/-design then give their verdict
            expect = frozenset({0, 1, 2})
    if command == "plot":                         # on a copy: a valid --dpi redraws it
        return Case(f"plot/number/{flag}/{value[:20]!r}/{n}",
                    ["plot", "{dir}/o", "--quiet", f"{flag}={value}"], expect,
                    {"o": _copy_run})
    return Case(f"{command}/number/{flag}/{value[:20]!r}/{n}",
                _with(_base_argv(command, flag), flag, value, rng), expect)


def gen_vector(rng, command, n):
    flag = rng.choice(VECTOR_FLAGS[command])
    value = rng.choice(VECTOR_BAD[flag])
    base = _base_argv(command) + (LEARNING if flag != "--initial" and command == "simulate"
                                  else [])
    # gains above 1 are accepted with a note (outside the paper's (0, 1]); ilc-check then
    # says whether the certificate holds (exit 0 or 1)
    expect = frozenset({0, 1}) if value == "2,2,2" else BAD
    return Case(f"{command}/vector/{flag}/{value!r}/{n}", _with(base, flag, value, rng),
                expect)


def gen_choice(rng, command, n):
    flag = rng.choice(CHOICE_FLAGS[command])
    value = rng.choice(CHOICE_BAD + CHOICE_SPECIFIC.get(flag, []))
    argv = _with(_base_argv(command, flag), flag, value, rng)
    return Case(f"{command}/choice/{flag}/{value[:24]!r}/{n}", argv, BAD)


def gen_json(rng, command, n):
    flag = rng.choice(JSON_FLAGS[command])
    name = f"f{n}.json"
    valid = {"--gains": VALID_GAINS, "--vehicle": VALID_VEHICLE,
             "--ilc-design": VALID_DESIGN}.get(flag)
    expect = BAD
    if flag == "--config" or rng.random() < 0.5 or valid is None:
        what = rng.choice(sorted(JSON_POOL))
        content = JSON_POOL[what] if JSON_POOL[what] is not None else _random_bytes(rng)
        if flag == "--config" and rng.random() < 0.5:
            return _config_case(rng, n)
    else:                                         # a valid document with one bad value
        paths = list(_leaf_paths(valid))
        path = rng.choice(paths) if rng.random() < 0.7 else (rng.choice(sorted(valid)),)
        leaf = rng.choice(BAD_LEAVES)
        what = f"leaf:{'.'.join(map(str, path))}={leaf!r}"
        content = json.dumps(_set(valid, path, leaf)).encode()
        expect = _leaf_expect(flag, path, leaf)
    base = ["simulate", "--quiet"] if flag == "--config" else _base_argv(command, flag)
    argv = _with(base, flag, "{dir}/" + name, rng)
    return Case(f"{command}/json/{flag}/{what}/{n}", argv, expect, {name: content})


# design.json keys that configure the law (the others are notes: any value is read or
# ignored); a null "vehicle" of a gains file means "not said"
DESIGN_KEYS = ("gain", "cutoff_hz", "order", "base", "law")


def _leaf_expect(flag: str, path: tuple, leaf) -> frozenset:
    if flag == "--ilc-design" and path[0] not in DESIGN_KEYS:
        return MAYBE
    if flag == "--gains" and path == ("vehicle",) and leaf is None:
        return MAYBE
    return BAD


def _config_case(rng, n):
    """A run's real config.json with one bad leaf in its spec, or a flag added to it."""
    seed = rng.getrandbits(32)

    def make(path: Path, base: Base):
        r = random.Random(seed)
        cfg = json.loads((base.build() / "run" / "config.json").read_text())
        key = r.choice(sorted(cfg["spec"]))
        cfg["spec"][key] = r.choice(BAD_LEAVES)
        path.write_text(json.dumps(cfg))

    if rng.random() < 0.3:
        extra = rng.choice([["--duration", "3"], ["--controller", "diarc"], ["--strict"]])
        return Case(f"simulate/config/extra-flag/{extra[0]}/{n}",
                    ["simulate", "--config", "{base}/run/config.json", *extra], BAD)
    return Case(f"simulate/config/bad-spec-leaf/{n}",
                ["simulate", "--config", "{dir}/config.json", "--quiet"], MAYBE,
                {"config.json": make})


MODULE_LEVEL = ("syntax-error", "raises-on-import", "exit-on-import", "exit3-on-import",
                "ctrl-c-on-import", "empty", "not-callable", "other-name", "non-utf8",
                "null-byte")


def gen_python(rng, command, n):
    """A user file (trajectory, disturbance, model or learning law) that fails: at import,
    by a missing or wrong name, or (functions) when called on the CasADi symbols."""
    flag = rng.choice(PY_FLAGS[command])
    kind = flag[2:].replace("-", "_")
    names = MODULE_LEVEL if kind in ("model", "ilc_method") else tuple(PY_POOL)
    pool = {**{k: PY_POOL[k] for k in names}, **PY_KIND.get(kind, {})}
    what = rng.choice(sorted(pool))
    source, expect = pool[what]
    name, sig, call = SIGS[kind]
    if isinstance(source, bytes):
        source = source.replace(b"{name}", name.encode()).replace(b"{sig}", sig.encode())
    else:
        source = source.format(name=name, sig=sig, call=call)
    fname = f"user{n}.py"
    value = "{dir}/" + fname + ("" if kind == "model" else f":{name}")
    return Case(f"{command}/python/{flag}/{what}/{n}",
                _with(_base_argv(command, flag), flag, value, rng), expect, {fname: source})


# damaged parts of a time series that --ilc-init does not read (it reads the feedforward)
INIT_IGNORES = ("scenario-junk", "scenario-list", "theta-junk", "log-every-text",
                "no-format", "bytes-flipped")


def gen_netcdf(rng, command, n):
    variants = nc_variants(rng)
    what = rng.choice(sorted(variants))
    make, expect = variants[what]
    if command == "simulate":                     # --ilc-init FILE or DIR
        if what in INIT_IGNORES:
            expect = MAYBE
        as_dir = rng.random() < 0.5
        name = "init/timeseries.nc" if as_dir else "init.nc"
        value = "{dir}/init" if as_dir else "{dir}/init.nc"
        return Case(f"simulate/netcdf/--ilc-init/{what}/{n}",
                    _with(_base_argv(command) + LEARNING, "--ilc-init", value, rng),
                    expect, {name: make})
    # plot: a real run folder (config.json and all) whose timeseries.nc is damaged, at the
    # top or as a case folder, or a damaged certificate beside a real time series
    target = rng.choice(["timeseries.nc", "case/timeseries.nc", "ilc_certificate.nc"])
    if what in ("valid", "ismc-run"):            # a real time series: drawn, unless it is
        expect = BAD if target == "ilc_certificate.nc" else OK      # read as a certificate
    home = {"timeseries.nc": "d", "case/timeseries.nc": "d/case",
            "ilc_certificate.nc": "d"}[target]
    files = {home: _copy_run, f"d/{target}": make}
    return Case(f"plot/netcdf/{target}/{what}/{n}", ["plot", "{dir}/d", "--quiet"], expect,
                files)


MC_JSON = {"kind": "auvctl.montecarlo"}


def gen_plot_folder(rng, command, n):
    """plot on folders that are not (or no longer) auvctl output folders."""
    what = rng.choice(["missing", "a-file", "empty-dir", "mc-json-bad", "mc-no-csv",
                       "mc-csv-junk", "old-npz", "config-junk", "metrics-junk", "real-copy",
                       "dir-is-symlink-loop", "timeseries-is-dir", "no-config"])
    files, expect, target = {}, BAD, "{dir}/d"

    copy_run = _copy_run
    if what == "missing":
        target = "{dir}/nope"
    elif what == "a-file":
        files["d"] = b"not a folder"
    elif what == "empty-dir":
        files["d/"] = None
    elif what == "mc-json-bad":
        c = rng.choice(sorted(JSON_POOL))
        files["d/montecarlo.json"] = JSON_POOL[c] if JSON_POOL[c] is not None \
            else _random_bytes(rng)
        files["d/montecarlo_samples.csv"] = b"sample,controller,total_mae\n0,ismc,1.0\n"
        what += f":{c}"
    elif what == "mc-no-csv":                     # incomplete (plot --help): nothing to
        files["d/montecarlo.json"] = _json({"runs": 1, "controllers": ["ismc"]})   # redraw
        expect = frozenset({1})
    elif what == "mc-csv-junk":
        files["d/montecarlo.json"] = _json({"runs": 1, "controllers": ["ismc"], "seed": 0})
        files["d/montecarlo_samples.csv"] = _random_bytes(rng, 200)
    elif what == "old-npz":
        files["d/ismc.npz"] = b"PK\x03\x04junk"
    elif what in ("config-junk", "metrics-junk", "real-copy"):
        files["d"] = copy_run
        expect = OK
        if what != "real-copy":
            name = "config.json" if what == "config-junk" else "metrics.json"
            files[f"d/{name}"] = JSON_POOL[rng.choice(["deep-list", "truncated", "null"])]
    elif what == "dir-is-symlink-loop":
        files["d/"] = None
        files["d/loop"] = lambda p, b: os.symlink(p, p)
    elif what == "timeseries-is-dir":
        files["d/timeseries.nc/"] = None
    elif what == "no-config":                     # a run folder that lost its config.json
        files["d"] = copy_run
        files["d/config.json"] = lambda p, b: p.unlink()
        expect = frozenset({1})                   # incomplete: nothing to redraw, exit 1
    return Case(f"plot/folder/{what}/{n}", ["plot", target, "--quiet"], expect, files)


def gen_out(rng, command, n):
    """A bad --out: empty, a file, under a file, not creatable, too long a name; or, for
    simulate, a write that fails half-way (a file-size limit): exit 1 in one line."""
    what = rng.choice(["empty", "space", "file", "under-file", "proc", "long-name", "dev-null",
                       "fsize", "fsize", "plot-fsize"])
    if command == "plot":
        what = "plot-fsize"
    elif command != "simulate" and what in ("proc", "long-name", "fsize", "plot-fsize"):
        what = rng.choice(["empty", "space", "file", "under-file", "dev-null"])   # the
        # others pass the up-front check, so the whole (slow) computation would run first
    files, fault, expect = {}, "", BAD
    argv = _base_argv(command)
    out = {"empty": "", "space": " ", "file": "{dir}/f", "under-file": "{dir}/f/sub",
           "proc": "/proc/auvctl-fuzz/x", "long-name": "{dir}/" + "n" * 300,
           "dev-null": "/dev/null", "fsize": "{dir}/o", "plot-fsize": "{dir}/o"}[what]
    if what in ("file", "under-file"):
        files["f"] = b"a file"
    if what in ("proc", "long-name"):
        expect = frozenset({1, 2})
    if what == "fsize":
        limit = rng.choice([0, 4096, 20_000, 70_000, 120_000])
        fault, expect = f"fsize:{limit}", frozenset({1})
        what += f":{limit}"
    if what == "plot-fsize":                      # plot writes its PNGs into a copied folder
        files["o"] = _copy_run
        limit = rng.choice([0, 20_000, 70_000])
        return Case(f"plot/out/fsize:{limit}/{n}", ["plot", "{dir}/o", "--quiet"],
                    frozenset({1}), files, fault=f"fsize:{limit}")
    return Case(f"{command}/out/{what}/{n}", _with(argv, "--out", out, rng), expect, files,
                fault=fault)


def gen_argv(rng, command, n):
    """Malformed command lines: unknown flags, missing values, stray words, huge values."""
    base = _base_argv(command)
    flags = sorted(set(NUMBER_FLAGS.get(command, {})) | set(CHOICE_FLAGS.get(command, []))
                   | set(JSON_FLAGS.get(command, []))) or ["--json"]
    what = rng.choice(["unknown-flag", "missing-value", "stray-word", "huge-value",
                       "not-utf8", "double-dash", "prefix-flag", "unicode-flag"])
    if what == "unknown-flag":
        argv = [*base, rng.choice(["--bogus", "--dt2", "-x", "--duration-s", "--джейсон"])]
    elif what == "missing-value":
        flag = rng.choice([f for f in flags if f != "--json"] or ["--bogus"])
        argv = [*base, flag]
    elif what == "stray-word":
        argv = [*base, rng.choice(["extra", "1", "-"])]
    elif what == "huge-value":
        flag = rng.choice([f for f in flags if f != "--json"] or ["--bogus"])
        argv = [*base, f"{flag}={'9' * rng.choice([10_000, 100_000])}"]
    elif what == "not-utf8":
        flag = rng.choice([f for f in flags if f != "--json"] or ["--bogus"])
        argv = [*base, flag, b"\xff\xfe-" + _random_bytes(rng, 8).replace(b"\x00", b"x")]
    elif what == "double-dash":
        argv = [*base, "--", "--json"]
    elif what == "prefix-flag":                  # an abbreviation argparse cannot resolve
        argv = [*base, rng.choice(["--s", "--i", "--st"]), "1"]
    else:
        argv = [*base, "—duration", "2"]             # an em dash, as pasted from a document
    if command == "auvctl" and what in ("missing-value", "huge-value", "not-utf8"):
        argv = [rng.choice(["simulat", "SIMULATE", "", " ", "help", "--dt"])]
    return Case(f"{command}/argv/{what}/{n}", argv, BAD)


def gen_cache(rng, command, n):
    """auvctl cache under a bad or odd AUVCTL_CACHE_DIR."""
    what = rng.choice(["file", "world-writable", "other-owner", "missing", "junk-files",
                       "so-is-dir", "manifest-junk", "symlink-loop", "bad-action"])
    action = rng.choice(["info", "clear", "info --json"]).split()
    env, files, expect = {"AUVCTL_CACHE_DIR": "{dir}/cache"}, {}, BAD
    if what == "file":
        files["cache"] = b"x"
    elif what == "world-writable":
        files["cache/"] = None
        files["cache/.mode"] = lambda p, b: os.chmod(p.parent, 0o777)
    elif what == "other-owner":
        files["cache/"] = None
        files["cache/.own"] = lambda p, b: os.chown(p.parent, 65534, 65534) \
            if os.geteuid() == 0 else None
        expect = BAD if os.geteuid() == 0 else OK
    elif what == "missing":
        expect = OK
    elif what == "junk-files":
        expect = OK
        files["cache/loop_abc.so"] = _random_bytes(rng, 100)
        files["cache/loop_abc.json"] = _random_bytes(rng, 50)
        files["cache/x.lock"] = b""
    elif what == "so-is-dir":
        expect = OK
        files["cache/loop_abc.so/"] = None
    elif what == "manifest-junk":
        expect = OK
        junk = rng.choice(["deep-list", "null", "list", "truncated", "huge-int"])
        files["cache/loop_abc.so"] = b"\x7fELF junk"
        files["cache/loop_abc.json"] = JSON_POOL[junk]
        what += f":{junk}"
    elif what == "symlink-loop":
        expect = OK
        files["cache/"] = None
        files["cache/loop_abc.so"] = lambda p, b: os.symlink(p, p)
    else:
        action = [rng.choice(["", "INFO", "info clear", "--json"])]
        action = [a for a in action if a]
    return Case(f"cache/env/{what}/{' '.join(action)}/{n}", ["cache", *action], expect, files,
                env=env)


def gen_success(rng, command, n):
    """Inputs that must succeed: help, version, cheap valid runs (with --json: one JSON
    document on stdout)."""
    if command == "auvctl":
        return Case(f"auvctl/success/{rng.choice(['--version', '--help'])}/{n}",
                    [rng.choice(["--version", "--help"])], OK)
    if command in ("simulate", "montecarlo", "regressors", "cache", "plot") \
            and rng.random() < 0.6:
        argv = {"simulate": _base_argv("simulate") + ["--json"],
                "montecarlo": _base_argv("montecarlo") + ["--json"],
                "regressors": ["regressors", "--format", rng.choice(["json", "text",
                                                                     "latex"])],
                "cache": ["cache", "info", "--json"],
                "plot": ["plot", "{dir}/o", "--quiet"]}[command]
        files = {"o": _copy_run} if command == "plot" else {}
        env = {"AUVCTL_CACHE_DIR": "{dir}/cache"} if command == "cache" else {}
        return Case(f"{command}/success/run/{n}", argv, OK, files, env=env)
    return Case(f"{command}/success/--help/{n}", [command, "--help"], OK)


def gen_sigint(rng, command, n):
    """Ctrl-C during a run (once a user disturbance has been called, so the run has
    started): exit 130 and one line. With ``timing``: at a drawn moment of start-up."""
    if rng.random() < 0.5:
        delay = round(rng.uniform(0.05, 1.5), 2)
        return Case(f"{command}/sigint/startup/{n}",
                    [*_base_argv("simulate"), "--duration", "300"],
                    frozenset({130}), fault=f"sigint:{delay}", timing=True)
    source = ("import pathlib\n\nMARK = pathlib.Path(__file__).with_suffix('.started')\n\n\n"
              "def dist(t, nu, params):\n    MARK.touch()\n"
              "    return (0.0, 0.0, 0.0, 0.0, 0.0)\n")
    return Case(f"simulate/sigint/running/{n}",
                [*_base_argv("simulate"), "--duration", "4000", "--dt", "0.01",
                 "--disturbance", "{dir}/d.py:dist"], frozenset({130}), {"d.py": source},
                fault="sigint:d.started")


GENERATORS = {     # command -> (generator, weight)
    "simulate": [(gen_number, 4), (gen_vector, 2), (gen_choice, 3), (gen_json, 4),
                 (gen_python, 4), (gen_netcdf, 3), (gen_out, 2), (gen_argv, 2),
                 (gen_success, 1), (gen_sigint, 1)],
    "montecarlo": [(gen_number, 3), (gen_vector, 1), (gen_choice, 2), (gen_json, 2),
                   (gen_python, 2), (gen_out, 1), (gen_argv, 1), (gen_success, 1)],
    "reproduce": [(gen_choice, 2), (gen_out, 1), (gen_argv, 1), (gen_success, 1)],
    "plot": [(gen_number, 1), (gen_netcdf, 4), (gen_plot_folder, 3), (gen_out, 1),
             (gen_argv, 1), (gen_success, 1)],
    "ilc-check": [(gen_number, 2), (gen_vector, 1), (gen_choice, 2), (gen_json, 2),
                  (gen_python, 2), (gen_out, 1), (gen_argv, 1), (gen_success, 1)],
    "ilc-design": [(gen_number, 2), (gen_choice, 2), (gen_json, 2), (gen_python, 2),
                   (gen_out, 1), (gen_argv, 1), (gen_success, 1)],
    "regressors": [(gen_choice, 2), (gen_python, 3), (gen_argv, 1), (gen_success, 1)],
    "bench": [(gen_argv, 2), (gen_success, 1)],
    "cache": [(gen_cache, 4), (gen_argv, 1), (gen_success, 1)],
    "auvctl": [(gen_argv, 2), (gen_success, 1)],
}
COMMAND_WEIGHTS = {"simulate": 8, "montecarlo": 3, "reproduce": 1, "plot": 4, "ilc-check": 2,
                   "ilc-design": 2, "regressors": 2, "bench": 1, "cache": 2, "auvctl": 1}


def generate(n: int, seed: int = 0, commands=None) -> list:
    """``n`` cases drawn from ``random.Random(seed)`` (the same list for the same arguments):
    every command first (round-robin) then by :data:`COMMAND_WEIGHTS`."""
    rng = random.Random(seed)
    names = [c for c in COMMAND_WEIGHTS if commands is None or c in commands]
    weights = [COMMAND_WEIGHTS[c] for c in names]
    cases = []
    for k in range(n):
        command = names[k] if k < len(names) else rng.choices(names, weights)[0]
        gens, w = zip(*GENERATORS[command], strict=True)
        gen = rng.choices(gens, w)[0]
        cases.append(gen(rng, command, k))
    return cases


# ----------------------------------------------------------------------------------- runner

# netCDF4/HDF5 is not thread-safe: one case's files at a time, and no file preparation
# while an in-process case (which reads and writes netCDF itself) runs
_FILES = threading.RLock()


def _prepare(case: Case, folder: Path, base: Base) -> None:
    with _FILES:
        _write_files(case, folder, base)


def _write_files(case: Case, folder: Path, base: Base) -> None:
    for name, content in case.files.items():
        path = folder / name.rstrip("/")
        path.parent.mkdir(parents=True, exist_ok=True)
        if content is None:
            path.mkdir(parents=True, exist_ok=True)
        elif callable(content):
            content(path, base)
        else:
            path.write_bytes(content.encode() if isinstance(content, str) else content)


def _argv(case: Case, folder: Path, base: Base) -> list:
    need_base = any(isinstance(a, str) and "{base}" in a for a in case.argv)
    root = str(base.build()) if need_base else ""
    return [_fill(a, str(folder), root) if isinstance(a, str) else a for a in case.argv]


def _limits(fault: str):
    if not fault.startswith("fsize:"):
        return None
    limit = int(fault.split(":", 1)[1])

    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def run_case(case: Case, workdir, base: Base, *, mode: str = "subprocess",
             timeout: float = 120.0) -> Outcome:
    """Run ``case`` in a fresh folder under ``workdir`` and classify it.

    Parameters
    ----------
    case : Case
    workdir : path
        Parent of the case's folder (created, left in place for a look afterwards).
    base : Base
        The real run folders that damaged-file cases copy.
    mode : {"subprocess", "inprocess"}
        ``inprocess`` calls ``auvctl.cli.main`` here (faster; not for cases with a fault,
        an environment or a non-UTF-8 argument, which always run in a subprocess).
    timeout : float
        Seconds before a subprocess is killed (class ``timeout``).
    """
    folder = Path(workdir) / re.sub(r"[^\w.-]+", "_", case.id)[:120]
    if folder.exists():
        _rmtree(folder)
    folder.mkdir(parents=True)
    _prepare(case, folder, base)
    argv = _argv(case, folder, base)
    t0 = time.perf_counter()
    if mode == "inprocess" and not case.subprocess_only:
        with _FILES:
            code, out, err = _in_process(argv)
    else:
        code, out, err = _subprocess(case, argv, folder, timeout)
    seconds = time.perf_counter() - t0
    klass, detail = classify(case, code, out, err)
    return Outcome(case, code, out, err, seconds, klass, detail)


def _in_process(argv: list) -> tuple:
    from auvctl.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except BaseException as exc:           # escaped main(): what a user sees as a traceback
            import traceback
            traceback.print_exc(file=err)
            code = getattr(exc, "code", 1) if isinstance(exc, SystemExit) else 1
    return code, out.getvalue(), err.getvalue()


def _subprocess(case: Case, argv: list, folder: Path, timeout: float) -> tuple:
    env = {**os.environ, **{k: _fill(v, str(folder), "") for k, v in case.env.items()}}
    env.setdefault("AUVCTL_CACHE_DIR", str(folder / ".cache"))
    env.pop("AUVCTL_DEBUG", None)
    cmd = [sys.executable, "-m", "auvctl.cli", *argv]
    proc = subprocess.Popen(cmd, cwd=folder, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=_limits(case.fault))
    if case.fault.startswith("sigint:"):
        _interrupt(proc, case.fault.split(":", 1)[1], folder, timeout)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return None, out.decode("utf-8", "replace"), err.decode("utf-8", "replace")
    return proc.returncode, out.decode("utf-8", "replace"), err.decode("utf-8", "replace")


def _interrupt(proc, when: str, folder: Path, timeout: float) -> None:
    """SIGINT to ``proc`` after ``when`` s, or once the file ``when`` exists in ``folder``
    (then 0.5 s later, well inside the run)."""
    try:
        delay = float(when)
    except ValueError:
        marker, end = folder / when, time.monotonic() + timeout
        while not marker.exists() and proc.poll() is None and time.monotonic() < end:
            time.sleep(0.05)
        delay = 0.5
    time.sleep(delay)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)


def _rmtree(path: Path) -> None:
    def unlock(func, p, _):
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(p), stat.S_IRWXU)
            func(p)
    shutil.rmtree(path, onerror=unlock)


def run_cases(cases, workdir, base: Base, *, jobs: int = 2, mode: str = "subprocess",
              timeout: float = 120.0, progress=None) -> list:
    """Every case through :func:`run_case`, ``jobs`` at a time (threads that wait on
    subprocesses; in-process cases run one at a time in the calling thread)."""
    from concurrent.futures import ThreadPoolExecutor
    base.build()
    cases = list(cases)
    local = [c for c in cases if mode == "inprocess" and not c.subprocess_only]
    remote = [c for c in cases if c not in local]
    results = {}
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {c.id: pool.submit(run_case, c, workdir, base, mode="subprocess",
                                     timeout=timeout) for c in remote}
        for c in local:
            results[c.id] = run_case(c, workdir, base, mode="inprocess", timeout=timeout)
            if progress:
                progress(results[c.id])
        for cid, fut in futures.items():
            results[cid] = fut.result()
            if progress:
                progress(results[cid])
    return [results[c.id] for c in cases]


def tally(outcomes) -> dict:
    """{"by_class": {class: n}, "by_command": {command: {class: n}}, "known": n}."""
    by_class = {k: 0 for k in CLASSES}
    by_command: dict = {}
    known = 0
    for o in outcomes:
        by_class[o.klass] += 1
        row = by_command.setdefault(o.case.command, {})
        row[o.klass] = row.get(o.klass, 0) + 1
        known += o.klass != "ok" and o.case.known() is not None
    return {"cases": len(outcomes), "by_class": by_class, "by_command": by_command,
            "known": known}
