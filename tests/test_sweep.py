"""Execution on dask: bit-identical whatever the workers or chunking, streaming, errors."""

from __future__ import annotations

import numpy as np
import pytest
from distributed import Client, LocalCluster

from hubrod_sweep import api
from hubrod_sweep.execute import casestore, worker
from hubrod_sweep.execute import cluster as sweep
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status
from hubrod_sweep.plan import chunks
from hubrod_sweep.plan.chunks import estimate_seconds, plan_chunks
from tests.sweep_studies import MODES, PRESCRIBED, TORQUE, assert_same_arrays, study

SWEEP = study(PRESCRIBED, {"alpha": [0.0, 0.1, 0.3], "beta": [0.5, 0.8, 1.0], "N": [2, 4]})


def test_run_chunk_stacks_single_case_results():
    prepared = api.prepare(SWEEP)
    g, fields = prepared.grid, prepared.layout.variables
    chunk = plan_chunks(g, chunk_size=4)[0]
    cases = [g.case_inputs(int(i)) for i in chunk]
    out = worker.run_chunk("prescribed", cases, fields)
    assert out["status"].dtype == np.int32 and out["tip_v"].shape[0] == len(cases)
    for k, inputs in enumerate(cases):
        one = simulate("prescribed", inputs, with_modal=True)
        for f in fields:
            assert np.array_equal(out[f][k], one[f], equal_nan=True), f


@pytest.mark.parametrize("base", [SWEEP, study(TORQUE, {"E0": [0.5, 1.0], "N": [2, 3]})])
def test_one_and_two_workers_and_any_chunking_are_bit_identical(base):
    one = api.run(base, workers=1)
    two = api.run(base, workers=2)
    single_case_chunks = api.run(base, workers=2, chunk_size=1)
    assert_same_arrays(one, two)
    assert_same_arrays(one, single_case_chunks)


def test_modes_scene_through_the_engine():
    ds = api.run(study(MODES, {"gamma": [0.0, 1.0, 2.0]}), workers=2)
    assert ds.frequency.dims == ("gamma", "mode")
    for j, gamma in enumerate([0.0, 1.0, 2.0]):
        one = simulate("modes", {**api.prepare(MODES).grid.base, "gamma": gamma})
        assert np.array_equal(ds.frequency.values[j], one["frequency"])


@pytest.mark.slow
def test_process_local_cluster_gives_identical_results():
    reference = api.run(SWEEP, workers=1)
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        ds = api.run(SWEEP, scheduler=cluster.scheduler_address, chunk_size=3)
        # two worker processes of one thread each
        assert list(client.nthreads().values()) == [1, 1]
    assert_same_arrays(reference, ds)


class _RecordingStore(casestore.MemoryStore):
    """A memory store that records the order of writes."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.order = []

    def write(self, chunk_id, results, errors=()):
        self.order.append(chunk_id)
        super().write(chunk_id, results, errors)


def test_execute_stores_each_chunk_once_and_skips_done_chunks():
    prepared = api.prepare(SWEEP)
    chunks = plan_chunks(prepared.grid, chunk_size=2)
    store = _RecordingStore(prepared.layout, chunks)
    store.done = {0, 3}
    counted = []
    with sweep.connect(workers=2) as client:
        sweep.execute(client, prepared.layout, store, counted.append)
    assert sorted(store.order) == [c for c in range(len(chunks)) if c not in (0, 3)]
    assert sum(counted) == sum(chunks[c].size for c in store.order)


def _boom(*args, **kwargs):
    raise RuntimeError("kernel exploded")


def test_a_failing_case_leaves_the_rest_of_the_sweep_intact(monkeypatch, tmp_path):
    """One case raises (a forced kernel failure): it gets status CASE_ERROR, NaN numbers
    and its message in ``case_errors``; every other case is what a clean run gives."""
    clean = api.run(SWEEP, workers=2)
    real = worker.simulate

    def one_fails(scene, inputs, **options):
        if inputs["alpha"] == 0.1 and inputs["beta"] == 0.8 and inputs["N"] == 4:
            _boom()
        return real(scene, inputs, **options)

    monkeypatch.setattr(worker, "simulate", one_fails)
    ds = api.run(SWEEP, tmp_path / "x.nc", workers=2, processes=False).load()
    bad = {"alpha": 0.1, "beta": 0.8, "N": 4}
    assert int(ds.status.sel(bad)) == status.CASE_ERROR
    assert np.isnan(ds.tip_v.sel(bad)).all()
    assert "case" in ds.attrs["case_errors"] and "kernel exploded" in ds.attrs["case_errors"]
    assert "alpha = 0.1, beta = 0.8, N = 4" in ds.attrs["case_errors"]
    good = ds.status != status.CASE_ERROR
    assert int(good.sum()) == ds.status.size - 1
    for name in ("tip_v", "tip_v_max", "status"):
        np.testing.assert_array_equal(ds[name].where(good), clean[name].where(good))


def test_connect_starts_local_threads():
    with sweep.connect(workers=3) as client:
        assert list(client.nthreads().values()) == [3]


def test_long_runs_on_several_workers_default_to_processes(monkeypatch):
    g = api.prepare(study(PRESCRIBED, {"gamma0": list(np.linspace(0.0, 0.3, 200))})).grid
    work = estimate_seconds(g)
    assert work > 0
    monkeypatch.setattr(chunks, "AUTO_PROCESSES_SECONDS", 0.99 * work)
    assert chunks.choose_processes(g, workers=2)
    assert not chunks.choose_processes(g, workers=1)
    monkeypatch.setattr(chunks, "AUTO_PROCESSES_SECONDS", 1.01 * work)
    assert not chunks.choose_processes(g, workers=2)


def test_worker_module_stays_light():
    """A worker process imports the model and kernels only, not the output layer."""
    import subprocess
    import sys

    code = (
        "import sys, hubrod_sweep.execute.worker;"
        "bad = [m for m in ('xarray', 'netCDF4', 'hubrod_sweep.output.dataset')"
        " if m in sys.modules];"
        "print(bad); sys.exit(bool(bad))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_a_run_that_gives_only_its_status_is_padded(monkeypatch):
    """A failed run may return its status alone (tolerance mode's failed probe): the case
    keeps that status and NaN numbers, the others theirs."""
    real = worker.simulate

    def diverges(scene, inputs, **options):
        if inputs["alpha"] == 0.3 and inputs["beta"] == 1.0 and inputs["N"] == 2:
            return {"status": status.DIVERGED}
        return real(scene, inputs, **options)

    monkeypatch.setattr(worker, "simulate", diverges)
    ds = api.run(SWEEP, workers=1)
    bad = {"alpha": 0.3, "beta": 1.0, "N": 2}
    assert int(ds.status.sel(bad)) == status.DIVERGED and np.isnan(ds.tip_v_max.sel(bad))
    assert int((ds.status == 0).sum()) == ds.status.size - 1
