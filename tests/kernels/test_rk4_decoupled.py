"""RK4 in modal coordinates (``rk4_modal_solve``) against RK4 on the coupled form.

RK4 commutes with the constant change of variables c = phi z, e = phi s, so the two paths are
the same numerical solution: they must agree to round-off on every output, peak and status.
The coupled path (``tests.kernels.coupled_rk4``) is run through the same scene code with
``methods.rk4.integrate`` replaced, so that only the kernel differs.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import layout, status
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.rk4.prescribed import modal_probe
from hubrod_sweep.kernels.rk4.solve import rk4_modal_solve
from hubrod_sweep.kernels.rk4.stages import UNDERFLOW_GUARD
from hubrod_sweep.methods import rk4 as rk4_method
from hubrod_sweep.methods import step_limits
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from tests.kernels.coupled_rk4 import coupled_integrate, rk4_solve

# Agreement of the two paths, relative to the largest |value| of each output.
ROUND_OFF = 1e-12
# Outputs compared between the paths.
SERIES = ("tip_v", "tip_w", "root_mv", "root_mw", "c", "e", "state")
W1 = modal.galerkin(0.1, 1.0, 4).frequencies()[0]  # first frequency of the Fig. 5 rod


def both_paths(inputs, monkeypatch, **options):
    """(decoupled, coupled) outputs of one case, with c, e and the full state."""
    options = {"with_modal": True, "full_state": True, **options}
    new = simulate("prescribed", inputs, **options)
    with monkeypatch.context() as patch:
        patch.setattr(rk4_method, "integrate", coupled_integrate)
        old = simulate("prescribed", inputs, **options)
    return new, old


def assert_same(new, old, tol=ROUND_OFF):
    assert new["status"] == old["status"]
    for name in SERIES:
        a, b = np.asarray(new[name]), np.asarray(old[name])
        assert a.shape == b.shape
        assert np.array_equal(np.isnan(a), np.isnan(b)), name  # same rows left unfilled
        scale = np.nanmax(np.abs(b))
        assert np.nanmax(np.abs(a - b)) <= tol * scale, name
    for name in scenes.MONITORED:
        ref = old[f"{name}_max"]
        assert abs(new[f"{name}_max"] - ref) <= tol * ref, name


def stable_dt(inputs, fraction=0.95):
    """A step ``fraction`` of RK4's stability limit for ``inputs``."""
    model = scenes.build_model(inputs)
    return (
        fraction * step_limits.RK4_STABILITY / step_limits.fastest_rate("prescribed", inputs, model)
    )


@pytest.mark.parametrize(
    "change",
    [
        pytest.param({}, id="fig05-N4"),
        pytest.param({"dt": 1.0 / 60.0}, id="fig05-N4-benchmark-step"),
        pytest.param({"alpha": 100.0, "beta": 0.5, "N": 12, "dt": None}, id="heavy-mass-N12"),
        pytest.param({"gamma0": W1, "dt": 0.005}, id="resonance"),
        pytest.param({"gamma0": 1.5 * W1, "dt": 0.005}, id="supercritical"),
        pytest.param({"N": 12, "dt": None}, id="N12-at-the-limit"),  # modes damped to zero
        pytest.param({"model": "liu", "N": 1}, id="liu"),
    ],
)
def test_decoupled_matches_coupled(fig05, monkeypatch, change):
    fig05.update(change)
    if fig05["dt"] is None:
        fig05["dt"] = stable_dt(fig05)
    new, old = both_paths(fig05, monkeypatch)
    assert new["status"] in (status.OK, status.LINEAR_LIMIT)
    assert_same(new, old)


def test_substeps_are_those_of_the_coupled_path(fig05, monkeypatch):
    fig05.update(N=12, dt=0.05, substep=True)
    seen = []

    def spy(*args):
        seen.append(args[7])  # dt
        return rk4_modal_solve(*args)

    monkeypatch.setattr(rk4_method, "rk4_modal_solve", spy)
    new, old = both_paths(fig05, monkeypatch)
    assert_same(new, old)
    # the step is SUBSTEP_SAFETY of the limit from the rest frequencies (scipy's solver here)
    omega_max = modal.galerkin(0.1, 1.0, 12).frequencies()[-1]
    limit = step_limits.RK4_STABILITY / (omega_max + fig05["gamma0"])
    assert seen == [pytest.approx(step_limits.SUBSTEP_SAFETY * limit, rel=1e-13)]


