"""RK4 on the torque scene in modal coordinates (``kernels.rk4``) against the coupled form.

RK4 commutes with the constant change of variables c = phi x, e = phi s, so the two paths are
the same numerical solution: they must agree to round-off on every output, peak and status.
The coupled path (``tests.kernels.coupled_rk4``, RK4 on the form Newmark runs on) is run
through the same scene code with the integration swapped, so that only the kernel differs.
The identities behind the modal equations are checked on random states, apart from any
time stepping.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import layout, status
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.rhs import _hub_coupling, torque_rates
from hubrod_sweep.kernels.rk4.solve import rk4_modal_solve
from hubrod_sweep.kernels.rk4.stages import UNDERFLOW_GUARD
from hubrod_sweep.kernels.rk4.torque import torque_modal_probe
from hubrod_sweep.methods import rk4 as rk4_method
from hubrod_sweep.methods import step_limits
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.scenes import torque as torque_scene
from tests.kernels.coupled_rk4 import coupled_integrate, rk4_solve

# Agreement of the two paths, relative to the largest |value| of each output (measured on
# the lockstep cases below, N <= 12: outputs 2e-14 on Fig. 8 and at most 7.2e-14, state
# blocks at most 3.6e-13, peaks at most 4.3e-14).
ROUND_OFF = 1e-12
# Outputs compared between the paths; "state" block by block (theta dwarfs the rod).
SERIES = ("tip_v", "tip_w", "root_mv", "root_mw", "theta", "gamma", "c", "e")
STATE_BLOCKS = ("theta", "c", "e", "gamma", "c'", "e'")


def both_paths(inputs, monkeypatch, **options):
    """(decoupled, coupled) outputs of one case, with c, e and the full state."""
    options = {"with_modal": True, "full_state": True, **options}
    new = simulate("torque", inputs, **options)
    with monkeypatch.context() as patch:
        patch.setattr(rk4_method, "integrate", coupled_integrate)
        old = simulate("torque", inputs, **options)
    return new, old


def state_blocks(state, n):
    """The full state's columns split into theta, c, e, gamma, c', e'."""
    cuts = np.cumsum([1, n, n, 1, n])
    return dict(zip(STATE_BLOCKS, np.split(state, cuts, axis=1), strict=True))


def relative_gap(a, b):
    """max |a - b| / max |b|, over the filled entries (0 where both are zero)."""
    scale = np.nanmax(np.abs(b))
    gap = np.nanmax(np.abs(a - b))
    return gap / scale if scale > 0 else gap


def assert_same(new, old, n, tol=ROUND_OFF):
    assert new["status"] == old["status"]
    pairs = [(name, new[name], old[name]) for name in SERIES]
    new_blocks, old_blocks = state_blocks(new["state"], n), state_blocks(old["state"], n)
    pairs += [(f"state {k}", new_blocks[k], old_blocks[k]) for k in STATE_BLOCKS]
    for name, a, b in pairs:
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, name
        assert np.array_equal(np.isnan(a), np.isnan(b)), name  # same rows left unfilled
        assert relative_gap(a, b) <= tol, name
    for name in scenes.MONITORED:
        ref = old[f"{name}_max"]
        assert abs(new[f"{name}_max"] - ref) <= tol * ref, name


def stable_dt(inputs, fraction=0.95):
    """A step ``fraction`` of RK4's stability limit for ``inputs`` (as ``step_size``)."""
    model = scenes.build_model(inputs)
    return fraction * step_limits.RK4_STABILITY / step_limits.fastest_rate("torque", inputs, model)


@pytest.mark.parametrize(
    "change",
    [
        pytest.param({}, id="fig08-N4"),
        pytest.param({"dt": 0.999}, id="fig08-N4-at-the-limit"),
        pytest.param({"alpha": 3.0, "beta": 0.3, "delta": 0.3, "N": 12, "dt": 0.95},
                     id="heavy-eccentric-N12"),
        pytest.param({"N": 12, "dt": 0.999}, id="N12-at-the-limit"),
        # gamma up to 7.6, through the first resonances: the tip leaves the linear range
        pytest.param({"E0": 3.0, "eta_h": 5.0, "delta": 0.1, "dt": 0.95}, id="fast-hub"),
        pytest.param({"model": "liu", "N": 1}, id="liu"),
    ],
)  # fmt: skip
def test_decoupled_matches_coupled(fig08, monkeypatch, change):
    fig08.update(change)
    if fig08["dt"] > 0.5:  # a fraction of the stability limit
        fig08["dt"] = stable_dt(fig08, fig08["dt"])
    new, old = both_paths(fig08, monkeypatch)
    assert new["status"] in (status.OK, status.LINEAR_LIMIT)
    assert np.abs(new["tip_v"]).max() > 0.0 and np.abs(new["gamma"]).max() > 0.0
    assert_same(new, old, fig08["N"])


