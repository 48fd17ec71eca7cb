"""The one exception type for bad input, shared by every layer, and the checkers that raise it.

A :class:`FieldError` names the field, the value and what is allowed, so that each front end
can put its own name on the field (the CLI maps field → flag in one table) without rewriting
messages.

The checkers (:func:`check_number`, :func:`check_int`, :func:`check_choice`,
:func:`check_bool`, :func:`check_sequence`) are the one definition of "a finite number", "an
integer" and so on: each returns the accepted value and raises :class:`FieldError` otherwise.
A ``bool`` is never a number (``True`` is not ``1`` here); numpy numbers are numbers.

This module is the bottom layer: it imports nothing of auvctl.
"""

from __future__ import annotations

import contextlib
import math
import re
import warnings

import numpy as np

__all__ = ["FieldError", "check_number", "check_int", "check_choice", "check_bool",
           "check_sequence"]


class FieldError(ValueError):
    """A bad value of a named field.

    Attributes
    ----------
    field : str
        The field's name, e.g. ``"dt"``.
    value : object
        The value given.
    why : str
        Why it is refused and what is allowed.
    owner : str
        The object the field belongs to (``"Scenario"``, ``"RunSpec"``), or "".
    """

    def __init__(self, field: str, value, why: str, owner: str = "") -> None:
        self.field, self.value, self.why, self.owner = field, value, why, owner
        super().__init__(f"{owner + '.' if owner else ''}{field}: {value!r}: {why}")

    def __reduce__(self):
        # Rebuilt from its attributes, not by calling __init__ with the message (a subclass may
        # take other arguments), so that it crosses process boundaries (worker pools).
        return (_rebuild, (type(self), self.args, self.__dict__))


def _rebuild(cls, args, state):
    exc = cls.__new__(cls, *args)
    exc.args = args
    exc.__dict__.update(state)
    return exc


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) \
        and not isinstance(value, bool)


def _range(lower, upper) -> str:
    """The text of a range (' > 0', ' in [0, 1)' or '') from (bound, inclusive) pairs."""
    if lower and upper:
        return (f" in {'[' if lower[1] else '('}{lower[0]:g}, "
                f"{upper[0]:g}{']' if upper[1] else ')'}")
    if lower:
        return f" {'>=' if lower[1] else '>'} {lower[0]:g}"
    if upper:
        return f" {'<=' if upper[1] else '<'} {upper[0]:g}"
    return ""


def _bounds(positive, nonnegative, minimum, maximum, below):
    """The lower and upper bound as (value, inclusive) or None."""
    lows = ([(0, False)] if positive else []) + ([(0, True)] if nonnegative else []) \
        + ([] if minimum is None else [(minimum, True)])
    highs = ([] if maximum is None else [(maximum, True)]) \
        + ([] if below is None else [(below, False)])
    if len(lows) > 1 or len(highs) > 1:
        raise TypeError("give at most one of positive, nonnegative, minimum and at most one of "
                        "maximum, below")
    return (lows[0] if lows else None), (highs[0] if highs else None)


def _inside(x: float, lower, upper) -> bool:
    if lower and not (x >= lower[0] if lower[1] else x > lower[0]):
        return False
    return not (upper and not (x <= upper[0] if upper[1] else x < upper[0]))


def _finite(value) -> float | None:
    """``float(value)`` for a finite number (not a bool), else None."""
    if not _is_number(value):
        return None
    try:
        x = float(value)
    except OverflowError:             # an int too large for a float
        return None
    return x if math.isfinite(x) else None


def check_number(value, field: str, owner: str = "", *, positive: bool = False,
                 nonnegative: bool = False, minimum: float | None = None,
                 maximum: float | None = None, below: float | None = None,
                 note: str = "") -> float:
    """A finite real number, optionally within bounds.

    Parameters
    ----------
    value : object
        The value to check: an ``int``, ``float`` or numpy number (not a ``bool``), finite.
    field, owner : str
        Named in the :class:`FieldError` (see there).
    positive, nonnegative : bool
        Require > 0, or >= 0.
    minimum, maximum : float, optional
        Require >= ``minimum``, <= ``maximum`` (inclusive).
    below : float, optional
        Require < ``below`` (exclusive upper bound).
    note : str
        Said in parentheses after what is allowed (a unit, "an inertia").

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    FieldError
        ``why`` reads e.g. "must be a finite number in [0, 1)".
    """
    lower, upper = _bounds(positive, nonnegative, minimum, maximum, below)
    x = _finite(value)
    if x is None or not _inside(x, lower, upper):
        why = f"must be a finite number{_range(lower, upper)}"
        if note:
            why += f" ({note})"
        if isinstance(value, (bool, np.bool_)):
            why += ", not a bool"
        raise FieldError(field, value, why, owner)
    return x


