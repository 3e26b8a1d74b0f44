"""Mode shapes and Galerkin matrices against quadrature and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from hubrod_sweep.model import rod as modal

# Published roots of cos(l) cosh(l) + 1 = 0 (docs/model.md, "Reference values"), 8 digits.
PUBLISHED_ROOTS = [1.8751041, 4.6940911, 7.8547574, 10.9955407]


def composite_gauss(panels: int = 40, points: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre rule on [0, 1]: exact far beyond lambda_60 ~ 187."""
    x, w = leggauss(points)
    edges = np.linspace(0.0, 1.0, panels + 1)
    h = np.diff(edges)
    xs = (edges[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).ravel()
    ws = (0.5 * h[:, None] * w[None, :]).ravel()
    return xs, ws


def test_roots_match_published_values_and_asymptote():
    lam = modal.roots(60)
    np.testing.assert_allclose(lam[:4], PUBLISHED_ROOTS, atol=1e-7)
    # the scaled characteristic cos + 1/cosh vanishes to round-off (eps * lambda)
    assert np.all(np.abs(np.cos(lam) + 1.0 / np.cosh(lam)) < 4e-16 * lam)
    np.testing.assert_allclose(lam[10:], (np.arange(11, 61) - 0.5) * np.pi, rtol=1e-12)


def test_tabulated_roots_are_those_the_solver_finds():
    """The first roots come from a table (a run imports no scipy); beyond it they are solved
    for, and the solved ones agree with the table bit for bit."""
    n = len(modal.TABULATED_ROOTS)
    solved = modal.roots(n + 2)  # (every one of them solved for)
    assert tuple(modal.roots(n)) == modal.TABULATED_ROOTS == tuple(solved[:n])
    assert solved[-1] == pytest.approx((n + 1.5) * np.pi, rel=1e-15)


def test_orthonormality_and_stiffness_identity_n60():
    n = 60
    xs, ws = composite_gauss()
    phi = modal.shapes(xs, n)
    phi2 = modal.shapes(xs, n, derivative=2)
    lam4 = modal.roots(n) ** 4
    gram = (phi * ws) @ phi.T
    stiff = (phi2 * ws) @ phi2.T
    assert np.abs(gram - np.eye(n)).max() < 1e-12
    # relative to lambda_i^4 (the identity int phi_i'' phi_j'' = lambda_i^4 delta_ij)
    assert np.abs(stiff / np.sqrt(np.outer(lam4, lam4)) - np.eye(n)).max() < 1e-12


def test_tip_values_alternate():
    n = 60
    np.testing.assert_allclose(
        modal.shapes(1.0, n), 2.0 * (-1.0) ** np.arange(1, n + 1), atol=1e-12
    )


def test_clamp_conditions_and_free_end():
    n = 30
    assert np.abs(modal.shapes(0.0, n)).max() < 1e-12
    assert np.abs(modal.shapes(0.0, n, derivative=1) / modal.roots(n)).max() < 1e-12
    # free end: phi''(1) = phi'''(1) = 0, relative to lambda^2, lambda^3
    lam = modal.roots(n)
    assert np.abs(modal.shapes(1.0, n, derivative=2) / lam**2).max() < 1e-10
    assert np.abs(modal.shapes(1.0, n, derivative=3) / lam**3).max() < 1e-10


def test_fourth_derivative_is_lambda4_phi():
    xs = np.linspace(0.0, 1.0, 101)
    n = 20
    lam = modal.roots(n)
    d4 = modal.shapes(xs, n, derivative=4)
    np.testing.assert_allclose(d4 / lam[:, None] ** 4, modal.shapes(xs, n), atol=1e-11)


def test_derivatives_match_finite_differences():
    n, x, h = 6, 0.37, 1e-5
    for k in range(4):
        fd = (modal.shapes(x + h, n, k) - modal.shapes(x - h, n, k)) / (2 * h)
        np.testing.assert_allclose(modal.shapes(x, n, k + 1), fd, rtol=1e-6)


def test_integrals_closed_form_against_quadrature():
    xs, ws = composite_gauss()
    np.testing.assert_allclose(modal.shapes(xs, 60) @ ws, modal.integrals(60), atol=1e-13)


@pytest.mark.parametrize("alpha, beta", [(0.0, 1.0), (0.1, 1.0), (2.0, 0.3), (5.0, 0.0)])
def test_galerkin_matrices(alpha, beta):
    n = 8
    m = modal.galerkin(alpha, beta, n)
    phi_b = modal.shapes(beta, n)
    np.testing.assert_allclose(m.M, np.eye(n) + alpha * np.outer(phi_b, phi_b), atol=1e-15)
    np.testing.assert_allclose(np.diag(m.K0), modal.roots(n) ** 4)
    np.testing.assert_allclose(m.a, modal.integrals(n) + alpha * phi_b, atol=1e-15)
    assert m.m_t == 1.0 + alpha
    # a^T M^-1 a is the mass the modes capture: never more than the total (Cauchy-Schwarz)
    _, b = m.derived()
    assert m.a @ b <= m.m_t + 1e-12


def test_mass_at_clamp_has_no_effect():
    np.testing.assert_allclose(modal.galerkin(3.0, 0.0, 6).M, np.eye(6), atol=1e-20)


def test_eta_1_of_circular_rod():
    assert modal.eta_1_from_d_over_l(0.01) == pytest.approx(1.25e-5)


def test_liu_model_frequency():
    # massless cantilever with tip mass: omega = sqrt(3 / alpha) (docs/model.md: 5.4772 at 0.1)
    assert modal.liu(0.1).frequencies()[0] == pytest.approx(5.4772, abs=1e-4)
