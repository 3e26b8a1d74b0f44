"""Modes of Galerkin rods from the secular equation of their rank-one mass: one, or many.

A Galerkin rod's mass M = I + alpha u u^T is a rank-one update of the identity and its K0
is diagonal, so its modes come from the secular equation of that update
(``rank_one_modes``): O(N^2) work instead of the O(N^3) of Cholesky and eigh
(``dense_modes``), every frequency to full relative accuracy. ``galerkin_bases`` serves the
modal method, a whole chunk of rods in one call: each rod's result depends on its own
inputs only (no product across the stack), so the chunking of a sweep changes no bit.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.ordering import stable_order

# Unit round-off of float64.
EPS = 2.220446049250313e-16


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


# |u_i| at most this times max |u| leaves mode i decoupled from the mass (deflated): its
# eigenpair is then lambda_i^4, e_i to ~1e-28 relative (the coupling enters squared).
DEFLATE = 1e-14
# Iterations of the safeguarded search of one root, at most (it converges in a few).
SECULAR_ITERATIONS = 200


@kernel
def _secular(k, w, base, x, alpha, lo):
    """The two sides of G(mu) = sum_j w_j / (k_j - mu) - 1 / (alpha mu) at mu = base + x.

    G = psi + phi: psi from the poles at or below ``lo`` (with the pole of 1 / (alpha mu)
    at 0), phi from those above; each with its derivative in mu. k_j - mu is formed as
    (k_j - base) - x, so that near the pole at ``base`` its offset keeps its relative
    accuracy. Deflated modes have w_j = 0 and add nothing.

    Returns
    -------
    (psi, dpsi, phi, dphi) : tuple of float
    """
    mu = base + x
    psi = -1.0 / (alpha * mu)
    dpsi = 1.0 / (alpha * mu * mu)
    phi = 0.0
    dphi = 0.0
    for j in range(k.shape[0]):
        if w[j] != 0.0:
            r = 1.0 / ((k[j] - base) - x)
            t = w[j] * r
            if k[j] <= lo:
                psi += t
                dpsi += t * r
            else:
                phi += t
                dphi += t * r
    return psi, dpsi, phi, dphi


@kernel
def _two_pole_step(psi, dpsi, phi, dphi, x, d_lo, d_hi, a, b):
    """The root in (a, b) of the model of G with one pole on each side (the "middle way").

    psi ~ P + B / (d_lo - y) and phi ~ Q + D / (d_hi - y), matched in value and slope at
    x (d_lo, d_hi: the bracketing poles as offsets from the base). With gl = d_lo - x,
    gh = d_hi - x and g = psi + phi, the step eta = y - x solves c eta^2 - a' eta + b' = 0,
    c = g - gl dpsi - gh dphi (= P + Q), a' = (gl + gh) g - gl gh (dpsi + dphi), b' = gl gh
    g (LAPACK's dlaed4 form: no cancellation near a pole). Unlike Newton's tangent, the
    model has G's poles, so it converges in a few steps from anywhere between them.
    Returns NaN if neither root is in (a, b).
    """
    g = psi + phi
    gl = d_lo - x
    gh = d_hi - x
    c = g - gl * dpsi - gh * dphi
    qa = (gl + gh) * g - gl * gh * (dpsi + dphi)
    qb = gl * gh * g
    disc = qa * qa - 4.0 * qb * c
    if not disc >= 0.0:
        return math.nan
    q = 0.5 * (qa + math.copysign(math.sqrt(disc), qa))
    for eta in (q / c if c != 0.0 else math.nan, qb / q if q != 0.0 else math.nan):
        if a < x + eta < b:
            return x + eta
    return math.nan


@kernel
def _secular_root(k, w, alpha, lo, hi):
    """The root of G between the poles ``lo`` < ``hi`` (lo = 0: the pole of 1 / (alpha mu)).

    G increases strictly between its poles, from -inf to +inf. The root is sought as an
    offset from the nearer pole (chosen by the sign of G half-way), by steps of a model
    with one pole on each side (``_two_pole_step``) kept inside the bracket (a step
    leaving it is replaced by bisection).

    Returns
    -------
    (base, x) : tuple of float
        mu = base + x, with x the offset from the nearer pole (so k_j - mu = (k_j - base) -
        x keeps its accuracy for the eigenvector).
    """
    half = 0.5 * (hi - lo)
    p1, _, p2, _ = _secular(k, w, hi, -half, alpha, lo)
    if p1 + p2 >= 0.0:  # the root is in the lower half: offsets from lo, in (0, half]
        base, a, b = lo, 0.0, half
    else:  # in the upper half: offsets from hi, in [-half, 0)
        base, a, b = hi, -half, 0.0
    d_lo, d_hi = lo - base, hi - base
    x = 0.5 * (a + b)
    for _ in range(SECULAR_ITERATIONS):
        psi, dpsi, phi, dphi = _secular(k, w, base, x, alpha, lo)
        g = psi + phi
        if g > 0.0:
            b = x
        elif g < 0.0:
            a = x
        else:
            return base, x
        step = _two_pole_step(psi, dpsi, phi, dphi, x, d_lo, d_hi, a, b)
        if not (a < step < b):
            step = 0.5 * (a + b)
            if not (a < step < b):  # the bracket has closed to neighbouring floats
                return base, x
        if abs(step - x) <= 2.0 * EPS * abs(step):
            return base, step
        x = step
    return base, x


@kernel
def rank_one_modes(k, u, alpha):
    """M-orthonormal modes of K0 = diag(k), M = I + alpha u u^T (the Galerkin rod's form).

    K0 x = mu M x gives (K0 - mu) x = mu alpha u (u . x), so x ~ (K0 - mu)^-1 u and mu solves
    the secular equation sum_j u_j^2 / (k_j - mu) = 1 / (alpha mu): one root between each
    pair of neighbouring poles k_j (and 0), found to full relative accuracy as an offset from
    the nearer pole. O(N^2) work instead of the O(N^3) of Cholesky and eigh, and no loss
    of the small eigenvalues to eps * omega_max^2. Modes with u_j ~ 0 (DEFLATE; all of them
    for alpha = 0 or a mass at the clamp) keep (k_j, e_j).

    Parameters
    ----------
    k : ndarray, shape (N,)
        lambda_i^4, positive and increasing.
    u : ndarray, shape (N,)
        phi_i(beta).
    alpha : float
        Mass ratio (>= 0).

    Returns
    -------
    w2 : ndarray, shape (N,)
        omega_k^2, ascending.
    phi : ndarray, shape (N, N)
        Eigenvectors as columns, phi^T M phi = I, phi^T K0 phi = diag(w2).
    """
    n = k.shape[0]
    scale = 0.0
    for j in range(n):
        scale = max(scale, abs(u[j]))
    w = np.zeros(n)
    if alpha > 0.0:
        for j in range(n):
            if abs(u[j]) > DEFLATE * scale:
                w[j] = u[j] * u[j]
    mus = np.empty(n)
    phi = np.zeros((n, n))
    lo = 0.0
    for i in range(n):
        if w[i] == 0.0:  # deflated: (k_i, e_i), M-normalised
            mus[i] = k[i]
            phi[i, i] = 1.0 / math.sqrt(1.0 + alpha * u[i] * u[i])
            continue
        base, x = _secular_root(k, w, alpha, lo, k[i])
        mus[i] = base + x
        norm = 0.0
        ux = 0.0
        for j in range(n):
            if w[j] != 0.0:
                v = u[j] / ((k[j] - base) - x)
                phi[j, i] = v
                norm += v * v
                ux += u[j] * v
        norm = math.sqrt(norm + alpha * ux * ux)
        for j in range(n):
            phi[j, i] /= norm
        lo = k[i]
    order = stable_order(mus)
    return mus[order], np.ascontiguousarray(phi[:, order])


@kernel
def rank_one_form(M, K0, tol, k, v):
    """Whether K0 = diag(k) (k increasing) and M = I + v v^T to ``tol`` (relative).

    Fills k and v (shape (N,)) from the diagonal of K0 and the column of M with the
    largest diagonal, v_j = (M_ji - delta_ji) / sqrt(M_ii - 1): the Galerkin rod's form
    (``rank_one_modes`` with alpha = 1), which the models do not carry.
    """
    n = k.shape[0]
    top = 0
    for i in range(n):
        k[i] = K0[i, i]
        if i > 0 and not k[i] > k[i - 1]:
            return False
        if not M[i, i] >= 1.0:
            return False
        if M[i, i] > M[top, top]:
            top = i
    d = M[top, top] - 1.0
    root = math.sqrt(d)
    for j in range(n):
        v[j] = 0.0 if d == 0.0 else (M[j, top] - (1.0 if j == top else 0.0)) / root
    bound = tol * (1.0 + d)
    for i in range(n):
        for j in range(n):
            if i != j and K0[i, j] != 0.0:
                return False
            rest = M[i, j] - v[i] * v[j] - (1.0 if i == j else 0.0)
            if abs(rest) > bound:
                return False
    return True


@kernel
def galerkin_bases(alpha, n_modes, u, k0, integrals, rows, omega, phi, phi_a, out_rows):
    """Modes of M = I + alpha u u^T, K0 = diag(k0) for every rod, each with its own N
    (``rank_one_modes``: the secular equation of the rank-one mass, O(N^2) a rod).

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
        w2, vec = rank_one_modes(k0[:n], uc, alpha[c])
        a = np.empty(n)
        for k in range(n):
            a[k] = integrals[k] + alpha[c] * uc[k]
        _project(w2, vec, a, rows, omega[c], phi[c], phi_a[c], out_rows[c])


@kernel
def rank_one_basis(M, K0, a, tip, root, tol, out):
    """``rank_one_form``, ``rank_one_modes`` and the projections of one rod, in one call.

    Parameters
    ----------
    M, K0 : ndarray, shape (N, N)
    a, tip, root : ndarray, shape (N,)
        The load vector and the tip and root-moment rows in the trial functions.
    tol : float
        Relative tolerance of the rank-one form (``rank_one_form``).
    out : ndarray, shape (N + 4, N)
        Filled if the form holds (else left as it is), rows: omega (ascending), phi^T a,
        tip @ phi, root @ phi, then phi (M-orthonormal eigenvectors as columns).

    Returns
    -------
    bool
        Whether K0 = diag(k) and M = I + v v^T (to ``tol``): ``out`` is filled.
    """
    n = a.shape[0]
    k = np.empty(n)
    v = np.empty(n)
    if not rank_one_form(M, K0, tol, k, v):
        return False
    w2, vec = rank_one_modes(k, v, 1.0)
    rows = np.empty((2, n))
    for j in range(n):  # (a loop: a row copy brings numba's shape-mismatch error, ~3 s to compile)
        rows[0, j] = tip[j]
        rows[1, j] = root[j]
    _project(w2, vec, a, rows, out[0], out[4:], out[1], out[2:4])
    return True


@kernel(inline=True)
def _project(w2, vec, a, rows, omega, phi, phi_a, out_rows):
    """omega = sqrt(w2), phi = vec, phi_a = vec^T a and out_rows = rows @ vec, on the first
    N = a.shape[0] entries of the outputs."""
    n = a.shape[0]
    for j in range(n):
        omega[j] = np.sqrt(max(w2[j], 0.0))
        pa = 0.0
        for k in range(n):
            phi[k, j] = vec[k, j]
            pa += vec[k, j] * a[k]
        phi_a[j] = pa
        for r in range(rows.shape[0]):
            t = 0.0
            for k in range(n):
                t += rows[r, k] * vec[k, j]
            out_rows[r, j] = t