def check_int(value, field: str, owner: str = "", *, minimum: int | None = None) -> int:
    """An integer (``int`` or numpy integer, not a ``bool`` nor a float such as ``2.0``).

    Parameters
    ----------
    value : object
    field, owner : str
        Named in the :class:`FieldError`.
    minimum : int, optional
        Require >= ``minimum``.

    Returns
    -------
    int
        ``int(value)``.
    """
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) \
            or (minimum is not None and value < minimum):
        why = "must be an integer" + ("" if minimum is None else f" >= {minimum}")
        if isinstance(value, (bool, np.bool_)):
            why += ", not a bool"
        raise FieldError(field, value, why, owner)
    return int(value)


def check_choice(value, field: str, allowed, owner: str = ""):
    """One of ``allowed`` (compared with ``==``; a ``bool`` only if a ``bool`` is allowed).

    Parameters
    ----------
    value : object
    field : str
    allowed : iterable
        The allowed values, listed in the message ("allowed: paper, none, random").
    owner : str

    Returns
    -------
    object
        ``value`` itself.
    """
    allowed = tuple(allowed)
    try:
        ok = value in allowed
    except TypeError:                 # e.g. an unhashable value against a set-like
        ok = False
    if ok and isinstance(value, (bool, np.bool_)):
        ok = any(isinstance(a, (bool, np.bool_)) for a in allowed)
    if not ok:
        raise FieldError(field, value, f"allowed: {', '.join(str(a) for a in allowed)}", owner)
    return value


def check_bool(value, field: str, owner: str = "") -> bool:
    """``True`` or ``False`` (a numpy bool too; not ``0``/``1`` nor a string).

    Returns
    -------
    bool
    """
    if not isinstance(value, (bool, np.bool_)):
        raise FieldError(field, value, "must be True or False", owner)
    return bool(value)


def check_sequence(value, field: str, n: int | None, owner: str = "", *,
                   what: str = "finite numbers", positive: bool = False,
                   nonnegative: bool = False) -> tuple:
    """``n`` finite numbers: a list, tuple or numpy array (read flat).

    Parameters
    ----------
    value : object
    field, owner : str
        Named in the :class:`FieldError`; ``value`` there is the whole sequence.
    n : int or None
        The required length; None for any length.
    what : str
        What the entries are, for the message: "must be 3 {what}" (e.g. ``"finite numbers
        (surge, pitch, yaw)"``).
    positive, nonnegative : bool
        Require every entry > 0, or >= 0.

    Returns
    -------
    tuple of float
    """
    lower, _ = _bounds(positive, nonnegative, None, None, None)
    why = f"must be {'' if n is None else f'{n} '}{what}"
    if lower:
        why += f", each{_range(lower, None)}"
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        items = list(value.ravel())
    elif isinstance(value, (list, tuple)):
        items = list(value)
    else:
        raise FieldError(field, value, why, owner)
    if n is not None and len(items) != n:
        raise FieldError(field, value, f"{why} (got {len(items)})", owner)
    out = []
    for i, item in enumerate(items):
        x = _finite(item[()] if isinstance(item, np.ndarray) and item.ndim == 0 else item)
        if x is None or not _inside(x, lower, None):
            raise FieldError(field, value, f"{why} (entry {i} is {item!r})", owner)
        out.append(x)
    return tuple(out)


# --------------------------------------------------------------- user functions on CasADi

# CasADi's 18-line FutureWarning when a numpy function meets a CasADi value (np.sin(t)): the
# result is the CasADi expression (CasADi's legacy numpy behaviour, which auvctl relies on).
_CASADI_NUMPY_NOTICE = r"\s*casadi: a numpy function was called on a casadi value"


@contextlib.contextmanager
def numpy_on_casadi():
    """Call user functions that apply numpy functions to CasADi symbols (``np.sin(t)``)
    without CasADi's notice about its numpy behaviour: ``np.sin``, ``np.exp``, ``np.sqrt``,
    ``np.where`` … on a CasADi value give the CasADi expression, so they simply work."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_CASADI_NUMPY_NOTICE, category=FutureWarning)
        yield


def user_code_error(exc: BaseException, symbol: str = "the CasADi time symbol") -> str:
    """One line on why a user function failed on CasADi symbols (``symbol`` names them), and
    what to write instead."""
    text = " ".join(str(exc).split())
    m = re.search(r"numpy\.([A-Za-z_][\w.]*)", text)
    if isinstance(exc, TypeError) and m and ("casadi" in text.lower()
                                             or "__array_function__" in text):
        name = m.group(1).removesuffix(".__call__")
        return (f"calls numpy.{name} on {symbol}, and CasADi has no equivalent "
                "of it; write that part with CasADi operations (import casadi as ca: ca.sin, "
                "ca.if_else, ca.interpolant, ...); numpy functions that CasADi has (np.sin, "
                "np.exp, np.sqrt, np.where ...) work")
    if "truth value" in text and "casadi" in text.lower():
        return (f"compares {symbol} in a Python if/and/or/min/max, which has no "
                "value while the expression is built; use ca.if_else(condition, a, b), "
                "ca.fmin/ca.fmax or auvctl.reference.piecewise")
    return f"raised {type(exc).__name__}: {text}"
