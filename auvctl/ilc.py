"""Serial iterative learning control: the feedforward layer of LARC (Section 3.1).

The serial structure shifts the reference that the kinematics law tracks (Eq. 5): in trial j
the loop follows η_1d + η_ILC,j, with η_ILC expressed in the path frame {F} (along-track s,
cross-track h, vertical e). Between trials the shift is updated from the recorded error,

    E_j = R − C[R + U_j]                                   # Eq. (3)
    U_{j+1} = Q[U_j + L·E_j]                               # Eq. (4)

where E_j is reference − output. auvctl's recorded errors are output − reference (η_1e,
``SimResult.errors[:, 0:3]``), so E_j = −η_1e; with the other sign every trial is worse than
the one before. Learning happens in {F}: a signal of t alone that means the same thing in every
trial.

Design choices (all measured on the simulator, one default for every case; the numbers are in
:class:`SerialILC`'s notes):

* **Q.** A Butterworth low-pass Q0 run forward and backward (``sosfiltfilt``): zero phase, so
  |Q| = |Q0|² and no lag enters the learned signal.
* **Window.** The initial offset repeats in every trial but is not something the reference
  shift can remove; left in, it would accumulate as L·e(0) per trial until the inputs
  saturate. A raised-cosine taper, 0 before t0 and 1 after t1, keeps it out.
* **Derivatives.** The kinematics law uses exact Lie derivatives that include η̇_ILC and
  η̈_ILC, so the shift is passed with its rates. They are taken from the filtered, tapered
  U by central differences (``np.gradient`` once for U̇, once more on U̇ for Ü), so they are
  consistent with U to O(dt²) and inherit Q's roll-off.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .metrics import AXES
from .scenarios import Scenario
from .simulator import (
    ILC_ETA,
    ILC_ETA_DDOT,
    ILC_ETA_DOT,
    N_ILC,
    SimResult,
    SimulationError,
    decimate,
    simulate,
)
from .startup import blend_info, blend_input

__all__ = ["SerialILC", "SensorNoise", "ILCResult", "LearningError", "serial_update", "ilc_input",
           "taper", "learn", "phase_jitter", "random_phases"]


def _finite_number(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
            or not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class SerialILC:
    """Configuration of the serial learning law (Eqs. 3-4).

    Parameters
    ----------
    gains : (float, float, float)
        Learning gain L per {F} axis (along, cross, vertical), each in (0, 1]. Default the
        paper's 0.4, 0.4, 0.3.
    cutoff_hz : float
        Cut-off of the single-pass Butterworth low-pass Q0, Hz. Default 0.15 Hz.
    order : int
        Order of Q0 (the effective Q = |Q0|² rolls off at 2·order·20 dB/decade). Default 2.
    window : (float, float)
        Raised-cosine taper (t0, t1), s: the learned signal is 0 before t0, rises as
        ½(1 − cos π(t − t0)/(t1 − t0)) and is untouched after t1. Default (10, 40) s.

    Notes
    -----
    Why these defaults: measured on the four full 1000-s paper cases, DIARC base, paper gains,
    five learning trials; one default for every case, not tuned per case. Ratios are total MAE
    of trials 1 / 2 / 5 over trial 0 (range over the four cases):

    ==========================  ========================  ===========================
    Q0                          clean (repeating)         with 0.2 m white position noise
                                trials 1 / 2 / 5          helical-d1 / combined-d2,
                                                          trial 5 / trial 0
    ==========================  ========================  ===========================
    order 2, 0.05 Hz            0.79 / 0.71-0.72 /        —
                                0.66-0.69
    order 2, 0.10 Hz            0.63-0.64 / 0.43-0.45 /   0.23 / —
                                0.18-0.21
    order 2, 0.15 Hz (default)  0.61-0.63 / 0.40-0.43 /   0.23 / 0.21
                                0.12-0.17
    order 2, 0.25 Hz            0.61-0.62 / 0.39-0.43 /   0.36 / 0.37
                                0.11-0.16
    order 2, 0.5 / 1.0 Hz       as at 0.25 Hz             0.71 / — ; 1.73 / —
    order 1, 0.25 Hz            0.62-0.64 / 0.42-0.44 /   —
                                0.16-0.19
    order 4, 0.25 Hz            as order 2                —
    ==========================  ========================  ===========================

    * The paper's disturbances vary at 0.3 rad/s (0.048 Hz). Q = |Q0|² at a 0.05 Hz cut-off
      passes only ≈ 0.54 of that line and learning stalls near 0.66 of the baseline. From
      ≈ 0.15 Hz up the repeating cases barely improve, while white measurement noise passed
      by Q accumulates in U: at 0.5-1 Hz a 0.2 m noise makes learning useless or harmful.
      0.15 Hz (≈ 3× the disturbance line, Q(0.048 Hz) = 0.990) is the compromise. Input
      saturation stayed ≤ 0.1 % of the samples at every cut-off up to 1 Hz on these cases, so
      broad-band content through η̈_ILC was not the binding limit here; noise was.
    * Order 2: an effective 4th-order roll-off (−80 dB/decade) that more than covers the
      +40 dB/decade of the second difference, so Ü stays smooth; order 1 learns more slowly,
      order 4 is indistinguishable from 2.
    * Window (10, 40) s (swept at 0.25 Hz): without it the repeated start-up offset
      accumulates in U and the helical cases diverge (total MAE ×60-130 after five trials,
      inputs saturated on a quarter to a half of the samples); tapers from (0, 10) to
      (40, 80) s all learned equally well. (10, 40) keeps the bulk of the start-up transient
      out; the metrics start at 100 s.
    * Derivatives (at 0.25 Hz): with η̇_ILC and η̈_ILC left at zero learning barely moves
      (trial 3 / trial 0 ≈ 0.86-0.89 instead of 0.25-0.33); with η̈ = 0 but η̇ kept it is
      within ≈ 1 % of the full scheme. The full, consistent scheme is kept.
    """

    gains: tuple = (0.4, 0.4, 0.3)
    cutoff_hz: float = 0.15
    order: int = 2
    window: tuple = (10.0, 40.0)

    def __post_init__(self) -> None:
        g = tuple(self.gains) if isinstance(self.gains, (tuple, list, np.ndarray)) else None
        if g is None or len(g) != 3:
            raise ValueError(f"SerialILC.gains must be 3 numbers (along, cross, vertical), "
                             f"got {self.gains!r}")
        gg = []
        for i, v in enumerate(g):
            f = _finite_number(f"SerialILC.gains[{i}]", v)
            if not 0.0 < f <= 1.0:
                raise ValueError(f"SerialILC.gains[{i}] must be in (0, 1], got {v!r}")
            gg.append(f)
        object.__setattr__(self, "gains", tuple(gg))
        c = _finite_number("SerialILC.cutoff_hz", self.cutoff_hz)
        if c <= 0:
            raise ValueError(f"SerialILC.cutoff_hz must be > 0, got {self.cutoff_hz!r}")
        object.__setattr__(self, "cutoff_hz", c)
        if isinstance(self.order, bool) or not isinstance(self.order, (int, np.integer)) \
                or not 1 <= self.order <= 8:
            raise ValueError(f"SerialILC.order must be an integer in [1, 8], got {self.order!r}")
        object.__setattr__(self, "order", int(self.order))
        w = tuple(self.window) if isinstance(self.window, (tuple, list, np.ndarray)) else None
        if w is None or len(w) != 2:
            raise ValueError(f"SerialILC.window must be (t0, t1) in s, got {self.window!r}")
        t0 = _finite_number("SerialILC.window[0]", w[0])
        t1 = _finite_number("SerialILC.window[1]", w[1])
        if t0 < 0:
            raise ValueError(f"SerialILC.window[0] must be >= 0, got {w[0]!r}")
        if t1 < t0:
            raise ValueError(f"SerialILC.window[1] must be >= window[0] ({t0}), got {w[1]!r}")
        object.__setattr__(self, "window", (t0, t1))

    def validate_for(self, dt: float) -> None:
        """Raise ValueError unless Q0 can be designed at sample time ``dt``."""
        dt = _finite_number("dt", dt)
        if dt <= 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        nyq = 0.5 / dt
        if self.cutoff_hz >= nyq:
            raise ValueError(f"SerialILC.cutoff_hz must be below the Nyquist frequency "
                             f"1/(2 dt) = {nyq:g} Hz at dt = {dt:g} s, got {self.cutoff_hz:g}")

    def q_sos(self, dt: float) -> np.ndarray:
        """Second-order sections of the single-pass Q0 at sample time ``dt``."""
        from scipy.signal import butter
        self.validate_for(dt)
        return butter(self.order, self.cutoff_hz, fs=1.0 / dt, output="sos")

    def apply_q(self, V: np.ndarray, dt: float) -> np.ndarray:
        """Q applied to the (n, k) signal ``V`` along time: Q0 forward and backward
        (``sosfiltfilt``, zero phase), with an odd extension over ≈ 3 periods of the cut-off so
        the end of the run has no edge step."""
        from scipy.signal import sosfiltfilt
        padlen = min(int(math.ceil(3.0 / (self.cutoff_hz * dt))), V.shape[0] - 1)
        return sosfiltfilt(self.q_sos(dt), V, axis=0, padtype="odd", padlen=padlen)

    def q_response(self, freq_hz, dt: float) -> np.ndarray:
        """The effective (two-pass) Q = |Q0(e^{jωdt})|² at ``freq_hz`` (real, zero phase)."""
        from scipy.signal import sosfreqz
        _, h = sosfreqz(self.q_sos(dt), worN=np.atleast_1d(np.asarray(freq_hz, dtype=float)),
                        fs=1.0 / dt)
        return np.abs(h) ** 2

    def to_dict(self) -> dict:
        return {"gains": list(self.gains), "cutoff_hz": self.cutoff_hz, "order": self.order,
                "window": list(self.window)}

    @classmethod
    def from_dict(cls, d: dict) -> SerialILC:
        if not isinstance(d, dict):
            raise ValueError(f"SerialILC.from_dict needs a dict, got {type(d).__name__}")
        unknown = set(d) - {"gains", "cutoff_hz", "order", "window"}
        if unknown:
            raise ValueError(f"SerialILC.from_dict: unknown fields {sorted(unknown)}")
        kw = dict(d)
        for k in ("gains", "window"):
            if k in kw and isinstance(kw[k], list):
                kw[k] = tuple(kw[k])
        return cls(**kw)


@dataclass(frozen=True)
class SensorNoise:
    """White, seeded measurement noise seen by the learning law.

    Parameters
    ----------
    position_std_m : float
        Standard deviation of each position component, m (isotropic, so the same in {F}).
    angle_std_rad : float
        Standard deviation of θ and ψ, rad. Only the position errors enter the learning law,
        so this only affects the noisy error record, not U.
    seed : int or None
        Seed of the generator; trial j draws from ``default_rng([seed, j])``.

    Notes
    -----
    In this version only the learning law sees the noise (applied to the recorded errors
    before the update); the feedback loop's own measurement stays noise-free.
    """

    position_std_m: float = 0.0
    angle_std_rad: float = 0.0
    seed: int | None = 0

    def __post_init__(self) -> None:
        for name in ("position_std_m", "angle_std_rad"):
            v = _finite_number(f"SensorNoise.{name}", getattr(self, name))
            if v < 0:
                raise ValueError(f"SensorNoise.{name} must be >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, (int, np.integer))
                                      or self.seed < 0):
            raise ValueError(f"SensorNoise.seed must be a non-negative integer or None, "
                             f"got {self.seed!r}")

    def apply(self, errors: np.ndarray, trial: int) -> np.ndarray:
        """``errors`` (n, 5) plus this trial's noise draw (a new array)."""
        seq = [trial] if self.seed is None else [int(self.seed), trial]
        rng = np.random.default_rng(seq if self.seed is not None else None)
        out = np.array(errors, dtype=float, copy=True)
        n = out.shape[0]
        out[:, 0:3] += self.position_std_m * rng.standard_normal((n, 3))
        out[:, 3:5] += self.angle_std_rad * rng.standard_normal((n, 2))
        return out


