"""The one run specification: every default, each field validated once, → Scenario, ↔ config.

:class:`RunSpec` is what ``auvctl simulate`` (and every other command that runs simulations)
is given, what ``config.json`` stores, and what ``--config`` reads back. Each field is
validated exactly once, in :meth:`RunSpec.__post_init__`, and a bad value raises
:class:`auvctl.errors.FieldError` naming the field; the CLI maps field → flag in one table
(:data:`auvctl.cli.common.FLAGS`). :meth:`RunSpec.build` loads the user files it refers to and
builds the :class:`~auvctl.Scenario` and the dynamics laws; the physical checks (dt small enough
for the sampled-data laws, a trackable trajectory) stay with ``Scenario``.

Adding an option: add the field here (with its ``_FIELD_DOC`` line, a text parser in
``_PARSERS`` if it is not a plain string, and its use in :meth:`RunSpec.build`), and its flag in
the CLI's flag table. The API, the CLI, saved configs and Monte Carlo then all have it.

User functions (trajectory, disturbance) are referenced as ``FILE.py:FUNC`` and recorded with
the file's SHA-256, so a re-run can tell when the file changed. A custom vehicle and custom
gains are stored inline (``vehicle``: the model's parameter values; ``gains``: per law), so a
saved config re-runs them exactly. A vehicle model file (``model``, :mod:`auvctl.vehicle`) is
recorded by absolute path and SHA-256 like a user function.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib.util
import itertools
import json
import math
import secrets
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _deprecations, prerun, reference
from . import controllers as ctrl_mod
from . import disturbance as dist_mod
from .columns import LEARNING as COLUMN_LEARNING
from .controllers import DIARC, ISMC, DIARCGains, ISMCGains
from .errors import FieldError
from .guidance import KinematicsGains
from .learning import describe, law_class, law_names, law_record
from .params import AUVParams
from .scenarios import Scenario
from .simulator import PATHS
from .vehicle import ModelError
from .vehicles import resolve

PAPER_TRAJECTORIES = ("combined", "helical")
DISTURBANCES = ("none", "1", "2")
MODEL_DISTURBANCE = "model"   # the model file's declared disturbance, else the paper's 1
DEVIATIONS = ("paper", "none", "random")
# Names that are taken but not built yet: refused with what they will be.
RESERVED_CONTROLLERS: dict = {}
# Learning controllers (auvctl.columns.LEARNING): a learning law over trials on a base law.
LEARNING = COLUMN_LEARNING
BASES = ("diarc", "ismc")
# The spec's options of a learning law (each law says which it takes: LearningLaw.spec_options)
LAW_OPTIONS = ("ilc_gains", "ilc_cutoff", "ilc_window")
# Values that 0.2 wrote for every law (its defaults): in a config.json of 0.2 they meant "the
# law's default", so a law that does not take the option reads them as None.
_LEGACY_DEFAULTS = {"ilc_gains": (0.4, 0.4, 0.3), "ilc_cutoff": 0.15, "ilc_window": (10.0, 40.0)}
CONTROLLERS = tuple(sorted(ctrl_mod.REGISTRY)) + tuple(sorted(LEARNING))
# Caps of the horizon. Memory no longer grows with it (metrics and bound checks run over
# every sample while the run goes, and by default at most MAX_STORED_SAMPLES samples are
# stored, auvctl.simulator), so the cap is one of time: 1e8 steps of DIARC is ~2 min per
# controller compiled (~1.2 µs/step measured) and ~45 min on CasADi's VM (~26 µs/step); 1e6 s
# (11.6 days) covers a week-long mission at dt = 0.01 s. Learning (larc) keeps every
# trial's full-rate series and the (n, 9) learned input (about 0.5 kB per step per trial),
# so it keeps the old 1e7-step cap.
MAX_STEPS = 100_000_000
MAX_LEARNING_STEPS = 10_000_000
MAX_DURATION = 1_000_000.0    # s
GAIN_CLASSES = {"kinematics": KinematicsGains, "diarc": DIARCGains, "ismc": ISMCGains}
USER_MODULE_PREFIX = "_auvctl_user_"   # sys.modules names of loaded user files
_USER_MODULES = itertools.count()

# One line of help per field: the CLI shows it, the docs list it.
FIELD_DOC = {
    "trajectory": "reference: combined (Eq. 33), helical (Eq. 36) or FILE.py:FUNC with "
                  "FUNC(t) -> (x_d, y_d, z_d) in CasADi operations (m, z down)",
    "disturbance": "none, the paper's 1 (Eq. 34) or 2 (Eq. 35), FILE.py:FUNC with "
                   "FUNC(t, nu, params) -> (Du, Dv, Dw, Dq, Dr), or model: the model file's "
                   "declared disturbance, else 1",
    "controller": "comma-separated controllers: diarc, ismc, larc (the learning law of "
                  "--ilc-method on --base over --iterations learning trials)",
    "duration": "length of the run, s",
    "dt": "sample time, s (at most 0.1; beyond 0.04 the paper's totals move by more than "
          "10 % and ISMC diverges from 0.08: benchmarks/bench_dt.py)",
    "deviation": "controller's parameter belief: paper (true x (1 - delta)), none (exact), "
                 "random (uniform; needs or draws a seed)",
    "seed": "seed of the random deviation (drawn and reported when omitted)",
    "initial": "initial position x,y,z in m (default: the paper's, or the first reference "
               "point of a user trajectory)",
    "strict": "every warning becomes an error: the pre-run checks of the gains and the "
              "disturbance against the vehicle exit 2 before anything runs; a pitch or "
              "velocity bound violated after t = 100 s, or a divergence, exits 1 after the "
              "run",
    "model": "vehicle model: FILE.py defining an auvctl.vehicle.Vehicle subclass (its "
             "equations, parameters and deviation classes), or the built-in paper (default)",
    "vehicle": "true vehicle: a JSON file of the model's parameter values (missing ones: the "
               "model's nominal values)",
    "gains": "a JSON file {\"kinematics\": {...}, \"diarc\": {...}, \"ismc\": {...}, "
             "\"vehicle\": NAME}; ISMC follows the stated rule from DIARC's gains unless "
             "given; default the model file's gains, else the paper's",
    "sim_path": "evaluation path: auto (compiled C when a compiler works, else CasADi's VM), "
                "compiled, vm; results are the same, only speed differs",
    "iterations": "learning trials of larc after trial 0 (a positive integer)",
    "base": "base dynamics law of larc: diarc (the paper's LARC) or ismc",
    "ilc_gains": "learning gains L along,cross,vertical, each > 0 (Eq. 4; laws with "
                 "per-axis gains only; default the law's). The paper assumes (0, 1]; whether "
                 "a larger gain converges is for auvctl ilc-check to say",
    "ilc_cutoff": "cut-off of the zero-phase Butterworth Q filter, Hz (below 1/(2 dt); "
                  "default the law's)",
    "ilc_window": "start-up taper t0,t1 in s: nothing is learned before t0 (default the law's)",
    "ilc_init": "resume learning from a saved feedforward: a larc run's --out folder (or its "
                "timeseries.nc), or an ilc_feedforward.npz of auvctl 0.3",
    "ilc_method": "learning law of larc: " + "; ".join(f"{n} ({s})" for n, s in describe())
                  + "; or FILE.py:Class, a LearningLaw of your own",
    "ilc_design": "learn with a certified design: design.json written by 'auvctl ilc-design "
                  "--out DIR' (its gain, Q cut-off and order; the model law, so it implies "
                  "--ilc-method model; not with --ilc-gains or --ilc-cutoff)",
    "startup_blend": "remove the initial cross-track and vertical error smoothly through the "
                     "path-frame shift (never on a paper case's start; on by default in Monte "
                     "Carlo)",
    "startup_time": "duration of the start-up blend, s",
    "log_dt": "interval of the stored time series, s (a multiple of dt; default every "
              "sample in memory, every 0.25 s in --out files unless --full); the metrics "
              "always use every sample",
}


def _did_you_mean(unknown, names) -> str:
    close = difflib.get_close_matches(unknown[0], names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _finite(name: str, value, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FieldError(name, value, "must be a number", "RunSpec")
    if not math.isfinite(value) or (positive and value <= 0):
        raise FieldError(name, value, "must be a finite number" + (" > 0" if positive else ""),
                         "RunSpec")
    return float(value)


def _text_number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise FieldError(name, text, "must be a number", "RunSpec") from None


def _text_seed(text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise FieldError("seed", text, "must be an integer >= 0", "RunSpec") from None


def _text_int(name: str, text: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise FieldError(name, text, "must be a positive integer", "RunSpec") from None


def _text_tuple(name: str, text: str, n: int, what: str) -> tuple:
    try:
        vals = tuple(float(p) for p in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise FieldError(name, text, f"must be {what}", "RunSpec")
    return vals


def _text_triple(name: str, text: str) -> tuple:
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 3:
        raise FieldError(name, text, "must be three numbers x,y,z (write --initial=-1,2,3 for "
                                     "a negative first value)", "RunSpec")
    return vals


def _text_json_file(name: str, text: str) -> dict:
    path = Path(text).expanduser()
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise FieldError(name, text, "no such file (expected a JSON file)", "RunSpec") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FieldError(name, text, f"not a readable JSON file ({' '.join(str(exc).split())})",
                         "RunSpec") from None
    except RecursionError:              # nested deeper than the JSON decoder can follow
        raise FieldError(name, text, "not a readable JSON file (nested too deeply)",
                         "RunSpec") from None
    if not isinstance(data, dict):      # null would read as "not given"
        raise FieldError(name, text, f"holds {json.dumps(data)[:40]}; allowed: a JSON object",
                         "RunSpec")
    return data


# Parsers from command-line text to field values (strings pass through).
_PARSERS = {
    "controller": lambda t: tuple(c.strip().lower() for c in t.split(",")),
    "duration": lambda t: _text_number("duration", t),
    "dt": lambda t: _text_number("dt", t),
    "seed": _text_seed,
    "initial": lambda t: _text_triple("initial", t),
    "strict": lambda t: t if isinstance(t, bool) else t.lower() in ("1", "true", "yes"),
    "startup_blend": lambda t: t if isinstance(t, bool) else t.lower() in ("1", "true", "yes"),
    "vehicle": lambda t: _text_json_file("vehicle", t),
    "gains": lambda t: _text_json_file("gains", t),
    "iterations": lambda t: _text_int("iterations", t),
    "ilc_gains": lambda t: _text_tuple("ilc_gains", t, 3, "three numbers Lx,Ly,Lz"),
    "ilc_cutoff": lambda t: _text_number("ilc_cutoff", t),
    "ilc_window": lambda t: _text_tuple("ilc_window", t, 2, "two numbers T0,T1 in s"),
    "startup_time": lambda t: _text_number("startup_time", t),
    "log_dt": lambda t: _text_number("log_dt", t),
}


@dataclass(frozen=True)
class RunSpec:
    """One run (or one family of runs): what to simulate, and how.

    Every field has a default: ``RunSpec()`` is the paper's helical dive under Disturbance 1
    with ISMC, 1000 s at dt = 0.01 s and the paper's parameter deviation. See
    :data:`FIELD_DOC` for each field's meaning.

    Raises
    ------
    auvctl.errors.FieldError
        A field has a bad value; ``.field`` names it.
    """

    trajectory: str = "helical"
    disturbance: str = "model"
    controller: tuple = ("ismc",)
    duration: float = 1000.0
    dt: float = 0.01
    deviation: str = "paper"
    seed: int | None = None
    initial: tuple | None = None
    strict: bool = False
    model: str | None = None
    vehicle: dict | None = None
    gains: dict | None = None
    sim_path: str = "auto"
    iterations: int = 1
    base: str = "diarc"
    ilc_gains: tuple | None = None
    ilc_cutoff: float | None = None
    ilc_window: tuple | None = None
    ilc_init: str | None = None
    ilc_method: str = "serial"
    ilc_design: str | None = None
    startup_blend: bool = False
    startup_time: float = 30.0
    log_dt: float | None = None

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        for name in ("trajectory", "disturbance", "deviation", "sim_path"):
            v = getattr(self, name)
            if name == "disturbance" and v is None:
                v = "none"
            if name == "disturbance" and isinstance(v, int) and not isinstance(v, bool):
                v = str(v)
            if not isinstance(v, str) or not v.strip():
                raise FieldError(name, v, "must be a non-empty string", "RunSpec")
            set_(name, v.strip())
        if self.deviation not in DEVIATIONS:
            raise FieldError("deviation", self.deviation, f"allowed: {', '.join(DEVIATIONS)}",
                             "RunSpec")
        if self.sim_path not in PATHS:
            raise FieldError("sim_path", self.sim_path, f"allowed: {', '.join(PATHS)}",
                             "RunSpec")
        set_("controller", self._check_controllers(self.controller))
        set_("duration", _finite("duration", self.duration))
        set_("dt", _finite("dt", self.dt))
        if self.duration > MAX_DURATION:
            raise FieldError("duration", self.duration, f"too long; allowed: up to "
                             f"{MAX_DURATION:g} s", "RunSpec")
        learns = any(name in LEARNING for name in self.controller)
        cap = MAX_LEARNING_STEPS if learns else MAX_STEPS
        if round(self.duration / self.dt) > cap:
            raise FieldError("duration", self.duration, f"is {round(self.duration / self.dt)} "
                             f"steps at dt = {self.dt:g} s; allowed: at most {cap} steps"
                             + (" with a learning controller (every trial is kept at full "
                                "rate)" if learns else "")
                             + " (use a larger dt or a shorter duration)", "RunSpec")
        seed = self.seed
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                                 or not 0 <= seed < 2 ** 63):
            raise FieldError("seed", seed, "must be an integer in [0, 2**63) or omitted",
                             "RunSpec")
        if self.initial is not None:
            ini = self.initial
            if (not isinstance(ini, (list, tuple)) or len(ini) != 3
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               and math.isfinite(v) for v in ini)):
                raise FieldError("initial", ini, "must be 3 finite numbers x, y, z (m)",
                                 "RunSpec")
            set_("initial", tuple(float(v) for v in ini))
        for name in ("strict", "startup_blend"):
            if not isinstance(getattr(self, name), bool):
                raise FieldError(name, getattr(self, name), "must be true or false", "RunSpec")
        set_("startup_time", _finite("startup_time", self.startup_time))
        if self.log_dt is not None:
            set_("log_dt", _finite("log_dt", self.log_dt))
            k = self.log_dt / self.dt
            if abs(k - round(k)) > 1e-9 or round(k) < 1:
                raise FieldError("log_dt", self.log_dt, f"must be a positive multiple of dt "
                                 f"({self.dt:g} s)", "RunSpec")
        if self.model is not None and (not isinstance(self.model, str) or not self.model.strip()):
            raise FieldError("model", self.model, "must be a model file's path or paper",
                             "RunSpec")
        set_("vehicle", self._check_vehicle(self.vehicle, self.vehicle_model()))
        set_("gains", self._check_gains(self.gains))
        self._check_learning()

    def _check_learning(self) -> None:
        it = self.iterations
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            raise FieldError("iterations", it, "must be a positive integer", "RunSpec")
        if self.base not in BASES:
            raise FieldError("base", self.base, f"allowed: {', '.join(BASES)}", "RunSpec")
        for name, n in (("ilc_gains", 3), ("ilc_window", 2)):
            v = getattr(self, name)
            if v is None:
                continue
            if not isinstance(v, (list, tuple)) or len(v) != n:
                raise FieldError(name, v, f"must be {n} numbers", "RunSpec")
            object.__setattr__(self, name, tuple(v))
        if self.ilc_cutoff is not None:
            object.__setattr__(self, "ilc_cutoff", _finite("ilc_cutoff", self.ilc_cutoff))
        if self.ilc_init is not None and (not isinstance(self.ilc_init, str)
                                          or not self.ilc_init.strip()):
            raise FieldError("ilc_init", self.ilc_init, "must be a file name", "RunSpec")
        if not isinstance(self.ilc_method, str) or not self.ilc_method.strip():
            raise FieldError("ilc_method", self.ilc_method, f"allowed: "
                             f"{', '.join(law_names())} or FILE.py:Class", "RunSpec")
        object.__setattr__(self, "ilc_method", self.ilc_method.strip())
        if self.ilc_design is not None:
            self._check_design()
        self.learning_law()                  # builds and checks the law at this dt

    def _check_design(self) -> None:
        """``ilc_design``: a design.json for this run's base; the model law it configures
        (instead of the default serial law), without ilc_gains or ilc_cutoff beside it."""
        v = self.ilc_design
        if not isinstance(v, str) or not v.strip():
            raise FieldError("ilc_design", v, "must be a file name (design.json written by "
                             "auvctl ilc-design --out DIR)", "RunSpec")
        if self.ilc_method == "serial":           # the default: the law the design is for
            object.__setattr__(self, "ilc_method", DESIGN_LAW)
        if self.ilc_method != DESIGN_LAW:
            raise FieldError("ilc_design", v, f"is a design of the {DESIGN_LAW} law (L = gain "
                             f"x inverse of the belief loop); ilc_method {self.ilc_method} "
                             "cannot use it (give ilc_method model, or no ilc_design)",
                             "RunSpec")
        given = [f"{n} (--{n.replace('_', '-')})" for n in ("ilc_gains", "ilc_cutoff")
                 if getattr(self, n) is not None]
        if given:
            raise FieldError("ilc_design", v, "sets the learning gain and the Q filter itself; "
                             f"give either it or {' and '.join(given)}", "RunSpec")
        data = load_design(v)[2]
        if data["base"] != self.base:
            raise FieldError("ilc_design", v, f"was designed and certified for base "
                             f"{data['base']}; this run's base is {self.base} (design for it "
                             f"with auvctl ilc-design --base {self.base} --out DIR)", "RunSpec")

    def learning_law(self):
        """The configured learning law of ``larc``: ``ilc_method`` with the spec's options
        (:data:`LAW_OPTIONS`) that are given; an option the law does not take is refused.

        Raises
        ------
        auvctl.errors.FieldError
            On the spec's field (``ilc_method``, ``ilc_gains``, ``ilc_cutoff``, ``ilc_window``).
        """
        cls = law_class(self.ilc_method)
        takes = dict(cls.spec_options)
        options = {}
        if self.ilc_design is not None:          # the design's L and Q (checked there)
            options.update(load_design(self.ilc_design)[0])
        for name in LAW_OPTIONS:
            v = getattr(self, name)
            if v is None:
                continue
            if name not in takes:
                raise FieldError(name, v, f"not used by ilc_method {self.ilc_method} (it "
                                 f"takes: {', '.join(takes) or 'none of them'})", "RunSpec")
            options[takes[name]] = v
        by_field = {f: s for s, f in takes.items()}
        try:
            law = cls(**options)
            law.validate_for(self.dt)
        except FieldError as exc:         # the law names its own field: put ours on it
            name = by_field.get(exc.field, "ilc_method")
            raise FieldError(name, getattr(self, name) if name in by_field.values()
                             else self.ilc_method, exc.why, "RunSpec") from None
        return law

    @property
    def log_every(self) -> int | None:
        """``log_dt`` in samples, ``round(log_dt / dt)``, for ``simulate(log_every=...)``.

        ``None`` when ``log_dt`` is omitted: :func:`auvctl.simulator.simulate` then stores
        every sample up to :data:`auvctl.simulator.MAX_STORED_SAMPLES` steps and, beyond,
        the smallest rate that keeps at most that many (noted in the result's info).
        """
        return None if self.log_dt is None else round(self.log_dt / self.dt)

    def learning(self):
        """Deprecated name of :meth:`learning_law` (0.2); removed in 0.5.0."""
        _deprecations.warn_name("RunSpec.learning()")
        return self.learning_law()

    # -- field checks ------------------------------------------------------------------

    @staticmethod
    def _check_controllers(value) -> tuple:
        if isinstance(value, str):
            value = tuple(value.split(","))
        if (not isinstance(value, (list, tuple)) or not value
                or not all(isinstance(c, str) and c.strip() for c in value)):
            raise FieldError("controller", value, "must be one or more names, comma-separated "
                             f"(e.g. ismc,diarc); allowed: {', '.join(CONTROLLERS)}", "RunSpec")
        names = tuple(c.strip().lower() for c in value)
        for n in names:
            if n in RESERVED_CONTROLLERS:
                raise FieldError("controller", n, f"{RESERVED_CONTROLLERS[n]}; allowed now: "
                                 f"{', '.join(CONTROLLERS)}", "RunSpec")
            if n not in CONTROLLERS:
                raise FieldError("controller", n, "unknown controller; allowed: "
                                 f"{', '.join(CONTROLLERS)} (comma-separated)", "RunSpec")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise FieldError("controller", ",".join(names), f"{', '.join(dup)} given more "
                             "than once", "RunSpec")
        return names

    def vehicle_model(self):
        """The vehicle model the spec names (:func:`auvctl.vehicles.resolve`); a model file is
        imported once per content."""
        try:
            return resolve(self.model)
        except ModelError as exc:
            raise FieldError("model", exc.value, exc.why, "RunSpec") from None

    @staticmethod
    def _check_vehicle(value, vehicle) -> dict | None:
        if value is None:
            return None
        if not isinstance(value, dict):
            raise FieldError("vehicle", value, "must be a JSON object of the model's parameter "
                             "values", "RunSpec")
        unknown = sorted(set(value) - set(vehicle.names))
        derived = [n for n in unknown if n in vehicle.lumped_by_name]
        if derived:
            raise FieldError("vehicle", derived, "lumped parameter(s) are derived from the "
                             "model's parameters; set those instead (allowed: "
                             f"{', '.join(vehicle.names)})", "RunSpec")
        if unknown:
            raise FieldError("vehicle", unknown, f"unknown parameter(s) of model "
                             f"{vehicle.name!r}{_did_you_mean(unknown, vehicle.names)}; "
                             f"allowed: {', '.join(vehicle.names)}", "RunSpec")
        full = {**AUVParams.nominal(vehicle).to_dict(), **value}
        try:
            AUVParams(vehicle, **full)
        except ValueError as exc:
            raise FieldError("vehicle", value, " ".join(str(exc).split()), "RunSpec") from None
        return {k: float(v) for k, v in full.items()}

    @staticmethod
    def _check_gains(value) -> dict | None:
        if value is None:
            return None
        if not isinstance(value, dict):
            raise FieldError("gains", value, "must be a JSON object with keys among "
                             f"{', '.join(GAIN_CLASSES)}", "RunSpec")
        unknown = sorted(set(value) - set(GAIN_CLASSES) - {"vehicle"})
        if unknown:
            raise FieldError("gains", unknown, f"unknown key(s); allowed: "
                             f"{', '.join(GAIN_CLASSES)}, vehicle", "RunSpec")
        made_for = value.get("vehicle")        # the vehicle the gains are for (prerun checks)
        if made_for is not None and (not isinstance(made_for, str) or not made_for.strip()):
            raise FieldError("gains", {"vehicle": made_for}, "vehicle must be the name of the "
                             "vehicle the gains are for (a string)", "RunSpec")
        out = {} if made_for is None else {"vehicle": made_for}
        for key, cls in GAIN_CLASSES.items():
            if key not in value:
                continue
            g = value[key]
            names = {f.name for f in dataclasses.fields(cls)}
            if key == "diarc" and isinstance(g, dict) and "nu" in g:     # 0.2's spelling
                raise FieldError("gains", {key: g}, "diarc." + _deprecations.removed_message(
                    "DIARCGains(nu=...)") + " (rename the key)", "RunSpec")
            if not isinstance(g, dict) or set(g) - names:
                shown = sorted(names - _deprecations.keywords(cls.__name__))  # deprecated:
                raise FieldError("gains", {key: g}, f"{key} must be an object with keys among "
                                 f"{', '.join(shown)}", "RunSpec")   # accepted, not listed
            try:
                cls(**g)
            except (TypeError, ValueError) as exc:
                raise FieldError("gains", {key: g}, " ".join(str(exc).split()),
                                 "RunSpec") from None
            out[key] = dict(g)
        return out

    # -- conversions -------------------------------------------------------------------

    @classmethod
    def fields(cls) -> tuple:
        """The field names, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def parse(cls, name: str, text):
        """A field's value from command-line text (the CLI's only conversion)."""
        if name not in cls.fields():
            raise KeyError(name)
        parser = _PARSERS.get(name)
        return parser(text) if parser is not None and isinstance(text, str) else text

    def to_dict(self) -> dict:
        """JSON-ready dict of every field (tuples as lists)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, data: dict) -> RunSpec:
        """The inverse of :meth:`to_dict`; missing keys take their defaults, unknown keys are
        refused (a config from a newer auvctl must not be half understood)."""
        if not isinstance(data, dict):
            raise FieldError("spec", type(data).__name__, "must be a JSON object", "config")
        unknown = sorted(set(data) - set(cls.fields()))
        if unknown:
            raise FieldError("spec", unknown, f"unknown key(s); allowed: "
                             f"{', '.join(cls.fields())}", "config")
        kw = dict(data)
        for key in ("controller", "initial", "ilc_gains", "ilc_window"):
            if isinstance(kw.get(key), list):
                kw[key] = tuple(kw[key])
        return cls(**_legacy_gains(_legacy_options(kw)))

    def replace(self, **changes) -> RunSpec:
        return dataclasses.replace(self, **changes)

    # -- building ----------------------------------------------------------------------

    def build(self) -> Run:
        """Load the referenced files and build the Scenario and the laws (nothing runs).

        Raises
        ------
        auvctl.errors.FieldError
            A file cannot be loaded, a user function fails or returns the wrong shape, or a
            physical check of the Scenario fails; ``.field`` names the spec field.
        """
        spec, notes, files = self, [], {}
        if spec.deviation != "random" and spec.seed is not None:
            notes.append(f"seed {spec.seed} has no effect with deviation {spec.deviation} "
                         "(only random deviations are drawn)")
        if spec.deviation == "random" and spec.seed is None:
            spec = spec.replace(seed=secrets.randbelow(2 ** 31))
            notes.append(f"deviation random: drew seed {spec.seed} (pass it to repeat this run)")
        # the model file's defaults (auvctl.vehicle.Vehicle.gains, .disturbance), recorded
        # inline in the resolved spec so that config.json re-runs them
        gains, gains_from = spec.resolved_gains()
        if gains_from == "model":
            spec = spec.replace(gains=gains)
            declared = spec.vehicle_model().gains
            notes.append("gains: the model file's (" + (declared if isinstance(declared, str)
                                                        else "declared in it") + ")")
        if spec.disturbance == MODEL_DISTURBANCE:
            spec = spec.replace(disturbance=spec.vehicle_model().default_disturbance() or "1")

        if spec.disturbance in DISTURBANCES:
            dist = dist_mod.resolve(None if spec.disturbance == "none" else int(spec.disturbance))
        else:
            func, files["disturbance"] = load_user_function("disturbance", spec.disturbance)
            rec = files["disturbance"]
            dist = dist_mod.user(func, name=f"{Path(rec['path']).stem}.{rec['function']}")
            spec = spec.replace(disturbance=f"{rec['path']}:{rec['function']}")

        kw = {"dt": spec.dt}
        gains = spec.gains or {}
        if "kinematics" in gains:
            kw["kinematics"] = KinematicsGains(**gains["kinematics"])
        vehicle = spec.vehicle_model()
        if vehicle.source is not None:          # a model file: recorded like a user function
            files["model"] = {"path": vehicle.source, "sha256": vehicle.sha256}
            spec = spec.replace(model=vehicle.source)
        true = (AUVParams(vehicle, **spec.vehicle) if spec.vehicle
                else AUVParams.nominal(vehicle))
        with _as_field("trajectory", spec.trajectory):
            if spec.trajectory in PAPER_TRAJECTORIES:
                if spec.initial is not None:
                    kw["x0"] = (*spec.initial, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)
                make = Scenario.paper
                args = (spec.trajectory, dist, spec.deviation, spec.seed)
                kw.update(duration=spec.duration, true_params=true)
            else:
                func, files["trajectory"] = load_user_function("trajectory", spec.trajectory)
                rec = files["trajectory"]
                spec = spec.replace(trajectory=f"{rec['path']}:{rec['function']}")
                traj = reference.Trajectory(func, spec.duration,
                                            name=f"{Path(rec['path']).stem}.{rec['function']}")
                make = Scenario.for_trajectory
                args = (traj, dist, spec.deviation, spec.seed)
                kw.update(initial=spec.initial, true_params=true)
        try:
            scenario = make(*args, **kw)
        except FieldError as exc:
            if exc.field == "x0" and spec.initial is None:   # the trajectory's start gave it
                raise FieldError("trajectory", spec.trajectory, "its start gives a non-finite "
                                 "initial state (" + " ".join(exc.why.split()) + ")",
                                 "RunSpec") from None
            name = {"x0": "initial"}.get(exc.field, exc.field)
            raise FieldError(name if name in self.fields() else "trajectory", exc.value,
                             exc.why, "RunSpec") from None
        except ValueError as exc:
            raise FieldError("trajectory", spec.trajectory, " ".join(str(exc).split()),
                             "RunSpec") from None
        _check_disturbance_output(scenario, spec.disturbance)
        laws = [self._law(spec.base if name in LEARNING else name, gains)
                for name in spec.controller]
        record = law_record(spec.ilc_method)
        if record is not None:   # a law from outside: FILE.py:Class by path and digest, or a
            files["ilc_method"] = record                      # package's, by its version
            if "path" in record:
                spec = spec.replace(ilc_method=f"{record['path']}:{record['class']}")
        init = None
        if spec.ilc_init is not None:
            init, files["ilc_init"] = load_feedforward(spec.ilc_init, scenario.n_steps)
            spec = spec.replace(ilc_init=files["ilc_init"]["path"])
        if spec.ilc_design is not None:          # recorded like a user file: path, SHA-256
            _, files["ilc_design"], data = load_design(spec.ilc_design)
            spec = spec.replace(ilc_design=files["ilc_design"]["path"])
            notes += _design_notes(data, scenario)
        # the gains and the disturbance against the vehicle (auvctl.prerun): a warning, or
        # under strict the error, before anything runs
        problem = prerun.check(scenario, laws, spec.gains, gains_from,
                               scenario.disturbance.name)
        if problem is not None and spec.strict:
            raise problem
        return Run(spec=spec, scenario=scenario, laws=laws, files=files, notes=notes,
                   ilc_init=init, warnings=[problem] if problem is not None else [])

    def base_law(self, name: str | None = None):
        """The base dynamics law of ``larc`` (or the law ``name``, diarc or ismc) with the
        spec's gains (the model file's when the spec gives none)."""
        return self._law(self.base if name is None else name, self.resolved_gains()[0] or {})

    def resolved_gains(self) -> tuple:
        """(gains, source): the spec's gains (``"user"``), else the ones the model file
        declares (``"model"``, :meth:`auvctl.vehicle.Vehicle.default_gains`, checked like
        ``gains``), else ``(None, None)``: the built-in (paper) gains."""
        if self.gains is not None:
            return self.gains, "user"
        vehicle = self.vehicle_model()
        declared = vehicle.default_gains()
        if declared is None:
            return None, None
        try:
            return self._check_gains(declared), "model"
        except FieldError as exc:
            raise FieldError("model", vehicle.source or vehicle.name, f"its gains: {exc.why}",
                             "RunSpec") from None

    @staticmethod
    def _law(name: str, gains: dict):
        diarc = DIARCGains(**gains["diarc"]) if "diarc" in gains else DIARCGains()
        if name == "diarc":
            return DIARC(diarc)
        if name == "ismc":    # the stated rule from DIARC's gains unless ISMC's are given
            return ISMC(ISMCGains(**gains["ismc"]) if "ismc" in gains
                        else ISMCGains.from_diarc(diarc))
        return ctrl_mod.make(name)


@dataclass
class Run:
    """A built run: the resolved spec (drawn seed, absolute file paths), the Scenario, one
    dynamics law per controller name, the user files' records and notes for the user."""

    spec: RunSpec
    scenario: Scenario
    laws: list
    files: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    ilc_init: object = None          # (n, 3) feedforward to resume learning from, or None
    # the pre-run checks' finding (auvctl.prerun.SetupWarning, one line naming the fields and
    # what to change), printed before the run; under strict it is raised by build() instead
    warnings: list = field(default_factory=list)

    def learns(self, k: int) -> bool:
        """Whether controller ``k`` of the spec is a learning controller (``larc``)."""
        return self.spec.controller[k] in LEARNING

    def learning_arguments(self, k: int | None = None) -> dict:
        """The keywords of :func:`auvctl.learn` this run gives its learning controller
        (controller ``k``, or the base law of the spec): the one mapping from a run
        specification to a learning call."""
        spec = self.spec
        base = self.laws[k] if k is not None else spec.base_law()
        startup = spec.startup_time if spec.startup_blend else None
        return {"method": spec.learning_law(), "iterations": spec.iterations, "base": base,
                "init": self.ilc_init, "strict": spec.strict, "path": spec.sim_path,
                "startup_time": startup, "log_every": spec.log_every}


