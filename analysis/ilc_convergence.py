"""Frequency-domain certificate of the serial ILC (Eqs. 3-4) on the paper's helical dive.

Writes into ``--out`` (default ``out/analysis``):

* ``certificate.txt`` / ``certificate.json`` — the default design (SerialILC's defaults),
  sweep of cutoffs and orders, model-vs-data and predicted-vs-measured contraction;
* ``bound.png`` — |Q|·|1 − L_i C_ii| per axis and σ̄ of the coupled map, per trim and law;
* ``nyquist.png`` — L·C(jω) against the disc |1 − z| < 1;
* ``model_vs_data_<law>.png``, ``contraction.png``.

Usage: ``python analysis/ilc_convergence.py [--out DIR] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np

from auvctl import frequency as fq
from auvctl import plots as pf
from auvctl.files import to_json


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/analysis")
    ap.add_argument("--quick", action="store_true",
                    help="no random beliefs and a short sweep (for a smoke test)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    warnings.simplefilter("ignore", FutureWarning)
    n_random = 0 if args.quick else 3
    t0 = time.perf_counter()
    workers = min(2, os.cpu_count() or 1)          # the linearisations in processes
    cert = fq.certify(n_random=n_random, workers=workers)
    text = [cert.format(), ""]
    rows = fq.sweep(cutoffs_hz=(0.1, 0.25, 1.0, 2.0) if args.quick else
                    (0.05, 0.1, 0.15, 0.25, 0.5, 1.0, 2.0),
                    orders=(2,) if args.quick else (1, 2, 4), n_random=n_random)
    text.append("Sweep (sup over laws, trims, axes, beliefs):")
    text.append(f"{'cutoff Hz':>9s} {'order':>5s} {'sup':>7s}  holds  worst")
    for r in rows:
        w = r["worst"]
        text.append(f"{r['cutoff_hz']:9.3g} {r['order']:5d} {r['sup']:7.4f}  "
                    f"{'yes' if r['holds'] else 'NO ':5s}  {w['controller']} {w['trim']} "
                    f"{w['axis']} at {w['omega_peak']:.3g} rad/s")
    # model against data (empirical FRD under Disturbance 1, averaged disturbed linearisation)
    text += ["", "Model vs data, helix trim under Disturbance 1 (max |C_model − C_data|):"]
    for law in ("ismc", "diarc"):
        frd = fq.empirical_response("helix", law, disturbed=True)
        lin = fq.linearize("helix", law, operating="disturbed")
        H = np.transpose(np.asarray(frd.frdata), (2, 0, 1))
        err = np.abs(H - lin.response(frd.omega)).max(axis=(1, 2))
        text.append(f"  {law}: ≤ 1 rad/s {err[frd.omega <= 1].max():.3f}, up to "
                    f"{frd.omega[-1]:.2f} rad/s {err.max():.3f}")
        pf.model_vs_data(lin, frd).savefig(out / f"model_vs_data_{law}.png", dpi=120)
    # predicted vs measured contraction
    meas = [fq.measured_contraction(controller=law) for law in ("ismc", "diarc")]
    text += ["", "Per-trial contraction at 0.3 rad/s, helix trim model (trials 1-4):"]
    for m in meas:
        for a, axis in enumerate(fq.AXES):
            pr = [p[a] for p in m["predicted"]]
            me = [p[a] for p in m["measured"]]
            ok = all(fq.agreement(p, q) for p, q in zip(pr, me, strict=True))
            text.append(f"  {m['controller']:5s} {axis:8s} predicted "
                        + " ".join(f"{v:.3f}" for v in pr) + "  measured "
                        + " ".join(f"{v:.3f}" for v in me) + f"  {'agree' if ok else 'DIFFER'}")
        if "theta_hat_spread" in m:
            text.append("        max |θ̂_j − θ̂_1| over t ≥ 100 s per trial: "
                        + " ".join(f"{v:.3g}" for v in m["theta_hat_spread"]))
    text.append(f"\n(total {time.perf_counter() - t0:.1f} s)")
    report = "\n".join(text)
    (out / "certificate.txt").write_text(report + "\n", encoding="utf-8")
    (out / "certificate.json").write_text(to_json(
        {"certificate": cert.to_dict(), "sweep": rows, "contraction": meas}, indent=1),
        encoding="utf-8")
    pf.convergence_bound(cert).savefig(out / "bound.png", dpi=120)
    pf.nyquist_disc(cert).savefig(out / "nyquist.png", dpi=120)
    pf.contraction(meas).savefig(out / "contraction.png", dpi=120)
    print(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
