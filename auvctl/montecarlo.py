"""Monte Carlo comparison of controllers over random beliefs, disturbance phases and starts.

Sample ``i`` of a study with seed ``S`` draws, from ``numpy.random.default_rng([S, i])`` and in
this order:

1. an integer seed for :func:`auvctl.params.make_belief` in ``"random"`` mode: every deviated
   parameter of the controller's belief is off by an independent uniform δ within ±10 %
   (m11, m22, m33) or ±30 % (m55, m66, hydrodynamic coefficients);
2. an initial-position offset, uniform in ±1 m on each of x, y, z, added to the base x0;
3. the disturbance phases, uniform in [0, 2π), one per phase the disturbance model takes
   (none for the disturbance-free case).

The draws depend only on (S, i), so a study gives the same numbers on 1, 2 or 64 workers and
on Dask. Every controller runs on the same sample. ``vary`` chooses which of the three a
sample applies (the others stay the base scenario's), so the spread can be traced to its
source: sample i of ``vary=("beliefs",)`` has the same belief as sample i of the full study.

Controllers: dynamics laws (``"ismc"``, ``"diarc"`` or configured laws) and the learning
controller of the run specification (``"larc"``): a learning law (the paper's serial law by
default, any registered law with ``law=``) run by :func:`auvctl.learning.learn` on a base law
(DIARC by default) over ``iterations`` learning trials of the *same* sample: belief, start and
disturbance phases stay fixed across its trials. Its trials 1 … k are the columns
``"larc-1"`` … ``"larc-k"`` (:class:`auvctl.columns.Column`; the paper's LARC-1, LARC-2); its
trial 0 is the base law alone and, when that law is also a column (the same configured
DIARC), is that column's run (bit-identical, one simulation saved).

Start-up: with ``startup_blend=True`` (the default) every run of every controller starts
through the same start-up blend (:mod:`auvctl.startup`): the cross-track and vertical
components of the initial path error η_1e(0) are removed smoothly over ``startup_time``
(30 s) through the held path-frame shift, so each law starts with zero LOS angles; the
along-track error is left to the surge law. It is never applied to a paper case's start
(the samples' offsets make the start off the paper's).

Outcomes, kept apart:

* **error** (``failures``): the run stopped with non-finite numbers; it counts with total
  MAE = total MSE = +inf (it loses every comparison).
* **diverged** (``diverged``): the run finished, but the path-frame position error |η_1e|
  exceeds :data:`DIVERGED_M` = 5 m at some sample with t ≥ 100 s (the metrics' window); its
  metrics are kept as measured.

Parallelism: local worker processes (``workers=K``) or a Dask cluster
(``scheduler="tcp://HOST:PORT"``, needs ``pip install "dask[distributed]"``). The base
scenario is sent to the workers pickled: the paper's trajectories and disturbances are module
functions and pickle by reference; a user trajectory or disturbance must be a module-level
function (or picklable by ``cloudpickle``, which ships with Dask), otherwise use
``workers=1``. Each worker builds its closed loops once and loads the compiled C from the disk
cache (:mod:`auvctl.compiled`), which the parent fills first, compiling the controllers'
loops concurrently.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import pickle
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import _deprecations
from . import controllers as ctrl_mod
from . import workers as workers_mod
from ._version import __version__
from .columns import PAPER_BASE, Column
from .compiled import cache_dir, compile_sources, loop_source
from .errors import FieldError, check_bool, check_int, check_number
from .journal import Journal
from .learning import LearningError, LearningLaw, make_law
from .learning.base import USER_MODULE_PREFIX as LAW_MODULE_PREFIX
from .learning.driver import run_learning
from .metrics import AXES, DIVERGED_M, T_START, divergence
from .params import make_belief
from .scenarios import Scenario
from .simulator import CHUNK, PATHS, Loop, SimulationError, simulate
from .spec import LEARNING, USER_MODULE_PREFIX
from .startup import STARTUP_TIME, blend_info, blend_input

__all__ = ["MonteCarloResult", "run_montecarlo", "sample_draws", "sample_scenario", "SOURCES",
           "check_vary",
           "classify", "column_label", "column_run", "DIVERGED_M", "DIVERGED_AFTER",
           "ORDERING", "StudyStopped"]

StudyStopped = workers_mod.StudyStopped

DIVERGED_AFTER = T_START    # s: the metrics' window (t ≥ 100 s)



# --------------------------------------------------------------------------- samples

def sample_draws(seed: int, i: int, n_phase: int) -> dict:
    """The random draws of sample ``i`` (see the module docstring)."""
    rng = np.random.default_rng([seed, i])
    belief_seed = int(rng.integers(0, 2**63 - 1))
    offset = rng.uniform(-1.0, 1.0, 3)
    phase = rng.uniform(0.0, 2 * math.pi, n_phase) if n_phase else np.zeros(0)
    return {"sample": i, "belief_seed": belief_seed, "offset": tuple(float(v) for v in offset),
            "phase": tuple(float(v) for v in phase)}


class _Draws(Sequence):
    """The draws of samples 0 … ``runs`` − 1, each made by :func:`sample_draws` when it is
    used (not all up front: a study of 10⁹ samples starts at once); the same dicts as the
    list ``[sample_draws(seed, i, n_phase) for i in range(runs)]``."""

    def __init__(self, seed: int, runs: int, n_phase: int) -> None:
        self.seed, self.runs, self.n_phase = seed, runs, n_phase

    def __len__(self) -> int:
        return self.runs

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(self.runs))]
        if i < 0:
            i += self.runs
        if not 0 <= i < self.runs:
            raise IndexError(i)
        return sample_draws(self.seed, i, self.n_phase)


SOURCES = ("beliefs", "offsets", "phases")     # what a sample may vary (--vary)


def check_vary(vary) -> tuple:
    """The sources of spread as a tuple in :data:`SOURCES` order (a comma-separated str or
    a sequence); a FieldError names an unknown or an empty list."""
    items = [v.strip().lower() for v in (vary.split(",") if isinstance(vary, str) else vary)]
    items = [v for v in items if v]
    bad = [v for v in items if v not in SOURCES]
    if bad or not items:
        raise FieldError("vary", vary if isinstance(vary, str) else ",".join(map(str, vary)),
                         f"must name one or more of {', '.join(SOURCES)} (comma-separated)")
    return tuple(v for v in SOURCES if v in items)


def sample_scenario(base: Scenario, draws: dict, vary=SOURCES) -> Scenario:
    """``base`` with the sample's belief, initial offset and disturbance phases — those in
    ``vary`` (:data:`SOURCES`); the others stay the base's (its belief, x0 and phases). The
    draws are made whatever ``vary`` is, so sample i varies the same way in every study of
    one seed."""
    belief = (make_belief(base.true_params, "random", seed=draws["belief_seed"])
              if "beliefs" in vary else base.belief)
    x0 = list(base.x0)
    if "offsets" in vary:
        for k in range(3):
            x0[k] += draws["offset"][k]
    dist = base.disturbance
    if len(dist.phase) and "phases" in vary:
        dist = dist.with_phase(draws["phase"])
    return base.replace(belief=belief, x0=tuple(x0), disturbance=dist,
                        name=f"{base.name}-mc{draws['sample']}")


# --------------------------------------------------------------------------- workers

_WORKER: dict = {}      # payload digest -> (base Scenario, plan) (per process)


def _base_from_payload(payload: bytes) -> tuple:
    """(base scenario, plan) of a study; unpickled once per worker and study."""
    key = hashlib.sha256(payload).hexdigest()
    if key not in _WORKER:
        _WORKER.clear()          # one study at a time per worker keeps memory flat
        _WORKER[key] = pickle.loads(payload)
    return _WORKER[key]


def classify(t: np.ndarray, errors: np.ndarray, limit: float = DIVERGED_M,
             after: float = DIVERGED_AFTER) -> dict:
    """Whether a finished run diverged: |η_1e| > ``limit`` at any sample with t ≥ ``after``.

    The criterion is on the position error only, against the original reference (the
    start-up blend is gone long before), in the metrics' window (the start-up transient does
    not count). The outcome is bimodal, and the 5-m default sits in the gap: in the study of
    ``benchmarks/bench_seeds.py`` (helical dive, Disturbance 1, seeds 0-9 × 100 samples,
    blend on) the largest |η_1e| after 100 s of a run on the path was 0.69 m (DIARC) and the
    smallest of a run off it 106 m (ISMC); each of those 15 diverged runs tumbled (|θ| beyond
    π/2, once only at t = 453 s) and ended at least 33 m off the path, so "beyond 5 m at the
    end" would count the same runs there. The rule is :func:`auvctl.metrics.divergence`
    (a non-finite error counts as beyond the limit); its parameters and the dict it returns
    are documented there.
    """
    return divergence(t, errors, limit, after)


def _failed(message: str) -> dict:
    return {"total_mae": math.inf, "total_mse": math.inf, "mae": [math.nan] * 5,
            "mse": [math.nan] * 5, "violations": None, "error": message, "path": None,
            "diverged": None, "max_error": math.nan, "diverged_t": None}


def _record(res) -> dict:
    m = res.metrics
    return {"total_mae": m.total_mae, "total_mse": m.total_mse,
            "mae": [m.mae[a] for a in AXES], "mse": [m.mse[a] for a in AXES],
            "violations": {k: v["count"] for k, v in res.violations.items()}, "error": None,
            "path": res.info["path"], **classify(res.t, res.errors)}


def _short(exc: BaseException) -> str:
    return str(exc).split(". ")[0]


def _run_sample(base: Scenario, draws: dict, plan: dict, path: str) -> dict:
    """Run every controller on one sample; small, picklable per-column records."""
    t_begin = time.time()
    scn = sample_scenario(base, draws, plan.get("vary", SOURCES))
    T = plan["startup_time"]
    blend = blend_input(scn, T) if T is not None else None
    lrn = plan["learning"]
    out = {}
    for name, law in plan["laws"]:
        if lrn is not None and lrn["reuse"] == name:
            continue                      # the learning's trial 0 is this run
        try:
            res = simulate(scn, law, ilc=blend, path=path)
        except SimulationError as exc:
            out[name] = _failed(_short(exc))
        else:
            out[name] = _record(res)
    if lrn is not None:
        message = None
        try:                              # scored trials only: no shift after the last one
            trials = run_learning(scn, lrn["law"], lrn["base"], lrn["iterations"], path=path,
                                  startup_time=T, name=lrn["name"], feedforward=False,
                                  offset=blend).trials
        except LearningError as exc:      # the trials done before the failure are kept
            trials, message = exc.result.trials, _short(exc.__cause__ or exc)
        if lrn["reuse"] is not None:
            out[lrn["reuse"]] = _record(trials[0]) if trials else _failed(message)
        for k, col in enumerate(lrn["columns"], start=1):
            out[col.key] = _record(trials[k]) if len(trials) > k else _failed(message)
    return {"draws": draws, "results": out, "span": (t_begin, time.time()),
            "startup_blend": blend_info(scn, T)}


def _plan_laws(plan: dict) -> list:
    """The distinct dynamics laws a plan runs (each builds one loop)."""
    laws = [law for _, law in plan["laws"]]
    if plan["learning"] is not None:
        laws.append(plan["learning"]["base"])
    out = []
    for law in laws:
        if not any(_same_law(law, o) for o in out):
            out.append(law)
    return out


def _same_law(a, b) -> bool:
    return type(a) is type(b) and a.to_dict() == b.to_dict()


def _init_worker(payload: bytes, env: dict, path: str) -> None:
    """Process-pool initializer: same cache and compiler as the parent; build loops once."""
    os.environ.update(env)
    _prebuild(*_base_from_payload(payload), path)


def _prebuild(base: Scenario, plan: dict, path: str) -> None:
    """Build (load) each law's loop now: a one-step run through the public API."""
    tiny = base.replace(duration=base.dt)
    for law in _plan_laws(plan):
        simulate(tiny, law, path=path)


