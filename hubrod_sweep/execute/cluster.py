"""Run a study's chunks on dask workers and stream their results into a case store.

Workers run ``worker.run_chunk``, which returns plain numpy arrays; the one place that
assembles is :func:`execute`, which writes each finished chunk into the store as it arrives
and keeps only a bounded number of chunks in flight. Every case is computed on its own by
the same code, so results are bit-identical whatever the worker count or chunking.

Faults end a run with one line and the case store intact for ``--resume``: Ctrl-C is
taken between waits (workers ignore it, so none prints a traceback); a lost scheduler
raises :class:`SchedulerLost`; no worker for ``worker_timeout`` seconds raises
:class:`NoWorkers`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import CancelledError
from typing import Any

import dask
from distributed import Client, LocalCluster, wait
from distributed.client import FIRST_COMPLETED
from distributed.comm.core import CommClosedError

from hubrod_sweep.execute.interrupts import deferred_interrupt, in_main_thread
from hubrod_sweep.execute.worker import case_errors, run_chunk, task_arguments
from hubrod_sweep.plan.layout import Layout

# Chunks submitted ahead per worker thread: keeps workers busy, bounds results in memory.
IN_FLIGHT_PER_THREAD = 3
CONNECT_TIMEOUT = 20  # seconds, connecting to an existing scheduler
# Log level of the local cluster's own messages (warnings and above would clutter stderr).
CLUSTER_LOG_LEVEL = logging.ERROR
# Where the local scheduler serves its HTTP endpoints (port 0: any free port, not 8787).
SCHEDULER_HTTP_ADDRESS = "127.0.0.1:0"
# A forked worker inherits the imported modules instead of importing numpy, numba, dask and
# the package again (dask's default is spawn); safe, as the workers use none of this
# process's other threads' state. Spawn where there is no fork.
WORKER_START = "fork" if sys.platform.startswith("linux") else "spawn"
# Seconds without any worker after which a run gives up (its finished chunks are kept).
WORKER_TIMEOUT = 60.0
# Longest wait for a chunk before checking for Ctrl-C, the scheduler and the workers [s].
POLL_SECONDS = 0.5
# Longest wait for a finished chunk's result before the cluster is checked again (a longer
# transfer is waited for again).
RESULT_SECONDS = 5.0
# Loggers of dask's own messages (and of its event loop) while the run's faults are reported
# as one line.
DASK_LOGGERS = ("distributed", "tornado", "asyncio")


class RunFailed(RuntimeError):
    """A fault of the cluster that ends the run; its message is the one line to print."""

    one_line = True  # (the command line prints the message without the class name)


class SchedulerLost(RunFailed):
    """The connection to the dask scheduler was lost."""


class NoWorkers(RunFailed):
    """No worker was connected for ``worker_timeout`` seconds."""


@contextlib.contextmanager
def connect(
    workers: int | None = None, scheduler: str | None = None, processes: bool = False
) -> Iterator[Client]:
    """A dask client: an existing scheduler, or a local cluster started for the run.

    ``scheduler``: address of a running dask.distributed scheduler, e.g. ``tcp://host:8786``;
    else ``workers`` local workers (default the machine's cores): threads in this process, or
    with ``processes`` processes of one thread each.
    """
    if scheduler:
        with _quiet_dask(), Client(scheduler, timeout=CONNECT_TIMEOUT) as client:
            yield client
        return
    k = workers or os.cpu_count() or 1
    config = {"distributed.worker.multiprocessing-method": WORKER_START}
    with dask.config.set(config), _children_ignore_sigint():
        cluster = LocalCluster(
            n_workers=k if processes else 1,
            threads_per_worker=1 if processes else k,
            processes=processes,
            dashboard_address=None,
            scheduler_kwargs={"dashboard_address": SCHEDULER_HTTP_ADDRESS},
            silence_logs=CLUSTER_LOG_LEVEL,
        )
    with cluster, Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Processes started inside ignore SIGINT (inherited): Ctrl-C reaches the whole
    process group, and only this process should act on it (by closing the cluster)."""
    if not in_main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """dask's own log messages off (a lost scheduler logs tracebacks; so does, at exit, a
    result fetch that a lost worker left behind); faults that end the run are raised as
    RunFailed instead."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in DASK_LOGGERS]
    loggers = [logging.getLogger(name) for name in {*DASK_LOGGERS, *names}]
    levels = [log.level for log in loggers]
    for log in loggers:
        log.setLevel(logging.CRITICAL + 1)
    yield  # (a run ended by a fault leaves them off: dask's dropped tasks log at exit)
    for log, level in zip(loggers, levels, strict=True):
        log.setLevel(level)


class _Watch:
    """Faults of the cluster seen between waits: the scheduler gone, no worker too long."""

    def __init__(self, client: Client, worker_timeout: float) -> None:
        self.client, self.timeout = client, worker_timeout
        self.since: float | None = None  # when the last worker left

    def check(self) -> None:
        if self.client.status not in ("running", "connecting"):
            raise SchedulerLost(self.lost())
        try:
            workers = len(self.client.nthreads())
        except Exception:  # (the scheduler is gone, or going)
            raise SchedulerLost(self.lost()) from None
        if workers:
            self.since = None
            return
        now = time.monotonic()
        self.since = now if self.since is None else self.since
        if now - self.since > self.timeout:
            raise NoWorkers(
                f"no dask worker connected for {self.timeout:g} s; start workers and rerun "
                "with --resume (finished chunks are kept)"
            )

    def lost(self) -> str:
        address = getattr(self.client.scheduler, "address", None) or "its address"
        return (
            f"lost the connection to the dask scheduler at {address}; restart it (or run "
            "locally) and rerun with --resume (finished chunks are kept)"
        )


def execute(
    client: Client,
    layout: Layout,
    store: Any,
    on_chunk: Callable[[int], None] | None = None,
    worker_timeout: float = WORKER_TIMEOUT,
) -> None:
    """Run every chunk of ``store.chunks`` not yet in ``store.done`` and store the results.

    ``store.write`` receives each chunk as it finishes; ``on_chunk`` (progress) is called with
    its number of cases. Raises KeyboardInterrupt on Ctrl-C, SchedulerLost, or NoWorkers
    after ``worker_timeout`` seconds without a worker; the chunks stored stay stored.
    """
    todo = iter([c for c in range(len(store.chunks)) if c not in store.done])
    token = uuid.uuid4().hex[:12]
    threads = max(1, sum(client.nthreads().values()))
    pending: dict[Any, int] = {}  # future -> chunk number

    def submit(chunk_id: int) -> None:
        args = task_arguments(layout, store.chunks[chunk_id])
        future = client.submit(run_chunk, *args, key=f"hubrod-{token}-{chunk_id}")
        pending[future] = chunk_id

    for _ in range(IN_FLIGHT_PER_THREAD * threads):
        chunk_id = next(todo, None)
        if chunk_id is None:
            break
        submit(chunk_id)
    watch = _Watch(client, worker_timeout)
    try:
        with deferred_interrupt() as interrupted:
            while pending:
                if interrupted():
                    raise KeyboardInterrupt
                finished = _wait_some(list(pending), watch)
                if not finished:
                    watch.check()
                    continue
                for future in finished:
                    done_id = pending.pop(future)
                    _store_result(store, done_id, future, watch)
                    if on_chunk is not None:
                        on_chunk(len(store.chunks[done_id]))
                    chunk_id = next(todo, None)
                    if chunk_id is not None:
                        submit(chunk_id)
    finally:
        if pending and client.status == "running":
            with contextlib.suppress(Exception):
                client.cancel(list(pending))


def _wait_some(futures: list, watch: _Watch) -> list:
    """The futures finished within POLL_SECONDS (none if none), in submission order."""
    try:
        done, _ = wait(futures, timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
    except TimeoutError:
        return []
    except CancelledError:  # (only the client cancels them when the scheduler is lost)
        raise SchedulerLost(watch.lost()) from None
    return [f for f in futures if f in done]


def _store_result(store: Any, chunk_id: int, future: Any, watch: _Watch) -> None:
    """Write a finished chunk to the store (a cancelled one means the scheduler is gone; a
    result whose worker died before it was fetched is waited for under ``watch``)."""
    while True:
        if future.status == "cancelled":
            raise SchedulerLost(watch.lost())
        if future.status not in ("finished", "error"):  # (its worker died: it is redone)
            time.sleep(POLL_SECONDS)
            watch.check()
            continue
        try:
            result = future.result(timeout=RESULT_SECONDS)
            break
        except TimeoutError:  # (its worker died while it was fetched)
            watch.check()
        except (CommClosedError, OSError):  # (fetching the result from a lost scheduler)
            raise SchedulerLost(watch.lost()) from None
    store.write(chunk_id, result, case_errors(result, store.chunks[chunk_id]))
    future.release()
