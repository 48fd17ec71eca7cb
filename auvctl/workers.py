"""Samples on workers that may be lost: local processes or a Dask cluster.

Both runners keep a bounded window of samples in flight (a study of 10⁹ samples does not
create 10⁹ futures) and hand each finished record to ``got`` as it arrives. A sample whose
worker dies is resubmitted, at most :data:`MAX_ATTEMPTS` times in all; beyond that, or when a
Dask study has had no worker for :data:`WORKERLESS_WAIT` s, or its scheduler is gone, the
study stops with :class:`StudyStopped` and the samples handed to ``got`` so far are the ones
kept (a study journal, :mod:`auvctl.journal`, has them on disk).

An exception raised by the task itself (bad user code, a bug) is not a lost worker: it is
raised as it is.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .errors import FieldError

__all__ = ["MAX_ATTEMPTS", "WORKERLESS_WAIT", "CONNECT_TIMEOUT", "StudyStopped", "run_pool",
           "run_dask", "connect", "disconnect", "quiet_dask", "silence_dask"]

MAX_ATTEMPTS = 3          # tries of one sample on workers that die (a crash is not retried
                          # for ever: a sample that kills its worker each time stops the study)
WORKERLESS_WAIT = 60.0    # s a Dask study waits for a worker when it has none
CONNECT_TIMEOUT = 5.0     # s to reach a Dask scheduler; beyond, the address is bad input
POLL = 1.0                # s between two looks at the Dask cluster while nothing finishes


class StudyStopped(RuntimeError):
    """The study could not go on; the samples finished before are kept by the caller."""


class _Retry:
    """The samples still to run: a lazy iterator, with lost samples going first."""

    def __init__(self, items: Iterable, key: Callable, max_attempts: int) -> None:
        self.items, self.key, self.max_attempts = iter(items), key, max_attempts
        self.lost: deque = deque()
        self.attempts: dict = {}
        self.resubmitted = 0

    def next(self):
        if self.lost:
            return self.lost.popleft()
        return next(self.items, None)

    def again(self, item, why: str) -> None:
        k = self.key(item)
        self.attempts[k] = self.attempts.get(k, 1) + 1
        if self.attempts[k] > self.max_attempts:
            raise StudyStopped(f"sample {k} was lost with its worker {self.max_attempts} "
                               f"times ({why}); it is not tried again")
        self.lost.append(item)
        self.resubmitted += 1


def run_pool(fn: Callable, args: tuple, items: Iterable, workers: int, got: Callable, *,
             key: Callable, mp_context=None, initializer=None, initargs=(),
             log: Callable | None = None, max_attempts: int = MAX_ATTEMPTS) -> dict:
    """Run ``fn(*args, item)`` for each item on ``workers`` local processes.

    A dead worker breaks the whole pool (Python's ProcessPoolExecutor): the samples in flight
    are resubmitted to a new pool; those that finished are kept. Returns counts
    (``pool_restarts``, ``resubmitted``).
    """
    todo = _Retry(items, key, max_attempts)
    window, restarts = 2 * workers, 0
    while True:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp_context,
                                 initializer=initializer, initargs=initargs) as pool:
            inflight: dict = {}
            try:
                broken = _pool_round(pool, fn, args, todo, window, inflight, got)
            except BaseException:
                for fut in inflight:          # do not wait for the rest of a failed study
                    fut.cancel()
                raise
        if not broken:
            return {"pool_restarts": restarts, "resubmitted": todo.resubmitted}
        restarts += 1
        lost = []
        for fut, item in inflight.items():    # what finished before the break is kept
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                got(fut.result())
            else:
                lost.append(item)
        for item in lost:
            todo.again(item, "a worker process died")
        if log is not None:
            log(f"a worker process died; {len(lost)} sample(s) in flight resubmitted "
                f"(restart {restarts})")


def _pool_round(pool, fn, args, todo: _Retry, window: int, inflight: dict, got) -> bool:
    """Feed the pool until the items run out (False) or the pool breaks (True)."""
    while True:
        while len(inflight) < window:
            item = todo.next()
            if item is None:
                break
            try:
                inflight[pool.submit(fn, *args, item)] = item
            except BrokenProcessPool:
                todo.lost.appendleft(item)
                return True
        if not inflight:
            return False
        done, _ = wait(inflight, return_when=FIRST_COMPLETED)
        for fut in done:
            try:
                rec = fut.result()
            except BrokenProcessPool:
                return True
            del inflight[fut]
            got(rec)


def connect(address: str):
    """A ``distributed.Client`` on ``address``, or one-line bad input within
    :data:`CONNECT_TIMEOUT` s."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise ImportError("scheduler= needs dask.distributed, which is not installed; install "
                          "it with: pip install \"dask[distributed]\" (or auvctl[dask])") from exc
    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except Exception as exc:        # refused, timed out, or not a Dask scheduler at all
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise FieldError("scheduler", address, f"no Dask scheduler answers there within "
                         f"{CONNECT_TIMEOUT:g} s ({why[:200]})") from None


