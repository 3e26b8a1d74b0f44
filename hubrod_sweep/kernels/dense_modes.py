"""M-orthonormal modes of any rod model, by Cholesky and eigh (LAPACK through numba).

As scipy's generalised symmetric solver: M = L L^T (Cholesky), the ordinary symmetric
problem of C = L^-1 K0 L^-T, eigenvectors phi = L^-T y. They serve the time-stepped scenes'
preflight and the change of variables of RK4 and the exponential method (in a kernel: on
N = 4 scipy's argument checks cost more than the factorisations).
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel


@kernel
def lower_solve(low, rhs):
    """X with low @ X = rhs, by forward substitution (``low`` lower triangular, (N, N)).

    ``rhs`` has shape (N, m); a new array is returned. (np.linalg.solve would factorise the
    triangle again, with pivoting.)
    """
    n, m = rhs.shape
    x = np.empty((n, m))
    for c in range(m):
        for i in range(n):
            acc = rhs[i, c]
            for k in range(i):
                acc -= low[i, k] * x[k, c]
            x[i, c] = acc / low[i, i]
    return x


@kernel
def lower_transpose_solve(low, rhs):
    """X with low^T @ X = rhs, by back substitution (``low`` lower triangular, (N, N))."""
    n, m = rhs.shape
    x = np.empty((n, m))
    for c in range(m):
        for i in range(n - 1, -1, -1):
            acc = rhs[i, c]
            for k in range(i + 1, n):
                acc -= low[k, i] * x[k, c]
            x[i, c] = acc / low[i, i]
    return x


@kernel
def modal_decoupling(M, K0, a):
    """M-orthonormal modes of (K0, M) (see the module docstring).

    Parameters
    ----------
    M : ndarray, shape (N, N)
        Symmetric positive definite.
    K0 : ndarray, shape (N, N)
        Symmetric.
    a : ndarray, shape (N,)

    Returns
    -------
    w2 : ndarray, shape (N,)
        Eigenvalues omega_k^2, ascending as eigh orders them (not clipped at zero: an
        indefinite K0 stays so), refined to the Rayleigh quotients of their vectors.
    phi : ndarray, shape (N, N)
        Eigenvectors as columns, phi^T M phi = I, phi^T K0 phi = diag(w2).
    phi_a : ndarray, shape (N,)
        phi^T a.
    """
    low = np.linalg.cholesky(np.ascontiguousarray(M))
    half = lower_solve(low, K0)  # L^-1 K0
    w2, vec = np.linalg.eigh(lower_solve(low, np.ascontiguousarray(half.T)))
    phi = lower_transpose_solve(low, vec)
    n = a.shape[0]
    phi_a = np.zeros(n)
    for k in range(n):
        # eigh's omega_k^2 is accurate to eps * omega_max^2, absolutely: 2.5e-13 of omega_2^2
        # at N = 12 (alpha 100), a phase error that grows with time. The Rayleigh quotient
        # of its eigenvector is accurate to ~eps relatively (the vector's error enters
        # squared). Measured against RK4 in extended precision, spin-up to gamma0 = 40
        # (N = 4): 1.1e-13 of max |tip| with it, 7e-13 without (RK4 on the coupled form: 4e-14)
        kk = 0.0
        mk = 0.0
        for i in range(n):
            ki = 0.0
            mi = 0.0
            for j in range(n):
                ki += K0[i, j] * phi[j, k]
                mi += M[i, j] * phi[j, k]
            kk += phi[i, k] * ki
            mk += phi[i, k] * mi
            phi_a[k] += phi[i, k] * a[i]
        w2[k] = kk / mk
    return w2, phi, phi_a
