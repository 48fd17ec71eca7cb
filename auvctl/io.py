"""Writing runs to disk, reading run configurations back, and the paper's reference numbers.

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
    metrics.json                  {"case": ..., "runs": [...]} (as ``auvctl simulate --json``)
    config.json                   the CLI-level spec (re-run with ``auvctl simulate --config``),
                                  the scenario, controller gains, versions, simulation path
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io as _io
import json
import math
import os
import platform
import tempfile
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

CONFIG_FORMAT = "auvctl-run-config"
CONFIG_VERSION = 1

# The CLI-level spec of one `auvctl simulate` run, with the defaults of the command.
SPEC_DEFAULTS = {
    "trajectory": "helical",
    "disturbance": "1",
    "controller": ["ismc"],
    "duration": 1000.0,
    "dt": 0.01,
    "deviation": "paper",
    "seed": None,
    "initial": None,
    "strict": False,
}
DEVIATIONS = ("paper", "none", "random")

# Paper table per (trajectory, disturbance) (Tables 1–4).
PAPER_TABLES = {("combined", "1"): "table1", ("combined", "2"): "table2",
                ("helical", "1"): "table3", ("helical", "2"): "table4"}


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
    return json.dumps(_jsonable(obj), allow_nan=False, ensure_ascii=False, **kw)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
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


# --------------------------------------------------------------------------- paper numbers

@lru_cache(maxsize=1)
def paper_tables() -> dict:
    """Tables 1–4 of the paper (``auvctl/data/paper_tables.json``)."""
    text = resources.files("auvctl").joinpath("data/paper_tables.json").read_text("utf-8")
    return json.loads(text)


def paper_table_key(scenario) -> str | None:
    """"table1".."table4" when ``scenario`` is one of the paper's four cases as published
    (paper trajectory, Disturbance 1 or 2 with zero phases, paper deviation, nominal vehicle,
    the paper's initial state, 1000 s); otherwise None."""
    from .params import AUVParams
    from .scenarios import PAPER_INITIAL

    traj = scenario.trajectory.name
    dist = scenario.disturbance.name
    key = PAPER_TABLES.get((traj, dist))
    if key is None:
        return None
    x, y, z = PAPER_INITIAL[traj]
    paper_like = (
        getattr(scenario.trajectory.func, "__module__", "") == "auvctl.reference"
        and getattr(scenario.disturbance.func, "__module__", "") == "auvctl.disturbance"
        and all(p == 0.0 for p in scenario.disturbance.phase)
        and scenario.belief.mode == "paper"
        and scenario.true_params == AUVParams.nominal()
        and tuple(scenario.x0) == (x, y, z, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0)
        and abs(scenario.duration - 1000.0) < 1e-9)
    return key if paper_like else None


def paper_values(table_key: str | None, controller: str, iteration: int = 0) -> dict | None:
    """The paper's row for ``controller`` in ``table_key`` ({"mae", "mse", "total_mae",
    "total_mse"}), or None. Table 4 has LARC after one and two iterations ("LARC-1",
    "LARC-2"): iteration k (0-based) of LARC maps to "LARC-(k+1)"."""
    if table_key is None:
        return None
    table = paper_tables().get(table_key, {})
    name = str(controller).upper()
    for key in (name, f"{name}-{iteration + 1}"):
        if key in table:
            return table[key]
    return None


# --------------------------------------------------------------------------- summaries

def case_dict(scenario, spec: dict | None = None) -> dict:
    """What identifies the case in outputs."""
    out = {"name": scenario.name, "trajectory": scenario.trajectory.name,
           "disturbance": scenario.disturbance.name, "deviation": scenario.belief.mode,
           "seed": scenario.belief.seed, "duration": scenario.duration, "dt": scenario.dt,
           "n_steps": scenario.n_steps, "x0": list(scenario.x0),
           "paper_table": paper_table_key(scenario)}
    if spec is not None:
        out["strict"] = bool(spec.get("strict", False))
    return out


def run_summary(result, scenario, spec: dict | None = None) -> dict:
    """One run as reported by ``auvctl simulate --json`` and in ``metrics.json``."""
    case = case_dict(scenario, spec)
    return {
        "controller": result.controller,
        "iteration": int(result.iteration),
        "metrics": result.metrics.to_dict() if result.metrics is not None else None,
        "violations": result.violations,
        "saturation": result.saturation_fraction(scenario.limits),
        "case": case,
        "paper": paper_values(case["paper_table"], result.controller, result.iteration),
        "info": {k: result.info.get(k) for k in ("path", "build_s", "run_s")},
    }


def summary(results: Sequence, scenario, spec: dict | None = None) -> dict:
    return {"case": case_dict(scenario, spec),
            "runs": [run_summary(r, scenario, spec) for r in results]}


def versions() -> dict:
    import casadi
    import matplotlib

    from . import __version__
    return {"auvctl": __version__, "casadi": casadi.__version__, "numpy": np.__version__,
            "matplotlib": matplotlib.__version__, "python": platform.python_version()}


# --------------------------------------------------------------------------- config

_GENERATED = ("format", "version", "command", "spec", "seed", "scenario", "controllers",
              "simulation_path", "compile", "versions", "created")


def make_config(spec: dict, scenario, results: Sequence = (), extra: dict | None = None) -> dict:
    """The content of ``config.json``: the CLI spec that re-runs the case, and a record."""
    spec = normalize_spec(spec)
    cfg = {
        "format": CONFIG_FORMAT,
        "version": CONFIG_VERSION,
        "command": "simulate",
        "spec": spec,
        "seed": spec["seed"],
        "scenario": scenario.to_dict(),
        "controllers": {r.controller: r.info.get("controller") for r in results},
        "simulation_path": {r.controller: r.info.get("path") for r in results},
        "compile": {r.controller: r.info.get("compile") for r in results},
        "versions": versions(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if extra:
        cfg.update(extra)
    return _jsonable(cfg)


def _finite_positive(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


def normalize_spec(spec: dict) -> dict:
    """Check the types of a run spec and return it in canonical form.

    Every key of :data:`SPEC_DEFAULTS` is required, no other key is allowed. Names
    (trajectory, controller) are checked for form only; resolving them is the CLI's job.
    """
    if not isinstance(spec, dict):
        raise ValueError(f"config 'spec' must be a JSON object, got {type(spec).__name__}")
    missing = [k for k in SPEC_DEFAULTS if k not in spec]
    if missing:
        raise ValueError(f"config 'spec' is missing key(s) {missing}; required: "
                         f"{list(SPEC_DEFAULTS)}")
    unknown = sorted(set(spec) - set(SPEC_DEFAULTS))
    if unknown:
        raise ValueError(f"config 'spec' has unknown key(s) {unknown}; allowed: "
                         f"{list(SPEC_DEFAULTS)}")
    out = {}
    for key in ("trajectory", "disturbance", "deviation"):
        v = spec[key]
        if key == "disturbance" and isinstance(v, int) and not isinstance(v, bool):
            v = str(v)
        if v is None and key == "disturbance":
            v = "none"
        if not isinstance(v, str) or not v.strip():
            raise ValueError(f"spec.{key} must be a non-empty string, got {v!r}")
        out[key] = v.strip()
    if out["deviation"] not in DEVIATIONS:
        raise ValueError(f"spec.deviation must be one of {list(DEVIATIONS)}, got "
                         f"{out['deviation']!r}")
    ctrl = spec["controller"]
    if isinstance(ctrl, str):
        ctrl = [c for c in ctrl.split(",")]
    if (not isinstance(ctrl, list) or not ctrl
            or not all(isinstance(c, str) and c.strip() for c in ctrl)):
        raise ValueError(f"spec.controller must be a non-empty list of names, got {ctrl!r}")
    out["controller"] = [c.strip().lower() for c in ctrl]
    out["duration"] = _finite_positive("spec.duration", spec["duration"])
    out["dt"] = _finite_positive("spec.dt", spec["dt"])
    seed = spec["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ValueError(f"spec.seed must be null or an int >= 0, got {seed!r}")
    out["seed"] = seed
    ini = spec["initial"]
    if ini is not None:
        if (not isinstance(ini, (list, tuple)) or len(ini) != 3
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                           and math.isfinite(v) for v in ini)):
            raise ValueError(f"spec.initial must be null or 3 finite numbers [x, y, z], "
                             f"got {ini!r}")
        ini = [float(v) for v in ini]
    out["initial"] = ini
    if not isinstance(spec["strict"], bool):
        raise ValueError(f"spec.strict must be true or false, got {spec['strict']!r}")
    out["strict"] = spec["strict"]
    return out


def load_config(path) -> dict:
    """Read a ``config.json`` written by :func:`save_run`.

    Returns the whole config with its ``spec`` normalised (:func:`normalize_spec`).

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
    if cfg.get("version") != CONFIG_VERSION:
        raise ValueError(f"config file {str(path)!r} has version {cfg.get('version')!r}; "
                         f"this auvctl reads version {CONFIG_VERSION}")
    if "spec" not in cfg:
        raise ValueError(f"config file {str(path)!r} is missing key 'spec'")
    try:
        cfg["spec"] = normalize_spec(cfg["spec"])
    except ValueError as exc:
        raise ValueError(f"config file {str(path)!r}: {exc}") from None
    return cfg


# --------------------------------------------------------------------------- run folder

def timeseries_arrays(result) -> dict:
    """The arrays of one result for an NPZ file (internals as ``internal_<name>``)."""
    from .metrics import AXES
    from .model import STATE_NAMES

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


def save_run(out_dir, results: Sequence, scenario, config: dict, figures: bool = True,
             dpi: int = 110) -> list:
    """Write one case's results to ``out_dir`` (created if needed).

    Parameters
    ----------
    out_dir : path
    results : sequence of SimResult
        Runs of several controllers on ``scenario``.
    scenario : Scenario
    config : dict
        The CLI-level spec (keys of :data:`SPEC_DEFAULTS`), or a full config from
        :func:`make_config` / :func:`load_config` (its ``spec`` is used).
    figures : bool
        Write the PNG figures (:func:`auvctl.plots.standard_figures`).

    Returns
    -------
    list of Path, in the order written (config.json last).
    """
    from . import plots

    results = list(results)
    if not results:
        raise ValueError("save_run needs at least one result")
    out_dir = Path(out_dir)
    if not isinstance(config, dict):
        raise ValueError(f"config must be a dict (the run spec), got {type(config).__name__}")
    if "spec" in config:
        spec = config["spec"]
        extra = {k: v for k, v in config.items() if k not in _GENERATED}
    else:
        spec, extra = config, {}
    cfg = make_config(spec, scenario, results, extra)

    # Build every payload first: a failure here writes nothing.
    payloads: list[tuple[str, bytes]] = []
    if figures:
        figs = plots.standard_figures(results, scenario)
        try:
            for stem, fig in figs.items():
                payloads.append((f"{stem}.png", figure_png(fig, dpi)))
        finally:
            import matplotlib.pyplot as plt
            for fig in figs.values():
                plt.close(fig)
    for r, tag in zip(results, plots.result_tags(results), strict=True):
        payloads.append((f"timeseries_{tag}.npz", npz_bytes(timeseries_arrays(r))))
    payloads.append(("metrics.json", to_json(summary(results, scenario, spec), indent=1) + "\n"))
    payloads.append(("config.json", to_json(cfg, indent=1) + "\n"))

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in payloads:
        if isinstance(data, str):
            data = data.encode("utf-8")
        written.append(atomic_write_bytes(out_dir / name, data))
    return written
