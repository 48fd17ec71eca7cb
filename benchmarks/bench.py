"""Speed and scale measurements of auvctl: not timed tests, numbers to report.

Usage: ``python benchmarks/bench.py [--json] [--quick] [--memory]`` (or ``auvctl bench``
from a source checkout).

What is measured, on the helical dive under Disturbance 1 (the paper's case 2):

* one 1000-s run (dt = 0.01 s, 100 000 steps) of ISMC and DIARC, compiled and on CasADi's
  VM, with the compile time (cold cache) and the load time (warm cache) apart;
* the floor: the same generated step function called from a plain C ``main`` loop that feeds
  z back (no Python, no chunking), compiled with the same flags;
* Monte Carlo throughput (ISMC + DIARC per sample) on 1, 2 and all cores, and a 100-sample
  study with a cold compile cache;
* peak RSS of a fresh interpreter doing one 1000-s run (``ru_maxrss``, interpreter included);
* peak memory against simulated time (10³, 10⁴, 10⁵ s of DIARC at dt = 0.01 s, one fresh
  interpreter each) at full rate and with the stored series decimated (``log_every``);
  ``--memory`` runs only this;
* a plain per-step numpy RK4 loop of the same plant (an independent transcription of
  Eqs. 1–2 below, not the library's model) under a simple PD-like law, as the
  "what it would cost without CasADi" reference.

Every timing is the minimum over repeats (``--quick`` does fewer and shorter ones). The
measurements run in a temporary compile cache, so the user's cache is neither used nor
touched.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGETS = {
    "diarc_compiled_run_s": 0.2,          # one 1000-s DIARC run, compile excluded
    "per_step_vs_floor": 3.0,             # compiled per-step time / C floor
    "mc_speedup_2_cores": 1.7,            # 2 workers against 1
    "mc100_cold_s": 60.0,                 # 100 samples of ISMC + DIARC, cold cache
    "peak_rss_mb": 200.0,
}


@contextlib.contextmanager
def _env(**values):
    old = {k: os.environ.get(k) for k in values}
    os.environ.update({k: str(v) for k, v in values.items()})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _case(duration: float = 1000.0):
    from auvctl.scenarios import Scenario
    return Scenario.paper("helical", 1, duration=duration)


def _min_time(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# --------------------------------------------------------------------------- single runs

def bench_single(controller: str, quick: bool) -> dict:
    """Compile (cold), load (warm), compiled and VM wall times of one 1000-s run."""
    from auvctl import controllers as ctrl_mod
    from auvctl.simulator import Loop, simulate
    scn = _case()
    n = scn.n_steps
    law = ctrl_mod.make(controller)
    t0 = time.perf_counter()
    cold = Loop(scn, law, path="compiled")
    cold_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = Loop(scn, law, path="compiled")
    warm_s = time.perf_counter() - t0
    run_s = _min_time(lambda: warm.run(scn), 3 if quick else 7)
    simulate(scn, law, path="compiled")          # builds simulate's cached loop
    sim_s = _min_time(lambda: simulate(scn, law, path="compiled"), 1 if quick else 3)
    mapaccum = _mapaccum_chunk_run(warm, scn, 2 if quick else 3)
    vm = Loop(scn, law, path="vm")
    if quick:                                    # 100 s on the VM, scaled to 1000 s
        short = _case(100.0)
        vm_s = _min_time(lambda: vm.run(short), 1) * n / short.n_steps
    else:
        vm_s = _min_time(lambda: vm.run(scn), 1)
    return {
        "controller": controller, "steps": n, "step_instructions": warm.step.n_instructions(),
        "state_size": warm.step.size1_in(0),
        "compile_s": cold.compile_info["compile_s"],
        "cold_build_s": cold_s, "warm_build_s": warm_s,
        "compiled_run_s": run_s, "compiled_simulate_s": sim_s,
        "compiled_steps_per_s": n / run_s, "compiled_ns_per_step": 1e9 * run_s / n,
        "vm_run_s": vm_s, "vm_extrapolated": quick, "vm_steps_per_s": n / vm_s,
        "speedup_vs_vm": vm_s / run_s, "so": cold.compile_info["so"],
        "mapaccum_chunk": mapaccum,
        "flags": cold.compile_info["flags"], "cc": cold.compile_info["cc"],
        "_loop": warm,
    }


def _mapaccum_chunk_run(loop, scn, repeats: int) -> dict:
    """For the record: the mapaccum chunk (simulator.build_chunk) compiled by
    compile_function and driven the same way, instead of the loop kernel."""
    from auvctl.compiled import BufferedFunction, compile_function
    from auvctl.simulator import CHUNK, N_ILC, build_chunk, world_vector
    fn, info = compile_function(build_chunk(loop.step, CHUNK), strict=True)
    n, n_log = scn.n_steps, loop.step.size1_out(1)
    world = world_vector(scn)
    z0 = np.concatenate([scn.x0, np.zeros(3), loop.law.initial_state(scn.belief)])
    t = np.arange(n) * scn.dt
    ilc = np.zeros((n, N_ILC))
    log = np.empty((n, n_log))

    def run():
        call = BufferedFunction(fn)
        z, z_end = z0.copy(), np.empty_like(z0)
        for k in range(0, n - n % CHUNK, CHUNK):
            call((z, t[k:k + CHUNK], ilc[k:k + CHUNK], world), (z_end, log[k:k + CHUNK]))
            z, z_end = z_end, z

    best = _min_time(run, repeats)
    return {"compile_s": info["compile_s"], "run_s": best, "ns_per_step": 1e9 * best / n}


# --------------------------------------------------------------------------- C floor

_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static const casadi_real Z0[] = {%(z0)s};
static const casadi_real WORLD[] = {%(world)s};

int main(void) {
  enum { NZ = %(nz)d, NL = %(nl)d, N = %(n)d, NILC = %(nilc)d };
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  %(fn)s_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real **arg = malloc(sizeof(casadi_real *) * (sz_arg > 4 ? sz_arg : 4));
  casadi_real **res = malloc(sizeof(casadi_real *) * (sz_res > 2 ? sz_res : 2));
  casadi_int *iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real *w = malloc(sizeof(casadi_real) * (sz_w + 1));
  casadi_real *log = malloc(sizeof(casadi_real) * (size_t)NL * N);
  casadi_real z[NZ], zn[NZ], ilc[NILC], t;
  memcpy(z, Z0, sizeof z);
  memset(ilc, 0, sizeof ilc);
  struct timespec a, b;
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (long k = 0; k < N; ++k) {
    t = k * %(dt)r;
    arg[0] = z; arg[1] = &t; arg[2] = ilc; arg[3] = WORLD;
    res[0] = zn; res[1] = log + (size_t)NL * k;
    if (%(fn)s(arg, res, iw, w, 0)) return 1;
    memcpy(z, zn, sizeof z);
  }
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%%.9f", (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec));
  for (int i = 0; i < 10; ++i) printf(" %%.17g", log[(size_t)NL * (N - 1) + i]);
  printf("\n");
  return 0;
}
"""