def _task(payload: bytes, path: str, draws: dict) -> dict:
    """One sample on a worker (a local process or a Dask worker)."""
    base, plan = _base_from_payload(payload)
    return _run_sample(base, draws, plan, path)




def _payload(base: Scenario, plan: dict) -> bytes:
    """The study (base scenario and plan: laws, learning law) as sent to workers, once.

    Modules loaded from FILE.py by the CLI (trajectories, disturbances, learning laws) exist
    only in this process: workers cannot import them, so they travel by value (cloudpickle).
    """
    study = (base, plan)
    user_modules = [m for name, m in list(sys.modules.items())
                    if name.startswith((USER_MODULE_PREFIX, LAW_MODULE_PREFIX))]
    first = None
    if not user_modules:
        try:
            data = pickle.dumps(study)
            pickle.loads(data)
            return data
        except Exception as exc:
            first = exc
    try:
        import cloudpickle
    except ImportError:
        cloudpickle = None
    if cloudpickle is not None:
        try:
            for module in user_modules:
                cloudpickle.register_pickle_by_value(module)
            return cloudpickle.dumps(study)
        except Exception as exc:
            first = first or exc
    elif first is None:
        first = "functions from FILE.py need cloudpickle (pip install 'auvctl[dask]')"
    raise FieldError("workers", "> 1", f"the study cannot be sent to worker processes "
                     f"({first}); its trajectory, disturbance or learning law must be defined "
                     "at module level (or be picklable by cloudpickle); otherwise use "
                     "workers=1")


