"""Frequencies: Galerkin against the exact tip-mass equation; rotating-frame structure."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import exact
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import modes

# Exact values quoted in docs/model.md ("Reference values") (tip mass, beta = 1).
QUOTED = {0.0: (3.5160153, 22.034492), 0.1: (2.9678384, 19.355801), 1.0: (1.5572979, None)}


@pytest.mark.parametrize("alpha", sorted(QUOTED))
def test_exact_equation_reproduces_quoted_values(alpha):
    w = exact.tip_mass_frequencies(alpha, 2)
    first, second = QUOTED[alpha]
    assert w[0] == pytest.approx(first, abs=2e-7)
    if second is not None:
        assert w[1] == pytest.approx(second, abs=2e-6)


@pytest.mark.parametrize("alpha", [0.0, 0.1, 1.0, 2.0])
def test_galerkin_n30_against_exact(alpha):
    w_exact = exact.tip_mass_frequencies(alpha, 2)
    w = modal.galerkin(alpha, 1.0, 30).frequencies()
    rel = (w[:2] - w_exact) / w_exact
    assert abs(rel[0]) < 1e-6
    assert abs(rel[1]) < 1e-5
    # Rayleigh-Ritz: the Galerkin value converges from above
    assert np.all(rel > -1e-13)


@pytest.mark.parametrize("alpha", [0.1, 1.0, 2.0])
def test_galerkin_convergence_slope_is_minus_three(alpha):
    ns = np.array([8, 16, 32])
    w_exact = exact.tip_mass_frequencies(alpha, 1)[0]
    err = [modal.galerkin(alpha, 1.0, int(n)).frequencies()[0] / w_exact - 1.0 for n in ns]
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert slope == pytest.approx(-3.0, abs=0.1)


@pytest.mark.parametrize("n", [4, 8, 30])
def test_paper_first_frequency(n):
    # Fig. 10 of the paper: 2.9678 for alpha = 0.1, beta = 1, gamma = 0
    # (N = 4 gives 2.96792: within 1.5 units of the paper's last digit; N >= 8 rounds to it)
    out = simulate("modes", {"alpha": 0.1, "beta": 1.0, "N": n, "gamma": 0.0, "count": 4})
    assert abs(out["frequency"][0] - 2.9678) < 1.5e-4
    assert out["omega"][0] == pytest.approx(out["frequency"][0], abs=1e-10)
    if n >= 8:
        assert round(out["frequency"][0], 4) == 2.9678


@pytest.mark.parametrize("gamma", [0.0, 0.3, 1.7, 2.5])
def test_spacing_two_gamma_below_first_frequency(gamma):
    m = modal.galerkin(0.1, 1.0, 4)
    mu = modes.rotating_frequencies(m, gamma)
    omega = modes.rest_frequencies(m)
    assert gamma < omega[0]
    np.testing.assert_allclose(mu[1::2] - mu[0::2], 2.0 * gamma, atol=1e-10)
    # the exact structure: mu = |omega_k - gamma| and omega_k + gamma
    np.testing.assert_allclose(np.sort(np.r_[abs(omega - gamma), omega + gamma]), mu, atol=1e-10)


def test_first_frequency_vanishes_at_buckling_speed():
    m = modal.galerkin(0.1, 1.0, 6)
    w1 = modes.rest_frequencies(m)[0]
    assert modes.rotating_frequencies(m, w1)[0] == pytest.approx(0.0, abs=1e-6)
    # and it falls linearly towards it: mu_1 = omega_1 - gamma
    for g in (0.9 * w1, 0.99 * w1):
        assert modes.rotating_frequencies(m, g)[0] == pytest.approx(w1 - g, abs=1e-10)


def test_supercritical_frequencies_stay_real():
    m = modal.galerkin(0.1, 1.0, 4)
    w = modes.rest_frequencies(m)
    mu = modes.rotating_frequencies(m, 1.5 * w[0])
    assert mu[0] == pytest.approx(0.5 * w[0], rel=1e-9)


def test_steady_deflection_grows_towards_resonance():
    m = modal.galerkin(0.1, 1.0, 4)
    w1 = modes.rest_frequencies(m)[0]
    tips = [abs(m.tip @ modes.steady_deflection(m, g * w1, 0.1)) for g in (0.5, 0.9, 0.99)]
    assert tips[0] < tips[1] < tips[2]
    assert tips[2] > 10 * tips[1]


@pytest.mark.parametrize("gamma", [0.0, 0.5, 2.9, 10.0, 20.0, 60.0])
def test_branch_labels_follow_each_mode_and_whirl(gamma):
    m = modal.galerkin(0.1, 1.0, 4)
    omega = modes.rest_frequencies(m)
    mu, mode, whirl = modes.labelled_frequencies(m, gamma)
    np.testing.assert_allclose(mu, modes.rotating_frequencies(m, gamma), atol=1e-10)
    expected = np.where(
        whirl == modes.FORWARD, np.abs(omega[mode - 1] - gamma), omega[mode - 1] + gamma
    )
    np.testing.assert_allclose(mu, expected, atol=1e-9)
    # each mode appears once per whirl, also through the crossings at gamma = 10, 20, 60
    for k in range(1, 5):
        assert sorted(whirl[mode == k]) == [modes.BACKWARD, modes.FORWARD]


def test_modes_scene_branch_frequencies_follow_crossings():
    inputs = {"alpha": 0.1, "beta": 1.0, "N": 4, "count": 4, "model": "galerkin"}
    omega = modal.galerkin(0.1, 1.0, 4).frequencies()
    for gamma in (0.0, 1.0, 10.0, 20.0):  # past gamma = 10 the sorted order mixes modes 1, 2
        out = simulate("modes", {**inputs, "gamma": gamma})
        b = out["branch_frequency"]
        np.testing.assert_allclose(b[:, 0], np.abs(omega - gamma), atol=1e-9)
        np.testing.assert_allclose(b[:, 1], omega + gamma, atol=1e-9)
    exact_out = simulate("modes", {**inputs, "model": "exact", "gamma": 1.0})
    np.testing.assert_allclose(
        exact_out["branch_frequency"][:, 1] - 2.0, exact_out["branch_frequency"][:, 0], rtol=1e-12
    )
