"""The one trial driver: every learning law runs through :func:`learn`.

Trial j runs the base law on the scenario with the held shift U_j (and its rates, plus the
start-up blend when asked), from the same initial state with a fresh controller state; the
law's learner then receives what the vehicle measured (:class:`~auvctl.learning.base.Trial`)
and returns U_{j+1}. ``iterations``, sensor noise, ``strict``, ``init``, the start-up blend,
``log_every``, the evaluation path and non-repeating trials apply to every law alike, and so
does ``keep_trials``: the series of a bounded set of trials are kept (the first and the
latest), every trial's metrics always, so memory does not grow with ``iterations``.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import _deprecations
from .. import controllers as ctrl_mod
from .. import disturbance as dist_mod
from ..errors import FieldError, check_int, check_number
from ..metrics import AXES
from ..scenarios import Scenario
from ..simulator import N_ILC, SimResult, SimulationError, decimate, simulate
from ..startup import blend_info, blend_input
from .base import LearningContext, LearningLaw, Trial, law_class, make_law
from .filters import check_shift, ilc_input

__all__ = ["learn", "run_learning", "ILCResult", "LearningError", "SensorNoise",
           "belief_scenario", "phase_jitter", "random_phases", "DEFAULT_KEEP_TRIALS",
           "check_keep_trials", "kept_count", "metrics_only"]

# Trials whose series learn() keeps by default: every trial of a run of up to 10 trials
# (the paper's 3, every study and test), else the first 5 and the last 5. Ten trials of
# the default case (1000 s at dt = 0.01 s) at full rate are ≈ 0.5 GB, so a long request
# stays well below 2 GB whatever its number of iterations; metrics are kept for all.
DEFAULT_KEEP_TRIALS = 10


def _fields(law) -> dict:
    return {f.name: getattr(law, f.name) for f in dataclasses.fields(law)}


def check_keep_trials(keep_trials, where: str = "learn") -> int | None:
    """``keep_trials`` validated: None (every trial) or an integer ≥ 2 (trial 0 and the
    last at least)."""
    if keep_trials is None:
        return None
    return check_int(keep_trials, "keep_trials", where, minimum=2)


def kept_count(trials: int, keep_trials: int | None) -> int:
    """How many of ``trials`` trials keep their series under ``keep_trials``."""
    return int(trials) if keep_trials is None else min(int(trials), int(keep_trials))


def metrics_only(res: SimResult) -> SimResult:
    """``res`` without its series (0 stored samples): what a trial that is not kept leaves,
    its metrics, violations, saturation and divergence (all from every sample)."""
    def empty(a):
        return np.empty((0,) + np.shape(a)[1:])
    info = dict(res.info)
    info.setdefault("saturation_fraction", res.saturation_fraction())
    info.setdefault("n_steps", len(res.t))
    info["series_kept"] = False
    return dataclasses.replace(res, t=np.empty(0), state=empty(res.state), tau=empty(res.tau),
                               errors=empty(res.errors), nu_d=empty(res.nu_d), internals={},
                               info=info)


def _every_trial(result) -> list:
    """Every trial of a learning run (``history``; a stored run has ``trials`` only)."""
    history = getattr(result, "history", None)
    return list(result.trials) if history is None else history


def belief_scenario(scenario: Scenario) -> Scenario:
    """The scenario as the controller believes it: plant = belief, no disturbance."""
    return scenario.replace(true_params=scenario.belief.params, disturbance=dist_mod.none())


@dataclass(frozen=True)
class SensorNoise:
    """White, seeded measurement noise on the path errors a learning law receives.

    Parameters
    ----------
    position_std_m : float
        Standard deviation of each position component, m (isotropic, so the same in {F}).
    angle_std_rad : float
        Standard deviation of θ and ψ, rad.
    seed : int or None
        Seed of the generator; trial j draws from ``default_rng([seed, j])``.

    Notes
    -----
    In this version the noise is on the recorded path errors of :class:`Trial` only (every
    law sees it); the recorded state and input and the feedback loop's own measurement stay
    noise-free.
    """

    position_std_m: float = 0.0
    angle_std_rad: float = 0.0
    seed: int | None = 0

    def __post_init__(self) -> None:
        for name in ("position_std_m", "angle_std_rad"):
            object.__setattr__(self, name, check_number(getattr(self, name), name,
                                                        "SensorNoise", nonnegative=True))
        if self.seed is not None:
            object.__setattr__(self, "seed", check_int(self.seed, "seed", "SensorNoise",
                                                       minimum=0))

    def apply(self, errors: np.ndarray, trial: int) -> np.ndarray:
        """``errors`` (n, 5) plus this trial's noise draw (a new array)."""
        seq = [trial] if self.seed is None else [int(self.seed), trial]
        rng = np.random.default_rng(seq if self.seed is not None else None)
        out = np.array(errors, dtype=float, copy=True)
        n = out.shape[0]
        out[:, 0:3] += self.position_std_m * rng.standard_normal((n, 3))
        out[:, 3:5] += self.angle_std_rad * rng.standard_normal((n, 2))
        return out


