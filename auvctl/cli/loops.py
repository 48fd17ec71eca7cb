"""auvctl loops: the cascade of each dynamics law as python-control sees it.

Per actuated channel (surge, pitch, yaw), per law and per trim (straight leg, level turn,
helix; the belief plant, no disturbance: only what the vehicle knows): the inner velocity
loop (ν_d held: the law's whole linearisation around the belief plant) with its effective
proportional gain −∂τ/∂e, bandwidth, crossover and margins; and the kinematics loop, its
design bandwidth k_ξ·g/(1 − κ) beside the crossover and margins of the toolbox's whole
linearised loop opened at that actuator. A warning says when an inner loop is slower than
its kinematics loop (the cascade is inverted), when a disturbance line lies above an inner
loop's bandwidth, and when a loop has less than 30 deg of phase margin or is unstable as
linearised. Exit 0 (warnings do not fail it; with --strict a warning exits 1), 2 on bad
input.
"""

from __future__ import annotations

import argparse
import sys

from .. import files
from ..conventions import TRIMS
from ..errors import FieldError
from ..loops import analyse
from ..spec import RunSpec
from .common import (
    add_output_arguments,
    add_run_arguments,
    check_out_dir,
    locks_out,
    print_warnings,
    spec_from_args,
    use_agg,
)

NAME = "loops"
FIELDS = ("trajectory", "disturbance", "dt", "deviation", "seed", "model", "vehicle", "gains",
          "controller", "strict")


def register(sub) -> None:
    p = sub.add_parser(NAME, help="analyse each law's cascade (inner velocity and kinematics "
                                  "loops) with python-control",
                       description=__doc__.split("\n\n")[1])
    add_run_arguments(p, FIELDS, helps={
        "controller": "dynamics laws to analyse, comma-separated: diarc, ismc (default both; "
                      "larc is DIARC's loop with a feedforward on top: analyse diarc)",
        "strict": "exit 1 when the analysis warns (an inverted cascade, a slow inner loop, "
                  "a small phase margin) and 2 on a pre-run warning"})
    p.add_argument("--trims", default=",".join(TRIMS), metavar="TRIM[,TRIM]",
                   help=f"trims to linearise at, comma-separated from {', '.join(TRIMS)} "
                        f"(default all)")
    add_output_arguments(p, "write loops.txt, loops.json, loops_bode.png (inner loops), "
                            "loops_bode_actuator.png (the whole loop at each actuator) and "
                            "loops_step.png (inner step responses) here")
    p.set_defaults(func=run)


def _trims(text: str) -> tuple:
    names = tuple(t.strip() for t in str(text).split(",") if t.strip())
    if not names or any(n not in TRIMS for n in names):
        raise FieldError("trims", text, f"allowed: comma-separated from {', '.join(TRIMS)}")
    return names


def _laws(args: argparse.Namespace, spec: RunSpec) -> tuple:
    given = spec.controller if hasattr(args, "controller") else ("diarc", "ismc")
    if any(name not in ("diarc", "ismc") for name in given):
        raise FieldError("controller", ",".join(given), "allowed: diarc, ismc (larc runs "
                         "DIARC's loop: analyse diarc)")
    return tuple(spec.base_law(name) for name in dict.fromkeys(given))


@locks_out(NAME)
def run(args: argparse.Namespace) -> int:
    spec = spec_from_args(args, RunSpec(duration=1000.0))
    trims = _trims(args.trims)
    laws = _laws(args, spec)
    out_dir = check_out_dir(args.out) if args.out is not None else None
    built = spec.build()
    print_warnings(NAME, built)
    res = analyse(built.scenario, controllers=laws, trims=trims)
    doc = {"spec": spec.to_dict(), **res.to_dict()}
    if out_dir is not None:
        use_agg()
        from ..plots.loops import loops_figures
        payloads = files.figure_payloads(loops_figures(res))
        payloads += [("loops.txt", res.format() + "\n"),
                     ("loops.json", files.to_json(doc, indent=1) + "\n")]
        files.write_payloads(out_dir, payloads)
        print(f"auvctl {NAME}: wrote loops.txt, loops.json and 3 figures to {out_dir}",
              file=sys.stderr)
    if args.json:
        sys.stdout.write(files.to_json(doc) + "\n")
    else:
        print(res.format())
    return 1 if spec.strict and res.warnings else 0
