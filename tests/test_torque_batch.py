"""The exponential method's batch path (``exponential_batch.run_batch``): the numbers of the
case-by-case path, a refused case that does not stop its chunk, and the worker kind it
gets (``chunks.choose_processes``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hubrod_sweep import api, columns
from hubrod_sweep.execute import worker
from hubrod_sweep.kernels import status
from hubrod_sweep.methods import exponential, exponential_batch, registry
from hubrod_sweep.methods.case import check_step
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.plan import chunks
from hubrod_sweep.scenes import torque

BASE = {
    "model": "galerkin", "alpha": 0.5, "beta": 1.0, "N": 4, "delta": 0.1, "eta_h": 10.0,
    "eta_1": 1.25e-5, "E0": 1.0, "T": 4.0, "t_end": 6.0, "save_dt": 0.1, "dt": 0.05,
    "integrator": "exponential", "substep": True, "shortcuts": True, "target_error": None,
}  # fmt: skip
# A mixed chunk: two rods shared by several cases, two pulse lengths (two time grids, one
# ending after t_end: no residual), a light hub whose step the check refuses, a case driven
# past the linear range, a run that fails (a NaN torque: a state not finite).
CHUNK = [
    BASE,
    {**BASE, "E0": 0.3},
    {**BASE, "alpha": 0.1, "beta": 0.6},
    {**BASE, "alpha": 0.1, "beta": 0.6, "eta_h": 3.0, "T": 8.0},
    {**BASE, "alpha": 5.0, "beta": 0.3, "delta": 0.33, "eta_h": 0.05, "E0": 0.02, "dt": 0.1},
    {**BASE, "E0": 1e3, "eta_h": 1e3},
    {**BASE, "E0": float("nan")},
    {**BASE, "eta_h": 5.0, "delta": 0.0},
]


def one_by_one(monkeypatch, cases, fields):
    """``worker.run_chunk`` with the method's batch path turned off."""
    record = registry.get("exponential")
    with monkeypatch.context() as patch:
        patch.setitem(registry._METHODS, "exponential", dataclasses.replace(record, batch=False))
        return worker.run_chunk("torque", cases, fields)


@pytest.mark.parametrize("store", ["summary", "full"])
def test_batch_gives_the_case_by_case_numbers_and_statuses(monkeypatch, store):
    names = {o.name for o in torque.SCENE.outputs}
    if store == "summary":
        fields = [f for f in names if f.endswith("_max")] + ["residual_amplitude", "status"]
    else:
        fields = sorted(names - {"state"})  # (what store = "full" keeps)
        monkeypatch.setattr(exponential_batch, "HISTORY_BYTES", 3 * 8 * 61 * 22)  # (blocks of 3)
    batch = exponential_batch.run_batch(columns.from_inputs(CHUNK), fields)  # (no fallback)
    alone = one_by_one(monkeypatch, CHUNK, fields)
    assert batch[worker.CASE_ERRORS] == alone[worker.CASE_ERRORS]
    [(refused, message)] = batch[worker.CASE_ERRORS]
    assert refused == 4 and "StabilityError" in message and "light hub" in message
    codes = batch["status"].tolist()
    assert codes[refused] == status.CASE_ERROR
    assert codes[5] == status.LINEAR_LIMIT and codes[6] == status.NONFINITE
    assert codes.count(status.OK) == 5
    for f in fields:
        assert batch[f].dtype == alone[f].dtype and batch[f].shape == alone[f].shape, f
        np.testing.assert_array_equal(batch[f], alone[f], err_msg=f)
    residual = batch["residual_amplitude"]
    assert np.isnan(residual[[3, 4, 6]]).all() and np.isfinite(residual[[0, 1, 2, 5, 7]]).all()


def test_chunk_step_bounds_pass_only_cases_whose_own_check_passes():
    rng = np.random.default_rng(7)
    cases = [
        {**BASE, "alpha": rng.uniform(0, 5), "delta": rng.uniform(0, 0.6),
         "eta_h": 10 ** rng.uniform(-2, 1.5), "E0": 10 ** rng.uniform(-2, 1),
         "T": rng.uniform(1, 20), "dt": rng.choice([0.01, 0.05, 0.2])}
        for _ in range(300)
    ]  # fmt: skip
    clear = exponential.steps_clear("torque", columns.from_inputs(cases))
    assert 30 < clear.sum() < 270  # (both kinds are seen)
    for case in np.asarray(cases)[clear]:
        check_step("torque", case)  # (raises if a cleared case's step is refused)
    refused = 0
    for case in np.asarray(cases)[~clear]:
        try:
            check_step("torque", case)
        except StabilityError:
            refused += 1
    assert refused > 0


TORQUE_STUDY = {
    "study": {"name": "t", "scene": "torque", "store": "summary"},
    "system": {"delta": 0.1, "N": 4, "eta_h": 10.0},
    "torque": {"E0": 1.0, "T": 10.0},
    "time": {"t_end": 15.0, "dt": 0.05, "save_dt": 0.05, "integrator": "exponential"},
    "sweep": {"alpha": {"start": 0.0, "stop": 1.0, "num": 50}},
}


def test_worker_threads_for_batched_chunks_processes_for_python_bound_ones(monkeypatch):
    batched = api.prepare(TORQUE_STUDY).grid
    by_case = api.prepare({**TORQUE_STUDY, "time": {**TORQUE_STUDY["time"], "integrator": "rk4",
                                                   "dt": 0.005}}).grid  # fmt: skip
    assert chunks.python_share(batched) < chunks.THREADS_PYTHON_SHARE
    assert chunks.python_share(by_case) == 1.0
    monkeypatch.setattr(chunks, "AUTO_PROCESSES_SECONDS", 0.0)  # (any run is long enough)
    assert not chunks.choose_processes(batched, workers=2)
    assert chunks.choose_processes(by_case, workers=2)
    assert not chunks.choose_processes(by_case, workers=1)
    tolerance = {
        **TORQUE_STUDY,
        "system": {"delta": 0.1, "eta_h": 10.0},
        "time": {"t_end": 15.0, "save_dt": 0.05, "target_error": 1e-4},
    }
    assert chunks.choose_processes(api.prepare(tolerance).grid, workers=2)
