"""A dynamics law whose chosen gains are inputs of the compiled loop, not constants in it.

``Tunable(DIARC(), ("k", "eps"))`` is DIARC with its k_i and ε_i read from the end of the
step's ``world`` input: every gain set runs on one compiled loop (what a tuner needs, where
a candidate must not cost a compile). The numbers are those of the wrapped law with the same
gains (a test compares them bit for bit). The loop's structure (:meth:`structure`, used by
:func:`auvctl.simulator.loop_key`) leaves the tunable values out; :meth:`to_dict` keeps them,
so a result still records the gains it ran with.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from ..errors import FieldError
from .base import DynamicsLaw


class Tunable(DynamicsLaw):
    """``law`` with the gain fields ``names`` (scalars or per-channel tuples) as inputs."""

    def __init__(self, law: DynamicsLaw, names) -> None:
        if isinstance(law, Tunable):
            raise FieldError("law", law.name, "is already Tunable", "Tunable")
        fields = {f.name for f in dataclasses.fields(law.gains)}
        names = tuple(names)
        bad = [n for n in names if n not in fields
               or not _numeric(getattr(law.gains, n))]
        if bad or not names:
            allowed = sorted(f for f in fields if _numeric(getattr(law.gains, f)))
            raise FieldError("names", ",".join(bad) or "(none)",
                             f"allowed: numeric gains of {law.name}: {', '.join(allowed)}",
                             "Tunable")
        self.law, self.names = law, names
        self.name = law.name

    @property
    def gains(self):
        """The wrapped law's gains (numeric: the values this law runs with)."""
        return self.law.gains

    # the numbers --------------------------------------------------------------------------
    def sizes(self) -> tuple:
        return tuple(np.size(getattr(self.law.gains, n)) for n in self.names)

    @property
    def n_inputs(self) -> int:
        return int(sum(self.sizes()))

    def values(self) -> np.ndarray:
        """The tunable gains, in ``names`` order, flattened."""
        return np.concatenate([np.atleast_1d(np.asarray(getattr(self.law.gains, n), float))
                               for n in self.names])

    def _split(self, flat) -> dict:
        """{name: scalar or tuple} from a flat sequence (numbers or SX entries) laid out
        like :meth:`values`."""
        out, a = {}, 0
        for n, size in zip(self.names, self.sizes(), strict=True):
            out[n] = flat[a] if np.ndim(getattr(self.law.gains, n)) == 0 else \
                tuple(flat[a + j] for j in range(size))
            a += size
        return out

    def with_values(self, values) -> Tunable:
        """The same tunable law with other gain values (validated by the gains class)."""
        v = [float(x) for x in np.asarray(values, dtype=float).ravel()]
        if len(v) != self.n_inputs:
            raise FieldError("values", f"{len(v)} numbers", f"must be {self.n_inputs}",
                             "Tunable.with_values")
        law = copy.copy(self.law)
        law.gains = dataclasses.replace(self.law.gains, **self._split(v))
        return Tunable(law, self.names)

    def _symbolic(self, sym):
        """The wrapped law with the tunable gains replaced by the SX entries ``sym``."""
        gains = copy.copy(self.law.gains)
        for n, value in self._split(sym).items():
            object.__setattr__(gains, n, value)        # frozen dataclass, symbolic values
        law = copy.copy(self.law)
        law.gains = gains
        return law

    # the law ----------------------------------------------------------------------------
    def for_vehicle(self, vehicle) -> Tunable:
        sized = self.law.for_vehicle(vehicle)
        return self if sized is self.law else Tunable(sized, self.names)

    def state_size(self) -> int:
        return self.law.state_size()

    def initial_state(self, belief) -> np.ndarray:
        return self.law.initial_state(belief)

    def model_theta(self, c, theta_belief):
        return self.law.model_theta(c, theta_belief)

    def control(self, ctx, c):
        return self._symbolic(ctx.gain_inputs).control(ctx, c)

    def update(self, ctx, c, tau):
        return self._symbolic(ctx.gain_inputs).update(ctx, c, tau)

    def log(self, c):
        return self.law.log(c)

    def unpack(self, log: np.ndarray) -> dict:
        return self.law.unpack(log)

    def to_dict(self) -> dict:
        return {**self.law.to_dict(), "tunable": list(self.names)}

    def structure(self) -> dict:
        """:meth:`to_dict` without the tunable values: what the compiled loop depends on."""
        d = self.to_dict()
        d["gains"] = {k: ("input" if k in self.names else v) for k, v in d["gains"].items()}
        return d


def _numeric(value) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    return isinstance(value, tuple) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