def _legacy_options(kw: dict) -> dict:
    """A 0.2 config wrote the learning options' defaults for every law; read those as "the
    law's default" (None) where the law does not take them."""
    method = kw.get("ilc_method", "serial")
    if not isinstance(method, str) or method not in law_names():
        return kw
    takes = law_class(method).spec_options
    out = dict(kw)
    for name, old in _LEGACY_DEFAULTS.items():
        v = out.get(name)
        if name not in takes and v is not None and tuple(np.atleast_1d(v)) == \
                tuple(np.atleast_1d(old)):
            out[name] = None
    return out


def _legacy_gains(kw: dict) -> dict:
    """A recorded config of 0.2 spelled DIARC's ν_i ``nu`` (removed in 0.4.0 from what a user
    writes); a record is read as it was meant."""
    gains = kw.get("gains")
    diarc = gains.get("diarc") if isinstance(gains, dict) else None
    if not isinstance(diarc, dict) or "nu" not in diarc or "nu_norm" in diarc:
        return kw
    diarc = {("nu_norm" if k == "nu" else k): v for k, v in diarc.items()}
    return {**kw, "gains": {**gains, "diarc": diarc}}


class _as_field:
    """Turn any exception from user code into a FieldError on field ``name``."""

    def __init__(self, name: str, value) -> None:
        self.name, self.value = name, value

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is None or isinstance(exc, (FieldError, KeyboardInterrupt)):
            return False
        raise FieldError(self.name, self.value, f"{type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}", "RunSpec") from None


