"""The Monte Carlo study over several seeds: per-seed diverged counts, the median over seeds.

Usage::

    python benchmarks/bench_seeds.py [--seeds 0-9] [--runs 100] [--workers 2] [--json]
                                     [--trajectory helical] [--disturbance 1]
                                     [--no-startup-blend] [--save FILE]

For each seed S the study of ``auvctl montecarlo --runs N --seed S`` (ISMC, DIARC, LARC-1,
LARC-2 on the paper's helical dive under Disturbance 1 by default, 1000-s runs, the start-up
blend on) is run through :func:`auvctl.montecarlo.run_montecarlo`. Printed: the machine
(cores, load average before and after), per seed and column the diverged count
(``summary.<column>.diverged``: |eta_1e| > 5 m after 100 s) and errors, per column the median
over seeds of the per-seed median total MAE with the worst seed (the largest per-seed
median), and every diverged sample with its largest error after 100 s.

Numbers to report, not assertions. ``--json`` prints only JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

from _common import positive


def parse_seeds(text: str) -> list[int]:
    """"0-9" or "0,2,5" or "0-4,7" -> sorted distinct seeds (each >= 0)."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part:
                a, b = (int(v, 10) for v in part.split("-", 1))
                if b < a:
                    raise ValueError
                seeds.update(range(a, b + 1))
            else:
                seeds.add(int(part, 10))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--seeds: {text!r}: must be seeds >= 0 like 0-9 or 0,2,5") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"--seeds: {text!r}: must be seeds >= 0 like 0-9")
    return sorted(seeds)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def _load() -> list | None:
    return [round(v, 2) for v in os.getloadavg()] if hasattr(os, "getloadavg") else None


def _median(values: list) -> float:
    xs = sorted(values)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def run(seeds, runs, workers, trajectory="helical", disturbance="1", blend=True,
        log=None) -> dict:
    import auvctl
    from auvctl.montecarlo import column_label, run_montecarlo

    say = log or (lambda msg: None)
    base = auvctl.Scenario.paper(trajectory, disturbance)
    report = {"machine": {"cores": _cores(), "cpu": _cpu_model(),
                          "python": platform.python_version(), "load_avg_before": _load()},
              "study": {"trajectory": trajectory, "disturbance": disturbance, "runs": runs,
                        "workers": workers, "startup_blend": blend, "seeds": list(seeds),
                        "duration_s": base.duration},
              "seeds": {}}
    t_all = time.perf_counter()
    for s in seeds:
        t0 = time.perf_counter()
        res = run_montecarlo(base, runs=runs, seed=s, workers=workers, startup_blend=blend)
        wall = time.perf_counter() - t0
        per = {}
        for c in res.controllers:
            summ = res.summary[c]
            flagged = {int(i) for i, *_ in res.diverged[c]}
            kept = [float(e) for d, e in zip(res.draws, res.max_error[c], strict=True)
                    if d["sample"] not in flagged and math.isfinite(e)]
            per[column_label(c)] = {
                "max_error_not_diverged_m": max(kept) if kept else None,
                "diverged": summ["diverged"], "failed": summ["failed"],
                "median_total_mae": summ["total_mae"]["median"],
                "p95_total_mae": summ["total_mae"]["p95"],
                "worst_total_mae": summ["total_mae"]["worst"],
                "diverged_samples": [{"sample": int(i), "t": t, "max_error_m": e}
                                     for i, t, e in res.diverged[c]],
                "failed_samples": [int(i) for i, _ in res.failures[c]]}
        wins = {column_label(a): {column_label(b): v for b, v in row.items()}
                for a, row in res.wins.items()}
        report["seeds"][str(s)] = {"wall_s": wall, "columns": per, "wins": wins,
                                   "ordering": dict(res.ordering)}
        say(f"seed {s}: {wall:.0f} s, diverged "
            + ", ".join(f"{k} {v['diverged']}" for k, v in per.items()))
    report["wall_s"] = time.perf_counter() - t_all
    report["machine"]["load_avg_after"] = _load()
    columns = list(next(iter(report["seeds"].values()))["columns"])
    summary = {}
    for c in columns:
        rows = {s: r["columns"][c] for s, r in report["seeds"].items()}
        medians = {s: r["median_total_mae"] for s, r in rows.items()}
        worst_seed = max(medians, key=lambda s: medians[s])
        summary[c] = {"median_of_medians": _median(list(medians.values())),
                      "worst_seed": int(worst_seed), "worst_seed_median": medians[worst_seed],
                      "median_of_p95": _median([r["p95_total_mae"] for r in rows.values()]),
                      "worst_total_mae": max(r["worst_total_mae"] for r in rows.values()),
                      "diverged_per_seed": {s: r["diverged"] for s, r in rows.items()},
                      "diverged_total": sum(r["diverged"] for r in rows.values()),
                      # the gap the 5-m criterion sits in: largest error of a run not counted,
                      # smallest of a run counted (m, over t >= 100 s)
                      "max_error_not_diverged_m": max(
                          (r["max_error_not_diverged_m"] for r in rows.values()
                           if r["max_error_not_diverged_m"] is not None), default=None),
                      "min_error_diverged_m": min(
                          (d["max_error_m"] for r in rows.values()
                           for d in r["diverged_samples"]), default=None),
                      "failed_total": sum(r["failed"] for r in rows.values())}
    report["summary"] = summary
    # how often one column beats another, pooled over every sample of every seed
    first = next(iter(report["seeds"].values()))
    report["wins_pooled"] = {a: {b: _mean([r["wins"][a][b] for r in report["seeds"].values()])
                                 for b in row} for a, row in first["wins"].items()}
    report["ordering_pooled"] = {k: _mean([r["ordering"][k] for r in report["seeds"].values()])
                                 for k in first["ordering"]}
    return report


