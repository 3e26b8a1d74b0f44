"""Many prescribed-scene cases by exact modal propagation, sharing what they have in common.

The step rule is that of ``kernels.fixed_axes`` (exact propagation of each fixed-axes
oscillator, Hermite-quintic forcing integrated Filon-style). What a case needs splits into

- a *forcing table* (``forcing_table``): the step lengths, the forcing data of every step,
  e^{i theta} and gamma at every node. It depends only on the speed profile (gamma0, T)
  and the time grid, so every case with the same profile shares one table;
- a *basis* (omega, Phi^T a, output rows): one per rod model (alpha, beta, N);
- the eccentricity delta, a plain factor on the forcing.

``modal_batch_solve`` runs a list of cases, each naming its table and basis, in one call
without the GIL, so a chunk of a sweep costs one kernel call instead of one per case.

Peaks are those of the continuous solution: besides the values at the steps' ends, each
step's cubic Hermite interpolant of the output (values and exact derivatives at both ends)
is maximised where its derivative vanishes inside the step. A peak between two steps is
then found to O(h^4) instead of the O(h^2) of the largest sampled value, which is what lets
steps stay long (the method is exact for any omega h) while the summaries stay accurate.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.fixed_axes import (
    N_DATA,
    N_MOMENTS,
    STEP_REUSE_RTOL,
    forcing_data,
    phase_of,
    step_coefficients,
)
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.output import substeps
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK


@kernel
def count_steps(t_nodes, dt):
    """Number of steps of at most ``dt`` that land on every node of ``t_nodes``."""
    total = 0
    for kn in range(t_nodes.shape[0] - 1):
        total += substeps(t_nodes[kn + 1] - t_nodes[kn], dt)
    return total


@kernel
def forcing_table(t_nodes, save_rows, dt, gamma0, T, h_unique, hid, save, data, rot, gam):
    """Everything about the steps of one profile that does not depend on the rod.

    Parameters
    ----------
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration lands on (``scenes.time_grid``), with T, 2T, 3T.
    save_rows : ndarray of int, shape (n_nodes,)
        Sample row of each node, or -1.
    dt : float
        Largest step.
    gamma0, T : float
        Speed profile of eq. (27).
    h_unique : ndarray, shape (>= n_nodes - 1,)
        Filled with the distinct step lengths (within STEP_REUSE_RTOL).
    hid : ndarray of int, shape (n_steps,)
        Filled: index in ``h_unique`` of each step's length.
    save : ndarray of int, shape (n_steps + 1,)
        Filled: sample row at the start (``save[0]``) and after each step, or -1.
    data : ndarray, shape (n_steps, 2, N_DATA)
        Filled: real and imaginary part of the step data (``fixed_axes.HERMITE`` order).
    rot : ndarray, shape (n_steps + 1, 2)
        Filled: cos theta, sin theta at the start and after each step.
    gam : ndarray, shape (n_steps + 1,)
        Filled: gamma at the start and after each step.

    Returns
    -------
    n_h : int
        Number of distinct step lengths.
    """
    n_h = 0
    s = 0
    t_start = t_nodes[0]
    phase = phase_of(t_start, T)
    h0r, h0i, f0r, f0i, g0r, g0i, ct, st, g = forcing_data(t_start, gamma0, T, phase)
    rot[0, 0] = ct
    rot[0, 1] = st
    gam[0] = g
    save[0] = save_rows[0]
    for kn in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[kn]
        span = t_nodes[kn + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        idx = -1
        for j in range(n_h):
            if abs(h - h_unique[j]) <= STEP_REUSE_RTOL * h:
                idx = j
                break
        if idx < 0:
            h_unique[n_h] = h
            idx = n_h
            n_h += 1
        for j in range(nsub):
            ta = t0 + j * h
            tb = t_nodes[kn + 1] if j == nsub - 1 else ta + h
            step_phase = phase_of(ta + 0.5 * h, T)
            if step_phase != phase:
                # a breakpoint: the left data from this step's phase (one-sided gamma'')
                phase = step_phase
                h0r, h0i, f0r, f0i, g0r, g0i, ct, st, g = forcing_data(ta, gamma0, T, phase)
            h1r, h1i, f1r, f1i, g1r, g1i, ct, st, g = forcing_data(tb, gamma0, T, phase)
            hh = h * h
            data[s, 0, 0] = h1r - h0r
            data[s, 1, 0] = h1i - h0i
            data[s, 0, 1] = h * f0r
            data[s, 1, 1] = h * f0i
            data[s, 0, 2] = hh * g0r
            data[s, 1, 2] = hh * g0i
            data[s, 0, 3] = h * f1r
            data[s, 1, 3] = h * f1i
            data[s, 0, 4] = hh * g1r
            data[s, 1, 4] = hh * g1i
            hid[s] = idx
            save[s + 1] = save_rows[kn + 1] if j == nsub - 1 else -1
            rot[s + 1, 0] = ct
            rot[s + 1, 1] = st
            gam[s + 1] = g
            h0r, h0i, f0r, f0i, g0r, g0i = h1r, h1i, f1r, f1i, g1r, g1i
            s += 1
    return n_h


@kernel
def cubic_peak(x0, x1, m0, m1):
    """Largest |p(u)| at the interior critical points of the cubic Hermite interpolant.

    p(0) = x0, p(1) = x1, p'(0) = m0, p'(1) = m1 on u in [0, 1]; the end values are the
    caller's. Returns 0 when p has no critical point inside.
    """
    a = 2.0 * x0 + m0 - 2.0 * x1 + m1
    b = -3.0 * x0 - 2.0 * m0 + 3.0 * x1 - m1
    # p'(u) = 3 a u^2 + 2 b u + m0: roots by the cancellation-free quadratic formula
    best = 0.0
    disc = b * b - 3.0 * a * m0
    if disc < 0.0:
        return best
    q = -(b + math.copysign(math.sqrt(disc), b))
    for u in (q / (3.0 * a) if a != 0.0 else -1.0, m0 / q if q != 0.0 else -1.0):
        if 0.0 < u < 1.0:
            val = abs(((a * u + b) * u + m0) * u + x0)
            if val > best:
                best = val
    return best


@kernel
def _outputs(out_rows, r, er, ei, dr, di, ct, st, g):
    """Rotating-frame output row ``r`` and its time derivative: (v, w, v', w')."""
    zr = 0.0
    zi = 0.0
    zdr = 0.0
    zdi = 0.0
    for k in range(er.shape[0]):
        c = out_rows[r, k]
        zr += c * er[k]
        zi += c * ei[k]
        # Z' - i gamma Z: the derivative of Z e^{-i theta} before the rotation
        zdr += c * (dr[k] + g * ei[k])
        zdi += c * (di[k] - g * er[k])
    return (
        zr * ct + zi * st,
        zi * ct - zr * st,
        zdr * ct + zdi * st,
        zdi * ct - zdr * st,
    )


@kernel
def _observe(out_rows, n_peak, er, ei, dr, di, ct, st, g, h, prev, bound, peaks):
    """Update the peaks of the first ``n_peak`` rows over the last step; returns a status.

    ``prev[r]`` holds (v, w, v', w') of row r at the step's start and gets them at its end.
    """
    for r in range(n_peak):
        v, w, vd, wd = _outputs(out_rows, r, er, ei, dr, di, ct, st, g)
        if not (math.isfinite(v) and math.isfinite(w)):
            return NONFINITE
        if abs(v) > bound or abs(w) > bound:
            return DIVERGED
        pv = max(abs(v), cubic_peak(prev[r, 0], v, h * prev[r, 2], h * vd))
        pw = max(abs(w), cubic_peak(prev[r, 1], w, h * prev[r, 3], h * wd))
        if pv > peaks[2 * r]:
            peaks[2 * r] = pv
        if pw > peaks[2 * r + 1]:
            peaks[2 * r + 1] = pw
        prev[r, 0] = v
        prev[r, 1] = w
        prev[r, 2] = vd
        prev[r, 3] = wd
    return OK


@kernel
def _store(out_rows, er, ei, dr, di, ct, st, row, samples, states):
    """samples[row] = (Re, Im) of each row of out_rows @ eta e^{-i theta}; states[row]."""
    n = er.shape[0]
    if samples.shape[0] > 0:
        for r in range(out_rows.shape[0]):
            zr = 0.0
            zi = 0.0
            for k in range(n):
                zr += out_rows[r, k] * er[k]
                zi += out_rows[r, k] * ei[k]
            samples[row, 2 * r] = zr * ct + zi * st
            samples[row, 2 * r + 1] = zi * ct - zr * st
    if states.shape[0] > 0:
        for k in range(n):
            states[row, 0, k] = er[k]
            states[row, 1, k] = ei[k]
            states[row, 2, k] = dr[k]
            states[row, 3, k] = di[k]


@kernel
def _solve_one(
    n, out_rows, prop, w_eta, w_deta, h_unique, n_steps, hid, save, data, rot, gam,
    n_peak, bound, samples, peaks, states,
):  # fmt: skip
    """One case of ``n`` modes from rest over one forcing table; returns a status code."""
    er = np.zeros(n)
    ei = np.zeros(n)
    dr = np.zeros(n)
    di = np.zeros(n)
    prev = np.zeros((n_peak, 4))
    peaks[:] = 0.0
    if save[0] >= 0:
        _store(out_rows, er, ei, dr, di, rot[0, 0], rot[0, 1], save[0], samples, states)
    for s in range(n_steps):
        j = hid[s]
        check = 0.0
        for k in range(n):
            c = prop[j, 0, k]
            sn = prop[j, 1, k]
            ms = prop[j, 2, k]
            fer = 0.0
            fei = 0.0
            fdr = 0.0
            fdi = 0.0
            for q in range(N_DATA):
                fer += w_eta[j, q, k] * data[s, 0, q]
                fei += w_eta[j, q, k] * data[s, 1, q]
                fdr += w_deta[j, q, k] * data[s, 0, q]
                fdi += w_deta[j, q, k] * data[s, 1, q]
            ner = c * er[k] + sn * dr[k] + fer
            nei = c * ei[k] + sn * di[k] + fei
            ndr = ms * er[k] + c * dr[k] + fdr
            ndi = ms * ei[k] + c * di[k] + fdi
            er[k] = ner
            ei[k] = nei
            dr[k] = ndr
            di[k] = ndi
            check += ner + nei + ndr + ndi
        if not math.isfinite(check):
            return NONFINITE
        ct = rot[s + 1, 0]
        st = rot[s + 1, 1]
        status = _observe(
            out_rows, n_peak, er, ei, dr, di, ct, st, gam[s + 1], h_unique[j], prev, bound, peaks
        )
        if status != OK:
            return status
        if save[s + 1] >= 0:
            _store(out_rows, er, ei, dr, di, ct, st, save[s + 1], samples, states)
    return OK


@kernel
def modal_batch_solve(
    n_modes, omega, phi_a, out_rows, basis_of, profile_of, delta,
    n_steps, n_h, h_unique, hid, save, data, rot, gam,
    n_peak, bound, samples, peaks, status, states,
):  # fmt: skip
    """Run many prescribed-scene cases from rest, each on its basis and forcing table.

    Parameters
    ----------
    n_modes : ndarray of int, shape (n_basis,)
        Modes of each basis; basis b uses the first n_modes[b] entries along N (bases of
        fewer modes are padded, and the padding is not computed).
    omega, phi_a : ndarray, shape (n_basis, N)
        Natural frequencies and Phi^T a of each basis (``fixed_axes.ModalBasis``).
    out_rows : ndarray, shape (n_basis, n_rows, N)
        Output rows R Phi of each basis (rows: tip, root moment).
    basis_of, profile_of : ndarray of int, shape (n_cases,)
        Basis and forcing table of each case.
    delta : ndarray, shape (n_cases,)
        Eccentricity of each case (the forcing is delta Phi^T a F).
    n_steps, n_h : ndarray of int, shape (n_prof,)
        Steps and distinct step lengths of each table.
    h_unique : ndarray, shape (n_prof, max_h)
    hid : ndarray of int, shape (n_prof, max_steps)
    save : ndarray of int, shape (n_prof, max_steps + 1)
    data : ndarray, shape (n_prof, max_steps, 2, N_DATA)
    rot : ndarray, shape (n_prof, max_steps + 1, 2)
    gam : ndarray, shape (n_prof, max_steps + 1)
        The forcing tables (``forcing_table``), padded to the longest.
    n_peak : ndarray of int, shape (n_cases,)
        The first n_peak[c] output rows of case c are monitored (peaks, divergence).
    bound : float
        Divergence bound on |monitored output|.
    samples : ndarray, shape (n_cases, n_save, 2 n_rows) or (n_cases, 0, 2 n_rows)
        (Re, Im) of each output row at the sample times, if not empty.
    peaks : ndarray, shape (n_cases, 2 n_peak)
        Largest |Re| and |Im| of each monitored row over the run (continuous, see module).
    status : ndarray of int, shape (n_cases,)
        Filled with each case's status code.
    states : ndarray, shape (n_cases, n_save, 4, N) or (n_cases, 0, 4, N)
        If not empty, Re eta, Im eta, Re eta', Im eta' at the sample times.
    """
    n = omega.shape[1]
    max_h = h_unique.shape[1]
    prop = np.empty((max_h, 3, n))
    w_eta = np.empty((max_h, N_DATA, n))
    w_deta = np.empty((max_h, N_DATA, n))
    A = np.empty(N_MOMENTS)
    B = np.empty(N_MOMENTS)
    for c in range(basis_of.shape[0]):
        b = basis_of[c]
        p = profile_of[c]
        nb = n_modes[b]
        for j in range(n_h[p]):
            step_coefficients(
                omega[b, :nb], phi_a[b, :nb], delta[c], h_unique[p, j],
                prop[j, :, :nb], w_eta[j, :, :nb], w_deta[j, :, :nb], A, B,
            )  # fmt: skip
        status[c] = _solve_one(
            nb, out_rows[b], prop, w_eta, w_deta, h_unique[p], n_steps[p], hid[p], save[p],
            data[p], rot[p], gam[p], n_peak[c], bound, samples[c], peaks[c], states[c],
        )  # fmt: skip
