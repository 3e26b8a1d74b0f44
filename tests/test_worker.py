"""Chunk execution: the delta shortcut and the batch runner against direct computation."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep import api, columns
from hubrod_sweep.execute import worker
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels.status import DIVERGED, LINEAR_LIMIT, OK
from hubrod_sweep.plan.chunks import plan_chunks, shares_delta
from hubrod_sweep.scenes.outputs import STATUS_DTYPE
from tests.sweep_studies import PRESCRIBED, assert_same_arrays, study

# delta from 0 (exactly no response) into the linear-limit range (|tip| > 0.1 L)
DELTAS = [0.0, 0.05, 0.3, 2.0, 20.0]
SWEEP = {"alpha": [0.1, 1.0], "delta": DELTAS}
LONG = {"motion": {"gamma0": 2.0, "T": 2.0}, "time": {"t_end": 8.0}}


def _relative_gap(a, b) -> float:
    worst = 0.0
    for name in a.data_vars:
        x, y = a[name].values, b[name].values
        if x.dtype.kind == "f":
            scale = np.abs(y).max(axis=-1, keepdims=True) if x.ndim > 2 else np.abs(y)
            gap = np.abs(x - y) / np.where(scale > 0, scale, 1.0)
            worst = max(worst, float(gap.max()))
        else:
            assert np.array_equal(x, y), name
    return worst


@pytest.mark.parametrize("method", ["rk4", "modal"])
def test_delta_shortcut_equals_the_direct_computation(method):
    base = study(
        PRESCRIBED, SWEEP, time={**LONG["time"], "integrator": method}, motion=LONG["motion"]
    )
    shared = api.run(base, workers=1)
    direct = api.run(base, workers=1, shortcuts=False)
    # statuses identical (OK and LINEAR_LIMIT within one family), numbers to round-off
    assert set(np.unique(shared.status.values)) == {OK, LINEAR_LIMIT}
    assert _relative_gap(shared, direct) < 1e-12
    zero = shared.sel(delta=0.0)
    assert float(np.abs(zero.tip_v).max()) == 0.0 and float(zero.tip_w_max.max()) == 0.0


def test_one_solve_serves_a_whole_delta_axis(monkeypatch):
    solved = []
    run_cases = worker._run_cases

    def counting(scene, table, fields):
        solved.append(columns.length(table))
        return run_cases(scene, table, fields)

    monkeypatch.setattr(worker, "_run_cases", counting)
    base = study(PRESCRIBED, {"delta": DELTAS[:3], "alpha": [0.0, 0.1, 0.5]})  # delta first
    api.run(base, workers=1)
    assert sum(solved) == 3  # one unit solve per alpha, none rerun


def test_families_stay_whole_in_chunks_whatever_the_axis_order():
    prepared = api.prepare(study(PRESCRIBED, {"delta": DELTAS, "alpha": [0.0, 0.1, 0.5, 1.0]}))
    grid = prepared.grid
    for chunk in plan_chunks(grid, workers=2):
        alphas = {grid.case_values(int(i))["alpha"] for i in chunk}
        assert len(chunk) == len(DELTAS) * len(alphas)


def test_failed_or_diverging_families_are_rerun_directly():
    # the divergence bound (1e6) is passed at delta = 1e9 but not at 1e-3
    base = study(PRESCRIBED, {"delta": [1e-3, 1e9]})
    shared = api.run(base, workers=1)
    direct = api.run(base, workers=1, shortcuts=False)
    assert list(shared.status.values) == list(direct.status.values)
    assert shared.status.values[1] == DIVERGED
    assert_same_arrays(shared.sel(delta=[1e9]), direct.sel(delta=[1e9]))


def test_newmark_is_not_shared_its_newton_stop_is_absolute():
    assert not shares_delta("prescribed", {"integrator": "newmark"})
    base = study(PRESCRIBED, {"delta": [0.05, 0.2]}, time={"integrator": "newmark"})
    assert_same_arrays(api.run(base, workers=1), api.run(base, workers=1, shortcuts=False))


@pytest.mark.parametrize("method", ["rk4", "modal"])
def test_shortcut_results_do_not_depend_on_the_chunking(method):
    base = study(PRESCRIBED, {"alpha": [0.1, 0.5], "delta": [0.05, 0.1, 0.2]})
    base["time"]["integrator"] = method
    auto = api.run(base, workers=2)
    assert_same_arrays(auto, api.run(base, workers=2, chunk_size=1))
    assert_same_arrays(auto, api.run(base, workers=1, chunk_size=5))


def test_batch_runner_matches_single_cases_through_a_chunk():
    prepared = api.prepare(study(PRESCRIBED, {"alpha": [0.0, 0.3], "gamma0": [0.2, 0.9]}))
    grid, fields = prepared.grid, prepared.layout.variables
    cases = [{**grid.case_inputs(i), "integrator": "modal"} for i in range(grid.n_cases)]
    out = worker.run_chunk("prescribed", cases, fields)
    assert out["status"].dtype == STATUS_DTYPE
    for k, inputs in enumerate(cases):
        one = simulate("prescribed", inputs, with_modal=True)
        for f in fields:
            assert np.array_equal(out[f][k], one[f], equal_nan=True), f


def test_tolerance_mode_chooses_once_per_delta_family(monkeypatch):
    from hubrod_sweep.tolerance import controller as tolerance

    chosen = []
    choose = tolerance.choose

    def counting(scene, inputs):
        chosen.append(inputs["delta"])
        return choose(scene, inputs)

    monkeypatch.setattr(tolerance, "choose", counting)
    base = study(PRESCRIBED, {"alpha": [0.1, 0.5], "delta": [0.05, 0.1, 0.2]})
    del base["system"]["N"], base["time"]["dt"], base["time"]["integrator"]
    base["time"]["target_error"] = 1e-4
    shared = api.run(base, workers=1)
    assert len(chosen) == 2  # one choice per alpha, at the unit delta
    direct = api.run(base, workers=1, shortcuts=False)
    assert np.array_equal(shared.N_chosen.values, direct.N_chosen.values)
    assert np.array_equal(shared.dt_chosen.values, direct.dt_chosen.values)
    assert _relative_gap(shared, direct) < 1e-9
