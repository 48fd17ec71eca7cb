"""``auvctl simulate``: run one or more controllers on one case and report the paper's metrics.

Defaults are :class:`auvctl.spec.RunSpec`'s: helical trajectory, Disturbance 1, ISMC, 1000 s
at dt = 0.01 s, the paper's parameter deviation. ``--config DIR/config.json`` re-runs a saved
run exactly; it can be combined only with ``--out``, ``--json`` and ``--sim-path`` (which
change where results go and how fast they come, not what they are).

Exit codes: 0 success; 1 the simulation failed (non-finite state), an output could not be
written, or under ``--strict`` an after-run verdict (a bound violated after t = 100 s, a
divergence); 2 bad input, and under ``--strict`` a pre-run warning (the gains or the
disturbance do not fit the vehicle, :mod:`auvctl.prerun`). Everything is validated before
the first step is simulated, and outputs are written only after every run succeeded.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from .. import budget, files
from ..errors import FieldError
from ..learning import DEFAULT_KEEP_TRIALS, LearningError, learn
from ..learning.driver import kept_count
from ..report import format_report
from ..simulator import simulate
from ..startup import blend_info, blend_input
from .common import (
    CONFIG_COMPATIBLE,
    FLAGS,
    Progress,
    add_output_arguments,
    add_run_arguments,
    check_config_trust,
    check_out_dir,
    given_fields,
    locks_out,
    one_line,
    print_warnings,
    report_verdicts,
    spec_from_args,
    use_agg,
    verdicts,
)

NAME = "simulate"


def register(sub) -> None:
    p = sub.add_parser(
        NAME, help="run controllers on one case and report the paper's metrics",
        description="Run one or more controllers on one case; print MAE/MSE laid out like the "
                    "paper's Tables 1-4 (t >= 100 s; positions in m, angles in deg), bound "
                    "violations and input saturation. Exit 0 ok; 1 simulation failed, or with "
                    "--strict a bound violated after t = 100 s or a divergence (after the "
                    "run); 2 bad input, or with --strict a pre-run warning (gains or "
                    "disturbance that do not fit the vehicle; nothing is simulated).")
    add_run_arguments(p)
    add_output_arguments(p, "write timeseries.nc (netCDF: every run's time series, the learned "
                            "shifts; every 0.25 s unless --full or --log-dt), the figures "
                            "(PNG; auvctl plot DIR redraws them), metrics.json and config.json")
    p.add_argument("--full", action="store_true",
                   help="with --out, store every sample of the time series (default every "
                        f"{files.STORED_DT:g} s, 4 Hz; the metrics always use every sample)")
    p.add_argument("--keep-trials", metavar="N|all", default=None,
                   help="learning trials whose time series are kept in memory and written "
                        f"(default {DEFAULT_KEEP_TRIALS}: every trial of a run of up to "
                        f"{DEFAULT_KEEP_TRIALS}, else the first and the last "
                        f"{DEFAULT_KEEP_TRIALS // 2}; 'all': every one); the metrics of every "
                        "trial are reported and written whatever it is, and memory does not "
                        "grow with --iterations")
    p.add_argument("--config", metavar="FILE",
                   help="re-run a saved config.json exactly (only --out, --json and --sim-path "
                        "may be added)")
    p.add_argument("--trust-config", action="store_true",
                   help="with --config, run the Python files the config names (trajectory, "
                        "disturbance, model, learning law) even when their SHA-256 differs "
                        "from the recorded one or is not recorded (default: refuse; see "
                        "docs/security.md)")
    p.set_defaults(func=run)


def _spec(args):
    if args.config is None:
        return spec_from_args(args), None
    given = [FLAGS[f] for f in given_fields(args) if f not in CONFIG_COMPATIBLE]
    if given:
        raise FieldError("config", args.config, f"cannot be combined with {', '.join(given)} "
                         "(the config fixes the run; only --out, --json and --sim-path may be "
                         "added)")
    check_config_trust(NAME, "config", args.config, args.trust_config)
    try:
        cfg = files.load_config(args.config)
    except FieldError as exc:          # the file's own complaint, on --config
        raise FieldError("config", args.config, exc.why) from None
    spec = cfg["spec"]
    if hasattr(args, "sim_path"):
        spec = spec.replace(sim_path=args.sim_path)
    return spec, cfg


def _compare_record(cfg: dict, run) -> list:
    """Warnings where a re-run from ``cfg`` may differ from the recorded run."""
    warnings = []
    old = cfg.get("scenario")
    if isinstance(old, dict):
        new = files.jsonable(run.scenario.to_dict())
        if "vehicle" not in old and (new.get("vehicle") or {}).get("path") is None:
            new.pop("vehicle", None)   # a record from before model files: the paper's vehicle
        if (old.get("vehicle") or {}).get("sha256") != (new.get("vehicle") or {}).get("sha256"):
            old.pop("vehicle", None)   # an edited model file: said below, by name
            new.pop("vehicle", None)
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        recorded = cfg.get("files") or {}
        edited = sorted(kind for kind, rec in run.files.items()
                        if (recorded.get(kind) or {}).get("sha256") != rec.get("sha256"))
        if diff:
            why = (f"the {', '.join(edited)} file(s) it names are not the recorded ones"
                   if edited else "library defaults changed since the run was saved?")
            warnings.append(f"the rebuilt scenario differs from the recorded one in {diff} "
                            f"({why})")
    for kind, rec in run.files.items():
        old_rec = (cfg.get("files") or {}).get(kind) or {}
        if old_rec.get("sha256") and old_rec["sha256"] != rec["sha256"]:
            warnings.append(f"{kind} file {rec['path']!r} changed since the run was saved: "
                            "this run uses it as it is now, so its results may differ")
    old_v = cfg.get("versions") or {}
    now_v = files.versions()
    changed = [f"{k} {old_v[k]} -> {now_v[k]}" for k in now_v
               if k in old_v and old_v[k] != now_v[k]]
    if changed:
        warnings.append("versions differ from the recorded run: " + ", ".join(changed))
    return warnings


def _keep_trials(text) -> int | None:
    """``--keep-trials``: an integer ≥ 2, or ``all`` (None: every trial)."""
    if text is None:
        return DEFAULT_KEEP_TRIALS
    if str(text).strip().lower() == "all":
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    if value is None or value < 2:
        raise FieldError("keep_trials", text, "must be an integer >= 2 (trial 0 and the "
                         "last at least) or 'all'")
    return value


def _verdicts(results: list, seen: dict) -> list:
    """The after-run verdicts of ``results`` in order: a trial whose series was not kept
    has the ones found on its series while it was in memory (``seen``)."""
    out = []
    for r in results:
        kept = r.info.get("series_kept", True)
        out += verdicts([r]) if kept else seen.get((r.controller, int(r.iteration)), [])
    return out


def _reused(built) -> dict:
    """{k: j}: the plain controller k that is learning controller j's base law, with the
    same gains and start-up blend and no resumed feedforward: its run is j's trial 0 bit for
    bit (tests/test_cli.py checks it), so it is taken from there, not simulated twice."""
    spec = built.spec
    learners = [j for j in range(len(spec.controller)) if built.learns(j)]
    if built.ilc_init is not None or not learners:
        return {}
    return {k: learners[0] for k, name in enumerate(spec.controller)
            if not built.learns(k) and name == spec.base}


def _fill_reused(results: list, slots: dict, reused: dict, learning: list, spec,
                 startup) -> list:
    """``results`` with each reused slot filled by the learning run's trial 0 under the
    plain controller's name (dropped when that trial did not run)."""
    for k, at in slots.items():
        name = spec.controller[reused[k]]
        trial0 = next((lrn.trials[0] for lrn in learning
                       if lrn.trials and lrn.trials[0].controller == name
                       and lrn.trials[0].iteration == 0), None)
        if trial0 is not None:
            info = {key: v for key, v in trial0.info.items() if key != "learning"}
            results[at] = dataclasses.replace(trial0, controller=spec.controller[k],
                                              iteration=0,
                                              info={**info, "startup_blend": startup})
    return [r for r in results if r is not None]


