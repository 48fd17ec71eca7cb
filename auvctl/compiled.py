"""Compile CasADi Functions to C shared libraries, cached on disk, and call them cheaply.

:func:`compile_function` turns a Function (in practice the simulator's 1000-step chunk) into
generated C (CasADi's ``CodeGenerator``), compiles it with the system C compiler and loads it
back with ``ca.external``. The shared library is cached under a name that is the SHA-256 of
the generated source, the compiler's identity and the flags, so an unchanged loop is compiled
once per machine and every later process (a Monte Carlo worker, a new session) only loads it.

Cache folder: ``$AUVCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/auvctl``, else ``~/.cache/auvctl``.
Compiler: ``$CC`` (may carry arguments, e.g. ``CC="gcc -m64"``), else ``cc``.
Flags: ``<opt> -ffp-contract=off -fPIC -shared``; ``-ffp-contract=off`` forbids fused
multiply-adds so the compiled code rounds exactly as CasADi's virtual machine does
(compiled and VM agree to the last bits in practice; they are tested to rtol 1e-9).

If there is no working compiler, or compiling or loading fails, the original (VM) Function is
returned with a one-line ``RuntimeWarning`` (or, with ``strict=True``, a
:class:`CompileError` is raised).

Measured on the development machine (gcc 12, 2 cores): the ISMC chunk compiles in ≈ 0.7 s
and the DIARC chunk in ≈ 1–2 s at -O3 (-O1 and -O2 are no faster to build by much), so -O3 is
the default for every loop.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompileError", "cache_dir", "compiler", "compile_function", "compile_many",
           "generate_source", "FLAGS", "BufferedFunction"]

FLAGS = ("-ffp-contract=off", "-fPIC", "-shared")
COMPILE_TIMEOUT_S = 600.0


class CompileError(RuntimeError):
    """Generating, compiling or loading C code failed (raised only with ``strict=True``)."""


def cache_dir() -> Path:
    """The folder holding compiled loops (not created here).

    ``$AUVCTL_CACHE_DIR``, else ``$XDG_CACHE_HOME/auvctl``, else ``~/.cache/auvctl``.
    """
    env = os.environ.get("AUVCTL_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "auvctl"


def compiler() -> list[str] | None:
    """The C compiler command as an argv list (``$CC`` or ``cc``), or None if not found."""
    spec = os.environ.get("CC") or "cc"
    try:
        argv = shlex.split(spec)
    except ValueError:
        return None
    if not argv:
        return None
    exe = shutil.which(argv[0])
    if exe is None:
        return None
    return [exe, *argv[1:]]


@functools.lru_cache(maxsize=16)
def _compiler_identity(argv: tuple) -> str:
    """A string that changes when the compiler does: its ``--version`` banner and file."""
    exe = argv[0]
    try:
        st = os.stat(exe)
        ident = f"{os.path.realpath(exe)}:{st.st_size}:{int(st.st_mtime)}"
    except OSError:
        ident = exe
    try:
        out = subprocess.run([*argv, "--version"], capture_output=True, text=True, timeout=30)
        banner = (out.stdout or out.stderr).strip().splitlines()
        ident += "|" + (banner[0] if banner else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{' '.join(argv)}|{ident}"


def generate_source(fn: ca.Function) -> str:
    """C source of ``fn`` and its dependencies (CasADi CodeGenerator, no header)."""
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    cg.add(fn)
    return cg.dump()


def _digest(src: str, cc_ident: str, flags: list[str]) -> str:
    h = hashlib.sha256()
    for part in (src, cc_ident, " ".join(flags), ca.__version__, platform.machine(),
                 sys.platform):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


@contextlib.contextmanager
def _file_lock(path: Path):
    """An exclusive advisory lock, so concurrent processes compile one library once."""
    try:
        import fcntl
    except ImportError:          # not POSIX: no lock; the atomic rename still keeps it safe
        yield
        return
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


class _Job:
    """One Function on its way to a shared library."""

    def __init__(self, fn: ca.Function, opt: str, cc: list[str] | None, folder: Path) -> None:
        self.fn = fn
        self.name = fn.name()
        self.flags = [opt, *FLAGS]
        self.cc = cc
        self.info = {"path": "casadi-vm", "cc": " ".join(cc) if cc else None,
                     "flags": " ".join(self.flags), "so": None, "compile_s": 0.0,
                     "generate_s": 0.0, "load_s": 0.0, "cached": False, "hash": None}
        self.error: str | None = None
        self.proc = None
        self.so = None
        if cc is None:
            spec = os.environ.get("CC") or "cc"
            self.error = f"C compiler {spec!r} not found (set CC or install a C compiler)"
            return
        t0 = time.perf_counter()
        try:
            src = generate_source(fn)
        except Exception as exc:  # CasADi cannot generate this function
            self.error = f"code generation failed: {exc}".splitlines()[0]
            return
        self.info["generate_s"] = time.perf_counter() - t0
        digest = _digest(src, _compiler_identity(tuple(cc)), self.flags)
        self.info["hash"] = digest
        self.src = src
        self.folder = folder
        self.so = folder / f"{self.name}-{digest[:24]}.so"

    def start(self) -> None:
        """Begin compiling unless the library is cached; under a lock held until finish()."""
        if self.error is not None:
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.error = f"cannot create cache folder {self.folder}: {exc}"
            return
        if self.so.exists():
            self.info["cached"] = True
            return
        self._lock = _file_lock(self.so.with_suffix(".lock"))
        self._lock.__enter__()
        if self.so.exists():     # another process compiled it while we waited
            self.info["cached"] = True
            self._release()
            return
        self._t0 = time.perf_counter()
        fd, c_path = tempfile.mkstemp(prefix=f".{self.name}-", suffix=".c", dir=self.folder)
        with os.fdopen(fd, "w") as fh:
            fh.write(self.src)
        fd, so_tmp = tempfile.mkstemp(prefix=f".{self.name}-", suffix=".so", dir=self.folder)
        os.close(fd)
        self._c_path, self._so_tmp = c_path, so_tmp
        try:
            self.proc = subprocess.Popen([*self.cc, *self.flags, c_path, "-o", so_tmp, "-lm"],
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         text=True)
        except OSError as exc:
            self.error = f"cannot run C compiler {self.cc[0]!r}: {exc}"
            self._cleanup()

    def finish(self) -> None:
        if self.proc is not None:
            try:
                _, err = self.proc.communicate(timeout=COMPILE_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                _, err = self.proc.communicate()
                self.error = f"C compiler timed out after {COMPILE_TIMEOUT_S:.0f} s"
            else:
                if self.proc.returncode != 0:
                    first = next((ln for ln in err.splitlines() if ln.strip()), "")
                    self.error = (f"C compiler {self.cc[0]!r} failed "
                                  f"(exit {self.proc.returncode}): {first}")
                else:
                    os.replace(self._so_tmp, self.so)      # atomic: readers see all or nothing
            self.info["compile_s"] = time.perf_counter() - self._t0
            self._cleanup()
            self.proc = None

    def _cleanup(self) -> None:
        for p in (getattr(self, "_c_path", None), getattr(self, "_so_tmp", None)):
            if p and os.path.exists(p):
                with contextlib.suppress(OSError):
                    os.remove(p)
        self._release()

    def _release(self) -> None:
        lock = getattr(self, "_lock", None)
        if lock is not None:
            self._lock = None
            lock.__exit__(None, None, None)

    def load(self, strict: bool) -> tuple[ca.Function, dict]:
        if self.error is None:
            t0 = time.perf_counter()
            try:
                ext = ca.external(self.name, str(self.so))
            except Exception as exc:
                self.error = f"cannot load {self.so}: {exc}".splitlines()[0]
            else:
                self.info["load_s"] = time.perf_counter() - t0
                self.info["path"] = "compiled"
                self.info["so"] = str(self.so)
                return ext, self.info
        msg = f"auvctl: {self.error}; running {self.name!r} on the CasADi VM (slower)"
        if strict:
            raise CompileError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
        self.info["error"] = self.error
        return self.fn, self.info


def compile_many(fns, opt: str = "-O3", *, folder: Path | None = None,
                 strict: bool = False) -> list[tuple[ca.Function, dict]]:
    """:func:`compile_function` for several Functions, running the compilers concurrently."""
    cc = compiler()
    folder = cache_dir() if folder is None else Path(folder)
    jobs = [_Job(fn, opt, cc, folder) for fn in fns]
    leaders, seen = [], set()
    for job in jobs:             # the same library twice: compile it once (and do not
        if job.so is None or job.so not in seen:     # wait on our own lock)
            leaders.append(job)
            seen.add(job.so)
    # Locks are taken in one global order (by library path) so that processes compiling
    # overlapping sets cannot deadlock.
    leaders.sort(key=lambda j: str(j.so))
    try:
        for job in leaders:
            job.start()
        for job in leaders:
            job.finish()
    finally:
        for job in leaders:
            if job.proc is not None:
                job.proc.kill()
                job.proc.communicate()
                job.proc = None
            job._cleanup()
    return [job.load(strict) for job in jobs]


def compile_function(fn: ca.Function, opt: str = "-O3", *, folder: Path | None = None,
                     strict: bool = False) -> tuple[ca.Function, dict]:
    """Compile ``fn`` to C, cache the shared library and load it.

    Parameters
    ----------
    fn : casadi.Function
        Any Function CasADi can generate C for (SX, or MX calling SX such as mapaccum).
    opt : str
        Optimisation flag, default ``"-O3"``.
    folder : path, optional
        Cache folder; default :func:`cache_dir`.
    strict : bool
        Raise :class:`CompileError` instead of falling back to the VM.

    Returns
    -------
    (casadi.Function, dict)
        The compiled Function (or ``fn`` itself on fallback) and ``path_info``:
        ``path`` ("compiled" or "casadi-vm"), ``cc``, ``flags``, ``so`` (library path or
        None), ``compile_s`` (0 when loaded from the cache), ``generate_s``, ``load_s``,
        ``cached``, ``hash`` and, on fallback, ``error``.
    """
    return compile_many([fn], opt, folder=folder, strict=strict)[0]


class BufferedFunction:
    """Evaluate a Function on numpy buffers without DM conversions.

    ``ca.Function.__call__`` converts every input and output through ``DM``; for a chunk
    with a (38 × 1000) log that costs more than the compiled chunk itself. This binds numpy
    memory directly (``Function.buffer``). One instance is not thread-safe: make one per
    thread (they are cheap).
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self._buf, self._eval = fn.buffer()
        self.nnz_in = [fn.nnz_in(i) for i in range(fn.n_in())]
        self.nnz_out = [fn.nnz_out(i) for i in range(fn.n_out())]

    def __call__(self, args, outs) -> None:
        """``args``, ``outs``: C-contiguous float64 arrays holding each input's nonzeros
        (column-major order of the input), of at least ``nnz`` elements; results are
        written into ``outs``."""
        for i, a in enumerate(args):
            if not (a.flags.c_contiguous and a.dtype == np.float64 and a.size >= self.nnz_in[i]):
                raise ValueError(f"input {i} of {self.fn.name()} needs {self.nnz_in[i]} "
                                 "contiguous float64 values")
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(outs):
            if not (a.flags.c_contiguous and a.dtype == np.float64 and a.size >= self.nnz_out[i]):
                raise ValueError(f"output {i} of {self.fn.name()} needs {self.nnz_out[i]} "
                                 "contiguous float64 values")
            self._buf.set_res(i, memoryview(a))
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"evaluation of {self.fn.name()} failed (code {self._buf.ret()})")
