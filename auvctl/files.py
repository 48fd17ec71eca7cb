"""Files: writing runs and studies to disk, reading run configurations back (formerly
``auvctl.results``, a deprecated alias until 0.5.0).

Every file is written atomically: into a temporary file in the same directory, flushed and
fsynced, then moved over the target with :func:`os.replace`, so a reader never sees half a
file and a failed write leaves the old file (or none) in place. A whole output folder is
written file by file this way after every payload has been built in memory, with
``config.json`` last: a folder holding ``config.json`` holds a complete run. Meanwhile the
folder holds :data:`LOCK_FILE` (the writer's pid; :func:`folder_lock`), so a second run
into it is refused; an earlier run's manifest and files are removed before the new ones are
written (:func:`start_folder`); a failed write is a :class:`WriteError` (``FILE: cannot
write: reason``) and leaves neither a temporary nor a manifest.

Run folder (:func:`save_run`, ``auvctl simulate --out``) and case folder of ``auvctl
reproduce`` (:func:`save_case`), one layout; both redrawn by :func:`replot_case`::

    timeseries.nc                 :func:`case_dataset`: controller × iteration × time, state,
                                  tau, errors, nu_d, internals, reference, full-rate metrics;
                                  learning runs' shift per trial (ilc_shift) and the shift to
                                  resume from (ilc_feedforward); the configuration, the
                                  vehicle's θ entries and the learning record as attributes
                                  (compressed netCDF-4; every STORED_DT s by default)
    *.png                         the command's figures (:func:`folder_figures`), drawn from
                                  what timeseries.nc holds
    metrics.json                  {"case": ..., "runs": [...]} (as auvctl simulate --json)
    config.json                   the run specification (:class:`auvctl.spec.RunSpec`; re-run
                                  with ``auvctl simulate --config``), the scenario, controller
                                  gains, user files' hashes, versions, simulation path (last)

Monte Carlo folder (:func:`write_montecarlo`, redrawn by :func:`replot_montecarlo`)::

    montecarlo.json, montecarlo_samples.csv, montecarlo_box.png

Folders of NPZ time series (auvctl 0.3) are refused in one line saying how to re-run them
(:func:`old_npz_message`). docs/architecture.md, "Output format", lists every variable.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import datetime as _dt
import errno
import functools
import glob
import hashlib
import io as _io
import json
import math
import os
import platform
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi
import matplotlib
import numpy as np

from . import plots
from ._version import __version__
from .columns import LEARNING, Column
from .compiled import cache_dir, check_cache_folder
from .conventions import PATH_AXES
from .errors import FieldError
from .learning.driver import ILCResult
from .metrics import AXES, Metrics, divergence_of
from .model import STATE_NAMES
from .paper import CASES, paper_table_key, paper_tables, paper_values
from .params import lumped
from .scenarios import Limits
from .simulator import decimate
from .spec import RunSpec
from .vehicle import Vehicle

CONFIG_FORMAT = "auvctl-run-config"
CONFIG_VERSION = 2          # 2: the spec is a RunSpec dict; version 1 files are read too
READABLE_VERSIONS = (1, 2)


# --------------------------------------------------------------------------- atomic writes

def _file_mode() -> int:
    """0o666 less the process umask (what open() would give; mkstemp gives 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class WriteError(OSError):
    """A file or folder that could not be written: ``str()`` is ``FILE: cannot write:
    reason``, the line the CLI prints (exit 1); ``.path`` is the file (a Path), ``.reason``
    why in one line ("No space left on device (the disk is full)"). An :class:`OSError`,
    so callers that catch OSError on a failed write still do; netCDF/HDF errors
    (RuntimeError("NetCDF: HDF error")) become one too."""

    def __init__(self, path, reason: str, errno_: int | None = None) -> None:
        super().__init__(errno_, reason)
        self.path, self.reason = Path(path), reason

    def __str__(self) -> str:
        return f"{self.path}: cannot write: {self.reason}"

    def __reduce__(self):
        return (type(self), (self.path, self.reason, self.errno))

    @classmethod
    def of(cls, path, exc: BaseException) -> "WriteError":
        """The WriteError of ``path`` from the writer's exception ``exc``."""
        if isinstance(exc, WriteError):
            return exc
        code = getattr(exc, "errno", None)
        reason = (exc.strerror if isinstance(exc, OSError) and exc.strerror else
                  " ".join(str(exc).split()) or type(exc).__name__)
        if code == errno.ENOSPC:
            reason += " (the disk is full)"
        elif code is not None and code == getattr(errno, "EDQUOT", None):
            reason += " (the disk quota is used up)"
        return cls(path, reason, code if isinstance(code, int) else None)


def is_write_failure(exc: BaseException) -> bool:
    """Whether a writer's exception is a failed write (an OSError, or the RuntimeError
    netCDF4/h5netcdf raise on an HDF5 error), not a bug in what was being written."""
    if isinstance(exc, OSError):
        return True
    text = str(exc)
    return isinstance(exc, RuntimeError) and ("NetCDF" in text or "HDF" in text)


def make_folder(folder) -> list:
    """Create ``folder`` and its missing parents; returns the folders created (outermost
    first). A failure is a :class:`WriteError` naming the folder."""
    folder = Path(folder)
    missing = []
    anc = folder
    while not anc.exists() and anc.parent != anc:
        missing.append(anc)
        anc = anc.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError.of(folder, exc) from exc
    return missing[::-1]


STALE_TMP_AGE = 24 * 3600.0    # s: an atomic_path temporary without a pid counts as stale


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True                # another user's process, or cannot tell: keep its file
    return True


def clean_stale_temporaries(path) -> list:
    """Remove the temporaries of :func:`atomic_path` for ``path`` (``.NAME.PID.*.tmp``) that a
    killed run left: those whose process no longer runs, and those without a pid (older
    auvctl) not modified for :data:`STALE_TMP_AGE`. Returns the removed paths; never fails."""
    path = Path(path)
    removed = []
    try:
        candidates = list(path.parent.glob(f".{glob.escape(path.name)}.*.tmp"))
    except OSError:
        return removed
    for tmp in candidates:
        middle = tmp.name[len(path.name) + 2:-len(".tmp")]   # PID.RANDOM, or RANDOM
        pid = middle.partition(".")[0]
        if middle.count(".") > 1 or (middle.count(".") == 1 and not pid.isdigit()):
            continue                  # another file's temporary (its name extends NAME)
        try:
            if "." in middle:
                if int(pid) == os.getpid() or _pid_alive(int(pid)):
                    continue
            elif time.time() - tmp.stat().st_mtime < STALE_TMP_AGE:
                continue
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            continue
    return removed


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path in ``path``'s folder; on success it gets the usual file mode
    and replaces ``path`` (os.replace, atomic); on any failure it is removed, and a failed
    write (:func:`is_write_failure`: an OSError such as ENOSPC, a netCDF/HDF error) is raised
    as a :class:`WriteError` naming ``path``."""
    path = Path(path)
    clean_stale_temporaries(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.",
                                   suffix=".tmp")
    except OSError as exc:
        raise WriteError.of(path, exc) from exc
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if is_write_failure(exc) and not isinstance(exc, WriteError):
            raise WriteError.of(path, exc) from exc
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


# --------------------------------------------------------------------------- output folders
# A folder being written holds LOCK_FILE (the writer's pid); a second run into it is refused.
# The manifest (config.json, montecarlo.json, reproduce's summary.json) is removed first and
# written last, so a folder without it is incomplete; an earlier run's outputs are removed
# before the new ones are written (re-running into a folder replaces that run).

LOCK_FILE = ".auvctl.lock"
LOCK_YOUNG = 60.0          # s: a lock without a readable pid this young is still being made
_HELD: dict = {}           # realpath → [thread ident, depth]: the locks this process holds


class FolderInUse(FieldError):
    """An output folder another run is writing (its :data:`LOCK_FILE` names a live pid)."""


def _lock_owner(lock: Path) -> int | None:
    """The pid in a lock file that counts (its process runs), else None (stale)."""
    try:
        text = lock.read_text(encoding="utf-8", errors="replace").strip()
        age = time.time() - lock.stat().st_mtime
    except FileNotFoundError:
        return None
    except OSError:
        return -1                   # cannot tell: count it as held
    if not text.isdigit():
        return -1 if age < LOCK_YOUNG else None
    pid = int(text)
    if pid == os.getpid():          # ours but not held: a lock this process left behind
        return None
    return pid if _pid_alive(pid) else None


def _in_use(folder: Path, pid: int, field: str) -> FolderInUse:
    who = f"pid {pid}" if pid > 0 else "a process whose pid cannot be read"
    return FolderInUse(field, str(folder), f"is in use by another auvctl run ({who}; lock "
                       f"file {folder / LOCK_FILE}); wait for it to finish or give another "
                       "folder (a lock whose process has ended is taken over)")


def _acquire(folder: Path, field: str) -> Path:
    """Create ``folder``/:data:`LOCK_FILE` exclusively with this pid; a stale one (its
    process has ended) is taken over, a live one refused (:class:`FolderInUse`)."""
    lock = folder / LOCK_FILE
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pid = _lock_owner(lock)
            if pid is not None:
                raise _in_use(folder, pid, field) from None
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()         # stale: take it over
            continue
        except OSError as exc:
            raise WriteError.of(lock, exc) from exc
        try:
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError as exc:
            os.close(fd)
            with contextlib.suppress(OSError):
                lock.unlink()
            raise WriteError.of(lock, exc) from exc
        os.close(fd)
        return lock
    raise _in_use(folder, -1, field)


@contextlib.contextmanager
def folder_lock(folder, field: str = "out"):
    """Hold ``folder`` (created if needed) for this run: :data:`LOCK_FILE` with the pid,
    created exclusively, removed at the end, with the folders this created if still empty.

    Re-entrant in one thread (the CLI holds the folder, the writers it calls lock it
    again); a folder held by another thread or a live process, or inside a folder another
    run holds, is refused with :class:`FolderInUse` (``field`` names it; exit 2).

    Yields
    ------
    Path
        ``folder``.
    """
    folder = Path(folder)
    key = os.path.realpath(folder)
    held = _HELD.get(key)
    if held is not None and held[0] == threading.get_ident():
        held[1] += 1
        try:
            yield folder
        finally:
            held[1] -= 1
        return
    if held is not None:
        raise _in_use(folder, os.getpid(), field)
    parent = folder.parent
    if os.path.realpath(parent) not in _HELD and (parent / LOCK_FILE).exists():
        pid = _lock_owner(parent / LOCK_FILE)
        if pid is not None:
            raise _in_use(parent, pid, field)
    created = make_folder(folder)
    try:
        lock = _acquire(folder, field)
    except BaseException:
        _remove_empty(created)
        raise
    _HELD[key] = [threading.get_ident(), 1]
    try:
        yield folder
    finally:
        del _HELD[key]
        with contextlib.suppress(OSError):
            lock.unlink()
        _remove_empty(created)


def _remove_empty(folders) -> None:
    for d in reversed(list(folders)):
        with contextlib.suppress(OSError):
            d.rmdir()                 # only if empty


def listed_outputs(manifest: Path) -> list:
    """The file names an earlier manifest lists under "outputs" (plain names only)."""
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
        names = doc.get("outputs") if isinstance(doc, dict) else None
    except (OSError, ValueError, RecursionError):
        return []
    return [n for n in names if isinstance(n, str) and n and "/" not in n and "\\" not in n
            and not n.startswith(".")] if isinstance(names, list) else []


def start_folder(folder, manifest: str, patterns, markers=()) -> list:
    """Prepare ``folder`` for a new run: remove its ``manifest`` first (the folder reads as
    incomplete until the new one is written last), then the earlier run's outputs, the
    files matching ``patterns`` (glob), when the folder is auvctl's: it holds the
    manifest, a file of a fixed name among ``patterns``, or one of ``markers``. Other
    files (not of a name auvctl writes) are never removed. Returns the removed paths; a
    failure to remove is a :class:`WriteError`."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    man = folder / manifest
    ours = man.is_file() or any((folder / m).exists() for m in markers) or any(
        (folder / p).is_file() for p in patterns if "*" not in p)
    names = {p.name for pattern in (patterns if ours else ()) for p in folder.glob(pattern)
             if p.is_file()}
    removed = []
    for path in [man] + [folder / n for n in sorted(names - {manifest})]:
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise WriteError.of(path, exc) from exc
        removed.append(path)
    return removed


def _undo(paths) -> None:
    """Remove the files a failed write had written (a folder holds no half of a run)."""
    for p in paths:
        with contextlib.suppress(OSError):
            Path(p).unlink()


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
        "diverged_t": divergence_of(result)["diverged_t"],
        "paper_table": table,
        "paper": paper_values(table, Column.of(result)),
        "init": None,
        "info": {k: result.info.get(k) for k in ("path", "build_s", "run_s", "log_every",
                                                 "startup_blend")},
    }