def test_a_step_beyond_the_limit_is_still_refused(fig05):
    fig05.update(N=12, dt=0.05)
    with pytest.raises(StabilityError, match="beyond RK4's stability limit"):
        simulate("prescribed", fig05)


def test_divergence_gives_the_same_status_step_and_peaks(fig05, monkeypatch):
    # a bound the response passes in the spin-up: both stop at the same step
    monkeypatch.setattr(scenes, "DIVERGENCE_BOUND", 1e-3)
    new, old = both_paths(fig05, monkeypatch)
    assert new["status"] == status.DIVERGED
    assert np.isnan(new["tip_v"]).any() and not np.isnan(new["tip_v"]).all()
    assert_same(new, old)


def test_huge_speed_through_two_resonances_alike(fig05, monkeypatch):
    # the isotropic rod does not buckle (rotating-frame frequencies |omega_k - gamma|), but
    # the spin-up to 40 crosses omega_1 and omega_2 and leaves the linear range
    fig05.update(gamma0=40.0, dt=0.05, substep=True)
    new, old = both_paths(fig05, monkeypatch)
    assert new["status"] == status.LINEAR_LIMIT
    # the case most sensitive to omega_k: 1.1e-13 apart with the Rayleigh-quotient omega_k^2
    # of modal_decoupling, 1e-12 with eigh's
    assert_same(new, old, tol=3e-13)


def kernel_pair(model, prm, dt, t_end, bound):
    """Statuses and peaks of both kernels on one run (nodes every dt, nothing stored)."""
    n = model.n
    nodes = np.arange(int(t_end / dt) + 1) * dt
    rows = -np.ones(nodes.size, dtype=np.int64)
    probe = scenes.probes(model, 0, 2 * n, False)
    A, b = model.derived()
    peaks_old, peaks_new = np.zeros(4), np.zeros(4)
    old = rk4_solve(
        layout.PRESCRIBED, prm, model.M, A, model.a, b, np.zeros(4 * n), nodes, rows, dt,
        probe, 4, bound, np.zeros((0, 4)), peaks_old,
    )  # fmt: skip
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    new = rk4_modal_solve(
        layout.PRESCRIBED, prm, w2, phi_a, np.zeros(4 * n), nodes, rows, dt,
        modal_probe(probe, phi), 4, bound, np.zeros((0, 4)), peaks_new,
    )  # fmt: skip
    return (old, peaks_old), (new, peaks_new)


@pytest.mark.parametrize(
    "bound, expected", [(1e3, status.DIVERGED), (np.inf, status.NONFINITE)]
)  # fmt: skip
def test_beyond_the_stability_limit_both_kernels_fail_alike(bound, expected):
    model = modal.galerkin(0.1, 1.0, 6)
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T], prm[layout.P_DELTA] = 0.2, 15.0, 0.1
    w_max = model.frequencies()[-1]
    dt = 1.1 * 2 * np.sqrt(2) / (w_max + 0.2)
    (old, peaks_old), (new, peaks_new) = kernel_pair(model, prm, dt, 60.0, bound)
    assert old == new == expected
    if expected == status.DIVERGED:  # the same step: the peaks agree to round-off
        np.testing.assert_allclose(peaks_new, peaks_old, rtol=1e-9)


def test_nan_input_is_reported_alike(fig05, monkeypatch):
    fig05["delta"] = np.nan
    new, old = both_paths(fig05, monkeypatch)
    assert new["status"] == old["status"] == status.NONFINITE
    assert np.array_equal(np.isnan(new["tip_v"]), np.isnan(old["tip_v"]))


