"""The batched modal kernel: shared tables and bases, Hermite-refined peaks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import minimize_scalar

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.kernels.bases import rank_one_modes, shape_values
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.modal import fixed_axes as step_rule
from hubrod_sweep.kernels.modal.batch import (
    HERMITE_SLOPE_BOUND,
    N_COEF,
    VECTOR_LANES,
    _solve_one,
    _step_peak,
    cubic_peak,
    lanes_of,
)
from hubrod_sweep.kernels.modal.case_lanes import CASE_LANE_BLOCKS, MODE_LANES
from hubrod_sweep.kernels.modal.forcing_tables import forcing_table
from hubrod_sweep.methods import modal as fixed_axes
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from tests.conftest import FIG05

SUMMARIES = [f"{name}_max" for name in scenes.MONITORED]
MODAL = {**FIG05, "integrator": "modal", "dt": 0.05}


@pytest.mark.parametrize(
    "x0, x1, m0, m1",
    [(0.0, 0.0, 1.0, -1.0), (0.3, -0.2, 2.0, -3.0), (1.0, 1.0, -0.5, 0.5), (0.0, 1.0, 1.0, 1.0)],
)
def test_cubic_peak_is_the_interior_extremum_of_the_hermite_cubic(x0, x1, m0, m1):
    def p(u):
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        return h00 * x0 + h10 * m0 + h01 * x1 + h11 * m1

    u = np.linspace(0.0, 1.0, 200001)
    dense = np.abs(p(u)).max()
    ends = max(abs(x0), abs(x1))
    got = max(ends, cubic_peak(x0, x1, m0, m1))
    assert got == pytest.approx(dense, rel=1e-9, abs=1e-12)
    if dense > ends + 1e-9:  # the interior maximum is found, not just an end value
        best = minimize_scalar(lambda v: -abs(p(v)), bounds=(0, 1), method="bounded")
        assert cubic_peak(x0, x1, m0, m1) == pytest.approx(-best.fun, rel=1e-7)


def test_forcing_table_matches_the_step_rule_at_every_node():
    grid = scenes.time_grid(60.0, 0.05, 0.05, breakpoints=(15.0, 30.0, 45.0))
    n = 1210
    h_u, hid = np.zeros(grid.nodes.size), np.zeros(n, np.int64)
    save, data = np.zeros(n + 1, np.int64), np.zeros((n, 2, 5))
    rot, gam = np.zeros((n + 1, 2)), np.zeros(n + 1)
    n_h = forcing_table(grid.nodes, grid.save_rows, 0.05, 0.2, 15.0, h_u, hid, save, data, rot, gam)
    steps = grid.nodes.size - 1  # the nodes are the steps: spacing = dt
    assert n_h == 1 and h_u[0] == pytest.approx(0.05, rel=1e-12)
    # every node's rotation, gamma and data from the scalar formulas
    for s in (0, 1, 299, 300, 301, 900, steps - 1):
        t = grid.nodes[s + 1]
        phase = step_rule.phase_of(0.5 * (grid.nodes[s] + t), 15.0)
        theta, g, _, _ = step_rule.profile_phase(t, 0.2, 15.0, phase)
        assert rot[s + 1] == pytest.approx([np.cos(theta), np.sin(theta)], abs=1e-15)
        assert gam[s + 1] == pytest.approx(g, abs=1e-15)
        right = step_rule.forcing_data(t, 0.2, 15.0, phase)
        assert data[s, 0, 3] == pytest.approx(0.05 * right[2], abs=1e-15)
    assert list(save[: steps + 1]) == list(grid.save_rows)


def test_stacked_bases_equal_scipy_generalised_eigh():
    rng = np.random.default_rng(1)
    for n in (1, 4, 12, 40):
        alpha = np.r_[0.0, 100.0, rng.uniform(0, 5, 6)]
        beta = np.r_[0.5, 1.0, rng.uniform(0, 1, 6)]
        for b, a_, be in zip(fixed_axes.galerkin_bases(alpha, beta, n), alpha, beta, strict=True):
            m = modal.galerkin(a_, be, n)
            w2 = eigh(m.K0, m.M, eigvals_only=True)
            assert np.allclose(b.omega, np.sqrt(w2), rtol=1e-10)  # measured 2.6e-11 at N 40
            assert np.allclose(b.phi.T @ m.M @ b.phi, np.eye(n), atol=1e-11)
            scale = np.sqrt(np.outer(w2, w2))  # off-diagonal round-off ~ eps omega_max^2
            assert np.allclose((b.phi.T @ m.K0 @ b.phi) / scale, np.eye(n), atol=1e-9)
            assert np.allclose(b.phi_a, b.phi.T @ m.a, rtol=1e-12, atol=1e-13 * abs(m.a).max())


def test_a_batch_equals_its_cases_run_one_by_one():
    """Mixed rods, profiles and step sizes in one call: each case as if run alone."""
    cases = [
        {**MODAL, "alpha": 0.1},
        {**MODAL, "alpha": 2.0, "beta": 0.4, "gamma0": 1.5, "T": 7.0},
        {**MODAL, "alpha": 0.1, "dt": 0.02},
        {**MODAL, "alpha": 0.0, "delta": 0.3, "T": 20.0},
        {**MODAL, "alpha": 0.1},  # a duplicate shares everything
    ]
    fields = [*scenes.MONITORED, *SUMMARIES, "gamma", "gamma_dot", "c", "e", "status"]
    batch = fixed_axes.run_batch(cases, fields)
    for k, case in enumerate(cases):
        one = simulate("prescribed", case, with_modal=True)
        for f in fields:
            assert np.array_equal(batch[f][k], one[f], equal_nan=True), (k, f)
    assert np.array_equal(batch["tip_v"][0], batch["tip_v"][4])


def test_one_rods_runs_in_one_call_equal_the_general_batch():
    """solve_galerkin (one rod at several N and time grids, one kernel call: what tolerance
    mode uses) gives run_batch's outputs bit for bit, the linear-range flag included."""
    rod = {**MODAL, "alpha": 0.7, "beta": 0.55, "delta": 0.3, "gamma0": 2.5}
    runs = [(2, 0.25, 0.25), (3, 0.25, 0.25), (2, 0.125, 0.25), (5, 0.125, 0.25), (13, 0.05, 0.05)]
    cases = [{**rod, "N": n, "dt": dt, "save_dt": spacing} for n, dt, spacing in runs]
    watch = np.array([False, True, False, False, True])
    fields = [*scenes.MONITORED, *SUMMARIES, "gamma", "gamma_dot", "tau", "status"]
    general = fixed_axes.run_batch(cases, fields, monitor=watch)
    ns = sorted({n for n, _, _ in runs})
    grids = sorted({(dt, spacing) for _, dt, spacing in runs})
    profile = (rod["gamma0"], rod["T"], rod["t_end"])
    one_call = fixed_axes.solve_galerkin(
        rod["alpha"],
        rod["beta"],
        np.array(ns),
        np.array([ns.index(n) for n, _, _ in runs]),
        np.array([(*profile, spacing, dt) for dt, spacing in grids]),
        np.array([grids.index((dt, spacing)) for _, dt, spacing in runs]),
        rod["delta"],
        fields,
        monitor=watch,
    )
    for f in fields:
        assert np.array_equal(one_call[f], general[f], equal_nan=True), f
    assert scenes.status.LINEAR_LIMIT in general["status"]  # the flag is exercised