def _paper_learning(spec) -> bool:
    """Whether the learning runs of ``spec`` are the paper's LARC as published: no loaded
    feedforward (``ilc_init``) and the law with its default options (the paper's gains,
    filter and window); the base law and the law itself are the runs' Column.paper_like."""
    if spec is None:
        return True
    if spec.ilc_init is not None:
        return False
    own = (spec.ilc_gains, spec.ilc_cutoff, spec.ilc_window)
    return all(v is None for v in own) or spec.learning_law() == spec.replace(
        ilc_gains=None, ilc_cutoff=None, ilc_window=None).learning_law()


def summary(results: Sequence, spec=None) -> dict:
    """``{"runs": [...], "case": {...}}`` for results on one scenario. With ``spec``, a
    learning run records the feedforward it started from (``init``: the ``--ilc-init``
    file, else None), and has the paper's value only when it is the paper's LARC as
    published (no loaded feedforward, the law's default options)."""
    results = list(results)
    runs = [run_summary(r) for r in results]
    learning = [r for r in runs if Column.of(r).learns]
    if learning and spec is not None:
        paper_like = _paper_learning(spec)
        for r in learning:
            r["init"] = spec.ilc_init
            if not paper_like:
                r["paper"] = None
    return {"runs": runs, "case": case_dict(results[0].scenario, spec)}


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


# --------------------------------------------------------------------------- stored rate

STORED_DT = 0.25     # s: default interval of written time series (4 Hz; reproduce's 25 × 0.01 s)


