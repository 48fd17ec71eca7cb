"""The world a controller acts in: trajectory, disturbance, initial state, true parameters,
the controller's belief and bounds, input limits, sample time and duration.

Controllers hold their own gains; the kinematics gains are shared by every controller and
so live here, with the bounds of Assumptions 1 and 3.
"""

from __future__ import annotations

import contextvars
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import disturbance as dist_mod
from . import reference
from .errors import FieldError, check_number, check_sequence
from .guidance import KinematicsGains
from .params import AUVParams, Belief, make_belief

# Set by Scenario.replace while it copies a scenario whose trajectory and limits are unchanged:
# that trajectory was checked when the original was built.
_TRAJECTORY_CHECKED = contextvars.ContextVar("_TRAJECTORY_CHECKED", default=False)

PAPER_INITIAL = {
    # Section 4.1 and 4.2: x, y, z (m); u(0) = 0.01 m/s, everything else 0.
    "combined": (1.5, 1.0, 15.0),
    "helical": (2.0, -2.0, 5.5),
}


@dataclass(frozen=True)
class Limits:
    """Input limits (Assumption 2) and the state bounds that are recorded (Assumptions 1, 3).

    Not given by the paper, chosen here: τ1 ∈ [0, 800] N, |τ2|, |τ3| ≤ 200 N·m; u ∈ [0, 3] m/s,
    |v|, |w| ≤ 1.5 m/s, |q|, |r| ≤ 0.5 rad/s (about 3× what the paper's manoeuvres need).
    """

    tau_max: tuple = (800.0, 200.0, 200.0)
    pitch_max_deg: float = 30.0
    u_max: float = 3.0
    vw_max: float = 1.5
    qr_max: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_max", check_sequence(
            self.tau_max, "tau_max", 3, "Limits", what="finite numbers (tau1, tau2, tau3)",
            positive=True))
        check_number(self.pitch_max_deg, "pitch_max_deg", "Limits", positive=True, below=90,
                     note="degrees")
        for name in ("u_max", "vw_max", "qr_max"):
            check_number(getattr(self, name), name, "Limits", positive=True)


def _vehicle_limits(true, kw: dict) -> None:
    """A vehicle model's own input limits (``Vehicle.limits``) unless limits are given."""
    if "limits" not in kw and true.vehicle.limits is not None:
        kw["limits"] = Limits(tau_max=tuple(true.vehicle.limits))


