"""Run a small study's chunks here, in this process, without a dask cluster.

Starting dask costs more than a small study's whole work (importing distributed, starting
a local cluster and its event loop), so below ``IN_PROCESS_SECONDS`` of estimated one-core
work a run that names no scheduler and no kind of worker runs its chunks one after another
in this process. They go through the same ``worker.run_chunk`` into the same case store as
on a cluster, so the output is the same, a crash loses no finished chunk and ``--resume``
continues either kind of run. Ctrl-C is taken between chunks, as on a cluster.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hubrod_sweep.execute import worker
from hubrod_sweep.execute.interrupts import deferred_interrupt
from hubrod_sweep.plan.chunks import estimate_seconds
from hubrod_sweep.plan.grid import Grid
from hubrod_sweep.plan.layout import Layout

# Estimated one-core work [s] below which a run needs no cluster. Two local threads win only
# from about 2 s of work (dask's start costs about a second), and the estimate can be several
# times short of the truth (distinct speed profiles in a sample): a margin below that.
IN_PROCESS_SECONDS = 0.5


def runs_in_process(
    grid: Grid, scheduler: str | None = None, processes: bool | None = None
) -> bool:
    """Whether a run goes without a cluster: no scheduler named, the kind of local workers
    left to the engine (``processes`` None) and less than IN_PROCESS_SECONDS of work."""
    return scheduler is None and processes is None and estimate_seconds(grid) < IN_PROCESS_SECONDS


def execute(layout: Layout, store: Any, on_chunk: Callable[[int], None] | None = None) -> None:
    """Run every chunk of ``store.chunks`` not yet in ``store.done`` and store its result
    before the next one starts; ``on_chunk`` (progress) is called with its number of cases.
    Raises KeyboardInterrupt on Ctrl-C (after the chunk running then is stored)."""
    with deferred_interrupt() as interrupted:
        for chunk_id, cases in enumerate(store.chunks):
            if chunk_id in store.done:
                continue
            if interrupted():
                raise KeyboardInterrupt
            result = worker.run_chunk(*worker.task_arguments(layout, cases))
            store.write(chunk_id, result, worker.case_errors(result, cases))
            if on_chunk is not None:
                on_chunk(len(cases))
