"""What a dask worker runs: one chunk of cases, returned as plain numpy arrays.

Kept apart from ``sweep`` so that a worker process imports only the model and the kernels
(no xarray, netCDF4 or cluster code of its own).

Two of the grid's exact structures are used here (``[study] shortcuts``, on by default):

- a method whose record says ``batch`` runs the whole chunk in one call of its
  ``run_batch``, sharing rod bases and speed-profile tables between cases;
- in the prescribed scene the response from rest is proportional to delta
  (``docs/model.md``, "Invariants": delta only scales the forcing), so with a
  ``delta_linear`` method cases that differ only in delta share one solve at delta = 1
  whose outputs are scaled (``plan.chunks.shares_delta``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hubrod_sweep import columns
from hubrod_sweep.kernels.status import CASE_ERROR, LINEAR_LIMIT, OK
from hubrod_sweep.methods import case as methods
from hubrod_sweep.model import rod
from hubrod_sweep.plan.chunks import delta_family_size, shares_delta
from hubrod_sweep.plan.grid import case_table
from hubrod_sweep.plan.layout import Layout, declaration
from hubrod_sweep.scenes import SCENES, common
from hubrod_sweep.scenes.outputs import STATUS_DTYPE

# The unit-delta solve: delta = 1 keeps the response in the range the kernels monitor.
UNIT_DELTA = 1.0
# Key of a chunk's result that lists its cases' errors: (index in the chunk, message).
CASE_ERRORS = "case_errors"
# Statuses of a unit-delta solve that scaling preserves (failures are rerun directly).
SCALABLE_STATUS = (OK, LINEAR_LIMIT)


def task_arguments(layout: Layout, cases: np.ndarray) -> tuple:
    """The arguments of :func:`run_chunk` for the chunk of flat case numbers ``cases``."""
    grid = layout.grid
    share_delta = delta_family_size(grid, grid.case_inputs(int(cases[0]))) > 1
    return grid.scene, case_table(grid, cases), layout.variables, share_delta


def case_errors(result: dict, cases: np.ndarray) -> list[tuple[int, str]]:
    """The errors of a chunk's cases, taken out of ``result`` (of :func:`run_chunk`): (flat
    case number, message)."""
    return [(int(cases[i]), message) for i, message in result.pop(CASE_ERRORS, ())]


def _model_key(inputs: Mapping[str, Any]) -> tuple:
    return (inputs.get("model", "galerkin"), inputs["alpha"], inputs.get("beta"), inputs["N"])


def simulate(scene: str, inputs: Mapping[str, Any], **options: Any) -> dict:
    """One case: in tolerance mode N and dt chosen for it (``tolerance``), else as given."""
    if inputs.get("target_error"):
        from hubrod_sweep import tolerance  # (late: only tolerance mode needs its models)

        return tolerance.simulate(scene, inputs, **options)
    return methods.simulate(scene, inputs, **options)


def run_chunk(
    scene: str,
    cases: Sequence[Mapping[str, Any]] | columns.CaseTable,
    fields: Sequence[str],
    share_delta: bool = False,
) -> dict[str, np.ndarray]:
    """Run the cases of one chunk (all of one group) and stack the requested outputs.

    Parameters
    ----------
    scene : str
        ``prescribed``, ``torque`` or ``modes``.
    cases : sequence of Mapping, or columns.CaseTable
        Inputs of each case (``Grid.case_inputs``); all have the same shapes.
    fields : sequence of str
        Outputs of ``simulate`` to return.
    share_delta : bool
        Let cases that differ only in delta share one solve (when ``shares_delta`` allows
        it). Decided per grid (``plan.chunks.delta_family_size``), not per chunk, so that results
        do not depend on the chunking.

    Returns
    -------
    dict of str to ndarray
        Each field stacked over the cases, shape (n_cases, *case_shape); ``status`` int32;
        and under ``CASE_ERRORS`` the (index, message) of each case that raised an error:
        its status is CASE_ERROR and its numbers NaN (-1 for integers), and the other
        cases of the chunk are unaffected.
    """
    if isinstance(cases, columns.CaseTable):
        table = cases.columns()
    else:
        table = columns.from_inputs(cases)
    if share_delta and columns.length(table) and shares_delta(scene, columns.row(table, 0)):
        return _run_delta_families(scene, table, fields)
    return _run_cases(scene, table, fields)


def _run_cases(scene: str, table: columns.Columns, fields: Sequence[str]) -> dict:
    """Every case solved on its own: by the method's batch runner, or one by one."""
    first = columns.row(table, 0)
    method = methods.method_of(first)
    if method.batch and first.get("shortcuts", True) and not first.get("target_error"):
        try:
            out = method.batch_code().run_batch(table, fields)
            out["status"] = out["status"].astype(STATUS_DTYPE)
            return out
        except Exception:  # (one by one below: the failing cases get their own status)
            pass
    cases = columns.to_inputs(table)
    with_modal = "c" in fields or "e" in fields
    models: dict[tuple, Any] = {}  # rod matrices shared by cases with the same alpha, beta, N
    results: list[dict | None] = []
    errors: list[tuple[int, str]] = []
    for i, inputs in enumerate(cases):
        try:
            key = _model_key(inputs)
            if key not in models:
                known = inputs.get("model", "galerkin") in rod.MODELS
                models[key] = common.build_model(inputs) if known else None
            results.append(simulate(scene, inputs, with_modal=with_modal, model=models[key]))
        except Exception as exc:  # one case's failure must not stop the sweep
            results.append(None)
            errors.append((i, f"{type(exc).__name__}: {exc}"))
    out = _stack(scene, results, fields)
    out[CASE_ERRORS] = errors
    return out


