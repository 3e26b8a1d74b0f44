"""Torque scene by the exponential method: an independent solver, invariants, order, and
steps where RK4 is unstable; the stability check of the step."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import cli
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels.bases import rank_one_basis
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.exponential.solve import torque_exponential_solve
from hubrod_sweep.kernels.layout import N_PARAMS, P_AMP, P_DELTA, P_JEFF, P_T
from hubrod_sweep.methods import exponential as torque_exponential
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.scenes import torque as torque_scene
from tests.test_torque import momentum_and_energy, rel_errors

# A case of ``benchmarks/tolerance_cost.py`` (a heavy hub, a mid-span mass).
MID = {
    "alpha": 0.4,
    "beta": 0.75,
    "delta": 0.08,
    "eta_h": 8.0,
    "eta_1": 0.01**2 / 8.0,
    "E0": 1.5,
    "T": 25.0,
    "t_end": 40.0,
    "save_dt": 0.05,
    "model": "galerkin",
}
# A light hub far from the axis: the rod's inertia is 13x the hub's J_eff.
LIGHT_HUB = {**MID, "alpha": 5.0, "beta": 0.3, "delta": 0.33, "eta_h": 0.05, "E0": 0.02}


def tip(out):
    return out["tip_v"] + 1j * out["tip_w"]


def rk4_reference(case):
    """RK4 at 0.9 of its stability limit (its error there is below 1e-9 for these cases)."""
    return simulate("torque", {**case, "integrator": "rk4", "dt": 1.0, "substep": True})


def test_matches_independent_solver(fig08, reference):
    fig08.update(integrator="exponential", dt=0.05)  # RK4's limit at this N is 0.023
    out = simulate("torque", fig08)
    assert out["status"] == 0
    assert max(rel_errors(out, reference, fig08["N"])) < 1e-7


def test_fourth_order(fig08):
    fig08.update(integrator="exponential", t_end=30.0)
    ref = tip(simulate("torque", {**fig08, "dt": 0.05 / 64}))
    errs = [
        np.abs(tip(simulate("torque", {**fig08, "dt": dt})) - ref).max()
        for dt in (0.05, 0.025, 0.0125)
    ]
    order = np.polyfit(np.log([0.05, 0.025, 0.0125]), np.log(errs), 1)[0]
    assert 3.7 < order < 5.5, errs


def test_accurate_where_rk4_is_unstable():
    """N = 24 at dt = 0.05: RK4 refuses the step (its limit is ~5e-4); this method is within
    1e-7 of RK4 at its limit on the tip (measured 5.7e-8), within 5e-7 of each output's
    largest value on each output (the tip's and the hub's, the root moments)."""
    case = {**MID, "N": 24, "dt": 0.05}
    with pytest.raises(StabilityError):
        simulate("torque", {**case, "integrator": "rk4"})
    out = simulate("torque", {**case, "integrator": "exponential"})
    ref = rk4_reference(case)
    assert out["status"] == 0
    for name in ("tip_v", "tip_w", "root_mv", "root_mw", "theta", "gamma"):
        assert np.abs(out[name] - ref[name]).max() < 5e-7 * np.abs(ref[name]).max(), name
    assert np.abs(tip(out) - tip(ref)).max() / np.abs(tip(ref)).max() < 1e-7
    # peaks over the steps, here the samples; RK4's 100x finer steps see a little more
    for name in ("tip_v", "root_mw"):
        assert out[f"{name}_max"] == np.abs(out[name]).max()
        assert out[f"{name}_max"] <= ref[f"{name}_max"] * (1 + 1e-7)


def test_invariants_from_the_full_state():
    """p = int E from the stored state (docs/model.md's rotating-frame formula, not the
    kernel's), T + U constant once the torque is off, and c, e consistent with the tip."""
    case = {**MID, "N": 8, "dt": 0.05, "integrator": "exponential", "t_end": 60.0}
    out = simulate("torque", case, with_modal=True, full_state=True)
    m = modal.galerkin(case["alpha"], case["beta"], case["N"])
    p, energy = momentum_and_energy(out["state"], m, case)
    tau, T, E0 = out["tau"], case["T"], case["E0"]
    impulse = np.where(tau < T, E0 * T / (2 * math.pi) * (1 - np.cos(2 * math.pi * tau / T)), 0.0)
    assert np.abs(p - impulse).max() / np.abs(impulse).max() < 1e-10
    off = tau >= T
    assert np.ptp(energy[off]) / energy[off].mean() < 1e-6
    assert np.abs(out["c"] @ m.tip - out["tip_v"]).max() < 1e-12
    assert np.abs(out["e"] @ m.root_moment - out["root_mw"]).max() < 1e-12
    assert out["state"].shape == (tau.size, 4 * case["N"] + 2)


def _bare_run(case, dt):
    """The kernel without the step check: largest |tip| and status."""
    m = scenes.build_model({**case, "N": case["N"]})
    w2, phi, pa = modal_decoupling(m.M, m.K0, m.a)
    prm = np.zeros(N_PARAMS)
    prm[P_AMP], prm[P_T], prm[P_DELTA] = case["E0"], case["T"], case["delta"]
    eta = case["eta_h"] + case["eta_1"]
    prm[P_JEFF] = torque_scene.j_eff(m, eta, 0.0, case["delta"])
    grid = scenes.time_grid(case["t_end"], case["save_dt"], dt, (case["T"],))
    samples = np.full((grid.tau.size, 6), np.nan)
    peaks = np.zeros(4)
    status = torque_exponential_solve(
        prm, eta + case["delta"] ** 2 * m.m_t, np.sqrt(w2), pa, m.tip @ phi,
        m.root_moment @ phi, grid.nodes, grid.save_rows, dt, scenes.DIVERGENCE_BOUND,
        samples, peaks, torque_exponential.ANCHOR_EVERY,
    )  # fmt: skip
    return int(status), peaks[0]


def test_step_check_refuses_exactly_the_growing_steps():
    """Light hub: the step check refuses dt = 0.125 and that run does blow up; it accepts
    0.05, where the strong coupling costs accuracy (measured 2.7e-4 against RK4 at dt =
    5e-4), which falls at fourth order (1.3e-6 at 0.0125)."""
    case = {**LIGHT_HUB, "N": 4, "save_dt": 0.125, "t_end": 100.0}
    with pytest.raises(StabilityError, match="light hub"):
        simulate("torque", {**case, "integrator": "exponential", "dt": 0.125})
    status, _ = _bare_run(case, 0.125)
    assert status != 0
    ref = tip(simulate("torque", {**case, "integrator": "rk4", "dt": 0.0005}))
    errors = []
    for dt in (0.05, 0.0125):
        ok = simulate("torque", {**case, "integrator": "exponential", "dt": dt})
        assert ok["status"] == 0
        errors.append(np.abs(tip(ok) - ref).max() / np.abs(ref).max())
    assert errors[0] < 5e-4
    assert errors[1] < 4e-6


def test_heavy_hub_has_a_neutral_step():
    m = modal.galerkin(MID["alpha"], MID["beta"], 12)
    w2, _, pa = modal_decoupling(m.M, m.K0, m.a)
    prm = np.zeros(N_PARAMS)
    prm[P_DELTA] = MID["delta"]
    prm[P_JEFF] = torque_scene.j_eff(m, MID["eta_h"], MID["eta_1"], MID["delta"])
    j0 = MID["eta_h"] + MID["eta_1"] + MID["delta"] ** 2 * m.m_t
    rho = torque_exponential.spectral_radius(0.05, np.sqrt(w2), pa, prm, j0)
    assert abs(rho - 1.0) < 1e-6


def test_weak_coupling_bound_holds_where_it_skips_the_eigenvalues():
    """Where ``check_step`` trusts the bound RATE_FACTOR G^2 instead of the eigenvalues,
    the eigenvalues agree: random rods and hubs with G <= COUPLING_SKIP (not those the
    bound was measured on)."""
    rng = np.random.default_rng(2027)
    checked = 0
    while checked < 40:
        n = int(rng.choice([2, 4, 8, 16]))
        alpha, beta = float(rng.choice([0.0, 0.5, 5.0])), float(rng.uniform(0.05, 1.0))
        delta, eta = float(rng.uniform(0.0, 0.5)), float(10 ** rng.uniform(-1, 1.5))
        h = float(10 ** rng.uniform(-2.5, 0))
        m = modal.galerkin(alpha, beta, n)
        w2, _, pa = modal_decoupling(m.M, m.K0, m.a)
        omega = np.sqrt(w2)
        prm = np.zeros(N_PARAMS)
        prm[P_DELTA], prm[P_JEFF] = delta, torque_scene.j_eff(m, eta, 0.0, delta)
        g = torque_exponential.coupling_strength(h, omega, pa, delta, prm[P_JEFF])
        if g > torque_exponential.COUPLING_SKIP:
            continue
        rho = torque_exponential.spectral_radius(h, omega, pa, prm, eta + delta**2 * m.m_t)
        assert rho - 1.0 <= torque_exponential.RATE_FACTOR * g**2 + 1e-12, (n, alpha, delta, h)
        checked += 1


def test_stable_at_any_n_is_a_bound_of_every_n():
    """Where ``stable_at_any_n`` clears a step without modes, the coupling G of every N is
    within its bound delta^2 m_t / eta and the full check passes at every N; and the
    prepared J_eff (from the modes) is ``scenes.torque_j_eff`` (a solve) to round-off."""
    rng = np.random.default_rng(2031)
    cleared = 0
    for _ in range(60):
        alpha, beta = float(rng.choice([0.0, 0.5, 5.0, 20.0])), float(rng.uniform(0.05, 1.0))
        delta, eta = float(rng.uniform(0.0, 0.5)), float(10 ** rng.uniform(-1, 1.5))
        h, n_steps = float(10 ** rng.uniform(-2.5, -0.5)), int(rng.integers(100, 5000))
        prm = np.zeros(N_PARAMS)
        prm[P_AMP], prm[P_T], prm[P_DELTA] = float(rng.uniform(-3, 3)), 10.0, delta
        m_t = modal.galerkin(alpha, beta, 2).m_t
        bound = torque_exponential.coupling_bound(delta, eta, m_t)
        ok = torque_exponential.stable_at_any_n(h, n_steps, prm[P_AMP], 10.0, eta, bound)
        for n in (2, 8, 32):
            m = modal.galerkin(alpha, beta, n)
            inputs = {"E0": prm[P_AMP], "T": 10.0, "delta": delta, "eta_h": eta, "eta_1": 0.0}
            prep = torque_exponential.prepare(inputs, m)
            j_eff = torque_scene.j_eff(m, eta, 0.0, delta)
            assert prep.prm[P_JEFF] == pytest.approx(j_eff, rel=1e-12)
            g = torque_exponential.coupling_strength(h, prep.omega, prep.pa, delta, j_eff)
            assert g <= delta**2 * m_t / eta * (1.0 + 1e-12)
            if ok:
                torque_exponential.check_growth(h, n_steps, prep.omega, prep.pa, prep.prm, prep.j0)
        cleared += ok
    assert 10 <= cleared <= 50  # (both outcomes drawn)


def _is_rank_one(m: modal.RodModel) -> bool:
    """Whether the exponential method takes the model's modes from the secular equation."""
    out = np.empty((m.n + 4, m.n))
    tol = torque_exponential.RANK_ONE_TOL
    return bool(rank_one_basis(m.M, m.K0, m.a, m.tip, m.root_moment, tol, out))


def test_galerkin_modes_by_the_secular_equation_are_the_dense_ones():
    """The exponential method's modes of a Galerkin rod (rank-one mass: the secular
    equation) are Cholesky and eigh's to round-off; a mass matrix off that form, or Liu's
    model, is still decomposed (the dense path is the fallback, not a guess)."""
    for alpha, beta, n in ((0.4, 0.75, 25), (0.0, 0.5, 8), (20.0, 1.0, 12), (3.0, 0.2, 40)):
        m = modal.galerkin(alpha, beta, n)
        assert _is_rank_one(m)
        omega, phi, pa, rows = torque_exponential.rod_modes(m)
        w2, _, pa_dense = modal_decoupling(m.M, m.K0, m.a)
        assert np.allclose(omega**2, w2, rtol=1e-12, atol=0.0)
        assert np.abs(phi.T @ m.M @ phi - np.eye(n)).max() < 1e-13
        assert np.allclose(np.abs(pa), np.abs(pa_dense), rtol=0.0, atol=1e-10)
        assert np.allclose(pa, phi.T @ m.a, rtol=0.0, atol=1e-13)  # (the kernel's sums)
        assert np.allclose(rows, np.stack([m.tip, m.root_moment]) @ phi, rtol=0.0, atol=1e-9)
    m = modal.galerkin(0.4, 0.75, 5)
    mass = m.M.copy()
    mass[0, 1] = mass[1, 0] = mass[0, 1] + 1e-6
    bent = modal.RodModel(M=mass, K0=m.K0, a=m.a, m_t=m.m_t, tip=m.tip, root_moment=m.root_moment)
    assert not _is_rank_one(bent)
    omega, phi, _, rows = torque_exponential.rod_modes(bent)
    assert np.abs(phi.T @ mass @ phi - np.eye(5)).max() < 1e-13
    assert np.allclose(rows, np.stack([m.tip, m.root_moment]) @ phi, rtol=0.0, atol=1e-12)


def test_light_hub_past_the_critical_speed():
    """``studies/hard/light_hub.toml``: a step that diverges (0.01) is refused before the
    run; at 0.001 the method is within 5e-4 of RK4 at 5e-4 (RK4 at the study's own 0.002
    is 1.2e-2 off)."""
    case = {
        "alpha": 0.5, "beta": 1.0, "delta": 0.05, "eta_h": 0.01, "eta_1": 0.01**2 / 8,
        "E0": 0.05, "T": 40.0, "t_end": 60.0, "save_dt": 0.01, "N": 4, "model": "galerkin",
    }  # fmt: skip
    with pytest.raises(StabilityError, match="rad per step"):
        simulate("torque", {**case, "integrator": "exponential", "dt": 0.01})
    ref = tip(simulate("torque", {**case, "integrator": "rk4", "dt": 0.0005}))
    out = simulate("torque", {**case, "integrator": "exponential", "dt": 0.001})
    assert out["status"] in (0, 4)  # (the tip leaves the linear range near gamma = omega_1)
    assert np.abs(tip(out) - ref).max() / np.abs(ref).max() < 5e-4


STUDY = """\
[study]
name = "exp"
scene = "torque"

[system]
alpha = 0.5
beta = 1.0
delta = 0.05
eta_h = 20.0
N = 12

[torque]
E0 = 1.0
T = 10.0

[time]
t_end = 12.0
dt = 0.05
integrator = "exponential"
save_dt = 0.05

[sweep]
eta_h = {eta_h}
"""


def test_study_by_the_exponential_method(tmp_path, capsys):
    """A sweep runs through the CLI; each case is what ``scenes.simulate`` gives alone."""
    path = tmp_path / "exp.toml"
    path.write_text(STUDY.format(eta_h="[5.0, 20.0]"))
    output = tmp_path / "exp.nc"
    code = cli.main([str(path), "--output", str(output), "--workers", "1", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with xr.open_dataset(output) as ds:
        assert ds.attrs["integrator"] == "exponential" and (ds.status == 0).all()
        one = simulate(
            "torque",
            {**MID, "alpha": 0.5, "beta": 1.0, "delta": 0.05, "eta_h": 5.0, "N": 12, "E0": 1.0,
             "T": 10.0, "t_end": 12.0, "eta_1": 0.0, "dt": 0.05, "integrator": "exponential"},
        )  # fmt: skip
        assert np.array_equal(ds.tip_w.sel(eta_h=5.0).values, one["tip_w"])


def test_study_with_a_growing_step_is_refused_before_it_runs(tmp_path, capsys):
    path = tmp_path / "exp.toml"
    path.write_text(STUDY.format(eta_h="[0.001, 20.0]"))
    output = tmp_path / "exp.nc"
    code = cli.main([str(path), "--output", str(output), "--workers", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and not output.exists()
    assert err.count("\n") == 1 and "time.dt = 0.05" in err and "eta_h = 0.001" in err
