"""The driver of a batch: find the logs, skip what is committed, run the rest, compact.

The work runs in a local process pool (:class:`concurrent.futures.ProcessPoolExecutor`, fresh
``spawn``-ed interpreters) or on an existing Dask cluster (``scheduler="tcp://host:8786"``,
needs ``dask.distributed``: ``pip install 'mavframes[fleet]'``). Both run the same function,
:func:`mavframes.fleet.work.process_log`, on the same paths, and every output is a pure function
of the log's bytes and the settings, so the dataset is the same either way. On a cluster the
workers open the paths the driver found and write into the dataset folder themselves: both must
be the same paths on every machine (one shared filesystem, mounted at the same place).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING

from mavframes.errors import UserError
from mavframes.fleet.discover import find_logs
from mavframes.fleet.store import Dataset, path_id
from mavframes.fleet.work import ERRORS_SCHEMA, FLIGHTS_SCHEMA, Outcome, error_row, process_log

#: ``flights.parquet`` and ``errors.parquet`` are rewritten after this many logs (and at the end),
#: so a long batch can be looked at while it runs.
COMPACT_EVERY = 100

if TYPE_CHECKING:  # pragma: no cover
    from mavframes.config import Config


@dataclass
class BatchResult:
    """Counts of one run; ``dataset`` the output folder."""

    dataset: Path
    found: int = 0  # logs among the inputs
    ignored: int = 0  # files in folders that are not logs
    known: int = 0  # skipped without opening: committed by an earlier run (same path, size, mtime)
    done: int = 0  # read and committed by this run
    skipped: int = 0  # opened and hashed, but its content was committed already
    errors: int = 0  # could not be read (this run)
    flights_rows: int = 0  # rows of flights.parquet after this run
    errors_rows: int = 0  # rows of errors.parquet after this run
    bytes_read: int = 0  # bytes of the logs read by this run
    elapsed_s: float = 0.0
    dashboard: str | None = None  # the Dask dashboard, when a cluster ran it
    failures: list[Outcome] = field(default_factory=list)


class SchedulerError(UserError, ValueError):
    """The Dask scheduler cannot be used (one line)."""


@contextmanager
def _local_pool(workers: int) -> Iterator[tuple[Callable, Callable, None]]:
    from concurrent.futures import as_completed

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"))
    try:
        yield (lambda path, *args: pool.submit(process_log, path, *args)), as_completed, None
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


@contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM that arrive in the block take effect (their handler, else their
    default action) once it ends: a worker process being started gets all it needs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in _HELD}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in held[:1]:
            handler = previous[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(s)


#: The signals :func:`_signals_held` holds.
_HELD = (signal.SIGINT, signal.SIGTERM)


def _probe(address: str) -> None:
    """Fail at once (connection refused, unknown host) for a ``tcp://host:port`` nobody serves."""
    import socket
    from urllib.parse import urlsplit

    u = urlsplit(address if "://" in address else f"tcp://{address}")
    if u.scheme == "tcp" and u.hostname and u.port:
        socket.create_connection((u.hostname, u.port), timeout=10).close()


@contextmanager
def _dask(address: str) -> Iterator[tuple[Callable, Callable, str | None]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SchedulerError(
            "--scheduler needs dask.distributed: pip install 'mavframes[fleet]'"
        ) from None
    try:
        _probe(address)
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address}: {e}") from None
    try:

        def submit(path, *args):
            return client.submit(process_log, path, *args, pure=False)

        served = "dashboard" in client.scheduler_info().get("services", {})
        yield submit, as_completed, client.dashboard_link if served else None
    finally:
        client.close()


class WorkerFailed(RuntimeError):
    """The task of a log did not finish: its worker died (out of memory?) or could not run it."""


def _result(future, path: str) -> Outcome | None:
    """The task's outcome; None when a local worker process died (which log killed it is not
    known: every log that was in the pool then is read again, alone)."""
    try:
        return future.result()
    except BrokenProcessPool:
        return None
    except Exception as e:
        return Outcome("error", path, reason=f"worker failed: {type(e).__name__}: {e}")


