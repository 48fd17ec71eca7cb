"""Requests bounded up front: the steps, memory and time a run or a study will take, estimated
before anything is simulated, and the refusal of what cannot fit this machine's memory.

The per-step and per-sample figures are measured (2-core Linux machine, compiled loop, the
helical case at dt = 0.01 s)::

    # memory kept per simulated step of a learning run (tracemalloc peak / steps), and
    # seconds per step on the compiled path and on CasADi's VM
    python -c "...RunSpec(controller=('larc',), duration=200, iterations=2)... learn(...)"
    # memory kept per Monte Carlo sample in the result (runs 24 vs 4, one column)
    python -c "...run_montecarlo(scenario, ['ismc'], runs=24)..."

gave ≈ 455 B per kept step (peak), 1.7 µs per step compiled, 13 µs on the VM and ≈ 940 B per
sample of a one-column study; the process itself holds 131 MB (RSS) once a loop has run. A
learning trial whose series is not kept (``learn(keep_trials=...)``) leaves its metrics,
violations and info: ≈ 6.1 kB each (tracemalloc, 220 vs 20 trials with ``keep_trials=2``).
The constants below round these up: an estimate errs towards refusing a little early, never
towards exhausting the machine.

This module imports nothing of auvctl but :mod:`auvctl.errors`.
"""

from __future__ import annotations

import math
import os

from .errors import FieldError

__all__ = ["BYTES_PER_STEP", "BYTES_PER_RECORD", "BASE_BYTES", "SECONDS_PER_STEP",
           "BYTES_PER_SAMPLE", "BYTES_PER_SAMPLE_COLUMN", "PLAN_SECONDS", "Estimate",
           "machine_memory", "estimate_runs", "estimate_study", "check_fits", "format_bytes",
           "format_seconds", "format_count"]

BYTES_PER_STEP = 480            # memory kept per simulated step (state, errors, inputs, logs)
BYTES_PER_RECORD = 8_000        # a run's metrics-only record (a learning trial not kept)
BASE_BYTES = 150_000_000        # the process itself once a loop ran (RSS measured: 131 MB)
SECONDS_PER_STEP = {"compiled": 2.0e-6, "vm": 1.5e-5}    # per step of one run
BYTES_PER_SAMPLE = 600           # one Monte Carlo sample's draws and bookkeeping
BYTES_PER_SAMPLE_COLUMN = 500    # ... and its metrics per column
PLAN_SECONDS = 10.0              # a plan line is printed before runs estimated longer than this


class Estimate:
    """What a request needs: ``steps`` simulated, ``bytes`` of memory, ``seconds`` of wall
    time (on ``workers`` processes)."""

    def __init__(self, steps: int, bytes_: int, seconds: float) -> None:
        self.steps, self.bytes, self.seconds = int(steps), int(bytes_), float(seconds)

    def __repr__(self) -> str:
        return f"Estimate(steps={self.steps}, bytes={self.bytes}, seconds={self.seconds:.3g})"

    def plan(self) -> str:
        """``10^8 steps, ≈ 2 min, ≈ 170 MB``."""
        return (f"{format_count(self.steps)} steps, ≈ {format_seconds(self.seconds)}, "
                f"≈ {format_bytes(self.bytes)}")

    @property
    def long(self) -> bool:
        """Whether the run is long enough for a plan line (≥ :data:`PLAN_SECONDS`)."""
        return self.seconds >= PLAN_SECONDS


def machine_memory() -> int:
    """This machine's physical memory in bytes (psutil if installed, else os.sysconf, else
    /proc/meminfo; 0 when none answers)."""
    try:
        import psutil
        return int(psutil.virtual_memory().total)
    except Exception:  # noqa: BLE001 - psutil missing or failing: the next source
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        pass
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _seconds_per_step(path: str) -> float:
    return SECONDS_PER_STEP["vm" if path == "vm" else "compiled"]


def estimate_runs(n_steps: int, runs: int, path: str = "auto",
                  every: int | None = 1, kept: int | None = None) -> Estimate:
    """``runs`` simulations of ``n_steps`` steps each, of which ``kept`` (default all) stay
    in memory at every ``every``-th sample (``simulate``: every controller's run and the
    learning trials :func:`auvctl.learn` keeps, at the stored rate; the others leave a
    record of their metrics) plus the one running at full rate. Time follows ``runs``;
    memory follows ``kept``."""
    runs = int(runs)
    kept = runs if kept is None else min(runs, int(kept))
    steps = int(n_steps) * runs
    held = kept * -(-int(n_steps) // max(1, int(every or 1))) + int(n_steps)
    mem = BASE_BYTES + held * BYTES_PER_STEP + (runs - kept) * BYTES_PER_RECORD
    return Estimate(steps, mem, steps * _seconds_per_step(path))


def estimate_study(n_steps: int, samples: int, runs_per_sample: int, columns: int,
                   workers: int = 1, path: str = "auto") -> Estimate:
    """A Monte Carlo study: ``samples`` samples of ``runs_per_sample`` simulations each, on
    ``workers`` processes; memory is the result's (each sample's draws and metrics per
    column) plus one sample's runs per worker."""
    steps = int(n_steps) * int(samples) * int(runs_per_sample)
    mem = (BASE_BYTES + int(samples) * (BYTES_PER_SAMPLE + BYTES_PER_SAMPLE_COLUMN * int(columns))
           + int(workers) * int(n_steps) * BYTES_PER_STEP)
    return Estimate(steps, mem, steps * _seconds_per_step(path) / max(1, int(workers)))


def check_fits(est: Estimate, field: str, value, memory: int | None = None) -> None:
    """Raise :class:`FieldError` on ``field`` when ``est`` needs more memory than this machine
    has (``memory`` bytes, default :func:`machine_memory`; 0 = unknown, never refused)."""
    limit = machine_memory() if memory is None else int(memory)
    if limit and est.bytes > limit:
        raise FieldError(field, value, f"too large: {format_count(est.steps)} steps, ≈ "
                         f"{format_seconds(est.seconds)}, needs ≈ {format_bytes(est.bytes)} "
                         f"of memory, this machine has {format_bytes(limit)}")


def format_bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            v = n / size
            return f"{v:.0f} {unit}" if v >= 10 else f"{v:.1f} {unit}"
    return f"{int(n)} B"


def format_seconds(s: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            v = s / size
            return f"{v:.0f} {unit}" if v >= 10 else f"{v:.1f} {unit}"
    return f"{s:.0f} s" if s >= 1 else "< 1 s"


def format_count(n: int) -> str:
    """``100000000`` → ``1e8``, ``250000`` → ``2.5e5``, small numbers as they are."""
    if n < 10_000:
        return str(n)
    k = int(math.floor(math.log10(n)))
    m = n / 10 ** k
    return f"1e{k}" if round(m, 1) == 1.0 else f"{m:.1f}e{k}"
