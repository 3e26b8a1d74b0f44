"""Run a study's chunks here, in this process, without a dask cluster.

Starting dask costs more than a small study's whole work (importing distributed, starting
a local cluster and its event loop), so a run that names no scheduler and no kind of worker
runs its chunks in this process: one after another below ``IN_PROCESS_SECONDS`` of estimated
one-core work, and on a pool of local threads above it wherever the engine would have chosen
threads anyway (its kernels release the GIL and little of its work is Python:
``chunks.choose_processes``). Either way the chunks go through the same ``worker.run_chunk``
into the same case store as on a cluster, so the output is the same, a crash loses no
finished chunk and ``--resume`` continues any kind of run. Ctrl-C is taken between chunks:
the chunks running then are finished and stored first.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

from hubrod_sweep.execute import worker
from hubrod_sweep.execute.interrupts import deferred_interrupt
from hubrod_sweep.plan.chunks import choose_processes, estimate_seconds
from hubrod_sweep.plan.grid import Grid
from hubrod_sweep.plan.layout import Layout

# Estimated one-core work [s] below which a run takes one thread: a second one would barely
# start before the end (and the estimate can be several times short of the truth: distinct
# speed profiles in a sample).
IN_PROCESS_SECONDS = 0.5
# Chunks submitted ahead per thread: keeps the threads busy, bounds results in memory.
IN_FLIGHT_PER_THREAD = 2
# Longest wait for a chunk before checking for Ctrl-C [s].
POLL_SECONDS = 0.2


def runs_in_process(
    grid: Grid, scheduler: str | None = None, processes: bool | None = None
) -> bool:
    """Whether a run is small enough for one thread of this process: no scheduler named,
    the kind of local workers left to the engine (``processes`` None) and less than
    IN_PROCESS_SECONDS of work."""
    return scheduler is None and processes is None and estimate_seconds(grid) < IN_PROCESS_SECONDS


def local_threads(
    grid: Grid,
    workers: int | None = None,
    scheduler: str | None = None,
    processes: bool | None = None,
) -> int:
    """Threads of this process a run takes instead of a cluster (0: it needs a cluster).

    1 for a small run (``runs_in_process``); ``workers`` (default the machine's cores) where
    no scheduler is named, the kind of workers is left to the engine and it would choose
    threads; 0 for a named scheduler, asked-for workers of either kind, or processes.
    """
    if runs_in_process(grid, scheduler, processes):
        return 1
    if scheduler is not None or processes is not None or choose_processes(grid, workers):
        return 0
    return workers or os.cpu_count() or 1


def execute(
    layout: Layout,
    store: Any,
    on_chunk: Callable[[int], None] | None = None,
    threads: int = 1,
) -> None:
    """Run every chunk of ``store.chunks`` not yet in ``store.done`` on ``threads`` threads
    and store each result as it finishes; ``on_chunk`` (progress) is called with its number
    of cases. Raises KeyboardInterrupt on Ctrl-C, once the chunks running then are stored;
    a chunk's exception ends the run the same way (the chunks stored stay stored)."""
    todo = iter([c for c in range(len(store.chunks)) if c not in store.done])
    with deferred_interrupt() as interrupted:
        if threads <= 1:
            for chunk_id in todo:
                if interrupted():
                    raise KeyboardInterrupt
                _store(store, chunk_id, _run(layout, store, chunk_id), on_chunk)
            return
        with ThreadPoolExecutor(threads, thread_name_prefix="hubrod") as pool:
            pending: dict[Future, int] = {}
            for chunk_id in todo:
                pending[pool.submit(_run, layout, store, chunk_id)] = chunk_id
                if len(pending) >= IN_FLIGHT_PER_THREAD * threads:
                    break
            try:
                _drain(layout, store, on_chunk, pool, pending, todo, interrupted)
            finally:
                for future in pending:
                    future.cancel()


def _run(layout: Layout, store: Any, chunk_id: int) -> dict:
    """One chunk's result (``worker.run_chunk``)."""
    return worker.run_chunk(*worker.task_arguments(layout, store.chunks[chunk_id]))


def _store(store: Any, chunk_id: int, result: dict, on_chunk: Callable | None) -> None:
    """Write a finished chunk to the store and count it."""
    cases = store.chunks[chunk_id]
    store.write(chunk_id, result, worker.case_errors(result, cases))
    if on_chunk is not None:
        on_chunk(len(cases))


def _drain(layout, store, on_chunk, pool, pending, todo, interrupted) -> None:
    """Store the pool's chunks as they finish, submitting the next one for each, until none
    is left; on Ctrl-C or a chunk's exception, submit no more and store those running."""
    stop: BaseException | None = None
    while pending:
        finished, _ = wait(list(pending), timeout=POLL_SECONDS, return_when=FIRST_COMPLETED)
        if stop is None and interrupted():
            stop = KeyboardInterrupt()
        for future in finished:
            chunk_id = pending.pop(future)
            if future.cancelled():
                continue
            error = future.exception()
            if error is not None:
                stop = stop or error
                continue
            _store(store, chunk_id, future.result(), on_chunk)
            if stop is None and interrupted():  # (Ctrl-C while it was stored)
                stop = KeyboardInterrupt()
            next_id = next(todo, None) if stop is None else None
            if next_id is not None:
                pending[pool.submit(_run, layout, store, next_id)] = next_id
        if stop is not None:
            for future in list(pending):
                if future.cancel():
                    pending.pop(future)
    if stop is not None:
        raise stop
