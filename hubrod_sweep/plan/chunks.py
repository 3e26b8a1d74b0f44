"""The chunks of a grid: cases grouped by shape, sized by their estimated cost.

Cases that differ only in delta (a delta family, ``shares_delta``) stay in one chunk, where
the worker solves them once: those along a swept delta axis, and the points of a sample that
differ only in a sampled delta (in the saltelli design, A_j and AB_delta,j).
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from hubrod_sweep.methods.case import method_of
from hubrod_sweep.plan.grid import Grid
from hubrod_sweep.scenes import SCENES

TASK_SECONDS = 0.25  # wall time of one chunk on one worker [s]: large against dask's per task
MIN_CHUNKS_PER_WORKER = 4  # per group, so that workers finish together
MAX_CHUNK_CASES = 5000  # whatever the estimate says
# Cost of one modes case (a 4N x 4N eigenproblem) at N = 8 [s]; scales with N^3.
MODES_CASE_SECONDS = 6e-4
# Estimated one-core work [s] from which local workers are processes rather than threads:
# processes cost ~2 s to start but do not share the GIL with the Python work around kernels
# (unless that work is at most THREADS_PYTHON_SHARE of the whole: then threads scale).
AUTO_PROCESSES_SECONDS = 20.0
THREADS_PYTHON_SHARE = 0.3


def estimate_case_seconds(scene: str, inputs: Mapping[str, Any]) -> float:
    """Rough wall time of one case on one core [s], for choosing chunk sizes."""
    n = int(inputs["N"]) if inputs.get("model", "galerkin") == "galerkin" else 1
    if not SCENES[scene].time_stepped:
        return MODES_CASE_SECONDS * max(1.0, (n / 8.0) ** 3)
    method = method_of(inputs)
    t_end, dt, save_dt = (float(inputs[k]) for k in ("t_end", "dt", "save_dt"))
    return method.cost_seconds(t_end, dt, save_dt, n)


def shares_delta(scene: str, inputs: Mapping[str, Any]) -> bool:
    """Whether cases like ``inputs`` that differ only in delta may share one solve.

    In the prescribed scene the response of a ``delta_linear`` method is proportional to
    delta. Tolerance mode too: its error is relative, hence the same for every delta, so
    one choice of N and dt (and its run) serves the whole family.
    """
    if scene != "prescribed" or not inputs.get("shortcuts", True):
        return False
    return method_of(inputs).delta_linear


def _sampled_delta(grid: Grid) -> bool:
    return "delta" in grid.sampled


def delta_family_size(grid: Grid, inputs: Mapping[str, Any]) -> float:
    """Cases per solve when cases that differ only in delta share one (1 if none do; for a
    sampled delta the mean over the sample's families)."""
    if not shares_delta(grid.scene, inputs):
        return 1
    if _sampled_delta(grid):
        return grid.shape[0] / (int(grid.point_families.max()) + 1)
    if "delta" not in grid.names:
        return 1
    return len(dict(grid.axes)["delta"])


def estimate_seconds(grid: Grid) -> float:
    """Rough wall time of the whole grid on one core [s] (one estimate per group)."""
    total = 0.0
    for members in grid.groups():
        inputs = grid.case_inputs(int(members[0]))
        family = delta_family_size(grid, inputs)
        total += members.size / family * estimate_case_seconds(grid.scene, inputs)
    return total


def runs_batched(inputs: Mapping[str, Any]) -> bool:
    """Whether cases like ``inputs`` run a chunk in one call of their method's ``run_batch``
    (``execute.worker``: a ``batch`` method, shortcuts on, not tolerance mode)."""
    return (
        method_of(inputs).batch
        and bool(inputs.get("shortcuts", True))
        and (not inputs.get("target_error"))
    )


def python_share(grid: Grid) -> float:
    """The share of the grid's estimated work (``estimate_seconds``) spent in Python, holding
    the GIL: a batched chunk's ``Cost.python`` per case, all of a case run on its own."""
    total = python = 0.0
    for members in grid.groups():
        inputs = grid.case_inputs(int(members[0]))
        cases = members.size / delta_family_size(grid, inputs)
        seconds = cases * estimate_case_seconds(grid.scene, inputs)
        total += seconds
        timed = SCENES[grid.scene].time_stepped
        batched = timed and runs_batched(inputs)
        python += cases * method_of(inputs).cost.python if batched else seconds
    return python / total if total > 0 else 1.0


def _family_order(grid: Grid, members: np.ndarray) -> np.ndarray:
    """``members`` reordered so that cases differing only in delta are adjacent."""
    k = grid.names.index("delta")
    pos = np.array(np.unravel_index(members, grid.shape))
    rest = np.delete(pos, k, axis=0)
    family = np.ravel_multi_index(rest, np.delete(grid.shape, k)) if rest.size else pos[k] * 0
    return members[np.lexsort((pos[k], family))]


def _sampled_family_chunks(grid: Grid, members: np.ndarray, size: int) -> list[np.ndarray]:
    """Chunks of about ``size`` cases of whole families of a sampled delta."""
    pos = np.array(np.unravel_index(members, grid.shape))
    pos[0] = grid.point_families[pos[0]]
    shape = (int(pos[0].max()) + 1, *grid.shape[1:])
    family = np.ravel_multi_index(pos, shape)
    order = np.argsort(family, kind="stable")
    members, family = members[order], family[order]
    starts = np.flatnonzero(np.r_[True, family[1:] != family[:-1]])
    wanted = np.searchsorted(starts, np.arange(0, members.size, size))
    cuts = np.unique(starts[np.minimum(wanted, starts.size - 1)])
    bounds = [*cuts.tolist(), members.size]
    return [np.sort(members[a:b]) for a, b in itertools.pairwise(bounds)]


def auto_chunk_size(scene: str, inputs: Mapping[str, Any], n_group: int, workers: int) -> int:
    """Cases per chunk (>= 1): about TASK_SECONDS of work, yet enough chunks to keep ``workers``
    busy; ``inputs`` are those of one case of the group of ``n_group`` cases.
    """
    by_time = max(1, int(TASK_SECONDS / estimate_case_seconds(scene, inputs)))
    by_balance = max(1, math.ceil(n_group / (MIN_CHUNKS_PER_WORKER * max(1, workers))))
    return min(by_time, by_balance, MAX_CHUNK_CASES)


def plan_chunks(grid: Grid, workers: int = 1, chunk_size: int | None = None) -> list[np.ndarray]:
    """Split the grid into chunks of cases of one group each: their flat case numbers (int64),
    increasing within a chunk; every case appears once.

    ``chunk_size`` is cases per chunk; by default :func:`auto_chunk_size` per group, for which
    alone ``workers`` is used.
    """
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    chunks = []
    for members in grid.groups():
        inputs = grid.case_inputs(int(members[0]))
        family = delta_family_size(grid, inputs)
        if family > 1 and _sampled_delta(grid):
            per_family = auto_chunk_size(grid.scene, inputs, round(members.size / family), workers)
            size = chunk_size or max(1, round(per_family * family))
            chunks.extend(_sampled_family_chunks(grid, members, size))
            continue
        if family > 1:
            # whole delta families per chunk: each family is one solve (worker.run_chunk)
            members = _family_order(grid, members)
            per_family = auto_chunk_size(grid.scene, inputs, members.size // family, workers)
            size = chunk_size or per_family * family
            chunks.extend(np.sort(members[i : i + size]) for i in range(0, members.size, size))
            continue
        size = chunk_size or auto_chunk_size(grid.scene, inputs, members.size, workers)
        chunks.extend(members[i : i + size] for i in range(0, members.size, size))
    return chunks


def choose_processes(grid: Grid, workers: int | None = None) -> bool:
    """Whether local workers should be processes: several workers, a long enough run, and
    more of it in Python than threads would share well (``python_share``)."""
    k = workers or os.cpu_count() or 1
    if k <= 1 or estimate_seconds(grid) < AUTO_PROCESSES_SECONDS:
        return False
    return python_share(grid) > THREADS_PYTHON_SHARE