class LearningError(RuntimeError):
    """A learning trial failed; ``result`` holds the ILCResult of the trials already done."""

    def __init__(self, message: str, result: ILCResult) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class ILCResult:
    """Trials of learning on one scenario.

    Attributes
    ----------
    trials : list of SimResult
        The kept trials with their series, in order: every trial (trial 0, no feedforward
        or ``init``, and each learning trial) unless ``keep_trials`` bounded them, then the
        first ⌊K/2⌋ and the last ⌈K/2⌉ (``info["kept_iterations"]`` lists them).
    inputs : list of (n, 9) arrays
        The learned ILC input [U, U̇, Ü] of each kept trial. With a start-up blend
        (``info["startup_blend"]`` = T) the held input is this plus
        :func:`auvctl.startup.blend_input` (scenario, T).
    feedforward : (n, 3)
        The learned shift U (along, cross, vertical; m) for the next trial (pass as ``init``
        to resume) at every sample, at the times :attr:`feedforward_t`; never contains the
        start-up blend. With ``feedforward=False`` the shift of the last trial.
    config : LearningLaw
        The law's configuration.
    base : str
        Name of the dynamics law learned on ("diarc" = LARC, "ismc").
    scenario : Scenario
        The nominal scenario (trials may differ with ``trial_scenario``).
    info : dict
        ``method`` (the law's name), ``update_s`` (seconds per update), ``notes`` (the
        learner's own record), wall time, noise, ``startup_blend``: T (s) or None,
        ``log_every``, ``keep_trials`` and ``kept_iterations``.
    history : list of SimResult
        Every trial in order: a kept one as in :attr:`trials`, any other without its series
        (:func:`metrics_only`: 0 samples; ``info["series_kept"]`` False) but with its
        metrics, violations, saturation and divergence. Default: :attr:`trials`.
    """

    trials: list
    inputs: list
    feedforward: np.ndarray
    config: LearningLaw
    base: str
    scenario: Scenario
    info: dict = field(default_factory=dict)
    history: list | None = None

    def __post_init__(self) -> None:
        if self.history is None:              # every trial kept (or built by hand)
            object.__setattr__(self, "history", list(self.trials))

    @property
    def feedforward_t(self) -> np.ndarray:
        """The times of :attr:`feedforward`'s rows, s: k·dt for every sample k (full rate,
        whatever the trials' stored rate)."""
        return np.arange(np.shape(self.feedforward)[0]) * self.scenario.dt

    def __repr__(self) -> str:
        """Short: law, base, trials and their totals (the series: :meth:`to_xarray`)."""
        its = [int(r.iteration) for r in self.history]
        totals = self.totals
        tot = " -> ".join(f"{v:.4g}" for v in totals[:4]) + (
            f" ... {totals[-1]:.4g}" if len(totals) > 4 else "")
        ff = np.shape(self.feedforward)
        kept = ("" if len(self.trials) == len(its) else
                f", series of {len(self.trials)} kept")
        return (f"ILCResult({self.info.get('method', type(self.config).__name__)} on "
                f"{self.base}, {self.scenario.label}: {len(its)} trial(s)"
                + (f" (iterations {its[0]}-{its[-1]}{kept})" if its else "")
                + f", total MAE {tot or 'none'}; feedforward {'x'.join(map(str, ff))} with "
                "feedforward_t; .to_xarray() for the series)")

    @property
    def totals(self) -> list:
        """Total MAE of every trial, kept or not (NaN when a trial has no metrics)."""
        return [r.metrics.total_mae if r.metrics is not None else float("nan")
                for r in _every_trial(self)]

    @property
    def totals_mse(self) -> list:
        """Total MSE of every trial."""
        return [r.metrics.total_mse if r.metrics is not None else float("nan")
                for r in _every_trial(self)]

    def metrics_table(self) -> list:
        """One dict per trial (every one, kept or not): iteration, total MAE/MSE and MAE/MSE
        of every axis."""
        rows = []
        for r in _every_trial(self):
            row = {"iteration": r.iteration}
            m = r.metrics
            row["total_mae"] = m.total_mae if m else float("nan")
            row["total_mse"] = m.total_mse if m else float("nan")
            for a in AXES:
                row[f"mae_{a}"] = m.mae[a] if m else float("nan")
            for a in AXES:
                row[f"mse_{a}"] = m.mse[a] if m else float("nan")
            rows.append(row)
        return rows

    def to_xarray(self):
        """The kept trials as one ``xarray.Dataset`` with a ``trial`` dimension (stored
        samples): errors, state, τ and the learned input per trial, the metrics per trial."""
        import xarray as xr
        t = np.asarray(self.trials[0].t)
        its = [int(r.iteration) for r in self.trials]
        stack = lambda key: np.stack([np.asarray(getattr(r, key)) for r in self.trials])  # noqa: E731
        nan = float("nan")
        mae = [r.metrics.total_mae if r.metrics is not None else nan for r in self.trials]
        mse = [r.metrics.total_mse if r.metrics is not None else nan for r in self.trials]
        ds = xr.Dataset(
            {"errors": (("trial", "time", "error"), stack("errors")),
             "state": (("trial", "time", "state_name"), stack("state")),
             "tau": (("trial", "time", "input"), stack("tau")),
             "ilc_input": (("trial", "time", "ilc"), np.stack(self.inputs)),
             "total_mae": (("trial",), np.asarray(mae, dtype=float)),
             "total_mse": (("trial",), np.asarray(mse, dtype=float))},
            coords={"trial": its, "time": t,
                    "error": ["x_e", "y_e", "z_e", "theta_e", "psi_e"],
                    "state_name": ["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r"],
                    "input": ["tau1", "tau2", "tau3"],
                    "ilc": ["s", "h", "e", "s_dot", "h_dot", "e_dot", "s_ddot", "h_ddot",
                            "e_ddot"]},
            attrs={"method": str(self.info.get("method", "")), "base": self.base,
                   "scenario": self.scenario.name})
        return ds

    def plot(self, kind: str = "learning_curve", **kw):
        """Draw the run (:mod:`auvctl.plots`), ``kind`` named as the files:
        ``"learning_curve"``, ``"learned_signals"`` ("signals" is deprecated), or a figure
        of every trial together: ``"trajectory_3d"``, ``"position_errors"``,
        ``"angle_errors"``, ``"control_inputs"``."""
        # declared exception to the layers (pyproject.toml): draw only when asked
        from .. import plots
        return plots.draw("ILCResult", self, kind, **kw)