def test_cases_of_different_n_run_side_by_side_as_if_alone():
    """Bases of fewer modes are padded, and the padding never enters the results."""
    cases = [
        {**MODAL, "N": 2},
        {**MODAL, "N": 5, "alpha": 2.0, "beta": 0.4},
        {**MODAL, "N": 3, "dt": 0.025},
        {**MODAL, "N": 7, "gamma0": 1.1},
    ]
    fields = [*scenes.MONITORED, *SUMMARIES, "c", "e", "state", "status"]
    batch = fixed_axes.run_batch(cases, fields)
    unwatched = fixed_axes.run_batch(cases, ["tip_v", "tip_w", "status"], monitor=False)
    for k, case in enumerate(cases):
        one = simulate("prescribed", case, with_modal=True, full_state=True)
        n = case["N"]
        for f in fields:
            got = batch[f][k]
            if f in ("c", "e"):  # the padded columns are zero
                assert not got[:, n:].any()
                got = got[:, :n]
            if f == "state":
                assert not got.reshape(got.shape[0], 4, -1)[:, :, n:].any()
                got = got.reshape(got.shape[0], 4, -1)[:, :, :n].reshape(got.shape[0], -1)
            assert np.array_equal(got, one[f], equal_nan=True), (k, f)
        # without watching the peaks the samples are the same, bit for bit
        assert np.array_equal(unwatched["tip_v"][k], one["tip_v"])
        assert unwatched["status"][k] == 0
    with pytest.raises(ValueError, match="monitor"):
        fixed_axes.run_batch(cases, ["tip_v_max"], monitor=False)


