"""The comparison protocols of DIARC against ISMC, and DIARC's ablation (docs/protocol.md).

Each protocol is a named pair of laws on the paper's cases, with everything else shared
(plant, scenarios, kinematics law and its frozen gains, limits, dt):

* ``paper`` — the stated gain rule (``ISMCGains.from_diarc``): the same k_i, ε_i, D_max,
  d_cmax; ISMC's equivalent control keeps −Θλe (so its effective proportional gain is
  DIARC's plus Θ_i·λ), and each law's kinematics flow is the model it compensates with
  (DIARC's θ̂, ISMC's belief).
* ``matched_gain`` — only the proportional action matched: ISMC without −Θλe (effective gain
  −∂τ/∂e equal to DIARC's on every channel; ``auvctl loops`` checks it).
* ``matched_flow`` — only the flow matched: DIARC's kinematics flow on the belief, as ISMC's.
* ``matched`` — both (the fast compensation as the paper has it).
* ``tuned`` — gains that ``auvctl tune`` wrote; not run here (no shipped tuned gains yet).

The ablation switches off one part of DIARC at a time on the paper's gains: the parameter
adaptation θ̂ (all channels, then one channel; the fast compensation d̂ keeps adapting), the
fast dynamic compensation U_a2 = −d̂, the nonlinear robust term.
"""

from __future__ import annotations

import numpy as np

from .controllers import DIARC, ISMC, DIARCGains, ISMCGains
from .paper import CASES, PAPER_DURATION
from .scenarios import Scenario
from .simulator import SimulationError, simulate

__all__ = ["PROTOCOLS", "ABLATION", "protocol_laws", "ablation_laws", "run_protocols",
           "STATEMENTS"]

PROTOCOLS = ("paper", "matched_gain", "matched_flow", "matched")
STATEMENTS = {
    "paper": "the stated rule: same k, eps, D_max, d_cmax; ISMC keeps -Theta*lambda*e (its "
             "effective P gain is DIARC's + Theta_i*lambda); each law's flow is its own model",
    "matched_gain": "ISMC without -Theta*lambda*e: the same effective P gain -dtau/de",
    "matched_flow": "DIARC's kinematics flow on the belief (as ISMC's), not on theta_hat",
    "matched": "both: the same effective P gain and the same (belief) model in the flow",
}
ABLATION = ("paper gains", "adaptation off", "surge adaptation off", "pitch adaptation off",
            "yaw adaptation off", "fast compensation off", "robust term off")
NO_ROBUST_EPS = 1e12          # ε_i so large that h_i²/(4ε_i) vanishes


def protocol_laws(name: str) -> dict:
    """{"ismc": law, "diarc": law} of protocol ``name`` on the paper's gains."""
    gain = name in ("matched_gain", "matched")
    flow = name in ("matched_flow", "matched")
    return {"ismc": ISMC(ISMCGains(lam_in_equivalent=not gain)),
            "diarc": DIARC(DIARCGains(flow="belief" if flow else "estimate"))}


def ablation_laws() -> dict:
    """{row: DIARC law} of the ablation, the paper's gains with one part off."""
    off = {"surge": (False, True, True), "pitch": (True, False, True),
           "yaw": (True, True, False)}
    laws = {"paper gains": DIARC(),
            "adaptation off": DIARC(DIARCGains(adapt=(False, False, False)))}
    laws |= {f"{ch} adaptation off": DIARC(DIARCGains(adapt=a)) for ch, a in off.items()}
    laws["fast compensation off"] = DIARC(DIARCGains(fast=False))
    laws["robust term off"] = DIARC(DIARCGains(eps=(NO_ROBUST_EPS,) * 3))
    return laws


def _total(scenario: Scenario, law, progress, label: str) -> float:
    cb = None if progress is None else (lambda d, n: progress(label, d, n))
    try:
        return float(simulate(scenario, law, progress=cb, log_every=1000).metrics.total_mae)
    except SimulationError:
        return float("inf")         # a failure loses every comparison (docs/protocol.md)


