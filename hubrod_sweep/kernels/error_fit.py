"""Tolerance mode's fit of the error shapes to runs: E_N = sum_c shape_c(N) X_c, and its use.

``error_model.fit_errors`` and ``error_model.space_errors`` document the model; the shapes
(w, s and, with a free hub, j) come from ``error_shapes``. The fits are small normal
equations (one row and column a shape) per sample, formed without temporaries.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel


@kernel
def model_errors(shapes, ns, fits, j, out):
    """out[a] = max_t |sum_c shapes[c, N] X_c(t)| at N = ns[a], X = fits[j].

    The error model at several N, no temporaries (``error_model.space_errors``).

    Parameters
    ----------
    shapes : ndarray, shape (n_shapes, n_max + 1)
        The error shapes as the model evaluates them.
    ns : ndarray of int, shape (n_a,)
    fits : ndarray of complex, shape (n_fits, n_shapes, n_samples)
        Fitted series; fit j is used.
    j : int
    out : ndarray, shape (n_a,)
        Filled.
    """
    for a in range(ns.shape[0]):
        n = ns[a]
        best = 0.0
        for t in range(fits.shape[2]):
            zr = 0.0
            zi = 0.0
            for c in range(shapes.shape[0]):
                zr += shapes[c, n] * fits[j, c, t].real
                zi += shapes[c, n] * fits[j, c, t].imag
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
def _solve(g, b, norms, out, j):
    """out[j] = g^-1 b, unscaled by the column norms (g symmetric positive definite)."""
    inv = np.linalg.inv(g)
    m = g.shape[0]
    for c in range(m):
        scale = 1.0 / norms[c]
        for t in range(b.shape[1]):
            z = 0.0j
            for d in range(m):
                z += inv[c, d] * b[d, t]
            out[j, c, t] = z * scale


@kernel
def fit_series(cols, tips, ridge, leave_out, out):
    """The series X_c of E_N = sum_c shape_c(N) X_c from runs at several N.

    (``error_model.fit_errors``.)

    Parameters
    ----------
    cols : ndarray, shape (k, n_shapes)
        The shapes at each run's N; the last run is the anchor.
    tips : ndarray of complex, shape (k, n_samples)
        Each run's tip series.
    ridge : float
        Added to the diagonal of the (unit-column) normal equations.
    leave_out : bool
        Also fit without each equation in turn (when there are more equations than
        shapes that do not vanish, and at least three).
    out : ndarray of complex, shape (k, n_shapes, n_samples)
        Filled: out[0] the fit, out[1 : 1 + n_others] the leave-one-out fits.

    Returns
    -------
    n_rows, n_others : int
        Equations used (runs whose tip differs from the anchor's) and leave-out fits made.
    """
    k, n_t = tips.shape
    m = cols.shape[1]
    a = k - 1
    rows = np.zeros((k, m))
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
        for c in range(m):
            rows[n_rows, c] = (cols[i, c] - cols[a, c]) / size
        inv = 1.0 / size  # (a complex divided by a float is a complex division in numba)
        for t in range(n_t):
            rhs[n_rows, t] = (tips[i, t] - tips[a, t]) * inv
        n_rows += 1
    if n_rows == 0:
        out[0, :, :] = 0.0
        return 0, 0
    norms = np.ones(m)
    live = 0
    for c in range(m):
        norm = math.sqrt((rows[:n_rows, c] ** 2).sum())
        if norm != 0.0:
            norms[c] = norm
            live += 1
    for r in range(n_rows):
        for c in range(m):
            rows[r, c] /= norms[c]
    g = np.zeros((m, m))
    b = np.zeros((m, n_t), dtype=np.complex128)
    for c in range(m):
        g[c, c] = ridge
    for r in range(n_rows):
        for c in range(m):
            for d in range(m):
                g[c, d] += rows[r, c] * rows[r, d]
            for t in range(n_t):
                b[c, t] += rows[r, c] * rhs[r, t]
    _solve(g, b, norms, out, 0)
    if not leave_out or n_rows < max(3, live + 1):
        return n_rows, 0
    g_r = np.empty((m, m))
    b_r = np.empty((m, n_t), dtype=np.complex128)
    for r in range(n_rows):
        for c in range(m):
            for d in range(m):
                g_r[c, d] = g[c, d] - rows[r, c] * rows[r, d]
            for t in range(n_t):
                b_r[c, t] = b[c, t] - rows[r, c] * rhs[r, t]
        _solve(g_r, b_r, norms, out, 1 + r)
    return n_rows, n_rows


@kernel
def fit_with_misfit(fit_shapes, eval_shapes, ns, tips, dt_p, k_time, ridge, out):
    """The fit of ``fit_series`` on time-corrected tips, its misfit and the tips' scale.

    ``error_model.fit_model`` in one call: each run's tip less its time error dt^p K
    (``k_time``), the fit with each equation left out in turn, and how far the anchor's
    (the last run's) estimate moves when one is.

    Parameters
    ----------
    fit_shapes, eval_shapes : ndarray, shape (n_shapes, n_max + 1)
        The error shapes as fitted and as evaluated (``error_model.ErrorShapes``).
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
    out : ndarray of complex, shape (k, n_shapes, n_samples)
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
    m = fit_shapes.shape[0]
    corrected = np.empty((k, n_t), dtype=np.complex128)
    for i in range(k):
        for t in range(n_t):
            corrected[i, t] = tips[i, t] - dt_p[i] * k_time[t]
    cols = np.empty((k, m))
    for i in range(k):
        for c in range(m):
            cols[i, c] = fit_shapes[c, ns[i]]
    _, n_others = fit_series(cols, corrected, ridge, True, out)
    scale = 0.0
    for t in range(n_t):
        scale = max(scale, abs(tips[k - 1, t]))
    misfit = 0.0
    anchor = ns[k - 1 :]
    est = np.empty(1)
    other = np.empty(1)
    model_errors(eval_shapes, anchor, out, 0, est)
    if est[0] > 0.0:
        for j in range(1, 1 + n_others):
            model_errors(eval_shapes, anchor, out, j, other)
            misfit = max(misfit, abs(other[0] - est[0]) / est[0])
    return misfit, scale