def stored_every(dt: float) -> int:
    """Samples between stored rows at the default interval :data:`STORED_DT`: the largest
    k with k·dt ≤ STORED_DT (at least 1), so the default stored rate is ≥ 4 Hz."""
    return max(1, int(math.floor(STORED_DT / float(dt) + 1e-9)))


def store_at(results: Sequence, learning: Sequence = (), every: int | None = None) -> tuple:
    """``(results, learning)`` thinned for writing: every ``every``-th of their stored
    samples (None: down to :data:`STORED_DT`, never finer than they are). The metrics,
    violations and saturation stay the full-rate ones; a learning run's ``feedforward``
    (the shift to resume from) keeps its rate, its per-trial ``inputs`` follow the trials."""
    results, learning = list(results), list(learning)
    have = int(results[0].info.get("log_every", 1))
    if every is None:
        every = max(1, stored_every(results[0].scenario.dt) // have)
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise FieldError("every", every, "must be a positive integer", "store_at")
    if every == 1:
        return results, learning
    cut = {}

    def thin(r):
        if id(r) not in cut:
            cut[id(r)] = decimate(r, int(every))
        return cut[id(r)]

    results = [thin(r) for r in results]
    learning = [dataclasses.replace(
        lrn, trials=[thin(r) for r in lrn.trials],
        inputs=[np.ascontiguousarray(np.asarray(u)[::every]) for u in lrn.inputs],
        info={**lrn.info, "log_every": int(lrn.info.get("log_every", 1)) * int(every),
              "feedforward_every": int(lrn.info.get("feedforward_every", 1))})
        for lrn in learning]
    return results, learning


# --------------------------------------------------------------------------- run folder

def timeseries_arrays(result) -> dict:
    """The arrays of one result as the NPZ files of auvctl 0.3 held them (internals as
    ``internal_<name>``). No command writes NPZ since 0.4: :func:`save_run` writes
    :data:`TIMESERIES_FILE`."""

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
             dpi: int = 110, learning: Sequence = (), every: int | None = None,
             metrics: dict | None = None) -> list:
    """Write one case's results to ``out_dir`` (created if needed).

    Parameters
    ----------
    out_dir : path
    results : sequence of SimResult
        Runs on one scenario (``results[0].scenario``), all stored at one rate.
    config : dict
        From :func:`make_config`.
    figures : bool
        Write the PNG figures (:func:`folder_figures`, drawn from what is written, so that
        ``auvctl plot`` redraws them identically).
    learning : sequence of ILCResult
        Learning runs among ``results``: their learned shift per trial and the shift to
        resume from (``--ilc-init``) go into the time series; their learning curve and
        learned signals into PNGs.
    every : int, optional
        Keep every ``every``-th stored sample (1: all of them); default down to
        :data:`STORED_DT` (:func:`store_at`).
    metrics : dict, optional
        The ``metrics.json`` document; default :func:`summary` of ``results`` (give it when
        it covers runs whose time series are not written).

    Returns
    -------
    list of Path, in the order written (config.json last, with ``"outputs"`` naming the
    others). The folder is held meanwhile (:func:`folder_lock`), an earlier run's files
    are removed first (:func:`start_folder`); a failed write is a :class:`WriteError`
    and leaves none of this run's files.
    """
    results = list(results)
    if not results:
        raise FieldError("results", [], "save_run needs at least one result", "save_run")
    results, learning = store_at(results, learning, every)
    layout = case_layout(results, config, learning=learning,
                         command=str(config.get("command", "simulate")))
    payloads: list[tuple[str, bytes]] = []       # every payload first: a failure writes nothing
    if figures:
        payloads += figure_payloads(folder_figures(layout_case(layout, config), lazy=True),
                                    dpi)
        _release_figures()
    spec = config.get("spec")
    spec = RunSpec.from_dict(spec) if isinstance(spec, dict) else spec
    doc = summary(results, spec) if metrics is None else metrics
    payloads.append(("metrics.json", to_json(doc, indent=1) + "\n"))
    return write_run_folder(out_dir, layout, payloads, config)


RUN_MANIFEST = "config.json"
RUN_OUTPUTS = ("timeseries.nc", "metrics.json", "*.png", "timeseries_*.npz")


def write_run_folder(out_dir, layout, payloads, config: dict) -> list:
    """Write a run or case folder: the time series, ``payloads`` [(name, data)], then
    :data:`RUN_MANIFEST` last with ``"outputs"`` naming every file written.

    The folder is locked meanwhile (:func:`folder_lock`); the earlier run's manifest and
    outputs are removed first (:func:`start_folder`); on a failed write what this wrote is
    removed again and the :class:`WriteError` raised, so the folder holds no manifest.
    """
    out_dir = Path(out_dir)
    return _write_folder(out_dir, RUN_MANIFEST, RUN_OUTPUTS, config, payloads, indent=1,
                         first=lambda: write_netcdf(out_dir / TIMESERIES_FILE, layout))


def _write_folder(folder: Path, manifest: str, patterns, doc: dict, payloads, indent: int,
                  first=None) -> list:
    """The one way a folder is written: held (:func:`folder_lock`), the earlier run's
    manifest and outputs removed (:func:`start_folder`), ``first()`` (a data file) and the
    ``payloads`` written, then ``manifest`` last: ``doc`` with ``"outputs"`` naming them.
    A :class:`WriteError` removes what this wrote. Returns the paths, the manifest last."""
    written: list = []
    with folder_lock(folder):
        start_folder(folder, manifest, patterns)
        try:
            if first is not None:
                written.append(first())
            _write_payloads(folder, payloads, written)
            doc = {**doc, "outputs": [p.name for p in written]}
            written.append(atomic_write_text(folder / manifest,
                                             to_json(doc, indent=indent) + "\n"))
        except WriteError:
            _undo(written)
            raise
    return written


def _release_figures() -> None:
    """Free the drawn figures' memory and return it to the system (a script that writes
    several folders then runs its next study in the memory the figures held)."""
    import gc

    from .reproduce import release_memory

    gc.collect()
    release_memory()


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
    """Write [(name, bytes or str)] into ``out_dir`` (created if needed, locked meanwhile:
    :func:`folder_lock`) atomically, in order; returns the paths.

    A failed write raises :class:`WriteError` (``FILE: cannot write: reason``) and leaves
    no temporary; the files written before it stay.
    """
    written: list = []
    _write_payloads(out_dir, payloads, written)
    return written


def _write_payloads(out_dir, payloads, written: list) -> None:
    """:func:`write_payloads`, appending each path to ``written`` once it is written (so
    that a caller can remove them again after a failure)."""
    out_dir = Path(out_dir)
    with folder_lock(out_dir):
        for name, data in payloads:
            if isinstance(data, str):
                data = data.encode("utf-8")
            written.append(atomic_write_bytes(out_dir / name, data))


REPRODUCE_MANIFEST = "summary.json"
REPRODUCE_OUTPUTS = ("tables.md", "tables.json", "summary.txt", "ilc_certificate.nc",
                     "ilc_certificate.json", "ilc_certificate_*.png")


