"""Eigen-decompositions of many Galerkin rods in one call (LAPACK through numba).

For each rod, as scipy's generalised symmetric solver does: M = L L^T (Cholesky), the
ordinary symmetric problem of C = L^-1 K0 L^-T, eigenvectors phi = L^-T y. One kernel call
serves a whole chunk without numpy's per-call overhead on small matrices, and each rod's
result depends on its own inputs only (no product across the stack), so the chunking of a
sweep changes no bit.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel


@kernel
def shape_values(xi, lam, sigma, growth, out):
    """Mode shapes phi_i(xi) at many stations, in the overflow-free form of ``modal.shapes``.

    phi = cos(l xi) - sigma sin(l xi) - g e^{l (xi - 1)} - (1 + sigma)/2 e^{-l xi}.

    Parameters
    ----------
    xi : ndarray, shape (m,)
    lam, sigma, growth : ndarray, shape (N,)
        ``modal.mode_constants(N)``.
    out : ndarray, shape (m, N)
        Filled: out[c, i] = phi_i(xi[c]).
    """
    for c in range(xi.shape[0]):
        x = xi[c]
        for i in range(lam.shape[0]):
            lx = lam[i] * x
            out[c, i] = (
                math.cos(lx)
                - sigma[i] * math.sin(lx)
                - growth[i] * math.exp(lam[i] * (x - 1.0))
                - 0.5 * (1.0 + sigma[i]) * math.exp(-lx)
            )


@kernel
def galerkin_bases(alpha, n_modes, u, k0, integrals, rows, omega, phi, phi_a, out_rows):
    """Modes of M = I + alpha u u^T, K0 = diag(k0) for every rod, each with its own N.

    Rod c uses the first n_modes[c] trial functions (the data of mode i do not depend on
    how many there are, so every rod is computed as if alone); the rest of its outputs are
    left as they are (the caller's padding).

    Parameters
    ----------
    alpha : ndarray, shape (m,)
        Mass ratios.
    n_modes : ndarray of int, shape (m,)
        Modes of each rod, at most N.
    u : ndarray, shape (m, N)
        Mode shapes at the mass, phi_i(beta).
    k0 : ndarray, shape (N,)
        lambda_i^4.
    integrals : ndarray, shape (N,)
        int phi_i (a = integrals + alpha u).
    rows : ndarray, shape (n_rows, N)
        Output rows (tip, root moment) in the trial functions.
    omega : ndarray, shape (m, N)
        Filled: natural frequencies, ascending.
    phi : ndarray, shape (m, N, N)
        Filled: M-orthonormal eigenvectors as columns.
    phi_a : ndarray, shape (m, N)
        Filled: phi^T a.
    out_rows : ndarray, shape (m, n_rows, N)
        Filled: rows @ phi.
    """
    m = u.shape[0]
    for c in range(m):
        n = n_modes[c]
        uc = u[c, :n]
        mass = np.eye(n) + alpha[c] * np.outer(uc, uc)
        low = np.linalg.cholesky(mass)
        half = np.linalg.solve(low, np.diag(k0[:n]))  # L^-1 K0
        w2, y = np.linalg.eigh(np.linalg.solve(low, np.ascontiguousarray(half.T)))
        vec = np.linalg.solve(np.ascontiguousarray(low.T), y)
        for j in range(n):
            omega[c, j] = np.sqrt(max(w2[j], 0.0))
            s = 0.0
            for k in range(n):
                phi[c, k, j] = vec[k, j]
                s += vec[k, j] * (integrals[k] + alpha[c] * u[c, k])
            phi_a[c, j] = s
            for r in range(rows.shape[0]):
                t = 0.0
                for k in range(n):
                    t += rows[r, k] * vec[k, j]
                out_rows[c, r, j] = t
