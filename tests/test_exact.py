"""The exact two-segment frequency equation, and the Galerkin model against it at any beta."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import exact
from hubrod_sweep.model import rod as modal


def test_reduces_to_tip_mass_equation_as_beta_tends_to_one():
    near = exact.point_mass_frequencies(0.7, 1.0 - 1e-9, 3)
    np.testing.assert_allclose(near, exact.tip_mass_frequencies(0.7, 3), rtol=1e-8)


@pytest.mark.parametrize("beta", [0.2, 0.5, 0.9])
def test_massless_point_gives_the_bare_cantilever(beta):
    # a vanishing mass at any station: the roots of cos cosh + 1 = 0
    w = exact.point_mass_frequencies(1e-12, beta, 4)
    np.testing.assert_allclose(np.sqrt(w), modal.roots(4), rtol=1e-10)


def test_mass_at_a_node_of_a_mode_leaves_that_mode_alone():
    # phi_2 vanishes at an interior node xi_0: a mass there keeps omega_2 = lambda_2^2 exactly
    xs = np.linspace(0.5, 0.95, 20001)
    phi2 = modal.shapes(xs, 2)[1]
    i = np.nonzero(np.sign(phi2[:-1]) != np.sign(phi2[1:]))[0][0]
    from scipy.optimize import brentq

    node = brentq(lambda x: modal.shapes(x, 2)[1], xs[i], xs[i + 1], xtol=1e-15)
    w = exact.point_mass_frequencies(3.0, node, 3)
    assert np.any(np.abs(w - modal.roots(2)[1] ** 2) < 1e-9 * w)


@pytest.mark.parametrize("alpha", [0.1, 1.0, 2.0])
@pytest.mark.parametrize("beta", [0.1, 0.35, 0.6, 0.85, 1.0])
def test_galerkin_converges_to_exact_at_every_beta(alpha, beta):
    w_exact = exact.point_mass_frequencies(alpha, beta, 2)
    w60 = modal.galerkin(alpha, beta, 60).frequencies()[:2]
    rel = (w60 - w_exact) / w_exact
    assert np.all(rel > -1e-12)  # Rayleigh-Ritz bound from above
    assert rel[0] < 1e-7


@pytest.mark.parametrize("beta", [0.5, 1.0])
def test_galerkin_slope_about_minus_three(beta):
    ns = np.array([10, 20, 40])
    w_exact = exact.point_mass_frequencies(1.0, beta, 1)[0]
    err = [modal.galerkin(1.0, beta, int(n)).frequencies()[0] / w_exact - 1 for n in ns]
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert -3.5 < slope < -2.5


def test_modes_scene_exact_model():
    inputs = {"alpha": 0.1, "beta": 1.0, "N": 4, "gamma": 0.5, "count": 4, "model": "exact"}
    out = simulate("modes", inputs)
    w = exact.tip_mass_frequencies(0.1, 2)
    np.testing.assert_allclose(out["frequency"], [w[0] - 0.5, w[0] + 0.5, w[1] - 0.5, w[1] + 0.5])
    galerkin = simulate("modes", {**inputs, "model": "galerkin", "N": 30})
    np.testing.assert_allclose(galerkin["frequency"], out["frequency"], rtol=1e-5)