class _Kept:
    """The trials kept with their series as they run: the first ``head`` in order, then the
    latest ``tail`` in a ring; a trial pushed out of the ring leaves its metrics-only record
    in :attr:`history`, so memory holds at most ``head + tail`` series whatever the count."""

    def __init__(self, total: int, keep_trials: int | None) -> None:
        bounded = keep_trials is not None and total > keep_trials
        self.head = keep_trials // 2 if bounded else total
        self.ring: deque = deque(maxlen=keep_trials - self.head if bounded else 1)
        self.first: list = []
        self.history: list = []

    def add(self, res: SimResult, u_in: np.ndarray) -> None:
        pos = len(self.history)
        self.history.append(res)
        if pos < self.head:
            self.first.append((res, u_in))
            return
        if len(self.ring) == self.ring.maxlen:          # the oldest of the ring goes
            old = pos - self.ring.maxlen
            self.history[old] = metrics_only(self.history[old])
        self.ring.append((res, u_in))

    def pairs(self) -> list:
        return self.first + list(self.ring)


def run_learning(scenario: Scenario, law: LearningLaw, base, iterations: int, *,
                 init=None, strict: bool = False, path: str = "auto", progress=None,
                 trial_scenario: Callable[[int], Scenario] | None = None,
                 noise: SensorNoise | None = None, name: str | None = None,
                 startup_time: float | None = None, log_every: int = 1,
                 feedforward: bool = True, offset: np.ndarray | None = None,
                 keep_trials: int | None = None,
                 on_trial: Callable[[SimResult], None] | None = None) -> ILCResult:
    """The trial loop (validated arguments; :func:`learn` is the public entry). ``offset``
    may bring the start-up blend of ``scenario`` already computed (a study that ran it);
    ``keep_trials`` None keeps every trial's series here (a study indexes them), and
    ``on_trial`` sees each stored trial before it may be dropped."""
    dt, n = scenario.dt, scenario.n_steps
    base_law = ctrl_mod.make(base)
    first = 0
    if init is None:
        U = np.zeros((n, 3))
    elif isinstance(init, ILCResult):
        U = np.array(init.feedforward, dtype=float)
        done = _every_trial(init)
        first = done[-1].iteration + 1 if done else 0
    else:
        U = np.array(init, dtype=float)
    U = check_shift(U, "init")
    if U.shape[0] != n:
        raise FieldError("init", f"array of shape {U.shape}", f"must have shape ({n}, 3)")
    if startup_time is not None:
        blend_info(scenario, startup_time)            # validates T before any trial runs
    t_all = np.arange(n) * dt
    update_s: list[float] = []
    total = int(iterations) + 1
    kept = _Kept(total, keep_trials)
    t_wall = time.perf_counter()
    if offset is None and startup_time is not None:
        offset = blend_input(scenario, startup_time)
    learner = law.start(LearningContext(belief_scenario(scenario), base_law, path, offset))

    def result(Unext):
        pairs = kept.pairs()
        return ILCResult(trials=[r for r, _ in pairs], inputs=[u for _, u in pairs],
                         feedforward=Unext, history=list(kept.history),
                         config=law, base=base_law.name, scenario=scenario,
                         info={"method": law.name or type(law).__name__,
                               "update_s": list(update_s),
                               "notes": dict(getattr(learner, "info", {}) or {}),
                               "wall_s": time.perf_counter() - t_wall,
                               "noise": None if noise is None else vars(noise).copy(),
                               "non_repeating": trial_scenario is not None,
                               "startup_blend": blend_info(scenario, startup_time),
                               "log_every": int(log_every), "keep_trials": keep_trials,
                               "kept_iterations": [int(r.iteration) for r, _ in pairs]})

    for j in range(total):
        sc = scenario if trial_scenario is None else trial_scenario(j)
        if not isinstance(sc, Scenario) or sc.dt != dt or sc.n_steps != n:
            raise FieldError("trial_scenario", j, f"must return a Scenario with dt = {dt} "
                             f"and {n} samples")
        u_in = None if (j == 0 and init is None) else ilc_input(U, dt)
        blend = (offset if sc is scenario else
                 None if startup_time is None else blend_input(sc, startup_time))
        held = u_in if blend is None else blend if u_in is None else u_in + blend
        try:
            res = simulate(sc, base_law, ilc=held, strict=strict, iteration=first + j,
                           path=path)
        except SimulationError as exc:
            raise LearningError(f"learning trial {first + j} (iteration {first + j}, "
                                f"{len(kept.history)} trials done) failed: {exc}",
                                result(U)) from exc
        res = dataclasses.replace(
            res, controller=res.controller if name is None else name,
            info={**res.info, "startup_blend": blend_info(sc, startup_time),
                  "learning": {"method": law.name or type(law).__name__,
                               "base": base_law.name}})
        if j + 1 < total or feedforward:               # every sample reaches the law
            err = res.errors if noise is None else noise.apply(res.errors, first + j)
            t0 = time.perf_counter()
            U = check_shift(learner.update(Trial(iteration=first + j, t=t_all, shift=U,
                                                 state=res.state, tau=res.tau, errors=err)),
                            f"{type(law).__name__}.update(...)")
            update_s.append(time.perf_counter() - t0)
            if U.shape != (n, 3):
                raise FieldError(f"{type(law).__name__}.update(...)",
                                 f"array of shape {U.shape}", f"must have shape ({n}, 3)")
        stored = decimate(res, log_every)                # then stored at the chosen rate
        res = err = held = None                          # the full-rate trial can go now
        if on_trial is not None:
            on_trial(stored)
        kept.add(stored, np.ascontiguousarray(u_in[::log_every]) if u_in is not None
                 else np.zeros((len(stored.t), N_ILC)))
        stored = u_in = None
        if progress is not None:
            progress(j + 1, total)
    return result(U)