def taper(t: np.ndarray, window: Sequence[float]) -> np.ndarray:
    """Raised-cosine taper: 0 for t ≤ t0, ½(1 − cos π(t − t0)/(t1 − t0)) between, 1 after."""
    t = np.asarray(t, dtype=float)
    t0, t1 = float(window[0]), float(window[1])
    if t1 <= t0:
        return (t > t0).astype(float)
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def _check_u(U, name: str = "U") -> np.ndarray:
    U = np.asarray(U, dtype=float)
    if U.ndim != 2 or U.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) [s, h, e], got {U.shape}")
    if not np.all(np.isfinite(U)):
        raise ValueError(f"{name} must be finite")
    return U


def serial_update(U: np.ndarray, errors: np.ndarray, t: np.ndarray, cfg: SerialILC,
                  dt: float) -> np.ndarray:
    """One step of the serial learning law, Eq. (4): U_{j+1} = w·Q[w·(U_j + L·E_j)].

    Parameters
    ----------
    U : (n, 3)
        The shift η_ILC = (s, h, e) used in trial j, in {F}, m.
    errors : (n, 3) or (n, 5)
        Trial j's recorded errors, output − reference (``SimResult.errors``); only the first
        three columns (x_e, y_e, z_e in {F}) are used. E_j = −errors, Eq. (3).
    t : (n,)
        Sample times, s.
    cfg : SerialILC
    dt : float
        Sample time, s (Q0 is designed at fs = 1/dt).

    Returns
    -------
    (n, 3) the shift for trial j + 1.

    Notes
    -----
    The taper w is applied before Q, so the start-up transient never reaches the filter, and
    after it, so U_{j+1}(t) = 0 exactly for t ≤ t0.
    """
    U = _check_u(U)
    errors = np.asarray(errors, dtype=float)
    if errors.ndim != 2 or errors.shape[0] != U.shape[0] or errors.shape[1] < 3:
        raise ValueError(f"errors must have shape ({U.shape[0]}, 3 or 5), got {errors.shape}")
    t = np.asarray(t, dtype=float).ravel()
    if t.shape != (U.shape[0],):
        raise ValueError(f"t must have shape ({U.shape[0]},), got {t.shape}")
    E = -errors[:, 0:3]                                         # Eq. (3): reference − output
    w = taper(t, cfg.window)[:, None]
    V = w * (U + np.asarray(cfg.gains)[None, :] * E)            # Eq. (4), inside Q
    return w * cfg.apply_q(V, dt)