def _alone(path: str, *args) -> Outcome:
    """One log in a pool of its own: a worker that dies now died of this log."""
    with _local_pool(1) as (submit, _, _dashboard):
        o = _result(submit(path, *args), path)
    return o or Outcome("error", path, reason="its worker process died reading it (out of memory?)")


def _tally(o: Outcome, ds: Dataset, result: BatchResult, flights, errors, known) -> Outcome:
    """Count one outcome, take its part into the catalogues and its path into the cache."""
    if o.log_id is None:  # the task never ran to its end: record it here
        pid = path_id(o.path)
        ds.commit(pid, [], "error", error_row(pid, o.path, None, WorkerFailed(o.reason)))
        o = Outcome("error", o.path, pid, reason=o.reason)
    if o.status == "done":
        result.done += 1
        result.bytes_read += o.size
        flights.add(o.log_id)
        errors.discard(o.log_id)
    elif o.status == "skipped":
        result.skipped += 1
    else:
        result.errors += 1
        result.failures.append(o)
        errors.add(o.log_id)
    if not o.log_id.startswith("path-"):
        known[o.path] = (o.size, o.mtime_ns, o.log_id)
        errors.discard(path_id(o.path))  # the file can be opened now
    return o


def run_batch(
    paths: list[str | Path],
    out: str | Path,
    config: Config | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_errors: bool = False,
    on_start: Callable[[int, BatchResult], None] | None = None,
    on_outcome: Callable[[Outcome, BatchResult], None] | None = None,
) -> BatchResult:
    """Read every log under ``paths`` into the dataset ``out`` (see :mod:`mavframes.fleet`).

    Parameters
    ----------
    paths
        Files, folders (searched recursively) and glob patterns.
    out
        The dataset folder (created; an existing one is added to).
    config
        Settings (:class:`mavframes.config.Config`); an existing dataset must have been made
        with the same ones.
    workers
        Local worker processes (default: the machine's cores); ignored with ``scheduler``.
    scheduler
        Address of a running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    retry_errors
        Read again the logs an earlier run could not read (e.g. after an upgrade).
    on_start, on_outcome
        ``on_start(to_read, result)`` once the logs are found; ``on_outcome(outcome, result)``
        after each log.
    """
    from mavframes.config import Config

    t0 = time.perf_counter()
    config = config or Config()
    ds = Dataset(out)
    found = find_logs(list(paths), exclude=[out])
    ds.open(config)
    result = BatchResult(ds.root, found=len(found.logs), ignored=found.ignored)
    committed = ds.committed()
    known = ds.known_paths()
    known_before = dict(known)
    flights = ds.catalogue("flights", FLIGHTS_SCHEMA)
    errors = ds.catalogue("error", ERRORS_SCHEMA)
    todo = []
    for p in found.logs:
        try:
            st = os.stat(p)
        except OSError:
            todo.append(p)  # the worker records why
            continue
        k = known.get(p)
        kind = committed.get(k[2]) if k and k[:2] == (st.st_size, st.st_mtime_ns) else None
        if kind == "flights" or (kind == "error" and not retry_errors):
            result.known += 1
        else:
            todo.append(p)
    runner = _dask(scheduler) if scheduler else _local_pool(workers or os.cpu_count() or 1)
    try:
        with runner as (submit, as_completed, dashboard):
            result.dashboard = dashboard
            if on_start:
                on_start(len(todo), result)
            args = (str(ds.root), config, retry_errors)
            with _signals_held():  # local workers start here: none is left half started
                futures = {submit(p, *args): p for p in todo}
            orphans = []
            for finished, fut in enumerate(as_completed(list(futures)), 1):
                o = _result(fut, futures[fut])
                if o is None:
                    orphans.append(futures[fut])
                    continue
                o = _tally(o, ds, result, flights, errors, known)
                if finished % COMPACT_EVERY == 0:
                    flights.write()
                    errors.write()
                if on_outcome:
                    on_outcome(o, result)
        for path in orphans:
            o = _tally(_alone(path, *args), ds, result, flights, errors, known)
            if on_outcome:
                on_outcome(o, result)
    finally:
        if known != known_before:
            ds.remember_paths(known)
        flights.sync()
        errors.sync()
        result.flights_rows, result.errors_rows = flights.write(), errors.write()
        result.elapsed_s = time.perf_counter() - t0
    return result