def start_reproduce_folder(folder, cases) -> list:
    """Prepare a reproduce folder for a new run: its manifest :data:`REPRODUCE_MANIFEST`
    and root outputs removed (:func:`start_folder`), and the case folders of the paper's
    cases not among ``cases`` emptied of an earlier run's files (and removed when empty):
    afterwards the folder holds nothing its new summary.json does not describe, but
    files auvctl does not write. Returns the removed paths."""
    folder = Path(folder)
    removed = start_folder(folder, REPRODUCE_MANIFEST, REPRODUCE_OUTPUTS,
                           markers=tuple(CASES))
    for name in sorted(set(CASES) - set(cases)):
        case = folder / name
        if case.is_dir():
            removed += start_folder(case, RUN_MANIFEST, RUN_OUTPUTS)
            _remove_empty([case])
    return removed


def finish_reproduce_folder(folder, outputs, doc: dict) -> Path:
    """Write :data:`REPRODUCE_MANIFEST` last: ``doc`` with ``"outputs"`` (the case folders
    and root files the run wrote, by name)."""
    doc = {**doc, "outputs": [Path(p).name for p in outputs]}
    return atomic_write_text(Path(folder) / REPRODUCE_MANIFEST, to_json(doc, indent=1) + "\n")


# --------------------------------------------------------------------------- Monte Carlo

MONTECARLO_FILE = "montecarlo.json"
MONTECARLO_SAMPLES = "montecarlo_samples.csv"
MONTECARLO_OUTPUTS = (MONTECARLO_SAMPLES, "montecarlo_box.png")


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
    ``montecarlo_box.png`` into ``folder``, each atomically; returns {kind: path}. The box
    plot is drawn from the samples as :func:`read_montecarlo` reads them back, so that
    ``auvctl plot`` redraws it identically."""
    doc = {**result.to_dict(), **(extra or {})}
    samples = montecarlo_csv(result)
    saved = _saved_montecarlo(json.loads(to_json(doc)), samples, str(folder))
    payloads = [(MONTECARLO_SAMPLES, samples)]
    payloads += figure_payloads(montecarlo_figures(saved), dpi=120)
    written = _write_folder(Path(folder), MONTECARLO_FILE, MONTECARLO_OUTPUTS, doc,
                            payloads, indent=2)         # montecarlo.json, the manifest, last
    paths = [written[-1], *written[:-1]]
    return dict(zip(("json", "csv", "png"), (str(p) for p in paths), strict=True))


@dataclass(frozen=True)
class SavedMonteCarlo:
    """A Monte Carlo folder read back (:func:`read_montecarlo`): what
    :func:`auvctl.plots.montecarlo_box` draws, the per-sample totals by column, and the
    whole ``montecarlo.json`` (``doc``)."""

    controllers: tuple
    columns: tuple
    total_mae: dict
    total_mse: dict
    runs: int
    seed: int
    scenario: object
    doc: dict


@dataclass(frozen=True)
class _Named:
    name: str


def _saved_montecarlo(doc: dict, samples: str, where: str) -> SavedMonteCarlo:
    try:
        cols = tuple(doc["controllers"])
        lrn = (doc.get("info") or {}).get("learning") or {}
        rows = list(csv.DictReader(_io.StringIO(samples)))
        total = {m: {c: np.array([float(r[f"{c}_{m}"]) for r in rows]) for c in cols}
                 for m in ("total_mae", "total_mse")}
        columns = tuple(Column.parse(c, tuple(LEARNING), lrn.get("base"), lrn.get("method"))
                        for c in cols)
        return SavedMonteCarlo(controllers=cols, columns=columns, total_mae=total["total_mae"],
                               total_mse=total["total_mse"], runs=int(doc["n_samples"]),
                               seed=int(doc["seed"]),
                               scenario=_Named(str((doc.get("scenario") or {}).get(
                                   "name", "scenario"))), doc=doc)
    except (KeyError, TypeError, ValueError) as exc:
        raise FieldError("folder", where, f"is not a complete auvctl montecarlo folder "
                         f"({MONTECARLO_FILE}, {MONTECARLO_SAMPLES}): {type(exc).__name__} "
                         f"{exc}") from None


def read_montecarlo(folder) -> SavedMonteCarlo:
    """A folder written by ``auvctl montecarlo --out`` (:func:`write_montecarlo`), read
    back from ``montecarlo.json`` and ``montecarlo_samples.csv``."""
    folder = Path(folder)
    try:
        doc = json.loads((folder / MONTECARLO_FILE).read_text(encoding="utf-8"))
        samples = (folder / MONTECARLO_SAMPLES).read_text(encoding="utf-8")
    except (OSError, ValueError, RecursionError) as exc:
        raise FieldError("folder", str(folder), f"is not a complete auvctl montecarlo folder: "
                         f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    try:
        return _saved_montecarlo(doc, samples, str(folder))
    except FieldError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise FieldError("folder", str(folder), f"holds a damaged {MONTECARLO_FILE} or "
                         f"{MONTECARLO_SAMPLES}: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}") from None


def montecarlo_figures(saved) -> dict:
    """{"montecarlo_box": Figure} of a Monte Carlo result or a :class:`SavedMonteCarlo`."""
    return {"montecarlo_box": plots.montecarlo_box(saved)}


def replot_montecarlo(folder, dpi: int = 120) -> list:
    """Redraw a Monte Carlo folder's box plot from its saved samples; returns the paths."""
    return write_payloads(folder, figure_payloads(montecarlo_figures(read_montecarlo(folder)),
                                                  dpi))


# --------------------------------------------------------------------------- case datasets

TIMESERIES_FILE = "timeseries.nc"
CERTIFICATE_FILE = "ilc_certificate.nc"
LAYOUT_FORMAT = "auvctl-timeseries"
LAYOUT_VERSION = 2        # 2: command, vehicle θ, learning (shift, feedforward), trial-0 alias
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
OLD_NPZ = "timeseries_*.npz"


def old_npz_message(folder) -> str | None:
    """The one line that answers a folder of NPZ time series (auvctl 0.3 and earlier), or
    None when ``folder`` holds none."""
    folder = Path(folder)
    if (folder / TIMESERIES_FILE).is_file() or not any(folder.glob(OLD_NPZ)):
        return None
    rerun = (f"auvctl simulate --config {folder / 'config.json'} --out NEW_DIR"
             if (folder / "config.json").is_file() else "re-run the command that wrote it")
    return (f"holds NPZ time series ({OLD_NPZ}) of auvctl 0.3 or earlier, which this auvctl "
            f"no longer reads; re-run it to get {TIMESERIES_FILE}: {rerun}")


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
class StoredLearning:
    """A learning run read back: what :func:`auvctl.plots.learning_curve` and
    :func:`auvctl.plots.learned_signals` draw.

    ``trials`` (StoredRun, trial 0 first), ``inputs`` the learned shift η_ILC = (s, h, e)
    of each trial at the stored times ((n, 3), m; the start-up blend not included),
    ``feedforward`` the shift for the next trial at the stored times, ``feedforward_full``
    that shift as kept (every ``info["feedforward_every"]``-th sample; every sample lets
    ``--ilc-init`` resume from it), ``base``, ``scenario`` (the record), ``info``
    (``method``, ``next_iteration``, ``startup_blend``, ``config`` …).
    """

    trials: list
    inputs: list
    feedforward: np.ndarray
    feedforward_full: np.ndarray
    base: str
    scenario: dict
    info: dict = field(default_factory=dict)

    @property
    def config(self):
        """The learning law's configuration as saved (attribute access: ``config.window``)."""
        return _Record(self.info.get("config") or {})

    # the same per-trial views as a learning run in memory (they read only .trials)
    totals = ILCResult.totals
    metrics_table = ILCResult.metrics_table


