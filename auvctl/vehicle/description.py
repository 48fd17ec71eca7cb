"""What a vehicle model is: its declarations, the derivation of θ_i and φ_i, the checks, bounds.

A model file subclasses :class:`Vehicle` (the declarations are described in
:mod:`auvctl.vehicle`); everything the laws need is derived from its ``forces`` by CasADi and
checked here: θ_i and Θ_i of each actuated channel, the regressors φ_i (Eq. 19–20), linearity in
θ_i, and the bounds of θ_i from the parameters' bounds.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from ..errors import FieldError
from .expressions import _terms, _tex_ok, to_text

STATE_NAMES = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")
NX = len(STATE_NAMES)
CHANNELS = ("surge", "sway", "heave", "pitch", "yaw")     # the five equations, in ν order
ACTUATED = ("surge", "pitch", "yaw")                        # τ1, τ2, τ3
NU_OF = {"surge": "u", "sway": "v", "heave": "w", "pitch": "q", "yaw": "r"}
# Deviation classes (auvctl.params.Deviation): the belief is true·(1 − δ) with δ ≤ the class's
# δ_max; "hydrostatic" is not deviated but bounded by ± the restoring margin; "exact" is known.
DEVIATION_CLASSES = ("inertia", "rotational", "hydrostatic", "exact")
SIGNS = ("positive", "nonnegative", "any")
MAX_VERTICES = 4096          # 2^12: vertex enumeration of a lumped parameter's bounds
# names a parameter may not take: the attributes of AUVParams / ParamSymbols
RESERVED = frozenset({"vehicle", "to_vector", "from_vector", "to_dict", "replace", "scaled",
                      "nominal", "vector"})
N_LINEARITY_POINTS = 8       # random (x, θ) points of the check f − φᵀθ ≡ 0
# a model file's default gains (Vehicle.gains): the laws' keys and the vehicle they are for
GAIN_KEYS = ("kinematics", "diarc", "ismc", "vehicle")
DISTURBANCE_NAMES = ("none", "1", "2")      # the built-in disturbances a model may declare


class ModelError(FieldError):
    """A vehicle model that cannot be used; ``field`` is ``model``, ``value`` the file."""

    def __init__(self, value, why: str) -> None:
        super().__init__("model", value, why, "Vehicle")


@dataclass(frozen=True)
class Parameter:
    """One named physical parameter of a vehicle.

    ``deviation`` is the class the controller's belief errs in (see DEVIATION_CLASSES);
    ``sign`` constrains the value ("positive" for inertias, "nonnegative" for damping that must
    not inject energy, "any" for couplings).
    """

    name: str
    nominal: float
    unit: str = ""
    deviation: str = "rotational"
    sign: str = "any"
    tex: str | None = None


@dataclass(frozen=True)
class Lumped:
    """A named expression of the parameters, a parameter of its own in the equations.

    ``expr(p)`` is written with ``p.<parameter>`` (numbers or CasADi symbols alike).
    """

    name: str
    expr: Callable
    label: str | None = None
    tex: str | None = None
    unit: str = ""


class State:
    """Attribute access to a state vector [x, y, z, θ, ψ, u, v, w, q, r]."""

    def __init__(self, x) -> None:
        for i, name in enumerate(STATE_NAMES):
            setattr(self, name, x[i])

    def __getattr__(self, name: str):
        raise AttributeError(f"the state has no {name!r}; it is {', '.join(STATE_NAMES)}")


class Values:
    """Attribute and item access to named parameter values (numbers or CasADi symbols)."""

    def __init__(self, values: dict, where: str = "the model") -> None:
        self._values = values
        self._where = where

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._values[name]
        except KeyError:
            raise _Undeclared(name, self._where, self._values) from None

    __getitem__ = __getattr__


class _Undeclared(AttributeError):
    def __init__(self, name: str, where: str, known=()) -> None:
        close = difflib.get_close_matches(name, list(known), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        super().__init__(f"{where} uses parameter {name!r}, which is not declared (every "
                         f"parameter needs a Parameter with a nominal value){hint}")
        self.name = name


class Vehicle:
    """Base class of a vehicle model; subclass it in a model file (see :mod:`auvctl.vehicle`).

    Class attributes to set: ``name``, ``parameters``, ``inertia``, and optionally ``lumped``,
    ``theta`` (channel → ordered θ names), ``limits`` (τ1max, τ2max, τ3max), ``reference``,
    and the vehicle's own defaults: ``gains`` (a dict ``{"kinematics": {...}, "diarc": {...},
    "ismc": {...}}`` or the name of such a JSON file beside the model file, used when a run
    gives no gains) and ``disturbance`` (``"none"``, ``"1"``, ``"2"`` or the name of a
    function ``f(t, nu, params)`` of the model file, used when a run asks for the model's,
    its default).
    Derived (read-only): :attr:`names`, :attr:`theta_names`, :attr:`sizes`, :meth:`regressors`,
    :meth:`default_gains`, :meth:`default_disturbance`.
    """

    name = "vehicle"
    parameters: tuple = ()
    lumped: tuple = ()
    inertia: dict = {}
    actuated: tuple = ACTUATED
    theta: dict | None = None
    limits: tuple | None = None
    reference: str = ""
    gains: dict | str | None = None   # the vehicle's default gains (dict or JSON file name)
    disturbance: str | None = None    # its default disturbance (none, 1, 2 or a function name)
    source: str | None = None        # set by load_vehicle: the file's path
    sha256: str | None = None        # and its SHA-256
    _code: bytes | None = None       # and its bytes (sent to Monte Carlo workers)
    _pickled_as: tuple | None = None  # (callable, args) remaking it: set by load_vehicle and
                                      # register_builtin (auvctl.vehicle.loading)

    def forces(self, s: State, p: Values) -> dict:
        """f of each channel (without τ and D) as CasADi expressions; override this."""
        raise NotImplementedError

    # -- identity --------------------------------------------------------------------------

    @cached_property
    def key(self) -> str:
        """Identifies the model by everything a build depends on: its parameters (names,
        nominal values, classes), inertias, θ_i, limits and the equations themselves. Two
        loads of one file, or a class redefined with other equations, are told apart by it."""
        self.validate()
        prim = Values({n: self._symbols[n] for n in self.names})
        text = repr((
            type(self).__qualname__, self.name,
            [(q.name, float(q.nominal), q.deviation, q.sign) for q in self.parameters],
            sorted(self.inertia.items()), self.theta_names, self.limits,
            [str(self._symbolic_forces[c]) for c in CHANNELS],
            [(lp.name, str(ca.SX(lp.expr(prim)))) for lp in self.lumped]))
        return hashlib.sha256(text.encode()).hexdigest()

    def __eq__(self, other) -> bool:
        return isinstance(other, Vehicle) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def __repr__(self) -> str:
        return f"<Vehicle {self.name!r}{' from ' + self.source if self.source else ''}>"

    def __reduce__(self):
        # a loaded model travels (to Monte Carlo workers, also on other hosts) as its file's
        # bytes, re-derived on arrival; a built-in one by name. Both are made by
        # auvctl.vehicle.loading, which imports this module, so it records how to remake them
        # in _pickled_as; any other vehicle is remade by its class
        if self._pickled_as is not None:
            return self._pickled_as
        return (type(self), ())

    def to_dict(self) -> dict:
        # the class by name only: a model file's module name depends on the load order
        return {"name": self.name, "path": self.source, "sha256": self.sha256,
                "class": type(self).__qualname__}

    # -- declared tables ---------------------------------------------------------------------

    @cached_property
    def names(self) -> tuple:
        """Parameter names in declaration order (the layout of a parameter vector)."""
        return tuple(par.name for par in self.parameters)

    @cached_property
    def by_name(self) -> dict:
        return {par.name: par for par in self.parameters}

    @cached_property
    def lumped_by_name(self) -> dict:
        return {lp.name: lp for lp in self.lumped}

    def nominal_values(self) -> dict:
        return {par.name: float(par.nominal) for par in self.parameters}

    def values(self, p) -> dict:
        """Every parameter and lumped parameter's value from ``p`` (attribute access)."""
        out = {name: getattr(p, name) for name in self.names}
        base = Values(dict(out), f"lumped parameter of {self.name!r}")  # Parameters only
        for lp in self.lumped:
            out[lp.name] = lp.expr(base)
        return out

    def label(self, name: str) -> str:
        lp = self.lumped_by_name.get(name)
        return (lp.label or lp.name) if lp else name

    def tex(self, name: str) -> str:
        """The declared TeX symbol, else the name with its underscores as one subscript
        (N_vr_2 → N_{vr,2})."""
        item = self.lumped_by_name.get(name) or self.by_name.get(name)
        if item is not None and item.tex:
            return item.tex
        head, *rest = (self.label(name) if name in self.lumped_by_name else name).split("_")
        return head + (f"_{{{','.join(rest)}}}" if rest else "")

    def unit(self, name: str) -> str:
        item = self.lumped_by_name.get(name) or self.by_name.get(name)
        return item.unit if item is not None else ""

    # -- derivation ----------------------------------------------------------------------------

    @cached_property
    def _symbols(self) -> dict:
        return {name: ca.SX.sym(name) for name in (*self.names, *self.lumped_by_name)}

    @cached_property
    def _state(self):
        # named symbols, so a refused term reads "-Xu*u^p", not "-Xu*x_5^p"
        return ca.vertcat(*[ca.SX.sym(n) for n in STATE_NAMES])

    @cached_property
    def _symbolic_forces(self) -> dict:
        """f per channel with every parameter and lumped parameter an independent symbol."""
        try:
            out = self.forces(State(ca.vertsplit(self._state)),
                              Values(self._symbols, f"forces() of {self.name!r}"))
        except _Undeclared as exc:
            raise ModelError(self.source or self.name, str(exc)) from None
        if not isinstance(out, dict):
            raise ModelError(self.source or self.name, "forces() must return a dict channel -> "
                             f"expression, got {type(out).__name__}")
        missing = [c for c in CHANNELS if c not in out]
        extra = [c for c in out if c not in CHANNELS]
        if missing or extra:
            why = (f"forces() lacks channel(s) {', '.join(missing)}" if missing else
                   f"forces() returns undeclared channel(s) {', '.join(map(str, extra))}")
            raise ModelError(self.source or self.name, f"{why}; the channels are "
                             f"{', '.join(CHANNELS)}")
        exprs = {}
        for c in CHANNELS:
            try:
                e = ca.SX(out[c])
            except Exception:
                e = None
            if e is None or not e.is_scalar():
                raise ModelError(self.source or self.name, f"forces()[{c!r}] must be one "
                                 f"scalar CasADi expression, got {type(out[c]).__name__}"
                                 + ("" if e is None else f" of shape {e.shape}"))
            exprs[c] = e
        return exprs

    @property
    def theta_names(self) -> tuple:
        """θ_i of each actuated channel: the names its f_i depends on, Θ_i last (Eq. 21)."""
        return self.validate()._theta_names

    @property
    def sizes(self) -> tuple:
        return tuple(len(th) for th in self.theta_names)

    @property
    def n_theta(self) -> int:
        return sum(self.sizes)

    @property
    def theta_slices(self) -> tuple:
        ends = np.cumsum((0, *self.sizes))
        return tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))

    def _depends(self, expr, names) -> list:
        return [n for n in names if ca.depends_on(expr, self._symbols[n])]

    def validate(self) -> Vehicle:
        """Every declaration and derivation check; raises :class:`ModelError`."""
        if "_theta_names" in self.__dict__:
            return self
        where = self.source or self.name
        self._check_declarations(where)
        self._check_lumped(where)
        forces = self._symbolic_forces
        allowed = {*self._symbols.values(), *ca.vertsplit(self._state)}
        order = (*self.names, *self.lumped_by_name)
        theta = []
        for c in CHANNELS:
            stray = [str(s) for s in ca.symvar(forces[c]) if not any(
                ca.is_equal(s, a) for a in allowed)]
            if stray:
                raise ModelError(where, f"channel {c} uses symbol(s) {', '.join(stray)} that are "
                                 "neither state nor declared parameters")
        self._check_finite(where, forces)
        for c in self.actuated:
            inertia = self.inertia[c]
            if ca.depends_on(forces[c], self._symbols[inertia]):
                raise ModelError(where, f"channel {c}'s f uses its own inertia parameter "
                                 f"{inertia!r}; write that term with another (lumped) parameter")
            deps = self._depends(forces[c], order)
            if self.theta and c in self.theta:
                given = tuple(self.theta[c])
                if (set(given) != {*deps, inertia} or len(set(given)) != len(given)
                        or given[-1] != inertia):
                    raise ModelError(where, f"theta[{c!r}] = {list(given)} must list the "
                                     f"parameters f_{c} depends on ({', '.join(deps)}) and end "
                                     f"with the inertia {inertia!r}")
                names = given
            else:
                names = (*deps, inertia)
            self._check_linear(where, c, forces[c], names[:-1])
            theta.append(tuple(names))
        self._theta_names = tuple(theta)
        return self

    def _check_declarations(self, where) -> None:
        if not self.parameters:
            raise ModelError(where, "declares no parameters")
        seen = set()
        for par in self.parameters:
            if not isinstance(par, Parameter):
                raise ModelError(where, f"parameters holds {par!r}, not a Parameter")
            if par.name in seen:
                raise ModelError(where, f"parameter {par.name!r} is declared twice")
            if (not par.name.isidentifier() or par.name.startswith("_")
                    or par.name in RESERVED):
                raise ModelError(where, f"parameter name {par.name!r} must be a unique Python "
                                 "identifier, not starting with '_' and none of "
                                 f"{', '.join(sorted(RESERVED))}")
            seen.add(par.name)
            ok = (isinstance(par.nominal, (int, float)) and not isinstance(par.nominal, bool)
                  and math.isfinite(par.nominal))
            if not ok:
                raise ModelError(where, f"parameter {par.name!r} has no finite nominal value "
                                 f"(got {par.nominal!r})")
            if par.deviation not in DEVIATION_CLASSES:
                raise ModelError(where, f"parameter {par.name!r}: deviation {par.deviation!r}; "
                                 f"allowed: {', '.join(DEVIATION_CLASSES)}")
            if par.tex is not None and not _tex_ok(par.tex):
                raise ModelError(where, f"parameter {par.name!r}: tex {par.tex!r} must be a "
                                 "LaTeX fragment with balanced braces and no &, % or #")
            if par.sign not in SIGNS:
                raise ModelError(where, f"parameter {par.name!r}: sign {par.sign!r}; allowed: "
                                 f"{', '.join(SIGNS)}")
            if (par.sign == "positive" and par.nominal <= 0) or \
                    (par.sign == "nonnegative" and par.nominal < 0):
                raise ModelError(where, f"parameter {par.name!r} is declared {par.sign} but "
                                 f"its nominal value is {par.nominal!r}")
        for lp in self.lumped:
            if (not isinstance(lp, Lumped) or not lp.name.isidentifier() or lp.name in seen
                    or lp.name.startswith("_") or lp.name in RESERVED):
                raise ModelError(where, f"lumped entry {lp!r} needs a unique identifier name")
            seen.add(lp.name)
        if self.limits is not None:
            lim = self.limits
            ok = (isinstance(lim, (tuple, list)) and len(lim) == 3
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                          and math.isfinite(v) and v > 0 for v in lim))
            if not ok:
                raise ModelError(where, f"limits = {lim!r}; allowed: three finite numbers > 0 "
                                 "(τ1max N, τ2max N·m, τ3max N·m)")
        self._check_defaults(where)
        if tuple(self.actuated) != ACTUATED:
            raise ModelError(where, f"actuated = {tuple(self.actuated)}; auvctl's kinematics "
                             f"law commands u, q, r, so the actuated channels are "
                             f"{', '.join(ACTUATED)}")
        if not isinstance(self.inertia, dict):
            raise ModelError(where, f"inertia must be a dict {{channel: parameter name}} for "
                             f"{', '.join(CHANNELS)}, got {type(self.inertia).__name__}")
        missing = [c for c in CHANNELS if c not in self.inertia]
        extra = [c for c in self.inertia if c not in CHANNELS]
        if missing or extra:
            why = (f"inertia lacks channel(s) {', '.join(missing)}" if missing else
                   f"inertia names undeclared channel(s) {', '.join(map(str, extra))}")
            raise ModelError(where, f"{why}; the channels are {', '.join(CHANNELS)}")
        for c, name in self.inertia.items():
            par = self.by_name.get(name)
            if par is None:
                raise ModelError(where, f"inertia of {c} is {name!r}, which is not a declared "
                                 "Parameter")
            if not par.nominal > 0:
                raise ModelError(where, f"inertia parameter {name!r} of {c} must be positive, "
                                 f"got {par.nominal!r}")
        twice = sorted({n for n in self.inertia.values()
                        if list(self.inertia.values()).count(n) > 1})
        if twice:
            raise ModelError(where, f"inertia parameter(s) {', '.join(twice)} serve more than "
                             "one channel; each channel needs its own Θ")
        extra = [c for c in (self.theta or {}) if c not in self.actuated]
        if extra:
            raise ModelError(where, f"theta names channel(s) {', '.join(map(str, extra))}; "
                             f"allowed: the actuated {', '.join(self.actuated)}")

    def _check_defaults(self, where) -> None:
        """``gains`` and ``disturbance``: their form here (a gains file is read when the gains
        are asked for, :meth:`default_gains`, so a model re-derived from its bytes on a worker
        needs no file beside it; the gains' values are checked by the run specification,
        which knows the laws' gain classes)."""
        if not (self.gains is None or isinstance(self.gains, str)):
            self._read_gains(where)
        d = self.disturbance
        if d is None:
            return
        if not isinstance(d, str) or not (d in DISTURBANCE_NAMES or d.isidentifier()):
            raise ModelError(where, f"disturbance = {d!r}; allowed: "
                             f"{', '.join(DISTURBANCE_NAMES)} or the name of a function "
                             "f(t, nu, params) defined in the model file")
        if d not in DISTURBANCE_NAMES and self.source is None:
            raise ModelError(where, f"disturbance = {d!r} names a function, which needs a "
                             "model file; allowed without one: " + ", ".join(DISTURBANCE_NAMES))

    def _read_gains(self, where):
        g = self.gains
        if g is None:
            return None
        shown = g
        if isinstance(g, str):
            base = Path(self.source).parent if self.source else Path.cwd()
            path = (base / g).expanduser()
            try:
                g = json.loads(path.read_text("utf-8"))
            except FileNotFoundError:
                raise ModelError(where, f"gains = {shown!r}: no such file (a JSON file, "
                                 "relative to the model file)") from None
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ModelError(where, f"gains = {shown!r}: not a readable JSON file "
                                 f"({' '.join(str(exc).split())})") from None
        if not isinstance(g, dict) or not all(
                isinstance(v, str) if k == "vehicle" else isinstance(v, dict)
                for k, v in g.items()) or set(g) - set(GAIN_KEYS):
            raise ModelError(where, f"gains = {shown!r}; allowed: a dict (or a JSON file of "
                             f"one) with keys among {', '.join(GAIN_KEYS)}, each law's an "
                             "object of its gains and 'vehicle' a name")
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in g.items()}

    def default_gains(self) -> dict | None:
        """The gains the model file declares (``gains``, read from its JSON file when it names
        one, relative to the model file), or None; a fresh dict each call. Raises
        :class:`ModelError` for a missing or malformed file."""
        self.validate()
        return self._read_gains(self.source or self.name)

    def default_disturbance(self) -> str | None:
        """The disturbance the model file declares, as a run specification writes it
        (``none``, ``1``, ``2`` or ``FILE.py:FUNC`` with the model file's path), or None."""
        self.validate()
        d = self.disturbance
        if d is None or d in DISTURBANCE_NAMES:
            return d
        return f"{self.source}:{d}"

    def _check_finite(self, where, forces) -> None:
        """Every f must be finite somewhere near the origin at the nominal values: a NaN
        constant comes from math.* or numpy applied to a CasADi symbol."""
        values = self.values(Values(self.nominal_values()))    # parameters, then lumped
        nominal = [float(v) for v in values.values()]
        syms = ca.vertcat(*[self._symbols[n] for n in values])
        rng = np.random.default_rng(1)
        points = [rng.normal(0.0, 0.3, NX) for _ in range(3)]
        for c in CHANNELS:
            f = ca.Function("f", [self._state, syms], [forces[c]])
            if not any(math.isfinite(float(f(x, nominal))) for x in points):
                raise ModelError(where, f"channel {c}'s f is not finite (NaN) at the nominal "
                                 "values: use CasADi functions (ca.sin, ca.fabs, ...) in "
                                 "forces(), not math.* or numpy")

    def _check_lumped(self, where) -> None:
        """Each lumped expression uses Parameters only, is finite at the nominal values and is
        multilinear, so the corners of the parameter box give its exact bounds."""
        prim = {n: self._symbols[n] for n in self.names}
        nominal = self.nominal_values()
        for lp in self.lumped:
            what = f"lumped parameter {lp.name!r}"
            try:
                e = ca.SX(lp.expr(Values(prim, what)))
                value = float(lp.expr(Values(nominal, what)))
            except _Undeclared as exc:
                hint = (" (a lumped expression may use Parameters only)"
                        if exc.name in self.lumped_by_name else "")
                raise ModelError(where, str(exc) + hint) from None
            except Exception as exc:
                raise ModelError(where, f"{what} raised {type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())}") from None
            if not e.is_scalar() or not math.isfinite(value):
                raise ModelError(where, f"{what} must be a finite scalar at the nominal values, "
                                 f"got {value!r}")
            deps = self._depends(e, self.names)
            if 2 ** len(deps) > MAX_VERTICES:
                raise ModelError(where, f"{what} depends on {len(deps)} parameters; at most 12 "
                                 "are supported")
            for n in deps:
                if ca.depends_on(ca.jacobian(e, prim[n]), prim[n]):
                    raise ModelError(where, f"{what} = {to_text(e)} is not multilinear in "
                                     f"{n!r}; its bounds are taken at the corners of the "
                                     "parameter box, which is exact only for sums and "
                                     "products of distinct parameters")

    def _check_linear(self, where, channel, f, names) -> None:
        """f must be φᵀθ exactly (Eq. 19): ∂f/∂θ free of θ, and nothing left over."""
        syms = [self._symbols[n] for n in names]
        theta = ca.vertcat(*syms) if syms else ca.SX(0, 1)
        J = ca.jacobian(f, theta)
        if ca.depends_on(J, theta):
            self._refuse_nonlinear(where, channel, f, names, syms, theta)
        # f − Jθ must vanish identically: a parameter-free part (a known term, a constant in
        # a product) or a parameter inside sign()/floor()/if_else (zero derivative) leaves a
        # remainder. Checked at random states and parameters.
        check = ca.Function("remainder", [self._state, theta], [f - ca.mtimes(J, theta), f])
        rng = np.random.default_rng(0)
        for _ in range(N_LINEARITY_POINTS):
            x = rng.normal(0.0, 0.5, NX)
            th = rng.choice((-1.0, 1.0), len(syms)) * 10.0 ** rng.uniform(-1, 2.5, len(syms))
            rem, fv = (float(v) for v in check(x, th))
            if math.isfinite(rem) and abs(rem) > 1e-9 * (1.0 + abs(fv)):
                free = next((t for t in _terms(f) if not ca.depends_on(t, theta)), None)
                if free is not None:
                    raise ModelError(where, f"channel {channel} has the term {to_text(free)} "
                                     "with no parameter; every term of an actuated channel "
                                     "needs one (f = φᵀθ, Eq. 19)")
                rest = ca.simplify(ca.substitute(f, theta, ca.DM.zeros(theta.shape)))
                part = (f": the part {to_text(rest)} has no parameter"
                        if not (rest.is_constant() and float(rest) == 0) else "")
                raise ModelError(where, f"channel {channel} is not φᵀθ{part} (a constant "
                                 "inside a product, or a parameter inside sign(), floor() or "
                                 "if_else, does not scale with its parameter; Eq. 19)")

    def _refuse_nonlinear(self, where, channel, f, names, syms, theta) -> None:
        for term in [*_terms(f), f]:
            grads = {n: ca.jacobian(term, sym) for n, sym in zip(names, syms, strict=True)}
            # a parameter the term is nonlinear in by itself (u^p), else a product (Xu·p)
            own = [n for n in names if ca.depends_on(grads[n], self._symbols[n])]
            cross = [n for n in names if ca.depends_on(grads[n], theta)]
            if own or cross:
                what = (f"nonlinear in {own[0]!r}" if own else
                        f"a product of parameters {' and '.join(map(repr, cross))} (declare "
                        "their product as one Lumped parameter)")
                raise ModelError(where, f"channel {channel} is not linear in its parameters: "
                                 f"term {to_text(term)} is {what} (f must be φᵀθ, Eq. 19)")

    def channel_force(self, i: int) -> ca.Function:
        """f_i(x, θ_i) of actuated channel ``i`` as a CasADi Function."""
        return self._channel_functions[i]

    @cached_property
    def _channel_functions(self) -> tuple:
        out = []
        for c, names in zip(self.actuated, self.theta_names, strict=True):
            # f_i depends on the state and θ_i only (validated), so θ_i is its whole input
            theta = ca.vertcat(*[self._symbols[n] for n in names])
            out.append(ca.Function(f"f_{c}", [self._state, theta], [self._symbolic_forces[c]],
                                   ["state", "theta"], ["f"]))
        return tuple(out)

    @cached_property
    def _regressor_function(self) -> ca.Function:
        nd = ca.SX.sym("nu_d_dot", len(self.actuated))
        phis = []
        for i, (c, names) in enumerate(zip(self.actuated, self.theta_names, strict=True)):
            theta = ca.vertcat(*[self._symbols[n] for n in names])
            inertia = self._symbols[names[-1]]
            # Eq. 19–20: φ_i = ∂/∂θ_i [f_i − Θ_i ν̇_d,i]; linear, so free of θ_i (validated)
            phis.append(ca.jacobian(self._symbolic_forces[c] - inertia * nd[i], theta).T)
        return ca.Function("regressors", [self._state, nd], phis, ["state", "nu_d_dot"],
                           [f"phi{i + 1}" for i in range(len(phis))])

    def regressors(self, state, nu_d_dot) -> tuple:
        """φ1, φ2, φ3 (Eq. 20) at ``state`` with ν̇_d = ``nu_d_dot`` (CasADi or numbers)."""
        return tuple(self._regressor_function(state, nu_d_dot))

    def symbolic_regressors(self) -> dict:
        """Per actuated channel: φ_i as SX in named state symbols and ν̇_d, and θ_i's names."""
        named = ca.vertcat(*[ca.SX.sym(n) for n in STATE_NAMES])
        nd = ca.vertcat(*[ca.SX.sym(f"{NU_OF[c]}_d_dot") for c in self.actuated])
        phis = self.regressors(named, nd)
        return {c: {"phi": ca.vertsplit(phi), "theta": list(names)}
                for c, phi, names in zip(self.actuated, phis, self.theta_names, strict=True)}

    # -- numbers -------------------------------------------------------------------------

    def theta_values(self, p) -> tuple:
        """θ_i of each actuated channel for parameter values ``p`` (attribute access)."""
        vals = self.values(p)
        return tuple([vals[n] for n in names] for names in self.theta_names)

    def theta_bounds(self, lo: dict, hi: dict) -> tuple:
        """Bounds of each θ_i from primitive bounds: exact for a parameter, by enumerating
        the vertices of the box for a lumped one (exact when it is multilinear, e.g. m33 − m11).
        """
        mins, maxs = [], []
        for names in self.theta_names:
            a, b = [], []
            for n in names:
                if n in self.by_name:
                    a.append(lo[n])
                    b.append(hi[n])
                    continue
                lmin, lmax = self._lumped_range(n, lo, hi)
                a.append(lmin)
                b.append(lmax)
            mins.append(np.array(a, dtype=float))
            maxs.append(np.array(b, dtype=float))
        return mins, maxs

    @cached_property
    def _lumped_deps(self) -> dict:
        """The parameters each lumped expression depends on (the corners of its bounds)."""
        prim = Values({n: self._symbols[n] for n in self.names})
        return {lp.name: self._depends(ca.SX(lp.expr(prim)), self.names) for lp in self.lumped}

    def _lumped_range(self, name: str, lo: dict, hi: dict) -> tuple:
        lp = self.lumped_by_name[name]
        deps = self._lumped_deps[name]
        values = []
        for corner in itertools.product((0, 1), repeat=len(deps)):
            point = {n: (hi[n] if k else lo[n]) for n, k in zip(deps, corner, strict=True)}
            values.append(float(lp.expr(Values({**{n: lo[n] for n in self.names}, **point}))))
        return min(values), max(values)