@dataclass(frozen=True)
class Scenario:
    """One tracking task.

    Attributes
    ----------
    trajectory : reference.Trajectory
    disturbance : disturbance.Disturbance
    x0 : tuple of 10 floats
        Initial state [x, y, z, θ, ψ, u, v, w, q, r] (m, rad, m/s, rad/s).
    true_params : AUVParams
        The plant.
    belief : Belief
        The controller's model and the bounds of Ω_θ.
    dt, duration : float
        Sample time and length of the run, s. Default dt = 0.01 s (chosen: 100 Hz is ample
        for the vehicle's bandwidth and RK4 is accurate there).
    """

    trajectory: reference.Trajectory
    disturbance: dist_mod.Disturbance
    x0: tuple
    true_params: AUVParams
    belief: Belief
    dt: float = 0.01
    duration: float = 1000.0
    limits: Limits = field(default_factory=Limits)
    kinematics: KinematicsGains = field(default_factory=KinematicsGains)
    name: str = "custom"

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", check_sequence(
            self.x0, "x0", 10, "Scenario",
            what="finite numbers [x, y, z, theta, psi, u, v, w, q, r]"))
        if self.belief.params.vehicle != self.true_params.vehicle:
            raise FieldError("belief", self.belief.params.vehicle.name, "is a belief about "
                             f"another vehicle than the plant ({self.true_params.vehicle.name})",
                             "Scenario")
        check_number(self.dt, "dt", "Scenario", positive=True, note="s")
        check_number(self.duration, "duration", "Scenario", positive=True, note="s")
        if self.dt > 0.1:
            raise FieldError("dt", self.dt, "too coarse for the sampled-data laws; allowed: "
                             "0 < dt <= 0.1 s", "Scenario")
        if self.duration < self.dt:
            raise FieldError("duration", self.duration, f"shorter than one step (dt = "
                             f"{self.dt:g} s)", "Scenario")
        if self.duration > self.trajectory.duration + 1e-9:
            raise FieldError("duration", self.duration, f"exceeds the trajectory's duration "
                             f"({self.trajectory.duration:g} s)", "Scenario")
        # Assumption 1 and a defined ψ_d, checked by sampling before anything runs.
        if _TRAJECTORY_CHECKED.get():
            return
        try:
            self.trajectory.check(max_pitch_deg=self.limits.pitch_max_deg)
        except FieldError:
            raise
        except ValueError as exc:
            raise FieldError("trajectory", self.trajectory.name, " ".join(str(exc).split()),
                             "Scenario") from None

    @property
    def vehicle(self):
        """The vehicle model (:mod:`auvctl.vehicle`) of the plant and of the belief."""
        return self.true_params.vehicle

    @property
    def label(self) -> str:
        """The name, with ", vehicle NAME" for a vehicle model other than the paper's."""
        v = self.vehicle.name
        return self.name if v == "paper" else f"{self.name}, vehicle {v}"

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @classmethod
    def paper(cls, trajectory: str = "helical", disturbance=1, deviation: str = "paper",
              seed: int | None = None, **overrides) -> Scenario:
        """One of the paper's four cases (Section 4).

        ``trajectory`` is "combined" (Eq. 33) or "helical" (Eq. 36); ``disturbance`` is
        None/"none", 1, 2 or a callable f(t, nu, params); ``deviation`` is "paper", "none" or
        "random" (with ``seed``). Keyword ``overrides`` replace Scenario fields.
        """
        if trajectory not in PAPER_INITIAL:
            raise FieldError("trajectory", trajectory, "allowed: combined, helical", "Scenario")
        duration = overrides.pop("duration", 1000.0)
        make = reference.combined if trajectory == "combined" else reference.helical
        traj = make(duration)
        true = overrides.pop("true_params", AUVParams.nominal())
        _vehicle_limits(true, overrides)
        belief = overrides.pop("belief", None) or make_belief(true, deviation, seed)
        x, y, z = PAPER_INITIAL[trajectory]
        x0 = overrides.pop("x0", (x, y, z, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0))
        d = dist_mod.resolve(disturbance)
        tag = f"d{d.name}" if d.name in ("none", "1", "2") else d.name   # helical-d1
        name = overrides.pop("name", f"{trajectory}-{tag}")
        return cls(trajectory=traj, disturbance=d, x0=x0, true_params=true, belief=belief,
                   duration=duration, name=name, **overrides)

    @classmethod
    def for_trajectory(cls, trajectory: reference.Trajectory, disturbance=None,
                       deviation: str = "paper", seed: int | None = None,
                       initial=None, true_params: AUVParams | None = None, **kw) -> Scenario:
        """A user trajectory. The run starts with θ(0) = θ_d(0), ψ(0) = ψ_d(0), u = 0.01 m/s,
        at ``initial`` (x, y, z) or, without it, at the first reference point."""
        true = true_params or AUVParams.nominal()
        _vehicle_limits(true, kw)
        th_d, psi_d, _ = trajectory.angles(0.0)
        pos = (trajectory.position(0.0) if initial is None else np.array(check_sequence(
            initial, "initial", 3, "Scenario", what="finite numbers x, y, z (m)")))
        x0 = (*pos, th_d, psi_d, 0.01, 0.0, 0.0, 0.0, 0.0)
        return cls(trajectory=trajectory, disturbance=dist_mod.resolve(disturbance), x0=x0,
                   true_params=true, belief=make_belief(true, deviation, seed),
                   duration=trajectory.duration, name=kw.pop("name", trajectory.name), **kw)

    def replace(self, **changes) -> Scenario:
        """A copy with ``changes``; the trajectory check is not repeated when neither the
        trajectory nor the limits change (a Monte Carlo study builds many copies)."""
        if {"trajectory", "limits"} & set(changes):
            return dataclasses.replace(self, **changes)
        token = _TRAJECTORY_CHECKED.set(True)
        try:
            return dataclasses.replace(self, **changes)
        finally:
            _TRAJECTORY_CHECKED.reset(token)

    def __repr__(self) -> str:
        """Short: what is tracked, under what, for how long (everything: :meth:`to_dict`)."""
        x0 = ", ".join(f"{v:g}" for v in self.x0[:3])
        return (f"Scenario({self.label}: trajectory {self.trajectory.name}, disturbance "
                f"{self.disturbance.name}, {self.duration:g} s at dt = {self.dt:g} s "
                f"({self.n_steps} steps), start ({x0}) m, limits {tuple(self.limits.tau_max)}; "
                ".to_dict() for every value)")

    def to_dict(self) -> dict:
        return {
            "name": self.name, "trajectory": self.trajectory.name,
            "disturbance": self.disturbance.name, "disturbance_phase": list(self.disturbance.phase),
            "x0": list(self.x0), "vehicle": self.vehicle.to_dict(),
            "true_params": self.true_params.to_dict(),
            "belief": self.belief.to_dict(), "dt": self.dt, "duration": self.duration,
            "limits": dataclasses.asdict(self.limits),
            "kinematics": self.kinematics.to_dict(),
        }