@locks_out(NAME)
def run(args: argparse.Namespace) -> int:
    err = sys.stderr
    keep = _keep_trials(getattr(args, "keep_trials", None))
    spec, cfg = _spec(args)
    built = spec.build()
    out_dir = check_out_dir(args.out) if args.out is not None else None
    notes = list(built.notes) + (_compare_record(cfg, built) if cfg is not None else [])
    notes += _gain_notes(built)
    spec = built.spec
    # the start-up blend (auvctl.startup): T when applied, None when off or a paper start
    startup = blend_info(built.scenario, spec.startup_time) if spec.startup_blend else None
    if spec.startup_blend and startup is None:
        notes.append("start-up blend not applied: trajectory and initial state are a paper "
                     "case's (the paper's numbers are kept)")
    blend = blend_input(built.scenario, startup) if startup is not None else None
    print_warnings(NAME, built)
    for w in notes:
        print(f"auvctl {NAME}: note: {w}", file=err)

    sc, results, learning, failure = built.scenario, [], [], None
    seen: dict = {}        # verdicts of each learning trial, found while its series is held
    if args.full and spec.log_dt is not None:
        raise FieldError("log_dt", spec.log_dt, "cannot be combined with --full (--full "
                         "stores every sample)")
    # The stored rate: with --out every STORED_DT s unless --full or --log-dt (the metrics,
    # bounds and saturation always use every sample).
    every = (files.stored_every(sc.dt) if out_dir is not None and not args.full
             and spec.log_dt is None else spec.log_every)
    reused, slots = _reused(built), {}
    trials = [spec.iterations + 1 if built.learns(k) else 0 if k in reused else 1
              for k in range(len(built.laws))]
    # refused up front when it cannot fit this machine's memory (auvctl.budget): a learning
    # controller holds the series of the trials it keeps, the others' metrics only
    held = [kept_count(n, keep) if built.learns(k) else n for k, n in enumerate(trials)]
    est = budget.estimate_runs(sc.n_steps, sum(trials), spec.sim_path, every, kept=sum(held))
    # the flag named: the one further above its default (trials 2, duration 1000 s)
    many = (any(built.learns(k) for k in range(len(built.laws)))
            and kept_count(spec.iterations + 1, keep) / 2 > spec.duration / 1000.0)
    budget.check_fits(est, "iterations" if many else "duration",
                      spec.iterations if many else spec.duration)
    if est.long and not args.quiet:
        print(f"auvctl {NAME}: plan: {est.plan()}", file=err)
    bar = Progress(NAME, sum(trials), unit="run", quiet=args.quiet)
    try:
        for k, law in enumerate(built.laws):
            done = sum(trials[:k])
            name = spec.controller[k]
            bar.set_label(f"{name} on {sc.name}")
            if k in reused:                   # the learning controller's trial 0 (below)
                slots[k] = len(results)
                results.append(None)
                continue
            if not built.learns(k):
                # --strict's after-run verdicts come once every run is reported (verdicts)
                res = simulate(sc, law, ilc=blend, strict=False, path=spec.sim_path,
                               progress=lambda d, n, b=done: bar(b + d / n),
                               log_every=every)
                for note in res.info.get("notes", []):
                    print(f"auvctl {NAME}: note: {note}", file=err)
                results.append(dataclasses.replace(
                    res, info={**res.info, "startup_blend": startup}))
                continue
            try:                              # every law through the one driver
                res = learn(sc, **{**built.learning_arguments(k), "strict": False,
                                   "log_every": every},
                            name=name, progress=lambda d, n, b=done: bar(b + d),
                            keep_trials=keep, on_trial=lambda r: seen.__setitem__(
                                (r.controller, int(r.iteration)), verdicts([r])))
            except LearningError as exc:     # keep and write the trials already done
                res, failure = exc.result, exc
            learning.append(res)
            results += res.history            # every trial: the kept ones with their series
            if failure is not None:
                break
    finally:
        wall = bar.close()
    results = _fill_reused(results, slots, reused, learning, spec, startup)
    if not args.quiet:
        print(f"auvctl {NAME}: {len(results)} run(s) in {wall:.1f} s", file=err)
    if not results:
        raise failure

    summary = files.summary(results, built.spec)
    written = []
    if out_dir is not None:
        use_agg()
        config = files.make_config(built.spec, results, built.files, command=NAME,
                                   extra={"startup_blend": startup, "keep_trials": keep})
        written = _save(out_dir, results, config, learning, summary)   # WriteError: exit 1
        print(f"auvctl {NAME}: wrote {len(written)} files to {out_dir}", file=err)
    if args.json:
        doc = {"runs": summary["runs"], "case": summary["case"], "spec": built.spec.to_dict(),
               "out": str(out_dir) if out_dir is not None else None,
               "files": [p.name for p in written], "notes": notes,
               "startup_blend": startup}
        sys.stdout.write(files.to_json(doc) + "\n")
    else:
        print(format_report(summary, sc))
        if startup is not None:
            print(f"start-up blend: the initial cross-track and vertical error is removed "
                  f"smoothly over {startup:g} s (same for every controller; auvctl.startup)")
    sys.stdout.flush()
    if failure is not None:
        print(f"auvctl {NAME}: simulation failed: {one_line(failure)} (the {len(results)} "
              "trial(s) done are reported" + (" and written" if out_dir else "") + ")",
              file=err)
        return 1
    return report_verdicts(NAME, _verdicts(results, seen), spec.strict)


def _gain_notes(built) -> list:
    """A note when a learning gain exceeds 1: outside the range the paper assumes (Eq. 4's
    L in (0, 1]), which the certificate, not a range check, judges."""
    if not any(built.learns(k) for k in range(len(built.laws))):
        return []
    gains = getattr(built.spec.learning_law(), "gains", None)
    if gains is None or not any(float(g) > 1.0 for g in gains):
        return []
    text = ",".join(f"{float(g):g}" for g in gains)
    return [f"learning gains {text}: a gain above 1 lies outside the range (0, 1] the paper "
            f"assumes; check the design with auvctl ilc-check --ilc-gains {text}"]


def _save(out_dir, results: list, config: dict, learning: list, summary: dict) -> list:
    """Write the run folder: the time series of the kept runs, metrics.json with every
    run's metrics (``summary``), config.json last."""
    kept = [r for r in results if r.info.get("series_kept", True)]
    return files.save_run(out_dir, kept, config, learning=learning, every=1, metrics=summary)
