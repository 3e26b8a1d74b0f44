"""The case table of a study: swept axes, their Cartesian product and its chunks.

A ``[sample]`` is one more axis, ``case`` (first, before the swept axes), whose values are
the case numbers of the sample and whose updates are the sampled points' inputs.

Cases are numbered in C order over the axes in the order the study lists them (the last
axis varies fastest), so case ``i`` sits at ``numpy.unravel_index(i, grid.shape)`` of every
output variable. Cases whose arrays have the same shapes and run the same kernel (same
N, model, integrator, t_end, save_dt, count) form a group; chunks never mix groups, so a chunk's
results stack into plain arrays and its cases share compiled kernels and rod matrices.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np

from hubrod_sweep.columns import CaseTable
from hubrod_sweep.plan.checks import check_grid
from hubrod_sweep.study.load import SCENE_INPUTS, Study, input_value, with_inputs
from hubrod_sweep.study.sample import CASE_AXIS, Sample, sample_points

# Inputs that change the shape of a case's arrays or which kernel runs it.
GROUP_KEYS = ("N", "model", "integrator", "t_end", "save_dt", "count")
# Values printed per axis by describe() before eliding the middle.
DESCRIBE_VALUES = 10


def base_inputs(study: Study) -> dict[str, Any]:
    """The study's inputs by bare name, as ``methods.simulate`` takes them (no sweep applied):
    every input of its scene (``SCENE_INPUTS``), ``model``, ``shortcuts`` and, for the
    time-stepping scenes, ``substep``.
    """
    timed = ("substep",) if study.info.scene != "modes" else ()
    names = (*SCENE_INPUTS[study.info.scene], "model", "shortcuts", *timed)
    return {name: input_value(study, name) for name in dict.fromkeys(names)}


@dataclass(frozen=True)
class Grid:
    """The Cartesian product of a study's sweep axes.

    ``base``: the unswept study's inputs by bare name; ``axes``: swept inputs and their values,
    in study order; ``updates[k][j]``: the inputs that value ``j`` of axis ``k`` sets (an axis
    may set more than its own name: ``d_over_l`` also sets ``eta_1``).
    """

    scene: str
    base: Mapping[str, Any]
    axes: tuple[tuple[str, tuple], ...]
    updates: tuple[tuple[Mapping[str, Any], ...], ...]
    # the [sample] (axis CASE_AXIS) and its points, shape (n_points, d), or None
    sample: Sample | None = None
    points: np.ndarray | None = None

    @property
    def sampled(self) -> dict[str, np.ndarray]:
        """Each sampled input's values along the ``case`` axis (empty without a sample)."""
        if self.sample is None or self.points is None:
            return {}
        return {name: self.points[:, k] for k, name in enumerate(self.sample.names)}

    @cached_property
    def point_families(self) -> np.ndarray:
        """Family of each sampled point, (n_points,): equal for points that differ in a
        sampled delta alone (all zero without a sample). Computed once per grid."""
        rest = [v for k, v in self.sampled.items() if k != "delta"]
        if not rest:
            return np.zeros(self.shape[0] if self.sample else 0, dtype=np.int64)
        stacked = np.stack(rest, axis=1)
        return np.unique(stacked, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)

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
        """The swept values of case ``index``, by axis name (the sample's: by input name)."""
        out: dict[str, Any] = {}
        for (name, values), j in zip(self.axes, self.position(index), strict=True):
            if name == CASE_AXIS:
                out.update({k: float(v[j]) for k, v in self.sampled.items()})
            else:
                out[name] = values[j]
        return out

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
            if not set(GROUP_KEYS).isdisjoint(set().union(*updates)):  # (keys of every update)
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
    """The case grid of a validated ``study``.

    Raises ConfigError if a combination of inputs cannot run: Liu's model with ``alpha <= 0``,
    or a time step beyond its method's limit in some case (``checks.check_grid``).
    """
    base = base_inputs(study)
    axes, updates, points = [], [], None
    if study.sample is not None:
        points = sample_points(study.sample)
        names = study.sample.names
        rows = points.tolist()
        # (plain dicts: a read-only view of each of 100,000 records costs a second)
        updates.append(tuple(dict(zip(names, r, strict=True)) for r in rows))
        axes.append((CASE_AXIS, tuple(range(len(rows)))))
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
        axes=(*axes, *study.sweep),
        updates=tuple(updates),
        sample=study.sample,
        points=points,
    )
    check_grid(study, grid)
    return grid


def case_inputs(study: Study, index: int) -> dict[str, Any]:
    """The inputs of flat case ``index`` of ``study``'s grid (:meth:`Grid.case_inputs`)."""
    return make_grid(study).case_inputs(index)


def _format_values(values: tuple) -> str:
    shown = [repr(v) if isinstance(v, str) else f"{v:g}" for v in values]
    if len(shown) > DESCRIBE_VALUES:
        head = DESCRIBE_VALUES // 2
        shown = [*shown[:head], "...", *shown[-(DESCRIBE_VALUES - head - 1) :]]
    return ", ".join(shown)


def describe(grid: Grid) -> list[str]:
    """Human-readable lines: the case count and each axis with its values."""
    noun = "case" if grid.n_cases == 1 else "cases"
    lines = [f"{grid.n_cases} {noun} ({grid.scene} scene)"]
    if not grid.axes:
        lines.append("no sweep: a single case")
    for name, values in grid.axes:
        if name == CASE_AXIS and grid.sample is not None:
            lines.append(f"  {name} ({len(values)}): {grid.sample.design} sample of")
            for s in grid.sample.inputs:
                lines.append(f"    {s.name} in [{s.low:g}, {s.high:g}] ({s.scale})")
            continue
        lines.append(f"  {name} ({len(values)}): {_format_values(values)}")
    return lines