def test_one_forcing_table_per_profile_and_one_basis_per_rod(monkeypatch):
    calls = {"tables": 0, "bases": 0}
    tables, bases = fixed_axes.forcing_tables, fixed_axes.galerkin_bases

    def count_tables(profiles, **options):
        calls["tables"] += len(profiles)
        return tables(profiles, **options)

    def count_bases(alpha, beta, n):
        calls["bases"] += len(alpha)
        return bases(alpha, beta, n)

    monkeypatch.setattr(fixed_axes, "forcing_tables", count_tables)
    monkeypatch.setattr(fixed_axes, "galerkin_bases", count_bases)
    cases = [{**MODAL, "alpha": a, "gamma0": g} for a in (0.0, 0.1, 0.5) for g in (0.2, 0.4)] * 2
    # (the layouts that share tables: with 6 cases per table, layout_of would give each
    # case its own table in the kernel, which costs less at so few cases per table)
    for layout in (MODE_LANES, CASE_LANE_BLOCKS):
        calls.update(tables=0, bases=0)
        fixed_axes.run_batch(cases, SUMMARIES, layout=layout)
        assert calls == {"tables": 2, "bases": 3}


def test_refined_peaks_are_continuous_maxima_at_long_steps():
    """At dt = 0.1 the largest sampled |tip| misses the true peak by ~1e-3; the Hermite
    refinement gets within 1e-5 (the target of summaries-only sweeps)."""
    fine = {**MODAL, "dt": 0.002, "save_dt": 0.002}
    ref = simulate("prescribed", fine)
    dense = simulate("prescribed", {**fine, "dt": 0.0005, "save_dt": 0.0005})
    for name in scenes.MONITORED:  # the reference itself: converged peaks
        assert ref[f"{name}_max"] == pytest.approx(dense[f"{name}_max"], rel=1e-10)
        assert ref[f"{name}_max"] >= np.abs(dense[name]).max() * (1 - 1e-12)
    coarse = simulate("prescribed", {**MODAL, "dt": 0.1, "save_dt": 0.1})
    for name in scenes.MONITORED:
        sampled = np.abs(coarse[name]).max()
        assert abs(sampled - ref[f"{name}_max"]) / ref[f"{name}_max"] > 1e-5
        assert coarse[f"{name}_max"] == pytest.approx(ref[f"{name}_max"], rel=1e-5)


def test_the_slope_bound_never_skips_a_peak():
    """_step_peak skips the critical points only where they cannot raise the peak."""
    rng = np.random.default_rng(7)
    skipped = 0
    for _ in range(20000):
        x0, x1, m0, m1 = rng.normal(size=4) * rng.choice([0.01, 1.0, 100.0], size=4)
        peak = abs(rng.normal()) * 2.0
        exact = max(peak, abs(x0), abs(x1), cubic_peak(x0, x1, m0, m1))
        assert _step_peak(peak, x0, x1, m0, m1) == exact
        top = max(abs(x0), abs(x1))
        skipped += top + HERMITE_SLOPE_BOUND * (abs(m0) + abs(m1)) <= peak
    assert skipped > 1000  # the shortcut is taken
    # the bound is attained: u (1 - u)^2 at u = 1/3 (x0 = x1 = 0, m0 = 1, m1 = 0)
    assert cubic_peak(0.0, 0.0, 1.0, 0.0) == pytest.approx(HERMITE_SLOPE_BOUND, rel=1e-12)