def bench_floor(loop, scn, reference_log_last, repeats: int, folder: Path) -> dict:
    """The generated step in a plain C loop; checks it reproduces the compiled run."""
    import casadi as ca

    from auvctl.compiled import FLAGS, compiler
    from auvctl.simulator import N_ILC, world_vector
    cc = compiler()
    if cc is None:
        return {"error": "no C compiler"}
    step = loop.step
    cg = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False})
    cg.add(step)
    z0 = np.concatenate([scn.x0, np.zeros(3), loop.law.initial_state(scn.belief)])
    src = cg.dump() + _DRIVER % {
        "z0": ", ".join(repr(float(v)) for v in z0),
        "world": ", ".join(repr(float(v)) for v in world_vector(scn)),
        "nz": z0.size, "nl": step.size1_out(1), "n": scn.n_steps, "nilc": N_ILC,
        "dt": float(scn.dt), "fn": step.name()}
    c_path = folder / f"floor_{loop.law.name}.c"
    exe = folder / f"floor_{loop.law.name}"
    c_path.write_text(src)
    flags = ["-O3", *[f for f in FLAGS if f not in ("-shared", "-fPIC")]]
    t0 = time.perf_counter()
    subprocess.run([*cc, *flags, str(c_path), "-o", str(exe), "-lm"], check=True,
                   capture_output=True)
    compile_s = time.perf_counter() - t0
    best, last = math.inf, None
    for _ in range(repeats):
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
        best = min(best, float(out[0]))
        last = np.array([float(v) for v in out[1:11]])
    n = scn.n_steps
    return {"floor_s": best, "floor_ns_per_step": 1e9 * best / n, "floor_steps_per_s": n / best,
            "floor_compile_s": compile_s, "flags": " ".join(flags),
            "same_result_as_compiled_loop": bool(np.array_equal(last, reference_log_last))}


