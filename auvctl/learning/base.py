"""What a learning law is: a validated configuration that starts a learner, and the learner's
``update(trial) -> shift`` from what the vehicle measured.

Every law learns the same signal, the shift η_ILC = (s, h, e) of the reference in the path
frame {F} (Eq. 5), one trial at a time (Eqs. 3-4). A law is a frozen dataclass (its
configuration, validated in ``__post_init__`` with :class:`~auvctl.errors.FieldError`) that
subclasses :class:`LearningLaw`; :meth:`LearningLaw.start` returns a :class:`Learner` for
one learning run (the state a law keeps between trials lives there, never in the config).

What a law may know (:class:`LearningContext`): the controller's belief and declared bounds,
the trajectory, the initial state, dt, limits, the kinematics gains and the base law — a
scenario whose plant *is* the belief and whose disturbance is none — and the recorded trials
(:class:`Trial`: time, measured state, applied input, measured path errors, the shift it
used). Never the true parameters or the true disturbance.

The registry (:data:`LAWS`, :func:`law_class`, :func:`law_names`) lists the built-in laws by
name without importing them, the laws of installed packages from the entry-point group
``auvctl.learning_laws``, and resolves ``FILE.py:Class`` to a law in a user's file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import itertools
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from ..errors import FieldError
from ..scenarios import Scenario
from .filters import ilc_input

__all__ = ["Trial", "LearningContext", "LearningLaw", "Learner", "LAWS", "ENTRY_POINT_GROUP",
           "law_names", "law_class", "make_law", "law_record", "load_law_file", "describe"]

ENTRY_POINT_GROUP = "auvctl.learning_laws"
USER_MODULE_PREFIX = "_auvctl_user_law_"     # sys.modules names of user law files
_USER_MODULES = itertools.count()


@dataclass(frozen=True)
class Trial:
    """One recorded trial, as the vehicle measured it.

    Attributes
    ----------
    iteration : int
        The trial's number j (0: no learned shift yet, unless resumed).
    t : (n,) sample times, s (every sample)
    shift : (n, 3) the learned shift U_j = η_ILC (s, h, e) in {F} the trial ran with, m
    state : (n, 10) recorded state [x, y, z, θ, ψ, u, v, w, q, r]
    tau : (n, 3) applied (saturated) inputs
    errors : (n, 5) measured path errors [x_e, y_e, z_e (m), θ_e, ψ_e (rad)] against the
        original reference (Eqs. 5, 9), with the sensor noise when one is given
    """

    iteration: int
    t: np.ndarray
    shift: np.ndarray
    state: np.ndarray
    tau: np.ndarray
    errors: np.ndarray

    @property
    def E(self) -> np.ndarray:
        """Eq. (3): E_j = reference − output = −η_1e, (n, 3) in {F}."""
        return -np.asarray(self.errors, dtype=float)[:, 0:3]


@dataclass(frozen=True)
class LearningContext:
    """What a learning law may know of the run it learns in.

    Attributes
    ----------
    scenario : Scenario
        The scenario *as the controller believes it*: plant = belief, no disturbance; the
        trajectory, x0, dt, duration, limits, kinematics gains and bounds are the run's.
    base : DynamicsLaw
        The dynamics law learned on (configured).

    The third field is the run's evaluation path ("auto", "compiled" or "vm"), for a law that
    replays trials on the belief model; the fourth, ``offset``, the (n, 9) held input added
    to every trial's learned input (the start-up blend of :mod:`auvctl.startup`), or None —
    a law that replays a trial must add it too.
    """

    def held(self, U: np.ndarray) -> np.ndarray:
        """The (n, 9) held input of a trial with the learned shift ``U``: [U, U̇, Ü] plus the
        offset."""
        h = ilc_input(U, self.dt)
        return h if self.offset is None else h + self.offset

    scenario: Scenario
    base: object
    path: str = "auto"
    offset: np.ndarray | None = None

    @property
    def dt(self) -> float:
        return self.scenario.dt

    @property
    def n(self) -> int:
        return self.scenario.n_steps

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n) * self.dt


class Learner(Protocol):
    """One learning run of a law: ``update(trial)`` gives the shift of the next trial."""

    info: dict

    def update(self, trial: Trial) -> np.ndarray:
        """(n, 3) shift U_{j+1} from trial j."""


class LearningLaw:
    """Base of every learning law's configuration (subclass it with a frozen dataclass).

    Class attributes
    ----------------
    name : str
        The registry name (``"serial"``, ``"model"``, ...).
    spec_options : dict
        Run-specification fields (``RunSpec.ilc_gains``, ``ilc_cutoff``, ``ilc_window``) the
        law takes, mapped to its own field; a given option it does not take is refused.
    summary : str
        One line for ``--help`` and the docs.
    """

    name: ClassVar[str] = ""
    spec_options: ClassVar[dict] = {}
    summary: ClassVar[str] = ""

    def start(self, context: LearningContext) -> Learner:
        """A learner for one learning run in ``context``."""
        raise NotImplementedError

    def validate_for(self, dt: float) -> None:
        """Raise :class:`FieldError` unless the law can run at sample time ``dt``."""

    def to_dict(self) -> dict:
        """The configuration as saved with results (``method`` names the law)."""
        return {"method": type(self).__name__, **dataclasses.asdict(self)}

    @classmethod
    def options(cls) -> tuple:
        """The configuration's field names (the keywords ``auvctl.learn`` passes on)."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_options(cls, **options) -> LearningLaw:
        """The configuration from its fields; an unknown one is a :class:`FieldError`."""
        unknown = sorted(set(options) - set(cls.options()))
        if unknown:
            raise FieldError(unknown[0], options[unknown[0]], f"not an option of the "
                             f"{cls.name or cls.__name__} learning law (it takes: "
                             f"{', '.join(cls.options()) or 'none'})", cls.__name__)
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in options.items()}
        return cls(**kw)