def n_runs(cases) -> int:
    """Runs :func:`run_protocols` adds to the paper's: matched_gain's ISMC, matched_flow's
    DIARC, and the ablation rows but the paper's gains, per case."""
    return len(cases) * (2 + len(ABLATION) - 1)


def _ratio(d: float, i: float):
    """DIARC/ISMC, or None when either law failed (a failure is reported by its total)."""
    return d / i if np.isfinite(d) and np.isfinite(i) else None


def run_protocols(paper_totals: dict, duration: float = PAPER_DURATION,
                  progress=None) -> dict:
    """Per case, each protocol's totals and the DIARC ablation.

    ``paper_totals``: {case: {"ismc": total, "diarc": total}} of the paper's runs (reused:
    the ``paper`` protocol and the ablation's first row are those runs). ``progress(label,
    done, total)`` per chunk of each run.

    Returns {"protocols": {name: {"statement", "cases": {case: {"ismc", "diarc",
    "diarc_over_ismc"}}}}, "ablation": {case: {row: total}}}.
    """
    protocols = {name: {"statement": STATEMENTS[name], "cases": {}} for name in PROTOCOLS}
    ablation = {}
    abl = ablation_laws()
    ismc_gain = protocol_laws("matched_gain")["ismc"]
    diarc_flow = protocol_laws("matched_flow")["diarc"]
    for case, paper in paper_totals.items():
        traj, dist, _ = CASES[case]
        sc = Scenario.paper(traj, disturbance=dist, duration=duration)
        ismc_m = _total(sc, ismc_gain, progress, f"ismc (matched gain) on {case}")
        diarc_f = _total(sc, diarc_flow, progress, f"diarc (matched flow) on {case}")
        pairs = {"paper": (paper["ismc"], paper["diarc"]),
                 "matched_gain": (ismc_m, paper["diarc"]),
                 "matched_flow": (paper["ismc"], diarc_f), "matched": (ismc_m, diarc_f)}
        for name, (i, d) in pairs.items():
            protocols[name]["cases"][case] = {"ismc": i, "diarc": d,
                                              "diarc_over_ismc": _ratio(d, i)}
        row = {"paper gains": paper["diarc"]}
        for label, law in abl.items():
            if label != "paper gains":
                row[label] = _total(sc, law, progress, f"diarc ({label}) on {case}")
        ablation[case] = row
    return {"protocols": protocols, "ablation": ablation}


def markdown(doc: dict) -> str:
    """The protocols and the ablation as markdown tables (tables.md; lines ≤ 100 characters)."""
    import textwrap
    cases = list(doc["ablation"])
    out = ["## DIARC against ISMC under each protocol (total MAE, t ≥ 100 s)", "",
           "| protocol | case | ISMC | DIARC | DIARC/ISMC |", "|---|---|---|---|---|"]
    for name, p in doc["protocols"].items():
        for c in cases:
            v = p["cases"][c]
            r = v["diarc_over_ismc"]
            out.append(f"| {name} | {c} | {v['ismc']:.4f} | {v['diarc']:.4f} | "
                       + ("—" if r is None else f"{r:.2f}") + " |")
    out.append("")
    for n in doc["protocols"]:
        out += textwrap.wrap(f"- **{n}**: {STATEMENTS[n]}", width=100, subsequent_indent="  ")
    out += ["", "## DIARC ablation (total MAE, t ≥ 100 s, as a multiple of the paper's gains)",
            "", "| row | " + " | ".join(cases) + " |", "|---|" + "---|" * len(cases)]
    for row in ABLATION:
        cells = []
        for c in cases:
            v, ref = doc["ablation"][c][row], doc["ablation"][c]["paper gains"]
            cells.append(f"{v:.4f}" if row == "paper gains" else f"×{v / ref:.3f}")
        out.append(f"| {row} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"
