"""Scenes: time grids, the RK4 stability check, sub-stepping and the linear-range flag."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status
from hubrod_sweep.methods import step_limits
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes


def test_time_grid_lands_on_breakpoints_and_samples():
    g = scenes.time_grid(60.0, 0.05, 0.01, breakpoints=(15.0, 30.0, 45.0, 17.123))
    assert g.tau.size == 1201
    assert 17.123 in g.nodes and g.save_rows[g.nodes == 17.123][0] == -1
    # breakpoints on a sample time are merged into it, keeping the sample row
    assert np.sum(np.isclose(g.nodes, 15.0)) == 1
    assert np.array_equal(g.save_rows[g.save_rows >= 0], np.arange(1201))
    assert np.all(np.diff(g.nodes) > 0)


def numpy_time_grid(t_end, save_dt, dt, breakpoints=()):
    """The grid by a stable sort of samples and breakpoints, then merging (plain numpy)."""
    n_save = int(np.floor(t_end / save_dt + 1e-9)) + 1
    tau = np.arange(n_save) * save_dt
    extra = [t for t in (*breakpoints, t_end) if 0.0 < t <= t_end]
    nodes = np.concatenate([tau, extra])
    order = np.argsort(nodes, kind="stable")
    nodes = nodes[order]
    rows = np.concatenate([np.arange(n_save), -np.ones(len(extra), dtype=np.int64)])[order]
    keep = np.concatenate([[True], np.diff(nodes) > scenes.NODE_MERGE * dt])
    groups = np.cumsum(keep) - 1
    merged_rows = np.full(int(groups[-1]) + 1, -1, dtype=np.int64)
    np.maximum.at(merged_rows, groups, rows)
    return nodes[keep], merged_rows, tau


@pytest.mark.parametrize(
    "args",
    [
        (60.0, 0.05, 1.0 / 60.0, (15.0, 30.0, 45.0)),
        (60.0, 0.05, 0.01, (45.0, 17.123, 15.0, 30.0, 17.123)),  # unsorted, repeated
        (1.03, 0.1, 0.01, ()),
        (7.0, 0.1, 0.02, (0.3 + 1e-13, 2.0 - 1e-13, 0.0, -1.0, 9.0)),  # near samples, outside
        (5e-11, 1e-12, 0.01, (2.5e-11,)),  # samples closer than the merge gap chain
        (0.0, 0.05, 0.01, (15.0,)),
    ],
)
def test_time_grid_is_the_stable_sort_and_merge(args):
    g = scenes.time_grid(*args)
    nodes, rows, tau = numpy_time_grid(*args)
    np.testing.assert_array_equal(g.nodes, nodes)
    np.testing.assert_array_equal(g.save_rows, rows)
    np.testing.assert_array_equal(g.tau, tau)
    assert g.save_rows.dtype == np.int64


def test_t_end_not_on_a_sample_is_still_reached():
    g = scenes.time_grid(1.03, 0.1, 0.01)
    assert g.nodes[-1] == 1.03 and g.tau[-1] == pytest.approx(1.0)


def test_rk4_step_beyond_stability_is_refused_with_the_limit(fig05):
    fig05.update(N=12, dt=0.05)
    with pytest.raises(StabilityError) as err:
        simulate("prescribed", fig05)
    omega_max = modal.galerkin(0.1, 1.0, 12).frequencies()[-1]
    limit = step_limits.RK4_STABILITY / (omega_max + fig05["gamma0"])
    assert err.value.key == "time.dt" and err.value.value == 0.05
    assert f"{limit:.6g}" in err.value.problem
    # just inside the limit it runs and is stable; Newmark runs at any step
    out = simulate("prescribed", {**fig05, "dt": 0.99 * limit})
    assert out["status"] == status.OK
    out = simulate("prescribed", {**fig05, "integrator": "newmark"})
    assert out["status"] == status.OK


def test_the_limit_is_sharp(fig05):
    """Past 2 sqrt(2) / rate RK4 really blows up: the check is not arbitrary."""
    fig05.update(N=6, t_end=60.0)
    model = modal.galerkin(0.1, 1.0, 6)
    rate = step_limits.fastest_rate("prescribed", fig05, model)
    from hubrod_sweep.kernels.layout import N_PARAMS, P_AMP, P_DELTA, P_T, PRESCRIBED
    from tests.kernels.coupled_rk4 import rk4_solve

    A, b = model.derived()
    prm = np.zeros(N_PARAMS)
    prm[P_AMP], prm[P_T], prm[P_DELTA] = 0.2, 15.0, 0.1
    probe = scenes.probes(model, 0, 12, False)
    results = {}
    for factor in (0.95, 1.1):
        dt = factor * 2 * np.sqrt(2) / rate
        n = int(60.0 / dt)
        nodes = np.arange(n + 1) * dt
        rows = -np.ones(n + 1, dtype=np.int64)
        peaks = np.zeros(4)
        results[factor] = rk4_solve(
            PRESCRIBED,
            prm,
            model.M,
            A,
            model.a,
            b,
            np.zeros(24),
            nodes,
            rows,
            dt,
            probe,
            4,
            1e3,
            np.zeros((0, 4)),
            peaks,
        )
    assert results[0.95] == status.OK
    assert results[1.1] in (status.DIVERGED, status.NONFINITE)


def test_substep_takes_smaller_steps(fig05):
    fig05.update(N=12, dt=0.05, substep=True)
    sub = simulate("prescribed", fig05)
    fine = simulate("prescribed", {**fig05, "dt": 0.001, "substep": False})
    assert sub["status"] == status.OK
    assert np.abs(sub["tip_v"] - fine["tip_v"]).max() < 1e-6 * np.abs(fine["tip_v"]).max()


def test_large_deflection_is_flagged_not_hidden(fig05):
    # resonance: gamma0 at the first frequency, strong eccentricity -> |v|/L > 0.1
    w1 = modal.galerkin(0.1, 1.0, 4).frequencies()[0]
    fig05.update(gamma0=w1, delta=5.0, dt=0.005)
    out = simulate("prescribed", fig05)
    assert out["tip_v_max"] > scenes.LINEAR_BOUND
    assert out["status"] == status.LINEAR_LIMIT
    assert np.all(np.isfinite(out["tip_v"]))


def test_divergence_is_a_status_not_an_exception(fig05):
    model = modal.galerkin(0.1, 1.0, 4)
    bad = modal.RodModel(
        M=model.M,
        K0=-model.K0,
        a=model.a,
        m_t=model.m_t,
        tip=model.tip,
        root_moment=model.root_moment,
    )
    out = simulate("prescribed", {**fig05, "integrator": "newmark"}, model=bad)
    assert out["status"] in (status.DIVERGED, status.NONFINITE)
