"""Side by side: the learning laws of :mod:`auvctl.learning` on the four paper cases.

Writes to ``--out``: ``ilc_methods.json`` (every number), ``ilc_methods.md`` (the tables),
``learning_curves.png`` (all methods on one plot per case), ``nonrepeating.png``.

    python analysis/ilc_methods.py --out out/ilc_methods [--iterations 3] [--quick]

Parts: (1) method × case × trial total MAE and MSE (DIARC base, each method's defaults);
(2) the model-based design and its certificate (:func:`auvctl.learning.design`), and its
predicted against measured per-trial contraction at 0.3 rad/s on ISMC; (3) non-repeating
trials on the helical dive with Disturbance 1: phases drawn afresh every trial and a 0.3 rad
phase jitter, total MAE ÷ the no-learning total on the same draw.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import auvctl
from auvctl import frequency as freq
from auvctl import learning as M
from auvctl.learning import phase_jitter, random_phases
from auvctl.learning.filters import inverse_filter
from auvctl.learning.surrogate import belief_linearization, nominal_response
from auvctl.scenarios import Scenario
from auvctl.simulator import simulate

CASES = [("combined", 1), ("combined", 2), ("helical", 1), ("helical", 2)]
VARIANTS = {                       # label: (method, options)
    "serial": ("serial", {}),
    "model-linear": ("model", {"virtual": 0}),
    "model": ("model", {}),
    "robust": ("robust", {}),
}


def side_by_side(iterations: int, cases=CASES, gradient_cases=("helical-d1",)) -> dict:
    out = {}
    for traj, dist in cases:
        sc = Scenario.paper(traj, disturbance=dist)
        case = f"{traj}-d{dist}"
        out[case] = {}
        variants = dict(VARIANTS)
        if case in gradient_cases:
            variants["gradient"] = ("gradient", {})
        for label, (method, opts) in variants.items():
            t0 = time.perf_counter()
            r = auvctl.learn(sc, iterations, base="diarc", method=method, **opts)
            out[case][label] = {"mae": r.totals, "mse": r.totals_mse,
                                "ratio": [x / r.totals[0] for x in r.totals],
                                "update_s": r.info["update_s"],
                                "notes": r.info["notes"] if method == "gradient" else {},
                                "wall_s": time.perf_counter() - t0}
            print(case, label, " ".join(f"{x:.3f}" for x in out[case][label]["ratio"]),
                  flush=True)
    return out


def contraction_ismc(design: M.Design, iterations: int = 3) -> dict:
    """Measured |ê_{j+1}(ω0)|/|ê_j(ω0)| per axis for the designed L/Q applied directly
    (virtual = 0) on ISMC, against the frozen-linear recursion of the real loop."""
    sc = Scenario.paper("helical", disturbance=1)
    cfg = M.ModelILC(gain=design.gain, cutoff_hz=design.cutoff_hz, order=design.order,
                     virtual=0)
    r = auvctl.learn(sc, iterations, base="ismc", method=cfg)
    ph = np.array([freq.phasor(tr.t, tr.errors[:, :3]) for tr in r.trials])
    measured = np.abs(ph[1:]) / np.abs(ph[:-1])
    lins = belief_linearization(M.belief_scenario(sc), "ismc")
    w0 = np.array([freq.OMEGA_DIST])
    L0 = inverse_filter(nominal_response(lins, w0), design.gain)[0]
    C0 = freq.linearize("helix", "ismc", sc, operating="disturbed").response(w0)[0]
    q = float(freq.q_gain(w0, design.cutoff_hz, design.order, sc.dt)[0])
    Mq = q * (np.eye(3) - L0 @ C0)
    pred = [ph[0]]
    for _ in range(iterations):
        pred.append(Mq @ pred[-1] + (1 - q) * ph[0])
    pred = np.array(pred)
    pr = np.abs(pred[1:]) / np.abs(pred[:-1])
    agree = [[freq.agreement(float(p), float(m)) for p, m in zip(pp, mm, strict=True)]
             for pp, mm in zip(pr, measured, strict=True)]
    return {"measured": measured.tolist(), "predicted": pr.tolist(),
            "asymptotic": (q * np.abs(np.diag(np.eye(3) - L0 @ C0))).tolist(),
            "agree": agree, "totals": r.totals}


def nonrepeating(iterations: int = 5) -> dict:
    sc = Scenario.paper("helical", disturbance=1)
    out = {}
    for label, make in (("random", random_phases(sc, seed=1)),
                        ("jitter0.3", phase_jitter(sc, 0.3, seed=1))):
        base = [simulate(make(j), "diarc").metrics.total_mae for j in range(iterations + 1)]
        out[label] = {"no_learning": base}
        for method in ("serial", "model", "robust"):
            opts = {"virtual": 0} if method == "model" else {}
            r = auvctl.learn(sc, iterations, base="diarc", method=method, trial_scenario=make,
                             **opts)
            ratio = [a / b for a, b in zip(r.totals, base, strict=True)]
            out[label][method] = {"mae": r.totals, "ratio": ratio,
                                  "mean_1_5": float(np.mean(ratio[1:])),
                                  "notes": r.info["notes"]}
            print(label, method, " ".join(f"{x:.3f}" for x in ratio), flush=True)
    return out


def markdown(res: dict) -> str:
    lines = ["| case | method | " + " | ".join(f"trial {j} MAE (MSE)" for j in range(
        len(next(iter(next(iter(res["table"].values())).values()))["mae"]))) + " |"]
    lines.append("|" + "---|" * (2 + len(lines[0].split("|")) - 4))
    for case, rows in res["table"].items():
        for label, r in rows.items():
            cells = [f"{a:.4f} ({m:.4f}) [{x:.3f}×]" for a, m, x in
                     zip(r["mae"], r["mse"], r["ratio"], strict=True)]
            lines.append(f"| {case} | {label} | " + " | ".join(cells) + " |")
    if "design" in res:
        lines += ["", "| method | L | Q | certificate sup (margin 0.10) | predicted trial 1/0 "
                  "at 0.3 rad/s (along, cross, vertical) |", "|---|---|---|---|---|"]
        sc = res.get("serial_certificate", {})
        if sc:
            lines.append(f"| serial | 0.4, 0.4, 0.3 | 0.15 Hz order 2 | {sc['sup']:.4f} "
                         f"({'holds' if sc['holds'] else 'fails'}) | — |")
        for base, dd in res["design"].items():
            p = dd["predicted"]
            lines.append(f"| model ({base}) | {dd['L']} | {dd['cutoff_hz']} Hz order "
                         f"{dd['order']} | {dd['sup']:.4f} "
                         f"({'holds' if dd['holds'] else 'does not hold'}) | "
                         + ", ".join(f"{p[a]:.4f}" for a in freq.AXES) + " |")
        lines.append("| robust | Ĉ⁻¹·g, 0 ≤ g ≤ 1 | 0.15 Hz order 2 | uncertified (trial-varying "
                     "gain; at g = 1 the model design's bound) | — |")
        lines.append("| gradient | line-search adjoint step | B-splines, 2 s knots | "
                     "uncertified (nonlinear map) | — |")
    if "contraction_ismc" in res:
        c = res["contraction_ismc"]
        lines += ["", "| ISMC, designed L/Q applied directly | axis | predicted | measured | "
                  "agree |", "|---|---|---|---|---|"]
        for i, a in enumerate(freq.AXES):
            lines.append(f"| trials 1-3 / 0-2 | {a} | "
                         + ", ".join(f"{r[i]:.4f}" for r in c["predicted"]) + " | "
                         + ", ".join(f"{r[i]:.4f}" for r in c["measured"]) + " | "
                         + ", ".join(str(r[i]) for r in c["agree"]) + " |")
    if "nonrepeating" in res:
        lines += ["", "| trials | method | ratio to no-learning, trials 0..5 | mean 1-5 |",
                  "|---|---|---|---|"]
        for label, d in res["nonrepeating"].items():
            for m in ("serial", "model", "robust"):
                lines.append(f"| {label} | {m} | " + ", ".join(f"{x:.3f}" for x in
                                                             d[m]["ratio"])
                             + f" | {d[m]['mean_1_5']:.3f} |")
    return "\n".join(lines)


def figures(res: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, len(res["table"]), figsize=(4 * len(res["table"]), 3.5),
                            sharey=True)
    for ax, (case, rows) in zip(np.atleast_1d(axs), res["table"].items(), strict=True):
        for label, r in rows.items():
            ax.semilogy(range(len(r["ratio"])), r["ratio"], "o-", label=label)
        ax.axhline(0.30, color="grey", ls=":")
        ax.axhline(0.05, color="grey", ls="--")
        ax.set_title(case)
        ax.set_xlabel("trial")
        ax.set_xticks(range(len(r["ratio"])))
        ax.legend(fontsize=7)
    np.atleast_1d(axs)[0].set_ylabel("total MAE / DIARC")
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=120)
    if "nonrepeating" in res:
        fig, axs = plt.subplots(1, 2, figsize=(8, 3.5), sharey=True)
        for ax, (label, d) in zip(axs, res["nonrepeating"].items(), strict=True):
            for m in ("serial", "model", "robust"):
                ax.plot(d[m]["ratio"], "o-", label=m)
            ax.axhline(1.0, color="grey", ls=":")
            ax.set_title(label)
            ax.set_xlabel("trial")
        axs[0].set_ylabel("total MAE / no learning, same draw")
        axs[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "nonrepeating.png", dpi=120)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/ilc_methods")
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="helical-d1 only, no non-repeating")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {}
    d = M.design()
    print(d.format(), flush=True)
    d_ismc = M.design(base="ismc")
    print(d_ismc.format(), flush=True)
    res["design"] = {"diarc": d.to_dict(), "ismc": d_ismc.to_dict()}
    cert = freq.certify(controllers=("diarc", "ismc"))
    res["serial_certificate"] = {"sup": cert.sup, "holds": cert.holds}
    print(cert.format(), flush=True)
    res["contraction_ismc"] = contraction_ismc(d_ismc)
    print("ISMC contraction", json.dumps(res["contraction_ismc"]), flush=True)
    res["table"] = side_by_side(a.iterations, CASES[2:3] if a.quick else CASES)
    if not a.quick:
        res["nonrepeating"] = nonrepeating()
    (out / "ilc_methods.json").write_text(json.dumps(res, indent=1, default=str))
    (out / "ilc_methods.md").write_text(markdown(res) + "\n")
    figures(res, out)
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
