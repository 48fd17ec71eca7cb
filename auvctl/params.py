"""Vehicle parameters, the controller's belief about them, and the parameter bounds.

All values are SI: kg, kg·m², kg/s, kg/m, N·m. ``restoring`` is the pitch restoring
coefficient z_G·W − z_B·B of Eq. 2 (N·m).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

FIELDS = (
    "m11", "m22", "m33", "m55", "m66",
    "Xu", "Xuu", "Yv", "Yvv", "Zw", "Zww", "Mq", "Mqq", "Nr", "Nrr",
    "restoring",
)
INERTIAS = ("m11", "m22", "m33", "m55", "m66")
HYDRO = ("Xu", "Xuu", "Yv", "Yvv", "Zw", "Zww", "Mq", "Mqq", "Nr", "Nrr")

# Lumped parameters of Eq. 21: (name, expression over the primitive fields).
LUMPED = (
    (("m22",), ("m33",), ("Xu",), ("Xuu",), ("m11",)),                    # θ1
    (("m33", "-m11"), ("Mq",), ("Mqq",), ("restoring",), ("m55",)),       # θ2
    (("m22", "-m11"), ("Nr",), ("Nrr",), ("m66",)),                       # θ3
)
CHANNELS = ("surge", "pitch", "yaw")   # the actuated channels, in the order of LUMPED
CHANNEL_INERTIA = ("m11", "m55", "m66")  # Θ_i of each channel (Eq. 18)
# Everything positional about the lumped parameters is derived from LUMPED:
LUMPED_SIZES = tuple(len(group) for group in LUMPED)          # (5, 5, 4)
N_THETA = sum(LUMPED_SIZES)                                   # 14
# index of Θ_i inside θ_i: [θ15, θ25, θ34]
INERTIA_INDEX = tuple(group.index((m,)) for group, m in zip(LUMPED, CHANNEL_INERTIA, strict=True))
# θ_i as flat slices of a concatenated (N_THETA,) vector, e.g. the world's bound blocks
THETA_SLICES = tuple(slice(sum(LUMPED_SIZES[:i]), sum(LUMPED_SIZES[:i + 1]))
                     for i in range(len(LUMPED)))
# SI unit and TeX symbol of every primitive field (labels of figures and reports)
FIELD_UNITS = {"m11": "kg", "m22": "kg", "m33": "kg", "m55": "kg·m²", "m66": "kg·m²",
               "Xu": "kg/s", "Xuu": "kg/m", "Yv": "kg/s", "Yvv": "kg/m", "Zw": "kg/s",
               "Zww": "kg/m", "Mq": "kg·m²/s", "Mqq": "kg·m²", "Nr": "kg·m²/s",
               "Nrr": "kg·m²", "restoring": "N·m"}
FIELD_TEX = {"m11": "m_{11}", "m22": "m_{22}", "m33": "m_{33}", "m55": "m_{55}",
             "m66": "m_{66}", "Xu": "X_u", "Xuu": "X_{u|u|}", "Yv": "Y_v", "Yvv": "Y_{v|v|}",
             "Zw": "Z_w", "Zww": "Z_{w|w|}", "Mq": "M_q", "Mqq": "M_{q|q|}", "Nr": "N_r",
             "Nrr": "N_{r|r|}", "restoring": "z_G W-z_B B"}
# readable names of each lumped entry ("m33-m11", "Mq", ...), same order as LUMPED
THETA_NAMES = tuple(tuple("".join(terms) for terms in group) for group in LUMPED)


def _check_finite(owner: str, name: str, value: float) -> None:
    if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")


@dataclass(frozen=True)
class AUVParams:
    """Rigid-body-plus-added-mass and hydrodynamic parameters of the 5-DOF AUV (Eq. 2).

    Defaults are not set: use :meth:`nominal` for the paper's vehicle (Pettersen & Egeland 1999).
    Inertias must be positive; drag coefficients and ``restoring`` must be finite and
    non-negative (a negative drag would inject energy).
    """

    m11: float
    m22: float
    m33: float
    m55: float
    m66: float
    Xu: float
    Xuu: float
    Yv: float
    Yvv: float
    Zw: float
    Zww: float
    Mq: float
    Mqq: float
    Nr: float
    Nrr: float
    restoring: float

    def __post_init__(self) -> None:
        for name in FIELDS:
            value = getattr(self, name)
            _check_finite("AUVParams", name, value)
            if name in INERTIAS and value <= 0:
                raise ValueError(f"AUVParams.{name} must be > 0 (an inertia), got {value!r}")
            if name not in INERTIAS and value < 0:
                raise ValueError(f"AUVParams.{name} must be >= 0, got {value!r}")

    @classmethod
    def nominal(cls) -> AUVParams:
        """The paper's vehicle (Pettersen & Egeland 1999; docs/paper.md, "The nominal vehicle").

        ``restoring`` = 0.02 m × 1813 N = 36.26 N·m; sources disagree, so it is a default,
        not a truth.
        """
        return cls(m11=215.0, m22=265.0, m33=265.0, m55=80.0, m66=80.0,
                   Xu=70.0, Xuu=100.0, Yv=100.0, Yvv=200.0, Zw=100.0, Zww=200.0,
                   Mq=50.0, Mqq=100.0, Nr=50.0, Nrr=100.0, restoring=0.02 * 1813.0)

    def to_vector(self) -> np.ndarray:
        """Parameters in the order of :data:`FIELDS`, shape (16,)."""
        return np.array([getattr(self, f) for f in FIELDS], dtype=float)

    @classmethod
    def from_vector(cls, vec) -> AUVParams:
        vec = np.asarray(vec, dtype=float).ravel()
        if vec.shape != (len(FIELDS),):
            raise ValueError(f"AUVParams vector must have {len(FIELDS)} entries, got {vec.shape}")
        return cls(**{f: float(v) for f, v in zip(FIELDS, vec, strict=True)})

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def scaled(self, factors: dict) -> AUVParams:
        """A copy with each named field multiplied by its factor."""
        unknown = set(factors) - set(FIELDS)
        if unknown:
            raise ValueError(f"unknown AUVParams field(s) {sorted(unknown)}; allowed: {FIELDS}")
        return dataclasses.replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})


class ParamSymbols:
    """Attribute access to a symbolic (or numeric) parameter vector in :data:`FIELDS` order.

    Lets the same Python expression (a disturbance, the dynamics) use ``p.m11`` whether ``p``
    holds CasADi symbols inside a step function or plain numbers.
    """

    def __init__(self, vec) -> None:
        self._vec = vec
        for i, name in enumerate(FIELDS):
            setattr(self, name, vec[i])

    @property
    def vector(self):
        return self._vec


def lumped(p) -> tuple[list, list, list]:
    """θ1, θ2, θ3 of Eq. 21 from primitive parameters ``p`` (AUVParams or ParamSymbols)."""
    out = []
    for group in LUMPED:
        theta = []
        for terms in group:
            value = 0
            for term in terms:
                sign, name = (-1, term[1:]) if term.startswith("-") else (1, term)
                value = value + sign * getattr(p, name)
            theta.append(value)
        out.append(theta)
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class Deviation:
    """Fractional deviations δ of the controller's belief: belief = true × (1 − δ).

    ``inertia`` applies to m11, m22, m33; ``rotational`` to m55, m66 and every hydrodynamic
    coefficient (the paper's "30 % on m44 [read m66], m55 and the hydrodynamic coefficients").
    The restoring coefficient is hydrostatic and is never deviated.
    """

    inertia: float = 0.10
    rotational: float = 0.30

    def __post_init__(self) -> None:
        for name in ("inertia", "rotational"):
            value = getattr(self, name)
            _check_finite("Deviation", name, value)
            if not 0 <= value < 1:
                raise ValueError(f"Deviation.{name} must be in [0, 1), got {value!r}")

    def max_for(self, field: str) -> float:
        if field == "restoring":
            return 0.0
        return self.inertia if field in ("m11", "m22", "m33") else self.rotational


DeviationMode = Literal["paper", "none", "random"]


@dataclass(frozen=True)
class Belief:
    """The controller's model of the vehicle, with the bounds of Ω_θ that contain the truth.

    Attributes
    ----------
    params : AUVParams
        The controller's belief (nominal model used by every dynamics law).
    lo, hi : AUVParams-like vectors, shape (16,)
        Primitive bounds: belief/(1 + δ_max) … belief/(1 − δ_max); the restoring coefficient
        gets plus or minus ``restoring_margin`` since the controller cannot know it exactly either.
    """

    params: AUVParams
    lo: tuple
    hi: tuple
    mode: str = "paper"
    seed: int | None = None

    def theta_bounds(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Bounds θ_imin, θ_imax of the lumped parameters by interval arithmetic."""
        lo = ParamSymbols(np.asarray(self.lo))
        hi = ParamSymbols(np.asarray(self.hi))
        mins, maxs = [], []
        for group in LUMPED:
            gmin, gmax = [], []
            for terms in group:
                a = b = 0.0
                for term in terms:
                    if term.startswith("-"):
                        a -= getattr(hi, term[1:])
                        b -= getattr(lo, term[1:])
                    else:
                        a += getattr(lo, term)
                        b += getattr(hi, term)
                gmin.append(a)
                gmax.append(b)
            mins.append(np.array(gmin))
            maxs.append(np.array(gmax))
        return mins, maxs

    def to_dict(self) -> dict:
        return {"params": self.params.to_dict(), "mode": self.mode, "seed": self.seed,
                "lo": list(self.lo), "hi": list(self.hi)}


def make_belief(true: AUVParams, mode: DeviationMode = "paper", seed: int | None = None,
                deviation: Deviation = Deviation(), restoring_margin: float = 0.10) -> Belief:
    """Build the controller's belief from the true plant.

    Parameters
    ----------
    true : AUVParams
        The plant's parameters.
    mode : {"paper", "none", "random"}
        ``paper``: δ = δ_max on every deviated field (the controller underestimates inertia and
        damping). ``none``: belief = truth. ``random``: each δ drawn independently, uniform in
        [−δ_max, δ_max], from ``numpy.random.default_rng(seed)``.
    """
    if mode not in ("paper", "none", "random"):
        raise ValueError(f"deviation mode must be one of 'paper', 'none', 'random', got {mode!r}")
    if mode == "random" and seed is None:
        raise ValueError("deviation mode 'random' needs a seed (an int), got seed=None")
    _check_finite("make_belief", "restoring_margin", restoring_margin)
    if not 0 <= restoring_margin < 1:
        raise ValueError(f"restoring_margin must be in [0, 1), got {restoring_margin!r}")
    rng = np.random.default_rng(seed) if mode == "random" else None
    values, lo, hi = {}, [], []
    for name in FIELDS:
        dmax = deviation.max_for(name)
        if mode == "paper":
            delta = dmax
        elif mode == "random":
            delta = float(rng.uniform(-dmax, dmax)) if dmax > 0 else 0.0
        else:
            delta = 0.0
        belief = getattr(true, name) * (1.0 - delta)
        values[name] = belief
        margin = restoring_margin if name == "restoring" else dmax
        # 1e-12 of slack so the truth stays inside despite the rounding of belief/(1 ∓ δ)
        lo.append(belief / (1.0 + margin) * (1 - 1e-12))
        hi.append((belief / (1.0 - margin) if margin > 0 else belief) * (1 + 1e-12))
    return Belief(params=AUVParams(**values), lo=tuple(lo), hi=tuple(hi), mode=mode, seed=seed)
