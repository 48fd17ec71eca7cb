"""Files: writing runs and studies to disk, reading run configurations back (formerly
``auvctl.results``, a deprecated alias until 0.5.0).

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

Case folder of ``auvctl reproduce`` (:func:`save_case`; redrawn by :func:`replot_case`)::

    timeseries.nc                 :func:`case_dataset`: controller × iteration × time, state,
                                  tau, errors, nu_d, internals, reference, full-rate metrics;
                                  the configuration as attributes (compressed netCDF-4)
    figNN_*.png                   the paper's Figures NN (:func:`auvctl.plots.paper_figures`)
    learning_curve.png, metrics.json, config.json (last)
"""

from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import hashlib
import io as _io
import json
import math
import os
import platform
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi
import matplotlib
import numpy as np

from . import plots
from ._version import __version__
from .columns import Column
from .compiled import cache_dir
from .errors import FieldError
from .metrics import AXES, Metrics
from .model import STATE_NAMES
from .paper import CASES, paper_table_key, paper_tables, paper_values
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


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path in ``path``'s folder; on success it gets the usual file mode
    and replaces ``path`` (os.replace, atomic); on any failure it is removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, flushed and
    fsynced, then os.replace)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_json(obj, **kw) -> str:
    """Strict JSON (non-finite floats become null; tuples and numpy values become lists and
    numbers)."""
    return json.dumps(jsonable(obj), allow_nan=False, ensure_ascii=False, **kw)


