"""Case inputs as columns: one array per input over the cases of a chunk.

Batch runners and shortcuts work on whole columns (distinct rods, distinct profiles, delta
families) with numpy: a Python loop over one dict per case holds the GIL long enough to
stop worker threads from scaling.
:class:`CaseTable` is what a dask task carries (``grid.case_table`` builds it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

Columns = Mapping[str, np.ndarray]

# Up to this many cases, distinct combinations are found by hashing rows, not by sorting.
SMALL_TABLE = 64


@dataclass(frozen=True)
class CaseTable:
    """The inputs of a chunk of cases in compact, picklable form (what a task carries).

    A list of one dict per case would be walked item by item by dask when the task is
    submitted; this is one object: the unswept study's inputs (``base``), each axis' updates
    (as ``Grid.updates``) and ``positions`` (n_axes, n_cases), each case's index along each axis.
    """

    base: dict[str, Any]
    updates: tuple[tuple[dict[str, Any], ...], ...]
    positions: np.ndarray

    def __len__(self) -> int:
        return int(self.positions.shape[1])

    def columns(self) -> dict[str, np.ndarray]:
        """Every input as an array over the cases, shape (n_cases,) ."""
        # the inputs each axis sets (an axis of sampled points sets the same few in every
        # update: the other inputs need no look at its thousands of updates)
        axes = [
            (updates, where, set().union(*updates))
            for updates, where in zip(self.updates, self.positions, strict=True)
        ]
        out = {}
        for name, value in self.base.items():
            column = np.full(len(self), value)
            for updates, where, keys in axes:
                if name in keys:
                    sets = np.array([name in u for u in updates])[where]
                    values = np.array([u.get(name, value) for u in updates])[where]
                    column = np.where(sets, values, column)
            out[name] = column
        return out

    def inputs(self) -> list[dict[str, Any]]:
        """The full inputs of every case, as ``Grid.case_inputs`` gives them."""
        return to_inputs(self.columns())


def from_inputs(cases: Sequence[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Columns, each (n_cases,), of a list of case inputs (all with the same keys)."""
    names = list(cases[0]) if cases else []
    return {name: np.array([case[name] for case in cases]) for name in names}


def to_inputs(columns: Columns) -> list[dict[str, Any]]:
    """One dict of plain Python scalars per case, as ``methods.case.simulate`` takes them."""
    names = list(columns)
    values = [np.asarray(columns[name]).tolist() for name in names]
    return [dict(zip(names, row, strict=True)) for row in zip(*values, strict=True)]


def row(columns: Columns, i: int) -> dict[str, Any]:
    """The inputs of case ``i`` as plain Python scalars."""
    return {name: np.asarray(values)[i : i + 1].tolist()[0] for name, values in columns.items()}


def take(columns: Columns, index: np.ndarray) -> dict[str, np.ndarray]:
    """The columns of the cases ``index``."""
    return {name: np.asarray(values)[index] for name, values in columns.items()}


def length(columns: Columns) -> int:
    """Number of cases."""
    return len(next(iter(columns.values()))) if columns else 0


def _codes(values: np.ndarray) -> np.ndarray:
    """Integer codes of a column: equal values, equal codes."""
    if values.dtype != object:
        return np.unique(values, return_inverse=True)[1].reshape(-1)
    index: dict = {}  # None and mixed types: no ordering, so by hashing
    return np.array([index.setdefault(v, len(index)) for v in values.tolist()], dtype=np.int64)


def _distinct_small(columns: Columns, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``distinct`` by hashing the rows (cheaper than sorting for a few cases)."""
    index: dict = {}
    first = []
    rows = zip(*(np.asarray(columns[k]).tolist() for k in names), strict=True)
    which = [index.setdefault(key, len(index)) for key in rows]
    for i, w in enumerate(which):
        if w == len(first):
            first.append(i)
    return np.array(first, dtype=np.int64), np.array(which, dtype=np.int64)


def distinct(columns: Columns, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Distinct combinations of the ``names`` columns: (first, which), int64.

    ``first`` (n_distinct,): the first case of each combination, in order of first appearance;
    ``which`` (n_cases,): the combination of each case (an index into ``first``).
    """
    n = length(columns)
    if not names or n <= 1:  # nothing to tell apart (and the single case stays cheap)
        return np.zeros(min(n, 1), dtype=np.int64), np.zeros(n, dtype=np.int64)
    if n <= SMALL_TABLE:
        return _distinct_small(columns, names)
    codes = np.stack([_codes(np.asarray(columns[k])) for k in names])
    _, first, inverse = np.unique(
        codes.reshape(len(names), n), axis=1, return_index=True, return_inverse=True
    )
    inverse = inverse.reshape(-1)
    # renumber by first appearance, so that results do not depend on sort order
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order].astype(np.int64), rank[inverse].astype(np.int64)
