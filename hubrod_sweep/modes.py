"""Frequencies at steady rotation (eqs. 29-31): an eigenproblem, no time stepping.

M x'' + 2 gamma G x' + (K0 - gamma^2 M) x = 0, x = (c, e), G = [[0, -M], [M, 0]].
Its state-space eigenvalues are +-i mu; for the isotropic rod the mu are exactly
|omega_k - gamma| and omega_k + gamma (MODEL.md), which the tests use as the check.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor

from hubrod_sweep.modal import RodModel


def state_matrix(model: RodModel, gamma: float) -> np.ndarray:
    """First-order form y' = S y of eq. (29), y = (x, x'), in M-orthonormal coordinates.

    With M = L L^T and x = L^-T z the mass matrix becomes I, G becomes [[0, -I], [I, 0]],
    and the stiffness K = L^-1 K0 L^-T - gamma^2 I stays symmetric.

    Returns
    -------
    S : ndarray, shape (4N, 4N)
    """
    n = model.n
    chol = cho_factor(model.M, lower=True)
    L = np.tril(chol[0])
    Linv = np.linalg.inv(L)  # tiny and well-conditioned (M = I + rank one)
    K = Linv @ model.K0 @ Linv.T
    K = 0.5 * (K + K.T) - gamma**2 * np.eye(n)
    zero = np.zeros((n, n))
    eye = np.eye(n)
    stiff = np.block([[K, zero], [zero, K]])
    gyro = np.block([[zero, -eye], [eye, zero]])
    return np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [-stiff, -2.0 * gamma * gyro]])


def rotating_frequencies(model: RodModel, gamma: float) -> np.ndarray:
    """All 2N rotating-frame frequencies mu >= 0 at speed ``gamma``, ascending.

    Returns
    -------
    mu : ndarray, shape (2N,)
    """
    lam = np.linalg.eigvals(state_matrix(model, gamma))  # LAPACK geev, balanced
    mu = np.sort(np.abs(lam.imag))
    return mu[1::2]  # each mu appears as the pair +-i mu


def rest_frequencies(model: RodModel) -> np.ndarray:
    """omega_k, square roots of the eigenvalues of (K0, M), ascending. Shape (N,)."""
    return model.frequencies()


def steady_deflection(model: RodModel, gamma: float, delta: float) -> np.ndarray:
    """Steady centrifugal deflection c solving (K0 - gamma^2 M) c = gamma^2 delta a."""
    K = model.K0 - gamma**2 * model.M
    return np.linalg.solve(K, gamma**2 * delta * model.a)


__all__ = ["rest_frequencies", "rotating_frequencies", "state_matrix", "steady_deflection"]
