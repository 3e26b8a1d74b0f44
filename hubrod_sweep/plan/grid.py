"""The case table of a study: swept axes, their Cartesian product and its chunks.

Cases are numbered in C order over the axes in the order the study lists them (the last
axis varies fastest), so case ``i`` sits at ``numpy.unravel_index(i, grid.shape)`` of every
output variable. Cases whose arrays have the same shapes and run the same kernel (same
N, model, method, t_end, save_dt, count) form a group; chunks never mix groups, so a chunk's
results stack into plain arrays and its cases share compiled kernels and rod matrices.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from hubrod_sweep.execute import worker
from hubrod_sweep.plan.columns import CaseTable
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.study.load import SCENE_INPUTS, ConfigError, Study, input_value, with_inputs

# Inputs that change the shape of a case's arrays or which kernel runs it.
GROUP_KEYS = ("N", "model", "method", "t_end", "save_dt", "count")
# Wall time one chunk should take on one worker [s]: large against the ~1 ms per-task cost.
TASK_SECONDS = 0.25
# Keep at least this many chunks per worker in a group, so that workers finish together.
MIN_CHUNKS_PER_WORKER = 4
# Largest number of cases in one chunk, whatever the estimate says.
MAX_CHUNK_CASES = 5000
# Measured cost of one RK4 step at N = 4 on one core [s]; the estimate scales with N^2.
RK4_STEP_SECONDS = 2.5e-7
# Python work around the kernel of one time-stepped case (model, time grid, outputs) [s].
CASE_OVERHEAD_SECONDS = 5e-4
# A Newmark step (Newton iteration, LU solves) costs about this many RK4 steps.
NEWMARK_STEP_FACTOR = 1.5
# Modal method in a batch (one kernel call per chunk): cost of one step [s], fixed part and
# per mode, and the Python work per case (keys, basis share) [s]; measured at N = 4.
MODAL_STEP_SECONDS = 3e-8
MODAL_MODE_STEP_SECONDS = 8e-9
MODAL_CASE_SECONDS = 1e-5
# Cost of one modes case (a 4N x 4N eigenproblem) at N = 8 [s]; scales with N^3.
MODES_CASE_SECONDS = 6e-4
# Values printed per axis by describe() before eliding the middle.
DESCRIBE_VALUES = 10
# Inputs the RK4 stability check (scenes.preflight) reads.
STABILITY_KEYS = (
    "model", "alpha", "beta", "N", "dt", "method", "substep",
    "gamma0", "E0", "T", "eta_h", "eta_1", "delta",
)  # fmt: skip


# Methods whose step a study's cases are checked for before anything runs.
STEP_CHECKED = {"rk4", "exponential"}


def base_inputs(study: Study) -> dict[str, Any]:
    """The study's inputs by bare name, as ``scenes.simulate`` takes them (no sweep applied).

    Parameters
    ----------
    study : Study
        A validated study.

    Returns
    -------
    dict
        Every input of the study's scene (``SCENE_INPUTS``) plus ``model``, ``shortcuts``
        (and ``substep`` for the time-stepping scenes).
    """
    timed = ("substep",) if study.info.scene != "modes" else ()
    names = (*SCENE_INPUTS[study.info.scene], "model", "shortcuts", *timed)
    return {name: input_value(study, name) for name in dict.fromkeys(names)}


@dataclass(frozen=True)
class Grid:
    """The Cartesian product of a study's sweep axes.

    Attributes
    ----------
    scene : str
        The study's scene.
    base : Mapping
        Inputs of the unswept study, by bare name.
    axes : tuple of (str, tuple)
        Swept inputs and their values, in study order.
    updates : tuple of tuple of Mapping
        ``updates[k][j]``: the inputs that value ``j`` of axis ``k`` sets (an axis may set
        more than its own name: ``d_over_l`` also sets ``eta_1``).
    """

    scene: str
    base: Mapping[str, Any]
    axes: tuple[tuple[str, tuple], ...]
    updates: tuple[tuple[Mapping[str, Any], ...], ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Swept input names, in study order."""
        return tuple(name for name, _ in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each axis; ``()`` without a sweep."""
        return tuple(len(values) for _, values in self.axes)

    @property
    def n_cases(self) -> int:
        """Number of cases (1 without a sweep)."""
        return math.prod(self.shape)

    def position(self, index: int) -> tuple[int, ...]:
        """Index along each axis of case ``index``."""
        if not 0 <= index < self.n_cases:
            raise IndexError(f"case {index} is outside the grid of {self.n_cases} cases")
        return tuple(int(j) for j in np.unravel_index(index, self.shape)) if self.axes else ()

    def case_values(self, index: int) -> dict[str, Any]:
        """The swept values of case ``index``, by axis name."""
        return {
            name: values[j]
            for (name, values), j in zip(self.axes, self.position(index), strict=True)
        }

    def case_inputs(self, index: int) -> dict[str, Any]:
        """The full inputs of case ``index``: the base inputs with its swept values applied."""
        inputs = dict(self.base)
        for updates, j in zip(self.updates, self.position(index), strict=True):
            inputs.update(updates[j])
        return inputs

    def group_codes(self) -> np.ndarray:
        """Group number of every case, shape (n_cases,): equal codes share GROUP_KEYS."""
        codes = np.zeros(self.n_cases, dtype=np.int64)
        flat = np.arange(self.n_cases, dtype=np.int64)
        stride = self.n_cases
        for (_, values), updates in zip(self.axes, self.updates, strict=True):
            stride //= len(values)
            if any(key in upd for upd in updates for key in GROUP_KEYS):
                codes = codes * len(values) + (flat // stride) % len(values)
        return codes

    def groups(self) -> list[np.ndarray]:
        """Flat case numbers of each group, increasing; groups ordered by their first case."""
        codes = self.group_codes()
        order = np.argsort(codes, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(codes[order]) != 0])
        members = np.split(order, starts[1:])
        return sorted(members, key=lambda m: int(m[0]))


def case_table(grid: Grid, indices: np.ndarray) -> CaseTable:
    """The compact inputs of the cases ``indices`` (flat case numbers) of ``grid``.

    Each axis carries only the updates its cases use (positions renumbered to them): a
    chunk of a 10,000-value axis uses a few dozen, and copying, shipping and reading all of
    them for every chunk cost the main process and the workers seconds on a million-case
    sweep.
    """
    indices = np.asarray(indices, dtype=np.int64)
    if grid.axes:
        positions = np.array(np.unravel_index(indices, grid.shape), dtype=np.int64)
    else:
        positions = np.zeros((0, indices.size), dtype=np.int64)
    positions = positions.reshape(len(grid.axes), indices.size)
    updates = []
    for axis, where in zip(grid.updates, positions, strict=True):
        used, where[:] = np.unique(where, return_inverse=True)
        updates.append(tuple(dict(axis[i]) for i in used.tolist()))
    return CaseTable(base=dict(grid.base), updates=tuple(updates), positions=positions)


def make_grid(study: Study) -> Grid:
    """The case grid of ``study``.

    Parameters
    ----------
    study : Study
        A validated study (``config.load_study``).

    Returns
    -------
    Grid

    Raises
    ------
    ConfigError
        If a combination of inputs cannot run: Liu's model with ``alpha <= 0``, or a time
        step beyond RK4's stability limit (``scenes.preflight``) in some case.
    """
    base = base_inputs(study)
    updates = []
    for name, values in study.sweep:
        per_value = []
        for value in values:
            # config converts and validates (d_over_l -> eta_1, T by scene)
            case = base_inputs(with_inputs(study, **{name: value}))
            per_value.append(
                MappingProxyType({k: v for k, v in case.items() if k == name or v != base[k]})
            )
        updates.append(tuple(per_value))
    grid = Grid(
        scene=study.info.scene,
        base=MappingProxyType(base),
        axes=tuple(study.sweep),
        updates=tuple(updates),
    )
    _check_cases(study, grid)
    preflight(study, grid)
    return grid


def _values_of(grid: Grid, name: str) -> tuple:
    """Every value ``name`` takes in the grid."""
    for updates in grid.updates:
        if any(name in upd for upd in updates):
            return tuple(upd.get(name, grid.base[name]) for upd in updates)
    return (grid.base[name],)


def _check_cases(study: Study, grid: Grid) -> None:
    if "liu" in _values_of(grid, "model") and min(_values_of(grid, "alpha")) <= 0.0:
        key = "sweep.alpha" if "alpha" in grid.names else "system.alpha"
        problem = "Liu's massless-rod model (study.model = 'liu') needs alpha > 0"
        raise ConfigError(study.source, key, min(_values_of(grid, "alpha")), problem)


def _worst_case(grid: Grid) -> dict[str, Any] | None:
    """Inputs whose stability implies every case's, or None if there is no such bound.

    Adding mass only lowers the rod's frequencies (M >= I), so alpha = 0 bounds the Galerkin
    model from above; the rate grows with N, |gamma0|, |E0| T and falls with eta_h + eta_1.
    """
    models = set(_values_of(grid, "model"))
    if len(models) != 1:
        return None
    worst = dict(grid.base)
    worst["alpha"] = 0.0 if models == {"galerkin"} else min(_values_of(grid, "alpha"))
    worst["method"] = "rk4"
    worst["substep"] = all(_values_of(grid, "substep"))
    for name, pick in (("N", max), ("dt", max), ("T", max), ("eta_h", min), ("eta_1", min)):
        if name in worst:
            worst[name] = pick(_values_of(grid, name))
    for name in ("gamma0", "E0"):
        if name in worst:
            worst[name] = max(_values_of(grid, name), key=abs)
    if "delta" in worst and grid.scene == "torque":
        worst["delta"] = 0.0
    return worst


def preflight(study: Study, grid: Grid) -> None:
    """Check every case's time step against its method's limit before anything runs
    (RK4's stability limit, the exponential method's ``torque_exponential.check_step``).

    One check of a worst case (:func:`_worst_case`) usually covers the grid; otherwise each
    distinct combination of the inputs the check reads is checked.

    Raises
    ------
    ConfigError
        Naming the input, the limit and the case.
    """
    if grid.scene == "modes":
        return  # no time steps
    methods = set(_values_of(grid, "method"))
    if not methods & STEP_CHECKED:
        return  # only RK4 and the exponential method have a step limit
    # (the worst case is RK4's: the exponential method's limit is not monotone in the
    # inputs, so its cases are checked one combination at a time)
    worst = _worst_case(grid) if "exponential" not in methods else None
    if worst is not None:
        try:
            scenes.preflight(grid.scene, worst)
            return
        except scenes.StabilityError:
            pass
    axes = [
        k
        for k, updates in enumerate(grid.updates)
        if any(key in upd for upd in updates for key in STABILITY_KEYS)
    ]
    for combo in itertools.product(*(range(len(grid.axes[k][1])) for k in axes)):
        inputs = dict(grid.base)
        for k, j in zip(axes, combo, strict=True):
            inputs.update(grid.updates[k][j])
        try:
            scenes.preflight(grid.scene, inputs)
        except scenes.StabilityError as exc:
            case = ", ".join(
                f"{grid.axes[k][0]} = {grid.axes[k][1][j]!r}"
                for k, j in zip(axes, combo, strict=True)
            )
            problem = exc.problem + (f" (in the case {case})" if case else "")
            raise ConfigError(study.source, exc.key, exc.value, problem) from None


def case_inputs(study: Study, index: int) -> dict[str, Any]:
    """The inputs of case ``index`` of ``study``'s grid (see :meth:`Grid.case_inputs`).

    Parameters
    ----------
    study : Study
        A validated study.
    index : int
        Flat case number, 0 <= index < study.n_cases, C order over the axes.

    Returns
    -------
    dict
        Bare input name -> scalar, as ``scenes.simulate`` takes them.
    """
    return make_grid(study).case_inputs(index)


def estimate_case_seconds(scene: str, inputs: Mapping[str, Any]) -> float:
    """Rough wall time of one case on one core [s], for choosing chunk sizes."""
    n = int(inputs["N"]) if inputs.get("model", "galerkin") == "galerkin" else 1
    if scene == "modes":
        return MODES_CASE_SECONDS * max(1.0, (n / 8.0) ** 3)
    # steps land on every sample, so a step is at most save_dt long
    steps = float(inputs["t_end"]) / min(float(inputs["dt"]), float(inputs["save_dt"]))
    if inputs.get("method") == "modal":
        return MODAL_CASE_SECONDS + steps * (MODAL_STEP_SECONDS + MODAL_MODE_STEP_SECONDS * n)
    factor = NEWMARK_STEP_FACTOR if inputs.get("method") == "newmark" else 1.0
    return CASE_OVERHEAD_SECONDS + RK4_STEP_SECONDS * factor * steps * max(1.0, (n / 4.0) ** 2)


def delta_family_size(grid: Grid, inputs: Mapping[str, Any]) -> int:
    """Cases that share one solve because they differ only in delta (1 if none do)."""
    if "delta" not in grid.names or not worker.shares_delta(grid.scene, inputs):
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


def _family_order(grid: Grid, members: np.ndarray) -> np.ndarray:
    """``members`` reordered so that cases differing only in delta are adjacent."""
    k = grid.names.index("delta")
    pos = np.array(np.unravel_index(members, grid.shape))
    rest = np.delete(pos, k, axis=0)
    family = np.ravel_multi_index(rest, np.delete(grid.shape, k)) if rest.size else pos[k] * 0
    return members[np.lexsort((pos[k], family))]


def auto_chunk_size(scene: str, inputs: Mapping[str, Any], n_group: int, workers: int) -> int:
    """Cases per chunk: about TASK_SECONDS of work, yet enough chunks to keep workers busy.

    Parameters
    ----------
    scene : str
    inputs : Mapping
        Inputs of one case of the group.
    n_group : int
        Number of cases in the group.
    workers : int
        Number of parallel workers.

    Returns
    -------
    int
        Chunk size, >= 1.
    """
    by_time = max(1, int(TASK_SECONDS / estimate_case_seconds(scene, inputs)))
    by_balance = max(1, math.ceil(n_group / (MIN_CHUNKS_PER_WORKER * max(1, workers))))
    return min(by_time, by_balance, MAX_CHUNK_CASES)


def plan_chunks(grid: Grid, workers: int = 1, chunk_size: int | None = None) -> list[np.ndarray]:
    """Split the grid into chunks of cases of one group each.

    Parameters
    ----------
    grid : Grid
    workers : int
        Number of parallel workers (only used to size chunks automatically).
    chunk_size : int, optional
        Cases per chunk; by default :func:`auto_chunk_size` per group.

    Returns
    -------
    list of ndarray of int64
        Flat case numbers of each chunk, increasing within a chunk; every case appears once.
    """
    if chunk_size is not None and chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    chunks = []
    for members in grid.groups():
        inputs = grid.case_inputs(int(members[0]))
        family = delta_family_size(grid, inputs)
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


def _format_values(values: tuple) -> str:
    shown = [repr(v) if isinstance(v, str) else f"{v:g}" for v in values]
    if len(shown) > DESCRIBE_VALUES:
        head = DESCRIBE_VALUES // 2
        shown = [*shown[:head], "...", *shown[-(DESCRIBE_VALUES - head - 1) :]]
    return ", ".join(shown)


def describe(grid: Grid) -> list[str]:
    """Human-readable lines: the case count and each axis with its values.

    Returns
    -------
    list of str
    """
    noun = "case" if grid.n_cases == 1 else "cases"
    lines = [f"{grid.n_cases} {noun} ({grid.scene} scene)"]
    if not grid.axes:
        lines.append("no sweep: a single case")
    for name, values in grid.axes:
        lines.append(f"  {name} ({len(values)}): {_format_values(values)}")
    return lines
