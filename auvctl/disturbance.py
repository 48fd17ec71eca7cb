"""External disturbances D(t, ν, params) = [Du, Dv, Dw, Dq, Dr] as CasADi expressions.

``nu`` is a CasADi column [u, v, w, q, r]; ``params`` exposes the true vehicle's parameters
as attributes (``params.m11``... for the paper's vehicle) and its model as
``params.vehicle``; :func:`auvctl.params.inertia_of` gives a channel's inertia for any
vehicle. The paper's disturbances take optional phases of their sinusoids (zero reproduces
the paper) so Monte Carlo studies can vary them without a new expression.

Bad input raises :class:`auvctl.errors.FieldError`; a disturbance function that fails or
returns the wrong shape names the field ``disturbance``, as every front end does.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from .errors import FieldError, check_choice, check_sequence, numpy_on_casadi, user_code_error
from .params import ParamSymbols, inertia_of

N_PHASES = 2  # phases of the 0.3 rad/s and the 0.1 rad/s components


@dataclass(frozen=True)
class Disturbance:
    """A disturbance model.

    Parameters
    ----------
    name : str
        Label for results.
    func : callable
        ``func(t, nu, params, phase) -> 5 expressions`` (N, N, N, N·m, N·m).
    phase : tuple of float
        Phases (rad) fed to ``func`` as a numeric input of the step function; their count is
        fixed by the model (``len(phase)``).
    """

    name: str
    func: Callable
    phase: tuple = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "phase", check_sequence(
            self.phase, "phase", None, "Disturbance", what="finite numbers (rad)"))

    def expr(self, t, nu, params, phase=None):
        """Symbolic D (5×1); ``phase`` defaults to the stored numeric phases."""
        if phase is None:
            phase = self.phase
        try:
            with numpy_on_casadi():                    # np.sin(t) gives the CasADi expression
                out = self.func(t, nu, params, phase)
        except Exception as exc:
            raise FieldError("disturbance", self.name, user_code_error(exc, "a CasADi symbol"),
                             "Disturbance") from exc
        if not isinstance(out, (tuple, list)) or len(out) != 5:
            raise FieldError("disturbance", self.name, "must return (Du, Dv, Dw, Dq, Dr), got "
                             f"{type(out).__name__}"
                             + (f" of length {len(out)}" if hasattr(out, "__len__") else ""),
                             "Disturbance")
        try:
            d = ca.vertcat(*[ca.SX(o) if not isinstance(o, (ca.SX, ca.MX)) else o for o in out])
        except Exception as exc:
            raise FieldError("disturbance", self.name, "must return CasADi expressions or "
                             f"numbers: {exc}", "Disturbance") from exc
        if d.shape != (5, 1):
            raise FieldError("disturbance", self.name, f"must return five scalars, got shape "
                             f"{d.shape}", "Disturbance")
        return d

    def with_phase(self, phase) -> Disturbance:
        phase = check_sequence(phase, "phase", len(self.phase), "Disturbance.with_phase",
                               what=f"finite numbers (rad), the phases of disturbance "
                                    f"{self.name!r}")
        return Disturbance(self.name, self.func, phase)

    def evaluate(self, t: float, nu, params) -> np.ndarray:
        """Numeric D at time ``t`` (s) and velocities ``nu`` (5,) for true ``params``."""
        ts = ca.SX.sym("t")
        nus = ca.SX.sym("nu", 5)
        f = ca.Function("disturbance", [ts, nus],
                        [self.expr(ts, nus, ParamSymbols(params.to_vector(), params.vehicle))],
                        ["t", "nu"], ["D"])
        return f(float(t), np.asarray(nu, dtype=float)).full().ravel()


def _none(t, nu, params, phase):
    return 0, 0, 0, 0, 0


def _paper1(t, nu, params, phase):
    """Eq. (34): time-varying and velocity-dependent."""
    s3, c3 = ca.sin(0.3 * t + phase[0]), ca.cos(0.3 * t + phase[0])
    s1, c1 = ca.sin(0.1 * t + phase[1]), ca.cos(0.1 * t + phase[1])
    u, v, w, q, r = (nu[i] for i in range(5))
    return (20 * s3 + 2 * c1 + 20 * u ** 2 + 2,
            15 * s3 + 1.5 * c1 + 15 * v ** 2 + 1.5,
            15 * s3 + 1.5 * c1 + 15 * w ** 2 + 1.5,
            30 * c3 + 6 * s1 + 30 * q ** 2 + 6,
            30 * c3 + 6 * s1 + 30 * r ** 2 + 6)


def _paper2(t, nu, params, phase):
    """Eq. (35): proportional to the true inertias (m11, m22, m33, m55, m66 for the paper's
    vehicle; each channel's declared inertia for another model)."""
    s3, c3 = ca.sin(0.3 * t + phase[0]), ca.cos(0.3 * t + phase[0])
    m = {c: inertia_of(params, c) for c in ("surge", "sway", "heave", "pitch", "yaw")}
    return (m["surge"] * (0.1 * s3 + 0.01),
            0.5 * m["sway"] * (0.1 * s3 + 0.01),
            0.5 * m["heave"] * (0.1 * s3 + 0.01),
            4 * m["pitch"] * (0.1 * c3 + 0.01),
            4 * m["yaw"] * (0.1 * c3 + 0.01))


def none() -> Disturbance:
    return Disturbance("none", _none)


def paper(number: int, phase=(0.0, 0.0)) -> Disturbance:
    """Disturbance 1 (Eq. 34) or 2 (Eq. 35) of the paper."""
    check_choice(number, "number", (1, 2), "disturbance.paper")
    if number == 1:
        return Disturbance("1", _paper1, tuple(phase))
    return Disturbance("2", _paper2, tuple(phase))


def user(func: Callable, name: str | None = None) -> Disturbance:
    """Wrap a user function ``func(t, nu, params) -> (Du, Dv, Dw, Dq, Dr)``."""
    if not callable(func):
        raise FieldError("func", func, f"must be a callable f(t, nu, params), got a "
                         f"{type(func).__name__}", "disturbance.user")
    return Disturbance(name or getattr(func, "__name__", "user"),
                       lambda t, nu, params, phase: func(t, nu, params))


def resolve(spec) -> Disturbance:
    """``None``/"none", 1, 2, "1", "2", a Disturbance, or a callable ``f(t, nu, params)``."""
    if isinstance(spec, Disturbance):
        return spec
    if spec is None or spec == "none":
        return none()
    if isinstance(spec, (int, str)) and str(spec) in ("1", "2") and not isinstance(spec, bool):
        return paper(int(spec))
    if callable(spec):
        return user(spec)
    raise FieldError("disturbance", spec, "allowed: None, 'none', 1, 2, '1', '2', a Disturbance "
                     "or a callable f(t, nu, params)", "disturbance.resolve")