def ilc_input(U: np.ndarray, dt: float, cfg: SerialILC | None = None) -> np.ndarray:
    """The simulator's held (n, 9) input [U, U̇, Ü] for a learned shift ``U`` (n, 3).

    U̇ and Ü are central differences of U (second-order accurate inside, one-sided at the
    ends): ``np.gradient(U, dt)`` and ``np.gradient(U̇, dt)``. ``cfg`` is accepted for
    symmetry with :func:`serial_update` (the scheme does not depend on it).
    """
    U = _check_u(U)
    dt = _finite_number("dt", dt)
    out = np.zeros((U.shape[0], N_ILC))
    out[:, ILC_ETA] = U
    if U.shape[0] >= 2:
        Ud = np.gradient(U, dt, axis=0)
        out[:, ILC_ETA_DOT] = Ud
        out[:, ILC_ETA_DDOT] = np.gradient(Ud, dt, axis=0)
    return out


class LearningError(RuntimeError):
    """A learning trial failed; ``result`` holds the ILCResult of the trials already done."""

    def __init__(self, message: str, result: ILCResult) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class ILCResult:
    """Trials of serial learning on one scenario.

    Attributes
    ----------
    trials : list of SimResult
        Trial 0 (no feedforward, or ``init``) and each learning trial, full rate.
    inputs : list of (n, 9) arrays
        The learned ILC input [U, U̇, Ü] of each trial. With a start-up blend
        (``info["startup_blend"]`` = T) the held input is this plus
        :func:`auvctl.startup.blend_input` (scenario, T).
    feedforward : (n, 3)
        The learned shift U for the next trial (pass as ``init`` to resume); never contains
        the start-up blend.
    config : SerialILC
    base : str
        Name of the dynamics law learned on ("diarc" = LARC, "ismc").
    scenario : Scenario
        The nominal scenario (trials may differ with ``trial_scenario``).
    info : dict
        Wall time, noise and trial-scenario notes; ``startup_blend``: T (s) or None.
    """

    trials: list
    inputs: list
    feedforward: np.ndarray
    config: SerialILC
    base: str
    scenario: Scenario
    info: dict = field(default_factory=dict)

    @property
    def totals(self) -> list:
        """Total MAE of each trial (NaN when a trial has no metrics)."""
        return [r.metrics.total_mae if r.metrics is not None else float("nan")
                for r in self.trials]

    @property
    def totals_mse(self) -> list:
        """Total MSE of each trial."""
        return [r.metrics.total_mse if r.metrics is not None else float("nan")
                for r in self.trials]

    def metrics_table(self) -> list:
        """One dict per trial: iteration, total MAE/MSE and MAE/MSE of every axis."""
        rows = []
        for r in self.trials:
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

    def plot(self, kind: str = "learning_curve", **kw):
        """Draw ``"learning_curve"`` or ``"signals"`` (:mod:`auvctl.plots`)."""
        # declared exception to the layers (pyproject.toml): draw only when asked
        from . import plots as plots_ilc
        if kind == "learning_curve":
            return plots_ilc.learning_curve(self, **kw)
        if kind == "signals":
            return plots_ilc.learned_signals(self, **kw)
        raise ValueError(f"kind must be 'learning_curve' or 'signals', got {kind!r}")