def _warm_cache(base: Scenario, plan: dict, path: str) -> list:
    """Compile every law's loop at once (the compilers run concurrently)."""
    if path == "vm":
        return []
    sources = [loop_source(Loop(base, law, path="vm").step, CHUNK)
               for law in _plan_laws(plan)]
    return [info for _, info in compile_sources(sources, strict=path == "compiled")]


def _identity(base: Scenario, plan: dict, seed: int, path: str) -> dict:
    """What fixes a study's samples (a journal resumes only the same study): the base
    scenario, the laws, the learning, the start-up blend, the seed, the evaluation path and
    the auvctl version. The number of samples is not part of it: sample i is the same in a
    study of any size."""
    lrn = plan["learning"]
    return {"scenario": base.to_dict(),
            "laws": [[name, type(law).__name__, law.to_dict()] for name, law in plan["laws"]],
            "learning": None if lrn is None else {
                "name": lrn["name"], "law": [type(lrn["law"]).__name__, lrn["law"].to_dict()],
                "base": [type(lrn["base"]).__name__, lrn["base"].to_dict()],
                "iterations": lrn["iterations"]},
            "startup_time": plan["startup_time"], "seed": seed, "path": path,
            "auvctl": __version__, **({} if plan["vary"] == SOURCES else
                                      {"vary": list(plan["vary"])})}