# --------------------------------------------------------------------------- numpy reference

def _numpy_plant(p):
    """Independent numpy transcription of Eqs. 1–2 with Disturbance 1 (Eq. 34)."""
    m11, m22, m33, m55, m66 = p["m11"], p["m22"], p["m33"], p["m55"], p["m66"]

    def f(t, s, tau):
        _, _, _, th, ps, u, v, w, q, r = s
        c3, s3 = math.cos(0.3 * t), math.sin(0.3 * t)
        c1, s1 = math.cos(0.1 * t), math.sin(0.1 * t)
        D = (20 * s3 + 2 * c1 + 20 * u * u + 2, 15 * s3 + 1.5 * c1 + 15 * v * v + 1.5,
             15 * s3 + 1.5 * c1 + 15 * w * w + 1.5, 30 * c3 + 6 * s1 + 30 * q * q + 6,
             30 * c3 + 6 * s1 + 30 * r * r + 6)
        cth, sth, cps, sps = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
        return np.array([
            u * cps * cth - v * sps + w * cps * sth,                       # Eq. 1
            u * sps * cth + v * cps + w * sps * sth,
            -u * sth + w * cth,
            q,
            r / cth,
            (m22 * v * r - m33 * w * q - p["Xu"] * u - p["Xuu"] * u * abs(u)   # Eq. 2
             + tau[0] + D[0]) / m11,
            (-m11 * u * r - p["Yv"] * v - p["Yvv"] * v * abs(v) + D[1]) / m22,
            (m11 * u * q - p["Zw"] * w - p["Zww"] * w * abs(w) + D[2]) / m33,
            ((m33 - m11) * u * w - p["Mq"] * q - p["Mqq"] * q * abs(q)
             - p["restoring"] * sth + tau[1] + D[3]) / m55,
            ((m11 - m22) * u * v - p["Nr"] * r - p["Nrr"] * r * abs(r) + tau[2] + D[4]) / m66,
        ])
    return f


def bench_numpy(n_steps: int) -> dict:
    """A per-step Python/numpy RK4 loop of the plant under a PD-like law (helical dive)."""
    from auvctl.params import AUVParams
    p = AUVParams.nominal().to_dict()
    f = _numpy_plant(p)
    dt = 0.01
    s = np.array([2.0, -2.0, 5.5, 0, 0, 0.01, 0, 0, 0, 0])
    c = 0.01 * math.pi

    def law(t, s):
        x, y, z, th, ps, u = s[:6]
        q, r = s[8], s[9]
        xd, yd, zd = 50 * math.sin(c * t), -50 * math.cos(c * t) + 50, 0.1 * t + 5
        tau1 = p["Xu"] * u + p["Xuu"] * u * abs(u) + 300 * (1.5 - u)
        th_ref = min(max(0.05 * (z - zd), -0.3), 0.3)
        psi_ref = math.atan2(yd + 5 * math.sin(c * t + 0.1) - y, xd - x)
        e_psi = (psi_ref - ps + math.pi) % (2 * math.pi) - math.pi
        return (min(max(tau1, 0), 800), min(max(200 * (th_ref - th) - 100 * q, -200), 200),
                min(max(100 * e_psi - 80 * r, -200), 200))

    log = np.empty((n_steps, 13))
    t0 = time.perf_counter()
    for k in range(n_steps):
        t = k * dt
        tau = law(t, s)
        log[k, :10] = s
        log[k, 10:] = tau
        k1 = f(t, s, tau)
        k2 = f(t + dt / 2, s + dt / 2 * k1, tau)
        k3 = f(t + dt / 2, s + dt / 2 * k2, tau)
        k4 = f(t + dt, s + dt * k3, tau)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    wall = time.perf_counter() - t0
    return {"steps": n_steps, "numpy_s": wall, "numpy_us_per_step": 1e6 * wall / n_steps,
            "numpy_1000s_run_s": wall * 100_000 / n_steps, "finite": bool(np.isfinite(log).all())}


# --------------------------------------------------------------------------- Monte Carlo