def _check_disturbance_output(scenario: Scenario, value: str) -> None:
    try:
        d0 = scenario.disturbance.evaluate(0.0, scenario.x0[5:10], scenario.true_params)
    except Exception as exc:      # user code: any failure is bad input
        raise FieldError("disturbance", value, f"{type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}", "RunSpec") from None
    if d0.shape != (5,) or not all(math.isfinite(v) for v in d0):
        raise FieldError("disturbance", value, f"gives {[float(v) for v in d0]} at t = 0 s; "
                         "allowed: five finite values (Du, Dv, Dw, Dq, Dr)", "RunSpec")


DESIGN_LAW = "model"    # the law a design.json configures (auvctl.learning.design)


def load_design(value: str):
    """A design.json of ``auvctl ilc-design --out`` → (the model law's options {gain,
    cutoff_hz, order}, record {path, sha256}, the file's content)."""
    from .learning.design import KIND
    path = Path(value).expanduser()
    what = "expected design.json written by auvctl ilc-design --out DIR"
    try:
        raw = path.read_bytes()
        data = json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise FieldError("ilc_design", value, f"no such file ({what})", "RunSpec") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FieldError("ilc_design", value, f"not a readable JSON file "
                         f"({' '.join(str(exc).split())}; {what})", "RunSpec") from None
    keys = ("gain", "cutoff_hz", "order", "base")
    kind = data.get("kind") if isinstance(data, dict) else None
    # design.json of 0.3 has no "kind": recognised by its keys
    if (not isinstance(data, dict) or kind not in (None, KIND)
            or not all(k in data for k in keys) or "L" not in data):
        held = (f"kind {kind!r}" if kind else "keys " + ", ".join(sorted(data)[:6])
                if isinstance(data, dict) else f"a JSON {type(data).__name__}")
        raise FieldError("ilc_design", value, f"not a design of auvctl ilc-design (it holds "
                         f"{held}; {what})", "RunSpec")
    if data.get("law", DESIGN_LAW) != DESIGN_LAW or data["base"] not in BASES:
        raise FieldError("ilc_design", value, f"designs law {data.get('law')!r} on base "
                         f"{data['base']!r}; allowed: law {DESIGN_LAW} on {', '.join(BASES)}",
                         "RunSpec")
    options = {k: data[k] for k in ("gain", "cutoff_hz", "order")}
    try:
        law_class(DESIGN_LAW)(**options)
    except (FieldError, TypeError, ValueError) as exc:
        why = (f"{exc.field} = {exc.value!r}: {exc.why}" if isinstance(exc, FieldError)
               else " ".join(str(exc).split()))
        raise FieldError("ilc_design", value, f"holds a bad design ({why})", "RunSpec") from None
    return options, {"path": str(path.resolve()),
                     "sha256": hashlib.sha256(raw).hexdigest()}, data


