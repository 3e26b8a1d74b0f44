"""What a dask worker runs: one chunk of cases, returned as plain numpy arrays.

Kept apart from ``sweep`` so that a worker process imports only the model and the kernels
(no xarray, netCDF4 or cluster code of its own).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hubrod_sweep import modal, scenes

# Data type of the status codes a chunk returns (matches the output's status variable).
STATUS_DTYPE = np.dtype(np.int32)


def _model_key(inputs: Mapping[str, Any]) -> tuple:
    return (inputs.get("model", "galerkin"), inputs["alpha"], inputs.get("beta"), inputs["N"])


def run_chunk(
    scene: str, cases: Sequence[Mapping[str, Any]], fields: Sequence[str]
) -> dict[str, np.ndarray]:
    """Run the cases of one chunk (all of one group) and stack the requested outputs.

    Parameters
    ----------
    scene : str
        ``prescribed``, ``torque`` or ``modes``.
    cases : sequence of Mapping
        Inputs of each case (``Grid.case_inputs``); all have the same shapes.
    fields : sequence of str
        Outputs of ``scenes.simulate`` to return.

    Returns
    -------
    dict of str to ndarray
        Each field stacked over the cases, shape (n_cases, *case_shape); ``status`` int32.
    """
    with_modal = "c" in fields or "e" in fields
    models: dict[tuple, Any] = {}  # rod matrices shared by cases with the same alpha, beta, N
    out: dict[str, np.ndarray] = {}
    for i, inputs in enumerate(cases):
        key = _model_key(inputs)
        if key not in models:
            known = inputs.get("model", "galerkin") in modal.MODELS
            models[key] = scenes.build_model(inputs) if known else None
        result = scenes.simulate(scene, inputs, with_modal=with_modal, model=models[key])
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
