"""Tolerance mode's fit of the error shapes to runs: E_N = w(N) G + s(N) H, and its use.

``error_model.fit_errors`` and ``error_model.space_errors`` document the model; the shapes
w, s come from ``error_shapes``. The fits are small 2 x 2 normal equations per sample,
formed without temporaries.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel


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
