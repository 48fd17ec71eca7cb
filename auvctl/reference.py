"""Reference trajectories η_1d(t) = [x_d, y_d, z_d] as CasADi expressions of time.

Path angles (Section 2.2): θ_d = atan(−ż_d / √(ẋ_d² + ẏ_d²)), ψ_d = atan2(ẏ_d, ẋ_d);
U_d = √(ẋ_d² + ẏ_d² + ż_d²). Every derivative is exact (CasADi differentiation in t); at the
joints of a piecewise trajectory the branch that starts there applies (right-sided).

Bad input raises :class:`auvctl.errors.FieldError`; a trajectory that is not usable (its
function fails, returns the wrong shape, or the path is not trackable) names the field
``trajectory``, as every front end does.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

from .errors import FieldError, check_number, numpy_on_casadi, user_code_error

MAX_PITCH_DEG = 30.0  # Assumption 1
def _components(out) -> list | None:
    """The three outputs of a trajectory function: a tuple or list, a numpy array of 3, or a
    3-element CasADi column; None when it is none of these."""
    if isinstance(out, (tuple, list)):
        return list(out)
    if isinstance(out, np.ndarray) and out.size == 3:
        return list(out.ravel())
    if isinstance(out, (ca.SX, ca.MX, ca.DM)) and out.numel() == 3:
        return [out[i] for i in range(3)]
    return None


def piecewise(t, breaks, pieces):
    """``pieces[i]`` on [breaks[i-1], breaks[i]); the last piece from breaks[-1] on.

    ``len(pieces) == len(breaks) + 1``. The comparison ``t < break`` makes the branch that
    starts at a joint apply there, so derivatives are right-sided.
    """
    if len(pieces) != len(breaks) + 1:
        raise FieldError("pieces", len(pieces), f"is the number of pieces; must be "
                         f"len(breaks) + 1 = {len(breaks) + 1} for {len(breaks)} breaks",
                         "reference.piecewise")
    out = pieces[-1]
    for b, piece in zip(reversed(breaks), reversed(pieces[:-1]), strict=True):
        out = ca.if_else(t < b, piece, out)
    return out


def path_angles(vel):
    """θ_d, ψ_d, U_d from the reference velocity [ẋ_d, ẏ_d, ż_d] (Section 2.2)."""
    horiz = ca.sqrt(vel[0] ** 2 + vel[1] ** 2)
    theta_d = ca.atan(-vel[2] / horiz)
    psi_d = ca.atan2(vel[1], vel[0])
    U_d = ca.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)
    return theta_d, psi_d, U_d


class Trajectory:
    """A 3-D reference given by ``func(t) -> (x_d, y_d, z_d)`` in CasADi operations.

    Parameters
    ----------
    func : callable
        Takes a scalar CasADi SX time and returns three CasADi expressions (m, NED).
    duration : float
        Length of the mission, s.
    name : str
        Label used in results and figures.

    Notes
    -----
    Numeric accessors accept a scalar t (returning shape (3,) or a float) or an array of n
    times (returning (n, 3) or (n,)).
    """

    def __init__(self, func: Callable, duration: float, name: str = "custom") -> None:
        self.duration = check_number(duration, "duration", "Trajectory", positive=True,
                                     note="s")
        self.func = func
        self.name = name
        t = ca.SX.sym("t")
        what = f"trajectory function {_function_name(func)}"
        try:
            with numpy_on_casadi():
                out = func(t)
        except Exception as exc:  # user code: report which function failed and why
            raise FieldError("trajectory", name, f"{what} {user_code_error(exc)}",
                             "Trajectory") from None
        parts = _components(out)
        if parts is None or len(parts) != 3:
            n = len(out) if hasattr(out, "__len__") else "?"
            raise FieldError("trajectory", name, f"{what} must return (x_d, y_d, z_d), got "
                             f"{type(out).__name__} of length {n}", "Trajectory")
        try:
            pos = ca.vertcat(*[ca.SX(o) for o in parts])
        except Exception as exc:
            raise FieldError("trajectory", name, f"{what} must return CasADi expressions or "
                             f"numbers: {' '.join(str(exc).split())}", "Trajectory") from None
        if pos.shape != (3, 1):
            raise FieldError("trajectory", name, f"{what} must return three scalars, got shape "
                             f"{pos.shape}", "Trajectory")
        for i, axis in enumerate("xyz"):        # math.sin(t), float(t): NaN, not an expression
            if pos[i].is_constant() and math.isnan(float(pos[i])):
                raise FieldError("trajectory", name, f"{what} gives {axis}_d = NaN for the "
                                 "CasADi time symbol: math functions (math.sin ...) and "
                                 "float(t) cannot take it; use ca.sin or np.sin", "Trajectory")
        vel = ca.jacobian(pos, t)
        acc = ca.jacobian(vel, t)
        theta_d, psi_d, U_d = path_angles(vel)
        angles = ca.vertcat(theta_d, psi_d, U_d)
        dangles = ca.jacobian(angles, t)
        self._f = ca.Function(
            "reference", [t], [pos, vel, acc, angles, dangles],
            ["t"], ["position", "velocity", "acceleration", "angles", "angles_dot"])

    def expr(self, t):
        """Symbolic position η_1d(t) (3×1) for a CasADi time ``t``."""
        with numpy_on_casadi():
            out = self.func(t)
        return ca.vertcat(*[ca.SX(o) if not isinstance(o, (ca.SX, ca.MX)) else o
                            for o in _components(out)])

    def _eval(self, t, index: int):
        t_arr = np.asarray(t, dtype=float)
        scalar = t_arr.ndim == 0
        ts = t_arr.reshape(1, -1)
        out = self._f.map(ts.shape[1])(ts)[index].full()
        if out.shape[0] == 1:
            out = out.ravel()
            return float(out[0]) if scalar else out
        return out[:, 0] if scalar else out.T

    def position(self, t):
        """η_1d(t): (3,) for scalar t, (n, 3) for n times."""
        return self._eval(t, 0)

    def velocity(self, t):
        return self._eval(t, 1)

    def acceleration(self, t):
        return self._eval(t, 2)

    def angles(self, t):
        """[θ_d, ψ_d, U_d]: (3,) for scalar t, (n, 3) for n times (rad, rad, m/s)."""
        return self._eval(t, 3)

    def angles_dot(self, t):
        """[θ̇_d, ψ̇_d, U̇_d], right-sided at joints."""
        return self._eval(t, 4)

    def theta_d(self, t):
        a = self.angles(t)
        return a[0] if np.ndim(a) == 1 else a[:, 0]

    def psi_d(self, t):
        a = self.angles(t)
        return a[1] if np.ndim(a) == 1 else a[:, 1]

    def U_d(self, t):
        a = self.angles(t)
        return a[2] if np.ndim(a) == 1 else a[:, 2]

    def check(self, dt: float = 0.1, max_pitch_deg: float = MAX_PITCH_DEG,
              min_speed: float = 1e-3) -> None:
        """Sample the reference and raise :class:`~auvctl.errors.FieldError` (field
        ``trajectory``) if it is not trackable.

        Checks finiteness, |θ_d| ≤ ``max_pitch_deg`` (Assumption 1) and U_d ≥ ``min_speed``
        (ψ_d is undefined where the horizontal speed vanishes). :class:`auvctl.Scenario` calls
        it once per trajectory (``Scenario.replace`` keeping the trajectory does not re-check).
        """
        check_number(dt, "dt", "Trajectory.check", positive=True, note="s")
        check_number(max_pitch_deg, "max_pitch_deg", "Trajectory.check", positive=True)
        check_number(min_speed, "min_speed", "Trajectory.check", nonnegative=True, note="m/s")
        # sampled in blocks, so the check's memory does not grow with the horizon
        n = int(np.ceil(self.duration / dt))          # len(np.arange(0.0, duration, dt))
        worst_h, worst_p = (np.inf, 0.0), (-np.inf, 0.0)
        for a in range(0, n, 100_000):
            ts = np.arange(a, min(a + 100_000, n)) * dt
            pos = self.position(ts)
            vel = self.velocity(ts)
            if not np.all(np.isfinite(pos)) or not np.all(np.isfinite(vel)):
                k = int(np.argmax(~np.all(np.isfinite(np.hstack([pos, vel])), axis=1)))
                raise FieldError("trajectory", self.name, f"is not finite at t = {ts[k]:.2f} s",
                                 "Trajectory")
            horiz = np.hypot(vel[:, 0], vel[:, 1])
            k = int(np.argmin(horiz))
            if horiz[k] < worst_h[0]:
                worst_h = (horiz[k], ts[k])
            pitch = np.degrees(np.abs(np.arctan2(-vel[:, 2], horiz)))
            k = int(np.argmax(pitch))
            if pitch[k] > worst_p[0]:
                worst_p = (pitch[k], ts[k])
        if worst_h[0] < min_speed:
            raise FieldError("trajectory", self.name, f"horizontal speed {worst_h[0]:.3g} m/s "
                             f"at t = {worst_h[1]:.2f} s is below {min_speed} m/s, so ψ_d is "
                             "undefined; the path must keep moving horizontally", "Trajectory")
        if worst_p[0] > max_pitch_deg:
            raise FieldError("trajectory", self.name, f"needs |θ_d| = {worst_p[0]:.1f}° at "
                             f"t = {worst_p[1]:.2f} s, beyond the ±{max_pitch_deg:.0f}° of "
                             "Assumption 1", "Trajectory")


def _function_name(func) -> str:
    """``'name'`` of a user function, with its file when it has one (``'f' (path/file.py)``)."""
    code = getattr(func, "__code__", None)
    where = f" ({code.co_filename})" if code is not None else ""
    return f"{getattr(func, '__name__', func)!r}{where}"


def _combined(t):
    """Eq. (33), with the piecewise labels put right (docs/paper.md): first block is x_d."""
    c = 0.01 * ca.pi
    breaks = [100, 200, 300, 400, 500, 600, 700, 800, 900]
    x_d = piecewise(t, breaks, [
        1.5 * t, 50 * ca.sin(c * (t - 100)) + 150, -1.5 * t + 450, -50 * ca.sin(c * (t - 300)),
        1.5 * t - 600, 50 * ca.sin(c * (t - 500)) + 150, -1.5 * t + 1050,
        -50 * ca.sin(c * (t - 700)), 1.5 * t - 1200, 50 * ca.sin(c * (t - 900)) + 150])
    y_d = piecewise(t, breaks, [
        0 * t, 50 * ca.cos(c * (t - 100)) - 50, -100 + 0 * t, 50 * ca.cos(c * (t - 300)) - 150,
        -200 + 0 * t, 50 * ca.cos(c * (t - 500)) - 250, -300 + 0 * t,
        50 * ca.cos(c * (t - 700)) - 350, -400 + 0 * t, 50 * ca.cos(c * (t - 900)) - 450])
    return x_d, y_d, 15 + 0 * t


def _helical(t):
    """Eq. (36): helical dive, radius 50 m, 0.1 m/s descent."""
    c = 0.01 * ca.pi
    return 50 * ca.sin(c * t), -50 * ca.cos(c * t) + 50, 0.1 * t + 5


def combined(duration: float = 1000.0) -> Trajectory:
    """The lawn-mower ("combined") trajectory of Eq. 33 at z_d = 15 m."""
    return Trajectory(_combined, duration, name="combined")


def helical(duration: float = 1000.0) -> Trajectory:
    """The helical dive of Eq. 36."""
    return Trajectory(_helical, duration, name="helical")
