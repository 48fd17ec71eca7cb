"""Frequency-domain design and convergence certificate of the serial ILC (Eqs. 3-5).

The serial law of Eq. (4), U_{j+1} = Q[U_j + L·E_j], shifts the reference of the kinematics
law by η_ILC = (s, h, e) in the path frame {F} (Eq. 5). With C the closed loop from that
shift to the path-frame position error η_1e, and auvctl's sign convention (η_1e is output
minus reference, so the paper's E_j is −η_1e), one trial maps the error as

    e_{j+1} = Q(I − C·L) e_j + (1 − Q) d

(C after L: the learned input U = L·E passes through the loop; with Q a scalar per frequency
it commutes). The trials converge monotonically in the ℓ2 sense *if* σ̄(Q(I − C·L)(jω)) < 1
at every frequency (Bristow, Tharayil & Alleyne 2006, IEEE Control Systems Magazine, Sec.
"Robustness"); per axis, |Q(jω)|·|1 − (C·L)_ii(jω)| < 1 is the decoupled version of the same
test. Both are *sufficient* conditions, not necessary ones: a design that fails them may
still converge. Q is applied forward and backward (zero phase), Q = Q0·Q0~, so its effective
gain is |Q0(e^{jωdt})|².

What the certificate knows
--------------------------
Only what a user has: the belief (the controller's model and its declared bounds Ω_θ) and the
disturbance as declared (the ``--disturbance`` model at its nominal, zero phases). The
candidate plants are drawn around the belief over the declared deviation bounds
(:func:`uncertainty_set`); every linearisation and operating point is computed on such a
plant under the zero-phase disturbance (:func:`model_scenario`). The certificate never reads
``Scenario.true_params`` or the phases drawn for the true world, so two scenarios that differ
only there get bit-identical certificates.

What python-control computes
----------------------------
* the linearised loop G (9 inputs: the shift and its two derivatives) is a
  ``control.StateSpace`` (:meth:`Linearization.ss`), and G(e^{jωdt}) is
  ``control.frequency_response`` of it;
* the shift carries its exact derivatives, S(jω) = [I; jωI; (jω)²I] (9×3). S is improper
  (a differentiator), so neither a discrete nor a proper continuous system can hold it: it
  is a ``control.FrequencyResponseData`` (:func:`derivative_stack`), and C = G·S is FRD
  multiplication;
* Q = Q0·Q0~ is a product of ``control.TransferFunction`` factors: each Butterworth
  section of Q0 and its adjoint Q0(1/z) (poles outside the unit circle: anti-causal, so it
  is evaluated on the unit circle, never simulated), multiplied as FRDs (:func:`q_system`,
  :func:`q_frd`; one multiplied-out polynomial would lose digits); L is a static
  ``control.ss`` or, for a dynamic L, an FRD (:func:`l_system`);
* the bound: M = Q·(I − C·L) by FRD arithmetic, its diagonal magnitudes per axis and σ̄ by
  ``control.singular_values_response`` (:func:`bound_response`).

python-control does not do: the Jacobians (CasADi), the trim runs (the simulator), the
Welch/CSD estimate of a measured C (scipy), and the worst case over the set (a max over
arrays). Without slycot its StateSpace evaluation is one dense LU of (zI − A) per frequency
(n = 113 states for DIARC): with multithreaded OpenBLAS on a few shared cores that is ten
times slower than one thread, so it runs with OpenBLAS held to one thread.

How C is obtained here
----------------------
* **From the model** (:func:`linearize`): the simulator's closed-loop step
  ``(z, t, ilc, world) -> z_next`` is rewritten in coordinates relative to the reference —
  position as the path-frame error η_1e, heading as ψ − ψ_d, the rest unchanged — and
  differentiated with ``ca.jacobian`` at an operating point taken from an undisturbed run
  of a *trim* trajectory (straight leg, steady turn, steady helix) at a late sample. On these
  trims the relative-coordinate map does not depend on t (the plant and both laws are
  invariant to a rotation about the vertical and a change of depth), so freezing it at one
  sample is exact for the trim itself; what is frozen is the operating point (the small slow
  drift left in the DIARC estimates, and the excursions the disturbance causes around the
  trim). Along a general curved path the loop is time-varying and this is a local model.
  The map has 9 inputs (η_ILC, η̇_ILC, η̈_ILC); a shift s carries its derivatives, so
  C(jω) = G_0(e^{jωdt}) + jω G_1(e^{jωdt}) + (jω)² G_2(e^{jωdt}), G_k the 3-input blocks.
* **From recorded learning trials** (:func:`measure`, :mod:`auvctl.measured`): the change
  of the error between trials against the change of the learned shift, less the belief
  model's prediction: the model error the certificate adds with ``data``.
* **From data** (:func:`empirical_response`): trials with a periodic multisine added on one
  shift axis at a time (with its exact derivatives), the response minus an unexcited trial,
  through ``scipy.signal.csd`` / ``welch``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy import signal

from . import controllers as ctrl_mod
from . import disturbance as dist_mod
from . import measured, reference, simulator
from .caches import Cache
from .compiled import cse_function
from .conventions import OMEGA_DIST, TRIMS
from .conventions import PATH_AXES as AXES
from .errors import FieldError, check_sequence
from .guidance import rotation_F
from .learning.driver import learn
from .learning.filters import check_q
from .learning.serial import SerialILC
from .params import AUVParams, Deviation
from .reference import path_angles
from .scenarios import Scenario

MONOTONE_TRIALS = 5     # trials over which the monotone check follows the recursion (the
                        # horizon; the contraction bound covers every trial)
MONOTONE_FLOOR = 0.01   # the monotone check follows a trial's error down to this fraction of
                        # trial 0's (per axis): below it a predicted rise is of an error the
                        # trials no longer resolve (the part that does not repeat is larger;
                        # with --data the measured one is used where it is larger)
DISC_POINTS = 16        # points on the circle |ΔC_ii| = ρ|C_ii| the monotone check samples
TRIM_DURATION = 400.0                # s of undisturbed trim run before linearising
AVG_EVERY = 50                       # samples between the states of an averaged model
AVG_SPAN = 2 * math.pi / 0.1         # s: one period of the paper's slowest disturbance line
PHASOR_T0 = 100.0                    # s: start of the window of the 0.3 rad/s phasor
# Signal names of the python-control systems built here: the 9 inputs of the linearised
# step are the held shift η_ILC = (s, h, e) along/cross/vertical and its first and second
# time derivatives (simulator.N_ILC); the outputs are the path-frame position error η_1e.
SHIFT_NAMES = tuple(f"U_{a}" for a in AXES)                                  # C(jω)'s inputs
INPUT_NAMES = SHIFT_NAMES + tuple(f"U_dot_{a}" for a in AXES) + tuple(
    f"U_ddot_{a}" for a in AXES)                                             # ss()'s inputs
OUTPUT_NAMES = tuple(f"{e}_{a}" for e, a in zip(("x_e", "y_e", "z_e"), AXES, strict=True))


def deviation_groups(vehicle) -> dict:
    """Groups of parameters that share one δ at a corner of the deviation box: those of
    deviation class "inertia", the channel inertias of class "rotational", and the other
    "rotational" ones (for the paper's vehicle, Section 4: m11..m33 ±10 %; m55, m66 ±30 %; the
    hydrodynamic coefficients ±30 %). Empty groups are left out."""
    inertias = set(vehicle.inertia.values())
    cls = {n: vehicle.by_name[n].deviation for n in vehicle.names}
    groups = {"inertia": tuple(n for n in vehicle.names if cls[n] == "inertia"),
              "rotational": tuple(n for n in vehicle.names
                                  if cls[n] == "rotational" and n in inertias),
              "hydro": tuple(n for n in vehicle.names
                             if cls[n] == "rotational" and n not in inertias)}
    return {k: v for k, v in groups.items() if v}


# --------------------------------------------------------------------------------------------
# design defaults and the Q filter
# --------------------------------------------------------------------------------------------
def design_defaults() -> dict:
    """Gains, cutoff (Hz) and order of the serial ILC: :class:`auvctl.learning.SerialILC`'s."""
    cfg = SerialILC()
    return {"gains": cfg.gains, "cutoff_hz": cfg.cutoff_hz, "order": cfg.order,
            "source": "auvctl.learning.SerialILC"}


def _design(gains, cutoff_hz, order) -> tuple:
    """The serial design to certify, the law's defaults where None, checked as the law
    checks them (gains > 0 may exceed 1 here: a certificate may show a design fail)."""
    d = design_defaults()
    gains = d["gains"] if gains is None else check_sequence(
        gains, "gains", 3, "certify", what="learning gains (along, cross, vertical)",
        positive=True)
    cutoff_hz, order = check_q(d["cutoff_hz"] if cutoff_hz is None else cutoff_hz,
                               d["order"] if order is None else order, "certify")
    return tuple(gains), cutoff_hz, order