class _Record:
    """A saved JSON object read with attribute access (a missing key is a missing
    attribute)."""

    def __init__(self, data: dict) -> None:
        self._data = dict(data)

    def __getattr__(self, name):
        try:
            return self.__dict__["_data"][name]
        except KeyError:
            raise AttributeError(name) from None

    def to_dict(self) -> dict:
        return dict(self._data)


@dataclass(frozen=True)
class StoredVehicle:
    """What the figures need of a vehicle model, read back from a file (no model file is
    loaded): its name, θ_i's entries per actuated channel with their TeX symbols and units,
    and the true lumped values."""

    name: str
    theta_names: tuple
    texs: dict
    units: dict
    truth: tuple

    def tex(self, name: str) -> str:
        return self.texs.get(name, name)

    def unit(self, name: str) -> str:
        return self.units.get(name, "")

    # the same derived views as a loaded model (they read only .theta_names)
    sizes = Vehicle.sizes
    n_theta = Vehicle.n_theta

    def theta_values(self, _params) -> tuple:
        return self.truth

    def to_dict(self) -> dict:
        return {"name": self.name}


@dataclass(frozen=True)
class _StoredParams:
    vehicle: StoredVehicle


@dataclass(frozen=True)
class _StoredBelief:
    lo: tuple
    hi: tuple
    mode: str | None = None
    seed: int | None = None

    def theta_bounds(self) -> tuple:
        return list(self.lo), list(self.hi)


@dataclass(frozen=True)
class StoredScenario:
    """A scenario read back from a file, as the figures use one: ``name``, ``label``,
    ``trajectory`` (the reference η_1d at the stored times, (n, 3)), ``limits``,
    ``true_params`` and ``belief`` (θ and the bounds of Ω_θ, from the file; None when the
    file has none) and the record (``to_dict()``)."""

    record: dict
    trajectory: np.ndarray
    true_params: object = None
    belief: object = None

    @property
    def name(self) -> str:
        return str(self.record.get("name", "scenario"))

    @property
    def label(self) -> str:
        v = (self.record.get("vehicle") or {}).get("name", "paper")
        return self.name if v == "paper" else f"{self.name}, vehicle {v}"

    @property
    def limits(self):
        rec = self.record.get("limits")
        return Limits(**rec) if isinstance(rec, dict) else None

    @property
    def vehicle(self):
        return None if self.true_params is None else self.true_params.vehicle

    def to_dict(self) -> dict:
        return dict(self.record)


@dataclass(frozen=True)
class SavedCase:
    """A case folder read back: the dataset (an :class:`xarray.Dataset`, or None when built
    from a :class:`Layout` in memory), its runs, the reference at the stored times, the
    content of ``config.json`` as saved (:func:`load_config` builds its RunSpec, which
    imports the model file it names), the case name, the scenario's record, the learning runs
    ({controller: :class:`StoredLearning`}), the command that wrote it and the scenario as
    the figures use it (:class:`StoredScenario`)."""

    name: str
    dataset: object
    runs: list
    reference: np.ndarray
    config: dict
    scenario: dict
    learning: dict = field(default_factory=dict)
    command: str = ""
    stored_scenario: StoredScenario | None = None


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
    make_folder(path.parent)
    with atomic_path(path) as tmp, netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
        for name, (values, attrs) in layout.coords.items():
            values = np.asarray(values)
            nc.createDimension(name, len(values))
            if values.dtype.kind in "US":
                var = nc.createVariable(name, str, (name,))
                var[:] = np.asarray(values, dtype=object)
            else:
                var = nc.createVariable(name, values.dtype, (name,),
                                        **(NC_ENCODING if len(values) > 1000 else {}))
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


def _same_series(a, b) -> bool:
    """Whether two runs hold the same stored series, bit for bit."""
    if len(a.t) != len(b.t) or not np.array_equal(a.t, b.t):
        return False
    if not all(np.array_equal(getattr(a, k), getattr(b, k)) for k in SIGNALS):
        return False
    ia, ib = a.internals or {}, b.internals or {}
    return set(ia) == set(ib) and all(np.array_equal(ia[k], ib[k]) for k in ia)


def _theta_record(scenario) -> dict | None:
    """The vehicle's θ_i entries (names, TeX, units), true values and the bounds of Ω_θ:
    what :func:`auvctl.plots.parameter_estimates` draws, so no model file is loaded to
    redraw it."""
    true, belief = getattr(scenario, "true_params", None), getattr(scenario, "belief", None)
    if true is None or belief is None:
        return None
    vehicle = true.vehicle
    names = [list(th) for th in vehicle.theta_names]
    lo, hi = belief.theta_bounds()
    flat = [n for th in names for n in th]
    return {"vehicle": vehicle.name, "names": names,
            "tex": {n: vehicle.tex(n) for n in flat}, "unit": {n: vehicle.unit(n) for n in flat},
            "true": [np.asarray(v, dtype=float).tolist() for v in lumped(true)],
            "lo": [np.asarray(v, dtype=float).tolist() for v in lo],
            "hi": [np.asarray(v, dtype=float).tolist() for v in hi]}


