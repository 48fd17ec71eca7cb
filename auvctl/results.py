"""Result files: writing runs and studies to disk, reading run configurations back.

Every file is written atomically: into a temporary file in the same directory, flushed and
fsynced, then moved over the target with :func:`os.replace`, so a reader never sees half a
file and a failed write leaves the old file (or none) in place. A whole output folder is
written file by file this way after every payload has been built in memory, with
``config.json`` last: a folder holding ``config.json`` holds a complete run.

Run folder layout (:func:`save_run`)::

    trajectory_3d.png, position_errors.png, angle_errors.png,
    control_inputs_<controller>.png, parameter_estimates_<controller>.png (DIARC/LARC)
    timeseries_<controller>.npz   t, state, tau, errors, nu_d, internal_<name>, names
                                  (uncompressed, full resolution)
    metrics.json                  {"case": ..., "runs": [...]} (as auvctl simulate --json)
    config.json                   the run specification (:class:`auvctl.spec.RunSpec`; re-run
                                  with ``auvctl simulate --config``), the scenario, controller
                                  gains, user files' hashes, versions, simulation path
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import io as _io
import json
import math
import os
import platform
import tempfile
from pathlib import Path
from typing import Sequence

import casadi
import matplotlib
import numpy as np

from . import plots
from ._version import __version__
from .metrics import AXES
from .model import STATE_NAMES
from .paper import paper_table_key, paper_values
from .spec import RunSpec

CONFIG_FORMAT = "auvctl-run-config"
CONFIG_VERSION = 2          # 2: the spec is a RunSpec dict; version 1 files are read too
READABLE_VERSIONS = (1, 2)


# --------------------------------------------------------------------------- atomic writes

def _file_mode() -> int:
    """0o666 less the process umask (what open() would give; mkstemp gives 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + os.replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, _file_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_json(obj, **kw) -> str:
    """Strict JSON (non-finite floats become null; tuples and numpy values become lists and
    numbers)."""
    return json.dumps(jsonable(obj), allow_nan=False, ensure_ascii=False, **kw)


def jsonable(obj):
    """``obj`` with numpy values as Python numbers, tuples as lists, non-finite floats as
    None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def figure_png(fig, dpi: int = 110) -> bytes:
    """A figure rendered to PNG bytes (through Agg, whatever pyplot's backend)."""
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def npz_bytes(arrays: dict) -> bytes:
    buf = _io.BytesIO()
    np.savez(buf, **arrays)      # uncompressed: float64 logs shrink ~20 % at 25x the time
    return buf.getvalue()


# --------------------------------------------------------------------------- summaries

def case_dict(scenario, spec=None) -> dict:
    """What identifies the case in outputs."""
    out = {"name": scenario.name, "trajectory": scenario.trajectory.name,
           "disturbance": scenario.disturbance.name, "deviation": scenario.belief.mode,
           "seed": scenario.belief.seed, "duration": scenario.duration, "dt": scenario.dt,
           "n_steps": scenario.n_steps, "x0": list(scenario.x0),
           "paper_table": paper_table_key(scenario)}
    if spec is not None:
        out["strict"] = bool(spec.strict)
    return out


def run_summary(result) -> dict:
    """One run as every command's ``--json`` ``"runs"`` list and ``metrics.json`` give it."""
    scenario = result.scenario
    table = paper_table_key(scenario)
    return {
        "controller": result.controller,
        "iteration": int(result.iteration),
        "case": scenario.name,
        "metrics": result.metrics.to_dict() if result.metrics is not None else None,
        "violations": result.violations,
        "saturation": result.saturation_fraction(),
        "paper_table": table,
        "paper": paper_values(table, result.controller, result.iteration),
        "info": {k: result.info.get(k) for k in ("path", "build_s", "run_s")},
    }


def summary(results: Sequence, spec=None) -> dict:
    """``{"runs": [...], "case": {...}}`` for results on one scenario."""
    results = list(results)
    return {"runs": [run_summary(r) for r in results],
            "case": case_dict(results[0].scenario, spec)}


def versions() -> dict:
    return {"auvctl": __version__, "casadi": casadi.__version__, "numpy": np.__version__,
            "matplotlib": matplotlib.__version__, "python": platform.python_version()}


# --------------------------------------------------------------------------- config

def make_config(spec: RunSpec, results: Sequence = (), files: dict | None = None,
                command: str = "simulate", extra: dict | None = None) -> dict:
    """The content of ``config.json``: the spec that re-runs the case, and a record."""
    results = list(results)
    cfg = {
        "format": CONFIG_FORMAT,
        "version": CONFIG_VERSION,
        "command": command,
        "spec": spec.to_dict(),
        "files": files or {},
        "scenario": results[0].scenario.to_dict() if results else None,
        "controllers": {r.controller: r.info.get("controller") for r in results},
        "simulation_path": {r.controller: r.info.get("path") for r in results},
        "compile": {r.controller: r.info.get("compile") for r in results},
        "versions": versions(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if extra:
        cfg.update(extra)
    return jsonable(cfg)


def load_config(path) -> dict:
    """Read a ``config.json`` written by :func:`save_run`.

    Returns the whole config with ``"spec"`` as a :class:`~auvctl.spec.RunSpec`.

    Raises
    ------
    ValueError
        The file is missing, not UTF-8 JSON, not an auvctl config, or its spec is incomplete
        or malformed; the message names the file and the problem.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ValueError(f"config file {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ValueError(f"config file {str(path)!r} cannot be read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"config file {str(path)!r} is not UTF-8 text (expected the JSON "
                         "written by auvctl simulate --out)") from None
    try:
        cfg = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        detail = (f"line {exc.lineno} column {exc.colno}: {exc.msg}"
                  if isinstance(exc, json.JSONDecodeError) else "nested too deeply")
        raise ValueError(f"config file {str(path)!r} is not valid JSON ({detail})") from None
    if not isinstance(cfg, dict):
        raise ValueError(f"config file {str(path)!r} must hold a JSON object, got "
                         f"{type(cfg).__name__}")
    if cfg.get("format") != CONFIG_FORMAT:
        raise ValueError(f"config file {str(path)!r} is not an auvctl run config (key "
                         f"'format' must be {CONFIG_FORMAT!r}, got {cfg.get('format')!r})")
    if cfg.get("version") not in READABLE_VERSIONS:
        raise ValueError(f"config file {str(path)!r} has version {cfg.get('version')!r}; "
                         f"this auvctl reads versions {list(READABLE_VERSIONS)}")
    if "spec" not in cfg:
        raise ValueError(f"config file {str(path)!r} is missing key 'spec'")
    try:
        cfg["spec"] = RunSpec.from_dict(cfg["spec"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"config file {str(path)!r}: {' '.join(str(exc).split())}") from None
    return cfg


# --------------------------------------------------------------------------- run folder

def timeseries_arrays(result) -> dict:
    """The arrays of one result for an NPZ file (internals as ``internal_<name>``)."""

    arrays = {"t": result.t, "state": result.state, "tau": result.tau,
              "errors": result.errors, "nu_d": result.nu_d,
              "state_names": np.array(list(STATE_NAMES)),
              "error_names": np.array([f"{a}_e" for a in AXES]),
              "error_units": np.array(["m", "m", "m", "rad", "rad"]),
              "controller": np.array(result.controller),
              "iteration": np.array(int(result.iteration))}
    for name, value in (result.internals or {}).items():
        arrays[f"internal_{name}"] = np.asarray(value)
    return arrays


def save_run(out_dir, results: Sequence, config: dict, figures: bool = True,
             dpi: int = 110, learning: Sequence = ()) -> list:
    """Write one case's results to ``out_dir`` (created if needed).

    Parameters
    ----------
    out_dir : path
    results : sequence of SimResult
        Runs on one scenario (``results[0].scenario``).
    config : dict
        From :func:`make_config`.
    figures : bool
        Write the PNG figures (:func:`auvctl.plots.standard_figures`).
    learning : sequence of ILCResult
        Learning runs among ``results``: adds their learning curve and learned signals
        (PNG) and ``ilc_feedforward.npz`` (the learned U to resume from, ``--ilc-init``).

    Returns
    -------
    list of Path, in the order written (config.json last).
    """
    results = list(results)
    if not results:
        raise ValueError("save_run needs at least one result")
    scenario = results[0].scenario
    payloads: list[tuple[str, bytes]] = []       # every payload first: a failure writes nothing
    if figures:
        payloads += figure_payloads(plots.standard_figures(_figure_results(results), scenario),
                                    dpi)
        for res in learning:
            payloads += figure_payloads({"learning_curve": plots.learning_curve(res),
                                         "learned_signals": plots.learned_signals(res)}, dpi)
    for res in learning:
        payloads.append(("ilc_feedforward.npz", npz_bytes({
            "U": res.feedforward, "t": res.trials[0].t,
            "next_iteration": np.array(res.trials[-1].iteration + 1),
            "config": np.array(to_json(res.config.to_dict())), "base": np.array(res.base)})))
    for r, tag in zip(results, plots.result_tags(results), strict=True):
        payloads.append((f"timeseries_{tag}.npz", npz_bytes(timeseries_arrays(r))))
    spec = config.get("spec")
    spec = RunSpec.from_dict(spec) if isinstance(spec, dict) else spec
    payloads.append(("metrics.json", to_json(summary(results, spec), indent=1) + "\n"))
    payloads.append(("config.json", to_json(config, indent=1) + "\n"))
    return write_payloads(out_dir, payloads)


def _figure_results(results: list) -> list:
    """The runs the standard figures show: every run, but of a learning controller only its
    first learning trial and its last (the JSON and the time series keep every trial)."""
    out, by_name = [], {}
    for r in results:
        by_name.setdefault(r.controller, []).append(r)
    for runs in by_name.values():
        if len(runs) <= 2:
            out += runs
        else:
            out += [runs[1], runs[-1]]
    return out


def figure_payloads(figs: dict, dpi: int = 110) -> list:
    """[(stem.png, PNG bytes)] from {stem: Figure}; the figures are closed."""
    out = []
    try:
        for stem, fig in figs.items():
            out.append((f"{stem}.png", figure_png(fig, dpi)))
    finally:
        import matplotlib.pyplot as plt
        for fig in figs.values():
            plt.close(fig)
    return out


def write_payloads(out_dir, payloads) -> list:
    """Write [(name, bytes or str)] into ``out_dir`` atomically, in order."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in payloads:
        if isinstance(data, str):
            data = data.encode("utf-8")
        written.append(atomic_write_bytes(out_dir / name, data))
    return written


def montecarlo_csv(result) -> str:
    """One row per sample (:meth:`auvctl.montecarlo.MonteCarloResult.rows`) as CSV."""
    rows = result.rows()
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v)
                         for k, v in r.items()})
    return buf.getvalue()


def write_montecarlo(result, folder, extra: dict | None = None) -> dict:
    """Write ``montecarlo.json`` (the summary and ``extra``), ``montecarlo_samples.csv`` and
    ``montecarlo_box.png`` into ``folder``, each atomically; returns {kind: path}."""
    doc = {**result.to_dict(), **(extra or {})}
    payloads = [("montecarlo.json", to_json(doc, indent=2) + "\n"),
                ("montecarlo_samples.csv", montecarlo_csv(result))]
    payloads += figure_payloads({"montecarlo_box": plots.montecarlo_box(result)}, dpi=120)
    paths = write_payloads(folder, payloads)
    return dict(zip(("json", "csv", "png"), (str(p) for p in paths), strict=True))
