"""The closed-form error shapes w(N), s(N) of tolerance mode, as one kernel.

``error_model.error_shapes`` documents the formulas. Done in numpy they cost about 0.1 ms
per case (a Newton iteration on the secular equation over a few hundred modes, each step a
handful of array operations), which is a third of a whole modal-method run at N = 5; here
they are a few microseconds.
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel

# Newton steps on the secular equation at most (it converges in 4-8 from the one-mode root).
SECULAR_MAX_ITER = 50
# Relative size of the last Newton step at which the root counts as converged.
SECULAR_RTOL = 1e-15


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
            r_sum = 0.0
            r2_sum = 0.0
            for i in range(n):
                r = alpha * u[i] * u[i] / (k4[i] - mu)
                r_sum += r
                r2_sum += r / (k4[i] - mu)
            step = (mu * r_sum - 1.0) / (r_sum + mu * r2_sum)
            mu -= step
            if abs(step) <= SECULAR_RTOL * mu:
                break
        r_sum = 0.0
        r2_sum = 0.0
        for i in range(n):
            r = alpha * u[i] * u[i] / (k4[i] - mu)
            r_sum += r
            r2_sum += r / (k4[i] - mu)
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