def q_sos(cutoff_hz: float, order: int, dt: float) -> np.ndarray:
    """The single-pass Butterworth low-pass Q0 (second-order sections) at sample time dt —
    the learning law's own filter (:meth:`auvctl.learning.SerialILC.q_sos`)."""
    return SerialILC(cutoff_hz=cutoff_hz, order=order).q_sos(dt)


def q_gain(omega, cutoff_hz: float, order: int, dt: float) -> np.ndarray:
    """Effective zero-phase Q of sosfiltfilt: |Q0(e^{jω dt})|² at ω (rad/s)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    return SerialILC(cutoff_hz=cutoff_hz, order=order).q_response(omega / (2 * np.pi), dt)


def default_grid(dt: float, n: int = 300, w_min: float = 1e-3) -> np.ndarray:
    """Log-spaced frequencies (rad/s) from ``w_min`` to Nyquist π/dt, with ω0 = 0.3 included."""
    w = np.geomspace(w_min, math.pi / dt, n)
    return np.unique(np.append(w, OMEGA_DIST))


# --------------------------------------------------------------------------------------------
# the python-control systems: S, Q, L and the bound
# --------------------------------------------------------------------------------------------
def _one_blas_thread():
    """numpy's BLAS held to one thread (threadpoolctl, restored after): python-control
    evaluates a StateSpace by one dense LU of (zI − A) per frequency, and on a few shared
    cores the multithreaded LU of these ~100-state loops is ten times slower than one
    thread (0.41 s against 4.1 s for DIARC's 113-state loop on 300 frequencies)."""
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api="blas")


def derivative_stack(omega):
    """S(jω) = [I; jω I; (jω)² I] (9×3 ``control.FrequencyResponseData``): the shift with
    its exact first and second derivatives, the inputs of the 9-input loop. Improper, so an
    FRD rather than a system; C = G·S."""
    import control
    omega = np.asarray(omega, dtype=float)
    s = 1j * omega
    S = np.zeros((9, 3, omega.size), dtype=complex)
    for k, f in enumerate((np.ones_like(s), s, s * s)):
        for i in range(3):
            S[3 * k + i, i] = f
    return control.frd(S, omega, inputs=list(SHIFT_NAMES), outputs=list(INPUT_NAMES),
                       name="S")


def q_system(cutoff_hz: float, order: int, dt: float) -> tuple:
    """The zero-phase Q = Q0·Q0~ of sosfiltfilt as python-control systems: the factors
    (``control.TransferFunction``, dt) Q0_k and Q0_k(1/z) of each Butterworth section of Q0
    (:func:`q_sos`), whose product is Q (:func:`q_frd`). The adjoint's poles are the mirror
    images 1/p outside the unit circle (it is anti-causal: evaluate it on the unit circle, do
    not simulate it); there its response is conj(Q0), so Q(e^{jωdt}) = |Q0(e^{jωdt})|².

    The factors stay separate: multiplied out (one polynomial of degree 4·order, its roots
    clustered at z = 1) or realised as one state space, Q loses digits — 1e-7 for order 4,
    against 1e-12 section by section, as scipy's ``sosfreqz`` does."""
    import control
    parts = []
    for sec in q_sos(cutoff_hz, order, dt):
        b, a = np.asarray(sec[:3]), np.asarray(sec[3:])
        parts.append(control.tf(b, a, dt, name="Q0"))
        parts.append(control.tf(b[::-1], a[::-1], dt, name="Q0~"))   # Q0_k(1/z)
    return tuple(parts)


def q_frd(cutoff_hz: float, order: int, dt: float, omega):
    """Q(e^{jωdt}) on ``omega`` (rad/s): the product of :func:`q_system`'s factors by
    ``control.frequency_response`` and FRD multiplication (real, = |Q0|² to rounding)."""
    return _frd(q_system(cutoff_hz, order, dt), np.asarray(omega, dtype=float))


def l_system(L, omega=None):
    """The learning filter as python-control: the serial law's three gains as a static
    ``control.ss`` (D = diag L; no states, so no timebase), a dynamic L (nω, 3, 3) on
    ``omega`` as an FRD."""
    import control
    names = {"inputs": list(OUTPUT_NAMES), "outputs": list(SHIFT_NAMES), "name": "L"}
    L = np.asarray(L)
    if L.ndim == 1:
        return control.ss([], [], [], np.diag(L.astype(float)), **names)
    return control.frd(np.transpose(L, (1, 2, 0)), np.asarray(omega, dtype=float), **names)


def loop_map(C, Q, L, omega):
    """The trial map M = Q·(I − C·L) of one loop as a 3×3 ``control.FrequencyResponseData``
    (FRD arithmetic on ``C``, ``Q`` and ``L``: python-control systems or FRDs on ``omega``)."""
    M = _frd(Q, omega) * (_identity(omega) - C * _frd(L, omega))
    M.set_inputs(list(OUTPUT_NAMES))
    M.set_outputs(list(OUTPUT_NAMES))
    return M


def bound_response(C, Q, L, omega) -> np.ndarray:
    """The convergence bounds of one loop, shape (nω, 4): per axis |Q|·|1 − (C L)_ii| and the
    coupled σ̄(Q(I − C L)), by FRD arithmetic on ``C`` (3×3 FRD), ``Q`` and ``L``
    (python-control systems or FRDs on ``omega``) and ``control.singular_values_response``."""
    import control
    M = loop_map(C, Q, L, omega)
    per_axis = np.abs(np.diagonal(M.frdata, axis1=0, axis2=1))        # (nω, 3)
    sv = control.singular_values_response(M, omega).frdata[0, 0].real  # σ̄: largest first
    return np.concatenate([per_axis, sv[:, None]], axis=1)


def _frd(sys_, omega):
    """An FRD on ``omega`` of a system, an FRD (as is) or a product of factors (a tuple)."""
    import control
    if isinstance(sys_, control.FrequencyResponseData):
        return sys_
    if isinstance(sys_, (tuple, list)):
        out = _frd(sys_[0], omega)
        for f in sys_[1:]:
            out = out * _frd(f, omega)
        return out
    with _one_blas_thread():
        return control.frequency_response(sys_, omega, squeeze=False)


def _identity(omega):
    import control
    return control.frd(np.eye(3)[:, :, None] * np.ones(len(omega)), omega)


# --------------------------------------------------------------------------------------------
# trims and the uncertainty set
# --------------------------------------------------------------------------------------------
def trim_trajectory(name: str, duration: float = TRIM_DURATION, speed: float = 1.5,
                    radius: float = 50.0, depth: float = 15.0) -> reference.Trajectory:
    """A steady manoeuvre: ``straight`` (constant heading and depth at ``speed``), ``turn``
    (level circle of ``radius`` at the paper's arc rate 0.01π rad/s, as in Eq. 33) or
    ``helix`` (Eq. 36: the same circle descending at 0.1 m/s)."""
    c = 0.01 * math.pi
    if name == "straight":
        def func(t):
            return speed * t, 0 * t, depth + 0 * t
    elif name == "turn":
        def func(t):
            return radius * ca.sin(c * t), -radius * ca.cos(c * t) + radius, depth + 0 * t
    elif name == "helix":
        def func(t):
            return radius * ca.sin(c * t), -radius * ca.cos(c * t) + radius, 0.1 * t + 5
    else:
        raise FieldError("trim", name, f"allowed: {', '.join(TRIMS)}", "trim_trajectory")
    return reference.Trajectory(func, duration, name=f"trim-{name}")


_TRAJ_CACHE = Cache("trim_trajectories", 32)


def _trim_traj(name: str, duration: float) -> reference.Trajectory:
    # one Trajectory object per trim keeps the simulator's compiled-loop cache warm
    return _TRAJ_CACHE.get((name, duration), lambda: trim_trajectory(name, duration))


def trim_scenario(name: str, base: Scenario, disturbance=None,
                  duration: float = TRIM_DURATION) -> Scenario:
    """The trim ``name`` with the plant, belief, gains, limits and dt of ``base``; starts on
    the reference at the reference speed; no disturbance unless given."""
    traj = _trim_traj(name, duration)
    th, psi, U = traj.angles(0.0)
    pos = traj.position(0.0)
    x0 = (*pos, th, psi, U, 0.0, 0.0, 0.0, 0.0)
    return Scenario(trajectory=traj, disturbance=dist_mod.resolve(disturbance), x0=x0,
                    true_params=base.true_params, belief=base.belief, dt=base.dt,
                    duration=duration, limits=base.limits, kinematics=base.kinematics,
                    name=f"trim-{name}")


def model_scenario(scenario: Scenario, plant: AUVParams | None = None) -> Scenario:
    """``scenario`` as its user declares it: the plant ``plant`` (default: the belief's
    parameters), the controller's belief unchanged, the disturbance model at its nominal
    phases (zero). What the certificate linearises; it reads neither
    ``scenario.true_params`` nor the phases drawn for the true world."""
    d = scenario.disturbance
    return scenario.replace(true_params=scenario.belief.params if plant is None else plant,
                            disturbance=d.with_phase((0.0,) * len(d.phase)))