def _base_name(base) -> str:
    if isinstance(base, str):
        return base
    return getattr(base, "name", type(base).__name__)


def learn(scenario: Scenario, iterations: int = 1, base="diarc", ilc: SerialILC | None = None,
          init=None, strict: bool = False, path: str = "auto", progress=None,
          trial_scenario: Callable[[int], Scenario] | None = None,
          noise: SensorNoise | None = None, seed: int | None = None,
          name: str | None = None, startup_time: float | None = None,
          log_every: int = 1, update: Callable | None = None) -> ILCResult:
    """Serial learning over repeated trials of ``scenario`` on the dynamics law ``base``.

    Parameters
    ----------
    scenario : Scenario
    iterations : int
        Learning trials after trial 0 (total trials = iterations + 1).
    base : str or DynamicsLaw
        ``"diarc"`` (LARC) or ``"ismc"`` (for comparison), or a configured law object.
    ilc : SerialILC, optional
        Learning configuration; default ``SerialILC()``.
    init : (n, 3) array or ILCResult, optional
        Shift for trial 0 (resume). An ILCResult resumes from its ``feedforward`` and continues
        its iteration numbers.
    strict : bool
        Passed to :func:`auvctl.simulate`: a bound violation stops learning.
    path : {"auto", "compiled", "vm"}
    progress : callable(done_trials, total_trials), optional
    trial_scenario : callable(j) -> Scenario, optional
        The scenario of trial j (non-repeating trials, e.g. :func:`phase_jitter`); it must keep
        ``dt`` and the number of samples. Applies to trial 0 as well.
    noise : SensorNoise, optional
        Measurement noise on the errors the learning law uses (the feedback loop stays
        noise-free).
    seed : int, optional
        Overrides ``noise.seed`` when both are given.
    name : str, optional
        The controller name the trials' results carry (e.g. ``"larc"``); default the base
        law's name.
    startup_time : float, optional
        With a value T (s), the start-up blend of :mod:`auvctl.startup` (η_1e(0) removed
        smoothly over T) is added to every trial's held input; the learned U stays separate
        (``inputs``, ``feedforward``). The learning law still sees the errors against the
        original reference (Eq. 3). Not applied when trajectory and initial state are a paper
        case's. Every trial's ``info["startup_blend"]`` and the result's ``info`` state T or
        None.
    log_every : int
        Store each trial (and its input) every ``log_every``-th sample
        (:func:`auvctl.simulator.decimate`), after its update has used every sample; at most
        one full-rate trial is held at a time. ``feedforward`` stays at full rate.
    update : callable, optional
        ``update(j, U, trial, errors, t) -> U_next``, the learning law between trials
        (default the serial law of Eq. 4,
        :func:`serial_update` with ``ilc``): j the trial index, U its (n, 3) shift, ``trial``
        its full-rate SimResult, ``errors`` what the law measures (with ``noise``), t the
        sample times. :mod:`auvctl.ilc_methods` passes its laws here.

    Returns
    -------
    ILCResult

    Raises
    ------
    LearningError
        A trial raised :class:`SimulationError`; ``.result`` keeps the trials done before it.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) \
            or log_every < 1:
        raise ValueError(f"log_every must be a positive integer, got {log_every!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    cfg = SerialILC() if ilc is None else ilc
    if not isinstance(cfg, SerialILC):
        raise ValueError(f"ilc must be a SerialILC, got {type(cfg).__name__}")
    dt, n = scenario.dt, scenario.n_steps
    cfg.validate_for(dt)
    if noise is not None and not isinstance(noise, SensorNoise):
        raise ValueError(f"noise must be a SensorNoise, got {type(noise).__name__}")
    if noise is not None and seed is not None:
        noise = SensorNoise(noise.position_std_m, noise.angle_std_rad, seed)
    first = 0
    if init is None:
        U = np.zeros((n, 3))
    elif isinstance(init, ILCResult):
        U = np.array(init.feedforward, dtype=float)
        first = init.trials[-1].iteration + 1 if init.trials else 0
    else:
        U = np.array(init, dtype=float)
    U = _check_u(U, "init")
    if U.shape[0] != n:
        raise ValueError(f"init must have shape ({n}, 3), got {U.shape}")
    base_name = _base_name(base)
    t_all = np.arange(n) * dt
    trials: list[SimResult] = []
    inputs: list[np.ndarray] = []
    total = int(iterations) + 1
    t_wall = time.perf_counter()

    if startup_time is not None:
        blend_info(scenario, startup_time)            # validates T before any trial runs

    def partial(Unext):
        return ILCResult(trials=list(trials), inputs=list(inputs), feedforward=Unext,
                         config=cfg, base=base_name, scenario=scenario,
                         info={"wall_s": time.perf_counter() - t_wall,
                               "noise": None if noise is None else vars(noise).copy(),
                               "non_repeating": trial_scenario is not None,
                               "startup_blend": blend_info(scenario, startup_time),
                               "log_every": int(log_every)})

    for j in range(total):
        sc = scenario if trial_scenario is None else trial_scenario(j)
        if not isinstance(sc, Scenario) or sc.dt != dt or sc.n_steps != n:
            raise ValueError(f"trial_scenario({j}) must return a Scenario with dt = {dt} and "
                             f"{n} samples")
        u_in = None if (j == 0 and init is None) else ilc_input(U, dt, cfg)
        blend = None if startup_time is None else blend_input(sc, startup_time)
        held = u_in if blend is None else blend if u_in is None else u_in + blend
        try:
            res = simulate(sc, base, ilc=held, strict=strict, iteration=first + j, path=path)
            res = dataclasses.replace(
                res, controller=res.controller if name is None else name,
                info={**res.info, "startup_blend": blend_info(sc, startup_time)})
        except SimulationError as exc:
            raise LearningError(f"learning trial {first + j} (iteration {first + j}, "
                                f"{len(trials)} trials done) failed: {exc}", partial(U)) from exc
        err = res.errors if noise is None else noise.apply(res.errors, first + j)
        U = (serial_update(U, err, t_all, cfg, dt) if update is None      # Eq. (4),
             else _check_u(update(j, U, res, err, t_all), "update(...)"))  # every sample
        trials.append(decimate(res, log_every))          # then stored at the chosen rate
        inputs.append(np.ascontiguousarray(u_in[::log_every]) if u_in is not None
                      else np.zeros((len(trials[-1].t), N_ILC)))
        res = err = u_in = held = None                   # the full-rate trial can go now
        if progress is not None:
            progress(j + 1, total)
    return partial(U)


def phase_jitter(scenario: Scenario, std_rad: float, seed: int = 0) -> Callable[[int], Scenario]:
    """Trial j's scenario with the disturbance phases perturbed by N(0, std_rad²) each.

    Draws are reproducible: trial j uses ``default_rng([seed, j])``.
    """
    std = _finite_number("std_rad", std_rad)
    if std < 0:
        raise ValueError(f"std_rad must be >= 0, got {std_rad!r}")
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