def _execute(base, plan, runs, seed, path, workers, client, records, book, done, progress,
             log) -> dict:
    """Run the samples ``records`` lacks (in this process, on a local pool or on Dask),
    filling ``records`` and the journal ``book``; the run's info."""
    draws = _Draws(seed, runs, len(base.disturbance.phase))   # made as they are used

    def _got(rec):
        nonlocal done
        i = rec["draws"]["sample"]
        if records[i] is not None:        # a resubmitted sample that finished twice
            return
        if book is not None:
            book.append(rec)              # on disk before it counts as done
        records[i] = rec
        done += 1
        if progress is not None:
            progress(done, runs)

    info: dict = {"seed_rule": "numpy.random.default_rng([seed, sample])", "path": path,
                  "startup_blend": plan["startup_time"], "resumed": done,
                  "vary": list(plan["vary"])}
    todo = (draws[i] for i in range(runs) if records[i] is None)    # lazy, in sample order
    key = lambda d: d["sample"]  # noqa: E731
    try:
        if client is not None:
            info.update(backend="dask",
                        scheduler=getattr(client, "scheduler_info", dict)().get("address"))
            info.update(workers_mod.run_dask(_task, (_payload(base, plan), path), todo,
                                             client, _got, key=key, log=log))
            return info
        t_warm = time.perf_counter()
        compile_infos = _warm_cache(base, plan, path)
        info.update(backend="local", workers=workers, warm_cache_s=time.perf_counter() - t_warm,
                    compile=[{k: ci.get(k) for k in ("path", "compile_s", "cached", "so")}
                             for ci in compile_infos])
        if workers == 1 or runs - done <= 1:
            for d in todo:
                _got(_run_sample(base, d, plan, path))
            return info
        payload = _payload(base, plan)
        info.update(workers_mod.run_pool(
            _task, (payload, path), todo, min(workers, runs - done), _got, key=key,
            mp_context=_mp_context(), initializer=_init_worker,
            initargs=(payload, _cache_env(), path), log=log))
        return info
    except workers_mod.StudyStopped as exc:
        kept = f", kept in {book.path}" if book is not None else ""
        raise workers_mod.StudyStopped(f"{exc}; {done} of {runs} samples finished{kept}") \
            from None


def _cache_env() -> dict:
    env = {"AUVCTL_CACHE_DIR": str(cache_dir())}
    if os.environ.get("CC"):
        env["CC"] = os.environ["CC"]
    return env


def _mp_context():
    import multiprocessing as mp
    methods = mp.get_all_start_methods()
    return mp.get_context("forkserver" if "forkserver" in methods else "spawn")


# --------------------------------------------------------------------------- result

def _quantile(x: np.ndarray, q: float) -> float:
    """Linear-interpolation quantile that treats +inf (failures) as the largest values."""
    xs = np.sort(np.asarray(x, dtype=float))
    pos = q * (len(xs) - 1)
    lo, hi = int(math.floor(pos)), int(math.ceil(pos))
    w = pos - lo
    if math.isinf(xs[hi]) and (w > 0 or lo == hi):
        return math.inf
    return float(xs[lo] + (xs[hi] - xs[lo]) * w) if w > 0 else float(xs[lo])


def _stats(x: np.ndarray) -> dict:
    return {"median": _quantile(x, 0.5), "p95": _quantile(x, 0.95), "worst": float(np.max(x)),
            "best": float(np.min(x)),
            "mean": float(np.mean(x)) if np.all(np.isfinite(x)) else math.inf}


def column_label(column: str, base: str = PAPER_BASE) -> str:
    """The paper's spelling of a column key (:attr:`auvctl.columns.Column.label`):
    ``"ismc"`` → ``"ISMC"``, ``"larc-1"`` → ``"LARC-1"``."""
    return Column.parse(column, tuple(LEARNING), base).label


def column_run(column: str) -> tuple:
    """(controller, iteration) of a column: ``"larc-2"`` → ("larc", 2), ``"diarc"`` →
    ("diarc", 0)."""
    c = Column.parse(column, tuple(LEARNING))
    return c.controller, c.iteration