# Built-in laws: name -> ("module:Class", summary). Imported on first use, so the CLI's
# choices and the docs need no import of the heavier laws.
LAWS: dict = {
    "serial": ("auvctl.learning.serial:SerialILC",
               "the paper's law, Eq. 4: U+ = Q[U + L E] with per-axis gains"),
    "model": ("auvctl.learning.model:ModelILC",
              "model-based, L = gain x inverse of the belief loop, with virtual trials on the "
              "belief model"),
    "robust": ("auvctl.learning.robust:RobustILC",
               "learns only what repeats from trial to trial (non-repeating disturbances)"),
    "gradient": ("auvctl.learning.gradient:GradientILC",
                 "adjoint ILC on the belief model's trial map (exact gradients by CasADi)"),
}


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in LAWS}


def law_names() -> tuple:
    """Every registered law: the built-in ones, then those of installed packages."""
    return tuple(LAWS) + tuple(sorted(_entry_points()))


def _check_class(obj, where: str):
    if not (isinstance(obj, type) and issubclass(obj, LearningLaw)
            and dataclasses.is_dataclass(obj)):
        raise FieldError("ilc_method", where, "is not a learning law (expected a dataclass "
                         "subclassing auvctl.learning.LearningLaw)", "RunSpec")
    return obj


def law_class(method: str) -> type:
    """The law class of a registered name or of ``FILE.py:Class``.

    Raises
    ------
    FieldError
        Unknown name, or a file or class that cannot be loaded (field ``ilc_method``).
    """
    if isinstance(method, type):
        return _check_class(method, method.__name__)
    if not isinstance(method, str) or not method.strip():
        raise FieldError("ilc_method", method, f"must be a name ({', '.join(law_names())}) "
                         "or FILE.py:Class", "RunSpec")
    method = method.strip()
    if method in LAWS:
        mod, _, cls = LAWS[method][0].partition(":")
        return getattr(importlib.import_module(mod), cls)
    eps = _entry_points()
    if method in eps:
        try:
            obj = eps[method].load()
        except Exception as exc:
            raise FieldError("ilc_method", method, f"its package failed to load: "
                             f"{type(exc).__name__}: {' '.join(str(exc).split())}",
                             "RunSpec") from None
        return _check_class(obj, method)
    if ":" in method and method.rpartition(":")[0].endswith(".py"):
        return load_law_file(method)[0]
    raise FieldError("ilc_method", method, f"unknown learning law; allowed: "
                     f"{', '.join(law_names())} or FILE.py:Class", "RunSpec")


def make_law(method, **options) -> LearningLaw:
    """A configured law: ``method`` a law instance (returned as is, no options), a class, a
    registered name or ``FILE.py:Class``; ``options`` its fields."""
    if isinstance(method, LearningLaw):
        if options:
            raise FieldError(sorted(options)[0], options[sorted(options)[0]],
                             "options go with a law's name, not with a configured law",
                             type(method).__name__)
        return method
    return law_class(method).from_options(**options)


_FILES: dict = {}     # (path, sha256) -> module: a file is imported once per content


def load_law_file(value: str):
    """``FILE.py:Class`` → (law class, record {path, class, sha256})."""
    file_part, _, cls_name = value.rpartition(":")
    path = Path(file_part).expanduser()
    if not path.is_file():
        raise FieldError("ilc_method", value, f"file {file_part!r} does not exist (expected "
                         "FILE.py:Class)", "RunSpec")
    if not cls_name.isidentifier():
        raise FieldError("ilc_method", value, f"{cls_name!r} is not a Python class name "
                         "(expected FILE.py:Class)", "RunSpec")
    path = path.resolve()
    source = path.read_bytes()
    digest = hashlib.sha256(source).hexdigest()
    key = (str(path), digest)
    if key not in _FILES:
        mod_name = f"{USER_MODULE_PREFIX}{next(_USER_MODULES)}"
        try:
            spec = importlib.util.spec_from_file_location(mod_name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[mod_name] = module
            spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:
            raise FieldError("ilc_method", value, f"loading it raised {type(exc).__name__}: "
                             f"{' '.join(str(exc).split())}", "RunSpec") from None
        _FILES[key] = module
    module = _FILES[key]
    obj = getattr(module, cls_name, None)
    if obj is None:
        raise FieldError("ilc_method", value, f"{file_part!r} defines no {cls_name!r}",
                         "RunSpec")
    cls = _check_class(obj, value)
    return cls, {"path": str(path), "class": cls_name, "sha256": digest}


def law_record(method: str) -> dict | None:
    """What ``config.json`` records of a law from outside auvctl: a ``FILE.py:Class`` law's
    path, class and SHA-256; an installed package's law's entry point, distribution and
    version; None for a built-in law."""
    if not isinstance(method, str) or method in LAWS:
        return None
    eps = _entry_points()
    if method in eps:
        ep = eps[method]
        dist = getattr(ep, "dist", None)
        return {"entry_point": f"{ep.name} = {ep.value}",
                "distribution": getattr(dist, "name", None),
                "version": getattr(dist, "version", None)}
    if ":" in method:
        return load_law_file(method)[1]
    return None


def describe() -> list:
    """``[(name, summary)]`` of every registered law (for ``--help`` and the docs)."""
    out = [(name, summary) for name, (_, summary) in LAWS.items()]
    for name, ep in sorted(_entry_points().items()):
        out.append((name, f"from {ep.value}"))
    return out
