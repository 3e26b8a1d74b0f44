"""Eigen-decompositions of rod models (LAPACK through numba): one, or many in one call.

``modal_decoupling`` solves one model as scipy's generalised symmetric solver does:
M = L L^T (Cholesky), the ordinary symmetric problem of C = L^-1 K0 L^-T, eigenvectors
phi = L^-T y. It is the one eigen-solver of the time-stepped scenes' preflight, of RK4 in
modal coordinates and of the modal method. ``galerkin_bases`` runs it over a whole chunk
of Galerkin rods without numpy's per-call overhead on small matrices; each rod's result
depends on its own inputs only (no product across the stack), so the chunking of a sweep
changes no bit.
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
def lower_solve(low, rhs):
    """X with low @ X = rhs, by forward substitution (``low`` lower triangular, (N, N)).

    ``rhs`` has shape (N, m); a new array is returned. (np.linalg.solve would factorise the
    triangle again, with pivoting: at N = 12 that was half the cost of ``modal_decoupling``.)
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
    """M-orthonormal modes of (K0, M): the change of variables of ``rk4_solve_decoupled``.

    As scipy's generalised symmetric solver: M = L L^T (Cholesky), the ordinary symmetric
    problem of C = L^-1 K0 L^-T, eigenvectors phi = L^-T y (in a kernel: on N = 4 scipy's
    argument checks cost more than the factorisations).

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
        # (N = 4): 1.1e-13 of max |tip| with it, 7e-13 without (rk4_solve: 4e-14)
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
        w2, vec, pa = modal_decoupling(mass, np.diag(k0[:n]), integrals[:n] + alpha[c] * uc)
        for j in range(n):
            omega[c, j] = np.sqrt(max(w2[j], 0.0))
            phi_a[c, j] = pa[j]
            for k in range(n):
                phi[c, k, j] = vec[k, j]
            for r in range(rows.shape[0]):
                t = 0.0
                for k in range(n):
                    t += rows[r, k] * vec[k, j]
                out_rows[c, r, j] = t