def bench_mc(runs: int, worker_counts, duration: float = 1000.0) -> dict:
    from auvctl.montecarlo import run_montecarlo
    base = _case(duration)
    out = {}
    for k in worker_counts:
        res = run_montecarlo(base, ("ismc", "diarc"), runs=runs, seed=1, workers=k)
        out[k] = {"runs": runs, "wall_s": res.info["wall_s"],
                  "compute_span_s": res.info["compute_span_s"],
                  "samples_per_s": runs / res.info["wall_s"],
                  "steady_samples_per_s": runs / res.info["compute_span_s"],
                  "median_total_mae": {c: res.summary[c]["total_mae"]["median"]
                                       for c in res.controllers}}
    return out


def bench_mc100_cold(folder: Path, workers: int, runs: int = 100) -> dict:
    from auvctl.montecarlo import run_montecarlo
    with _env(AUVCTL_CACHE_DIR=folder / "cold-mc"):
        t0 = time.perf_counter()
        res = run_montecarlo(_case(), ("ismc", "diarc"), runs=runs, seed=2, workers=workers)
        wall = time.perf_counter() - t0
    return {"runs": runs, "workers": workers, "wall_s": wall,
            "warm_cache_s": res.info["warm_cache_s"],
            "compile_s": [c["compile_s"] for c in res.info["compile"]],
            "summary": {c: {k: res.summary[c]["total_mae"][k] for k in ("median", "p95", "worst")}
                        for c in res.controllers},
            "wins": res.wins, "failed": {c: res.summary[c]["failed"] for c in res.controllers}}


# --------------------------------------------------------------------------- RSS

_RSS_CODE = """
import resource, sys
from auvctl.scenarios import Scenario
from auvctl.simulator import simulate
if sys.argv[1] != "none":
    r = simulate(Scenario.paper("helical", 1), sys.argv[1])
    assert r.info["path"] == "compiled", r.info["path"]
hwm = None
try:
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            hwm = int(line.split()[1])
except OSError:
    pass
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, hwm)
"""


def bench_rss(controller: str) -> dict:
    """Peak RSS (MB) of a fresh interpreter running one 1000-s run (warm cache).

    Both ``ru_maxrss`` (``getrusage`` in the subprocess) and ``VmHWM`` (Linux: the peak
    resident size of the subprocess's own address space) are returned. On Linux
    ``ru_maxrss`` keeps the high-water mark across fork and ``execve``, so a child of a big
    parent (this benchmark, after its own runs) reports at least the parent's size; VmHWM
    does not, and is the number the target is checked against when available.
    """
    out = subprocess.run([sys.executable, "-c", _RSS_CODE, controller], check=True,
                         capture_output=True, text=True).stdout.split()
    div = 2**20 if sys.platform == "darwin" else 1024.0      # macOS reports bytes
    res = {"ru_maxrss_mb": float(out[-2]) / div}
    res["vmhwm_mb"] = float(out[-1]) / 1024.0 if out[-1] != "None" else None
    res["peak_mb"] = res["vmhwm_mb"] if res["vmhwm_mb"] is not None else res["ru_maxrss_mb"]
    return res


_MEM_CODE = """
import json, resource, sys, time
from auvctl.scenarios import Scenario
from auvctl.simulator import simulate
duration, every = float(sys.argv[1]), (None if sys.argv[2] == "auto" else int(sys.argv[2]))
def vmhwm():
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        return None
sc = Scenario.paper("helical", 1, duration=duration)
simulate(Scenario.paper("helical", 1, duration=1.0), sys.argv[3])    # load the compiled loop
build_hwm, run_hwm = vmhwm(), None
try:                     # Linux: reset the peak, so the run's own peak is measured apart
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
except OSError:
    pass
else:
    run_hwm = True
t0 = time.perf_counter()
r = simulate(sc, sys.argv[3], log_every=every)
wall = time.perf_counter() - t0
assert r.info["path"] == "compiled", r.info["path"]
hwm = vmhwm()
if run_hwm:
    run_hwm, hwm = hwm, max(hwm, build_hwm)
stored = sum(a.nbytes for a in (r.t, r.state, r.tau, r.errors, r.nu_d, *r.internals.values()))
print(json.dumps({"ru_maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "vmhwm": hwm,
                  "build_vmhwm": build_hwm, "run_vmhwm": run_hwm or None,
                  "wall_s": wall, "steps": sc.n_steps, "log_every": r.info["log_every"],
                  "stored_samples": len(r.t), "stored_mb": stored / 2**20,
                  "total_mae": r.metrics.total_mae}))
"""
# (simulated time s, log_every): full rate where it fits, then bounded to ~1e5 stored samples,
# and the default of a RunSpec without log_dt ("auto": at most 1e6 stored samples)
MEMORY_CASES = ((1e3, 1), (1e4, 1), (1e4, 10), (1e5, 100), (1e5, "auto"))
MEMORY_CASES_QUICK = ((1e3, 1), (1e4, 1), (1e4, 10))


