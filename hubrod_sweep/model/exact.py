"""Exact frequencies of the rod with a point mass: references for the Galerkin model.

Tip mass (beta = 1), docs/model.md ("Exact frequencies and Liu's model"): 1 + cos l cosh l + alpha l
(cos l sinh l - sin l cosh l) = 0, omega = l^2. Divided by cosh l so that it stays finite at any l.
"""

from __future__ import annotations

import numpy as np

# Points per unit of lambda when scanning for sign changes (roots are ~pi apart).
SCAN_DENSITY = 64


def tip_mass_characteristic(lam: float | np.ndarray, alpha: float) -> np.ndarray:
    """(1 + cos cosh + alpha l (cos sinh - sin cosh)) / cosh, overflow-free."""
    lam = np.asarray(lam, dtype=float)
    return (
        1.0 / np.cosh(lam) + np.cos(lam) + alpha * lam * (np.cos(lam) * np.tanh(lam) - np.sin(lam))
    )


def tip_mass_frequencies(alpha: float, count: int) -> np.ndarray:
    """The first ``count`` exact frequencies omega = lambda^2, shape (count,), of a cantilever
    with tip mass ratio ``alpha`` = m / (rho A L) >= 0.
    """
    hi = (count + 1) * np.pi
    grid = np.linspace(1e-6, hi, int(hi * SCAN_DENSITY))
    f = tip_mass_characteristic(grid, alpha)
    idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0][:count]
    from scipy.optimize import brentq  # (late: a run of the other scenes never needs it)

    lam = [brentq(tip_mass_characteristic, grid[i], grid[i + 1], args=(alpha,), xtol=1e-15,
                  rtol=4 * np.finfo(float).eps) for i in idx]  # fmt: skip
    if len(lam) < count:
        raise RuntimeError("fewer roots than asked for in the scanned range")
    return np.array(lam) ** 2


def _matching_matrix(lam: float, alpha: float, beta: float) -> np.ndarray:
    """Conditions at the mass of the two-segment rod, columns scaled to stay O(1).

    Segment [0, beta]: A (cos - cosh)(l xi) + B (sin - sinh)(l xi) (clamped at 0).
    Segment [beta, 1]: C (cos + cosh)(l s) + D (sin + sinh)(l s), s = 1 - xi (free at 1).
    Rows: continuity of w, w', w'' at beta and the jump w'''(+) - w'''(-) = alpha l^4 w(beta)
    (the point mass's inertia), each derivative row divided by its power of l. Columns are
    divided by cosh(l beta) and cosh(l (1 - beta)), which leaves the roots unchanged.
    """
    u, s = lam * beta, lam * (1.0 - beta)
    cu, su, chu, thu = np.cos(u) / np.cosh(u), np.sin(u) / np.cosh(u), 1.0, np.tanh(u)
    cs, ss, chs, ths = np.cos(s) / np.cosh(s), np.sin(s) / np.cosh(s), 1.0, np.tanh(s)
    # derivatives d^k/dxi^k / l^k at xi = beta of the four basis functions
    f = np.array([cu - chu, -su - thu, -cu - chu, su - thu])
    g = np.array([su - thu, cu - chu, -su - thu, -cu - chu])
    h = np.array([cs + chs, ss - ths, -cs + chs, -(ss + ths)])
    k = np.array([ss + ths, -(cs + chs), -ss + ths, cs - chs])
    mat = np.empty((4, 4))
    mat[:3, 0], mat[:3, 1], mat[:3, 2], mat[:3, 3] = f[:3], g[:3], -h[:3], -k[:3]
    mat[3] = [-f[3] - alpha * lam * f[0], -g[3] - alpha * lam * g[0], h[3], k[3]]
    return mat


def point_mass_characteristic(lam: float, alpha: float, beta: float) -> float:
    """Determinant whose zeros are the frequencies lambda of the rod with a mass at beta."""
    return float(np.linalg.det(_matching_matrix(lam, alpha, beta)))


def point_mass_frequencies(alpha: float, beta: float, count: int) -> np.ndarray:
    """The first ``count`` exact frequencies omega = lambda^2 of the clamped-free rod with a
    mass ratio ``alpha`` >= 0 at ``beta`` in [0, 1].

    Two uniform segments joined at the mass (dynamic-stiffness style); accurate to
    round-off (~1e-13 relative), the reference for the Galerkin model at any beta.
    """
    if beta == 1.0:
        return tip_mass_frequencies(alpha, count)
    if alpha == 0.0 or beta == 0.0:  # the mass does not move: the bare cantilever
        return tip_mass_frequencies(0.0, count)
    hi = (count + 1) * np.pi
    grid = np.linspace(1e-6, hi, int(hi * SCAN_DENSITY))
    f = np.array([point_mass_characteristic(x, alpha, beta) for x in grid])
    idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0][:count]
    from scipy.optimize import brentq

    lam = [brentq(point_mass_characteristic, grid[i], grid[i + 1], args=(alpha, beta),
                  xtol=1e-15, rtol=4 * np.finfo(float).eps) for i in idx]  # fmt: skip
    if len(lam) < count:
        raise RuntimeError("fewer roots than asked for in the scanned range")
    return np.array(lam) ** 2