# The paper's claimed ranking, by Column: LARC after one trial, DIARC, ISMC.
_RANKED = (Column(next(iter(LEARNING)), 1, PAPER_BASE), Column("diarc"), Column("ismc"))
ORDERING = " < ".join(c.label for c in _RANKED)


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """A Monte Carlo study of several controllers on one scenario family.

    Attributes
    ----------
    controllers : tuple of str
        The columns: dynamics laws by name, and ``"larc-1"`` … ``"larc-k"`` for the learning
        trials of ``"larc"`` (:func:`column_run` maps them back to controller and iteration).
    runs, seed : int
    scenario : Scenario
        The base scenario; samples vary belief, x0 and phases.
    draws : tuple of dict
        Per sample: ``sample``, ``belief_seed``, ``offset`` (m, 3), ``phase`` (rad).
    total_mae, total_mse : dict column -> (runs,) array
        Paper totals (m + degrees, see :mod:`auvctl.metrics`); +inf for a failed run.
    mae, mse : dict column -> (runs, 5) array
        Per axis [x, y, z, theta, psi]; NaN for a failed run.
    violations : dict column -> (runs,) int array
        Number of bounds (pitch, u, v, w, q, r) violated at least once; -1 for a failure.
    failures : dict column -> tuple of (sample, message)
        Runs that stopped with an exception (errors).
    summary : dict column -> {"total_mae": stats, "total_mse": stats, "failed": n,
        "diverged": n, ...}
        stats = median, p95, worst, best, mean (inf when a failure reaches them).
    wins : dict A -> dict B -> float
        Fraction of samples in which A's total MAE is strictly below B's.
    max_error : dict column -> (runs,) array
        max |η_1e| over t ≥ 100 s, m; NaN for a failed run.
    diverged : dict column -> tuple of (sample, first time beyond 5 m (s), max |η_1e| (m))
        Finished runs with |η_1e| > :data:`DIVERGED_M` after :data:`DIVERGED_AFTER`; kept
        apart from ``failures``.
    ordering : dict
        ``{"LARC-1 < DIARC < ISMC": fraction of samples}`` when the study has those three
        columns (total MAE, strict), else empty.
    startup_blend : tuple
        Per sample, the start-up blend's T (s) when it was applied, else None.
    info : dict
        Wall time, workers or scheduler, evaluation path, compile information, the start-up
        blend asked for (``startup_blend``: T or None), the learning configuration.
    """

    controllers: tuple
    runs: int
    seed: int
    scenario: Scenario
    draws: tuple
    total_mae: dict
    total_mse: dict
    mae: dict
    mse: dict
    violations: dict
    failures: dict
    summary: dict
    wins: dict
    max_error: dict = field(default_factory=dict)
    diverged: dict = field(default_factory=dict)
    ordering: dict = field(default_factory=dict)
    startup_blend: tuple = ()
    info: dict = field(default_factory=dict)

    @property
    def columns(self) -> tuple:
        """The columns as :class:`auvctl.columns.Column` (label, key, learning base)."""
        lrn = self.info.get("learning") or {}
        return tuple(Column.parse(c, tuple(LEARNING), lrn.get("base"), lrn.get("method"))
                     for c in self.controllers)

    def __repr__(self) -> str:
        """Short: the study, each column's median total MAE and its failed and diverged
        counts (the samples: :meth:`to_xarray`)."""
        parts = []
        for col in self.columns[:6]:
            s = self.summary.get(col.key) or {}
            med = (s.get("total_mae") or {}).get("median", float("nan"))
            bad = [f"{s[k]} {k}" for k in ("failed", "diverged") if s.get(k)]
            parts.append(f"{col.label} {med:.4g}" + (f" ({', '.join(bad)})" if bad else ""))
        more = f", +{len(self.controllers) - 6} more" if len(self.controllers) > 6 else ""
        return (f"MonteCarloResult({self.runs} samples of {self.scenario.label}, seed "
                f"{self.seed}; median total MAE: {', '.join(parts)}{more}; .to_xarray() for "
                "the samples)")

    def plot(self, kind: str = "montecarlo_box", **kw):
        """Draw the study (:func:`auvctl.plots.montecarlo_box`; ``kind`` "montecarlo_box",
        named as the file; "box" is deprecated)."""
        from . import plots  # presentation, imported only to draw
        return plots.draw("MonteCarloResult", self, kind, **kw)

    def to_xarray(self):
        """The per-sample results as an ``xarray.Dataset`` with dimensions ``sample``,
        ``column`` (the keys; ``label`` beside them) and ``axis``: totals, per-axis MAE/MSE,
        max |η_1e| after 100 s, bounds violated (−1 for an error) and the sample's draws."""
        import xarray as xr
        cols = list(self.controllers)
        stack = lambda d: np.stack([np.asarray(d[c], dtype=float) for c in cols], axis=1)  # noqa: E731
        samples = [d["sample"] for d in self.draws]
        ds = xr.Dataset(
            {"total_mae": (("sample", "column"), stack(self.total_mae)),
             "total_mse": (("sample", "column"), stack(self.total_mse)),
             "mae": (("sample", "column", "axis"), stack(self.mae)),
             "mse": (("sample", "column", "axis"), stack(self.mse)),
             "max_error": (("sample", "column"), stack(self.max_error)),
             "bounds_violated": (("sample", "column"),
                                 np.stack([self.violations[c] for c in cols], axis=1)),
             "belief_seed": (("sample",), np.array([d["belief_seed"] for d in self.draws],
                                                   dtype=np.uint64)),
             "offset": (("sample", "xyz"), np.array([d["offset"] for d in self.draws]))},
            coords={"sample": samples, "column": cols, "axis": list(AXES),
                    "xyz": ["x", "y", "z"], "label": ("column", [c.label for c in self.columns])},
            attrs={"seed": self.seed, "runs": self.runs, "scenario": self.scenario.name,
                   "seed_rule": "numpy.random.default_rng([seed, sample])",
                   "vary": ",".join(self.vary),
                   "vary_note": "draws of a source not varied are recorded but not applied"})
        return ds

    @property
    def vary(self) -> tuple:
        """The sources of spread the samples applied (:data:`SOURCES`; all in 0.4.1)."""
        return tuple(self.info.get("vary") or SOURCES)

    def to_dict(self) -> dict:
        """The study's summary (no per-sample arrays); ``n_samples`` is the sample count."""
        return {"controllers": list(self.controllers), "n_samples": self.runs,
                "seed": self.seed, "scenario": self.scenario.to_dict(),
                "summary": self.summary, "wins": self.wins, "ordering": self.ordering,
                "failures": {c: [list(f) for f in v] for c, v in self.failures.items()},
                "diverged": {c: [list(f) for f in v] for c, v in self.diverged.items()},
                "diverged_rule": f"|eta_1e| > {DIVERGED_M:g} m at any sample with "
                                 f"t >= {DIVERGED_AFTER:g} s",
                "startup_blend": self.info.get("startup_blend"),
                "info": self.info}

    def rows(self) -> list[dict]:
        """One flat dict per sample (the CSV rows); ``<column>_diverged`` is 1, 0 or -1 for a
        failed run, as ``<column>_bounds_violated``."""
        out = []
        for i, d in enumerate(self.draws):
            # what the sample applied: a source not varied is the base scenario's
            off = d["offset"] if "offsets" in self.vary else (0.0, 0.0, 0.0)
            row = {"sample": d["sample"],
                   "belief_seed": d["belief_seed"] if "beliefs" in self.vary else None,
                   "dx": off[0], "dy": off[1], "dz": off[2]}
            phases = d["phase"] if "phases" in self.vary else self.scenario.disturbance.phase
            for k, p in enumerate(phases):
                row[f"phase{k}"] = p
            row["startup_blend"] = self.startup_blend[i] if self.startup_blend else None
            for c in self.controllers:
                row[f"{c}_total_mae"] = self.total_mae[c][i]
                row[f"{c}_total_mse"] = self.total_mse[c][i]
                for j, a in enumerate(AXES):
                    row[f"{c}_mae_{a}"] = self.mae[c][i, j]
                for j, a in enumerate(AXES):
                    row[f"{c}_mse_{a}"] = self.mse[c][i, j]
                row[f"{c}_bounds_violated"] = int(self.violations[c][i])
                row[f"{c}_max_error_m"] = self.max_error[c][i]
                row[f"{c}_diverged"] = self._diverged_flag(c, i)
            out.append(row)
        return out

    def _diverged_flag(self, c: str, i: int) -> int:
        if not math.isfinite(self.total_mae[c][i]):
            return -1
        sample = self.draws[i]["sample"]
        return int(any(s == sample for s, *_ in self.diverged.get(c, ())))

    def run_records(self) -> list[dict]:
        """One entry per sample and column, shaped like every command's ``"runs"``:
        ``controller`` and ``iteration`` (LARC-1 is controller "larc", iteration 1),
        ``metrics`` (None for an error), ``diverged`` (None for an error), ``error``."""
        out = []
        errors = {c: dict(v) for c, v in self.failures.items()}
        for i, d in enumerate(self.draws):
            for c in self.controllers:
                failed = not math.isfinite(self.total_mae[c][i])
                metrics = None if failed else {
                    "mae": dict(zip(AXES, self.mae[c][i].tolist(), strict=True)),
                    "mse": dict(zip(AXES, self.mse[c][i].tolist(), strict=True)),
                    "total_mae": float(self.total_mae[c][i]),
                    "total_mse": float(self.total_mse[c][i])}
                col = next(k for k in self.columns if k.key == c)
                flag = self._diverged_flag(c, i)
                out.append({"controller": col.controller, "iteration": col.iteration,
                            "base": col.base, "method": col.method, "label": col.label,
                            "sample": d["sample"],
                            "case": f"{self.scenario.name}-mc{d['sample']}",
                            "metrics": metrics,
                            "bounds_violated": int(self.violations[c][i]),
                            "diverged": None if flag < 0 else bool(flag),
                            "max_error_m": None if failed else float(self.max_error[c][i]),
                            "error": errors.get(c, {}).get(d["sample"]),
                            "startup_blend": (self.startup_blend[i] if self.startup_blend
                                              else None)})
        return out


