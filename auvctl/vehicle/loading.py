"""Loading model files: :func:`load_vehicle`, the built-in registry, and the way back from pickles.

A file is imported once per content (path and SHA-256); its vehicle pickles as the file's bytes
and is re-derived where it is unpickled (:func:`_from_pickle`), so Monte Carlo workers, also on
other hosts, need not have the file. A built-in vehicle (:func:`register_builtin`) pickles by
name.
"""

from __future__ import annotations

import hashlib
import itertools
import sys
import traceback
import types
from pathlib import Path

from .description import DISTURBANCE_NAMES, ModelError, Vehicle

MODEL_PREFIX = "_auvctl_model_"
_MODULES = itertools.count()
_LOADED: dict = {}           # (path, SHA-256) → Vehicle: a file is imported once per content
_BUILTIN: dict = {}          # name → built-in Vehicle (auvctl.vehicles registers them)


def load_vehicle(path) -> Vehicle:
    """Import a model file and return its vehicle, validated.

    The file defines one :class:`Vehicle` subclass (or an instance named ``VEHICLE``). Every
    failure is a :class:`ModelError` with one line: the file's line and exception when it does
    not import, or what is wrong with the model.
    """
    shown = str(path)
    file = Path(path).expanduser()
    if not file.is_file():
        raise ModelError(shown, "no such file (a Python file defining a Vehicle subclass)")
    file = file.resolve()
    try:
        source = file.read_bytes()
    except OSError as exc:
        raise ModelError(shown, f"cannot be read: {exc.strerror}") from None
    return _from_source(source, file, shown)


def _from_source(source: bytes, file: Path, shown: str) -> Vehicle:
    """The vehicle of a model file's bytes ``source`` (named ``file`` in messages)."""
    sha = hashlib.sha256(source).hexdigest()
    if (str(file), sha) in _LOADED:
        return _LOADED[str(file), sha]
    name = f"{MODEL_PREFIX}{next(_MODULES)}"
    module = types.ModuleType(name)
    module.__file__ = str(file)
    sys.modules[name] = module      # classes of the file pickle and introspect by module
    try:
        exec(compile(source, str(file), "exec"), module.__dict__)
    except (Exception, SystemExit) as exc:
        raise ModelError(shown, f"importing it raised {type(exc).__name__} at line "
                         f"{_line_in(exc, file)}: {' '.join(str(exc).split())}") from None
    vehicle = _find_vehicle(module, shown)
    vehicle.source = str(file)
    vehicle.sha256 = sha
    vehicle._code = source
    vehicle._pickled_as = (_from_pickle, (str(file), source))
    try:
        vehicle.validate()
    except ModelError as exc:
        raise ModelError(shown, exc.why) from None
    except Exception as exc:        # user code inside forces() or a lumped expression
        raise ModelError(shown, f"deriving the model raised {type(exc).__name__} at line "
                         f"{_line_in(exc, file)}: {' '.join(str(exc).split())}") from None
    name = vehicle.disturbance
    if name is not None and name not in DISTURBANCE_NAMES and not callable(
            getattr(module, name, None)):
        raise ModelError(shown, f"disturbance = {name!r}: the file defines no function "
                         f"{name!r} (a function f(t, nu, params) -> (Du, Dv, Dw, Dq, Dr))")
    _LOADED[str(file), sha] = vehicle
    return vehicle


def _from_pickle(path: str, code: bytes) -> Vehicle:
    """A pickled model file: re-derived from the bytes it was loaded from (the file need not
    exist where it is unpickled)."""
    return _from_source(code, Path(path), path)


def register_builtin(name: str, vehicle: Vehicle) -> Vehicle:
    """Make ``vehicle`` a built-in (``--model NAME``), pickled by name."""
    _BUILTIN[name] = vehicle.validate()
    if vehicle._pickled_as is None:     # a loaded file's vehicle still travels as its bytes
        vehicle._pickled_as = (_builtin, (name,))
    return vehicle


def _builtin(name: str) -> Vehicle:
    return _BUILTIN[name]


def _line_in(exc: BaseException, file: Path) -> str:
    if isinstance(exc, SyntaxError) and exc.lineno is not None:
        return str(exc.lineno)
    lines = [fr.lineno for fr in traceback.extract_tb(exc.__traceback__)
             if Path(fr.filename).resolve() == file]
    return str(lines[-1]) if lines else "?"


def _find_vehicle(module, shown: str) -> Vehicle:
    found = getattr(module, "VEHICLE", None)
    if isinstance(found, Vehicle):
        return found
    classes = [v for v in vars(module).values() if isinstance(v, type) and issubclass(v, Vehicle)
               and v is not Vehicle and v.__module__ == module.__name__]
    if len(classes) != 1:
        why = ("defines no Vehicle subclass" if not classes else
               f"defines {len(classes)} Vehicle subclasses "
               f"({', '.join(c.__name__ for c in classes)}); set VEHICLE = one of them()")
        raise ModelError(shown, why)
    try:
        return classes[0]()
    except Exception as exc:
        raise ModelError(shown, f"{classes[0].__name__}() raised {type(exc).__name__}: "
                         f"{exc}") from None
