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
def model_errors(w, s, s_env, ns, gh, j, out):
    """out[a] = max_t |w(N) G(t) + s~(N) H(t)| at N = ns[a], s~ = sign(s) s_env (fit j).

    The error model at several N, no temporaries; |s| is replaced by its envelope
    (``error_model.space_errors``).

    Parameters
    ----------
    w, s, s_env : ndarray, shape (n_max + 1,)
        The error shapes.
    ns : ndarray of int, shape (n_a,)
    gh : ndarray of complex, shape (n_fits, 2, n_samples)
        Fitted series G and H; fit j is used.
    j : int
    out : ndarray, shape (n_a,)
        Filled.
    """
    for a in range(ns.shape[0]):
        n = ns[a]
        wa = w[n]
        sa = -s_env[n] if s[n] < 0.0 else s_env[n]
        best = 0.0
        for t in range(gh.shape[2]):
            zr = wa * gh[j, 0, t].real + sa * gh[j, 1, t].real
            zi = wa * gh[j, 0, t].imag + sa * gh[j, 1, t].imag
            best = max(best, zr * zr + zi * zi)
        out[a] = math.sqrt(best)


@kernel
def difference_and_scale(tip, ref):
    """max |tip - ref| and max |ref| of two 1-D series (NaN if either has a NaN)."""
    diff = 0.0
    scale = 0.0
    for i in range(tip.shape[0]):
        d = abs(tip[i] - ref[i])
        r = abs(ref[i])
        if d > diff or d != d:
            diff = d if diff == diff else diff
        if r > scale or r != r:
            scale = r if scale == scale else scale
    return diff, scale


@kernel
def _solve_2x2(g00, g01, g10, g11, b0, b1, d0, d1, rhs, n0, n1, out, j):
    """out[j] = (G, H) of the 2x2 normal equations, unscaled by the column norms n0, n1.

    The right-hand sides are b0 - d0 rhs and b1 - d1 rhs (an equation left out: d0, d1 its
    row, rhs its data; zeros to leave none out), formed per sample without temporaries.
    """
    det = g00 * g11 - g01 * g10
    s0 = 1.0 / (det * n0)
    s1 = 1.0 / (det * n1)
    for t in range(b0.shape[0]):
        c0 = b0[t] - d0 * rhs[t]
        c1 = b1[t] - d1 * rhs[t]
        out[j, 0, t] = (g11 * c0 - g01 * c1) * s0
        out[j, 1, t] = (g00 * c1 - g10 * c0) * s1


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
            d = tips[i, t] - tips[a, t]
            size = max(size, d.real * d.real + d.imag * d.imag)
        size = math.sqrt(size)
        if size == 0.0:
            continue
        rows[n_rows, 0] = (w[i] - w[a]) / size
        rows[n_rows, 1] = (s[i] - s[a]) / size
        inv = 1.0 / size  # (a complex divided by a float is a complex division in numba)
        for t in range(n_t):
            rhs[n_rows, t] = (tips[i, t] - tips[a, t]) * inv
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
    _solve_2x2(g00, g01, g01, g11, b0, b1, 0.0, 0.0, rhs[0], n0, n1, out, 0)
    if not leave_out or n_rows < 3:
        return n_rows, 0
    for r in range(n_rows):
        d0 = rows[r, 0]
        d1 = rows[r, 1]
        _solve_2x2(
            g00 - d0 * d0, g01 - d0 * d1, g01 - d1 * d0, g11 - d1 * d1,
            b0, b1, d0, d1, rhs[r], n0, n1, out, 1 + r,
        )  # fmt: skip
    return n_rows, n_rows


@kernel
def fit_with_misfit(w, s, s_env, ns, tips, dt_p, k_time, ridge, out):
    """The fit of ``fit_series`` on time-corrected tips, its misfit and the tips' scale.

    ``tolerance._Chooser.space_errors`` in one call: each run's tip less its time error
    dt^p K (``k_time``), the fit with each equation left out in turn, and how far the
    anchor's (the last run's) estimate moves when one is.

    Parameters
    ----------
    w, s, s_env : ndarray, shape (n_max + 1,)
        The error shapes (``error_model.ErrorShapes``).
    ns : ndarray of int, shape (k,)
        N of each run, increasing; the last is the anchor.
    tips : ndarray of complex, shape (k, n_samples)
        Each run's tip series.
    dt_p : ndarray, shape (k,)
        Each run's dt^p.
    k_time : ndarray of complex, shape (n_samples,)
        The time error's series (time error = dt^p K).
    ridge : float
        As ``fit_series``.
    out : ndarray of complex, shape (k, 2, n_samples)
        Filled as ``fit_series``: out[0] is the fit.

    Returns
    -------
    misfit : float
        max over the leave-one-out fits of |e_other - e| / e at the anchor (0 without
        them, or when e = 0).
    scale : float
        max |tip| of the anchor run (uncorrected).
    """
    k, n_t = tips.shape
    corrected = np.empty((k, n_t), dtype=np.complex128)
    for i in range(k):
        for t in range(n_t):
            corrected[i, t] = tips[i, t] - dt_p[i] * k_time[t]
    w_ns = np.empty(k)
    s_ns = np.empty(k)
    for i in range(k):
        w_ns[i] = w[ns[i]]
        s_ns[i] = s[ns[i]]
    _, n_others = fit_series(w_ns, s_ns, corrected, ridge, True, out)
    scale = 0.0
    for t in range(n_t):
        scale = max(scale, abs(tips[k - 1, t]))
    misfit = 0.0
    anchor = ns[k - 1 :]
    est = np.empty(1)
    other = np.empty(1)
    model_errors(w, s, s_env, anchor, out, 0, est)
    if est[0] > 0.0:
        for j in range(1, 1 + n_others):
            model_errors(w, s, s_env, anchor, out, j, other)
            misfit = max(misfit, abs(other[0] - est[0]) / est[0])
    return misfit, scale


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