def test_outputs_without_modal_rows_or_state_agree(fig08, monkeypatch):
    new, old = both_paths(fig08, monkeypatch, with_modal=False, full_state=False)
    assert "state" not in new and "c" not in new
    for name in ("tip_v", "tip_w", "root_mv", "root_mw", "theta", "gamma"):
        assert relative_gap(new[name], old[name]) <= ROUND_OFF, name


def test_past_the_linear_range_alike(fig08, monkeypatch):
    # a strong pulse on a light hub: the tip leaves the linear range (status LINEAR_LIMIT).
    # The case amplifies round-off: the coupled path alone moves 3.6e-11 when M and K0 are
    # perturbed by 1e-16 (relatively); the two paths are 3e-11 apart
    fig08.update(E0=20.0, eta_h=1.0)
    fig08["dt"] = stable_dt(fig08)
    new, old = both_paths(fig08, monkeypatch)
    assert new["status"] == status.LINEAR_LIMIT
    assert_same(new, old, fig08["N"], tol=2e-10)


def test_substeps_are_those_of_the_coupled_path(fig08, monkeypatch):
    fig08.update(N=12, dt=0.05, substep=True)
    seen = []

    def spy(*args):
        seen.append(args[7])  # dt
        return rk4_modal_solve(*args)

    monkeypatch.setattr(rk4_method, "rk4_modal_solve", spy)
    new, old = both_paths(fig08, monkeypatch)
    assert_same(new, old, 12)
    # SUBSTEP_SAFETY of the limit from the rest frequencies (scipy's solver here)
    model = modal.galerkin(fig08["alpha"], fig08["beta"], 12)
    omega_max = model.frequencies()[-1]
    j_eff = torque_scene.j_eff(model, fig08["eta_h"], fig08["eta_1"], fig08["delta"])
    limit = step_limits.RK4_STABILITY / (omega_max + fig08["E0"] * fig08["T"] / (np.pi * j_eff))
    assert seen == [pytest.approx(step_limits.SUBSTEP_SAFETY * limit, rel=1e-13)]


def test_a_step_beyond_the_limit_is_still_refused(fig08):
    fig08.update(N=12, dt=0.05)
    with pytest.raises(StabilityError, match="beyond RK4's stability limit"):
        simulate("torque", fig08)


def test_newmark_stays_on_the_coupled_kernel(fig08, monkeypatch):
    calls = []

    def spy(*args):
        calls.append(args)
        return rk4_modal_solve(*args)

    monkeypatch.setattr(rk4_method, "rk4_modal_solve", spy)
    fig08["t_end"] = 5.0
    simulate("torque", {**fig08, "integrator": "newmark"})
    assert not calls
    simulate("torque", fig08)
    assert len(calls) == 1


def test_divergence_gives_the_same_status_step_and_peaks(fig08, monkeypatch):
    # a bound the tip passes during the pulse: both stop at the same step
    monkeypatch.setattr(scenes, "DIVERGENCE_BOUND", 1e-4)
    new, old = both_paths(fig08, monkeypatch)
    assert new["status"] == status.DIVERGED
    assert np.isnan(new["tip_v"]).any() and not np.isnan(new["tip_v"]).all()
    assert_same(new, old, fig08["N"])


def kernel_pair(model, prm, dt, t_end, bound, y0=None):
    """(status, peaks, samples) of both kernels on one run, nodes every dt (all stored).

    ``y0`` is the physical initial state; the samples are of the full physical state.
    """
    n = model.n
    nq = 2 * n + 1
    nodes = np.arange(int(round(t_end / dt)) + 1) * dt
    rows = np.arange(nodes.size)
    probe = np.vstack([scenes.probes(model, 1, nq, False), np.eye(2 * nq)])
    y0 = np.zeros(2 * nq) if y0 is None else y0
    A, b = model.derived()
    old = np.zeros(4), np.full((nodes.size, probe.shape[0]), np.nan)
    code_old = rk4_solve(
        layout.TORQUE, prm, model.M, A, model.a, b, y0, nodes, rows, dt, probe, 4, bound,
        old[1], old[0],
    )  # fmt: skip
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    new = np.zeros(4), np.full((nodes.size, probe.shape[0]), np.nan)
    code_new = rk4_modal_solve(
        layout.TORQUE, prm, w2, phi_a, to_modal(y0, model.M, phi), nodes, rows, dt,
        torque_modal_probe(probe, phi), 4, bound, new[1], new[0],
    )  # fmt: skip
    return (code_old, *old), (code_new, *new)


