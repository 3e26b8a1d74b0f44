"""Case inputs as columns, and the compact case tables tasks carry."""

from __future__ import annotations

import numpy as np

from hubrod_sweep import api, columns
from hubrod_sweep.plan.grid import case_table
from tests.sweep_studies import PRESCRIBED, study


def test_distinct_numbers_combinations_by_first_appearance():
    cases = [
        {"a": 2.0, "m": "x", "t": None},
        {"a": 1.0, "m": "x", "t": None},
        {"a": 2.0, "m": "x", "t": None},
        {"a": 2.0, "m": "y", "t": None},
    ]
    table = columns.from_inputs(cases)
    first, which = columns.distinct(table, ["a", "m", "t"])
    assert list(first) == [0, 1, 3] and list(which) == [0, 1, 0, 2]
    first, which = columns.distinct(table, [])
    assert list(first) == [0] and list(which) == [0, 0, 0, 0]
    assert columns.to_inputs(columns.take(table, np.array([3]))) == [cases[3]]


def test_case_table_columns_and_inputs_equal_the_grid_cases():
    grid = api.prepare(
        study(PRESCRIBED, {"alpha": [0.0, 0.5], "N": [2, 4], "delta": [0.1, 0.2]})
    ).grid
    picks = np.array([7, 0, 3, 5])
    table = case_table(grid, picks)
    expected = [grid.case_inputs(int(i)) for i in picks]
    assert table.inputs() == expected
    assert columns.to_inputs(table.columns()) == expected
    assert all(
        type(v) is type(expected[0][k]) for k, v in columns.to_inputs(table.columns())[0].items()
    )


def test_case_table_carries_only_the_updates_its_cases_use():
    """A chunk of a long axis ships the few updates it uses, renumbered, not the axis."""
    alphas = np.linspace(0.0, 2.0, 300).tolist()
    grid = api.prepare(study(PRESCRIBED, {"alpha": alphas, "delta": [0.1, 0.2, 0.3]})).grid
    picks = np.array([5, 6, 7, 401, 899])
    table = case_table(grid, picks)
    assert sorted(len(axis) for axis in table.updates) == [3, 4]
    assert table.inputs() == [grid.case_inputs(int(i)) for i in picks]
