"""The shared closed loop as one CasADi step Function, run over the horizon in chunks.

One step (a sample of dt):

1. reference, Serret–Frenet errors and the kinematics law (Eqs. 5, 11, 13) at (t_k, x_k);
2. the dynamics law's τ from its explicit state, then input saturation (Assumption 2):
   0 ≤ τ1 ≤ τ1max, |τ2| ≤ τ2max, |τ3| ≤ τ3max;
3. the controller state advanced one explicit step and clamped into its sets;
4. the plant (true parameters and disturbance) integrated by RK4 with τ held.

The carried vector is z = [x (10), τ_prev (3), controller state]. What varies between runs
of one scenario family — true parameters, belief, bounds, disturbance phases — is a numeric
input (``world``), not a rebuild. Chunks of ``CHUNK`` steps run as compiled C (the generated
step inside a C loop, :mod:`auvctl.compiled`) or, without a compiler, through ``mapaccum`` on
CasADi's VM; Python only moves preallocated blocks between chunks.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import controllers as ctrl_mod
from . import model
from .caches import Cache
from .compiled import BufferedFunction, compile_loop, cse_function
from .controllers.base import LawContext
from .errors import FieldError
from .guidance import kinematics_law
from .metrics import T_START, Metrics, RunningMetrics, divergence, divergence_of, merge_divergence
from .params import ParamSymbols, lumped
from .scenarios import Scenario
from .vehicles import PAPER

CHUNK = 1000
# At full rate the stored rows of consecutive chunks are contiguous, so ``on_chunk`` is called
# once per ``ON_CHUNK_BATCH`` chunks (fewer Python calls per run; memory is the stored series).
ON_CHUNK_BATCH = 20
# Layout of the held per-sample ILC input, all in the path frame {F} (along, cross, vertical):
# the learned shift η_ILC = (s, h, e), its first and its second time derivative.
ILC_ETA, ILC_ETA_DOT, ILC_ETA_DDOT = slice(0, 3), slice(3, 6), slice(6, 9)
N_ILC = 9
PATHS = ("auto", "compiled", "vm")     # evaluation paths (the one list; see simulate)
# Layout of one logged sample: state, applied τ, errors (Eq. 5, 9), ν_d, controller internals
LOG_STATE, LOG_TAU, LOG_ERR, LOG_NU_D = slice(0, 10), slice(10, 13), slice(13, 18), slice(18, 21)
LOG_INTERNALS = slice(21, None)
# Layout of the carried vector z = [plant state, τ applied over the last sample, controller state]
Z_STATE, Z_TAU_PREV, Z_CONTROLLER = slice(0, 10), slice(10, 13), slice(13, None)


class SimulationError(RuntimeError):
    """A run stopped: non-finite numbers, or a bound violated in strict mode."""


@dataclass(frozen=True)
class SimResult:
    """One trial of one controller on one scenario.

    The time series hold the stored samples: every sample (n = ``scenario.n_steps``) at
    ``info["log_every"]`` = 1, else samples 0, k, 2k, … (k = ``info["log_every"]``, n =
    ceil(n_steps / k)). ``metrics``, ``violations`` and :meth:`saturation_fraction` (with the
    scenario's limits) are computed over every sample whatever the stored rate.

    Attributes
    ----------
    t : (n,) sample times, s
    state : (n, 10) plant state at each sample [x, y, z, θ, ψ, u, v, w, q, r]
    tau : (n, 3) applied (saturated) inputs
    errors : (n, 5) [x_e, y_e, z_e (m), θ_e, ψ_e (rad)] against the original reference
    nu_d : (n, 3) kinematics-law output [u_d, q_d, r_d]
    internals : dict of (n, k) controller internals (e.g. θ̂_i, d̂_c for DIARC)
    metrics : Metrics (t ≥ 100 s, or the scenario's t_start), or None for a shorter run
    violations : dict per bound: count of samples and first time (s), or None
    scenario : Scenario
        The scenario the trial ran on (``scenario.to_dict()`` when written to a file).
    info : dict
        ``path``, ``build_s``, ``run_s``, ``controller``, ``compile``, ``log_every``,
        ``n_steps``, ``saturation_fraction``, ``divergence`` (:func:`auvctl.metrics.divergence`
        over every sample of the metrics' window: ``diverged``, ``diverged_t``, ``max_error``)
        and, when the stored rate was chosen automatically, ``notes``.
    """

    controller: str
    scenario: Scenario
    t: np.ndarray
    state: np.ndarray
    tau: np.ndarray
    errors: np.ndarray
    nu_d: np.ndarray
    internals: dict
    metrics: Metrics | None
    violations: dict
    iteration: int = 0
    info: dict = field(default_factory=dict)

    @property
    def diverged(self) -> bool:
        """Whether the run diverged (:func:`auvctl.metrics.divergence`; ``info["divergence"]``
        has the time)."""
        return divergence_of(self)["diverged"]

    def __repr__(self) -> str:
        """Short: who ran where, the stored samples and the key metrics (the series:
        :meth:`to_xarray`)."""
        from .columns import Column
        n, every = len(self.t), int(self.info.get("log_every", 1))
        end = float(self.t[-1]) if n else 0.0
        m = self.metrics
        metric = (f"total MAE {m.total_mae:.4g}, total MSE {m.total_mse:.4g}" if m is not None
                  else "no metrics (shorter than the metrics window)")
        bad = sorted(k for k, v in (self.violations or {}).items()
                     if isinstance(v, dict) and v.get("count"))
        return (f"SimResult({Column.of(self).label} on {self.scenario.label}: {n} samples to "
                f"t = {end:g} s" + (f" (every {every}th)" if every > 1 else "")
                + f", {metric}, bounds violated: {', '.join(bad) or 'none'}; "
                ".to_xarray() for the series)")

    def plot(self, kind: str = "position_errors", **kw):
        """Draw this result with :mod:`auvctl.plots` (as python-control's response objects do).

        ``kind`` is one of :data:`auvctl.plots.RESULT_KINDS`, named as the files
        ``auvctl simulate --out`` writes ("trajectory_3d", "position_errors",
        "angle_errors", "control_inputs", "parameter_estimates"); keywords go to that
        function. Returns the figure.
        """
        # The one declared exception to the layers (pyproject.toml, importlinter): core
        # results delegate to the presentation layer lazily, only when asked to draw.
        from . import plots
        return plots.draw("SimResult", self, kind, **kw)

    def to_xarray(self):
        """The stored time series as an ``xarray.Dataset`` (dimension ``time``): state, τ,
        errors, ν_d and every controller internal, the metrics in the attributes."""
        import xarray as xr

        from .columns import Column
        col = Column.of(self)
        data = {"state": (("time", "state_name"), np.asarray(self.state)),
                "tau": (("time", "input"), np.asarray(self.tau)),
                "errors": (("time", "error"), np.asarray(self.errors)),
                "nu_d": (("time", "nu_d_name"), np.asarray(self.nu_d))}
        for name, v in (self.internals or {}).items():
            v = np.asarray(v).reshape(len(self.t), -1)
            data[f"internal_{name}"] = (("time", f"{name}_index"), v)
        attrs = {"controller": self.controller, "iteration": int(self.iteration),
                 "label": col.label, "scenario": self.scenario.name,
                 "log_every": int(self.info.get("log_every", 1))}
        if self.metrics is not None:
            attrs.update(total_mae=self.metrics.total_mae, total_mse=self.metrics.total_mse)
        return xr.Dataset(data, coords={
            "time": np.asarray(self.t), "state_name": list(model.STATE_NAMES),
            "input": ["tau1", "tau2", "tau3"],
            "error": ["x_e", "y_e", "z_e", "theta_e", "psi_e"],
            "nu_d_name": ["u_d", "q_d", "r_d"]}, attrs=attrs)

    def saturation_fraction(self, limits=None) -> list:
        """Fraction of samples at which each input sits on a limit (default: the scenario's).

        With the scenario's limits the fraction is over every sample (counted during the
        run); with other ``limits`` it is over the stored samples.
        """
        if limits is None and "saturation_fraction" in self.info:
            return list(self.info["saturation_fraction"])
        tm = (limits or self.scenario.limits).tau_max
        return [float(np.mean(mask)) for mask in _saturation_masks(self.tau, tm)]


def decimate(result: SimResult, every: int) -> SimResult:
    """A copy of ``result`` whose time series keep samples 0, k, 2k, … (k = ``every``).

    The metrics, violations and saturation fractions are the full-rate ones (taken before);
    ``info["log_every"]`` multiplies. The arrays are copies, so the full-rate ones can be freed.
    """
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise FieldError("every", every, "must be a positive integer", "decimate")
    info = dict(result.info)
    if every == 1:
        return result
    info.setdefault("saturation_fraction", result.saturation_fraction())
    info.setdefault("n_steps", len(result.t))
    info["log_every"] = int(info.get("log_every", 1)) * int(every)

    def cut(a):
        return np.ascontiguousarray(np.asarray(a)[::every])

    return dataclasses.replace(
        result, t=cut(result.t), state=cut(result.state), tau=cut(result.tau),
        errors=cut(result.errors), nu_d=cut(result.nu_d),
        internals={k: cut(v) for k, v in (result.internals or {}).items()}, info=info)


def n_gain_inputs(law) -> int:
    """Gains a law reads from ``world`` (a :class:`~auvctl.controllers.Tunable`'s; else 0)."""
    return int(getattr(law, "n_inputs", 0))


def world_layout(n_phase: int, vehicle=None, n_gains: int = 0) -> dict:
    """Named slices of the ``world`` vector: true params, belief, θ bounds, phases (sizes
    from the vehicle model, the paper's by default), then ``n_gains`` gains of a tunable law
    (an empty slice for every other law); ``["gains"].stop`` is the vector's length."""
    vehicle = PAPER if vehicle is None else vehicle
    n_p, n_theta = len(vehicle.names), vehicle.n_theta
    sizes = {"true": n_p, "belief": n_p, "theta_lo": n_theta, "theta_hi": n_theta,
             "phase": n_phase, "gains": n_gains}
    out, a = {}, 0
    for name, n in sizes.items():
        out[name] = slice(a, a + n)
        a += n
    return out


def world_vector(scenario: Scenario, law=None) -> np.ndarray:
    """The numeric ``world`` input, laid out by :func:`world_layout` (with ``law``'s gain
    values at the end when it is tunable)."""
    mins, maxs = scenario.belief.theta_bounds()
    parts = {"true": scenario.true_params.to_vector(),
             "belief": scenario.belief.params.to_vector(),
             "theta_lo": np.concatenate(mins), "theta_hi": np.concatenate(maxs),
             "phase": np.asarray(scenario.disturbance.phase, dtype=float),
             "gains": law.values() if n_gain_inputs(law) else np.zeros(0)}
    layout = world_layout(len(parts["phase"]), scenario.vehicle, len(parts["gains"]))
    world = np.empty(sum(sl.stop - sl.start for sl in layout.values()))
    for name, sl in layout.items():
        world[sl] = parts[name]
    return world


def saturate(tau_cmd, tau_max):
    """Assumption 2: 0 ≤ τ1 ≤ τ1max, |τ2| ≤ τ2max, |τ3| ≤ τ3max (thrust cannot reverse)."""
    return ca.vertcat(ca.fmin(ca.fmax(tau_cmd[0], 0), tau_max[0]),
                      ca.fmin(ca.fmax(tau_cmd[1], -tau_max[1]), tau_max[1]),
                      ca.fmin(ca.fmax(tau_cmd[2], -tau_max[2]), tau_max[2]))


N_D = 5      # generalised forces of an external-force input (Du, Dv, Dw, Dq, Dr)


def velocity_errors(x, nu_d):
    """e = [u − u_d, q − q_d, r − r_d] (Eq. 18)."""
    u, q, r = model.NU_INDEX
    return ca.vertcat(x[u] - nu_d[0], x[q] - nu_d[1], x[r] - nu_d[2])


def law_context(scenario: Scenario, t, x, nu_d, nu_d_dot, world,
                n_gains: int = 0) -> LawContext:
    """What one sample offers the dynamics law (:class:`LawContext`), from the plant state,
    the kinematics law's ν_d, ν̇_d and the ``world`` input (belief, Ω_θ bounds, and the
    ``n_gains`` gains of a tunable law); the one place it is assembled (the closed-loop step
    and :mod:`auvctl.loops`)."""
    vehicle = scenario.vehicle
    layout = world_layout(len(scenario.disturbance.phase), vehicle, n_gains)
    lo, hi = world[layout["theta_lo"]], world[layout["theta_hi"]]
    p_bel = ParamSymbols(world[layout["belief"]], vehicle)
    return LawContext(t=t, state=x, e=velocity_errors(x, nu_d), nu_d=nu_d, nu_d_dot=nu_d_dot,
                      phi=model.regressors(x, nu_d_dot, vehicle),
                      theta_belief=tuple(ca.vertcat(*th) for th in lumped(p_bel)),
                      theta_lo=tuple(lo[sl] for sl in vehicle.theta_slices),
                      theta_hi=tuple(hi[sl] for sl in vehicle.theta_slices), dt=scenario.dt,
                      gain_inputs=world[layout["gains"]] if n_gains else None)


def build_step(scenario: Scenario, law, plant: str = "true",
               open_at: int | None = None) -> ca.Function:
    """The closed-loop step ``(z, t, ilc, world) -> (z_next, log)`` as an SX Function.

    ``plant="true"`` (the simulator): the plant has the true parameters and the scenario's
    disturbance. ``plant="belief"``: the plant has the controller's belief parameters and the
    disturbance is a held input, the step's ``ilc`` input then being [ilc (9); D (5)] — the
    trial replayed on the controller's own model (used by model-based learning). The
    controller side is the same expression either way.

    ``open_at`` = i (0, 1, 2) opens the loop at actuator i, for loop-at-a-time analysis
    (:mod:`auvctl.loops`): the plant and the law's update receive τ_i from one more entry at
    the end of ``ilc`` instead of the law's, and the log ends with the law's commanded τ_i.
    """
    if plant not in ("true", "belief"):
        raise FieldError("plant", plant, "allowed: true, belief", "build_step")
    if open_at not in (None, 0, 1, 2):
        raise FieldError("open_at", open_at, "allowed: None, 0, 1, 2", "build_step")
    vehicle = scenario.vehicle
    law = law.for_vehicle(vehicle)
    nc = law.state_size()
    n_phase = len(scenario.disturbance.phase)
    nz = model.NX + model.NU + nc
    z = ca.SX.sym("z", nz)
    t = ca.SX.sym("t")
    u_in = ca.SX.sym("ilc", N_ILC + (N_D if plant == "belief" else 0)
                     + (0 if open_at is None else 1))
    ilc = u_in[:N_ILC]
    n_gains = n_gain_inputs(law)
    layout = world_layout(n_phase, vehicle, n_gains)
    world = ca.SX.sym("world", layout["gains"].stop)
    x, tau_prev, c = z[Z_STATE], z[Z_TAU_PREV], z[Z_CONTROLLER.start:]
    phase = world[layout["phase"]]
    p_true = ParamSymbols(world[layout["true"]], vehicle)
    p_bel = ParamSymbols(world[layout["belief"]], vehicle)

    theta_belief = tuple(ca.vertcat(*th) for th in lumped(p_bel))
    kin = kinematics_law(t, x, ilc, p_bel, tau_prev, scenario.trajectory, scenario.kinematics,
                         model_theta=law.model_theta(c, theta_belief))
    nu_d = kin["nu_d"]
    ctx = law_context(scenario, t, x, nu_d, kin["nu_d_dot"], world, n_gains)
    tau_cmd = law.control(ctx, c)
    tau = saturate(tau_cmd, scenario.limits.tau_max)
    if open_at is not None:
        tau = ca.vertcat(*[u_in[-1] if j == open_at else tau[j] for j in range(3)])
    c_next = law.update(ctx, c, tau)

    if plant == "true":
        def rhs(tt, xx):
            d = scenario.disturbance.expr(tt, xx[5:10], p_true, phase)
            return model.rhs(xx, tau, d, p_true)
    else:
        def rhs(tt, xx):
            return model.rhs(xx, tau, u_in[N_ILC:N_ILC + N_D], p_bel)

    x_next = model.rk4(rhs, x, scenario.dt, t)
    err = ca.vertcat(kin["eta1e"], kin["theta_e"], kin["psi_e"])
    log = ca.vertcat(x, tau, err, nu_d, law.log(c),
                     *([] if open_at is None else [tau_cmd[open_at]]))
    return ca.Function("closed_loop_step" if plant == "true" else "belief_replay_step",
                       [z, t, u_in, world], [ca.vertcat(x_next, tau, c_next), log],
                       ["z", "t", "ilc", "world"], ["z_next", "log"])


def carried_state(scenario: Scenario, law) -> np.ndarray:
    """The carried vector z at t = 0: [x0, τ_prev = 0, the law's fresh state for the belief]
    (the one place it is assembled; every runner starts from it)."""
    return np.concatenate([np.asarray(scenario.x0, dtype=float), np.zeros(3),
                           law.initial_state(scenario.belief)])


def loop_key(scenario: Scenario, law, plant: str = "true") -> tuple:
    """What a closed loop's construction depends on: the structure of the scenario
    (trajectory and disturbance functions, number of phases, kinematics gains, dt, limits,
    vehicle), the law's type and configuration, and the plant ("true" or "belief"). The one
    structural key of every cache of loops, linearisers and filters built from a step."""
    return (scenario.trajectory.func, scenario.trajectory.name, scenario.disturbance.func,
            len(scenario.disturbance.phase), type(law).__name__,
            repr(getattr(law, "structure", law.to_dict)()),
            repr(scenario.kinematics), scenario.dt, scenario.limits.tau_max, scenario.vehicle,
            plant)


def build_chunk(step: ca.Function, n: int) -> ca.Function:
    """``n`` steps through mapaccum, with ``world`` shared by every step."""
    acc = step.mapaccum("acc", n, [0], [0])
    z = ca.MX.sym("z", step.size1_in(0))
    t = ca.MX.sym("t", 1, n)
    ilc = ca.MX.sym("ilc", step.size1_in(2), n)
    world = ca.MX.sym("world", step.size1_in(3))
    Z, Y = acc(z, t, ilc, ca.repmat(world, 1, n))
    return ca.Function(f"chunk{n}", [z, t, ilc, world], [Z[:, -1], Y],
                       ["z", "t", "ilc", "world"], ["z_end", "log"])


class Loop:
    """A compiled-once closed loop for one (scenario structure, controller, plant) triple:
    the one runner of every closed-loop trial (simulation, belief replay, linearisation
    runs; the gradient law differentiates its ``step``).

    Parameters
    ----------
    scenario : Scenario
        Fixes the structure baked into the step: trajectory function, disturbance model,
        kinematics gains, dt and input limits. Parameters, belief, bounds, disturbance
        phases and the initial state stay numeric inputs, so one Loop serves all of them.
    law : DynamicsLaw
    plant : {"true", "belief"}
        The plant of :func:`build_step`: the true one (simulation) or the controller's belief
        driven by a held force (the replay of a recorded trial); the held input then has
        ``N_ILC + N_D`` columns.
    path : {"auto", "compiled", "vm"}
        ``"auto"`` (default): the ``CHUNK``-step chunk is generated as C (the step from
        CasADi's CodeGenerator inside a C loop kernel, :func:`auvctl.compiled.compile_loop`),
        compiled and cached on disk if a C compiler works, else CasADi's VM is used with a
        one-line warning. ``"compiled"``: as auto but a failed compile raises
        :class:`auvctl.compiled.CompileError`. ``"vm"``: CasADi's virtual machine only.

    Notes
    -----
    A horizon that is not a multiple of ``CHUNK`` ends in a partial chunk. On the compiled
    path it runs through the same compiled ``CHUNK``-step function on padded inputs (time
    continuing at dt, zero ILC input) and the padded samples are discarded: sample k of a
    chunk depends only on samples before it, so the kept samples are exactly those of a
    shorter chunk, and one compiled function serves every horizon. On the VM path a chunk of
    the remaining length is built (cheap on the VM).

    Attributes
    ----------
    path : str
        ``"compiled"`` or ``"casadi-vm"``.
    compile_info : dict
        :func:`auvctl.compiled.compile_function`'s ``path_info`` (``{"path": "casadi-vm"}``
        when compiling was not asked for).
    """

    PATHS = PATHS

    def __init__(self, scenario: Scenario, law, path: str = "auto",
                 plant: str = "true") -> None:
        if path not in PATHS:
            raise FieldError("path", path, f"allowed: {', '.join(PATHS)}", "Loop")
        self.law = law.for_vehicle(scenario.vehicle)    # sized for the vehicle's θ_i
        self._dt = scenario.dt
        t0 = time.perf_counter()
        # common subexpressions merged: bit-identical results, ≈ 1.4× faster on the VM
        self.step = cse_function(build_step(scenario, law, plant=plant))
        self.plant = plant
        self.n_in = self.step.size1_in(2)          # held input columns (9, or 14 for belief)
        self._chunks: dict[int, ca.Function] = {}
        self.build_time = time.perf_counter() - t0
        self.path = "casadi-vm"
        self.compile_info: dict = {"path": "casadi-vm", "requested": path}
        self._compiled: ca.Function | None = None
        if path != "vm":
            # generated step + a C loop kernel with build_chunk(step, CHUNK)'s signature and
            # results (auvctl.compiled), cached on disk
            fn, info = compile_loop(self.step, CHUNK, strict=path == "compiled")
            self.compile_info = {**info, "requested": path}
            if info["path"] == "compiled":
                self._compiled = fn
                self.path = "compiled"

    def chunk(self, n: int) -> ca.Function:
        """The VM chunk of ``n`` steps (built once per n)."""
        if n not in self._chunks:
            self._chunks[n] = build_chunk(self.step, n)
        return self._chunks[n]

    def advance(self, z: np.ndarray, k: int, m: int, world: np.ndarray) -> np.ndarray:
        """The carried state after ``m`` unexcited samples from ``z`` at sample ``k``: whole
        chunks of ``CHUNK`` samples on the compiled path when there is one, the remainder on
        the VM."""
        dt = self._dt
        while m > 0:
            n = min(m, CHUNK)
            fn = self._compiled if n == CHUNK and self._compiled is not None else self.chunk(n)
            t = (k + np.arange(n)) * dt
            z = np.asarray(fn(z, t.reshape(1, -1), np.zeros((self.n_in, n)), world)[0]).ravel()
            k, m = k + n, m - n
        return z

    def run(self, scenario: Scenario, ilc: np.ndarray | None = None, progress=None,
            log_every: int = 1, on_chunk=None, law=None):
        """Integrate the whole horizon; returns the stored ``(t, log)``.

        Parameters
        ----------
        scenario : Scenario
        ilc : (n, n_in) array, optional
            Held per-sample inputs (9 ILC columns, then the 5 held forces of a belief plant);
            zeros when omitted (no (n, n_in) array is allocated).
        progress : callable(done, total), optional
            Called after each chunk.
        log_every : int
            Store sample j when j % log_every == 0 (sample 0 always, the last only if it
            falls on the grid): ``log`` has ``ceil(n / log_every)`` rows, equal bit for bit
            to rows ``0, log_every, 2 log_every, …`` of the full-rate run.
        on_chunk : callable(t_block, log_block), optional
            Called with every sample of the run, block by block, in order: (m,) times and the
            (m, n_log) log block — after each chunk, or at full rate after each
            ``ON_CHUNK_BATCH`` chunks (and the last). The arrays may be reused for the next
            block: reduce them, do not keep them.
        law : DynamicsLaw, optional
            The law whose gain values a tunable loop reads (:class:`~auvctl.controllers.Tunable`;
            one compiled loop serves every gain set); default the loop's own.

        Returns
        -------
        t : (n_stored,) array
        log : (n_stored, n_log) array

        Notes
        -----
        Every sample is checked for non-finite values (the run stops at the first one with
        :class:`SimulationError`). Memory: the stored series plus O(``ON_CHUNK_BATCH`` ×
        ``CHUNK``) buffers, so
        with ``log_every`` > 1 it does not grow with the horizon beyond the stored rows.
        """
        if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) \
                or log_every < 1:
            raise FieldError("log_every", log_every, "must be a positive integer", "Loop.run")
        every = int(log_every)
        n = scenario.n_steps
        dt = scenario.dt
        if ilc is not None:
            ilc = np.ascontiguousarray(ilc, dtype=float)
            if ilc.shape != (n, self.n_in):
                raise FieldError("ilc", f"array of shape {ilc.shape}",
                                 f"must have shape ({n}, {self.n_in})", "Loop.run")
        world = np.ascontiguousarray(world_vector(scenario, law or self.law), dtype=float)
        z = carried_state(scenario, self.law)
        n_log = self.step.size1_out(1)
        t_out = np.arange(0, n, every) * dt        # = (arange(n) * dt)[::every], bit for bit
        log = np.empty((len(t_out), n_log))
        full = every == 1
        # Buffers bind numpy memory to the chunk's inputs and outputs: the (n_log × m) log
        # block in column-major order is exactly m rows of a row-major (·, n_log) array, so at
        # full rate results land in place in ``log``; decimated, they land in one chunk
        # buffer whose every-th rows are copied out. One set per run (thread-safe).
        calls: dict[int, BufferedFunction] = {}
        z_end = np.empty_like(z)
        batch = ON_CHUNK_BATCH * CHUNK
        # decimated: the last samples of up to ``batch`` rows wait here for on_chunk, so that
        # on_chunk sees the same blocks at every stored rate (bit-identical metrics)
        buf = None if full else np.empty((batch, n_log))
        t_buf = np.empty(batch)
        zero_ilc = np.zeros((CHUNK, self.n_in)) if ilc is None else None
        last_row = None                            # last sample of the previous chunk
        pad = None
        k = flushed = 0                            # flushed: samples given to on_chunk
        while k < n:
            m = min(CHUNK, n - k)
            pos = k - flushed                      # where this chunk sits in the batch
            t_blk = t_buf[pos:pos + m]
            t_blk[:] = (k + np.arange(m)) * dt     # = (arange(n) * dt)[k:k + m], bit for bit
            ilc_blk = zero_ilc[:m] if ilc is None else ilc[k:k + m]
            out = log[k:k + m] if full else buf[pos:pos + m]
            if self._compiled is not None:
                if 0 not in calls:
                    calls[0] = BufferedFunction(self._compiled)
                if m == CHUNK:
                    calls[0]((z, t_blk, ilc_blk, world), (z_end, out))
                else:                      # padded last chunk (see class notes)
                    if pad is None:
                        pad = (np.empty(CHUNK), np.zeros((CHUNK, self.n_in)),
                               np.empty((CHUNK, n_log)))
                    t_pad, ilc_pad, log_pad = pad
                    t_pad[:] = (k + np.arange(CHUNK)) * dt
                    ilc_pad[:m] = ilc_blk
                    calls[0]((z, t_pad, ilc_pad, world), (z_end, log_pad))
                    out[:] = log_pad[:m]
            else:
                if m not in calls:
                    calls[m] = BufferedFunction(self.chunk(m))
                calls[m]((z, t_blk, ilc_blk, world), (z_end, out))
            block = out
            z, z_end = z_end, z
            pending = log[flushed:k + m] if full else buf[:pos + m]    # samples not checked
            # after a padded chunk z is past the horizon: only the kept samples are checked
            z_bad = (m == CHUNK or self._compiled is None) and not np.isfinite(z).all()
            end = k + m == n or (k + m - flushed) >= batch             # a full batch, or the end
            # every sample is checked once, a batch at a time (or at once when z went
            # non-finite): a sum is finite only if every entry is (an overflow is checked)
            if (end or z_bad) and (z_bad or not np.isfinite(pending.sum())):
                bad = ~np.isfinite(pending).all(axis=1)
                if bad.any() or z_bad:
                    j = int(np.argmax(bad)) if bad.any() else len(pending) - 1
                    prev = pending[j - 1] if j > 0 else (last_row if last_row is not None
                                                         else pending[0])
                    _raise_nonfinite((flushed + j) * dt, prev)
            if not full:                   # global sample k + i stored when it is on the grid
                first = (-k) % every
                log[(k + first) // every:(k + m + every - 1) // every] = block[first::every]
            if end:
                if on_chunk is not None:
                    if full:
                        on_chunk(t_out[flushed:k + m], pending)
                    else:
                        on_chunk(t_buf[:pos + m], pending)
                last_row = pending[-1].copy()
                flushed = k + m
            k += m
            if progress is not None:
                progress(k, n)
        return t_out, log


LOOP_CACHE_SIZE = 32       # loops kept per process (a loop holds its step and library)
_LOOPS = Cache("loops", LOOP_CACHE_SIZE)


def loop_for(scenario: Scenario, law, path: str = "auto", plant: str = "true") -> Loop:
    """The cached :class:`Loop` of ``scenario``'s structure, ``law`` and ``plant``
    (:func:`loop_key`; the compiled-or-VM choice is made once, here)."""
    return _LOOPS.get((*loop_key(scenario, law, plant), path),
                      lambda: Loop(scenario, law, path=path, plant=plant))


def _raise_nonfinite(t: float, last_log: np.ndarray) -> None:
    state = ", ".join(f"{n}={v:.4g}" for n, v in zip(model.STATE_NAMES, last_log[:10], strict=True))
    raise SimulationError(
        f"non-finite value at t = {t:.2f} s; last finite state: {state}. Likely cause: the "
        "vehicle left the region where the laws are defined (|θ| → 90°, or speed → 0 so "
        "ψ_d/α/β are undefined), typically from gains too large for dt or a disturbance "
        "beyond the input limits")


def _violation_masks(state: np.ndarray, limits) -> dict:
    """Per bound, the samples beyond it: pitch (Assumption 1), velocities (Assumption 3)."""
    return {
        "pitch": np.abs(np.degrees(state[:, 3])) > limits.pitch_max_deg,
        "u": (state[:, 5] < 0) | (state[:, 5] > limits.u_max),
        "v": np.abs(state[:, 6]) > limits.vw_max,
        "w": np.abs(state[:, 7]) > limits.vw_max,
        "q": np.abs(state[:, 8]) > limits.qr_max,
        "r": np.abs(state[:, 9]) > limits.qr_max,
    }


def _saturation_masks(tau: np.ndarray, tau_max) -> list:
    """Per input, the samples on a limit (Assumption 2; τ1 also at 0, thrust cannot reverse)."""
    return [(tau[:, 0] <= 0) | (tau[:, 0] >= tau_max[0]), np.abs(tau[:, 1]) >= tau_max[1],
            np.abs(tau[:, 2]) >= tau_max[2]]


def violations(t: np.ndarray, state: np.ndarray, limits) -> dict:
    """Samples beyond the pitch bound (Assumption 1) and velocity bounds (Assumption 3)."""
    return RunningTally(limits).add(t, state).violations()


class RunningTally:
    """Bound violations and input saturation counted block by block over every sample.

    The same counts and first times as :func:`violations` on the whole run, in O(1) memory.

    Parameters
    ----------
    limits : Limits
        Pitch and velocity bounds (Assumptions 1, 3) and input limits (Assumption 2).
    """

    def __init__(self, limits) -> None:
        self.limits = limits
        self.n = 0
        self.count = dict.fromkeys(_violation_masks(np.zeros((0, 10)), limits), 0)
        self.first_t: dict = dict.fromkeys(self.count)
        self.saturated = [0, 0, 0]

    def add(self, t: np.ndarray, state: np.ndarray, tau: np.ndarray | None = None) -> RunningTally:
        """Add a block: times (m,), states (m, 10) and, optionally, applied inputs (m, 3)."""
        for name, mask in _violation_masks(state, self.limits).items():
            c = int(mask.sum())
            if c and self.first_t[name] is None:
                self.first_t[name] = float(t[np.argmax(mask)])
            self.count[name] += c
        if tau is not None:
            for i, mask in enumerate(_saturation_masks(tau, self.limits.tau_max)):
                self.saturated[i] += int(mask.sum())
        self.n += len(t)
        return self

    def violations(self) -> dict:
        """Per bound: ``{"count": samples beyond it, "first_t": first such time (s) or None}``."""
        return {name: {"count": c, "first_t": self.first_t[name]} for name, c in self.count.items()}

    def saturation_fraction(self) -> list:
        """Fraction of the samples with each input on a limit (needs ``tau`` in :meth:`add`)."""
        return [c / self.n for c in self.saturated]


MAX_STORED_SAMPLES = 1_000_000     # log_every=None: store at most this many samples


def auto_log_every(n_steps: int, max_stored: int = MAX_STORED_SAMPLES) -> int:
    """The smallest ``log_every`` that stores at most ``max_stored`` of ``n_steps`` samples.

    1 (every sample) up to ``max_stored`` steps, so every paper-length run is kept at full
    rate; beyond it ``ceil(n_steps / max_stored)``.
    """
    return max(1, -(-n_steps // max_stored))


def simulate(scenario: Scenario, controller="ismc", ilc: np.ndarray | None = None,
             strict: bool = False, progress=None, iteration: int = 0,
             t_start: float = T_START, path: str = "auto",
             log_every: int | None = 1) -> SimResult:
    """Run one trial of ``controller`` on ``scenario``.

    Parameters
    ----------
    scenario : Scenario
    controller : str or DynamicsLaw
        ``"ismc"``, ``"diarc"`` or a configured controller object.
    ilc : (n, 9) array, optional
        Held per-sample ILC inputs [η_ILC, η̇_ILC, η̈_ILC] in {F}; zeros when omitted.
    strict : bool
        Raise :class:`SimulationError` on a pitch or velocity bound violated at
        t ≥ ``t_start`` (the metrics' window, as the CLI's ``--strict`` verdict) instead of
        recording it (after the run; ``info["violations"]`` counts every sample).
    progress : callable(done, total), optional
        Called after each chunk.
    path : {"auto", "compiled", "vm"}
        Evaluation path: ``"auto"`` compiles the loop to C (cached on disk) when a C compiler
        works and falls back to CasADi's VM with a warning otherwise; ``"compiled"`` raises
        if compiling fails; ``"vm"`` never compiles. ``info["path"]`` records the path taken
        and ``info["compile"]`` the compiler, flags, library and compile time.
    log_every : int or None
        Rate of the stored time series: sample j (t = j dt) is kept when
        j % log_every == 0, so sample 0 always, the last one only if it falls on that grid;
        the stored rows equal the full-rate run's rows bit for bit. 1 (default) keeps every
        sample. ``None``: every sample up to :data:`MAX_STORED_SAMPLES` steps, else the
        smallest rate that stores at most that many (:func:`auto_log_every`; then
        ``info["notes"]`` says so). Whatever the rate, the metrics, the violations, the
        saturation fractions and the non-finite stop use every sample (computed chunk by
        chunk while the run goes), so memory is the stored series plus O(``CHUNK``).
        ``info["log_every"]`` records the rate used.

    Returns
    -------
    SimResult
    """
    if path not in PATHS:
        raise FieldError("sim_path", path, f"allowed: {', '.join(PATHS)}", "simulate")
    if not isinstance(scenario, Scenario):
        raise FieldError("scenario", type(scenario).__name__, "must be a Scenario", "simulate")
    n = scenario.n_steps
    notes = []
    if log_every is None:
        log_every = auto_log_every(n, MAX_STORED_SAMPLES)
        if log_every > 1:
            notes.append(f"{n} steps: the time series is stored every {log_every} samples "
                         f"({log_every * scenario.dt:g} s) to keep at most "
                         f"{MAX_STORED_SAMPLES} samples; metrics and bound checks use every "
                         "sample")
    elif isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) \
            or log_every < 1:
        raise FieldError("log_every", log_every, "must be a positive integer or None",
                         "simulate")
    law = ctrl_mod.make(controller)
    t0 = time.perf_counter()
    loop = loop_for(scenario, law, path)
    t_built = time.perf_counter()
    running = RunningMetrics(t_start)
    tally = RunningTally(scenario.limits)

    tail = RunningTally(scenario.limits)       # strict judges the metrics' window only
    # (counted only when strict: the recorded violations are the whole run's, in tally)
    div = {"d": None}                          # the divergence rule, on every sample

    def on_chunk(t_blk, block):                # every sample, while the run goes
        running.add(t_blk, block[:, LOG_ERR])
        div["d"] = merge_divergence(div["d"], divergence(t_blk, block[:, LOG_ERR],
                                                         after=t_start))
        tally.add(t_blk, block[:, LOG_STATE], block[:, LOG_TAU])
        if strict:
            late = t_blk >= t_start
            if late.any():
                tail.add(t_blk[late], block[late][:, LOG_STATE])

    t, log = loop.run(scenario, ilc, progress, log_every=int(log_every), on_chunk=on_chunk,
                      law=law)
    wall = time.perf_counter() - t_built
    viol = tally.violations()
    if strict:
        for name, v in tail.violations().items():
            if v["count"]:
                raise SimulationError(f"bound on {name} violated after t = {t_start:g} s, first "
                                      f"at t = {v['first_t']:.2f} s ({v['count']} samples); "
                                      "strict mode stops the run")
    metrics = running.result() if (n - 1) * scenario.dt >= t_start else None
    info = {"path": loop.path, "build_s": t_built - t0, "run_s": wall,
            "controller": law.to_dict(), "compile": dict(loop.compile_info),
            "log_every": int(log_every), "n_steps": n,
            "saturation_fraction": tally.saturation_fraction(),
            "divergence": div["d"] or divergence(t, log[:, LOG_ERR], after=t_start)}
    if notes:
        info["notes"] = notes
    return SimResult(
        controller=law.name, scenario=scenario, t=t, state=log[:, LOG_STATE],
        tau=log[:, LOG_TAU], errors=log[:, LOG_ERR], nu_d=log[:, LOG_NU_D],
        internals=loop.law.unpack(log[:, LOG_INTERNALS]), metrics=metrics,
        violations=viol, iteration=iteration, info=info)
