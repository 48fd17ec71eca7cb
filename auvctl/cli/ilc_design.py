"""auvctl ilc-design: design the learning filter L and the Q filter for a case.

Chooses L = γ·Ĉ⁻¹ (an approximate inverse of the belief closed loop's map C within the
learning bandwidth, per path-frame axis and coupled) and Q (cutoff, order) that make the
predicted per-trial contraction at the disturbance line as small as possible, subject to the
frequency-domain certificate (sup of |Q|·|1 − L·C| and σ̄ of the coupled map Q(I − C·L)
≤ 1 − margin, a sufficient condition) over candidate plants around the belief
(auvctl.learning.design; the same contraction and monotone rows as ilc-check). Prints the
design, its certificate, the bound with and without the model error and the predicted
contraction; exit 0 when a certified design exists, 1 when not,
2 on bad input or, with --strict, on a pre-run warning (gains or disturbance that do not fit
the vehicle; nothing is computed). With no options: the paper's helical dive with
Disturbance 1, base DIARC. --data DIR (recorded learning trials, simulate --controller larc
--out DIR) adds the model error they measure to every candidate's bound and prints the
measured per-trial contraction; the law, vehicle, trajectory and belief are then the
recorded ones. The truth is never read.
"""

from __future__ import annotations

import argparse
import sys

from .. import files
from ..errors import FieldError
from ..learning import design
from ..spec import RunSpec
from .common import (
    add_output_arguments,
    add_run_arguments,
    add_workers_argument,
    check_out_dir,
    locks_out,
    print_warnings,
    spec_from_args,
    workers_from,
)
from .data import add_data_arguments, data_record, data_spec

NAME = "ilc-design"
FIELDS = ("trajectory", "disturbance", "dt", "deviation", "seed", "model", "vehicle", "gains",
          "base", "strict")


def register(sub) -> None:
    p = sub.add_parser(NAME, help="design L and Q for the model-based learning law, certified",
                       description=__doc__.split("\n\n")[1])
    add_run_arguments(p, FIELDS)
    p.add_argument("--margin", default="0.1",
                   help="certificate margin: every bound must be <= 1 - margin (default 0.1)")
    add_data_arguments(p)
    add_workers_argument(p, "the linearisations (one trim per process)")
    add_output_arguments(p, "write design.txt and design.json here")
    p.set_defaults(func=run)


def _margin(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not 0 <= v < 1:
        raise FieldError("margin", text, "must be a number in [0, 1)")
    return v


@locks_out(NAME)
def run(args: argparse.Namespace) -> int:
    base, folder = data_spec(NAME, args, RunSpec(duration=1000.0))
    spec = spec_from_args(args, base)
    margin = _margin(args.margin)
    out_dir = check_out_dir(args.out) if args.out is not None else None
    data = data_record(args, folder, spec.base)
    workers_from(args)                            # a bad --workers before any work
    built = spec.build()
    print_warnings(NAME, built)
    d = design(built.scenario, base=spec.base_law(), margin=margin, data=data,
               workers=workers_from(args))
    if out_dir is not None:
        files.write_payloads(out_dir, [("design.txt", d.format() + "\n"),
                                       ("design.json", files.to_json(d.to_dict(), indent=1)
                                        + "\n")])
    if args.json:
        sys.stdout.write(files.to_json({"runs": [], "design": d.to_dict(),
                                        "spec": spec.to_dict()}) + "\n")
    else:
        print(d.format())
    return 0 if d.holds else 1