def bench_memory(controller: str = "diarc", quick: bool = False) -> list:
    """Peak memory against simulated time: one run per fresh interpreter (warm cache).

    dt = 0.01 s on the helical dive under Disturbance 1; ``log_every`` as in
    :data:`MEMORY_CASES`. Each row: simulated time, steps, stored samples and their size, the
    subprocess's ``ru_maxrss`` and ``VmHWM`` (MB; see :func:`bench_rss` for why VmHWM is the
    one to read on Linux), apart the peak up to the built Scenario (imports, compiled loop,
    ``Scenario.paper``, whose trajectory check samples the path at 0.1 s) and the peak of
    ``simulate`` alone (Linux: peak reset through ``/proc/self/clear_refs``; it counts the
    resident interpreter and libraries too), the run's wall time and its total MAE (the same
    at every ``log_every``: metrics use every sample).
    """
    rows = []
    div = 2**20 if sys.platform == "darwin" else 1024.0
    for duration, every in (MEMORY_CASES_QUICK if quick else MEMORY_CASES):
        out = subprocess.run([sys.executable, "-c", _MEM_CODE, str(duration), str(every),
                              controller], check=True, capture_output=True, text=True).stdout
        rec = json.loads(out.strip().splitlines()[-1])
        rows.append({"controller": controller, "simulated_s": duration,
                     "log_every_asked": every, **{k: rec[k] for k in (
                         "steps", "log_every", "stored_samples", "stored_mb", "wall_s",
                         "total_mae")},
                     "ru_maxrss_mb": rec["ru_maxrss"] / div,
                     **{f"{k}_mb": rec[k] / 1024.0 if rec[k] is not None else None
                        for k in ("vmhwm", "build_vmhwm", "run_vmhwm")}})
    return rows


def format_memory(rows: list) -> list:
    lines = [f"peak memory against simulated time ({rows[0]['controller']}, dt = 0.01 s, one "
             "run per fresh interpreter):",
             f"  {'sim. time':>10} {'steps':>11} {'log_every':>9} {'stored':>9} "
             f"{'stored MB':>9} {'peak MB':>8} {'build MB':>8} {'run MB':>7} {'maxrss':>7} "
             f"{'wall':>6} {'total MAE':>9}"]
    nan = math.nan
    for r in rows:
        every = f"{r['log_every']}" + (" auto" if r["log_every_asked"] == "auto" else "")
        lines.append(f"  {r['simulated_s']:>9.0f}s {r['steps']:>11,d} {every:>9} "
                     f"{r['stored_samples']:>9,d} {r['stored_mb']:>9.1f} "
                     f"{(r['vmhwm_mb'] or nan):>8.0f} {(r['build_vmhwm_mb'] or nan):>8.0f} "
                     f"{(r['run_vmhwm_mb'] or nan):>7.0f} {r['ru_maxrss_mb']:>7.0f} "
                     f"{r['wall_s']:>5.1f}s {r['total_mae']:>9.6f}")
    lines.append("  peak = VmHWM of the whole process; build = up to the built Scenario; run = "
                 "simulate alone (peak reset before it); maxrss = ru_maxrss")
    return lines


# --------------------------------------------------------------------------- driver