def to_modal(y, M, phi):
    """The modal state of a physical one: x = phi^T M c (phi^-1 = phi^T M), likewise."""
    n = phi.shape[0]
    nq = 2 * n + 1
    out = y.copy()
    inv = phi.T @ M
    for o in (1, 1 + n, nq + 1, nq + 1 + n):
        out[o : o + n] = inv @ y[o : o + n]
    return out


def fig08_prm(model, inputs):
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T] = inputs["E0"], inputs["T"]
    prm[layout.P_DELTA] = inputs["delta"]
    prm[layout.P_JEFF] = torque_scene.j_eff(
        model, inputs["eta_h"], inputs["eta_1"], inputs["delta"]
    )
    return prm


@pytest.mark.parametrize(
    "bound, expected", [(1e3, status.DIVERGED), (np.inf, status.NONFINITE)]
)  # fmt: skip
def test_beyond_the_stability_limit_both_kernels_fail_alike(fig08, bound, expected):
    model = modal.galerkin(fig08["alpha"], fig08["beta"], 6)
    prm = fig08_prm(model, fig08)
    rate = step_limits.fastest_rate("torque", fig08, model)
    dt = 1.1 * 2 * np.sqrt(2) / rate
    (old, peaks_old, _), (new, peaks_new, _) = kernel_pair(model, prm, dt, 50.0, bound)
    assert old == new == expected
    if expected == status.DIVERGED:  # the same step: the peaks agree to round-off
        np.testing.assert_allclose(peaks_new, peaks_old, rtol=1e-9)


def test_just_inside_the_limit_both_kernels_run(fig08):
    model = modal.galerkin(fig08["alpha"], fig08["beta"], 6)
    rate = step_limits.fastest_rate("torque", fig08, model)
    dt = 0.95 * 2 * np.sqrt(2) / rate
    (old, _, s_old), (new, _, s_new) = kernel_pair(model, fig08_prm(model, fig08), dt, 50.0, 1e3)
    assert old == new == status.OK
    assert relative_gap(s_new[:, 0], s_old[:, 0]) <= ROUND_OFF


@pytest.mark.parametrize("entry", [layout.P_DELTA, layout.P_JEFF, layout.P_AMP])
def test_nan_input_is_reported_alike(fig08, entry):
    # (a scene refuses a NaN eccentricity before running: the stability limit is NaN)
    model = modal.galerkin(fig08["alpha"], fig08["beta"], 4)
    prm = fig08_prm(model, fig08)
    prm[entry] = np.nan
    (old, _, s_old), (new, _, s_new) = kernel_pair(model, prm, 0.01, 1.0, 1e6)
    assert old == new == status.NONFINITE
    assert np.array_equal(np.isnan(s_new), np.isnan(s_old))


def test_non_finite_outside_the_monitored_rows_is_caught(fig08):
    """A NaN in a mode the monitored outputs do not see still stops the run."""
    model = modal.galerkin(0.5, 1.0, 4)
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    probe = torque_modal_probe(scenes.probes(model, 1, 9, False), phi)
    probe[:, 4] = probe[:, 8] = probe[:, 13] = probe[:, 17] = 0.0  # mode 4 invisible
    y0 = np.zeros(18)
    y0[17] = np.nan  # its s'
    nodes = np.linspace(0.0, 1.0, 11)
    rows = -np.ones(11, dtype=np.int64)
    code = rk4_modal_solve(
        layout.TORQUE, fig08_prm(model, fig08), w2, phi_a, y0, nodes, rows, 0.01, probe, 4, 1e6,
        np.zeros((0, 4)), np.zeros(4),
    )  # fmt: skip
    assert code == status.NONFINITE


def test_zero_eccentricity_leaves_the_rod_exactly_at_rest(fig08, monkeypatch):
    fig08["delta"] = 0.0
    new, old = both_paths(fig08, monkeypatch)
    for name in ("tip_v", "tip_w", "root_mv", "root_mw", "c", "e"):
        assert np.all(new[name] == 0.0) and np.all(old[name] == 0.0), name
    # the hub alone: theta'' = E / J_eff on both paths
    assert relative_gap(new["theta"], old["theta"]) <= ROUND_OFF
    assert relative_gap(new["gamma"], old["gamma"]) <= ROUND_OFF