@dataclass(frozen=True)
class Draw:
    """One member of the uncertainty set: a label and a candidate true plant (AUVParams)."""

    label: str
    plant: AUVParams

    @property
    def belief(self):
        """Removed in 0.4.1: the set varies the candidate true plant around the belief."""
        raise AttributeError("Draw.belief was removed in auvctl 0.4.1: the uncertainty set "
                             "now holds candidate true plants around the belief (Draw.plant)")


def _plant_for(belief: AUVParams, delta: dict) -> AUVParams:
    # belief = true·(1 − δ) (params.Deviation), so the plant behind a belief is belief/(1 − δ)
    return belief.scaled({f: 1.0 / (1.0 - d) for f, d in delta.items()})


def uncertainty_set(belief, n_random: int = 3, seed: int = 0,
                    deviation: Deviation | None = None) -> list[Draw]:
    """The candidate true plants the certificate is checked on, centred on the belief.

    ``belief`` is the controller's :class:`~auvctl.params.Belief` (or its AUVParams). With
    belief = true·(1 − δ) and the declared bounds |δ| ≤ 10 % on m11..m33, ≤ 30 % on m55, m66
    and the hydrodynamic coefficients (``deviation``; the bounds Ω_θ = belief/(1 ± δ_max)
    that ``make_belief`` declares), the plants are belief/(1 − δ) at: δ = 0 (``exact``: the
    belief is right); the corners with one δ = ±δ_max per class — translational inertias,
    rotational inertias, hydrodynamic coefficients: 2³ = 8, the (+, +, +) corner being the
    paper's plant for the paper's belief; and ``n_random`` independent uniform draws of every
    deviated coefficient (``default_rng(seed + i)``). The restoring coefficient is not
    varied (class "hydrostatic", as ``make_belief`` never deviates it).
    """
    deviation = deviation or Deviation()
    b = getattr(belief, "params", belief)
    vehicle = b.vehicle
    dmax = {f: deviation.max_for(f, vehicle) for f in vehicle.names}
    draws = [Draw("exact", b)]
    groups = deviation_groups(vehicle)
    for signs in np.ndindex(*(2,) * len(groups)):
        delta, label = {}, []
        for (cls, names), sgn in zip(groups.items(), signs, strict=True):
            s = 1.0 if sgn == 0 else -1.0
            label.append(f"{cls}{'+' if s > 0 else '-'}")
            delta.update({f: s * dmax[f] for f in names})
        draws.append(Draw(" ".join(label), _plant_for(b, delta)))
    for i in range(n_random):
        rng = np.random.default_rng(seed + i)      # make_belief's draw order, per coefficient
        delta = {f: float(rng.uniform(-d, d)) for f, d in dmax.items() if d > 0}
        draws.append(Draw(f"random{seed + i}", _plant_for(b, delta)))
    return draws


# --------------------------------------------------------------------------------------------
# linearisation in coordinates relative to the reference
# --------------------------------------------------------------------------------------------
def _states(scenario: Scenario, law, t_lin: float, n_avg: int = 0,
            every: int = AVG_EVERY) -> list:
    """Carried states z of an unexcited run of ``scenario`` (the simulator's cached
    :class:`~auvctl.simulator.Loop`): at sample ``t_lin``, then ``n_avg`` more each
    ``every`` samples after it."""
    loop = simulator.loop_for(scenario, law)
    world = simulator.world_vector(scenario)
    n_lin = int(round(t_lin / scenario.dt))
    z = loop.advance(simulator.carried_state(scenario, loop.law), 0, n_lin, world)
    out, k = [(n_lin * scenario.dt, z)], n_lin
    for _ in range(n_avg):
        z = loop.advance(z, k, every, world)
        k += every
        out.append((k * scenario.dt, z))
    for _, zz in out:
        if not np.all(np.isfinite(zz)):
            raise simulator.SimulationError(f"trim run {scenario.name} diverged")
    return out


class _Linearizer:
    """Jacobians of the relative-coordinate step, built once with ``world`` symbolic."""

    def __init__(self, scenario: Scenario, law, open_at: int | None = None) -> None:
        step = cse_function(simulator.build_step(scenario, law, open_at=open_at))
        nz = step.size1_in(0)
        zr = ca.SX.sym("zr", nz)
        t = ca.SX.sym("t")
        ilc = ca.SX.sym("ilc", step.size1_in(2))      # with the opened τ_i last, if any
        world = ca.SX.sym("world", step.size1_in(3))
        traj = scenario.trajectory

        def frame(tt):
            pos = traj.expr(tt)
            th, psi, _ = path_angles(ca.jacobian(pos, tt))
            return pos, rotation_F(th, psi), psi

        pos0, R0, psi0 = frame(t)
        z_abs = ca.vertcat(pos0 + R0 @ zr[0:3], zr[3], zr[4] + psi0, zr[5:])
        z_next, log = step(z_abs, t, ilc, world)
        t1 = ca.SX.sym("t1")
        pos1, R1, psi1 = frame(t1)
        zn = ca.vertcat(R1.T @ (z_next[0:3] - pos1), z_next[3], z_next[4] - psi1, z_next[5:])
        zn = ca.substitute(zn, t1, t + scenario.dt)
        # absolute -> relative: η_1e = R(θ_d, ψ_d)ᵀ(η_1 − η_1d) (Eq. 5), ψ − ψ_d
        self.to_rel = ca.Function("to_rel", [zr, t], [ca.vertcat(
            R0.T @ (zr[0:3] - pos0), zr[3], zr[4] - psi0, zr[5:])])
        self.jac = ca.Function("rel_jac", [zr, t, ilc, world],
                               [ca.jacobian(zn, zr), ca.jacobian(zn, ilc)])
        if open_at is not None:     # the law's commanded τ_i: value and Jacobians
            y = log[log.numel() - 1]
            self.opened = ca.Function("opened", [zr, t, ilc, world],
                                      [y, ca.jacobian(y, zr), ca.jacobian(y, ilc)])


_LINEARIZERS = Cache("linearizers", 16)


def _linearizer(scenario: Scenario, law, open_at: int | None = None) -> _Linearizer:
    return _LINEARIZERS.get((*simulator.loop_key(scenario, law), open_at),
                            lambda: _Linearizer(scenario, law, open_at))


def opened_loop(scenario: Scenario, law, open_at: int, tk: float, z) -> tuple:
    """(A, B_w, C, D) of the closed loop at carried state ``z`` (time ``tk``) opened at
    actuator ``open_at``, in relative coordinates: δz⁺ = A δz + B_w δw, commanded
    δτ_i = C δz + D δw, with w the applied τ_i. Broken at the operating point's own τ_i
    (the loop's steady input, saturated), the other inputs and the ILC shift at zero. At a
    saturated operating point the law's gain is really 0: then the row describes the loop
    as if the actuator had room."""
    lz = _linearizer(scenario, law, open_at)
    world = simulator.world_vector(scenario)
    zr = np.asarray(lz.to_rel(z, tk)).ravel()
    u = np.zeros(simulator.N_ILC + 1)
    # the commanded τ_i and its Jacobians do not read w (the applied τ_i acts from the next
    # sample on): one evaluation; w is the command, saturated as the loop has it
    y, C, D = (np.atleast_2d(np.asarray(m)) for m in lz.opened(zr, tk, u, world))
    lo = 0.0 if open_at == 0 else -scenario.limits.tau_max[open_at]
    u[-1] = min(max(float(y[0, 0]), lo), scenario.limits.tau_max[open_at])
    A, B = (np.asarray(m) for m in lz.jac(zr, tk, u, world))
    return A, B[:, -1:], C, D[:, -1:]