def _mean(values: list) -> float:
    return float(sum(values) / len(values))


def format_report(r: dict) -> list[str]:
    m, st = r["machine"], r["study"]
    seeds = list(r["seeds"])
    lines = [f"machine: {m['cores']} cores ({m['cpu']}), Python {m['python']}; load average "
             f"before {m['load_avg_before']}, after {m['load_avg_after']}",
             f"study: {st['trajectory']} dive, Disturbance {st['disturbance']}, "
             f"{st['runs']} samples x {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), "
             f"{st['duration_s']:g}-s runs, start-up blend {'on' if st['startup_blend'] else 'off'}"
             f", {st['workers']} worker(s); wall {r['wall_s']:.0f} s",
             "", "diverged samples per seed (|eta_1e| > 5 m after 100 s; errors in brackets "
             "when any):"]
    cols = list(r["summary"])
    lines.append(f"{'seed':>5s}" + "".join(f"{c:>9s}" for c in cols) + f"{'wall s':>9s}")
    for s in seeds:
        row = r["seeds"][s]
        cells = []
        for c in cols:
            d = row["columns"][c]
            cells.append(f"{d['diverged']}" + (f" [{d['failed']}]" if d["failed"] else ""))
        lines.append(f"{s:>5s}" + "".join(f"{x:>9s}" for x in cells) + f"{row['wall_s']:>9.0f}")
    lines.append(f"{'total':>5s}" + "".join(f"{r['summary'][c]['diverged_total']:>9d}"
                                            for c in cols))
    lines += ["", "total MAE over seeds (each seed: the median over its samples):",
              f"{'column':8s}{'median of medians':>19s}{'worst seed':>12s}{'its median':>12s}"
              f"{'median p95':>12s}{'worst run':>11s}"]
    for c in cols:
        s = r["summary"][c]
        lines.append(f"{c:8s}{s['median_of_medians']:>19.4f}{s['worst_seed']:>12d}"
                     f"{s['worst_seed_median']:>12.4f}{s['median_of_p95']:>12.4g}"
                     f"{s['worst_total_mae']:>11.4g}")
    lines += ["", "largest |eta_1e| after 100 s of a run not counted as diverged / smallest of "
                  "a diverged run (m):"]
    for c in cols:
        s = r["summary"][c]
        lo, hi = s["max_error_not_diverged_m"], s["min_error_diverged_m"]
        lines.append(f"  {c:8s}{'-' if lo is None else f'{lo:.3f}':>9s} / "
                     f"{'-' if hi is None else f'{hi:.1f}'}")
    lines += ["", "fraction of samples (all seeds) in which the row beats the column:",
              f"{'':8s}" + "".join(f"{c:>9s}" for c in cols)]
    for a in cols:
        row = r["wins_pooled"].get(a, {})
        lines.append(f"{a:8s}" + "".join(f"{row[b]:>9.2f}" if b in row else f"{'':>9s}"
                                         for b in cols))
    for k, v in r["ordering_pooled"].items():
        lines.append(f"ordering {k}: {v:.3f} of the samples")
    div = [(s, c, d) for s in seeds for c in cols
           for d in r["seeds"][s]["columns"][c]["diverged_samples"]]
    if div:
        lines += ["", "diverged samples (seed, column, sample, first time > 5 m, max |eta_1e| "
                      "after 100 s):"]
        lines += [f"  seed {s} {c} sample {d['sample']}: t = {d['t']:.1f} s, "
                  f"{d['max_error_m']:.1f} m" for s, c, d in div]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-9"),
                    help="study seeds: a range 0-9, a list 0,2,5 or both (default 0-9)")
    ap.add_argument("--runs", type=positive, default=100,
                    help="samples per seed (default 100)")
    ap.add_argument("--workers", type=positive, default=1,
                    help="local worker processes per study (default 1)")
    ap.add_argument("--trajectory", default="helical", choices=("helical", "combined"),
                    help="paper trajectory (default helical)")
    ap.add_argument("--disturbance", default="1", choices=("none", "1", "2"),
                    help="paper disturbance (default 1)")
    ap.add_argument("--no-startup-blend", dest="blend", action="store_false",
                    help="run the studies without the start-up blend")
    ap.add_argument("--json", action="store_true", help="print only JSON on stdout")
    ap.add_argument("--save", default=None, metavar="FILE",
                    help="also write the JSON report to FILE")
    a = ap.parse_args(argv)
    disturbance = a.disturbance if a.disturbance == "none" else int(a.disturbance)
    r = run(a.seeds, a.runs, a.workers, a.trajectory, disturbance, a.blend,
            log=lambda msg: print(msg, file=sys.stderr, flush=True))
    if a.save:
        with open(a.save, "w", encoding="utf-8") as fh:
            json.dump(r, fh, indent=1)
    if a.json:
        print(json.dumps(r, indent=1))
    else:
        print("\n".join(format_report(r)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
