"""The paper's four cases (Tables 1–4) run under the frozen protocol.

Each case is ``Scenario.paper(trajectory, disturbance)`` with the paper's initial state and
parameter deviations, 1000 s at dt = 0.01 s, run for every requested controller with the
shared kinematics gains, DIARC's paper gains and ISMC's gain rule (docs/protocol.md).
"""

from __future__ import annotations

from .ilc import SerialILC, learn
from .paper import CASES
from .scenarios import Scenario
from .simulator import simulate

LEARNING = "larc"
PAPER_ITERATIONS = 2          # Table 4 reports LARC after one and after two learning trials


def run_cases(controllers=("ismc", "diarc", LEARNING), cases=tuple(CASES),
              duration: float = 1000.0, progress=None, iterations: int = PAPER_ITERATIONS,
              ilc: SerialILC | None = None, base="diarc") -> list:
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
        The learning trials, the learning law (default :class:`auvctl.ilc.SerialILC`) and
        the base law of "larc".

    Returns
    -------
    list of (Scenario, list of SimResult)
    """
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise ValueError(f"cases: {unknown}: unknown; allowed: {', '.join(CASES)}")
    out = []
    for name in cases:
        traj, dist, _ = CASES[name]
        sc = Scenario.paper(traj, disturbance=dist, duration=duration)
        results = []
        for law in controllers:
            label = f"{getattr(law, 'name', law)} on {sc.name}"
            cb = None if progress is None else (lambda d, n, lb=label: progress(lb, d, n))
            if law == LEARNING:
                results += learn(sc, iterations, base=base, ilc=ilc, progress=cb,
                                 name=LEARNING).trials
            else:
                results.append(simulate(sc, law, progress=cb))
        out.append((sc, results))
    return out
