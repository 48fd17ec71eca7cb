"""Does the certificate's verdict agree with simulation? A grid of serial-ILC designs.

For every design L (per axis) × Q cutoff × base law × case it runs five learning trials
(trials 0..5, :func:`auvctl.learn`) and asks the certificate twice: from the belief only,
and with the model error measured on the design's own first two trials (0 and 1, with the
shift learned for trial 2; :mod:`auvctl.measured`). A design *converges* when the total MAE
never rises by more than 2 % from one trial to the next; the requirement is that no design
the certificate accepts with data breaks that rule. The designs it refuses although they
converge are its conservatism.

Writes into ``--out`` (default ``out/certificate_grid``): ``grid.json`` (one row per
design, appended as each finishes, so a killed run resumes), ``grid.md`` (the table the
README shows) and ``grid.png`` (certificate bound with data against the largest measured
trial-to-trial ratio of the total MAE).

Usage: ``python analysis/certificate_grid.py [--out DIR] [--workers N] [--quick]``
(``--quick``: 2 gains × 2 cutoffs on one case and base, 3 trials, for a smoke test).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

GAINS = {"0.4/0.4/0.3": (0.4, 0.4, 0.3), "1": (1.0,) * 3, "1.5": (1.5,) * 3,
         "1.9": (1.9,) * 3, "2.2": (2.2,) * 3, "3": (3.0,) * 3}
CUTOFFS_HZ = (0.05, 0.15, 0.5, 1.0, 2.0)
BASES = ("diarc", "ismc")
CASES = (("helical", "1"), ("combined", "2"))
TRIALS = 5          # learning trials after trial 0
RISE = 0.02         # a rise of the total MAE above 2 % from one trial to the next


def one(task: dict) -> dict:
    """Simulate one design and certify it both ways (in a worker process)."""
    import auvctl
    from auvctl import frequency as fr
    from auvctl import measured
    from auvctl.errors import FieldError
    t0 = time.perf_counter()
    spec = auvctl.RunSpec(trajectory=task["case"][0], disturbance=task["case"][1],
                          controller=("larc",), iterations=task["trials"], base=task["base"],
                          ilc_gains=GAINS[task["L"]], ilc_cutoff=task["cutoff_hz"])
    res = auvctl.learn(spec)
    totals = [float(r.metrics.total_mae) if r.metrics else float("nan") for r in res.history]
    ratios = [b / a for a, b in zip(totals[:-1], totals[1:], strict=True)]
    sc = spec.build().scenario
    kw = {"gains": GAINS[task["L"]], "cutoff_hz": task["cutoff_hz"],
          "controllers": (task["base"],)}
    belief = fr.certify(sc, **kw)
    row = {**task, "totals": totals, "ratios": ratios,
           "max_ratio": max(ratios) if all(np.isfinite(ratios)) else float("inf"),
           "sup_belief": belief.sup, "holds_belief": belief.holds}
    try:
        data = fr.certify(sc, data=measured.record(res, 2, source="trials 0-1"), **kw)
        row.update(sup_data=data.sup, holds_data=data.holds, model_error=data.data)
    except FieldError as exc:         # a diverged trial measures nothing: refused
        row.update(sup_data=float("inf"), holds_data=False, data_error=exc.why)
    row["converges"] = bool(row["max_ratio"] <= 1 + RISE)
    row["seconds"] = time.perf_counter() - t0
    return row


def tasks(quick: bool) -> list:
    gains = ("0.4/0.4/0.3", "1.9") if quick else tuple(GAINS)
    cutoffs = (0.15, 2.0) if quick else CUTOFFS_HZ
    cases = CASES[:1] if quick else CASES
    bases = BASES[:1] if quick else BASES
    return [{"case": list(c), "base": b, "L": g, "cutoff_hz": fc,
             "trials": 3 if quick else TRIALS}
            for c in cases for b in bases for g in gains for fc in cutoffs]


def key(t: dict) -> tuple:
    return (tuple(t["case"]), t["base"], t["L"], t["cutoff_hz"], t["trials"])


def table(rows: list) -> str:
    """The README's table: per case and base, the verdicts against simulation."""
    out = ["| case | base | designs | converge (≤ 2 % rise) | accepted, belief only | "
           "accepted with data | accepted with data but rising | refused with data but "
           "converging |", "|---|---|---|---|---|---|---|---|"]
    groups = {}
    for r in rows:
        groups.setdefault((f"{r['case'][0]}-d{r['case'][1]}", r["base"]), []).append(r)
    for (case, base), rs in sorted(groups.items()):
        conv = sum(r["converges"] for r in rs)
        out.append(f"| {case} | {base} | {len(rs)} | {conv} | "
                   f"{sum(r['holds_belief'] for r in rs)} "
                   f"({sum(r['holds_belief'] and not r['converges'] for r in rs)} rising) | "
                   f"{sum(r['holds_data'] for r in rs)} | "
                   f"{sum(r['holds_data'] and not r['converges'] for r in rs)} | "
                   f"{sum(r['converges'] and not r['holds_data'] for r in rs)} of {conv} |")
    return "\n".join(out)