def _design_notes(data: dict, scenario) -> list:
    """What a design file's certificate does not cover in this run."""
    notes = []
    cert = data.get("certificate")
    cert = cert if isinstance(cert, dict) else {}
    if data.get("holds") is False:
        sup = data.get("sup")
        sup = f"{sup:.4f}" if isinstance(sup, (int, float)) else repr(sup)
        notes.append(f"ilc_design: the design's certificate does not hold (sup {sup}); "
                     "learning may not converge")
    dt = cert.get("dt")
    if data.get("scenario") != scenario.name or (dt is not None and dt != scenario.dt):
        notes.append(f"ilc_design: designed and certified for {data.get('scenario')} at "
                     f"dt = {dt} s; this run is {scenario.name} at dt = {scenario.dt:g} s, "
                     "which its certificate does not cover (auvctl ilc-design with this "
                     "run's options certifies it)")
    return notes


def load_feedforward(value: str, n: int):
    """A saved learned feedforward ``U`` → (U, record): the ``--out`` folder of a learning
    run or its ``timeseries.nc`` (variable ``ilc_feedforward``, kept at every sample), or an
    NPZ with an (n, 3) array ``U`` (``ilc_feedforward.npz`` of auvctl 0.3)."""
    import zipfile

    import numpy as np

    path = Path(value).expanduser()
    if path.is_dir():
        nc, npz = path / "timeseries.nc", path / "ilc_feedforward.npz"
        path = nc if nc.is_file() or not npz.is_file() else npz
    try:
        raw = path.read_bytes()
        if raw[:4] == b"\x89HDF":                  # netCDF-4: a run folder's timeseries.nc
            import netCDF4

            with netCDF4.Dataset(path) as nc:
                nc.set_auto_mask(False)
                if "ilc_feedforward" not in nc.variables:
                    raise FieldError("ilc_init", value, "holds no learned feedforward (not "
                                     "the timeseries.nc of a larc run)", "RunSpec")
                names = [str(c) for c in nc["controller"][:]]
                ff = np.array(nc["ilc_feedforward"][:], dtype=float)
                attrs = nc.ncattrs()
                rec = json.loads(nc.getncattr("learning_json")) if "learning_json" in attrs \
                    else None
            if not isinstance(rec, dict):
                raise FieldError("ilc_init", value, "has no learning record (attribute "
                                 "learning_json, a JSON object): not a timeseries.nc auvctl "
                                 "wrote", "RunSpec")
            k = next(i for i, c in enumerate(names) if np.isfinite(ff[i]).all())
            entry = rec.get(names[k])
            every = int((entry if isinstance(entry, dict) else {}).get("feedforward_every", 1))
            if every != 1:
                raise FieldError("ilc_init", value, f"holds the learned feedforward every "
                                 f"{every}th sample only; resume from a run stored with every "
                                 "sample of it (auvctl simulate --out, or reproduce --full)",
                                 "RunSpec")
            U = ff[k]
        else:
            if not raw:
                raise FieldError("ilc_init", value, "is an empty file (expected the --out "
                                 "folder of a larc run, its timeseries.nc, or an "
                                 "ilc_feedforward.npz)", "RunSpec")
            data = np.load(path, allow_pickle=False)
            if not hasattr(data, "files"):         # a .npy: one bare array, no names
                raise FieldError("ilc_init", value, "is a .npy array, not a saved "
                                 "feedforward (a larc run's folder or timeseries.nc, or an "
                                 "NPZ with 'U')", "RunSpec")
            with data:
                U = np.array(data["U"], dtype=float)
    except FieldError:
        raise
    except FileNotFoundError:
        what = "holds no timeseries.nc" if path.parent.is_dir() and path != Path(
            value).expanduser() else "no such file"
        raise FieldError("ilc_init", value, f"{what} (expected the --out folder of a larc "
                         "run, its timeseries.nc, or an ilc_feedforward.npz)", "RunSpec") from None
    except (OSError, ValueError, KeyError, StopIteration, EOFError, TypeError, IndexError,
            RuntimeError, zipfile.BadZipFile) as exc:     # damaged, truncated or foreign
        raise FieldError("ilc_init", value, f"not a saved feedforward (a larc run's folder or "
                         f"timeseries.nc, or an NPZ with 'U'): "
                         f"{' '.join(str(exc).split()) or type(exc).__name__}",
                         "RunSpec") from None
    if U.shape != (n, 3) or not np.all(np.isfinite(U)):
        raise FieldError("ilc_init", value, f"holds U of shape {U.shape}; this run needs "
                         f"({n}, 3) finite values (same duration and dt)", "RunSpec")
    return U, {"path": str(path.resolve()), "sha256": hashlib.sha256(raw).hexdigest()}


