"""The closed-form error shapes w(N), s(N) of tolerance mode, and the free hub's tail.

``error_model.error_shapes`` documents the formulas (a Newton iteration on the secular
equation over a few hundred modes, one kernel call per case); ``error_fit`` fits the
shapes to runs.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel

# Newton steps on the secular equation at most (it converges in 4-8 from the one-mode root).
SECULAR_MAX_ITER = 50
# Relative size of the last Newton step at which the root counts as converged.
SECULAR_RTOL = 1e-15
# Modes from which lambda_i = (2 i - 1) pi / 2 to the last bit (the mode shapes' cos and sin
# then follow by rotation), and how often the rotation is re-seeded.
RECUR_FROM = 16
RESEED = 32
# Exponential terms of a mode shape below e^-EXP_CUTOFF (4e-18) are left out.
EXP_CUTOFF = 40.0
# Inverse iterations for the free hub's first tangential mode at most (each gains the
# ratio of the first two eigenvalues, 1/10 or less: it converges in 8-20), and the change
# of the mode (largest entry 1) at which it counts as converged.
HUB_MAX_ITER = 500
HUB_RTOL = 1e-14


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
def _mode_values(beta, lam, sigma, growth, u):
    """u[i] = phi_i(beta) of every mode (``bases.shape_values``), the high modes cheaply.

    From RECUR_FROM on, lambda_{i+1} - lambda_i = pi to the last bit, so cos and sin of
    lambda_i beta follow by rotating through pi beta (re-seeded every RESEED modes: within
    1e-12 of the direct values, whose own argument lambda_i beta is rounded to ~1e-13 at
    400 modes), and the two exponentials are left out where they are below
    e^-EXP_CUTOFF (sigma = 1 and |g| = 1 there). A third of the cost of the direct form.
    """
    n = lam.shape[0]
    cd = math.cos(math.pi * beta)
    sd = math.sin(math.pi * beta)
    c = 0.0
    sn = 0.0
    for i in range(n):
        x = lam[i] * beta
        if i < RECUR_FROM or (i - RECUR_FROM) % RESEED == 0:
            c = math.cos(x)
            sn = math.sin(x)
        else:
            c, sn = c * cd - sn * sd, sn * cd + c * sd
        value = c - sigma[i] * sn
        if x - lam[i] > -EXP_CUTOFF or i < RECUR_FROM:
            value -= growth[i] * math.exp(x - lam[i])
        if x < EXP_CUTOFF or i < RECUR_FROM:
            value -= 0.5 * (1.0 + sigma[i]) * math.exp(-x)
        u[i] = value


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
    _mode_values(beta, lam, sigma, growth, u)
    for i in range(n):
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
def free_hub_tail(alpha, hub, k4, a, u, n_eig, n_max, out):
    """Relative error of the first tangential frequency with a free hub, N = 0..n_max.

    ``error_model.error_shapes`` documents the formula. The first mode of K x = mu M x on
    the first ``n_eig`` modes (K = diag(k4), M = I + alpha u u^T - hub a a^T: a diagonal
    plus rank two) comes from inverse iteration x <- K^-1 M x, O(n_eig) per step, instead
    of a dense generalised eigen-solve (0.13 ms at n_eig = 32).

    Parameters
    ----------
    alpha, hub : float
    k4, a, u : ndarray, shape (n_modes,)
        lambda_i^4, a_i, phi_i(beta) of the modes behind the shapes.
    n_eig : int
        Modes of the eigen-problem.
    n_max : int
    out : ndarray, shape (n_max + 1,)
        Filled with the relative frequency error of N = 0..n_max modes.

    Returns
    -------
    iterations : int
        Inverse iterations made (HUB_MAX_ITER if not converged).
    """
    n = n_eig
    x = np.zeros(n)
    x[0] = 1.0
    iterations = HUB_MAX_ITER
    mu = k4[0]
    for it in range(HUB_MAX_ITER):
        ux = 0.0
        ax = 0.0
        for i in range(n):
            ux += u[i] * x[i]
            ax += a[i] * x[i]
        # x <- K^-1 M x, scaled to a largest entry of 1, until it no longer moves
        y = np.empty(n)
        scale = 0.0
        for i in range(n):
            y[i] = (x[i] + alpha * u[i] * ux - hub * a[i] * ax) / k4[i]
            scale = max(scale, abs(y[i]))
        change = 0.0
        for i in range(n):
            y[i] /= scale
            change = max(change, abs(y[i] - x[i]))
            x[i] = y[i]
        mu = 1.0 / scale  # (|x| = 1 at the largest entry: K^-1 M x = x / mu there)
        if change <= HUB_RTOL:
            iterations = it + 1
            break
    ux = 0.0
    ax = 0.0
    for i in range(n):
        ux += u[i] * x[i]
        ax += a[i] * x[i]
    norm = 0.0  # x M x
    for i in range(n):
        norm += x[i] * x[i]
    norm += alpha * ux * ux - hub * ax * ax
    # the tail sum_{i >= N} of mu^2 (L x)_i^2 / (k_i - mu), over every mode
    total = k4.shape[0]
    out[:] = 0.0  # (N beyond the modes behind the shapes: no tail left)
    tail = 0.0
    for i in range(total - 1, -1, -1):
        lx = alpha * u[i] * ux - hub * a[i] * ax
        tail += mu * mu * lx * lx / (k4[i] - mu)
        if i <= n_max:
            out[i] = tail / (norm * mu) / 2.0
    return iterations
