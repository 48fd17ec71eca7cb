"""``--data DIR`` of ilc-check and ilc-design: recorded learning trials, read as a user has
them (the folder ``simulate --controller larc --out DIR`` writes), and the run they belong to.

The trials measure one loop: the vehicle, trajectory, disturbance model, belief and base-law
gains they were recorded with. Those fields come from the folder's config.json; a flag that
names another value is refused (the measured model error would belong to another loop). The
learning design under test (--ilc-gains, --ilc-cutoff) is free: the data measure the loop,
not the design.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import files
from ..errors import FieldError
from ..measured import MIN_TRIALS, Record, record
from ..spec import RunSpec
from .common import FLAGS, check_config_trust, given_fields, int_field

# what the recorded loop is: taken from the data, and a flag must agree with it
LOOP_FIELDS = ("trajectory", "disturbance", "dt", "deviation", "seed", "model", "vehicle",
               "gains", "base")


def add_data_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", metavar="DIR", default=None,
                   help="recorded learning trials: the folder of simulate --controller larc "
                        "--out DIR (2 trials or more). The model error they measure is added "
                        "to the bound; the vehicle, trajectory, disturbance, belief and base "
                        "law come from the folder")
    p.add_argument("--data-trials", metavar="N", default=str(MIN_TRIALS),
                   help=f"use the first N recorded trials (default {MIN_TRIALS}: trials 0 and "
                        "1; 3 or more also measure how the trial map changes between trials)")
    p.add_argument("--trust-config", action="store_true",
                   help="with --data, run the Python files its config.json names (model, "
                        "trajectory or disturbance) even though they changed since the run")


def _loop_spec(command: str, args, folder: Path) -> RunSpec:
    cfg_path = folder / "config.json"
    if not cfg_path.is_file():
        raise FieldError("data", str(folder), "holds no config.json: not a folder written by "
                         "simulate --out (record trials with simulate --controller larc "
                         "--out DIR)")
    check_config_trust(command, "data", cfg_path, args.trust_config)
    try:
        spec = files.load_config(cfg_path)["spec"]
    except FieldError as exc:
        raise FieldError("data", str(folder), f"its config.json: {exc.why}") from None
    for name in given_fields(args):
        if name not in LOOP_FIELDS:
            continue
        given = RunSpec().replace(**{name: RunSpec.parse(name, getattr(args, name))})
        if given.to_dict()[name] != spec.to_dict()[name]:
            raise FieldError("data", str(folder), f"was recorded with {FLAGS[name]} "
                             f"{spec.to_dict()[name]}, not {getattr(args, name)}: its trials "
                             f"measure another loop (drop {FLAGS[name]}, or record trials "
                             "with it)")
    return spec


def data_spec(command: str, args, base: RunSpec) -> tuple[RunSpec, Path | None]:
    """The RunSpec the command certifies: ``base`` with the recorded loop's fields when
    --data is given (a conflicting flag refused), then the flags."""
    if args.data is None:
        return base, None
    folder = Path(args.data)
    if not folder.is_dir():
        raise FieldError("data", args.data, "is not a folder (give the --out folder of "
                         "simulate --controller larc)")
    loop = _loop_spec(command, args, folder)
    return base.replace(**{f: getattr(loop, f) for f in LOOP_FIELDS}), folder


def data_record(args, folder: Path | None, base_law: str) -> Record | None:
    """The first --data-trials trials of the learning run in ``folder`` on ``base_law``."""
    if folder is None:
        return None
    n = int_field("data_trials", args.data_trials, MIN_TRIALS)
    try:
        case = files.read_case(folder)
    except FieldError as exc:
        raise FieldError("data", str(folder), exc.why) from None
    runs = [lr for lr in (case.learning or {}).values() if lr.base == base_law]
    if not runs:
        raise FieldError("data", str(folder), f"holds no learning trials on {base_law} (record "
                         f"them with simulate --controller larc --base {base_law} --out DIR)")
    return record(runs[0], n, source=str(folder), field_name="data")