def _stack(scene: str, results: list[dict | None], fields: Sequence[str]) -> dict:
    """The cases' outputs stacked; a failed case (None) gets CASE_ERROR and no numbers, a
    failed run's missing outputs their padding."""
    done = next((r for r in results if r is not None and all(f in r for f in fields)), None)
    out: dict[str, Any] = {}
    for f in fields:
        decl = declaration(f)
        shape = np.shape(done[f]) if done is not None else (0,) * len(decl.dims)
        out[f] = np.full((len(results), *shape), decl.fill, decl.dtype)
        for i, r in enumerate(results):
            if r is not None and f in r:  # (a failed run may give its status alone)
                out[f][i] = r[f]
            elif f == "status":
                out[f][i] = CASE_ERROR
    return out


def _run_delta_families(scene: str, table: columns.Columns, fields: Sequence[str]) -> dict:
    """Cases that differ only in delta share one solve at delta = 1, scaled by delta.

    A case whose unit solve failed, or whose scaled peaks pass the divergence bound, is
    rerun directly, so statuses and numbers are those of the direct computation.
    """
    first, family_of = columns.distinct(table, [k for k in table if k != "delta"])
    units = columns.take(table, first)
    units["delta"] = np.full(first.size, UNIT_DELTA)
    peaks = [f"{name}_max" for name in common.MONITORED]
    scaled_outputs = SCENES[scene].delta_scaled
    unit = _run_cases(scene, units, list(dict.fromkeys([*fields, *peaks, "status"])))
    factor = np.asarray(table["delta"], dtype=float) / UNIT_DELTA
    out = {}
    for f in fields:
        value = unit[f][family_of]
        if f in scaled_outputs:
            value = value * factor.reshape((-1,) + (1,) * (value.ndim - 1))
        out[f] = value
    scaled = np.stack([unit[p][family_of] * factor for p in peaks], axis=1)
    direct = ~np.isin(unit["status"][family_of], SCALABLE_STATUS) | (
        scaled.max(axis=1) > common.DIVERGENCE_BOUND
    )
    beyond = np.maximum(scaled[:, 0], scaled[:, 1]) > common.LINEAR_BOUND
    out["status"] = np.where(beyond, LINEAR_LIMIT, OK).astype(STATUS_DTYPE)
    errors: list[tuple[int, str]] = []
    if direct.any():
        rows = np.flatnonzero(direct)
        rerun = _run_cases(scene, columns.take(table, rows), fields)
        for f in fields:
            fill = declaration(f).fill
            shapes = zip(out[f].shape[1:], rerun[f].shape[1:], strict=True)
            tail = tuple(max(p, q) for p, q in shapes)
            out[f] = pad_tail(out[f], tail, fill)
            out[f][rows] = pad_tail(rerun[f], tail, fill)
        errors = [(int(rows[j]), message) for j, message in rerun.get(CASE_ERRORS, [])]
    return {**{f: out[f] for f in fields}, CASE_ERRORS: errors}


def pad_tail(rows: np.ndarray, tail: tuple[int, ...], fill: Any) -> np.ndarray:
    """``rows`` (n, *t) padded with ``fill`` to (n, *tail) (a chunk of failed cases has
    empty tails)."""
    if rows.shape[1:] == tail:
        return rows
    out = np.full((rows.shape[0], *tail), fill, rows.dtype)
    out[(slice(None), *(slice(0, k) for k in rows.shape[1:]))] = rows
    return out
