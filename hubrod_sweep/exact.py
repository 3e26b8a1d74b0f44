"""Exact frequencies of the rod with a point mass: references for the Galerkin model.

Tip mass (beta = 1), MODEL.md: 1 + cos l cosh l + alpha l (cos l sinh l - sin l cosh l) = 0,
omega = l^2. Divided by cosh l so that it stays finite at any l.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

# Points per unit of lambda when scanning for sign changes (roots are ~pi apart).
SCAN_DENSITY = 64


def tip_mass_characteristic(lam: float | np.ndarray, alpha: float) -> np.ndarray:
    """(1 + cos cosh + alpha l (cos sinh - sin cosh)) / cosh, overflow-free."""
    lam = np.asarray(lam, dtype=float)
    return (
        1.0 / np.cosh(lam) + np.cos(lam) + alpha * lam * (np.cos(lam) * np.tanh(lam) - np.sin(lam))
    )


def tip_mass_frequencies(alpha: float, count: int) -> np.ndarray:
    """The first ``count`` exact frequencies omega = lambda^2 of a cantilever with tip mass.

    Parameters
    ----------
    alpha : float
        Mass ratio m / (rho A L), >= 0.
    count : int

    Returns
    -------
    omega : ndarray, shape (count,)
    """
    hi = (count + 1) * np.pi
    grid = np.linspace(1e-6, hi, int(hi * SCAN_DENSITY))
    f = tip_mass_characteristic(grid, alpha)
    idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0][:count]
    lam = [brentq(tip_mass_characteristic, grid[i], grid[i + 1], args=(alpha,), xtol=1e-15,
                  rtol=4 * np.finfo(float).eps) for i in idx]  # fmt: skip
    if len(lam) < count:
        raise RuntimeError("fewer roots than asked for in the scanned range")
    return np.array(lam) ** 2