def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run_bench(quick: bool = False, log=None) -> dict:
    """All measurements; returns a JSON-ready dict (see the module docstring)."""
    say = log or (lambda msg: None)
    cores = _cores()
    load = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    report: dict = {"machine": {"python": platform.python_version(),
                                "platform": platform.platform(), "cores": cores,
                                "load_avg_before": load},
                    "quick": quick, "targets": dict(TARGETS)}
    import casadi as ca
    report["machine"]["casadi"] = ca.__version__
    with tempfile.TemporaryDirectory(prefix="auvctl-bench-") as tmp, \
            _env(AUVCTL_CACHE_DIR=Path(tmp) / "cache"):
        folder = Path(tmp)
        single, floor = {}, {}
        for c in ("ismc", "diarc"):
            say(f"single 1000-s run: {c}")
            r = bench_single(c, quick)
            loop = r.pop("_loop")
            scn = _case()
            _, log_ = loop.run(scn)
            say(f"C floor: {c}")
            fl = bench_floor(loop, scn, log_[-1, :10], 3 if quick else 7, folder)
            if "floor_s" in fl:
                fl["compiled_per_step_over_floor"] = r["compiled_run_s"] / fl["floor_s"]
            single[c], floor[c] = r, fl
        report["single_run"] = single
        report["floor"] = floor
        say("numpy RK4 reference")
        npy = bench_numpy(5_000 if quick else 100_000)
        npy["ratio_vs_compiled_ismc"] = npy["numpy_us_per_step"] * 1e3 / single["ismc"][
            "compiled_ns_per_step"]
        npy["ratio_vs_compiled_diarc"] = npy["numpy_us_per_step"] * 1e3 / single["diarc"][
            "compiled_ns_per_step"]
        report["numpy_reference"] = npy
        say("peak RSS")
        report["peak_rss_mb"] = {c: bench_rss(c) for c in ("none", "ismc", "diarc")}
        say("peak memory against simulated time")
        report["memory_vs_time"] = bench_memory("diarc", quick)
        counts = sorted({1, min(2, cores), cores})
        say(f"Monte Carlo throughput on {counts} workers")
        mc = bench_mc(4 if quick else 24, counts)
        if 1 in mc and 2 in mc:
            mc["speedup_2_cores"] = mc[1]["wall_s"] / mc[2]["wall_s"]
            mc["steady_speedup_2_cores"] = mc[1]["compute_span_s"] / mc[2]["compute_span_s"]
        report["montecarlo"] = {str(k): v for k, v in mc.items()}
        if not quick:
            say("100-sample Monte Carlo, cold cache")
            report["montecarlo_100_cold"] = bench_mc100_cold(folder, cores)
    report["checks"] = _checks(report)
    return report


def _checks(r: dict) -> dict:
    out = {"diarc_compiled_run_s": r["single_run"]["diarc"]["compiled_run_s"],
           "per_step_vs_floor": max(f.get("compiled_per_step_over_floor", math.inf)
                                    for f in r["floor"].values()),
           "peak_rss_mb": max(v["peak_mb"] for v in r["peak_rss_mb"].values())}
    mc = r["montecarlo"]
    if "speedup_2_cores" in mc:
        out["mc_speedup_2_cores"] = mc["speedup_2_cores"]
    if "montecarlo_100_cold" in r:
        out["mc100_cold_s"] = r["montecarlo_100_cold"]["wall_s"]
    met = {}
    for k, v in out.items():
        target = TARGETS[k]
        met[k] = {"value": v, "target": target,
                  "met": bool(v >= target) if k == "mc_speedup_2_cores" else bool(v <= target)}
    return met


