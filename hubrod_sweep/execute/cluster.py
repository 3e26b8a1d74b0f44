"""Run a study's chunks on dask workers and stream their results into a case store.

Workers run ``worker.run_chunk``, which returns plain numpy arrays; the one place that
assembles is :func:`execute`, which writes each finished chunk into the store as it arrives
and keeps only a bounded number of chunks in flight. Every case is computed on its own by
the same code, so results are bit-identical whatever the worker count or chunking.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import uuid
from collections.abc import Callable, Iterator
from typing import Any

import dask
from distributed import Client, LocalCluster, as_completed

from hubrod_sweep.execute.worker import CASE_ERRORS, run_chunk
from hubrod_sweep.plan.chunks import delta_family_size, estimate_seconds
from hubrod_sweep.plan.grid import Grid, case_table
from hubrod_sweep.plan.layout import Layout

# Chunks submitted ahead per worker thread: keeps workers busy, bounds results in memory.
IN_FLIGHT_PER_THREAD = 3
CONNECT_TIMEOUT = 20  # seconds, connecting to an existing scheduler
# Log level of the local cluster's own messages (warnings and above would clutter stderr).
CLUSTER_LOG_LEVEL = logging.ERROR
# Where the local scheduler serves its HTTP endpoints (port 0: any free port, not 8787).
SCHEDULER_HTTP_ADDRESS = "127.0.0.1:0"
# Estimated one-core work [s] from which local workers are processes rather than threads:
# processes cost ~2 s to start but do not share the GIL with the Python work around kernels.
AUTO_PROCESSES_SECONDS = 20.0
# A forked worker inherits the imported modules instead of importing numpy, numba, dask and
# the package again (dask's default is spawn); safe, as the workers use none of this
# process's other threads' state. Spawn where there is no fork.
WORKER_START = "fork" if sys.platform.startswith("linux") else "spawn"


def choose_processes(grid: Grid, workers: int | None = None) -> bool:
    """Whether local workers should be processes: several workers and a long enough run."""
    k = workers or os.cpu_count() or 1
    return k > 1 and estimate_seconds(grid) >= AUTO_PROCESSES_SECONDS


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
        with Client(scheduler, timeout=CONNECT_TIMEOUT) as client:
            yield client
        return
    k = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.worker.multiprocessing-method": WORKER_START}):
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


def execute(
    client: Client,
    layout: Layout,
    store: Any,
    on_chunk: Callable[[int], None] | None = None,
) -> None:
    """Run every chunk of ``store.chunks`` not yet in ``store.done`` and store the results.

    ``store.write`` receives each chunk as it finishes; ``on_chunk`` (progress) is called with
    its number of cases.
    """
    grid = layout.grid
    todo = iter([c for c in range(len(store.chunks)) if c not in store.done])
    token = uuid.uuid4().hex[:12]
    threads = max(1, sum(client.nthreads().values()))
    running = as_completed()
    pending: dict[str, tuple[int, Any]] = {}  # future key -> (chunk number, future)

    def submit(chunk_id: int) -> None:
        chunk = store.chunks[chunk_id]
        share_delta = delta_family_size(grid, grid.case_inputs(int(chunk[0]))) > 1
        future = client.submit(
            run_chunk,
            grid.scene,
            case_table(grid, chunk),
            layout.variables,
            share_delta,
            key=f"hubrod-{token}-{chunk_id}",
        )
        pending[future.key] = (chunk_id, future)
        running.add(future)

    for _ in range(IN_FLIGHT_PER_THREAD * threads):
        chunk_id = next(todo, None)
        if chunk_id is None:
            break
        submit(chunk_id)
    try:
        for future in running:
            chunk_id, _ = pending.pop(future.key)
            result = future.result()
            cases = store.chunks[chunk_id]
            errors = [(int(cases[i]), msg) for i, msg in result.pop(CASE_ERRORS, ())]
            store.write(chunk_id, result, errors)
            future.release()
            if on_chunk is not None:
                on_chunk(len(store.chunks[chunk_id]))
            chunk_id = next(todo, None)
            if chunk_id is not None:
                submit(chunk_id)
    finally:
        running.clear()
        if pending:
            client.cancel([f for _, f in pending.values()])