def random_states(model, rng, count):
    """Random physical states y = (theta, c, e, gamma, c', e') of O(1) entries."""
    return rng.normal(size=(count, 4 * model.n + 2))


@pytest.mark.parametrize("n, alpha, beta", [(1, 0.0, 1.0), (4, 0.5, 1.0), (9, 3.0, 0.3)])
def test_the_modal_identities(n, alpha, beta):
    """The identities of the module docstring, numerically, on random states."""
    model = modal.galerkin(alpha, beta, n)
    M, K0, a = model.M, model.K0, model.a
    A, b = model.derived()
    w2, phi, phi_a = modal_decoupling(M, K0, a)
    tol = 1e-12 * max(1.0, w2.max())
    np.testing.assert_allclose(phi @ phi.T, np.linalg.inv(M), atol=1e-12)  # M^-1
    np.testing.assert_allclose(A @ phi, phi * w2, atol=tol)  # A phi = phi diag(w2)
    np.testing.assert_allclose(phi @ phi_a, b, atol=1e-12)  # b = phi phi_a
    assert phi_a @ phi_a == pytest.approx(a @ b, rel=1e-12)  # a^T M^-1 a, in J_eff
    rng = np.random.default_rng(n)
    d = 0.3
    for c, e, cd, ed in rng.normal(size=(10, 4, n)):
        x, s = np.linalg.solve(phi, c), np.linalg.solve(phi, e)
        xd, sd = np.linalg.solve(phi, cd), np.linalg.solve(phi, ed)
        g = rng.normal()
        # the rod's free accelerations Rc = phi Rx, Re = phi Rs
        rc = 2 * g * ed + g**2 * (d * b + c) - A @ c
        re = -2 * g * cd + g**2 * e - A @ e
        rx = 2 * g * sd + g**2 * (d * phi_a + x) - w2 * x
        rs = -2 * g * xd + g**2 * s - w2 * s
        np.testing.assert_allclose(phi @ rx, rc, atol=tol)
        np.testing.assert_allclose(phi @ rs, re, atol=tol)
        # the hub equation's two sums, against the kernel that forms them physically
        q = np.r_[0.0, c, e]
        qd = np.r_[g, cd, ed]
        out = np.r_[0.0, rc, re]
        r_sum, coupling = _hub_coupling(d, q, qd, M, a, out)
        assert d * phi_a @ xd + x @ xd + s @ sd == pytest.approx(r_sum, rel=1e-12, abs=1e-12)
        modal_coupling = s @ rx - (x + d * phi_a) @ rs
        assert modal_coupling == pytest.approx(coupling, rel=1e-12, abs=tol)


@pytest.mark.parametrize("n, alpha, beta", [(1, 0.0, 1.0), (4, 0.5, 1.0), (9, 3.0, 0.3)])
def test_modal_rates_are_the_physical_rates_transformed(n, alpha, beta):
    """gamma', x'', s'' of the modal equations against ``rhs.torque_rates``, c'' = phi x''."""
    model = modal.galerkin(alpha, beta, n)
    A, b = model.derived()
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    rng = np.random.default_rng(10 + n)
    d, j_eff = 0.3, 1.7
    tol = 1e-12 * max(1.0, w2.max())
    for y in random_states(model, rng, 10):
        torque = rng.normal()
        phys = np.empty(2 * n + 1)
        nq = 2 * n + 1
        torque_rates(torque, d, j_eff, y[:nq], y[nq:], model.M, A, model.a, b, phys)
        z = to_modal(y, model.M, phi)
        x, s = z[1 : n + 1], z[n + 1 : 2 * n + 1]
        g, xd, sd = z[2 * n + 1], z[2 * n + 2 : 3 * n + 2], z[3 * n + 2 :]
        rx = 2 * g * sd + g**2 * (d * phi_a + x) - w2 * x
        rs = -2 * g * xd + g**2 * s - w2 * s
        r_sum = d * phi_a @ xd + x @ xd + s @ sd
        coupling = s @ rx - (x + d * phi_a) @ rs
        gd = (torque - 2 * g * r_sum + coupling) / j_eff
        assert gd == pytest.approx(phys[0], rel=1e-12, abs=tol)
        np.testing.assert_allclose(phi @ (rx + s * gd), phys[1 : n + 1], atol=tol)
        np.testing.assert_allclose(phi @ (rs - (x + d * phi_a) * gd), phys[n + 1 :], atol=tol)


