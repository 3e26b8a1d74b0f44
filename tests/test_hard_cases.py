"""Hard corners of the design space: heavy masses, resonance, many modes, a light hub,
long runs and degenerate limits. Each check compares with an independent solution or an
invariant; the matching studies live in ``studies/hard/``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from tests.test_prescribed import fixed_axes_reference, rel_linf
from tests.test_torque import momentum_and_energy

TAU = np.arange(0, 1201) * 0.05
W1 = modal.galerkin(0.1, 1.0, 4).frequencies()[0]  # first frequency of the Fig. 5 rod


@pytest.mark.parametrize(
    "update",
    [
        {"alpha": 19.65, "delta": 0.333},  # Table 1 of the paper
        {"alpha": 100.0},
        {"gamma0": 0.99 * W1},  # within 1 % of the first frequency
        {"gamma0": 1.5 * W1},  # supercritical
    ],
    ids=["table1", "alpha100", "resonance", "supercritical"],
)
def test_hard_prescribed_cases_match_fixed_axes_solution(fig05, update):
    fig05.update(update, dt=0.0025)
    ref_v, ref_w = fixed_axes_reference(fig05, TAU)
    out = simulate("prescribed", fig05)
    assert np.all(np.isfinite(out["tip_v"]))
    assert rel_linf(out["tip_v"], ref_v) < 1e-8
    assert rel_linf(out["tip_w"], ref_w) < 1e-8
    # beyond the linear model's range the numbers are kept but flagged
    big = max(out["tip_v_max"], out["tip_w_max"]) > scenes.LINEAR_BOUND
    assert out["status"] == (status.LINEAR_LIMIT if big else status.OK)


def test_many_modes_newmark_runs_where_rk4_is_refused(fig05):
    fig05.update(N=40, dt=0.01)
    with pytest.raises(StabilityError):
        simulate("prescribed", fig05)
    out40 = simulate("prescribed", {**fig05, "integrator": "newmark"})
    out20 = simulate("prescribed", {**fig05, "N": 20, "integrator": "newmark"})
    assert out40["status"] == status.OK
    # spatial convergence: 20 more modes change the tip response very little
    assert rel_linf(out40["tip_v"], out20["tip_v"]) < 1e-4


def test_many_modes_matrices_n60_stay_well_conditioned():
    m = modal.galerkin(2.0, 0.7, 60)
    w = m.frequencies()
    lam = modal.roots(60)
    # the highest Galerkin frequencies stay near lambda_i^2 (the mass barely moves them)
    assert w[-1] == pytest.approx(lam[-1] ** 2, rel=1e-2)
    assert np.all(np.diff(w) > 0)


def test_light_hub_through_the_critical_speed(fig08):
    """eta_H = 0.01: the torque drives the hub from rest past gamma = omega_1 and beyond."""
    fig08.update(eta_h=0.01, E0=0.05, dt=0.002, t_end=60.0, save_dt=0.01)
    m = modal.galerkin(fig08["alpha"], fig08["beta"], fig08["N"])
    out = simulate("torque", fig08, full_state=True)
    assert out["gamma"].max() > 2 * m.frequencies()[0]
    assert np.all(np.isfinite(out["state"]))
    p, energy = momentum_and_energy(out["state"], m, fig08)
    tau, T, E0 = out["tau"], fig08["T"], fig08["E0"]
    impulse = np.where(tau < T, E0 * T / (2 * math.pi) * (1 - np.cos(2 * math.pi * tau / T)), 0)
    assert np.abs(p - impulse).max() / np.abs(impulse).max() < 1e-7
    off = tau >= 45.0
    assert np.ptp(energy[off]) / energy[off].mean() < 1e-6
    # large deflections on the way: flagged, not hidden
    assert out["status"] == status.LINEAR_LIMIT


def test_long_run_energy_drift(fig08):
    """tau = 1e4 with the torque off after 40: Newmark's energy stays bounded, RK4's decays
    slowly (its stability function damps the faster modes)."""
    m = modal.galerkin(fig08["alpha"], fig08["beta"], fig08["N"])
    drift = {}
    for method, dt in (("rk4", 0.005), ("newmark", 0.05)):
        run = {**fig08, "integrator": method, "dt": dt, "t_end": 1e4, "save_dt": 1.0}
        out = simulate("torque", run, full_state=True)
        assert out["status"] == status.OK
        _, energy = momentum_and_energy(out["state"], m, run)
        off = out["tau"] >= 45.0
        drift[method] = np.ptp(energy[off]) / energy[off].mean()
    # measured: rk4 7.7e-7 (monotone decay), newmark 3.7e-10 (oscillating, bounded)
    assert drift["newmark"] < 1e-8
    assert drift["rk4"] < 1e-5


def test_mass_at_the_clamp_has_no_effect(fig05):
    with_mass = simulate("prescribed", {**fig05, "alpha": 5.0, "beta": 0.0})
    without = simulate("prescribed", {**fig05, "alpha": 0.0})
    assert rel_linf(with_mass["tip_v"], without["tip_v"]) < 1e-12


def test_zero_mass_all_scenes(fig05, fig08):
    assert simulate("prescribed", {**fig05, "alpha": 0.0})["status"] == status.OK
    assert simulate("torque", {**fig08, "alpha": 0.0})["status"] == status.OK
    out = simulate("modes", {"alpha": 0.0, "beta": 1.0, "N": 8, "gamma": 0.0, "count": 2})
    assert out["frequency"][0] == pytest.approx(modal.roots(1)[0] ** 2, rel=1e-12)


@pytest.mark.parametrize("method", ["rk4", "newmark"])
def test_zero_eccentricity_torque_scene_leaves_the_rod_straight(fig08, method):
    out = simulate("torque", {**fig08, "delta": 0.0, "integrator": method})
    assert np.all(out["tip_v"] == 0.0) and np.all(out["tip_w"] == 0.0)
    assert out["gamma"].max() > 0.5  # while the hub does spin