def load_user_function(kind: str, value: str):
    """``FILE.py:FUNC`` → (callable, record {path, function, sha256}).

    The module is kept in ``sys.modules`` under :data:`USER_MODULE_PREFIX` for the life of
    the process: compiled loops are cached by the function object, and Monte Carlo sends such
    functions to worker processes by value.
    """
    allowed = PAPER_TRAJECTORIES if kind == "trajectory" else (*DISTURBANCES, MODEL_DISTURBANCE)
    file_part, sep, func_name = value.rpartition(":")
    if not sep or not file_part:
        why = ("a file needs ':FUNC', e.g. " + f"{value}:my_{kind}" if value.endswith(".py")
               else f"unknown name; allowed: {', '.join(allowed)} or FILE.py:FUNC")
        raise FieldError(kind, value, why, "RunSpec")
    if not func_name.isidentifier():
        raise FieldError(kind, value, f"{func_name!r} is not a Python function name "
                         "(expected FILE.py:FUNC)", "RunSpec")
    path = Path(file_part).expanduser()
    if not path.is_file():
        raise FieldError(kind, value, f"file {file_part!r} does not exist (expected "
                         "FILE.py:FUNC)", "RunSpec")
    path = path.resolve()
    try:
        source = path.read_bytes()
    except OSError as exc:
        raise FieldError(kind, value, f"cannot be read: {exc.strerror}", "RunSpec") from None
    mod_name = f"{USER_MODULE_PREFIX}{kind}_{next(_USER_MODULES)}"
    try:
        spec = importlib.util.spec_from_file_location(mod_name, path)
        if spec is None or spec.loader is None:
            raise ImportError("not a loadable Python file")
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        raise FieldError(kind, value, f"loading it raised {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}", "RunSpec") from None
    func = getattr(module, func_name, None)
    if func is None:
        raise FieldError(kind, value, f"{file_part!r} defines no function {func_name!r}",
                         "RunSpec")
    if not callable(func):
        raise FieldError(kind, value, f"{func_name!r} is not callable (got "
                         f"{type(func).__name__})", "RunSpec")
    return func, {"path": str(path), "function": func_name,
                  "sha256": hashlib.sha256(source).hexdigest()}