@pytest.mark.parametrize("n, alpha, beta", [(1, 0.0, 1.0), (4, 0.5, 1.0), (9, 3.0, 0.3)])
def test_kernel_steps_from_random_states_match(n, alpha, beta, fig08):
    """Both kernels from the same (random, moving) state: the modal kernel's own rates.

    Hub turning, rod vibrating, torque on: every term of the equations is exercised, which
    the runs from rest (small rod states) weigh little.
    """
    model = modal.galerkin(alpha, beta, n)
    prm = fig08_prm(model, {**fig08, "delta": 0.3})
    rng = np.random.default_rng(20 + n)
    rate = step_limits.largest_frequency(model) + 3.0
    dt = 0.5 / rate
    for y0 in random_states(model, rng, 3):
        y0[2 * n + 1] = 0.5  # gamma: keeps the fastest rate near omega_max + 3
        (old, _, s_old), (new, _, s_new) = kernel_pair(model, prm, dt, 40 * dt, np.inf, y0)
        assert old == new == status.OK
        state_old, state_new = s_old[:, 4:], s_new[:, 4:]
        assert not np.array_equal(state_old[-1], y0)
        for k, block in state_blocks(state_old, n).items():
            assert relative_gap(state_blocks(state_new, n)[k], block) <= ROUND_OFF, k


def test_torque_modal_probe_is_the_probe_times_the_block_diagonal_basis():
    model = modal.galerkin(0.5, 1.0, 5)
    _, phi, _ = modal_decoupling(model.M, model.K0, model.a)
    nq = 11
    hub = np.zeros((2, 2 * nq))
    hub[0, 0] = hub[1, nq] = 1.0
    probe = np.vstack([scenes.probes(model, 1, nq, True), hub, np.eye(2 * nq)])
    out = torque_modal_probe(probe, phi)
    one = np.eye(1)
    np.testing.assert_allclose(out, probe @ block_diag(one, phi, phi, one, phi, phi), atol=1e-14)
    # rows keep their support: tip_v stays on x, exact zeros elsewhere; theta, gamma copied
    assert np.all(out[0, 1:6] != 0.0)
    assert np.all(out[0, :1] == 0.0) and np.all(out[0, 6:] == 0.0)
    assert np.array_equal(out[-2 * nq], probe[-2 * nq])  # theta
    assert np.array_equal(out[-nq], probe[-nq])  # gamma


def test_modes_left_free_leave_no_subnormal_numbers(fig08):
    """RK4 damps the modes near its limit (|R| = 0.86 per step here); a mode no torque or
    eccentricity drives decays towards the subnormal range, and is set to zero instead.
    """
    n, nq = 12, 25
    model = modal.galerkin(0.5, 1.0, n)
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    prm = fig08_prm(model, {**fig08, "delta": 0.0, "E0": 0.0})
    dt = 0.99 * step_limits.RK4_STABILITY / np.sqrt(w2.max())
    y0 = np.zeros(2 * nq)  # modal
    y0[nq] = 1e-3  # gamma: the hub turns slowly
    y0[n] = y0[2 * n] = 1e-200  # x, s of the top mode
    y0[6] = 1e-3  # x of mode 6, which RK4 hardly damps
    nodes = np.arange(3001) * dt
    rows = np.arange(nodes.size)
    monitored = torque_modal_probe(scenes.probes(model, 1, nq, False), phi)
    probe = np.vstack([monitored, np.eye(2 * nq)])  # the modal state itself
    samples = np.full((nodes.size, probe.shape[0]), np.nan)
    code = rk4_modal_solve(
        layout.TORQUE, prm, w2, phi_a, y0, nodes, rows, dt, probe, 4, np.inf, samples,
        np.zeros(4),
    )  # fmt: skip
    assert code == status.OK
    state = samples[:, 4:]
    top = state[:, [n, 2 * n, nq + n, nq + 2 * n]]
    tiny = np.finfo(float).tiny
    assert np.all((state == 0.0) | (np.abs(state) >= tiny))  # no subnormals
    assert np.abs(top[600]).max() > UNDERFLOW_GUARD  # it decayed for a while ...
    assert np.all(top[-1] == 0.0)  # ... and was flushed
    assert abs(state[-1, 6]) + abs(state[-1, nq + 6]) > 1e-5  # not mode 6
