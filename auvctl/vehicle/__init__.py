"""Vehicle model descriptions: five equations of motion in named parameters, regressors derived.

A vehicle is a :class:`~auvctl.vehicle.description.Vehicle` subclass in a Python file. It
declares

* ``parameters``: the physical parameters, each a
  :class:`~auvctl.vehicle.description.Parameter` with a nominal value, unit and deviation class;
* ``lumped`` (optional): named expressions of the parameters,
  :class:`~auvctl.vehicle.description.Lumped` (the paper's θ2,1 = m33 − m11), which the
  equations may use as parameters of their own;
* ``inertia``: each channel's inertia parameter Θ (a positive ``Parameter``);
* ``forces(s, p)``: the five body-frame equations Θ·ν̇ = f(η, ν, θ) + τ + D, returning f per
  channel (``surge``, ``sway``, ``heave``, ``pitch``, ``yaw``) as CasADi expressions of the
  state ``s`` (``s.u``, ``s.theta``…) and the parameters ``p`` (``p.Xu``, ``p.m33_m11``…).

Everything the laws need is derived from ``forces``, by CasADi: the lumped parameters θ_i
of each actuated channel (the parameters its f_i depends on, in declaration order, with Θ_i
last, or the order the vehicle gives in ``theta``), the regressors
φ_i = ∂/∂θ_i [f_i − Θ_i ν̇_d,i] (Eq. 19–20), and the checks that make them valid: each actuated
channel is linear in θ_i with no parameter-free term, Θ_i does not appear in f_i, and no
equation uses a symbol that is not a declared parameter. The paper's vehicle
(:mod:`auvctl.vehicles.paper`) is one such file.

The actuated channels are surge, pitch and yaw: the FFC-LOS kinematics law (Eq. 11) commands
u_d, q_d and r_d, so a vehicle for auvctl's laws has those three actuated.

* :mod:`~auvctl.vehicle.description` — what a vehicle model is: the declarations, the
  derivation of θ_i and φ_i, the checks, the bounds of θ_i.
* :mod:`~auvctl.vehicle.loading` — model files: :func:`load_vehicle`, the built-in registry,
  pickling by the file's bytes or the built-in's name.
* :mod:`~auvctl.vehicle.text` — the derivation shown as text, LaTeX or JSON
  (:func:`describe`, :func:`regressor_table`).
* :mod:`~auvctl.vehicle.expressions` — a CasADi expression as readable text or LaTeX
  (:func:`to_text`).
"""

from .description import (
    ACTUATED,
    CHANNELS,
    DEVIATION_CLASSES,
    MAX_VERTICES,
    N_LINEARITY_POINTS,
    NU_OF,
    NX,
    RESERVED,
    SIGNS,
    STATE_NAMES,
    Lumped,
    ModelError,
    Parameter,
    State,
    Values,
    Vehicle,
)
from .expressions import to_text

# with private names kept here too: the cache of loaded files (tests clear _LOADED) and the
# callables a vehicle pickled before the split names (auvctl.vehicle._from_pickle, _builtin)
from .loading import (  # noqa: F401
    _BUILTIN,
    _LOADED,
    MODEL_PREFIX,
    _builtin,
    _from_pickle,
    load_vehicle,
    register_builtin,
)
from .text import FORMATS, describe, regressor_table

__all__ = ["STATE_NAMES", "NX", "CHANNELS", "ACTUATED", "NU_OF", "DEVIATION_CLASSES", "SIGNS",
           "MAX_VERTICES", "RESERVED", "N_LINEARITY_POINTS", "ModelError", "Parameter",
           "Lumped", "State", "Values", "Vehicle", "MODEL_PREFIX", "load_vehicle",
           "register_builtin", "FORMATS", "regressor_table", "describe", "to_text"]