def learn(spec_or_scenario, iterations: int | None = None, base=None, method=None, *,
          init=None, strict: bool | None = None, path: str | None = None, progress=None,
          trial_scenario: Callable[[int], Scenario] | None = None,
          noise: SensorNoise | None = None, seed: int | None = None,
          name: str | None = None, startup_time: float | None = None,
          log_every: int | None = None, feedforward: bool = True, ilc=None,
          keep_trials: int | None = DEFAULT_KEEP_TRIALS,
          on_trial: Callable[[SimResult], None] | None = None, **law_options) -> ILCResult:
    """Learning over repeated trials: ``auvctl.learn``, for every learning law.

    Parameters
    ----------
    spec_or_scenario : RunSpec or Scenario
        A :class:`auvctl.RunSpec` brings its scenario, ``iterations``, base law (with its
        gains), learning law and options (``ilc_method``, ``ilc_gains``, ``ilc_cutoff``,
        ``ilc_window``), ``ilc_init``, the start-up blend, ``strict``, ``sim_path`` and
        ``log_dt``; explicit arguments override them.
    iterations : int, optional
        Learning trials after trial 0 (default 1, or the spec's).
    base : str or DynamicsLaw, optional
        The law learned on (default ``"diarc"``: LARC), or the spec's.
    method : str, LearningLaw or class, optional
        A registered law's name (:func:`auvctl.learning.law_names`: ``"serial"``, the
        paper's, by default), ``"FILE.py:Class"``, a law class, or a configured law. With a
        RunSpec, the spec's law (with its ``ilc_*`` options) unless another law is named;
        ``**law_options`` then go on top of the spec's.
    init : (n, 3) array or ILCResult, optional
        Shift for trial 0 (resume). An ILCResult resumes from its ``feedforward`` and
        continues its iteration numbers.
    strict : bool
        A pitch or velocity bound violation stops learning (:func:`auvctl.simulate`).
    path : {"auto", "compiled", "vm"}
    progress : callable(done_trials, total_trials), optional
    trial_scenario : callable(j) -> Scenario, optional
        The scenario of trial j (non-repeating trials, e.g. :func:`phase_jitter`); it must
        keep ``dt`` and the number of samples. Applies to trial 0 as well.
    noise : SensorNoise, optional
        Measurement noise on the path errors every law receives.
    seed : int, optional
        Overrides ``noise.seed`` when both are given.
    name : str, optional
        The controller name the trials' results carry (e.g. ``"larc"``).
    startup_time : float, optional
        With a value T (s), the start-up blend of :mod:`auvctl.startup` is added to every
        trial's held input; the learned U stays separate (``inputs``, ``feedforward``).
        Not applied when trajectory and initial state are a paper case's.
    log_every : int
        Store each trial every ``log_every``-th sample after its update has used every
        sample; ``feedforward`` stays at full rate.
    feedforward : bool
        Compute the shift for the trial after the last one (default True; a study that only
        scores the trials passes False and saves one update).
    keep_trials : int or None
        How many trials keep their series (state, τ, errors, internals, learned input) in
        :attr:`ILCResult.trials`, so memory does not grow with ``iterations``: every trial
        when there are at most ``keep_trials`` (default :data:`DEFAULT_KEEP_TRIALS` = 10),
        else the first ⌊K/2⌋ and the last ⌈K/2⌉ (at least 2: trial 0 and the last). None
        keeps every trial. Every trial's metrics, violations, saturation and divergence are
        kept whatever it is (:attr:`ILCResult.history`, :attr:`ILCResult.totals`); the
        learning itself (each update, ``feedforward``) is unchanged.
    on_trial : callable(SimResult), optional
        Called with each trial as stored (``log_every``), kept or not, before the next one
        runs (e.g. a verdict on its series).
    ilc : LearningLaw, optional
        Deprecated spelling of a configured ``method`` (0.2).
    **law_options
        Fields of the learning law's configuration, which differ from law to law (so they
        are not keywords of ``learn`` itself); an option the law does not have is refused
        with the list of those it has (:meth:`LearningLaw.options`). The built-in laws':

        * ``serial`` (:class:`~auvctl.learning.SerialILC`, the paper's): ``gains``
          (L along, cross, vertical), ``cutoff_hz``, ``order``, ``window``;
        * ``model`` (:class:`~auvctl.learning.ModelILC`): ``gain``, ``cutoff_hz``,
          ``order``, ``window``, ``virtual``, ``diagonal``;
        * ``robust`` (:class:`~auvctl.learning.RobustILC`): ``kappa``, ``smooth_bins``,
          ``cutoff_hz``, ``order``, ``window``;
        * ``gradient`` (:class:`~auvctl.learning.GradientILC`): ``beta``, ``knot_s``,
          ``window``, ``along``, ``chunk``, ``precondition``;

        a law of your own (``FILE.py:Class``, an installed package's) takes its fields.

    Returns
    -------
    ILCResult
        Trial 0 is the base law alone (equal to ``auvctl.simulate``), then one trial per
        learning iteration (the kept ones' series, see ``keep_trials``).

    Raises
    ------
    FieldError
        A bad argument or option (``.field`` names it).
    LearningError
        A trial raised :class:`SimulationError`; ``.result`` keeps the trials done before it.
    """
    if ilc is not None:
        _deprecations.warn_name("learn(ilc=...)")
        if method is not None:
            raise FieldError("ilc", ilc, "give the law as method= only", "learn")
        method = ilc
    kw: dict = {}
    if isinstance(spec_or_scenario, Scenario):
        scenario = spec_or_scenario
    elif hasattr(spec_or_scenario, "build") and hasattr(spec_or_scenario, "learning_law"):
        run = spec_or_scenario.build()               # a RunSpec: its settings, then ours
        scenario = run.scenario
        kw = run.learning_arguments()
        spec_law = kw.pop("method")
        same = method is None or (not isinstance(method, LearningLaw)
                                  and law_class(method) is type(spec_law))
        if same:                 # the spec's law, with its options and these on top
            method = type(spec_law).from_options(**{**_fields(spec_law), **law_options})
            law_options = {}
    else:
        raise FieldError("spec_or_scenario", type(spec_or_scenario).__name__,
                         "must be a RunSpec or a Scenario", "learn")
    given = {"iterations": iterations, "base": base, "method": method, "init": init,
             "strict": strict, "path": path, "startup_time": startup_time,
             "log_every": log_every}
    kw = {k: v for k, v in {**kw, **{k: v for k, v in given.items() if v is not None}}.items()
          if v is not None}
    law = make_law(kw.get("method", "serial"), **law_options)
    if seed is not None and noise is None:
        raise FieldError("seed", seed, "seeds the sensor noise; give noise= too", "learn")
    iterations = check_int(kw.get("iterations", 1), "iterations", "learn", minimum=0)
    log_every = check_int(kw.get("log_every", 1), "log_every", "learn", minimum=1)
    keep_trials = check_keep_trials(keep_trials)
    if noise is not None and not isinstance(noise, SensorNoise):
        raise FieldError("noise", type(noise).__name__, "must be a SensorNoise", "learn")
    if noise is not None and seed is not None:
        noise = SensorNoise(noise.position_std_m, noise.angle_std_rad, seed)
    law.validate_for(scenario.dt)
    return run_learning(scenario, law, kw.get("base", "diarc"), iterations,
                        init=kw.get("init"), strict=bool(kw.get("strict", False)),
                        path=kw.get("path", "auto"), progress=progress,
                        trial_scenario=trial_scenario, noise=noise, name=name,
                        startup_time=kw.get("startup_time"), log_every=log_every,
                        feedforward=feedforward, keep_trials=keep_trials,
                        on_trial=on_trial)


def phase_jitter(scenario: Scenario, std_rad: float, seed: int = 0) -> Callable[[int], Scenario]:
    """Trial j's scenario with the disturbance phases perturbed by N(0, std_rad²) each.

    Draws are reproducible: trial j uses ``default_rng([seed, j])``.
    """
    std = check_number(std_rad, "std_rad", "phase_jitter", nonnegative=True)
    base = np.asarray(scenario.disturbance.phase, dtype=float)

    def make(j: int) -> Scenario:
        rng = np.random.default_rng([int(seed), int(j)])
        ph = base + std * rng.standard_normal(base.shape)
        return scenario.replace(disturbance=scenario.disturbance.with_phase(ph))
    return make


def random_phases(scenario: Scenario, seed: int = 0) -> Callable[[int], Scenario]:
    """Trial j's scenario with disturbance phases drawn uniformly in [0, 2π) afresh."""
    n_ph = len(scenario.disturbance.phase)

    def make(j: int) -> Scenario:
        rng = np.random.default_rng([int(seed), int(j)])
        ph = rng.uniform(0.0, 2 * np.pi, n_ph)
        return scenario.replace(disturbance=scenario.disturbance.with_phase(ph))
    return make
