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

from hubrod_sweep import columns, tolerance
from hubrod_sweep.kernels.status import LINEAR_LIMIT, OK
from hubrod_sweep.methods import case as methods
from hubrod_sweep.model import rod
from hubrod_sweep.plan.chunks import shares_delta
from hubrod_sweep.scenes import SCENES, common
from hubrod_sweep.scenes.outputs import STATUS_DTYPE

# The unit-delta solve: delta = 1 keeps the response in the range the kernels monitor.
UNIT_DELTA = 1.0
# Statuses of a unit-delta solve that scaling preserves (failures are rerun directly).
SCALABLE_STATUS = (OK, LINEAR_LIMIT)


def _model_key(inputs: Mapping[str, Any]) -> tuple:
    return (inputs.get("model", "galerkin"), inputs["alpha"], inputs.get("beta"), inputs["N"])


def simulate(scene: str, inputs: Mapping[str, Any], **options: Any) -> dict:
    """One case: in tolerance mode N and dt chosen for it (``tolerance``), else as given."""
    if inputs.get("tolerance"):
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
        Each field stacked over the cases, shape (n_cases, *case_shape); ``status`` int32.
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
    if method.batch and first.get("shortcuts", True) and not first.get("tolerance"):
        out = method.code().run_batch(table, fields)
        out["status"] = out["status"].astype(STATUS_DTYPE)
        return out
    cases = columns.to_inputs(table)
    with_modal = "c" in fields or "e" in fields
    models: dict[tuple, Any] = {}  # rod matrices shared by cases with the same alpha, beta, N
    out: dict[str, np.ndarray] = {}
    for i, inputs in enumerate(cases):
        key = _model_key(inputs)
        if key not in models:
            known = inputs.get("model", "galerkin") in rod.MODELS
            models[key] = common.build_model(inputs) if known else None
        result = simulate(scene, inputs, with_modal=with_modal, model=models[key])
        if not out:
            out = {
                f: np.empty(
                    (len(cases), *np.shape(result[f])),
                    STATUS_DTYPE if f == "status" else np.float64,
                )
                for f in fields
            }
        for f in fields:
            out[f][i] = result[f]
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
    if direct.any():
        rows = np.flatnonzero(direct)
        rerun = _run_cases(scene, columns.take(table, rows), fields)
        for f in fields:
            out[f][rows] = rerun[f]
    return {f: out[f] for f in fields}
