"""Vehicle parameter values, the controller's belief about them, and the parameter bounds.

Values belong to a vehicle model (:mod:`auvctl.vehicle`); without one it is the paper's
(:mod:`auvctl.vehicles.paper`). All values are SI. The module-level tables below (``FIELDS``,
``HYDRO``, ``LUMPED_SIZES``) describe the paper's vehicle and are kept for code written against
it; vehicle-generic code asks the vehicle (``params.vehicle.sizes``). Bad values raise
:class:`auvctl.errors.FieldError` naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import FieldError, check_choice, check_number
from .vehicle import Vehicle
from .vehicles import BUILTIN, PAPER, resolve

# The paper's vehicle, derived from its model file (the one source of truth)
FIELDS = PAPER.names
# its hydrodynamic coefficients: deviation class "rotational" without the inertias m55, m66
HYDRO = tuple(n for n in FIELDS if PAPER.by_name[n].deviation == "rotational"
              and n not in PAPER.inertia.values())
LUMPED_SIZES = PAPER.sizes                    # (5, 5, 4)


class AUVParams:
    """Parameter values of one vehicle model (Eq. 2 for the paper's vehicle).

    ``AUVParams(m11=..., ..., restoring=...)`` is the paper's vehicle;
    ``AUVParams(vehicle=v, **values)`` any model's. Every declared parameter must be given;
    inertias must be positive and a parameter declared "nonnegative" (the paper's drag and
    restoring coefficients: a negative drag would inject energy) must be ≥ 0. Values are read
    as attributes (``p.m11``) and the object is immutable and comparable.
    """

    __slots__ = ("vehicle", "_values")

    def __init__(self, vehicle: Vehicle | None = None, **values) -> None:
        vehicle = PAPER if vehicle is None else vehicle.validate()
        unknown = sorted(set(values) - set(vehicle.names))
        if unknown:
            raise FieldError(unknown[0], values[unknown[0]], f"unknown field(s) {unknown} for "
                             f"vehicle {vehicle.name!r}; allowed: {', '.join(vehicle.names)}",
                             "AUVParams")
        missing = [n for n in vehicle.names if n not in values]
        if missing:
            raise FieldError(missing[0], None, f"not given: AUVParams for vehicle "
                             f"{vehicle.name!r} lacks {', '.join(missing)}", "AUVParams")
        inertias = set(vehicle.inertia.values())
        for name in vehicle.names:
            sign = "positive" if name in inertias else vehicle.by_name[name].sign
            check_number(values[name], name, "AUVParams", positive=sign == "positive",
                         nonnegative=sign == "nonnegative",
                         note="an inertia" if name in inertias else "")
        object.__setattr__(self, "vehicle", vehicle)
        object.__setattr__(self, "_values", {n: values[n] for n in vehicle.names})

    def __getattr__(self, name: str):
        try:
            return object.__getattribute__(self, "_values")[name]
        except KeyError:
            raise AttributeError(f"vehicle {self.vehicle.name!r} has no parameter {name!r}") \
                from None

    def __setattr__(self, name, value):
        raise AttributeError("AUVParams is immutable; use scaled() or replace()")

    def __eq__(self, other) -> bool:
        return (isinstance(other, AUVParams) and self.vehicle == other.vehicle
                and self._values == other._values)

    def __hash__(self) -> int:
        return hash((self.vehicle, tuple(self._values.items())))

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v!r}" for k, v in self._values.items())
        tag = "" if self.vehicle == PAPER else f"vehicle={self.vehicle.name!r}, "
        return f"AUVParams({tag}{body})"

    def __reduce__(self):
        return (_rebuild, (self.vehicle, self._values))

    @classmethod
    def nominal(cls, vehicle: Vehicle | None = None) -> AUVParams:
        """The vehicle's nominal values; the paper's vehicle (Pettersen & Egeland 1999) by
        default (docs/paper.md, "The nominal vehicle": ``restoring`` = 0.02 m × 1813 N).
        """
        vehicle = PAPER if vehicle is None else vehicle
        return cls(vehicle, **vehicle.nominal_values())

    def to_vector(self) -> np.ndarray:
        """Values in the vehicle's declaration order (the paper's: :data:`FIELDS`)."""
        return np.array(list(self._values.values()), dtype=float)

    @classmethod
    def from_vector(cls, vec, vehicle: Vehicle | None = None) -> AUVParams:
        vehicle = PAPER if vehicle is None else vehicle
        why = (f"must be {len(vehicle.names)} numbers, the parameters of vehicle "
               f"{vehicle.name!r} in declaration order")
        try:
            flat = np.asarray(vec, dtype=float).ravel()
        except (TypeError, ValueError):
            raise FieldError("vec", vec, why, "AUVParams") from None
        if flat.shape != (len(vehicle.names),):
            raise FieldError("vec", vec, f"{why} (got shape {flat.shape})", "AUVParams")
        return cls(vehicle, **{f: float(v) for f, v in zip(vehicle.names, flat, strict=True)})

    def to_dict(self) -> dict:
        return dict(self._values)

    def replace(self, **values) -> AUVParams:
        return AUVParams(self.vehicle, **{**self._values, **values})

    def scaled(self, factors: dict) -> AUVParams:
        """A copy with each named field multiplied by its factor."""
        unknown = sorted(set(factors) - set(self.vehicle.names))
        if unknown:
            raise FieldError(unknown[0], factors[unknown[0]], f"unknown field(s) {unknown} for "
                             f"vehicle {self.vehicle.name!r}; allowed: "
                             f"{', '.join(self.vehicle.names)}", "AUVParams.scaled")
        return self.replace(**{k: self._values[k] * v for k, v in factors.items()})


def _rebuild(vehicle, values):
    return AUVParams(vehicle, **values)


class ParamSymbols:
    """Attribute access to a symbolic (or numeric) parameter vector in a vehicle's order.

    Lets the same Python expression (a disturbance, the dynamics) use ``p.m11`` whether ``p``
    holds CasADi symbols inside a step function or plain numbers.
    """

    def __init__(self, vec, vehicle: Vehicle | None = None) -> None:
        self._vec = vec
        self.vehicle = PAPER if vehicle is None else vehicle
        for i, name in enumerate(self.vehicle.names):
            setattr(self, name, vec[i])

    @property
    def vector(self):
        return self._vec


def vehicle_from_record(record) -> Vehicle:
    """The vehicle a saved record names: built-in by name, else its model file (re-loaded)."""
    if not record or record.get("path") is None:
        name = (record or {}).get("name", "paper")
        if name not in BUILTIN:
            raise FieldError("name", name, "is not a built-in vehicle and the record has no "
                             f"file (path); built in: {', '.join(BUILTIN)}",
                             "params.vehicle_from_record")
        return BUILTIN[name]
    vehicle = resolve(record["path"])
    if record.get("sha256") and vehicle.sha256 != record["sha256"]:
        raise FieldError("path", record["path"], "the model file changed since the run "
                         "(SHA-256 differs)", "params.vehicle_from_record")
    return vehicle


def inertia_of(p, channel: str):
    """Θ of ``channel`` (surge, sway, heave, pitch, yaw) for values ``p`` of any vehicle."""
    return getattr(p, p.vehicle.inertia[channel])


def lumped(p) -> tuple:
    """θ_i of each actuated channel (Eq. 21 for the paper) from parameter values ``p``."""
    return p.vehicle.theta_values(p)


@dataclass(frozen=True)
class Deviation:
    """Fractional deviations δ of the controller's belief: belief = true × (1 − δ).

    ``inertia`` applies to the parameters of deviation class "inertia" (the paper's m11, m22,
    m33); ``rotational`` to class "rotational" (m55, m66 and every hydrodynamic coefficient:
    the paper's "30 % on m44 [read m66], m55 and the hydrodynamic coefficients"). Classes
    "hydrostatic" (the restoring coefficient) and "exact" are never deviated.
    """

    inertia: float = 0.10
    rotational: float = 0.30

    def __post_init__(self) -> None:
        for name in ("inertia", "rotational"):
            check_number(getattr(self, name), name, "Deviation", minimum=0, below=1)

    def max_for(self, field: str, vehicle: Vehicle | None = None) -> float:
        cls = (PAPER if vehicle is None else vehicle).by_name[field].deviation
        return {"inertia": self.inertia, "rotational": self.rotational}.get(cls, 0.0)


DeviationMode = Literal["paper", "none", "random"]


@dataclass(frozen=True)
class Belief:
    """The controller's model of the vehicle, with the bounds of Ω_θ that contain the truth.

    Attributes
    ----------
    params : AUVParams
        The controller's belief (nominal model used by every dynamics law).
    lo, hi : tuples in the vehicle's parameter order
        Primitive bounds: belief/(1 + δ_max) … belief/(1 − δ_max); a "hydrostatic" parameter
        gets plus or minus ``restoring_margin`` since the controller cannot know it exactly
        either.
    """

    params: AUVParams
    lo: tuple
    hi: tuple
    mode: str = "paper"
    seed: int | None = None

    @property
    def vehicle(self) -> Vehicle:
        return self.params.vehicle

    def theta_bounds(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Bounds θ_imin, θ_imax of the lumped parameters (exact over the box of bounds)."""
        names = self.vehicle.names
        return self.vehicle.theta_bounds(dict(zip(names, self.lo, strict=True)),
                                         dict(zip(names, self.hi, strict=True)))

    def to_dict(self) -> dict:
        return {"params": self.params.to_dict(), "mode": self.mode, "seed": self.seed,
                "lo": list(self.lo), "hi": list(self.hi)}


def make_belief(true: AUVParams, mode: DeviationMode = "paper", seed: int | None = None,
                deviation: Deviation = Deviation(), restoring_margin: float = 0.10) -> Belief:
    """Build the controller's belief from the true plant.

    Parameters
    ----------
    true : AUVParams
        The plant's parameters (of any vehicle).
    mode : {"paper", "none", "random"}
        ``paper``: δ = δ_max on every deviated parameter (the controller underestimates
        inertia and damping). ``none``: belief = truth. ``random``: each δ drawn
        independently, uniform in [−δ_max, δ_max], from ``numpy.random.default_rng(seed)``.
    """
    check_choice(mode, "mode", ("paper", "none", "random"), "params.make_belief")
    if mode == "random" and seed is None:
        raise FieldError("seed", seed, "deviation mode 'random' needs a seed (an int)",
                         "params.make_belief")
    check_number(restoring_margin, "restoring_margin", "params.make_belief", minimum=0, below=1)
    vehicle = true.vehicle
    rng = np.random.default_rng(seed) if mode == "random" else None
    values, lo, hi = {}, [], []
    for name in vehicle.names:
        dmax = deviation.max_for(name, vehicle)
        if mode == "paper":
            delta = dmax
        elif mode == "random":
            delta = float(rng.uniform(-dmax, dmax)) if dmax > 0 else 0.0
        else:
            delta = 0.0
        belief = getattr(true, name) * (1.0 - delta)
        values[name] = belief
        cls = vehicle.by_name[name].deviation
        margin = restoring_margin if cls == "hydrostatic" else dmax
        # 1e-12 of slack so the truth stays inside despite the rounding of belief/(1 ∓ δ)
        a = belief / (1.0 + margin)
        b = belief / (1.0 - margin) if margin > 0 else belief
        a, b = min(a, b), max(a, b)          # a negative coefficient swaps the two
        lo.append(a * (1 - 1e-12) if a >= 0 else a * (1 + 1e-12))
        hi.append(b * (1 + 1e-12) if b >= 0 else b * (1 - 1e-12))
    return Belief(params=AUVParams(vehicle, **values), lo=tuple(lo), hi=tuple(hi), mode=mode,
                  seed=seed)
