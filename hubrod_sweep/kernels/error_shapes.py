"""The closed-form error shapes w(N), s(N) of tolerance mode, as one kernel.

``error_model.error_shapes`` documents the formulas. Done in numpy they cost about 0.1 ms
per case (a Newton iteration on the secular equation over a few hundred modes, each step a
handful of array operations), which is a third of a whole modal-method run at N = 5; here
they are a few microseconds.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel

# Newton steps on the secular equation at most (it converges in 4-8 from the one-mode root).
SECULAR_MAX_ITER = 50
# Relative size of the last Newton step at which the root counts as converged.
SECULAR_RTOL = 1e-15


@kernel
def _secular_sums(alpha, u, k4, mu):
    """sum_i r_i and sum_i r_i / (k_i - mu), r_i = alpha u_i^2 / (k_i - mu).

    f(mu) = mu sum r - 1 is the secular equation of the first eigenvalue; the two sums
    give f and its derivative sum r + mu sum r / (k - mu).
    """
    r_sum = 0.0
    r2_sum = 0.0
    for i in range(u.shape[0]):
        r = alpha * u[i] * u[i] / (k4[i] - mu)
        r_sum += r
        r2_sum += r / (k4[i] - mu)
    return r_sum, r2_sum


@kernel
def error_shape_series(alpha, beta, lam, sigma, growth, n_max, k4, a, u, w, s, s_env):
    """Fill the mode data and the error shapes of the Galerkin rod (alpha, beta).

    Parameters
    ----------
    alpha, beta : float
        Mass ratio and mass location.
    lam, sigma, growth : ndarray, shape (n_modes,)
        Roots lambda_i and the mode-shape constants (``modal._sigma_and_growth``).
    n_max : int
        Largest N of the shapes (< n_modes).
    k4, a, u : ndarray, shape (n_modes,)
        Filled: lambda_i^4, a_i = int phi_i + alpha phi_i(beta), phi_i(beta).
    w, s, s_env : ndarray, shape (n_max + 1,)
        Filled: relative first-frequency error, signed static tail, envelope of |s|.
    """
    n = lam.shape[0]
    total = 0.0
    for i in range(n):
        x = lam[i] * beta
        u[i] = (
            math.cos(x)
            - sigma[i] * math.sin(x)
            - growth[i] * math.exp(x - lam[i])
            - 0.5 * (1.0 + sigma[i]) * math.exp(-x)
        )
        k4[i] = lam[i] ** 4
        a[i] = -2.0 * sigma[i] / lam[i] + alpha * u[i]
        tip = 2.0 if i % 2 == 1 else -2.0  # phi_i(1) = 2 (-1)^i, i counted from 1
        total += tip * a[i] / k4[i]
    # s(N) = sum_{i > N} terms / total, summed from the last mode down (as a reversed cumsum)
    tail = 0.0
    for i in range(n - 1, -1, -1):
        tip = 2.0 if i % 2 == 1 else -2.0
        tail += tip * a[i] / k4[i]
        if i <= n_max:
            s[i] = tail / total if total != 0.0 else 0.0
    if n_max >= n:
        s[n] = 0.0
    w[:] = 0.0
    # no mass, or the mass on the clamp (every phi_i(0) = 0): the rod's own modes are exact
    if alpha > 0.0 and u[0] != 0.0:
        mu = k4[0] / (1.0 + alpha * u[0] * u[0])  # the one-mode root, above the converged one
        for _ in range(SECULAR_MAX_ITER):
            r_sum, r2_sum = _secular_sums(alpha, u, k4, mu)
            step = (mu * r_sum - 1.0) / (r_sum + mu * r2_sum)
            mu -= step
            if abs(step) <= SECULAR_RTOL * mu:
                break
        r_sum, r2_sum = _secular_sums(alpha, u, k4, mu)
        slope = r_sum + mu * r2_sum
        # f_inf - f_N at mu: the tail of the secular sum beyond N
        f_tail = 0.0
        for i in range(n - 1, -1, -1):
            f_tail += mu * alpha * u[i] * u[i] / (k4[i] - mu)
            if i <= n_max:
                w[i] = math.sqrt(1.0 + f_tail / (slope * mu)) - 1.0
    env = 0.0
    for i in range(n_max, -1, -1):
        env = max(env, abs(s[i]))
        s_env[i] = env


@kernel
def model_errors(w, s, g, h, out):
    """out[a] = max_t |w[a] G(t) + s[a] H(t)|: the error model at several N, no temporaries.

    Parameters
    ----------
    w, s : ndarray, shape (n_a,)
        The shapes at each N (s already signed as the caller wants it).
    g, h : ndarray of complex, shape (n_samples,)
        The fitted series G and H.
    out : ndarray, shape (n_a,)
        Filled.
    """
    for a in range(w.shape[0]):
        best = 0.0
        for t in range(g.shape[0]):
            zr = w[a] * g[t].real + s[a] * h[t].real
            zi = w[a] * g[t].imag + s[a] * h[t].imag
            best = max(best, zr * zr + zi * zi)
        out[a] = math.sqrt(best)


@kernel
def _solve_2x2(g00, g01, g10, g11, b0, b1, n0, n1, out, j):
    """out[j] = (G, H) of the 2x2 normal equations, unscaled by the column norms n0, n1."""
    det = g00 * g11 - g01 * g10
    for t in range(b0.shape[0]):
        out[j, 0, t] = (g11 * b0[t] - g01 * b1[t]) / det / n0
        out[j, 1, t] = (g00 * b1[t] - g10 * b0[t]) / det / n1


@kernel
def fit_series(w, s, tips, ridge, leave_out, out):
    """G, H of E_N = w(N) G + s(N) H from runs at several N (``error_model.fit_errors``).

    Parameters
    ----------
    w, s : ndarray, shape (k,)
        The shapes at each run's N; the last run is the anchor.
    tips : ndarray of complex, shape (k, n_samples)
        Each run's tip series.
    ridge : float
        Added to the diagonal of the (unit-column) normal equations.
    leave_out : bool
        Also fit without each equation in turn (when there are at least three).
    out : ndarray of complex, shape (k, 2, n_samples)
        Filled: out[0] the fit, out[1 : 1 + n_others] the leave-one-out fits.

    Returns
    -------
    n_rows, n_others : int
        Equations used (runs whose tip differs from the anchor's) and leave-out fits made.
    """
    k, n_t = tips.shape
    a = k - 1
    rows = np.zeros((k, 2))
    rhs = np.zeros((k, n_t), dtype=np.complex128)
    n_rows = 0
    for i in range(k - 1):
        size = 0.0
        for t in range(n_t):
            size = max(size, abs(tips[i, t] - tips[a, t]))
        if size == 0.0:
            continue
        rows[n_rows, 0] = (w[i] - w[a]) / size
        rows[n_rows, 1] = (s[i] - s[a]) / size
        for t in range(n_t):
            rhs[n_rows, t] = (tips[i, t] - tips[a, t]) / size
        n_rows += 1
    if n_rows == 0:
        out[0, :, :] = 0.0
        return 0, 0
    n0 = math.sqrt((rows[:n_rows, 0] ** 2).sum())
    n1 = math.sqrt((rows[:n_rows, 1] ** 2).sum())
    n0 = n0 if n0 != 0.0 else 1.0
    n1 = n1 if n1 != 0.0 else 1.0
    for r in range(n_rows):
        rows[r, 0] /= n0
        rows[r, 1] /= n1
    g00 = ridge
    g01 = 0.0
    g11 = ridge
    for r in range(n_rows):
        g00 += rows[r, 0] * rows[r, 0]
        g01 += rows[r, 0] * rows[r, 1]
        g11 += rows[r, 1] * rows[r, 1]
    b0 = np.zeros(n_t, dtype=np.complex128)
    b1 = np.zeros(n_t, dtype=np.complex128)
    for r in range(n_rows):
        for t in range(n_t):
            b0[t] += rows[r, 0] * rhs[r, t]
            b1[t] += rows[r, 1] * rhs[r, t]
    _solve_2x2(g00, g01, g01, g11, b0, b1, n0, n1, out, 0)
    if not leave_out or n_rows < 3:
        return n_rows, 0
    for r in range(n_rows):
        d0 = rows[r, 0]
        d1 = rows[r, 1]
        _solve_2x2(
            g00 - d0 * d0, g01 - d0 * d1, g01 - d1 * d0, g11 - d1 * d1,
            b0 - d0 * rhs[r], b1 - d1 * rhs[r], n0, n1, out, 1 + r,
        )  # fmt: skip
    return n_rows, n_rows