def format_report(r: dict) -> str:
    lines = [f"auvctl bench ({'quick' if r['quick'] else 'full'}) — {r['machine']['cores']} cores, "
             f"CasADi {r['machine']['casadi']}, Python {r['machine']['python']}"]
    lines.append("one 1000-s run (100 000 steps), helical dive, Disturbance 1:")
    lines.append(f"  {'':6}{'instr':>7}{'compile':>9}{'warm load':>10}{'compiled':>10}"
                 f"{'simulate':>10}{'VM':>8}{'×VM':>6}{'C floor':>9}{'÷floor':>7}")
    for c, s in r["single_run"].items():
        fl = r["floor"][c]
        lines.append(f"  {c:6}{s['step_instructions']:>7d}{s['compile_s']:>8.2f}s"
                     f"{s['warm_build_s']:>9.2f}s{s['compiled_run_s']:>9.3f}s"
                     f"{s['compiled_simulate_s']:>9.3f}s{s['vm_run_s']:>7.2f}s"
                     f"{s['speedup_vs_vm']:>6.1f}{fl.get('floor_s', math.nan):>8.3f}s"
                     f"{fl.get('compiled_per_step_over_floor', math.nan):>7.2f}")
        ma = s["mapaccum_chunk"]
        lines.append(f"  {'':6}mapaccum chunk instead of the loop kernel: compile "
                     f"{ma['compile_s']:.2f} s, run {ma['run_s']:.3f} s")
        lines.append(f"  {'':6}{s['compiled_steps_per_s']:,.0f} steps/s compiled, "
                     f"{s['vm_steps_per_s']:,.0f} steps/s VM"
                     + (" (VM extrapolated from 100 s)" if s["vm_extrapolated"] else "")
                     + (", floor reproduces the run bit for bit"
                        if fl.get("same_result_as_compiled_loop") else ""))
    npy = r["numpy_reference"]
    lines.append(f"numpy RK4 loop (PD law): {npy['numpy_us_per_step']:.1f} µs/step "
                 f"({npy['numpy_1000s_run_s']:.1f} s per 1000-s run), "
                 f"{npy['ratio_vs_compiled_ismc']:.0f}× compiled ISMC, "
                 f"{npy['ratio_vs_compiled_diarc']:.0f}× compiled DIARC per step")
    rss = r["peak_rss_mb"]
    lines.append("peak RSS (ru_maxrss / VmHWM): " + ", ".join(
        f"{k if k != 'none' else 'interpreter+imports'} {v['ru_maxrss_mb']:.0f}/"
        f"{(v['vmhwm_mb'] or math.nan):.0f} MB" for k, v in rss.items()))
    if r.get("memory_vs_time"):
        lines += format_memory(r["memory_vs_time"])
    for k, v in r["montecarlo"].items():
        if isinstance(v, dict):
            lines.append(f"Monte Carlo ISMC+DIARC, {k} worker(s): {v['runs']} samples in "
                         f"{v['wall_s']:.1f} s = {v['samples_per_s']:.2f} samples/s "
                         f"(steady {v['steady_samples_per_s']:.2f}/s)")
    mc = r["montecarlo"]
    if "speedup_2_cores" in mc:
        lines.append(f"  2 cores vs 1: {mc['speedup_2_cores']:.2f}× wall, "
                     f"{mc['steady_speedup_2_cores']:.2f}× steady")
    if "montecarlo_100_cold" in r:
        m = r["montecarlo_100_cold"]
        lines.append(f"100-sample study, cold cache, {m['workers']} workers: {m['wall_s']:.1f} s "
                     f"(of which warm-up/compile {m['warm_cache_s']:.1f} s)")
    lines.append("targets:")
    for k, v in r["checks"].items():
        lines.append(f"  {k:<22} {v['value']:>9.3f}  target {v['target']:<6} "
                     f"{'met' if v['met'] else 'NOT met'}")
    return "\n".join(lines)


@contextlib.contextmanager
def _stdout_to_stderr():
    """Everything written to stdout inside goes to stderr: Python's ``print`` and, at the file
    descriptor, compilers, subprocesses and worker processes that inherit it. ``--json``
    then prints its one object on the real stdout afterwards."""
    sys.stdout.flush()
    try:                                      # the process's own descriptors 1 and 2
        saved = os.dup(1)
        os.dup2(2, 1)
    except OSError:                           # no descriptor 1 (an embedded interpreter)
        saved = None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stderr.flush()
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)


def _cli(args) -> int:
    quiet = _stdout_to_stderr() if args.json else contextlib.nullcontext()
    if args.memory:
        with quiet, tempfile.TemporaryDirectory(prefix="auvctl-bench-") as tmp, \
                _env(AUVCTL_CACHE_DIR=Path(tmp) / "cache"):
            rows = bench_memory("diarc", args.quick)
        print(json.dumps(rows) if args.json else "\n".join(format_memory(rows)))
        return 0
    try:
        with quiet:
            report = run_bench(quick=args.quick,
                               log=lambda m: print(f"bench: {m}", file=sys.stderr))
    except Exception as exc:
        print(f"auvctl bench: failed: {type(exc).__name__}: {str(exc).splitlines()[0]}",
              file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(report))
    else:
        print(format_report(report))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The flags (``auvctl bench`` has the same: auvctl/cli/bench.py, tests/test_cli.py)."""
    parser = argparse.ArgumentParser(
        prog="bench.py", description="Speed and scale measurements: one 1000-s run compiled "
        "and on the VM, the plain-C floor, Monte Carlo throughput, peak RSS and a numpy "
        "reference, against targets.")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout (and nothing else)")
    parser.add_argument("--quick", action="store_true",
                        help="fewer repeats, VM timed on 100 s, no 100-sample study (≈ 1 min)")
    parser.add_argument("--memory", action="store_true",
                        help="only the peak memory against simulated time (1e3-1e5 s)")
    return parser


def main(argv=None) -> int:
    return _cli(build_parser().parse_args(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