def _paper_learning(info: dict) -> bool:
    """The study's learning is the paper's LARC (serial law on DIARC), or there is none."""
    lrn = info.get("learning") or {}
    return not lrn or Column(next(iter(LEARNING)), 1, lrn.get("base"),
                             lrn.get("method")).paper_like


def _ordering(tm: dict) -> dict:
    cols = tuple(c.key for c in _RANKED)
    if not all(c in tm for c in cols):
        return {}
    a, b, c = (tm[k] for k in cols)
    return {ORDERING: float(np.mean((a < b) & (b < c)))}


def _assemble(base, controllers, runs, seed, records, info) -> MonteCarloResult:
    tm = {c: np.array([r["results"][c]["total_mae"] for r in records]) for c in controllers}
    ts = {c: np.array([r["results"][c]["total_mse"] for r in records]) for c in controllers}
    mae = {c: np.array([r["results"][c]["mae"] for r in records], dtype=float).reshape(-1, 5)
           for c in controllers}
    mse = {c: np.array([r["results"][c]["mse"] for r in records], dtype=float).reshape(-1, 5)
           for c in controllers}
    max_err = {c: np.array([r["results"][c]["max_error"] for r in records], dtype=float)
               for c in controllers}
    viol, failures, diverged = {}, {}, {}
    for c in controllers:
        v, f, dv = [], [], []
        for r in records:
            rec = r["results"][c]
            sample = r["draws"]["sample"]
            if rec["error"] is not None:
                v.append(-1)
                f.append((sample, rec["error"]))
            else:
                v.append(sum(1 for n in rec["violations"].values() if n))
                if rec["diverged"]:
                    dv.append((sample, rec["diverged_t"], rec["max_error"]))
        viol[c] = np.array(v, dtype=int)
        failures[c] = tuple(f)
        diverged[c] = tuple(dv)
    summary = {c: {"total_mae": _stats(tm[c]), "total_mse": _stats(ts[c]),
                   "failed": len(failures[c]), "diverged": len(diverged[c]), "runs": runs,
                   "bounds_violated_runs": int(np.sum(viol[c] > 0))} for c in controllers}
    wins = {a: {b: float(np.mean(tm[a] < tm[b])) for b in controllers if b != a}
            for a in controllers}
    paths = sorted({r["results"][c]["path"] for r in records for c in controllers
                    if r["results"][c]["path"]})
    info = {**info, "paths": paths}
    return MonteCarloResult(controllers=tuple(controllers), runs=runs, seed=seed,
                            scenario=base, draws=tuple(r["draws"] for r in records),
                            total_mae=tm, total_mse=ts, mae=mae, mse=mse, violations=viol,
                            failures=failures, summary=summary, wins=wins, max_error=max_err,
                            diverged=diverged,
                            ordering=_ordering(tm) if _paper_learning(info) else {},
                            startup_blend=tuple(r["startup_blend"] for r in records),
                            info=info)


