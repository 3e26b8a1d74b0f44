"""The largest modulus of a complex cubic Hermite on [0, 1] (``modal.modulus_peak``), against
dense sampling refined by a bounded scalar search, and its skip bound."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from hubrod_sweep.kernels.modal.modulus_peak import bound_squared, modulus_peak

U = np.linspace(0.0, 1.0, 2001)
# Hermite basis on U: value at 0, slope at 0, value at 1, slope at 1
BASIS = np.stack([2 * U**3 - 3 * U**2 + 1, U**3 - 2 * U**2 + U, -2 * U**3 + 3 * U**2, U**3 - U**2])


def reference_peak(z0, m0, z1, m1) -> float:
    """max |p| by sampling 2001 points and refining each local maximum of the samples."""
    coef = np.array([z0, m0, z1, m1])

    def modulus(u):
        b = np.array(
            [2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2]
        )
        return abs(b @ coef)

    values = np.abs(coef @ BASIS)
    best = float(values.max())
    rises = (values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])
    # each sampled local maximum, and the first and last intervals (a peak just inside an end)
    for lo, hi in [(U[i - 1], U[i + 1]) for i in np.flatnonzero(rises) + 1] + [
        (U[0], U[1]), (U[-2], U[-1])
    ]:  # fmt: skip
        found = minimize_scalar(
            lambda u: -modulus(u), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
        )
        best = max(best, -found.fun)
    return best


def random_cubic(rng):
    scale = rng.choice([0.01, 0.3, 1.0, 4.0])  # slopes from gentle to looping
    z0, z1 = rng.normal(size=2) + 1j * rng.normal(size=2)
    m0, m1 = scale * (rng.normal(size=2) + 1j * rng.normal(size=2))
    return z0, m0, z1, m1


def test_modulus_peak_matches_a_refined_dense_search():
    rng = np.random.default_rng(7)
    for _ in range(120):
        z0, m0, z1, m1 = random_cubic(rng)
        args = (z0.real, z0.imag, z1.real, z1.imag, m0.real, m0.imag, m1.real, m1.imag)
        got = modulus_peak(0.0, *args)
        assert got == pytest.approx(reference_peak(z0, m0, z1, m1), rel=1e-12, abs=0.0)
        # the Bernstein coefficients bound |p|^2; a peak already above them is returned as it is
        assert got**2 <= bound_squared(*args) * (1 + 1e-15)
        above = 1.01 * np.sqrt(bound_squared(*args))
        assert modulus_peak(above, *args) == above


def test_a_peak_inside_the_step():
    # Re p = 4 u (1 - u) (slopes 4 and -4, ends 0), Im p = 1/2: largest |p| = sqrt(5)/2 at
    # u = 1/2, above both ends; and the same turned by any angle
    for turn in (1.0, np.exp(0.7j), -1j):
        z0 = z1 = 0.5j * turn
        m0, m1 = 4.0 * turn, -4.0 * turn
        args = (z0.real, z0.imag, z1.real, z1.imag, m0.real, m0.imag, m1.real, m1.imag)
        assert modulus_peak(0.0, *args) == pytest.approx(np.sqrt(5.0) / 2, rel=1e-14)
        assert modulus_peak(0.6, *args) == pytest.approx(np.sqrt(5.0) / 2, rel=1e-14)