def case_layout(results: Sequence, config: dict | None = None, reference=None,
                learning: Sequence = (), command: str | None = None) -> Layout:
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

    # A learning controller's trial 0 that is its base law's run (LARC-0 = DIARC) is
    # stored once: its slot stays empty and learning_json names the run it equals.
    learners = {}
    for r in results:
        col = Column.of(r)
        if col.learns:
            learners.setdefault(r.controller, {"base": col.base, "method": col.method,
                                               "trial0": None})
    stored = []
    for r in results:
        col = Column.of(r)
        same = next((o for o in results if col.learns and col.iteration == 0
                     and not Column.of(o).learns and o.controller == col.base
                     and int(o.iteration) == 0 and _same_series(o, r)), None)
        if same is not None:
            learners[r.controller]["trial0"] = same.controller
        else:
            stored.append(r)
    variables = []
    for name, (dim, comps, units, long) in SIGNALS.items():
        coords[dim] = (np.array(comps), {})
        variables.append((name, dims + (dim,), {"units": units, "long_name": long},
                          [(slot(r), getattr(r, name)) for r in stored]))
    names = list(dict.fromkeys(k for r in results for k in (r.internals or {})))
    for name in names:
        blocks = [(slot(r), np.asarray(r.internals[name])) for r in stored
                  if name in (r.internals or {})]
        width = np.asarray(next(r.internals[name] for r in results
                                if name in (r.internals or {}))).shape[1]
        coords[f"{name}_index"] = (np.arange(width, dtype=np.int64), {})
        variables.append((f"internal_{name}", dims + (f"{name}_index",),
                          {"long_name": f"controller internal {name}"}, blocks))
    ref = (np.asarray(scenario.trajectory.position(t)) if reference is None
           else np.asarray(reference, dtype=float))
    coords["position_axis"] = (np.array(["x", "y", "z"]), {})
    variables.append(("reference", ("time", "position_axis"),
                      {"units": "m", "long_name": "original reference eta_1d(t)"},
                      [((slice(None), slice(None)), ref)]))
    learning = [lrn for lrn in learning if lrn.trials and lrn.trials[0].controller in ctrl]
    if learning:
        coords["path_axis"] = (np.array(PATH_AXES), {})
        variables.append(("ilc_shift", dims + ("path_axis",),
                          {"units": "m", "long_name": "learned shift eta_ILC = (s, h, e) each "
                           "trial ran with, path frame (along, cross, vertical); the "
                           "start-up blend is not included"},
                          [(slot(tr), np.asarray(u)[:, :3]) for lrn in learning
                           for tr, u in zip(lrn.trials, lrn.inputs, strict=True)]))
        ff_every = {int(lrn.info.get("feedforward_every", 1)) for lrn in learning}
        ff_len = {len(lrn.feedforward) for lrn in learning}
        if len(ff_every) == 1 and len(ff_len) == 1:
            every, n = ff_every.pop(), ff_len.pop()
            coords["feedforward_time"] = (np.arange(n) * scenario.dt * every,
                                          {"units": "s", "long_name": "time of the learned "
                                           "shift for the next trial"})
            variables.append(("ilc_feedforward", ("controller", "feedforward_time",
                                                  "path_axis"),
                              {"units": "m", "long_name": "learned shift for the next trial "
                               "(auvctl simulate --ilc-init DIR resumes from it)"},
                              [((ctrl.index(lrn.trials[0].controller),),
                                np.asarray(lrn.feedforward)) for lrn in learning]))
        for lrn in learning:
            rec = learners.setdefault(lrn.trials[0].controller, {"trial0": None})
            rec.update(base=lrn.base, method=lrn.info.get("method"),
                       next_iteration=int(lrn.trials[-1].iteration) + 1,
                       feedforward_every=int(lrn.info.get("feedforward_every", 1)),
                       startup_blend=lrn.info.get("startup_blend"),
                       config=lrn.config.to_dict() if hasattr(lrn.config, "to_dict") else None)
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
    theta = _theta_record(scenario)
    attrs = {
        "title": f"auvctl run: {scenario.name}", "format": LAYOUT_FORMAT,
        "format_version": LAYOUT_VERSION,
        "command": str(command or (config or {}).get("command", "") or ""),
        "case": scenario.name,
        "trajectory": scenario.trajectory.name, "disturbance": scenario.disturbance.name,
        "vehicle": scenario.vehicle.name,
        "paper_table": paper_table_key(scenario) or "", "dt": scenario.dt,
        "duration": scenario.duration, "log_every": every, "log_dt": every * scenario.dt,
        "n_steps": int(results[0].info.get("n_steps", scenario.n_steps)),
        "t_start": results[0].metrics.t_start if results[0].metrics else 100.0,
        "metrics_note": "mae, mse, totals, saturation: computed from every sample (dt), "
                        "t >= t_start, before the time series were decimated",
        "auvctl_version": __version__,
        "scenario_json": to_json(scenario.to_dict()),
        "config_json": to_json(config or {}),
        "learning_json": to_json(learners),
        "theta_json": to_json(theta) if theta is not None else "",
    }
    return Layout(coords=coords, variables=variables, attrs=attrs)


def case_dataset(results: Sequence, config: dict | None = None, reference=None,
                 learning: Sequence = (), command: str | None = None):
    """One case's runs as an :class:`xarray.Dataset`.

    Dimensions ``controller`` × ``iteration`` × ``time`` (and one per signal's components):
    variables ``state``, ``tau``, ``errors``, ``nu_d``, each controller internal as
    ``internal_<name>``, ``reference`` (η_1d at the stored times), and the metrics taken from
    every sample (``mae``, ``mse`` per axis; ``total_mae``, ``total_mse``; ``saturation``).
    With ``learning`` (ILCResults among ``results``): ``ilc_shift`` (the learned shift of
    every trial, path frame) and ``ilc_feedforward`` (the shift for the next trial, on its own
    time ``feedforward_time``). Slots a controller did not run (ISMC's learning iterations)
    are NaN, and so is a learning controller's trial 0 when it equals its base law's run bit
    for bit (``learning_json`` names that run under ``trial0``). The configuration
    (``config.json``'s content and the scenario) is in the attributes, flat keys for the
    common ones and the whole as JSON (``config_json``, ``scenario_json``, ``learning_json``,
    ``theta_json``: the vehicle's θ entries with their true values and bounds).

    Parameters
    ----------
    results : sequence of SimResult
        Runs on one scenario, all stored at the same rate (``info["log_every"]``).
    config : dict, optional
        From :func:`make_config`.
    reference : (n, 3) array, optional
        The reference at the stored times; default from the scenario's trajectory.
    learning : sequence of ILCResult, optional
    command : str, optional
        The command that wrote it (the figure set ``auvctl plot`` redraws); default
        ``config["command"]``.
    """
    return to_xarray(case_layout(results, config, reference, learning, command))


def write_netcdf(path, data) -> Path:
    """Write a :class:`Layout` (streamed, no xarray needed) or an :class:`xarray.Dataset`
    to ``path`` as compressed netCDF-4 (zlib level 4 with shuffle on every float variable),
    atomically (temporary file in the same folder + os.replace)."""
    if isinstance(data, Layout):
        return write_layout(path, data)
    path = Path(path)
    make_folder(path.parent)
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
        why = old_npz_message(path.parent) if path.name == TIMESERIES_FILE else None
        raise FieldError("path", str(path), why or "does not exist", "read_dataset")
    _check_readable(path, "read_dataset")
    try:
        with xr.open_dataset(path, engine="netcdf4", decode_timedelta=False) as ds:
            return ds.load()
    except _READ_ERRORS as exc:
        raise _unreadable(path, exc, "read_dataset") from None


# what netCDF4/HDF5/xarray raise on a damaged, truncated or foreign file
_READ_ERRORS = (OSError, ValueError, KeyError, IndexError, TypeError, RuntimeError)


