"""auvctl ilc-check: the frequency-domain convergence certificate of the serial ILC.

Prints, per base law, trim and path-frame axis, two sufficient conditions over the candidate
plants around the belief and over frequency (auvctl.frequency.certify): contraction rows,
the supremum of |Q(jω)|·|1 − L·C(jω)| (and σ̄ of the coupled map Q(I − C·L)): the trials
converge; and monotone rows, the largest predicted ratio of one trial's error norm to the
previous one's over the first 5 trials: the error also falls from trial to trial. Both are
sufficient, not necessary: a design that fails them may still converge. Only what a user has
is used: the belief, its declared bounds and the --disturbance model at zero phases; the true
plant and the drawn phases are never read. Without --data the certificate is for the frozen
linearised trial map: the model error is not covered, and L = 1.9 on DIARC passes it while
its simulated trials grow (0.921, 1.092, 1.216, 1.166). --data DIR (recorded learning
trials: simulate --controller larc --out DIR) measures the model error on them and adds it
(rows "measured"); the law, vehicle, trajectory and belief are then the recorded ones. Exit 0
when the certificate holds (every row < 1), 1 when it does not, 2 on bad input or, with
--strict, on a pre-run warning (gains or disturbance that do not fit the vehicle; nothing is
computed). With no options: the paper's helical dive with Disturbance 1, the serial law's
default gains and cut-off, both base laws (DIARC, the paper's LARC, and ISMC); --base
certifies one.
"""

from __future__ import annotations

import argparse
import sys

from .. import files
from ..frequency import certify
from ..spec import BASES, RunSpec
from .common import (
    add_output_arguments,
    add_run_arguments,
    add_workers_argument,
    check_out_dir,
    locks_out,
    print_warnings,
    spec_from_args,
    use_agg,
    workers_from,
)
from .data import add_data_arguments, data_record, data_spec

NAME = "ilc-check"
FIELDS = ("trajectory", "disturbance", "dt", "deviation", "seed", "model", "vehicle", "gains",
          "base", "ilc_gains", "ilc_cutoff", "strict")


def register(sub) -> None:
    p = sub.add_parser(NAME, help="certify the serial ILC design in the frequency domain",
                       description=__doc__.split("\n\n")[1])
    add_run_arguments(p, FIELDS, helps={
        "base": "certify the learning on this base dynamics law only: diarc (the paper's "
                "LARC) or ismc (default: both, each in its own rows)"})
    add_data_arguments(p)
    add_workers_argument(p, "the linearisations (one law and trim per process)")
    add_output_arguments(p, "write ilc_certificate_bound.png, ilc_certificate_nyquist.png, "
                            "certificate.txt and certificate.json here")
    p.set_defaults(func=run)


@locks_out(NAME)
def run(args: argparse.Namespace) -> int:
    base, folder = data_spec(NAME, args, RunSpec(duration=1000.0))
    spec = spec_from_args(args, base)
    out_dir = check_out_dir(args.out) if args.out is not None else None
    data = data_record(args, folder, spec.base)
    workers_from(args)                            # a bad --workers before any work
    built = spec.build()
    print_warnings(NAME, built)
    # the base laws with the spec's gains (--gains), as the learning runs use them; with
    # --data the law the trials were recorded on
    one = hasattr(args, "base") or data is not None
    laws = tuple(spec.base_law(b) for b in ((spec.base,) if one else BASES))
    cfg = spec.learning_law()
    cert = certify(built.scenario, gains=cfg.gains, cutoff_hz=cfg.cutoff_hz, order=cfg.order,
                   controllers=laws, data=data, workers=workers_from(args))
    if out_dir is not None:
        use_agg()
        payloads = files.figure_payloads(files.certificate_figures(cert))
        payloads += [("certificate.txt", cert.format() + "\n"),
                     ("certificate.json", files.to_json(cert.to_dict(), indent=1) + "\n")]
        files.write_payloads(out_dir, payloads)
    if args.json:
        sys.stdout.write(files.to_json({"runs": [], "certificate": cert.to_dict(),
                                        "spec": spec.to_dict()}) + "\n")
    else:
        print(cert.format())
    return 0 if cert.holds else 1