def disconnect(client) -> None:
    """Close a client made by :func:`connect` (quietly when its scheduler is gone)."""
    try:
        client.close(timeout=CONNECT_TIMEOUT)
    except Exception:
        pass


def run_dask(fn: Callable, args: tuple, items: Iterable, client, got: Callable, *,
             key: Callable, log: Callable | None = None, max_attempts: int = MAX_ATTEMPTS,
             workerless_wait: float = WORKERLESS_WAIT) -> dict:
    """Run ``fn(*args, item)`` for each item on the Dask cluster of ``client``.

    Dask reschedules the task of a lost worker itself; a task that lost too many workers
    (``KilledWorker``) is resubmitted here, within ``max_attempts``. Returns counts
    (``resubmitted``).
    """
    return _dask_loop(client, fn, args, _Retry(items, key, max_attempts), got, log,
                      workerless_wait)


@contextlib.contextmanager
def quiet_dask():
    """Dask's own log lines off while a study talks to its cluster: its client logs a lost
    scheduler as a traceback, on a background thread, until the client is closed; the study
    says it in one line (:class:`StudyStopped`). Dask configures several loggers
    (``distributed``, ``distributed.client``, ...), each with its own handler."""
    saved = silence_dask()
    try:
        yield
    finally:
        for name, level in saved.items():
            logging.getLogger(name).setLevel(level)


def silence_dask() -> dict:
    """Turn Dask's loggers off (for good: a command that ends with its client); returns
    their levels before. Imports Dask first: importing it sets its loggers' levels."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return {}
    saved = {name: logging.getLogger(name).level for name in _dask_loggers()}
    for name in saved:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    return saved


def _dask_loggers() -> list:
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    return sorted(set(names) | {"distributed", "distributed.client"})


def _n_workers(client) -> int:
    try:
        return len(client.scheduler_info()["workers"])
    except Exception as exc:
        raise StudyStopped(f"lost the Dask scheduler ({_why(exc)})") from None


def _why(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 120 else text[:117] + "..."


class _TaskError(Exception):
    """The task's own exception, carried past the loop's scheduler guard."""

    def __init__(self, error: BaseException) -> None:
        super().__init__(str(error))
        self.error = error


def _dask_loop(client, fn, args, todo: _Retry, got, log, workerless_wait: float) -> dict:
    """Feed the cluster a bounded window; every exception of the client's (a closed comm, a
    cancelled future, a timeout) is the scheduler lost, but the task's own and ``got``'s."""
    from distributed import wait as dask_wait

    inflight: dict = {}
    alone_since = None
    try:
        window = _guarded(lambda: max(4, 2 * max(1, sum(client.nthreads().values()))))
        while True:
            while len(inflight) < window:
                item = todo.next()
                if item is None:
                    break
                inflight[_guarded(lambda it=item: client.submit(fn, *args, it, pure=False))] = item
            if not inflight:
                return {"resubmitted": todo.resubmitted}
            done = _guarded(lambda: _wait_some(dask_wait, inflight))
            if not done:
                if _n_workers(client):
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                elif time.monotonic() - alone_since > workerless_wait:
                    raise StudyStopped(f"no Dask worker for {workerless_wait:g} s")
                continue
            for fut in done:
                item = inflight.pop(fut)
                rec = _guarded(lambda f=fut, it=item: _dask_result(f, it, todo, log))
                if rec is not None:
                    got(rec)
    except _TaskError as exc:
        raise exc.error from None
    except BaseException:
        for fut in inflight:
            with contextlib.suppress(Exception):
                fut.cancel()
        raise


def _guarded(call):
    """``call()``; a failure of the client's own is :class:`StudyStopped` (scheduler lost)."""
    try:
        return call()
    except (StudyStopped, _TaskError):
        raise
    except Exception as exc:
        raise StudyStopped(f"lost the Dask scheduler ({_why(exc)})") from None


def _wait_some(dask_wait, inflight: dict):
    """The futures finished within :data:`POLL` s (none when the wait times out)."""
    try:
        return dask_wait(list(inflight), timeout=POLL, return_when="FIRST_COMPLETED")[0]
    except TimeoutError:
        return ()


def _dask_result(fut, item, todo: _Retry, log):
    """The record of a finished future, or None when its sample was resubmitted."""
    if fut.status == "finished":
        return fut.result()
    if fut.status == "error":
        exc = fut.exception()
        if type(exc).__name__ != "KilledWorker":
            raise _TaskError(exc)       # the task's own error
        why = "its Dask workers died"
    else:                               # cancelled or lost: the scheduler dropped it
        if fut.client.status not in ("running", "connecting"):
            raise StudyStopped(f"lost the Dask scheduler (future {fut.status})")
        why = f"its Dask task was {fut.status}"
    todo.again(item, why)
    if log is not None:
        log(f"sample {todo.key(item)} resubmitted ({why})")
    return None
