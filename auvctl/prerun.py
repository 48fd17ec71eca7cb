"""Pre-run checks: do the gains and the disturbance fit the vehicle?

:meth:`auvctl.spec.RunSpec.build` calls :func:`check` once the scenario and the laws are
built, before anything is simulated, so ``simulate``, ``montecarlo``, ``reproduce``,
``ilc-check``, ``ilc-design`` and :func:`auvctl.learn` on a spec all get it. It compares what
the run will use with the vehicle it runs on:

* the disturbance bound D_max of each law's gains (DIARC's, and ISMC's when it has its own)
  against :data:`DISTURBANCE_FRACTION` of the vehicle's input limits, per actuated channel;
* the disturbance's peak along the reference (ν = (U_d, 0, 0, θ̇_d, ψ̇_d) at
  :data:`N_TIMES` times over the run, the true plant's parameters) against the same fraction;
* gains that name another vehicle (a gains file's ``"vehicle"``);
* the built-in (paper) gains on a vehicle whose channel inertias Θ_surge, Θ_pitch, Θ_yaw
  differ from the paper's (215 kg, 80 kg·m², 80 kg·m²) by more than :data:`INERTIA_RATIO`;
* the sample time dt against :data:`DT_MEASURED`, the largest dt at which the paper's four
  cases stay within 10 % of their dt = 0.01 s totals (measured by benchmarks/bench_dt.py:
  within 10 % up to 0.04 s; ISMC diverges from 0.08 s). Beyond it the totals, and from
  0.08 s the divergence verdict, are no longer the paper's.

Why half the limit: the input must also carry the vehicle's drag at cruise, the commanded
acceleration and the feedback; a disturbance (or the bound the robust term assumes, which
enters h_i of Eq. 27 and thus the gain h_i²/4ε_i) above half the limit leaves less than
half of it for them. The paper's set-up uses at most a quarter (D_max/τ_max = 0.14, 0.25,
0.25; Disturbance 1 peaks at 0.09, 0.21, 0.21 of the limits), the REMUS-100 example at most
0.3, so the factor flags set-ups that are off by more than a factor of about two from the
ones that were tuned, not the tuned ones.

Every finding goes into one :class:`SetupWarning` (a :class:`~auvctl.errors.FieldError` on
the first finding's field) whose text names each field and what to change. Without
``strict`` it is returned for the caller to print (``Run.warnings``); with ``strict`` it is
raised, so the command exits 2 before any simulation.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .errors import FieldError
from .params import ParamSymbols
from .vehicles import PAPER

DISTURBANCE_FRACTION = 0.5   # D_max and the disturbance's peak: at most this × the limit
INERTIA_RATIO = 2.0          # the paper's gains on inertias beyond this ratio (either way)
DT_MEASURED = 0.04           # s: largest dt within 10 % of the dt = 0.01 s totals (bench_dt)
DT_DIVERGES = 0.08           # s: from this dt ISMC diverges on the paper's cases (bench_dt)
N_TIMES = 2001               # times at which the disturbance is evaluated along the reference
ACTUATED = ("surge", "pitch", "yaw")
DOC = 'docs/vehicles.md, "Gains and disturbance for a new vehicle"'


class SetupWarning(FieldError):
    """A pre-run finding: the gains or the disturbance do not fit the vehicle. A warning
    printed before the run, or the error of a strict run."""


def _num(v: float) -> str:
    return f"{v:.0f}" if 100 <= abs(v) < 1e6 else f"{v:.3g}"


def _g(values) -> str:
    return "(" + ", ".join(_num(float(v)) for v in values) + ")"


def _channels(mask) -> str:
    return ", ".join(c for c, m in zip(ACTUATED, mask, strict=True) if m)


def disturbance_peak(scenario, n: int = N_TIMES) -> np.ndarray:
    """max |D_i| over the run along the reference, for the five channels (N, N·m).

    ν along the reference is (U_d, 0, 0, θ̇_d, ψ̇_d); the parameters are the plant's (the
    disturbance of Eq. 35 scales with the true inertias).
    """
    t = np.linspace(0.0, scenario.duration, n)
    traj = scenario.trajectory
    a, ad = np.atleast_2d(traj.angles(t)), np.atleast_2d(traj.angles_dot(t))
    zeros = np.zeros(n)
    nu = np.vstack([a[:, 2], zeros, zeros, ad[:, 0], ad[:, 1]])
    ts, nus = ca.SX.sym("t"), ca.SX.sym("nu", 5)
    p = scenario.true_params
    expr = scenario.disturbance.expr(ts, nus, ParamSymbols(p.to_vector(), p.vehicle))
    f = ca.Function("disturbance", [ts, nus], [expr]).map(n)
    values = np.abs(np.asarray(f(t.reshape(1, -1), nu).full()))
    values[~np.isfinite(values)] = 0.0
    return values.max(axis=1)


def _gains_label(source: str | None) -> str:
    return {"user": "the given gains", "model": "the model file's gains"}.get(
        source, "the paper's built-in gains")


def check(scenario, laws, gains: dict | None, source: str | None, disturbance: str):
    """The findings of the pre-run checks as one :class:`SetupWarning`, or None.

    Parameters
    ----------
    scenario : Scenario
        The built scenario (its vehicle, limits, plant, reference and disturbance).
    laws : sequence of DynamicsLaw
        The laws the run uses; those with ``gains.D_max`` are checked.
    gains : dict or None
        The run's gains ({"kinematics", "diarc", "ismc", "vehicle"}), None for none given.
    source : {"user", "model", None}
        Where the gains come from: given by the user, the model file's, or none (built-in).
    disturbance : str
        The spec's disturbance (its name in the message).
    """
    gains = gains or {}
    vehicle = scenario.vehicle
    limits = np.asarray(scenario.limits.tau_max, dtype=float)
    cap = DISTURBANCE_FRACTION * limits
    found = []          # (field, value, text)

    own = gains.get("vehicle")
    if own is not None and own != vehicle.name:
        found.append(("gains", _gains_label(source),
                      f"they are for vehicle {own!r}, not {vehicle.name!r} (give gains made "
                      "for this vehicle)"))

    builtin, seen = False, set()
    for law in laws:
        g = getattr(law, "gains", None)
        d_max = getattr(g, "D_max", None)
        if d_max is None:
            continue
        name = getattr(law, "name", "law")
        own_gains = name in gains or (name == "ismc" and "diarc" in gains)
        builtin |= not own_gains
        key = tuple(float(v) for v in d_max)
        if key in seen:
            continue
        seen.add(key)
        over = np.abs(np.asarray(key)) > cap
        if over.any():
            label = _gains_label(source if own_gains else None)
            whose = "ISMC's " if name == "ismc" and "ismc" in gains else ""
            found.append(("gains", label,
                          f"{whose}D_max = {_g(key)} exceeds "
                          f"{DISTURBANCE_FRACTION:g} × the input limits {_g(limits)} of "
                          f"vehicle {vehicle.name!r} in {_channels(over)} (give --gains "
                          f"with D_max ≤ {_g(cap)})"))

    if builtin:
        ours = np.array([float(getattr(scenario.true_params, vehicle.inertia[c]))
                         for c in ACTUATED])
        paper = np.array([PAPER.by_name[PAPER.inertia[c]].nominal for c in ACTUATED])
        ratio = ours / paper
        off = (ratio > INERTIA_RATIO) | (ratio < 1.0 / INERTIA_RATIO)
        if off.any():
            found.append(("gains", "the paper's built-in gains",
                          f"their k and eps are for the paper's inertias {_g(paper)}; "
                          f"vehicle {vehicle.name!r} has {_g(ours)}, {_g(ratio)} × the "
                          f"paper's, beyond {INERTIA_RATIO:g}× in {_channels(off)} (give "
                          "--gains with k and eps scaled by these ratios)"))

    peak = disturbance_peak(scenario)[[0, 3, 4]]
    over = peak > cap
    if over.any():
        found.append(("disturbance", disturbance,
                      f"the disturbance peaks at {_g(peak)} along the reference, above "
                      f"{DISTURBANCE_FRACTION:g} × the input limits {_g(limits)} in "
                      f"{_channels(over)} (give --disturbance one sized for this vehicle, "
                      "or declare one in the model file)"))
    dt = float(scenario.dt)          # last: a gains or disturbance finding leads the line
    if dt > DT_MEASURED * (1 + 1e-9):
        found.append(("dt", dt, dt_text(dt)))
    if not found:
        return None
    field, value, first = found[0]
    rest = [text if (f, v) == (field, value) else
            f"{'--' + f + ' ' if f != field else ''}{v}: {text}" for f, v, text in found[1:]]
    doc = "" if field == "dt" and not rest else f"; see {DOC}"
    return SetupWarning(field, value, "; ".join([first, *rest]) + doc, "RunSpec.build")


def dt_text(dt: float) -> str:
    """The finding on a sample time above :data:`DT_MEASURED` (what changes, the figures)."""
    worse = (f"; from {DT_DIVERGES:g} s ISMC diverges on them" if dt < DT_DIVERGES else
             f"; at {DT_DIVERGES:g} s and above ISMC diverges on them")
    return (f"above {DT_MEASURED:g} s the totals change: {DT_MEASURED:g} s is the largest dt "
            f"at which the paper's four cases stay within 10 % of their dt = 0.01 s totals"
            f"{worse} (measured by benchmarks/bench_dt.py; give --dt {DT_MEASURED:g} or less "
            "for results comparable with the paper's)")