def detail(rows: list) -> str:
    """One line per design: verdicts, bounds and the worst trial-to-trial ratio."""
    out = ["| case | base | L | Q cutoff Hz | sup belief | sup with data | max ratio | "
           "converges |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["case"], r["base"], list(GAINS).index(r["L"]),
                                          r["cutoff_hz"])):
        out.append(f"| {r['case'][0]}-d{r['case'][1]} | {r['base']} | {r['L']} | "
                   f"{r['cutoff_hz']:g} | {r['sup_belief']:.3f} "
                   f"{'✓' if r['holds_belief'] else '✗'} | {r['sup_data']:.3f} "
                   f"{'✓' if r['holds_data'] else '✗'} | {r['max_ratio']:.3f} | "
                   f"{'yes' if r['converges'] else 'no'} |")
    return "\n".join(out)


def figure(rows: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True, constrained_layout=True)
    for ax, which, title in ((axes[0], "sup_belief", "belief only"),
                             (axes[1], "sup_data", "with data from trials 0–1")):
        for r in rows:
            x = min(r[which], 5.0)
            y = min(r["max_ratio"], 3.0)
            ax.scatter(x, y, s=26, marker="o" if r["base"] == "diarc" else "s",
                       color="tab:green" if r["converges"] else "tab:red",
                       edgecolor="k", linewidth=0.4, alpha=0.8)
        ax.axvline(1.0, color="k", lw=1)
        ax.axhline(1 + RISE, color="0.4", lw=1, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("certificate bound (sup; < 1 accepts)")
        ax.set_title(f"certificate {title}")
        ax.grid(True, which="both", alpha=0.3)
        ax.text(0.98, 0.03, "accepted ←|→ refused", transform=ax.transAxes, ha="right",
                fontsize=8)
    axes[0].set_ylabel("largest trial-to-trial ratio of the total MAE\n(5 trials; clipped at 3)")
    from matplotlib.lines import Line2D
    axes[1].legend(handles=[
        Line2D([], [], marker="o", ls="", color="tab:green", label="converges (≤ 2 % rise)"),
        Line2D([], [], marker="o", ls="", color="tab:red", label="rises > 2 %"),
        Line2D([], [], marker="o", ls="", mfc="w", color="k", label="DIARC base"),
        Line2D([], [], marker="s", ls="", mfc="w", color="k", label="ISMC base")],
        loc="upper left", fontsize=8)
    fig.suptitle("Serial ILC designs: the certificate against five simulated trials")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/certificate_grid")
    ap.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "grid.jsonl"
    done = {}
    if log.exists():
        for line in log.read_text("utf-8").splitlines():
            try:
                r = json.loads(line)
            except ValueError:
                continue                      # a line cut by a kill
            done[key(r)] = r
    todo = [t for t in tasks(args.quick) if key(t) not in done]
    print(f"{len(done)} designs done, {len(todo)} to run on {args.workers} worker(s)",
          flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool, log.open("a", encoding="utf-8") as f:
        for i, row in enumerate(pool.map(one, todo), 1):
            f.write(json.dumps(row, default=float) + "\n")
            f.flush()
            done[key(row)] = row
            print(f"[{i}/{len(todo)} {time.perf_counter() - t0:.0f} s] {row['case'][0]} "
                  f"{row['base']} L {row['L']} Q {row['cutoff_hz']:g} Hz: max ratio "
                  f"{row['max_ratio']:.3f}, sup belief {row['sup_belief']:.3f}, with data "
                  f"{row['sup_data']:.3f}", flush=True)
    rows = [done[key(t)] for t in tasks(args.quick)]
    (out / "grid.json").write_text(json.dumps(rows, indent=1, default=float) + "\n", "utf-8")
    md = table(rows) + "\n\n" + detail(rows) + "\n"
    (out / "grid.md").write_text(md, "utf-8")
    figure(rows, out / "grid.png")
    print(table(rows))
    bad = [r for r in rows if r["holds_data"] and not r["converges"]]
    print(f"accepted with data but rising: {len(bad)}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