def test_non_finite_outside_the_monitored_rows_is_caught():
    """A NaN in a mode the monitored outputs do not see still stops the run."""
    model = modal.galerkin(0.1, 1.0, 4)
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    probe = modal_probe(scenes.probes(model, 0, 8, False), phi)
    probe[:, 3::4] = 0.0  # mode 4 invisible in every row
    y0 = np.zeros(16)
    y0[15] = np.nan  # its s'
    nodes = np.linspace(0.0, 1.0, 11)
    rows = -np.ones(11, dtype=np.int64)
    prm = np.array([0.2, 15.0, 0.1, 0.0])
    code = rk4_modal_solve(
        layout.PRESCRIBED, prm, w2, phi_a, y0, nodes, rows, 0.01, probe, 4, 1e6,
        np.zeros((0, 4)), np.zeros(4),
    )  # fmt: skip
    assert code == status.NONFINITE


def test_zero_eccentricity_gives_exact_zeros(fig05):
    fig05["delta"] = 0.0
    out = simulate("prescribed", fig05, with_modal=True, full_state=True)
    for name in SERIES:
        assert np.all(out[name] == 0.0), name
    assert all(out[f"{name}_max"] == 0.0 for name in scenes.MONITORED)


def test_modal_decoupling_is_the_m_orthonormal_eigenbasis():
    model = modal.galerkin(100.0, 0.5, 12)
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    np.testing.assert_allclose(np.sqrt(w2), model.frequencies(), rtol=1e-12)
    # w2 are the Rayleigh quotients of the vectors (to the round-off of M phi, which cancels)
    rayleigh = np.einsum("ik,ij,jk->k", phi, model.K0, phi) / np.einsum(
        "ik,ij,jk->k", phi, model.M, phi
    )
    np.testing.assert_allclose(w2, rayleigh, rtol=1e-13)
    np.testing.assert_allclose(phi.T @ model.M @ phi, np.eye(12), atol=1e-12)
    np.testing.assert_allclose(phi.T @ model.K0 @ phi, np.diag(w2), atol=1e-12 * w2.max())
    # phi^T a cancels (|phi^T| |a| is ~100 times larger): compare on that scale
    scale = np.abs(phi.T) @ np.abs(model.a)
    assert np.all(np.abs(phi_a - phi.T @ model.a) <= 1e-14 * scale)


def test_modal_probe_is_the_probe_times_the_block_diagonal_basis():
    model = modal.galerkin(0.1, 1.0, 5)
    _, phi, _ = modal_decoupling(model.M, model.K0, model.a)
    probe = np.vstack([scenes.probes(model, 0, 10, True), np.eye(20)])
    out = modal_probe(probe, phi)
    np.testing.assert_allclose(out, probe @ block_diag(phi, phi, phi, phi), atol=1e-14)
    # rows keep their support: the tip row of tip_v stays on z
    assert np.all(out[0, 5:] == 0.0) and np.all(out[0, :5] != 0.0)


def test_modes_damped_by_rk4_leave_no_subnormal_numbers(fig05):
    """Near its stability limit RK4 damps the top modes; they end exactly at zero."""
    fig05.update(N=12, dt=stable_dt({**fig05, "N": 12}))
    model = scenes.build_model(fig05)
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    grid = scenes.time_grid(60.0, 0.05, fig05["dt"], (15.0, 30.0, 45.0))
    probe = np.vstack([modal_probe(scenes.probes(model, 0, 24, False), phi), np.eye(48)])
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    prm = np.array([0.2, 15.0, 0.1, 0.0])
    code = rk4_modal_solve(
        layout.PRESCRIBED, prm, w2, phi_a, np.zeros(48), grid.nodes, grid.save_rows,
        fig05["dt"], probe, 4, scenes.DIVERGENCE_BOUND, samples, np.zeros(4),
    )  # fmt: skip
    assert code == status.OK
    modal_state = samples[:, 4:]
    tiny = np.finfo(float).tiny
    assert np.all((modal_state == 0.0) | (np.abs(modal_state) >= tiny))  # no subnormals
    final = modal_state[-1].reshape(4, 12)
    assert np.all(final[:, -1] == 0.0)  # the top mode was flushed ...
    assert np.all(np.abs(final[:, :6]).max(axis=0) > 1e3 * UNDERFLOW_GUARD)  # ... not these
