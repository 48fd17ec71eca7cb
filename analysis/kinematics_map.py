"""How the frozen kinematics gains place the DIARC/ISMC ranking: the ratio map.

The shared kinematics gains were frozen on a mission that is not one of the paper's
(docs/protocol.md). This study runs both laws (paper protocol: DIARC's paper gains, ISMC by
the stated rule) on the paper's four cases over a grid of k2 = k3 and Δ_y = Δ_z (k1 frozen
at 4), and maps the mean of DIARC/ISMC (total MAE, t ≥ 100 s) over the cases where both
laws keep the path. A run that loses the path (|η_1e| > the divergence limit after 100 s,
``SimResult.diverged``) or fails is counted apart, per law: a ratio of two lost runs means
nothing, and a lost run loses its case (docs/protocol.md).

Writes into ``--out`` (default ``out/kinematics_map``): ``map.json`` (one row per grid point,
appended as each finishes, so a killed run resumes), ``map.md`` and ``map.png``.

Usage: ``python analysis/kinematics_map.py [--out DIR] [--workers N] [--quick]``
(``--quick``: 2 × 2 points on one case, 300 s, for a smoke test).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

K23 = (0.5, 1.0, 2.0, 4.0, 8.0)
DELTA = (1.0, 2.0, 5.0, 10.0)
CASES = ("combined-d1", "combined-d2", "helical-d1", "helical-d2")
QUICK = {"k23": (4.0, 8.0), "delta": (1.0, 5.0), "cases": ("helical-d1",), "duration": 300.0}


def one(task: dict) -> dict:
    """Both laws on every case at one grid point (in a worker process)."""
    import auvctl
    from auvctl.guidance import KinematicsGains
    from auvctl.paper import CASES as PAPER_CASES
    t0 = time.perf_counter()
    gains = KinematicsGains(k2=task["k23"], k3=task["k23"], delta_y=task["delta"],
                            delta_z=task["delta"])
    totals, lost_by, tracked = {}, {}, {}
    for case in task["cases"]:
        traj, dist, _ = PAPER_CASES[case]
        sc = auvctl.Scenario.paper(traj, disturbance=dist, duration=task["duration"],
                                   kinematics=gains)
        for law in ("ismc", "diarc"):
            try:
                r = auvctl.simulate(sc, law, log_every=1000)
                t, lost = float(r.metrics.total_mae), bool(r.diverged)
            except auvctl.SimulationError:
                t, lost = math.inf, True
            totals[f"{case}/{law}"] = t if math.isfinite(t) else math.inf
            lost_by[law] = lost_by.get(law, 0) + (lost or not math.isfinite(t))
            tracked.setdefault(case, True)
            tracked[case] &= not lost and math.isfinite(t)
    ratios = [totals[f"{c}/diarc"] / totals[f"{c}/ismc"] for c in task["cases"] if tracked[c]]
    return {**task, "totals": totals, "ratios": ratios, "lost": lost_by,
            "mean_ratio": float(np.mean(ratios)) if ratios else float("nan"),
            "seconds": time.perf_counter() - t0}


def _load(path: Path) -> list:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _key(row: dict) -> tuple:
    return row["k23"], row["delta"]


def _cell(row: dict, sep: str = " ") -> str:
    """"0.93", or with lost runs "1.05 (lost: ISMC 2, DIARC 1)"."""
    v = row["mean_ratio"]
    text = "—" if not np.isfinite(v) else f"{v:.2f}"
    lost = {k: n for k, n in row["lost"].items() if n}
    if lost:
        text += sep + "lost " + " ".join(f"{k.upper()} {n}" for k, n in lost.items())
    return text


def table(rows: list, k23, delta) -> str:
    by = {_key(r): r for r in rows}
    out = ["| k2 = k3 \\ Δ [m] | " + " | ".join(f"{d:g}" for d in delta) + " |",
           "|---|" + "---|" * len(delta)]
    for k in k23:
        cells = [_cell(by[(k, d)]) if (k, d) in by else "—" for d in delta]
        out.append(f"| {k:g} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def figure(rows: list, k23, delta, path: Path, frozen=(8.0, 1.0)) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows_by = {_key(r): r for r in rows}
    M = np.array([[rows_by[(k, d)]["mean_ratio"] if (k, d) in rows_by else np.nan
                   for d in delta] for k in k23])
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    span = float(np.log(1.4))         # ±40 %: beyond it the colour saturates
    im = ax.imshow(np.log(M), cmap="coolwarm", vmin=-span, vmax=span, origin="lower",
                   aspect="auto")
    for i, k in enumerate(k23):         # a lost run: the cell is hatched
        for j, d in enumerate(delta):
            if (k, d) in rows_by and any(rows_by[(k, d)]["lost"].values()):
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False,
                                           hatch="///", edgecolor="0.45", lw=0))
    for i, k in enumerate(k23):
        for j, d in enumerate(delta):
            text = _cell(rows_by[(k, d)], "\n") if (k, d) in rows_by else "—"
            ax.text(j, i, text, ha="center", va="center", fontsize=7.5,
                    fontweight="bold" if (k, d) == frozen else "normal")
    ax.set_xticks(range(len(delta)), [f"{d:g}" for d in delta])
    ax.set_yticks(range(len(k23)), [f"{k:g}" for k in k23])
    ax.set_xlabel("look-ahead Δ_y = Δ_z [m]")
    ax.set_ylabel("k2 = k3 [1/s]")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label("log(mean DIARC/ISMC): blue DIARC ahead, red ISMC ahead")
    ax.set_title("Mean DIARC/ISMC (total MAE) over the cases both laws track\n"
                 "(k1 = 4; bold: the frozen gains k2 = k3 = 8, Δ = 1 m; lost: cases whose "
                 "path a law lost)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/kinematics_map")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quick", action="store_true", help="a 2 x 2 smoke test on one case")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    k23, delta = (QUICK["k23"], QUICK["delta"]) if args.quick else (K23, DELTA)
    cases = QUICK["cases"] if args.quick else CASES
    duration = QUICK["duration"] if args.quick else 1000.0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    journal = out / "map.json"
    rows = [r for r in _load(journal) if tuple(r["cases"]) == tuple(cases)
            and r["duration"] == duration]
    done = {_key(r) for r in rows}
    tasks = [{"k23": k, "delta": d, "cases": list(cases), "duration": duration}
             for k, d in itertools.product(k23, delta) if (k, d) not in done]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool, journal.open("a") as fh:
        for row in pool.map(one, tasks):
            rows.append(row)
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            print(f"k2=k3={row['k23']:g} Δ={row['delta']:g}: mean DIARC/ISMC "
                  f"{row['mean_ratio']:.3f} ({row['seconds']:.1f} s)", flush=True)
    md = table(rows, k23, delta)
    (out / "map.md").write_text(md + "\n")
    figure(rows, k23, delta, out / "map.png")
    clean = [r for r in rows if not any(r["lost"].values())]
    ahead = sorted(_key(r) for r in clean if r["mean_ratio"] < 1)
    print(md)
    if clean:
        lo, hi = min(r["mean_ratio"] for r in clean), max(r["mean_ratio"] for r in clean)
        print(f"{len(clean)} of {len(rows)} grid points with no lost run: mean DIARC/ISMC "
              f"{lo:.2f}-{hi:.2f}, below 1 at (k2=k3, Δ) = {ahead}")
    print(f"{time.perf_counter() - t0:.0f} s for {len(tasks)} new points")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
