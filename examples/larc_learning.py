"""Serial learning (LARC) on the paper's four cases: learning curves and learned signals.

For each case (combined/helical trajectory, Disturbance 1/2) trial 0 is plain DIARC; each
following trial adds the shift learned by Eq. (4) with the paper's gains L = 0.4/0.4/0.3.
Writes, into ``--out``: ``<case>_learning_curve.png``, ``<case>_signals.png`` and
``learning.json`` (per-trial metrics of every case).

Run:  python examples/larc_learning.py [--iterations 5] [--base diarc] [--duration 1000]
      [--out out/larc_learning]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

import auvctl  # noqa: E402
from auvctl.learning import SerialILC, learn  # noqa: E402

CASES = (("combined", 1), ("combined", 2), ("helical", 1), ("helical", 2))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--base", default="diarc", choices=("diarc", "ismc"))
    ap.add_argument("--duration", type=float, default=1000.0)
    ap.add_argument("--out", default="out/larc_learning",
                    help="output folder (default out/larc_learning, relative to the current "
                         "folder)")
    a = ap.parse_args(argv)
    if a.duration <= 100.0:
        print("--duration must exceed 100 s (the metrics start at 100 s)", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = SerialILC()
    summary = {"config": cfg.to_dict(), "base": a.base, "cases": {}}
    for traj, dist in CASES:
        sc = auvctl.Scenario.paper(traj, dist, duration=a.duration)
        t0 = time.perf_counter()
        res = learn(sc, iterations=a.iterations, base=a.base, method=cfg)
        wall = time.perf_counter() - t0
        for kind in ("learning_curve", "learned_signals"):
            fig = res.plot(kind)
            fig.savefig(out / f"{sc.name}_{kind}.png", dpi=110)
            plt.close(fig)
        summary["cases"][sc.name] = {"wall_s": wall, "trials": res.metrics_table()}
        tot = " ".join(f"{v:.4f}" for v in res.totals)
        print(f"{sc.name}: total MAE per trial {tot}  ({wall:.1f} s)")
    (out / "learning.json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