def _check_readable(path: Path, owner: str) -> None:
    """Refuse an empty file in one line (FieldError) before a reader sees it."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise _unreadable(path, exc, owner) from None
    if size == 0:
        raise FieldError("path", str(path), "is empty (0 bytes): not a netCDF file written by "
                         "auvctl", owner)


def _unreadable(path, exc, owner: str) -> FieldError:
    """The one-line FieldError of a file a reader could not read (the reason kept short)."""
    if isinstance(exc, FieldError):
        return exc
    reason = " ".join(str(exc).split()) or type(exc).__name__
    if len(reason) > 160:
        reason = reason[:157] + "..."
    return FieldError("path", str(path), f"cannot be read as an auvctl netCDF file "
                      f"(damaged, truncated or another program's): {reason}", owner)


class _LayoutSource:
    """Reads a :class:`Layout` in memory as the readers read a file: per-run blocks by
    slot, whole variables materialised."""

    def __init__(self, layout: Layout) -> None:
        self.attrs = dict(layout.attrs)
        self.layout = layout
        self.coords = {k: np.asarray(v) for k, (v, _) in layout.coords.items()}
        self.vars = {name: (dims, blocks) for name, dims, _, blocks in layout.variables}

    def names(self):
        return list(self.vars)

    def run(self, name, i, j):
        for index, block in self.vars[name][1]:
            if index == (i, j):
                return np.asarray(block)
        return None

    def array(self, name):
        dims, blocks = self.vars[name]
        a = np.full(self.layout.shape(dims), np.nan)
        for index, block in blocks:
            a[index] = block
        return a


class _DatasetSource:
    """Reads an :class:`xarray.Dataset` of :func:`case_dataset`."""

    def __init__(self, ds) -> None:
        self.ds = ds
        self.attrs = dict(ds.attrs)
        self.coords = {k: np.asarray(ds[k].values) for k in ds.coords}
        self._cache = {}

    def names(self):
        return list(self.ds.data_vars)

    def array(self, name):
        if name not in self._cache:
            self._cache[name] = np.asarray(self.ds[name].values)
        return self._cache[name]

    def run(self, name, i, j):
        a = self.array(name)[i, j]
        return None if np.all(np.isnan(a)) else a


def _json_attr(src, key, default):
    """A JSON attribute of a stored file; one of another type than ``default`` (a file
    auvctl did not write, or edited) is a ValueError naming the attribute."""
    text = src.attrs.get(key) or ""
    value = json.loads(text) if text else default
    if default is not None and not isinstance(value, type(default)):
        raise ValueError(f"attribute {key} must hold a JSON {type(default).__name__}, "
                         f"got {type(value).__name__}")
    return value


def _stored(src) -> tuple:
    """(runs, learning) of a source (:class:`_LayoutSource`, :class:`_DatasetSource`)."""
    scenario = _json_attr(src, "scenario_json", {})
    learners = _json_attr(src, "learning_json", {})
    t = src.coords["time"]
    t_start = float(src.attrs.get("t_start", 100.0))
    every = int(src.attrs.get("log_every", 1))
    internals = [v for v in src.names() if v.startswith("internal_")]
    ctrl = [str(c) for c in src.coords["controller"]]
    its = [int(i) for i in src.coords["iteration"]]
    mae, mse = src.array("mae"), src.array("mse")
    tot_mae, tot_mse, sat = src.array("total_mae"), src.array("total_mse"), \
        src.array("saturation")
    shift = "ilc_shift" in src.names()
    runs, by_slot = [], {}

    def series(i, j):
        state = src.run("state", i, j)
        if state is None:
            return None
        return {"state": state, "tau": src.run("tau", i, j), "errors": src.run("errors", i, j),
                "nu_d": src.run("nu_d", i, j),
                "internals": {v[len("internal_"):]: a for v in internals
                              if (a := src.run(v, i, j)) is not None}}

    for i, c in enumerate(ctrl):
        for j, it in enumerate(its):
            data = series(i, j)
            rec = learners.get(c)
            if data is None and rec and it == 0 and rec.get("trial0") in ctrl:
                data = series(ctrl.index(rec["trial0"]), j)       # LARC-0 = its base's run
            if data is None:
                continue
            metrics = None if np.all(np.isnan(mae[i, j])) else Metrics(
                mae=dict(zip(AXES, map(float, mae[i, j]), strict=True)),
                mse=dict(zip(AXES, map(float, mse[i, j]), strict=True)),
                total_mae=float(tot_mae[i, j]), total_mse=float(tot_mse[i, j]),
                t_start=t_start)
            info = {"log_every": every, "n_steps": int(src.attrs.get("n_steps", len(t))),
                    "saturation_fraction": [float(v) for v in sat[i, j]]}
            if rec is not None:
                info["learning"] = {"method": rec.get("method"), "base": rec.get("base")}
                info["startup_blend"] = rec.get("startup_blend")
            run = StoredRun(controller=c, iteration=int(it), t=t, metrics=metrics,
                            scenario=scenario, info=info, **data)
            runs.append(run)
            by_slot[(i, j)] = run
    learning = {}
    for c, rec in learners.items():
        if c not in ctrl or not shift:
            continue
        i = ctrl.index(c)
        trials = [(j, by_slot[(i, j)]) for j in range(len(its)) if (i, j) in by_slot]
        inputs = [src.run("ilc_shift", i, j) for j, _ in trials]
        if not trials or any(u is None for u in inputs):
            continue
        ff_every = int(rec.get("feedforward_every", 1))
        if "ilc_feedforward" in src.names():
            ff_full = src.array("ilc_feedforward")[i]
            step = every // ff_every if every % ff_every == 0 else 1
            ff = ff_full[::step][:len(t)]
        else:
            ff_full, ff = None, np.full((len(t), 3), np.nan)
        learning[c] = StoredLearning(
            trials=[r for _, r in trials], inputs=inputs, feedforward=ff,
            feedforward_full=ff_full, base=str(rec.get("base") or "diarc"), scenario=scenario,
            info={**rec, "log_every": every})
    return runs, learning


def dataset_runs(ds) -> list:
    """The runs stored in a case dataset as :class:`StoredRun` (slots left NaN skipped; a
    learning controller's trial 0 stored as its base law's run is filled from it)."""
    return _stored(_DatasetSource(ds))[0]


def _stored_scenario(src, scenario: dict, reference) -> StoredScenario:
    theta = _json_attr(src, "theta_json", None)
    if not theta:
        return StoredScenario(record=scenario, trajectory=reference)
    vehicle = StoredVehicle(name=str(theta.get("vehicle", "paper")),
                            theta_names=tuple(tuple(n) for n in theta["names"]),
                            texs=dict(theta.get("tex") or {}),
                            units=dict(theta.get("unit") or {}),
                            truth=tuple(np.asarray(v, dtype=float) for v in theta["true"]))
    belief = scenario.get("belief") or {}
    return StoredScenario(
        record=scenario, trajectory=reference, true_params=_StoredParams(vehicle),
        belief=_StoredBelief(lo=tuple(np.asarray(v, dtype=float) for v in theta["lo"]),
                             hi=tuple(np.asarray(v, dtype=float) for v in theta["hi"]),
                             mode=belief.get("mode"), seed=belief.get("seed")))


def _saved_case(src, config: dict, name: str, dataset=None) -> SavedCase:
    runs, learning = _stored(src)
    scenario = _json_attr(src, "scenario_json", {})
    reference = src.array("reference")
    command = str(src.attrs.get("command", "") or "") or str(
        _json_attr(src, "config_json", {}).get("command", ""))     # a 0.3 file: its config
    return SavedCase(name=str(src.attrs.get("case", name)), dataset=dataset, runs=runs,
                     reference=reference, config=config, scenario=scenario,
                     learning=learning, command=command,
                     stored_scenario=_stored_scenario(src, scenario, reference))


def layout_case(layout: Layout, config: dict | None = None) -> SavedCase:
    """A :class:`Layout` read as :func:`read_case` reads its file (no file, no xarray): what
    the writers draw from, so the figures they write are those ``auvctl plot`` redraws."""
    return _saved_case(_LayoutSource(layout), config or {}, str(layout.attrs.get("case")))


def read_case(folder) -> SavedCase:
    """A folder written by :func:`save_case` or :func:`save_run` (``auvctl reproduce``'s case
    folders, ``auvctl simulate --out``), read back without simulating or loading any model
    file. A folder of NPZ time series (auvctl 0.3) is refused in one line saying how to re-run
    it."""
    folder = Path(folder)
    old = old_npz_message(folder)
    if old:
        raise FieldError("folder", str(folder), old, "read_case")
    path = folder / TIMESERIES_FILE
    ds = read_dataset(path)
    if ds.attrs.get("format") != LAYOUT_FORMAT:
        raise FieldError("path", str(path), f"is a netCDF file but not an auvctl time series "
                         f"(its 'format' attribute is {ds.attrs.get('format')!r}, expected "
                         f"{LAYOUT_FORMAT!r})", "read_case")
    cfg_path = folder / "config.json"
    try:           # as saved: building its RunSpec would import a model file it names
        config = json.loads(cfg_path.read_text(encoding="utf-8")) if cfg_path.is_file() else {}
    except (OSError, ValueError, RecursionError):
        config = {}
    try:
        return _saved_case(_DatasetSource(ds), config, folder.name, dataset=ds)
    except _READ_ERRORS as exc:      # a variable or attribute missing or malformed
        raise _unreadable(path, exc, "read_case") from None


def case_figures(case, learning=None, lazy: bool = False) -> dict:
    """The figures of one case of ``auvctl reproduce`` (:func:`auvctl.plots.paper_figures`,
    ``lazy`` passed on) from its runs — live results (a :class:`~auvctl.reproduce.CaseRun`)
    or a :class:`SavedCase` read back."""
    if isinstance(case, SavedCase):
        runs, scenario, reference, name = case.runs, case.scenario, case.reference, case.name
        if learning is None and case.learning:
            learning = next(iter(case.learning.values()))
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


def run_figures(case: SavedCase, lazy: bool = False) -> dict:
    """The figures of a run folder (``auvctl simulate --out``, :func:`save_run`):
    :func:`auvctl.plots.standard_figures` of the runs (of a learning controller its first
    learning trial and its last), and per learning run its learning curve and learned
    signals (zero-argument callables with ``lazy``)."""
    figs = dict(plots.standard_figures(_figure_results(case.runs), case.stored_scenario))
    for lrn in case.learning.values():
        for stem, draw in (("learning_curve", plots.learning_curve),
                           ("learned_signals", plots.learned_signals)):
            figs[stem] = functools.partial(draw, lrn) if lazy else draw(lrn)
    return figs


def folder_figures(case: SavedCase, lazy: bool = False) -> dict:
    """The figures of a saved folder, the set of the command that wrote it: the paper's
    figures for ``auvctl reproduce`` (:func:`case_figures`), else :func:`run_figures`."""
    if case.command == "reproduce":
        return case_figures(case, lazy=lazy)
    return run_figures(case, lazy=lazy)


def _column_name(r) -> str:
    return Column.of(r).label


def save_case(out_dir, case, config: dict, figures: bool = True, dpi: int = 110) -> list:
    """Write one case of ``auvctl reproduce`` into ``out_dir``: ``timeseries.nc`` (the
    :func:`case_dataset`), the paper's figures and the learning curve (PNG),
    ``metrics.json`` and ``config.json`` (last). ``case`` is a
    :class:`~auvctl.reproduce.CaseRun`. Returns the paths written."""
    results = list(case.results)
    learning = [case.learning] if getattr(case, "learning", None) is not None else []
    layout = case_layout(results, config, learning=learning, command="reproduce")
    payloads = []
    if figures:
        payloads += figure_payloads(folder_figures(layout_case(layout, config), lazy=True),
                                    dpi)
    spec = config.get("spec")
    spec = RunSpec.from_dict(spec) if isinstance(spec, dict) else spec
    payloads.append(("metrics.json", to_json(summary(results, spec), indent=1) + "\n"))
    return write_run_folder(out_dir, layout, payloads, config)


def replot_case(folder, dpi: int = 110) -> list:
    """Redraw a saved folder's figures (a reproduce case folder or a simulate folder) from
    its ``timeseries.nc`` (no simulation, no model file loaded); returns the PNG paths
    written."""
    return write_payloads(folder, figure_payloads(folder_figures(read_case(folder),
                                                                 lazy=True), dpi))


# --------------------------------------------------------------------------- ILC certificate

def certificate_layout(cert) -> Layout:
    """The :class:`Layout` of a :class:`~auvctl.frequency.Certificate`: per base law and
    trim the worst-case bound (``bound``: ω × axis incl. "coupled") and L_i·C_ii(jω) of every
    belief (``lc_real``, ``lc_imag``); the rest of the certificate as JSON in the attributes
    (``certificate_json``)."""
    keys = [k for k in cert.curves if k in cert.lc]     # the model rows (not "measured")
    laws = list(dict.fromkeys(k[0] for k in keys))
    trims = list(dict.fromkeys(k[1] for k in keys))
    bound, real, imag = [], [], []
    for law, trim in keys:
        b = cert.curves[(law, trim)]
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

    path = Path(path)
    _check_readable(path, "read_certificate")
    try:
        with netCDF4.Dataset(path, "r") as nc:
            nc.set_auto_mask(False)
            if "certificate_json" not in nc.ncattrs():
                raise FieldError("path", str(path), "is a netCDF file but not an auvctl ILC "
                                 "certificate (no 'certificate_json' attribute)",
                                 "read_certificate")
            return certificate_from_dataset(nc)
    except _READ_ERRORS as exc:
        raise _unreadable(path, exc, "read_certificate") from None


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

    workers = kw.pop("workers", 1)          # how it is computed, not what: not in the key
    key = hashlib.sha256((to_json(kw, sort_keys=True) + _source_hash()).encode()).hexdigest()
    if use_cache:
        check_cache_folder(cache_dir())      # a shared folder is refused, as for libraries
    path = cache_dir() / f"ilc_certificate-{key[:24]}.nc"
    if use_cache and path.is_file():
        try:
            return read_certificate(path), "cache"
        except (OSError, ValueError, KeyError, RuntimeError):
            pass                                  # unreadable: recompute and overwrite
    cert = certify(**kw, workers=workers)
    if use_cache:
        with contextlib.suppress(OSError):
            write_netcdf(path, certificate_layout(cert))
            old = sorted(cache_dir().glob("ilc_certificate-*.nc"),
                         key=lambda p: p.stat().st_mtime)[:-CERTIFICATES_KEPT]
            for p in old:                         # stale keys of earlier sources
                p.unlink()
    return cert, "computed"


def certificate_figures(cert, worst_case: bool = True) -> dict:
    """{stem: Figure}: ``ilc_certificate_bound`` and ``ilc_certificate_nyquist``, and for a
    computed certificate (one with its loop maps) ``ilc_certificate_sigma`` and
    ``ilc_certificate_loops`` and ``ilc_certificate_bode`` (python-control's singular-value,
    Nyquist and Bode plots of the worst candidate; ``worst_case=False`` leaves them out, so
    that a folder gets the same files whether its certificate was computed or read back)."""
    figs = {"ilc_certificate_bound": plots.convergence_bound(cert),
            "ilc_certificate_nyquist": plots.nyquist_disc(cert)}
    if worst_case and getattr(cert, "maps", None):
        figs["ilc_certificate_sigma"] = plots.singular_values(cert)
        figs["ilc_certificate_loops"] = plots.loop_nyquist(cert)
        figs["ilc_certificate_bode"] = plots.loop_bode(cert)
    return figs