# --------------------------------------------------------------------------- driver

def run_montecarlo(base: Scenario, controllers=("ismc", "diarc", *LEARNING), runs: int = 100,
                   seed: int = 0, workers: int = 1, scheduler=None, progress=None,
                   path: str = "auto", startup_blend: bool = True,
                   startup_time: float = STARTUP_TIME, iterations: int = 2,
                   law: LearningLaw | str | None = None, larc_base="diarc",
                   ilc: LearningLaw | None = None, journal=None, resume: bool = False,
                   log=None, vary=SOURCES) -> MonteCarloResult:
    """Run ``controllers`` on ``runs`` random samples of ``base``.

    Parameters
    ----------
    base : Scenario
        The family: trajectory, disturbance model, true parameters, base x0, dt, duration,
        limits, kinematics gains. Its belief and disturbance phases are replaced per sample.
        The run must reach t = 100 s (the metrics window starts there).
    controllers : sequence of str or DynamicsLaw, or a comma-separated str
        Names from :data:`auvctl.controllers.REGISTRY`, configured laws, and ``"larc"``
        (learning with ``law`` on ``larc_base``; columns ``"larc-1"`` …
        ``"larc-<iterations>"``).
        Default ISMC, DIARC and LARC.
    runs : int
        Number of samples N ≥ 1.
    seed : int
        Study seed S ≥ 0; sample i uses ``numpy.random.default_rng([S, i])``.
    workers : int
        Local worker processes (1 runs in this process). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Dask scheduler address ("tcp://HOST:PORT") or a connected Client; the workers need
        auvctl installed (they compile or load the loop in their own cache).
    progress : callable(done, total), optional
        Called as samples complete.
    path : {"auto", "compiled", "vm"}
        Evaluation path of every run (see :func:`auvctl.simulator.simulate`).
    startup_blend : bool
        Start every run of every controller through the start-up blend of
        :mod:`auvctl.startup` (default True; never applied to a paper case's start).
    startup_time : float
        The blend's duration T, s (default 30).
    iterations : int
        Learning trials of ``"larc"`` (default 2: LARC-1 and LARC-2).
    law : LearningLaw or str, optional
        The learning law of ``"larc"``: a configured law or a registered name (default the
        paper's :class:`auvctl.learning.SerialILC`).
    larc_base : str or DynamicsLaw
        The base law of ``"larc"`` (default DIARC, the paper's LARC). When the same law is
        also a column, that column's run is the learning's trial 0.
    ilc : LearningLaw, optional
        Deprecated spelling of ``law`` (0.2).
    vary : str or sequence of str
        The sources of spread a sample varies (:data:`SOURCES`, default all three):
        ``"beliefs"`` (the controller's belief), ``"offsets"`` (the start), ``"phases"`` (the
        disturbance phases). The others stay the base scenario's. Recorded in ``info["vary"]``
        and in the study's identity.
    journal : str or Path, optional
        A study journal (:mod:`auvctl.journal`): each finished sample is appended to it, on
        disk before it counts as done, so a stopped study keeps its work.
    resume : bool
        With ``journal``: take the samples already in it (the journal must be of the same
        study: scenario, laws, learning, blend, seed, path, auvctl version) and run only the
        others. The result is the one of an uninterrupted study.
    log : callable(str), optional
        Receives a line when a lost worker's samples are resubmitted.

    Returns
    -------
    MonteCarloResult
        Identical for any ``workers`` or scheduler given the same arguments on one machine,
        and after ``resume``.

    Raises
    ------
    StudyStopped
        Workers were lost more often than :data:`auvctl.workers.MAX_ATTEMPTS` on one sample,
        a Dask cluster had no worker for :data:`auvctl.workers.WORKERLESS_WAIT` s, or its
        scheduler was lost; the message counts the samples finished (kept in ``journal``).
    """
    if not isinstance(base, Scenario):
        raise FieldError("base", type(base).__name__, "must be a Scenario", "run_montecarlo")
    if isinstance(controllers, str):
        controllers = tuple(c.strip() for c in controllers.split(","))
    if not controllers:
        raise FieldError("controller", controllers, "must name at least one controller")
    controllers = tuple(c.lower() if isinstance(c, str) else c for c in controllers)
    learning = [c for c in controllers if isinstance(c, str) and c in LEARNING]
    laws = tuple((c.name, c) for c in (ctrl_mod.make(c) for c in controllers
                                       if c not in learning))
    names = [n for n, _ in laws]
    if len(set(names)) != len(names) or len(learning) > 1:
        raise FieldError("controller", ",".join(str(getattr(c, "name", c))
                                                for c in controllers),
                         "controllers must not repeat")
    runs = check_int(runs, "runs", minimum=1)
    seed = check_int(seed, "seed", minimum=0)
    workers = check_int(workers, "workers", minimum=1)
    if path not in PATHS:
        raise FieldError("sim_path", path, f"allowed: {', '.join(PATHS)}")
    T = None
    if check_bool(startup_blend, "startup_blend"):
        T = check_number(startup_time, "startup_time", positive=True)
    if ilc is not None:
        _deprecations.warn_name("run_montecarlo(ilc=...)")
        if law is not None:
            raise FieldError("ilc", ilc, "give the learning law as law= only")
        law = ilc
    lrn = None
    if learning:
        iterations = check_int(iterations, "iterations", minimum=1)
        cfg = make_law("serial" if law is None else law)
        cfg.validate_for(base.dt)
        base_law = ctrl_mod.make(larc_base.lower() if isinstance(larc_base, str) else larc_base)
        reuse = next((n for n, law_ in laws if _same_law(law_, base_law)), None)
        cols = [Column(learning[0], k, base_law.name, cfg.name or type(cfg).__name__)
                for k in range(1, iterations + 1)]
        lrn = {"name": learning[0], "law": cfg, "base": base_law, "iterations": iterations,
               "reuse": reuse, "columns": cols}
    if (base.n_steps - 1) * base.dt < T_START:
        raise FieldError("duration", base.duration, f"too short: the metrics average from "
                         f"t = {T_START:.0f} s, so the duration must exceed {T_START:.0f} s",
                         "Scenario")
    if scheduler is not None and isinstance(scheduler, str) and "://" not in scheduler:
        raise FieldError("scheduler", scheduler, "must be an address like 'tcp://HOST:PORT'")
    if progress is not None and not callable(progress):
        raise FieldError("progress", progress, "must be callable(done, total) or None")
    if log is not None and not callable(log):
        raise FieldError("log", log, "must be callable(str) or None")
    resume = check_bool(resume, "resume")
    if resume and journal is None:
        raise FieldError("resume", resume, "needs journal= (the file of the study to resume)")

    plan = {"laws": laws, "learning": lrn, "startup_time": T, "vary": check_vary(vary)}
    columns = []
    for c in controllers:
        if c in learning:
            columns += [col.key for col in lrn["columns"]]
        else:
            columns.append(ctrl_mod.make(c).name)
    records: list = [None] * runs
    done = 0
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = scheduler
        if scheduler is not None:
            stack.enter_context(workers_mod.quiet_dask())
        if isinstance(scheduler, str):     # reached now: a bad address writes nothing
            client = workers_mod.connect(scheduler)
            stack.callback(workers_mod.disconnect, client)
        book = None
        if journal is not None:
            book = stack.enter_context(Journal(journal, _identity(base, plan, seed, path),
                                               resume=resume))
            for i, rec in book.records.items():
                if i < runs:
                    records[i] = rec
                    done += 1
            if done and progress is not None:
                progress(done, runs)
        info = _execute(base, plan, runs, seed, path, workers, client, records, book, done,
                        progress, log)
        info["learning"] = None if lrn is None else {
            "base": lrn["base"].name, "iterations": lrn["iterations"],
            "method": lrn["law"].name or type(lrn["law"]).__name__,
            "ilc": lrn["law"].to_dict(), "trial0_is": lrn["reuse"]}
    info["wall_s"] = time.perf_counter() - t0
    info["samples_per_s"] = runs / info["wall_s"]
    # time from the first sample's start to the last one's end (excludes pool start-up)
    info["compute_span_s"] = (max(r["span"][1] for r in records)
                              - min(r["span"][0] for r in records))
    return _assemble(base, columns, runs, seed, records, info)