def jsonable(obj):
    """``obj`` with numpy values as Python numbers, tuples as lists, non-finite floats as
    None, complex numbers as ``{"re", "im"}``."""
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
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": jsonable(obj.real), "im": jsonable(obj.imag)}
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
        "base": Column.of(result).base,
        "method": Column.of(result).method,
        "label": Column.of(result).label,
        "case": scenario.name,
        "metrics": result.metrics.to_dict() if result.metrics is not None else None,
        "violations": result.violations,
        "saturation": result.info.get("saturation_fraction") or result.saturation_fraction(),
        "paper_table": table,
        "paper": paper_values(table, Column.of(result)),
        "info": {k: result.info.get(k) for k in ("path", "build_s", "run_s", "log_every",
                                                 "startup_blend")},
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
        raise FieldError("config", str(path), "does not exist") from None
    except OSError as exc:
        raise FieldError("config", str(path), f"cannot be read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise FieldError("config", str(path), "is not UTF-8 text (expected the JSON "
                         "written by auvctl simulate --out)") from None
    try:
        cfg = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        detail = (f"line {exc.lineno} column {exc.colno}: {exc.msg}"
                  if isinstance(exc, json.JSONDecodeError) else "nested too deeply")
        raise FieldError("config", str(path), f"is not valid JSON ({detail})") from None
    if not isinstance(cfg, dict):
        raise FieldError("config", str(path), f"must hold a JSON object, got "
                         f"{type(cfg).__name__}")
    if cfg.get("format") != CONFIG_FORMAT:
        raise FieldError("config", str(path), f"is not an auvctl run config (key "
                         f"'format' must be {CONFIG_FORMAT!r}, got {cfg.get('format')!r})")
    if cfg.get("version") not in READABLE_VERSIONS:
        raise FieldError("config", str(path), f"has version {cfg.get('version')!r}; "
                         f"this auvctl reads versions {list(READABLE_VERSIONS)}")
    if "spec" not in cfg:
        raise FieldError("config", str(path), "is missing key 'spec'")
    try:
        cfg["spec"] = RunSpec.from_dict(cfg["spec"])
    except (TypeError, ValueError) as exc:
        raise FieldError("config", str(path), " ".join(str(exc).split())) from None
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
        raise FieldError("results", [], "save_run needs at least one result", "save_run")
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
    """[(stem.png, PNG bytes)] from {stem: Figure, or a zero-argument callable that draws
    it}; the figures are closed (a callable's right after it is rendered, so one figure at a
    time is in memory)."""
    import matplotlib.pyplot as plt

    out = []
    try:
        for stem, fig in figs.items():
            if callable(fig) and not hasattr(fig, "savefig"):
                drawn = fig()
                try:
                    out.append((f"{stem}.png", figure_png(drawn, dpi)))
                finally:
                    plt.close(drawn)
            else:
                out.append((f"{stem}.png", figure_png(fig, dpi)))
    finally:
        for fig in figs.values():
            if hasattr(fig, "savefig"):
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


# --------------------------------------------------------------------------- case datasets

TIMESERIES_FILE = "timeseries.nc"
CERTIFICATE_FILE = "ilc_certificate.nc"
NC_ENCODING = {"zlib": True, "complevel": 4, "shuffle": True}
SIGNALS = {  # variable: (component dimension, component names, units, long name)
    "state": ("state_var", STATE_NAMES, "m, rad, m/s, rad/s",
              "plant state [x, y, z, theta, psi, u, v, w, q, r]"),
    "tau": ("input", ("tau1", "tau2", "tau3"), "N, N m, N m",
            "applied (saturated) inputs: surge force, pitch and yaw moments"),
    "errors": ("error_axis", tuple(f"{a}_e" for a in AXES), "m, m, m, rad, rad",
               "path-frame position errors (Eq. 5) and angle errors (Eq. 9) against the "
               "original reference"),
    "nu_d": ("nu_axis", ("u_d", "q_d", "r_d"), "m/s, rad/s, rad/s",
             "kinematics-law output (Eqs. 11, 13)"),
}


@dataclass(frozen=True)
class StoredRun:
    """One run read back from a case dataset (:func:`read_case`): the attributes the plots
    use, as a :class:`~auvctl.SimResult` has them; ``scenario`` is the scenario's record."""

    controller: str
    iteration: int
    t: np.ndarray
    state: np.ndarray
    tau: np.ndarray
    errors: np.ndarray
    nu_d: np.ndarray
    internals: dict
    metrics: Metrics | None
    scenario: dict
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SavedCase:
    """A case folder read back: the dataset, its runs, the reference at the stored times,
    the config (``spec`` as a RunSpec) and the case name."""

    name: str
    dataset: object
    runs: list
    reference: np.ndarray
    config: dict
    scenario: dict


@dataclass
class Layout:
    """The structure of a labelled dataset, independent of the library that writes it:
    dimension coordinates, variables placed block by block into NaN-filled arrays, and
    global attributes. :func:`to_xarray` builds an :class:`xarray.Dataset` from it;
    :func:`write_layout` streams it into a netCDF-4 file block by block (no padded array
    and no xarray/pandas import, so ``auvctl reproduce`` stays within its memory budget).
    Both give the same file layout."""

    coords: dict                   # name -> (values, attrs); each is a dimension
    variables: list                # (name, dims, attrs, [(index tuple, array), ...])
    attrs: dict

    def shape(self, dims) -> tuple:
        return tuple(len(self.coords[d][0]) for d in dims)


def to_xarray(layout: Layout):
    """The :class:`xarray.Dataset` of a :class:`Layout`."""
    import xarray as xr

    data = {}
    for name, dims, attrs, blocks in layout.variables:
        a = np.full(layout.shape(dims), np.nan)
        for index, block in blocks:
            a[index] = block
        data[name] = (dims, a, attrs)
    coords = {k: xr.Variable((k,), np.asarray(v), a) for k, (v, a) in layout.coords.items()}
    return xr.Dataset(data, coords=coords, attrs=dict(layout.attrs))


def _chunks(dims, shape) -> tuple:
    return tuple(min(n, 1 if d in ("controller", "iteration", "law", "trim") else 20_000)
                 for d, n in zip(dims, shape, strict=True))


def write_layout(path, layout: Layout) -> Path:
    """Write a :class:`Layout` as compressed netCDF-4 (zlib level 4 with shuffle, NaN fill),
    block by block, atomically (temporary file in the same folder + os.replace)."""
    import netCDF4

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
        for name, (values, attrs) in layout.coords.items():
            values = np.asarray(values)
            nc.createDimension(name, len(values))
            if values.dtype.kind in "US":
                var = nc.createVariable(name, str, (name,))
                var[:] = np.asarray(values, dtype=object)
            else:
                var = nc.createVariable(name, values.dtype, (name,))
                var[:] = values
            var.setncatts(attrs)
        for name, dims, attrs, blocks in layout.variables:
            var = nc.createVariable(name, "f8", dims, fill_value=np.nan,
                                    chunksizes=_chunks(dims, layout.shape(dims)),
                                    **NC_ENCODING)
            var.set_auto_mask(False)
            var.setncatts(attrs)
            for index, block in blocks:
                var[index] = block
        nc.setncatts(layout.attrs)
    return path


def _metrics_arrays(results, ctrl, its):
    mae = np.full((len(ctrl), len(its), len(AXES)), np.nan)
    mse = np.full_like(mae, np.nan)
    for r in results:
        if r.metrics is not None:
            i, j = ctrl.index(r.controller), its.index(int(r.iteration))
            mae[i, j] = [r.metrics.mae[a] for a in AXES]
            mse[i, j] = [r.metrics.mse[a] for a in AXES]
    return mae, mse


def case_layout(results: Sequence, config: dict | None = None, reference=None) -> Layout:
    """The :class:`Layout` of one case's runs (see :func:`case_dataset`)."""
    results = list(results)
    if not results:
        raise FieldError("results", [], "needs at least one result", "case_dataset")
    t = np.asarray(results[0].t)
    for r in results:
        if len(r.t) != len(t) or not np.array_equal(r.t, t):
            raise FieldError("results", f"{r.controller} iteration {r.iteration}",
                             "every result must be stored at the same times", "case_dataset")
    scenario = results[0].scenario
    ctrl = list(dict.fromkeys(r.controller for r in results))
    its = sorted({int(r.iteration) for r in results})
    dims = ("controller", "iteration", "time")
    coords = {"controller": (np.array(ctrl), {"long_name": "dynamics law (larc: serial "
                                                           "learning on its base law)"}),
              "iteration": (np.array(its, dtype=np.int64),
                            {"long_name": "learning trial (0: no feedforward)"}),
              "time": (t, {"units": "s", "long_name": "sample time"})}

    def slot(r):
        return (ctrl.index(r.controller), its.index(int(r.iteration)))

    variables = []
    for name, (dim, comps, units, long) in SIGNALS.items():
        coords[dim] = (np.array(comps), {})
        variables.append((name, dims + (dim,), {"units": units, "long_name": long},
                          [(slot(r), getattr(r, name)) for r in results]))
    names = list(dict.fromkeys(k for r in results for k in (r.internals or {})))
    for name in names:
        blocks = [(slot(r), np.asarray(r.internals[name])) for r in results
                  if name in (r.internals or {})]
        coords[f"{name}_index"] = (np.arange(blocks[0][1].shape[1], dtype=np.int64), {})
        variables.append((f"internal_{name}", dims + (f"{name}_index",),
                          {"long_name": f"controller internal {name}"}, blocks))
    ref = (np.asarray(scenario.trajectory.position(t)) if reference is None
           else np.asarray(reference, dtype=float))
    coords["position_axis"] = (np.array(["x", "y", "z"]), {})
    variables.append(("reference", ("time", "position_axis"),
                      {"units": "m", "long_name": "original reference eta_1d(t)"},
                      [((slice(None), slice(None)), ref)]))
    coords["axis"] = (np.array(AXES), {})
    mae, mse = _metrics_arrays(results, ctrl, its)
    unit = "m (x, y, z), deg (theta, psi)"
    empty = np.all(np.isnan(mae), axis=2)
    whole = (slice(None), slice(None))
    sat = np.full((len(ctrl), len(its), 3), np.nan)
    for r in results:
        sat[slot(r)] = r.info.get("saturation_fraction") or r.saturation_fraction()
    variables += [
        ("mae", ("controller", "iteration", "axis"), {"units": unit}, [(whole, mae)]),
        ("mse", ("controller", "iteration", "axis"), {"units": unit + " squared"},
         [(whole, mse)]),
        ("total_mae", ("controller", "iteration"), {"long_name": "sum of the five MAE"},
         [(whole, np.where(empty, np.nan, np.nansum(mae, axis=2)))]),
        ("total_mse", ("controller", "iteration"), {"long_name": "sum of the five MSE"},
         [(whole, np.where(empty, np.nan, np.nansum(mse, axis=2)))]),
        ("saturation", ("controller", "iteration", "input"),
         {"long_name": "fraction of samples with the input on a limit"}, [(whole, sat)])]
    every = int(results[0].info.get("log_every", 1))
    attrs = {
        "title": f"auvctl run: {scenario.name}", "case": scenario.name,
        "trajectory": scenario.trajectory.name, "disturbance": scenario.disturbance.name,
        "paper_table": paper_table_key(scenario) or "", "dt": scenario.dt,
        "duration": scenario.duration, "log_every": every, "log_dt": every * scenario.dt,
        "n_steps": int(results[0].info.get("n_steps", scenario.n_steps)),
        "t_start": results[0].metrics.t_start if results[0].metrics else 100.0,
        "metrics_note": "mae, mse, totals, saturation: computed from every sample (dt), "
                        "t >= t_start, before the time series were decimated",
        "auvctl_version": __version__,
        "scenario_json": to_json(scenario.to_dict()),
        "config_json": to_json(config or {}),
    }
    return Layout(coords=coords, variables=variables, attrs=attrs)


def case_dataset(results: Sequence, config: dict | None = None, reference=None):
    """One case's runs as an :class:`xarray.Dataset`.

    Dimensions ``controller`` × ``iteration`` × ``time`` (and one per signal's components):
    variables ``state``, ``tau``, ``errors``, ``nu_d``, each controller internal as
    ``internal_<name>``, ``reference`` (η_1d at the stored times), and the metrics taken from
    every sample (``mae``, ``mse`` per axis; ``total_mae``, ``total_mse``; ``saturation``).
    Slots a controller did not run (ISMC's learning iterations) are NaN. The configuration
    (``config.json``'s content and the scenario) is in the attributes, flat keys for the
    common ones and the whole as JSON (``config_json``, ``scenario_json``).

    Parameters
    ----------
    results : sequence of SimResult
        Runs on one scenario, all stored at the same rate (``info["log_every"]``).
    config : dict, optional
        From :func:`make_config`.
    reference : (n, 3) array, optional
        The reference at the stored times; default from the scenario's trajectory.
    """
    return to_xarray(case_layout(results, config, reference))


def write_netcdf(path, data) -> Path:
    """Write a :class:`Layout` (streamed, no xarray needed) or an :class:`xarray.Dataset`
    to ``path`` as compressed netCDF-4 (zlib level 4 with shuffle on every float variable),
    atomically (temporary file in the same folder + os.replace)."""
    if isinstance(data, Layout):
        return write_layout(path, data)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    enc = {}
    for name, var in data.data_vars.items():
        if var.dtype.kind == "f":
            enc[name] = {**NC_ENCODING, "chunksizes": _chunks(var.dims, var.shape)}
    with atomic_path(path) as tmp:
        data.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    return path


def read_dataset(path):
    """An :class:`xarray.Dataset` read fully from a netCDF file (the file is closed)."""
    import xarray as xr

    path = Path(path)
    if not path.is_file():
        raise FieldError("path", str(path), "does not exist", "read_dataset")
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def dataset_runs(ds) -> list:
    """The runs stored in a case dataset as :class:`StoredRun` (slots left NaN skipped)."""
    scenario = json.loads(ds.attrs.get("scenario_json", "{}"))
    t = ds["time"].values
    t_start = float(ds.attrs.get("t_start", 100.0))
    internals = [v for v in ds.data_vars if v.startswith("internal_")]
    runs = []
    for c in ds["controller"].values:
        for it in ds["iteration"].values:
            sel = {"controller": c, "iteration": it}
            state = ds["state"].sel(sel).values
            if np.all(np.isnan(state)):
                continue
            mae, mse = ds["mae"].sel(sel).values, ds["mse"].sel(sel).values
            metrics = None if np.all(np.isnan(mae)) else Metrics(
                mae=dict(zip(AXES, map(float, mae), strict=True)),
                mse=dict(zip(AXES, map(float, mse), strict=True)),
                total_mae=float(ds["total_mae"].sel(sel)),
                total_mse=float(ds["total_mse"].sel(sel)), t_start=t_start)
            ints = {}
            for v in internals:
                a = ds[v].sel(sel).values
                if not np.all(np.isnan(a)):
                    ints[v[len("internal_"):]] = a
            runs.append(StoredRun(
                controller=str(c), iteration=int(it), t=t, state=state,
                tau=ds["tau"].sel(sel).values, errors=ds["errors"].sel(sel).values,
                nu_d=ds["nu_d"].sel(sel).values, internals=ints, metrics=metrics,
                scenario=scenario,
                info={"log_every": int(ds.attrs.get("log_every", 1)),
                      "saturation_fraction": [float(v) for v in
                                              ds["saturation"].sel(sel).values]}))
    return runs


def read_case(folder) -> SavedCase:
    """A case folder written by :func:`save_case`, read back without simulating."""
    folder = Path(folder)
    ds = read_dataset(folder / TIMESERIES_FILE)
    cfg_path = folder / "config.json"
    config = load_config(cfg_path) if cfg_path.is_file() else {}
    scenario = json.loads(ds.attrs.get("scenario_json", "{}"))
    return SavedCase(name=str(ds.attrs.get("case", folder.name)), dataset=ds,
                     runs=dataset_runs(ds), reference=ds["reference"].values, config=config,
                     scenario=scenario)


def case_figures(case, learning=None, lazy: bool = False) -> dict:
    """The figures of one case (:func:`auvctl.plots.paper_figures`, ``lazy`` passed on)
    from its runs — live results (a :class:`~auvctl.reproduce.CaseRun`) or a
    :class:`SavedCase` read back."""
    if isinstance(case, SavedCase):
        runs, scenario, reference, name = case.runs, case.scenario, case.reference, case.name
    else:
        runs, scenario, reference, name = (case.results, case.scenario, None,
                                           case.scenario.name)
    trials = [r for r in runs if Column.of(r).learns]
    if learning is None and trials:
        learning = trials
    others = {_column_name(r): r.metrics.total_mae for r in runs
              if not Column.of(r).learns and r.metrics is not None}
    table = paper_tables().get(CASES[name][2], {}) if name in CASES else {}
    paper = {}
    for k in (1, 2):
        col = table.get(f"LARC-{k}") or (table.get("LARC") if k == 1 else None)
        if col:
            paper[k] = col["total_mae"]
    return plots.paper_figures(runs, scenario, reference=reference, case=name,
                               learning=learning, others=others, paper=paper, lazy=lazy)


def _column_name(r) -> str:
    return Column.of(r).label


def save_case(out_dir, case, config: dict, figures: bool = True, dpi: int = 110) -> list:
    """Write one case of ``auvctl reproduce`` into ``out_dir``: ``timeseries.nc`` (the
    :func:`case_dataset`), the paper's figures and the learning curve (PNG),
    ``metrics.json`` and ``config.json`` (last). ``case`` is a
    :class:`~auvctl.reproduce.CaseRun`. Returns the paths written."""
    results = list(case.results)
    payloads = []
    if figures:
        payloads += figure_payloads(case_figures(case, case.learning, lazy=True), dpi)
    spec = config.get("spec")
    spec = RunSpec.from_dict(spec) if isinstance(spec, dict) else spec
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [write_netcdf(out_dir / TIMESERIES_FILE, case_layout(results, config))]
    payloads.append(("metrics.json", to_json(summary(results, spec), indent=1) + "\n"))
    payloads.append(("config.json", to_json(config, indent=1) + "\n"))
    return written + write_payloads(out_dir, payloads)


def replot_case(folder, dpi: int = 110) -> list:
    """Redraw a saved case's figures from its ``timeseries.nc`` (no simulation); returns
    the PNG paths written."""
    return write_payloads(folder, figure_payloads(case_figures(read_case(folder), lazy=True),
                                                  dpi))


# --------------------------------------------------------------------------- ILC certificate

def certificate_layout(cert) -> Layout:
    """The :class:`Layout` of a :class:`~auvctl.frequency.Certificate`: per base law and
    trim the worst-case bound (``bound``: ω × axis incl. "coupled") and L_i·C_ii(jω) of every
    belief (``lc_real``, ``lc_imag``); the rest of the certificate as JSON in the attributes
    (``certificate_json``)."""
    keys = list(cert.curves)
    laws = list(dict.fromkeys(k[0] for k in keys))
    trims = list(dict.fromkeys(k[1] for k in keys))
    bound, real, imag = [], [], []
    for (law, trim), b in cert.curves.items():
        at = (laws.index(law), trims.index(trim))
        bound.append((at, b))
        real.append((at, np.real(cert.lc[(law, trim)])))
        imag.append((at, np.imag(cert.lc[(law, trim)])))
    dims = ("law", "trim")
    return Layout(
        coords={"law": (np.array(laws), {}), "trim": (np.array(trims), {}),
                "omega": (np.asarray(cert.omega, dtype=float), {"units": "rad/s"}),
                "draw": (np.array(list(cert.draws)), {"long_name": "belief of the set"}),
                "bound_axis": (np.array(["along", "cross", "vertical", "coupled"]), {}),
                "path_axis": (np.array(["along", "cross", "vertical"]), {})},
        variables=[("bound", dims + ("omega", "bound_axis"),
                    {"long_name": "worst case over the beliefs of |Q| |1 - L C| (axes) and "
                                  "sigma_max(Q (I - L C)) (coupled)"}, bound),
                   ("lc_real", dims + ("draw", "omega", "path_axis"),
                    {"long_name": "Re L_i C_ii(j omega)"}, real),
                   ("lc_imag", dims + ("draw", "omega", "path_axis"),
                    {"long_name": "Im L_i C_ii(j omega)"}, imag)],
        attrs={"title": "serial ILC convergence certificate",
               "certificate_json": to_json(cert.to_dict()), "auvctl_version": __version__})


def _values(ds, name) -> np.ndarray:
    v = ds[name]
    return np.asarray(v.values if hasattr(v, "values") else v[:])


def certificate_from_dataset(ds):
    """The :class:`~auvctl.frequency.Certificate` of :func:`certificate_layout`, from an
    :class:`xarray.Dataset` or an open :class:`netCDF4.Dataset` (enough of it for
    :func:`auvctl.plots.convergence_bound`, :func:`auvctl.plots.nyquist_disc` and
    ``format()``)."""
    from .frequency import Certificate

    attrs = ds.attrs if hasattr(ds, "attrs") else {k: ds.getncattr(k) for k in ds.ncattrs()}
    d = json.loads(attrs["certificate_json"])
    laws = [str(v) for v in _values(ds, "law")]
    trims = [str(v) for v in _values(ds, "trim")]
    bound, real, imag = (_values(ds, k) for k in ("bound", "lc_real", "lc_imag"))
    curves, lc = {}, {}
    for i, law in enumerate(laws):
        for j, trim in enumerate(trims):
            curves[(law, trim)] = bound[i, j]
            lc[(law, trim)] = real[i, j] + 1j * imag[i, j]
    return Certificate(gains=tuple(d["gains"]), cutoff_hz=d["cutoff_hz"], order=d["order"],
                       dt=d["dt"], scenario=d["scenario"], draws=list(d["draws"]),
                       omega=_values(ds, "omega"), entries=d["entries"],
                       curves=curves, lc=lc, seconds=d["seconds"],
                       source=d.get("design_source", ""), operating=d.get("operating", ""))


def read_certificate(path):
    """A certificate file (:func:`certificate_layout`) read with netCDF4 alone."""
    import netCDF4

    with netCDF4.Dataset(path, "r") as nc:
        nc.set_auto_mask(False)
        return certificate_from_dataset(nc)


# Modules whose code cannot change a certificate: the command line, presentation and the
# sibling studies (everything else of the package is hashed into the cache key).
_NOT_IN_CERTIFICATE = ("cli/", "plots/", "report.py", "files.py", "results.py",
                       "_deprecations.py", "reproduce.py", "montecarlo.py", "startup.py",
                       "_version.py")


CERTIFICATES_KEPT = 4      # cached certificates kept (the newest; older keys are deleted)


def _source_hash() -> str:
    """A hash of the package's Python sources a certificate depends on (the model, the
    laws, the simulator, the learning law, the frequency analysis …): a cached certificate
    is stale when any of them changes."""
    h = hashlib.sha256(__version__.encode())
    root = Path(__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel.startswith(_NOT_IN_CERTIFICATE):
            continue
        h.update(rel.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def cached_certificate(use_cache: bool = True, **kw):
    """:func:`auvctl.frequency.certify` (keywords passed on), cached on disk.

    The certificate of the default design takes ~20 s (two base laws × three trims × 13
    beliefs). It is stored as netCDF in the compile cache folder
    (:func:`auvctl.compiled.cache_dir`, ``$AUVCTL_CACHE_DIR``), keyed by the keywords and a
    hash of every source file of the package, so any change to the code or the design
    recomputes it. Returns (certificate, "cache" or "computed").
    """
    from .frequency import certify

    key = hashlib.sha256((to_json(kw, sort_keys=True) + _source_hash()).encode()).hexdigest()
    path = cache_dir() / f"ilc_certificate-{key[:24]}.nc"
    if use_cache and path.is_file():
        try:
            return read_certificate(path), "cache"
        except (OSError, ValueError, KeyError, RuntimeError):
            pass                                  # unreadable: recompute and overwrite
    cert = certify(**kw)
    if use_cache:
        with contextlib.suppress(OSError):
            write_netcdf(path, certificate_layout(cert))
            old = sorted(cache_dir().glob("ilc_certificate-*.nc"),
                         key=lambda p: p.stat().st_mtime)[:-CERTIFICATES_KEPT]
            for p in old:                         # stale keys of earlier sources
                p.unlink()
    return cert, "computed"


def certificate_figures(cert) -> dict:
    """{stem: Figure}: ``ilc_certificate_bound`` and ``ilc_certificate_nyquist``."""
    return {"ilc_certificate_bound": plots.convergence_bound(cert),
            "ilc_certificate_nyquist": plots.nyquist_disc(cert)}
