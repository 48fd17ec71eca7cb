"""What limits DIARC against ISMC: the evidence behind the README's "Results" section.

1. DIARC variants on the paper's four cases: the paper's gains, adaptation off, a slow
   converging least-squares estimator, ρ_M = 10⁵, τ_f = 1 s, d_cmax × 10 (never used as the
   paper's DIARC row: these are diagnostics).
2. Monte Carlo on the helical dive with Disturbance 1 (seed 2, 100 samples, as
   ``auvctl montecarlo --runs 100 --seed 2``): the samples where DIARC loses the path are
   re-run started on the path, to show that the failures are start-up transients.
3. The same Monte Carlo with gentler shared kinematics gains (k2 = k3 = 3, Δ = 3 m).

Run:  python examples/diarc_evidence.py [--quick] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys

import auvctl
from auvctl import DIARC, DIARCGains
from auvctl.guidance import KinematicsGains
from auvctl.montecarlo import run_montecarlo, sample_draws, sample_scenario

CASES = (("combined", 1), ("combined", 2), ("helical", 1), ("helical", 2))
VARIANTS = {
    "ismc": "ismc",
    "diarc (paper gains)": DIARC(),
    "diarc, adaptation off": DIARC(DIARCGains(adapt=False)),
    "diarc, converging LS": DIARC(DIARCGains(alpha=(0.01,) * 3, nu_norm=(0.01,) * 3,
                                             gamma0=(1e4,) * 3, rho_M=(1e6,) * 3)),
    "diarc, rho_M = 1e5": DIARC(DIARCGains(rho_M=(1e5,) * 3)),
    "diarc, tau_f = 1 s": DIARC(DIARCGains(tau_f=1.0)),
    "diarc, d_cmax x 10": DIARC(DIARCGains(dc_max=(100.0, 200.0, 100.0))),
}


def variants_table(cases, duration):
    print("1. Total MAE (MSE) over t >= 100 s on the paper's cases")
    print(f"{'variant':24s}" + "".join(f"{t}-d{d:<10}" for t, d in cases))
    for name, law in VARIANTS.items():
        cells = []
        for traj, dist in cases:
            r = auvctl.simulate(auvctl.Scenario.paper(traj, dist, duration=duration), law)
            cells.append(f"{r.metrics.total_mae:6.3f} ({r.metrics.total_mse:6.3f})")
        print(f"{name:24s}" + "  ".join(cells), flush=True)


def total(sc, law):
    try:
        return auvctl.simulate(sc, law).metrics.total_mae
    except auvctl.SimulationError:
        return float("inf")


def montecarlo(runs, workers, duration, gains=None):
    base = auvctl.Scenario.paper("helical", 1, duration=duration,
                                 **({"kinematics": gains} if gains else {}))
    return base, run_montecarlo(base, controllers=("ismc", "diarc"), runs=runs, seed=2,
                                workers=workers, startup_blend=False)


def summary_line(res):
    s = res.summary
    return "  ".join(f"{c}: median {s[c]['total_mae']['median']:.3f}, p95 "
                     f"{s[c]['total_mae']['p95']:.3f}, worst {s[c]['total_mae']['worst']:.3f}"
                     for c in ("ismc", "diarc"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="one case, 6 samples, 150 s (a smoke test)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    duration, runs = (150.0, 6) if args.quick else (1000.0, 100)
    cases = CASES[2:3] if args.quick else CASES

    variants_table(cases, duration)

    base, res = montecarlo(runs, args.workers, duration)
    print(f"\n2. Monte Carlo, helical dive, Disturbance 1, seed 2, {runs} samples, frozen gains")
    print("   " + summary_line(res))
    diarc = res.total_mae["diarc"]
    bad = [i for i, v in enumerate(diarc) if not v < 5.0]
    print(f"   DIARC total MAE > 5 in {len(bad)} samples: {bad}")
    for i in bad:
        sc = sample_scenario(base, sample_draws(2, i, len(base.disturbance.phase)))
        x0 = list(sc.x0)
        x0[0:3] = sc.trajectory.position(0.0)
        on_path = total(sc.replace(x0=tuple(x0)), "diarc")
        print(f"   sample {i}: {diarc[i]:8.3f} from its start, {on_path:6.3f} started on the path")

    gentle = KinematicsGains(k1=4.0, k2=3.0, k3=3.0, delta_y=3.0, delta_z=3.0)
    _, res2 = montecarlo(runs, args.workers, duration, gentle)
    print(f"\n3. Same Monte Carlo with k2 = k3 = 3, Δ = 3 m\n   {summary_line(res2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
