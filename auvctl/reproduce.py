"""The paper's four cases (Tables 1–4) run under the frozen protocol.

Each case is ``Scenario.paper(trajectory, disturbance)`` with the paper's initial state and
parameter deviations, 1000 s at dt = 0.01 s, run for every requested controller with the
shared kinematics gains, DIARC's paper gains and ISMC's gain rule (docs/protocol.md).

Stored rate. Every run's metrics, bound violations and saturation fractions come from every
sample (dt = 0.01 s); the stored time series may be kept every ``log_every``-th sample
(:data:`LOG_EVERY` = 25, i.e. 0.25 s, in ``auvctl reproduce``; ``--full`` keeps every sample).
Learning always updates from the full-rate errors of each trial; only what is kept of a trial
after its update is decimated.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
import sys
from dataclasses import dataclass

import numpy as np

from .errors import FieldError
from .learning import ILCResult, LearningLaw, learn
from .paper import CASES
from .scenarios import Scenario
from .simulator import decimate, simulate
from .spec import LEARNING as _LEARNING

__all__ = ["run_cases", "iter_cases", "learn_stored", "decimate", "release_memory",
           "CaseRun", "LEARNING", "PAPER_ITERATIONS", "LOG_EVERY"]

LEARNING = next(iter(_LEARNING))      # the run specification's learning controller ("larc")
PAPER_ITERATIONS = 2          # Table 4 reports LARC after one and after two learning trials
LOG_EVERY = 25                # stored rate of auvctl reproduce: every 25th sample (0.25 s)


def release_memory() -> None:
    """Return freed heap memory to the operating system (glibc ``malloc_trim``; a no-op
    elsewhere). After a full-rate trial is freed, glibc keeps its pages (its mmap threshold
    has grown past the chunk buffers), so without this the resident size of a study grows by
    a full-rate run per case."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.malloc_trim(0)
    except (OSError, AttributeError):
        pass


def learn_stored(scenario: Scenario, iterations: int = PAPER_ITERATIONS, base="diarc",
                 ilc: LearningLaw | str | None = None, log_every: int = 1, progress=None,
                 name: str = LEARNING, path: str = "auto",
                 keep_feedforward: bool = True) -> ILCResult:
    """:func:`auvctl.learning.learn` with its trials stored every ``log_every``-th sample, and the
    heap returned to the system after each trial (:func:`release_memory`).

    The update U_{j+1} = Q[U_j + L·E_j] (Eq. 4) uses every sample of each trial. The learned
    shift for the next trial (``feedforward``) is kept at full rate (to resume from) unless
    ``keep_feedforward`` is False; then it is decimated like the trials too
    (``info["feedforward_every"]``), and cannot be resumed from.
    """
    def released(done, total):
        release_memory()
        if progress is not None:
            progress(done, total)

    res = learn(scenario, iterations, base=base, method=ilc, path=path, progress=released,
                name=name, log_every=log_every)
    ff_every = 1 if keep_feedforward else int(log_every)
    return dataclasses.replace(
        res, feedforward=np.ascontiguousarray(res.feedforward[::ff_every]),
        info={**res.info, "feedforward_every": ff_every})


@dataclass
class CaseRun:
    """One case's runs: ``results`` in order (learning trials 0..k named "larc"), and the
    learning run (its curve and learned signals) when "larc" was among the controllers."""

    scenario: Scenario
    results: list
    learning: ILCResult | None = None


def iter_cases(controllers=("ismc", "diarc", LEARNING), cases=tuple(CASES),
               duration: float = 1000.0, progress=None, iterations: int = PAPER_ITERATIONS,
               ilc: LearningLaw | str | None = None, base="diarc", log_every: int = 1):
    """Yield a :class:`CaseRun` per case, one case at a time (so a caller can write and drop
    each case before the next runs). Arguments as :func:`run_cases`."""
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise FieldError("cases", ",".join(unknown), f"unknown; allowed: {', '.join(CASES)}")
    for name in cases:
        traj, dist, _ = CASES[name]
        sc = Scenario.paper(traj, disturbance=dist, duration=duration)
        results, learning = [], None
        for law in controllers:
            label = f"{getattr(law, 'name', law)} on {sc.name}"
            cb = None if progress is None else (lambda d, n, lb=label: progress(lb, d, n))
            if isinstance(law, str) and law in _LEARNING:
                learning = learn_stored(sc, iterations, base=base, ilc=ilc,
                                        log_every=log_every, progress=cb, name=LEARNING,
                                        keep_feedforward=log_every == 1)
                results += learning.trials
            else:
                results.append(simulate(sc, law, progress=cb, log_every=log_every))
        yield CaseRun(sc, results, learning)
        del results, learning
        release_memory()


def run_cases(controllers=("ismc", "diarc", LEARNING), cases=tuple(CASES),
              duration: float = 1000.0, progress=None, iterations: int = PAPER_ITERATIONS,
              ilc: LearningLaw | str | None = None, base="diarc", log_every: int = 1) -> list:
    """Simulate ``controllers`` on each named case (``"helical-d1"`` …).

    Parameters
    ----------
    controllers : sequence of str or DynamicsLaw
        Dynamics laws, and ``"larc"``: serial learning on ``base`` over ``iterations``
        learning trials (its results are trials 0..iterations, named "larc").
    cases : sequence of str
        Names from :data:`auvctl.paper.CASES`.
    duration : float
        Seconds (the paper: 1000).
    progress : callable(label, done, total), optional
        Called after each chunk of each run (each trial for "larc"); ``label`` is
        "<controller> on <case>".
    iterations, ilc, base
        The learning trials, the learning law (default :class:`auvctl.learning.SerialILC`) and
        the base law of "larc".
    log_every : int
        Stored rate of the time series (metrics always from every sample).

    Returns
    -------
    list of (Scenario, list of SimResult)
    """
    return [(c.scenario, c.results) for c in
            iter_cases(controllers, cases, duration, progress, iterations, ilc, base,
                       log_every)]