@dataclass
class Linearization:
    """The closed loop linearised about a trim: δz_{k+1} = A δz_k + B δilc_k, δη_1e = Cm δz_k.

    ``A`` (nz×nz) and ``B`` (nz×9) are in relative coordinates (η_1e, θ, ψ − ψ_d, ν, τ_prev,
    controller state); ``Cm`` = [I_3 0] picks η_1e; there is no feedthrough (the error at
    sample k depends only on the state at k).
    """

    trim: str
    controller: str
    draw: str
    t_lin: float
    dt: float
    A: np.ndarray
    B: np.ndarray
    z_op: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def Cm(self) -> np.ndarray:
        c = np.zeros((3, self.A.shape[0]))
        c[:, :3] = np.eye(3)
        return c

    def ss(self):
        """``control.StateSpace`` (discrete, dt) from the 9 ILC channels to η_1e (3).

        Inputs :data:`INPUT_NAMES` (``U_along``, ``U_cross``, ``U_vertical``, then
        ``U_dot_*`` and ``U_ddot_*``: the shift and its derivatives), outputs
        :data:`OUTPUT_NAMES` (``x_e_along``, ``y_e_cross``, ``z_e_vertical``, m).
        """
        import control
        return control.ss(self.A, self.B, self.Cm, np.zeros((3, 9)), self.dt,
                          inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                          name=f"C_{self.controller}_{self.trim}")

    def __repr__(self) -> str:
        return (f"Linearization({self.controller} about the {self.trim} trim, belief "
                f"{self.draw!r}, t_lin = {self.t_lin:g} s, dt = {self.dt:g} s, A "
                f"{self.A.shape[0]}x{self.A.shape[1]}, B {self.B.shape[0]}x{self.B.shape[1]}; "
                ".ss(), .frd(omega), .response(omega))")

    def response(self, omega) -> np.ndarray:
        """C(jω) of the shift with its derivatives, shape (nω, 3, 3): :meth:`frd`'s data,
        G_0 + jω G_1 + (jω)² G_2 with G(e^{jωdt}) = Cm (e^{jωdt} I − A)^{-1} B."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        # python-control sorts the grid (and an FRD wants distinct points): map back
        w, back = np.unique(omega, return_inverse=True)
        return np.transpose(self.frd(w).frdata, (2, 0, 1))[back.ravel()]

    def frd(self, omega):
        """``control.FrequencyResponseData`` of C(jω) (3×3) on ``omega`` (rad/s, sorted):
        ``control.frequency_response`` of :meth:`ss` times :func:`derivative_stack`."""
        import control
        omega = np.asarray(omega, dtype=float)
        with _one_blas_thread():
            G = control.frequency_response(self.ss(), omega, squeeze=False)
        C = G * derivative_stack(omega)
        return control.frd(C.frdata, C.omega, inputs=list(SHIFT_NAMES),
                           outputs=list(OUTPUT_NAMES), name=f"C_{self.controller}_{self.trim}")

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def linearize(trim: str = "helix", controller="ismc", scenario: Scenario | None = None,
              t_lin: float = TRIM_DURATION - 10.0, duration: float | None = None,
              draw: str = "exact", operating: str = "trim",
              plant: AUVParams | None = None) -> Linearization:
    """Linearise the closed loop about ``trim`` for ``controller``, on the plant ``plant``.

    Belief, gains, limits, dt and the disturbance *model* come from ``scenario`` (default:
    the paper's helical dive with Disturbance 1), the plant is ``plant`` (default: the
    belief's parameters) and the disturbance's phases are zero (:func:`model_scenario`: the
    scenario's true plant and drawn phases are never read). The Jacobian is that of the step
    with this disturbance model, so its velocity-dependent terms (∂D/∂ν) enter and its purely
    time-varying terms (zero Jacobian) do not.

    ``operating``:
      * ``"trim"`` — the carried state at ``t_lin`` of an *undisturbed* run of the trim
        started on the reference at the reference speed (transients have died by then: the
        ISMC integrator settles in tens of seconds, DIARC's estimates drift only slowly),
        frozen there.
      * ``"disturbed"`` — the run carries the declared disturbance (zero phases), and A, B
        are averaged over the states of one period of its slowest line (2π/0.1 s, every
        0.5 s) after ``t_lin``: the mean (zeroth-harmonic) term of the periodically time-varying
        linearisation, i.e. the loop as it operates while the disturbance acts (DIARC's
        estimates and covariances in their disturbed regime).
    """
    if operating not in ("trim", "disturbed"):
        raise FieldError("operating", operating, "allowed: trim, disturbed", "linearize")
    base = model_scenario(scenario or default_scenario(), plant)
    law = ctrl_mod.make(controller)
    n_avg = int(AVG_SPAN / (AVG_EVERY * base.dt)) if operating == "disturbed" else 0
    if duration is None:
        duration = _run_duration(t_lin, n_avg, base.dt)
    lin_scen = trim_scenario(trim, base, disturbance=base.disturbance, duration=duration)
    lz = _linearizer(lin_scen, law)
    run_scen = lin_scen if operating == "disturbed" else trim_scenario(
        trim, base, disturbance=None, duration=duration)
    states = _states(run_scen, law, t_lin, n_avg)
    world = simulator.world_vector(lin_scen)       # the model's plant, zero phases
    A = B = 0.0
    for tk, z in states:
        zr = np.asarray(lz.to_rel(z, tk)).ravel()
        Ak, Bk = (np.asarray(m) for m in lz.jac(zr, tk, np.zeros(9), world))
        A, B = A + Ak / len(states), B + Bk / len(states)
    zr0 = np.asarray(lz.to_rel(states[0][1], states[0][0])).ravel()
    return Linearization(trim=trim, controller=law.name, draw=draw, t_lin=t_lin, dt=base.dt,
                         A=A, B=B, z_op=zr0, info={"operating": operating,
                                                   "n_states": len(states)})


def _run_duration(t_lin: float, n_avg: int, dt: float) -> float:
    """A trim run's length: to ``t_lin``, the ``n_avg`` averaged states and one second more
    (one length per (t_lin, n_avg): the trajectory and its compiled loop are shared)."""
    return t_lin + (n_avg + 1) * AVG_EVERY * dt + 1.0


def operating_state(trim: str, base: Scenario, law, t_lin: float = TRIM_DURATION - 10.0):
    """(t, z, scenario): the carried state at ``t_lin`` of the undisturbed run of ``trim``
    on ``base`` (give :func:`model_scenario`'s: the belief plant), the operating point
    :func:`linearize` uses with ``operating="trim"`` (same run, same compiled loop)."""
    run_scen = trim_scenario(trim, base, disturbance=None,
                             duration=_run_duration(t_lin, 0, base.dt))
    (tk, z), = _states(run_scen, ctrl_mod.make(law), t_lin)
    return tk, z, run_scen


_DEFAULT = Cache("default_scenario", 1)


def default_scenario() -> Scenario:
    """The paper's helical dive with Disturbance 1 (one object, so caches stay warm)."""
    return _DEFAULT.get("s", lambda: Scenario.paper("helical", disturbance=1))



# --------------------------------------------------------------------------------------------
# the certificate
# --------------------------------------------------------------------------------------------
_RESP_CACHE = Cache("responses", 64)


def responses(scenario: Scenario | None = None, controllers=("diarc", "ismc"), trims=TRIMS,
              n_random: int = 3, seed: int = 0, omega=None,
              operating: str = "disturbed", workers: int = 1) -> dict:
    """C(jω) over the uncertainty set around the scenario's belief: {(controller, trim):
    {"omega", "labels", "C" (n_draw, nω, 3, 3), "frd" (one 3×3 FRD per draw), "lin":
    Linearization of the ``exact`` plant (= the belief)}} (cached). Only
    :func:`model_scenario` of ``scenario`` is read, and it is also the cache key.

    ``workers`` > 1 computes the (law, trim) sets not yet cached in that many forked
    processes (the trim runs and Jacobians are independent); the numbers are the same."""
    model = model_scenario(scenario or default_scenario())
    omega = default_grid(model.dt) if omega is None else np.asarray(omega, dtype=float)
    keys, jobs = {}, {}
    for controller in controllers:
        law = ctrl_mod.make(controller)
        for trim in trims:
            key = (*simulator.loop_key(model, law), repr(model.to_dict()), trim, n_random,
                   seed, omega.tobytes(), operating)
            keys[(law.name, trim)] = key
            if not _RESP_CACHE.contains(key):
                jobs[key] = (model, controller, trim, n_random, seed, omega, operating)
    if workers > 1 and len(jobs) > 1:
        done = dict(zip(jobs, _in_processes(list(jobs.values()), workers), strict=True))
    else:
        done = {}
    return {nt: _RESP_CACHE.get(key, lambda key=key: _with_frds(
        done[key] if key in done else _response_set(*jobs[key]), model))
        for nt, key in keys.items()}


_JOBS: list = []        # the jobs of _in_processes, inherited by the forked children


def _in_processes(jobs: list, workers: int) -> list:
    """The response sets of ``jobs`` in forked processes. The jobs are not pickled (a
    scenario may hold a user's model or trajectory functions, which pickle cannot carry):
    the children inherit them, with the loaded loops, and get only an index. Where fork is
    not available they run here, one after another."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    global _JOBS
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        return [_response_set(*job) for job in jobs]
    _JOBS = list(jobs)
    try:
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=ctx) as pool:
            return list(pool.map(_response_job, range(len(jobs))))
    finally:
        _JOBS = []


def _response_job(i: int) -> dict:
    return _response_set(*_JOBS[i])


def _with_frds(r: dict, model) -> dict:
    """A response set with its FRDs (python-control objects are built in the parent)."""
    return {**r, "frd": [control_frd(c, r["omega"]) for c in r["C"]], "_base": model}


def _response_set(model, controller, trim, n_random, seed, omega, operating) -> dict:
    t0 = time.perf_counter()
    draws = uncertainty_set(model.belief, n_random, seed)
    lins, C = [], []
    for d in draws:
        lin = linearize(trim, controller, model, draw=d.label, operating=operating,
                        plant=d.plant)
        C.append(np.transpose(lin.frd(omega).frdata, (2, 0, 1)))
        lins.append(lin)
    return {"omega": omega, "labels": [d.label for d in draws], "C": np.array(C),
            "lin": lins[0], "seconds": time.perf_counter() - t0}


def bounds(C, Q, L, omega=None) -> np.ndarray:
    """The convergence bound of every learning design over a set of loops: per axis
    |Q|·|1 − (C L)_ii| and the coupled σ̄(Q(I − C L)), shape (n_draw, nω, 4)
    (:func:`bound_response` per loop).

    ``C``: one 3×3 ``control.FrequencyResponseData`` per loop, or their data (n_draw, nω,
    3, 3); ``Q``: :func:`q_system`'s factors (or their FRD, :func:`q_frd`); ``L``: the serial
    law's three gains or a dynamic L's response (nω, 3, 3) on ``omega``.
    """
    if omega is None:
        raise TypeError("bounds(C, Q, L, omega): since auvctl 0.4.1 Q is q_system's factors "
                        "(or q_frd) and omega the grid; bounds(C, q_gain, L) of 0.4.0 is gone")
    omega = np.asarray(omega, dtype=float)
    if isinstance(C, np.ndarray):
        C = [control_frd(c, omega) for c in C]
    Qf = _frd(Q, omega)
    Lf = _frd(l_system(L, omega), omega)
    return np.array([bound_response(c, Qf, Lf, omega) for c in C])


@dataclass(frozen=True)
class Certificate:
    """Result of :func:`certify`.

    ``entries``: one dict per (controller, trim, axis ∈ along/cross/vertical/coupled) with the
    supremum over frequency and over the uncertainty set (``sup``), the frequency where it
    peaks (``omega_peak`` rad/s) and the candidate plant that attains it (``draw``, a label of
    :func:`uncertainty_set`), plus the value at
    the disturbance line ω0 = 0.3 rad/s (``at_omega0``). ``holds`` — the one verdict, for the
    serial law's certificate (:func:`certify`) and the model-based design
    (:func:`auvctl.learning.design`) alike — is True when every sup < ``required`` (1, or
    1 − the margin a design asks for); ``margin`` = 1 − max sup. ``learning_filter`` says
    which L was certified ("" for the serial law's static ``gains``).
    """

    gains: tuple
    cutoff_hz: float
    order: int
    dt: float
    scenario: str
    draws: list
    omega: np.ndarray
    entries: list
    curves: dict = field(default_factory=dict, repr=False)      # worst case (nω, 4)
    lc: dict = field(default_factory=dict, repr=False)          # (C L)_ii (n_draw, nω, 3)
    seconds: float = 0.0
    source: str = ""
    operating: str = "disturbed"
    learning_filter: str = ""
    required: float = 1.0
    data: dict | None = None         # the measured model error (ModelError.to_dict())
    horizon: int = MONOTONE_TRIALS   # trials the monotone check follows
    # (law, trim) → (label, M): the trial map Q(I − C·L) of the worst candidate plant (by
    # the coupled bound) as a python-control FRD; not saved (a certificate read back from a
    # file has none)
    maps: dict = field(default_factory=dict, repr=False)

    @property
    def sup(self) -> float:
        return max(e["sup"] for e in self.entries)

    @property
    def sup_model(self) -> float:
        """The sup of the model rows only (the bound without the measured model error)."""
        return max(e["sup"] for e in self.entries if e["trim"] != "measured")

    @property
    def sup_data(self) -> float | None:
        """The sup of the rows with the measured model error (None without data)."""
        rows = [e["sup"] for e in self.entries if e["trim"] == "measured"]
        return max(rows) if rows else None

    @property
    def holds(self) -> bool:
        return self.sup < self.required

    @property
    def margin(self) -> float:
        return 1.0 - self.sup

    def plot(self, kind: str = "ilc_certificate_bound", **kw):
        """Draw the certificate, ``kind`` named as the files: ``"ilc_certificate_bound"``
        (:func:`auvctl.plots.convergence_bound`) or ``"ilc_certificate_nyquist"``
        (:func:`auvctl.plots.nyquist_disc`); "bound" and "nyquist" are deprecated."""
        from . import plots  # presentation, imported only to draw
        return plots.draw("Certificate", self, kind, **kw)

    def __repr__(self) -> str:
        worst = max(self.entries, key=lambda e: e["sup"]) if self.entries else None
        at = (f" at {worst['controller']}/{worst['trim']}/{worst['axis']}, "
              f"ω = {worst['omega_peak']:.3g} rad/s" if worst else "")
        laws = sorted({e["controller"] for e in self.entries})
        return (f"Certificate({'holds' if self.holds else 'DOES NOT HOLD'}: sup "
                f"{self.sup:.4f} {'<' if self.holds else '>='} {self.required:g}{at}; "
                f"{self.scenario}, L = "
                f"{self.learning_filter or tuple(self.gains)}, Q order {self.order} "
                f"{self.cutoff_hz:g} Hz, laws {', '.join(laws)}, {len(self.entries)} entries; "
                ".format(), .to_dict())")

    def entry(self, controller: str, trim: str, axis: str, check: str = "contraction"
              ) -> dict:
        for e in self.entries:
            if (e["controller"], e["trim"], e["axis"], e.get("check", "contraction")) == (
                    controller, trim, axis, check):
                return e
        raise KeyError((controller, trim, axis, check))

    def to_dict(self) -> dict:
        return {"gains": list(self.gains), "cutoff_hz": self.cutoff_hz, "order": self.order,
                "dt": self.dt, "scenario": self.scenario, "design_source": self.source,
                "operating": self.operating,
                "q_filter": "Butterworth low-pass applied by sosfiltfilt, |Q0|^2",
                "omega_range": [float(self.omega[0]), float(self.omega[-1])],
                "n_omega": int(self.omega.size), "draws": list(self.draws),
                "learning_filter": self.learning_filter or f"diag{tuple(self.gains)}",
                "required": float(self.required),
                "holds": bool(self.holds), "sup": float(self.sup),
                "margin": float(self.margin), "seconds": float(self.seconds),
                "sup_model": float(self.sup_model), "sup_data": self.sup_data,
                "model_error": self.data, "covers": self.covers(), "horizon": self.horizon,
                "entries": [dict(e) for e in self.entries]}

    def covers(self) -> str:
        """What the verdict is a sufficient condition for, in one sentence."""
        mono = any(e.get("check") == "monotone" for e in self.entries)
        what = ("convergence of the trials (contraction rows)" + (
            f" and a decrease of each axis' error over the first {self.horizon} trials down "
            f"to {MONOTONE_FLOOR:.0%} of trial 0 (monotone rows)" if mono else
            " (no monotone rows: a certificate of auvctl 0.4.1 or earlier)")
            + ", for the frozen linearised trial map of each trim over the candidate plants "
            "around the belief")
        if self.data is None:
            return (what + "; the model error (what the linearisation misses: the real "
                    "plant, DIARC's adaptation between trials) is not covered — give --data")
        pairs = len(self.data.get("pairs", []))
        drift = ("the change of the map between them included" if pairs > 1 else
                 "the change of the map between trials not measured")
        return (what + f", plus the model error measured on {pairs} pair(s) of recorded "
                f"trials ({drift}), assumed no larger, relative to |C|, where they did not "
                "excite the loop")

    def format(self) -> str:
        lines = [f"ILC convergence certificate — {self.scenario}",
                 f"L = {self.learning_filter or self.gains}, Q = Butterworth order "
                 f"{self.order}, cutoff "
                 f"{self.cutoff_hz:g} Hz, applied forward-backward (|Q0|²); dt = {self.dt} s",
                 f"ω ∈ [{self.omega[0]:.3g}, {self.omega[-1]:.4g}] rad/s ({self.omega.size} "
                 f"points); {len(self.draws)} candidate plants around the belief per trim; "
                 f"operating point: "
                 f"{self.operating}",
                 f"{'law':6s} {'trim':9s} {'axis':9s} {'check':11s} {'sup':>7s} "
                 f"{'at ω rad/s':>11s} {'@0.3':>7s}  worst plant"]
        for e in self.entries:
            flag = "" if e["sup"] < self.required else "  FAILS"
            mono = e.get("check") == "monotone"
            at = f"trial {e['trial']}" if mono else f"{e['omega_peak']:.4g}"
            at0 = "" if mono else f"{e['at_omega0']:.4f}"
            lines.append(f"{e['controller']:6s} {e['trim']:9s} {e['axis']:9s} "
                         f"{e.get('check', 'contraction'):11s} {e['sup']:7.4f} "
                         f"{at:>11s} {at0:>7s}  {e['draw']}{flag}")
        if self.data is not None:
            lines.append(measured.describe(self.data))
        verdict = "HOLDS" if self.holds else "DOES NOT HOLD"
        need = "" if self.required == 1.0 else f", required < {self.required:.2f}"
        with_data = ("" if self.sup_data is None else
                     f" (model rows {self.sup_model:.4f}, with the measured error "
                     f"{self.sup_data:.4f})")
        lines.append(f"certificate {verdict}: sup = {self.sup:.4f}{with_data}, margin = "
                     f"{self.margin:+.4f}{need} ({self.seconds:.1f} s)")
        lines.append(f"sufficient condition for {self.covers()}")
        return "\n".join(lines)


def certify(scenario: Scenario | None = None, gains=None, cutoff_hz: float | None = None,
            order: int | None = None, controllers=("diarc", "ismc"), trims=TRIMS,
            n_random: int = 3, seed: int = 0, omega=None,
            operating: str = "disturbed", data=None,
            horizon: int = MONOTONE_TRIALS, workers: int = 1) -> Certificate:
    """Check the sufficient conditions |Q|·|1 − L_i C_ii| < 1 per axis and
    σ̄(Q(I − C L)) < 1 at every frequency up to Nyquist, every trim, every candidate plant of
    :func:`uncertainty_set` (around the scenario's belief) and every base law.

    Defaults: the paper's helical dive with Disturbance 1 (its belief, dt and disturbance
    model), the serial ILC's default design (:func:`design_defaults`), both base laws, the
    three trims. Only what a user has is read (:func:`model_scenario`): the belief and the
    disturbance model at zero phases, never the scenario's true plant or drawn phases. The
    linearisations are cached, so a sweep of cutoffs or orders only recomputes Q.

    ``data``: recorded learning trials (a :class:`auvctl.measured.Record`, or a
    :class:`auvctl.measured.ModelError` already measured): the measured model error is
    added to the bound of the recorded base law (:func:`certificate`); without it the
    certificate says that the model error is not covered. ``workers``: processes for the
    linearisations (:func:`responses`).
    """
    t0 = time.perf_counter()
    base = scenario or default_scenario()
    gains, cutoff_hz, order = _design(gains, cutoff_hz, order)
    resp = responses(base, controllers, trims, n_random, seed, omega, operating, workers)
    if isinstance(data, measured.Record):
        data = measure(resp, data)
    return certificate(resp, gains, cutoff_hz, order, base, seconds=time.perf_counter() - t0,
                       source=design_defaults()["source"], operating=operating, data=data,
                       horizon=horizon)


def measure(resp: dict, rec) -> measured.ModelError:
    """The model error of recorded trials ``rec`` (:class:`auvctl.measured.Record`)
    against the belief's linearisations in ``resp`` (:func:`responses`) of the law they were
    recorded with: measured against every trim, the trim that explains the data best (the
    smallest largest ρ) is kept — the linearisation of the path the trials ran on."""
    name = ctrl_mod.make(rec.base or "diarc").name
    lins = {trim: r["lin"] for (law, trim), r in resp.items() if law == name}
    if not lins:
        raise FieldError("data", rec.source, f"was recorded with base law {name}, which is "
                         f"not certified here (laws: "
                         f"{', '.join(sorted({law for law, _ in resp}))}); give --base {name}")
    best = None
    for trim, lin in lins.items():
        me = measured.model_error(rec, lin.response, trim)
        if best is None or me.rho.max() < best.rho.max():
            best = me
    return best


def certificate(resp: dict, L, cutoff_hz: float, order: int, scenario: Scenario,
                learning_filter: str = "", required: float = 1.0, data=None,
                horizon: int = MONOTONE_TRIALS, **kw) -> Certificate:
    """The certificate of a learning filter ``L`` and Q (``cutoff_hz``, ``order``) over the
    responses ``resp`` of :func:`responses`: :func:`bounds` at every frequency, trim, belief
    and base law. ``L`` is the serial law's three gains or a dynamic L (nω, 3, 3) on the
    responses' grid (then ``learning_filter`` names it). The one certificate: :func:`certify`
    and :func:`auvctl.learning.design` both build theirs here.

    With ``data`` (a :class:`auvctl.measured.ModelError`, :func:`measure`) the recorded
    law gets four more rows, trim ``measured``: the belief's loop at the trim the data
    matched with the measured error added, |Q|·(|1 − (C L)_ii| + |L_ii|·ρ_i·|C_ii|) per axis
    and σ̄(Q(I − C L)) + |Q|·σ̄(L)·ρ_c·σ̄(C) coupled (:func:`data_bounds`)."""
    static = np.ndim(L) == 1
    gains = tuple(float(g) for g in L) if static else ()
    entries, curves, lc, maps = [], {}, {}, {}
    labels, om = None, None
    Q = q_system(cutoff_hz, order, scenario.dt)
    for (name, trim), r in resp.items():
        om, labels = r["omega"], r["labels"]
        b = bounds(r.get("frd", r["C"]), Q, L, om)        # (n_draw, nω, 4)
        i0 = int(np.argmin(np.abs(om - OMEGA_DIST)))
        curves[(name, trim)] = b.max(axis=0)
        worst = int(np.argmax(b[:, :, 3].max(axis=1)))          # by the coupled bound
        Cw = r["frd"][worst] if "frd" in r else control_frd(r["C"][worst], om)
        maps[(name, trim)] = (labels[worst], loop_map(Cw, Q, l_system(L, om), om))
        # (C L)_ii, the per-axis loop the Nyquist figure draws (= L_i C_ii for a diagonal L)
        lc[(name, trim)] = (np.asarray(L) * np.diagonal(r["C"], axis1=-2, axis2=-1) if static
                            else np.diagonal(r["C"] @ L, axis1=-2, axis2=-1))
        for a, axis in enumerate((*AXES, "coupled")):
            d, k = np.unravel_index(int(np.argmax(b[:, :, a])), b.shape[:2])
            entries.append({"controller": name, "trim": trim, "axis": axis,
                            "check": "contraction",
                            "sup": float(b[d, k, a]), "omega_peak": float(om[k]),
                            "draw": labels[d], "at_omega0": float(b[:, i0, a].max()),
                            "gain": gains[a] if static and a < 3 else None})
        # the model rows are the belief-only certificate's, data or not (the data add rows)
        entries += _monotone_entries(name, trim, om, Q, lc[(name, trim)], labels,
                                     _trial0_weights(r, name), "belief model, trial 0",
                                     None, horizon)
    if data is not None:
        entries += _data_entries(resp, Q, L, data, curves, lc, horizon)
    return Certificate(gains=gains, cutoff_hz=cutoff_hz, order=order, dt=scenario.dt,
                       scenario=scenario.label, draws=list(labels or []), omega=om,
                       entries=entries, curves=curves, lc=lc, learning_filter=learning_filter,
                       required=required, data=data.to_dict() if data is not None else None,
                       horizon=int(horizon), maps=maps, **kw)


def data_bounds(C, Q, L, omega, rho, rho_coupled: float) -> np.ndarray:
    """The bound of one loop with a measured relative model error, shape (nω, 4): per axis
    |Q|·(|1 − (C L)_ii| + |L_ii|·ρ_i·|C_ii|), coupled σ̄(Q(I − C L)) + |Q|·σ̄(L)·ρ_c·σ̄(C)
    (triangle inequality on C_true = C + ΔC with |ΔC_ii| ≤ ρ_i|C_ii|, σ̄(ΔC) ≤ ρ_c σ̄(C)):
    :func:`bound_response` plus the error term, by FRD arithmetic and
    ``control.singular_values_response``."""
    import control
    Qf, Lf = _frd(Q, omega), _frd(l_system(L, omega), omega)
    model = bound_response(C, Qf, Lf, omega)
    q = np.abs(Qf.frdata[0, 0])
    c_ii = np.abs(np.diagonal(C.frdata, axis1=0, axis2=1))               # (nω, 3)
    l_ii = np.abs(np.diagonal(Lf.frdata, axis1=0, axis2=1))
    sv_c = control.singular_values_response(C, omega).frdata[0, 0].real
    sv_l = control.singular_values_response(Lf, omega).frdata[0, 0].real
    err = np.concatenate([q[:, None] * l_ii * np.asarray(rho)[None] * c_ii,
                          (q * sv_l * rho_coupled * sv_c)[:, None]], axis=1)
    return model + err


def trial_gains(q, lc, trials: int = MONOTONE_TRIALS) -> np.ndarray:
    """g_j = e_j / e_0 of the per-axis trial recursion e_{j+1} = m·e_j + (1 − q)·e_0,
    m = q·(1 − (C L)_ii), for j = 0..trials, started from e_0 = d (trial 0 has no shift):
    g_j = a + m^j (1 − a), a = (1 − q)/(1 − m) the fixed point. ``q`` (..., nω) real, ``lc``
    (..., nω, 3) → (trials + 1, ..., nω, 3)."""
    q = np.asarray(q, dtype=float)[..., None]
    m = q * (1.0 - np.asarray(lc))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(np.abs(1.0 - m) > 1e-12, (1.0 - q) / (1.0 - m), 0.0)
    return np.array([a + m ** j * (1.0 - a) for j in range(trials + 1)])


def monotone_ratio(q, lc, W, trials: int = MONOTONE_TRIALS,
                   floor=MONOTONE_FLOOR) -> tuple:
    """The largest predicted ratio ‖e_{j+1}‖ / ‖e_j‖ of successive trials per axis, with
    ‖e_j‖² = Σ_ω |g_j(ω)|²·W(ω) (:func:`trial_gains`; Parseval) and W the power spectrum of
    trial 0's error: below 1 for every j means each axis' error decreases from trial to
    trial in the ℓ2 sense — not only its distance to the fixed point, which is what the
    contraction bound alone promises. With Q < 1 where the error lives and an L that
    overshoots (Re(C L) > 1) the error passes the fixed point and grows again. A ratio
    counts while ‖e_j‖ ≥ ``floor``·‖e_0‖ (scalar or per axis): the check covers the error's
    fall to that level. ``q`` (nk,), ``lc`` (n, nk, 3), ``W`` (nk, 3) → (ratio (n, 3),
    trial j+1 where it peaks (n, 3))."""
    g = trial_gains(q, lc, trials)                                  # (J+1, n, nk, 3)
    norm = np.sqrt((np.abs(g) ** 2 * np.asarray(W)[None, None]).sum(axis=2))   # (J+1, n, 3)
    above = norm[:-1] >= np.asarray(floor, dtype=float) * norm[:1]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(above & (norm[:-1] > 0), norm[1:] / norm[:-1], 0.0)   # (J, n, 3)
    return r.max(axis=0), r.argmax(axis=0) + 1


def _interp_lc(om, lc, omega) -> np.ndarray:
    """(C L)_ii on ``om`` (..., nω, 3) at ``omega`` by interpolation in log ω (C is smooth
    on the certificate's grid of 300 log-spaced points)."""
    x, xi = np.log(om), np.log(np.clip(omega, om[0], om[-1]))
    flat = lc.reshape(-1, lc.shape[-2], lc.shape[-1])
    out = np.empty((flat.shape[0], xi.size, flat.shape[-1]), dtype=complex)
    for i in range(flat.shape[0]):
        for a in range(flat.shape[-1]):
            out[i, :, a] = (np.interp(xi, x, flat[i, :, a].real)
                            + 1j * np.interp(xi, x, flat[i, :, a].imag))
    return out.reshape(*lc.shape[:-2], xi.size, lc.shape[-1])


def _trial0_weights(r: dict, name: str) -> tuple:
    """(ω, W): trial 0's error spectrum as the user can predict it — the base law on the
    belief under the declared disturbance (:func:`model_scenario`, zero phases), simulated
    once per model and law (cached; a set without its model: unit weight at the disturbance
    line ω0)."""
    if "_base" not in r:        # a response set built by hand: the disturbance line alone
        return np.array([OMEGA_DIST]), np.ones((1, 3))
    model, law = r["_base"], ctrl_mod.make(name)
    key = (*simulator.loop_key(model, law), repr(model.to_dict()), float(r["omega"][-1]))

    def run():
        res = simulator.simulate(model, law)
        return measured.error_spectrum(res.t, res.errors, float(r["omega"][-1]))
    return _TRIAL0.get(key, run)


_TRIAL0 = Cache("trial0_spectra", 8)


def _monotone_entries(name, trim, om, Q, lc, labels, weights, source, data=None,
                      horizon: int = MONOTONE_TRIALS) -> list:
    w, W = weights
    q = _frd(Q, w).frdata[0, 0].real
    floor = MONOTONE_FLOOR
    if data is not None and data.info.get("floor"):
        floor = np.maximum(floor, [data.info["floor"][a] for a in AXES])
    r, j = monotone_ratio(q, _interp_lc(om, lc, w), W, horizon, floor)    # (n, 3)
    out = []
    for a, axis in enumerate(AXES):
        d = int(np.argmax(r[:, a]))
        out.append({"controller": name, "trim": trim, "axis": axis, "check": "monotone",
                    "sup": float(r[d, a]), "omega_peak": float("nan"), "trial": int(j[d, a]),
                    "draw": labels[d], "at_omega0": float("nan"), "gain": None,
                    "weights": source})
    return out


def _data_entries(resp, Q, L, data, curves, lc, horizon: int = MONOTONE_TRIALS) -> list:
    name = _law(data)
    r = resp[(name, data.trim)]
    om = r["omega"]
    C = r["frd"][0] if "frd" in r else control_frd(r["C"][0], om)    # draw 0: the belief
    b = data_bounds(C, Q, L, om, data.rho, data.rho_coupled)
    curves[(name, "measured")] = b
    i0 = int(np.argmin(np.abs(om - OMEGA_DIST)))
    rho = (*data.rho, data.rho_coupled)
    out = []
    for a, axis in enumerate((*AXES, "coupled")):
        k = int(np.argmax(b[:, a]))
        out.append({"controller": name, "trim": "measured", "axis": axis,
                    "check": "contraction",
                    "sup": float(b[k, a]), "omega_peak": float(om[k]),
                    "draw": f"belief at {data.trim} + measured error",
                    "at_omega0": float(b[i0, a]), "rho": float(rho[a]),
                    "model_trim": data.trim,
                    "gain": float(np.asarray(L)[a]) if np.ndim(L) == 1 and a < 3 else None})
    # the monotone check on the disc: (C L)_ii + ρ_i·|C_ii|·|L_ii|·e^{jθ}, θ sampled
    lc0 = lc[(name, data.trim)][0]                                # the belief's (C L)_ii
    c_ii = np.abs(np.diagonal(r["C"][0], axis1=-2, axis2=-1))
    l_ii = np.abs(np.asarray(L)[None, :] if np.ndim(L) == 1 else
                  np.diagonal(np.asarray(L), axis1=-2, axis2=-1))
    theta = np.exp(2j * np.pi * np.arange(DISC_POINTS) / DISC_POINTS)
    disc = np.concatenate([lc0[None], lc0[None] + theta[:, None, None] * (
        np.asarray(data.rho) * c_ii * l_ii)[None]])
    mono = _monotone_entries(name, "measured", om, Q, disc,
                             [f"belief at {data.trim} + measured error"] * disc.shape[0],
                             data.trial0, "measured trial 0", data, horizon)
    return out + mono


def _law(data) -> str:
    return ctrl_mod.make(data.base or "diarc").name


def control_frd(c: np.ndarray, omega):
    """A (nω, 3, 3) response as a 3×3 ``control.FrequencyResponseData``."""
    import control
    return control.frd(np.transpose(c, (1, 2, 0)), np.asarray(omega, dtype=float))


def sweep(cutoffs_hz=(0.05, 0.1, 0.25, 0.5, 1.0, 2.0), orders=(1, 2, 4), **kw) -> list[dict]:
    """The certificate's sup per (cutoff, order): [{"cutoff_hz", "order", "sup", "holds",
    "worst": entry}] (one set of linearisations for the whole sweep)."""
    rows = []
    for order in orders:
        for fc in cutoffs_hz:
            c = certify(cutoff_hz=fc, order=order, **kw)
            worst = max(c.entries, key=lambda e: e["sup"])
            rows.append({"cutoff_hz": fc, "order": order, "sup": c.sup, "holds": c.holds,
                         "worst": worst})
    return rows


def predicted_contraction(trim: str = "helix", controller="ismc", scenario=None, gains=None,
                          cutoff_hz=None, order=None, omega0: float = OMEGA_DIST,
                          operating: str = "disturbed") -> dict:
    """Per axis |Q(jω0)|·|1 − L_i C_ii(jω0)| of the belief model (plant = belief, zero
    disturbance phases: :func:`linearize`'s default), with C(jω0)."""
    base = scenario or default_scenario()
    gains, cutoff_hz, order = _design(gains, cutoff_hz, order)
    lin = linearize(trim, controller, base, operating=operating)
    C0 = lin.response([omega0])[0]
    q = float(q_gain([omega0], cutoff_hz, order, base.dt)[0])
    per = q * np.abs(1 - np.asarray(gains) * np.diag(C0))
    return {"omega0": omega0, "q": q, "C": C0, "per_axis": dict(zip(AXES, per.tolist(),
                                                                   strict=True)),
            "trim": trim, "controller": lin.controller}


# --------------------------------------------------------------------------------------------
# data: empirical C, phasors and measured contraction
# --------------------------------------------------------------------------------------------
def shift_signal(t, axis: int, freqs_hz, amps, phases) -> np.ndarray:
    """(n, 9) ILC input: a sum of sines on ``axis`` with its exact first and second
    derivatives (the consistent derivatives a shift carries)."""
    t = np.asarray(t, dtype=float)[:, None]
    w = 2 * np.pi * np.asarray(freqs_hz)[None, :]
    a, p = np.asarray(amps)[None, :], np.asarray(phases)[None, :]
    out = np.zeros((t.shape[0], 9))
    out[:, axis] = (a * np.sin(w * t + p)).sum(axis=1)
    out[:, 3 + axis] = (a * w * np.cos(w * t + p)).sum(axis=1)
    out[:, 6 + axis] = -(a * w ** 2 * np.sin(w * t + p)).sum(axis=1)
    return out


def empirical_response(trim: str = "helix", controller="ismc", scenario=None,
                       period: float = 100.0, periods: int = 4, settle: float = 300.0,
                       f_max: float = 0.5, amplitude: float = 0.02, seed: int = 0,
                       disturbed: bool = False):
    """C from simulated trials: a periodic multisine (lines k/period Hz up to ``f_max``,
    amplitude ``amplitude``/(1 + (f/0.1 Hz)²) m, random phases) on one shift axis at a time
    from ``settle`` s on; the error minus that of an unexcited trial; H_ij = P_{u_j y_i} /
    P_{u_j u_j} by ``scipy.signal.csd`` / ``welch`` over whole periods (boxcar window,
    segments of one period). Returns a 3×3 ``control.FrequencyResponseData`` (ω in rad/s).
    """
    import control
    base = scenario or default_scenario()
    duration = settle + period * (periods + 1)
    scen = trim_scenario(trim, base, disturbance=base.disturbance if disturbed else None,
                         duration=duration)
    n = scen.n_steps
    t = np.arange(n) * scen.dt
    rng = np.random.default_rng(seed)
    freqs = np.arange(1, int(round(f_max * period)) + 1) / period
    amps = amplitude / (1 + (freqs / 0.1) ** 2)
    base_run = simulator.simulate(scen, controller)
    nper = int(round(period / scen.dt))
    keep = t >= settle + period                       # one period to settle the excitation
    H = np.zeros((3, 3, freqs.size), dtype=complex)
    fs = 1.0 / scen.dt
    for j in range(3):
        u = shift_signal(t, j, freqs, amps, rng.uniform(0, 2 * np.pi, freqs.size))
        u[t < settle] = 0.0
        res = simulator.simulate(scen, controller, ilc=u)
        y = res.errors[:, :3] - base_run.errors[:, :3]
        x = u[keep, j]
        f, pxx = signal.welch(x, fs=fs, window="boxcar", nperseg=nper, noverlap=0,
                              detrend=False)
        idx = np.searchsorted(f, freqs - 1e-9)
        for i in range(3):
            _, pxy = signal.csd(x, y[keep, i], fs=fs, window="boxcar", nperseg=nper,
                                noverlap=0, detrend=False)
            # scipy's csd(x, y) is conj(X)·Y, so Pxy / Pxx = Y / X
            H[i, j] = pxy[idx] / pxx[idx]
    return control.frd(H, 2 * np.pi * freqs, inputs=list(SHIFT_NAMES),
                       outputs=list(OUTPUT_NAMES),
                       name=f"C_measured_{getattr(controller, 'name', controller)}_{trim}")


def phasor(t, errors, omega0: float = OMEGA_DIST, t0: float = PHASOR_T0) -> np.ndarray:
    """Complex amplitude per column of ``errors`` at ω0 over t ≥ t0, by projection on
    sin/cos over a whole number of periods of 2π/0.1 s (so the 0.1 rad/s components of the
    paper's disturbances and the other multiples of 0.1 rad/s do not leak in)."""
    t = np.asarray(t)
    period = 2 * np.pi / 0.1
    n_per = int((t[-1] - t0) // period)
    if n_per < 1:
        raise FieldError("t", f"{t[-1]:g} s", "too short for the phasor window (at least one "
                         f"period of 2π/0.1 s after {t0:g} s)", "phasor")
    m = (t >= t0) & (t < t0 + n_per * period)
    e = np.asarray(errors)[m]
    ph = np.exp(-1j * omega0 * t[m])[:, None]
    return 2 * (e * ph).mean(axis=0)


def run_trials(scenario, controller, iterations: int, gains, cutoff_hz, order,
               window=None) -> tuple[list, str]:
    """Trials 1..iterations of serial learning (trial 1 without feedforward), by
    :func:`auvctl.learning.learn`."""
    kw = {} if window is None else {"window": tuple(window)}
    cfg = SerialILC(gains=tuple(gains), cutoff_hz=cutoff_hz, order=order, **kw)
    out = learn(scenario, iterations - 1, base=controller, method=cfg)
    return list(out.trials), "auvctl.learning.learn"


def measured_contraction(scenario=None, controller="ismc", iterations: int = 4, gains=None,
                         cutoff_hz=None, order=None, trim: str = "helix",
                         omega0: float = OMEGA_DIST, operating: str = "disturbed") -> dict:
    """Measured per-trial contraction at ω0 against the model's prediction.

    Measured: per axis |ê_{j+1}(ω0)| / |ê_j(ω0)|, ê the phasor of η_1e over t ≥ 100 s.
    Measured on the scenario itself (its true plant and phases: this is the data).
    Predicted: from trim ``trim``'s C(jω0) of the belief model by the trial recursion
    ê_{j+1} = Q(I − C L) ê_j + (1 − Q) d̂ with d̂ = ê_1 (the unfed first trial), both with the
    3×3 coupling (``predicted``) and per axis with the diagonal only (``predicted_diag``,
    = |Q|·|1 − L_i C_ii| when Q(ω0) = 1). Also returns θ̂ spread between trials for DIARC.
    """
    base = scenario or default_scenario()
    gains, cutoff_hz, order = _design(gains, cutoff_hz, order)
    trials, source = run_trials(base, controller, iterations, gains, cutoff_hz, order)
    ph = np.array([phasor(r.t, r.errors[:, :3], omega0) for r in trials])      # (J, 3)
    measured = np.abs(ph[1:]) / np.abs(ph[:-1])
    lin = linearize(trim, controller, base, operating=operating)
    C0 = lin.response([omega0])[0]
    q = float(q_gain([omega0], cutoff_hz, order, base.dt)[0])
    L = np.diag(gains)
    d = ph[0]
    pred, pred_d = [d], [d]
    M = q * (np.eye(3) - C0 @ L)
    Md = q * (1 - np.asarray(gains) * np.diag(C0))
    for _ in range(iterations - 1):
        pred.append(M @ pred[-1] + (1 - q) * d)
        pred_d.append(Md * pred_d[-1] + (1 - q) * d)
    pred, pred_d = np.array(pred), np.array(pred_d)
    out = {"controller": lin.controller, "trim": trim, "omega0": omega0, "source": source,
           "operating": operating,
           "gains": list(gains), "cutoff_hz": cutoff_hz, "order": order,
           "amplitude": np.abs(ph).tolist(), "measured": measured.tolist(),
           "predicted": (np.abs(pred[1:]) / np.abs(pred[:-1])).tolist(),
           "predicted_diag": (np.abs(pred_d[1:]) / np.abs(pred_d[:-1])).tolist(),
           "asymptotic": (q * np.abs(1 - np.asarray(gains) * np.diag(C0))).tolist(),
           "total_mae": [float(r.metrics.total_mae) if r.metrics else None for r in trials]}
    theta = [np.hstack([v for k, v in sorted(r.internals.items()) if k.startswith("theta_hat")])
             if any(k.startswith("theta_hat") for k in r.internals) else None for r in trials]
    if theta[0] is not None:
        m = trials[0].t >= PHASOR_T0
        out["theta_hat_spread"] = [float(np.max(np.abs(th[m] - theta[0][m]))) for th in theta]
    return out


def agreement(pred: float, meas: float, rel: float = 0.10, abs_small: float = 0.02,
              small: float = 0.2) -> bool:
    """Within ``rel`` of the prediction, or ``abs_small`` absolute where it is below ``small``."""
    tol = abs_small if pred < small else rel * pred
    return abs(meas - pred) <= tol


__all__ = ["OMEGA_DIST", "AXES", "TRIMS", "SHIFT_NAMES", "INPUT_NAMES", "OUTPUT_NAMES",
           "deviation_groups", "certificate", "design_defaults",
           "q_sos", "q_gain", "q_system", "q_frd", "l_system", "derivative_stack",
           "bound_response", "loop_map", "data_bounds", "control_frd", "trial_gains",
           "monotone_ratio", "measure", "model_scenario",
           "default_grid", "trim_trajectory", "trim_scenario", "Draw", "uncertainty_set",
           "Linearization", "linearize", "responses", "bounds", "Certificate", "certify",
           "sweep", "predicted_contraction", "shift_signal", "empirical_response", "phasor",
           "run_trials", "measured_contraction", "agreement"]