# spec fields whose value may name a Python file that building the run executes, and the
# config.json "files" record that holds its SHA-256
_EXECUTED = {"trajectory": "trajectory", "disturbance": "disturbance", "model": "model",
             "ilc_method": "ilc_method"}


def untrusted_config_files(cfg: dict) -> list:
    """The Python files a run config (the parsed JSON of ``config.json``, before its spec is
    built) names that would be executed although their SHA-256 is not the one it records:
    ``[(field, path, why)]``, empty when every named file matches its record. Reads the files,
    imports nothing."""
    spec = cfg.get("spec") if isinstance(cfg, dict) else None
    records = cfg.get("files") if isinstance(cfg, dict) else None
    if not isinstance(spec, dict):
        return []
    records = records if isinstance(records, dict) else {}
    out = []
    for name, kind in _EXECUTED.items():
        value = spec.get(name)
        if not isinstance(value, str):
            continue
        file_part = value if name == "model" else value.rpartition(":")[0]
        if not file_part.endswith(".py"):
            continue                          # a built-in name, or an installed law
        path = Path(file_part).expanduser()
        rec = records.get(kind) if isinstance(records.get(kind), dict) else {}
        if not path.is_file():
            continue                          # building the run says it is missing
        try:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError:
            continue                          # building the run says it cannot be read
        if not rec.get("sha256"):
            out.append((name, str(path), "its SHA-256 is not recorded in the config"))
        elif rec["sha256"] != digest:
            out.append((name, str(path), "its SHA-256 differs from the one the config records "
                                         "(the file changed since the run was saved)"))
    return out
