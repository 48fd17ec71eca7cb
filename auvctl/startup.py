"""Start-up from off the path: remove the initial path error smoothly, the same for every law.

A vehicle that starts beside its path at almost no speed (u(0) = 0.01 m/s) sees the whole
initial offset at once: the FFC-LOS guidance (Eq. 13) asks for θ_LOS = atan(z_e/Δ_z) and
ψ_LOS = atan(−y_e/Δ_y), the kinematics law (Eq. 11) for q_d ≈ k2·θ_LOS and r_d ≈ k3·ψ_LOS
(several rad/s with the frozen gains), and a dynamics law whose feedback acts on all of it
saturates its torques. The remedy a practitioner uses is to *start the reference where the
vehicle is* and bring it back to the path smoothly.

auvctl does that through the path-frame shift the serial ILC already uses (Eq. 5: the
kinematics law tracks the adjusted error η'_1e = η_1e − η_ILC, with η_ILC in {F}):

    η_ILC,blend(t) = P·η_1e(0) · b(t),   b(t) = 1 − S(t/T),   S(s) = 10s³ − 15s⁴ + 6s⁵

for 0 ≤ t ≤ T and 0 after, where η_1e(0) = R(θ_d(0), ψ_d(0))ᵀ(η_1(0) − η_1d(0)) is the
initial error of Eq. 5 against the original reference, P = diag(0, 1, 1) keeps its
cross-track and vertical components (:data:`BLENDED`) and T is ``startup_time`` (default
30 s). S is the quintic smooth step: b(0) = 1, b(T) = 0 and ḃ = b̈ = 0 at both ends, so the
held input is C² and the Lie derivatives of the kinematics law (which take η̇_ILC and η̈_ILC)
receive the exact rates

    η̇_ILC,blend = P·η_1e(0)·ḃ,   ḃ = −30 s²(1 − s)²/T,
    η̈_ILC,blend = P·η_1e(0)·b̈,   b̈ = −60 s(1 − s)(1 − 2s)/T².

Every law therefore starts with zero adjusted cross-track and vertical error (θ_LOS(0) =
ψ_LOS(0) = 0), and the metrics (t ≥ 100 s) are still taken against the original reference.
The blend is the same for every controller; angle errors are not blended (θ(0), ψ(0) are the
scenario's).

Why not the along-track error: it enters neither LOS angle nor q_d, r_d, only the surge
demand u_d = (U_d − k1·x_e)·… of Eq. 11. Shifting it would place the reference at the
vehicle's along-track position but moving at the path speed U_d while the vehicle starts at
rest, so the adjusted along error opens at once and u_d overshoots: on ``auvctl montecarlo``
seed 0, sample 13 the shifted version asked for u_d = 3.35 m/s (above the 2.5 m/s the
paper's vehicle reaches at τ1max) for the first seconds, kept the surge error negative for
20 s and DIARC then left the path (max |η_1e| after 100 s 101 m; without the along
component 0.18 m, the same as without any blend). With the inertia belief at the corner
where DIARC's pitch loop is most fragile (m11 +10 %, m33 −10 %), 100 samples of seed 1
diverged 15 times with the along component, 9 times without any blend and 3 times with the
cross-track and vertical components only. The along error is left to the surge law, as at
the paper's start.

It is **off for the paper's cases**: whenever the trajectory is one of the paper's
(:mod:`auvctl.reference`) and the initial state is the paper's for it
(:data:`auvctl.scenarios.PAPER_INITIAL`, u(0) = 0.01 m/s), :func:`applies` is False and
:func:`blend_input` returns None, so the paper's numbers never change. See docs/protocol.md.
"""

from __future__ import annotations

import numpy as np

from .errors import FieldError, check_number
from .guidance import rotation_F
from .scenarios import PAPER_INITIAL, Scenario
from .simulator import ILC_ETA, ILC_ETA_DDOT, ILC_ETA_DOT, N_ILC

__all__ = ["BLENDED", "STARTUP_TIME", "applies", "blend_info", "blend_input", "blend_offset",
           "initial_path_error", "paper_start", "smooth_step"]

STARTUP_TIME = 30.0      # s, default duration of the blend (well before the metrics' 100 s)
# Components of η_1e(0) in {F} (along, cross, vertical) that the blend removes: the two that
# enter the LOS angles of Eq. 13 (see the module docstring for why not the along-track one).
BLENDED = (False, True, True)


def _paper_trajectory(scenario: Scenario) -> bool:
    traj = scenario.trajectory
    return (traj.name in PAPER_INITIAL
            and getattr(traj.func, "__module__", "") == "auvctl.reference")