@pytest.mark.parametrize("n, chosen", [(3, 3), (7, 16), (12, 16), (20, 20), (30, 32)])
def test_zero_vector_lanes_change_nothing(n, chosen):
    """A case run in padded lanes (zeros after its modes) equals its run in n lanes."""
    assert lanes_of(n) == chosen
    basis = fixed_axes.galerkin_bases(np.array([0.5]), np.array([1.0]), n)[0]
    grid = scenes.time_grid(60.0, 0.05, 0.05, breakpoints=(15.0, 30.0, 45.0))
    steps = grid.nodes.size - 1
    h_u, hid = np.zeros(grid.nodes.size), np.zeros(steps, np.int64)
    save, data = np.zeros(steps + 1, np.int64), np.zeros((steps, 2, 5))
    rot, gam = np.zeros((steps + 1, 2)), np.zeros(steps + 1)
    forcing_table(grid.nodes, grid.save_rows, 0.05, 0.4, 15.0, h_u, hid, save, data, rot, gam)
    runs = []
    for lanes in (n, -(-n // VECTOR_LANES) * VECTOR_LANES):  # unpadded, padded to a block
        coef = np.zeros((1, N_COEF, lanes))
        step_rule.step_coefficients(
            basis.omega, basis.phi_a, 0.1, h_u[0], coef[0, :3, :n], coef[0, 3:8, :n],
            coef[0, 8:, :n], np.empty(5), np.empty(5),
        )  # fmt: skip
        rows = np.zeros((2, lanes))
        rows[:, :n] = basis.out_rows
        samples, peaks, states = np.zeros((grid.tau.size, 4)), np.zeros(4), np.zeros((0, 4, n))
        status = _solve_one(
            n, lanes, rows, coef, h_u, steps, hid, save, data, rot, gam, 2, 1e6,
            samples, peaks, states, np.empty((4, lanes)),
        )  # fmt: skip
        runs.append((status, samples, peaks))
    (s1, x1, p1), (s2, x2, p2) = runs
    assert s1 == s2 == 0
    assert np.abs(x1).max() > 1e-3  # a real response
    assert np.abs(x1 - x2).max() <= 1e-13 * np.abs(x1).max()
    assert p1 == pytest.approx(p2, rel=1e-13)


def test_a_diverged_step_stores_nothing(monkeypatch):
    """At the step whose output passes the bound the run stops: that sample row and all
    later ones stay NaN, the earlier ones are those of the unbounded run."""
    free = simulate("prescribed", MODAL)
    bound = 0.5 * free["root_mv_max"]  # the root moment passes it, the tip never does
    assert free["tip_v_max"] < bound
    monkeypatch.setattr(scenes, "DIVERGENCE_BOUND", bound)
    out = simulate("prescribed", MODAL)
    assert out["status"] == status_codes.DIVERGED
    rows = np.column_stack([out[name] for name in scenes.MONITORED])
    filled = ~np.isnan(rows).any(axis=1)
    first_gap = int(np.argmin(filled))
    assert 0 < first_gap and not filled[first_gap:].any()  # no partly written row
    assert np.isnan(rows[first_gap:]).all()
    for name in scenes.MONITORED:
        assert np.array_equal(out[name][:first_gap], free[name][:first_gap])


@pytest.mark.parametrize("n", [1, 3, 12, 40, 128])
@pytest.mark.parametrize("alpha, beta", [(0.0, 0.7), (5.0, 0.0), (1e-6, 1e-6), (0.1, 1.0),
                                         (5.0, 0.37), (100.0, 0.8)])  # fmt: skip
def test_secular_modes_match_the_dense_solver(n, alpha, beta):
    """rank_one_modes (secular equation) against Cholesky + eigh + Rayleigh refinement.

    Both give each omega^2 to ~1e-15 relative, also the smallest at N = 128, where eigh's
    own eigenvalue is only good to eps * omega_max^2 (1e-9 of omega_1^2 there)."""
    lam, sigma, growth = modal.mode_constants(n)
    u = np.empty((1, n))
    shape_values(np.array([beta]), lam, sigma, growth, u)
    u, k = u[0], lam**4
    w2, phi = rank_one_modes(k, u, alpha)
    mass = np.eye(n) + alpha * np.outer(u, u)
    ref, _, _ = modal_decoupling(mass, np.diag(k), np.ones(n))
    assert np.all(np.diff(w2) > 0)
    assert np.max(np.abs(w2 - ref) / ref) < 1e-12
    assert np.abs(phi.T @ mass @ phi - np.eye(n)).max() < 1e-12
    stiff = phi.T @ np.diag(k) @ phi
    assert np.abs(stiff - np.diag(w2)).max() < 1e-12 * np.sqrt(np.outer(w2, w2)).max()
    if alpha == 0.0 or beta == 0.0:  # the mass decouples: the bare rod exactly
        assert np.array_equal(w2, k)
        assert np.abs(np.abs(phi) - np.diag(np.diag(np.abs(phi)))).max() == 0.0