def paper_start(scenario: Scenario) -> bool:
    """True when trajectory and initial state are those of a paper case (any disturbance,
    belief, duration or dt)."""
    if not _paper_trajectory(scenario):
        return False
    x, y, z = PAPER_INITIAL[scenario.trajectory.name]
    return tuple(scenario.x0) == (x, y, z, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)


def applies(scenario: Scenario) -> bool:
    """Whether the start-up blend is used for ``scenario``: always, except when trajectory
    and initial state are a paper case's (:func:`auvctl.paper.paper_case` implies that)."""
    if not isinstance(scenario, Scenario):
        raise FieldError("scenario", scenario, f"must be a Scenario, got a "
                         f"{type(scenario).__name__}", "startup.applies")
    return not paper_start(scenario)


def initial_path_error(scenario: Scenario) -> np.ndarray:
    """η_1e(0) = R(θ_d(0), ψ_d(0))ᵀ(η_1(0) − η_1d(0)), Eq. (5): (3,) along, cross, vertical, m.

    The same rotation (:func:`auvctl.guidance.rotation_F`) and reference angles as the
    simulator, so it equals a run's ``errors[0, 0:3]``.
    """
    traj = scenario.trajectory
    pos_d = np.asarray(traj.position(0.0), dtype=float)
    theta_d, psi_d, _ = (float(v) for v in traj.angles(0.0))
    R = np.array(rotation_F(theta_d, psi_d), dtype=float)          # {F} -> {I}, Eq. (5)
    return R.T @ (np.asarray(scenario.x0[0:3], dtype=float) - pos_d)


def blend_offset(scenario: Scenario) -> np.ndarray:
    """P·η_1e(0): the part of :func:`initial_path_error` the blend removes, (3,) in {F}, m —
    the cross-track and vertical components, the along-track one set to 0 (:data:`BLENDED`)."""
    return np.where(BLENDED, initial_path_error(scenario), 0.0)


def smooth_step(t, T: float):
    """b(t), ḃ(t), b̈(t) of the blend: 1 → 0 over [0, T] by the quintic smooth step, C²."""
    T = _check_time(T, "startup.smooth_step")
    s = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    b = 1.0 - s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)
    bd = -30.0 * s ** 2 * (1.0 - s) ** 2 / T
    bdd = -60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / T ** 2
    return b, bd, bdd


def _check_time(T, owner: str) -> float:
    """T, the blend's duration: the ``startup_time`` of every caller (and of a RunSpec)."""
    return check_number(T, "startup_time", owner, positive=True, note="s")


def blend_input(scenario: Scenario, startup_time: float = STARTUP_TIME) -> np.ndarray | None:
    """The held (n, 9) input [η_ILC, η̇_ILC, η̈_ILC] of the start-up blend, or None.

    Parameters
    ----------
    scenario : Scenario
    startup_time : float
        T, s: the blend reaches zero (with zero rate and acceleration) at t = T.

    Returns
    -------
    (n, 9) array, or None when :func:`applies` is False (a paper case's start).
        Columns laid out as :data:`auvctl.simulator.ILC_ETA`, ``ILC_ETA_DOT``,
        ``ILC_ETA_DDOT``; add a learned input to it (they are both path-frame shifts). The
        along-track columns are zero (:func:`blend_offset`).
    """
    T = _check_time(startup_time, "startup.blend_input")
    if not applies(scenario):
        return None
    e0 = blend_offset(scenario)
    n = scenario.n_steps
    t = np.arange(n) * scenario.dt
    k = min(n, int(np.searchsorted(t, T, side="right")))      # samples with t ≤ T
    out = np.empty((n, N_ILC))
    for rows, tt in ((slice(0, k), t[:k]), (slice(k, n), t[k:k + 1])):
        if rows.start == rows.stop:                     # past T every sample is the s = 1
            continue                                    # value: computed once, broadcast
        b, bd, bdd = smooth_step(tt, T)
        out[rows, ILC_ETA] = b[:, None] * e0[None, :]
        out[rows, ILC_ETA_DOT] = bd[:, None] * e0[None, :]
        out[rows, ILC_ETA_DDOT] = bdd[:, None] * e0[None, :]
    return out


def blend_info(scenario: Scenario, startup_time: float | None) -> float | None:
    """What a result states: T (s) when a blend over T was applied to ``scenario``, else None
    (not asked for, or a paper case's start)."""
    if startup_time is None:
        return None
    T = _check_time(startup_time, "startup.blend_info")
    return T if applies(scenario) else None
