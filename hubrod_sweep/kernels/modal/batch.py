"""Many prescribed-scene cases by exact modal propagation, sharing what they have in common.

The step rule is that of ``fixed_axes`` (exact propagation of each fixed-axes
oscillator, Hermite-quintic forcing integrated Filon-style). What a case needs splits into

- a *forcing table* (``forcing_tables``): the step lengths, the forcing data of every
  step, e^{i theta} and gamma at every node. It depends only on the speed profile (gamma0,
  T) and the time grid, so every case with the same profile shares one table;
- a *basis* (omega, Phi^T a, output rows): one per rod model (alpha, beta, N);
- the eccentricity delta, a plain factor on the forcing.

``modal_batch_solve`` runs a list of cases, each naming its table and basis, in one call
without the GIL, so a chunk of a sweep costs one kernel call instead of one per case.

A case's modes are independent oscillators driven by the same step data, so a step is one
flat loop over *lanes* (``_propagate``): the modes, padded with zero modes to a vector
block (``lanes_of``: VECTOR_LANES, PAD_FROM, PAD_TAIL_FROM), which LLVM turns into SIMD
code; a zero lane stays exactly zero. The outputs are then sums over the lanes, once per
step for both the peaks and the samples (``_solve_one``, compiled with SUM_OPTIONS so that
the sums split into SIMD partial sums).

Peaks are those of the continuous solution: besides the values at the steps' ends, each
step's cubic Hermite interpolant of the output (values and exact derivatives at both ends)
is maximised where its derivative vanishes inside the step (the root moment's modulus:
``modulus_peak``). A peak between two steps is
then found to O(h^4) instead of the O(h^2) of the largest sampled value, which is what lets
steps stay long (the method is exact for any omega h) while the summaries stay accurate.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.fixed_axes import N_DATA, N_MOMENTS, step_coefficients
from hubrod_sweep.kernels.modal.modulus_peak import modulus_peak
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK

# Lanes of one vector loop: LLVM vectorises a loop of doubles 4 wide and 4 interleaved, so
# it takes the vector path only from 16 iterations (see lanes_of).
VECTOR_LANES = 16
# From this many modes, VECTOR_LANES lanes (zeros after the modes) cost less than the scalar
# loop over the modes alone (Fig. 5, 1200 steps, whole kernel: 6 modes 68 us scalar, 65 us
# in 16 lanes; 7: 72 / 68; 8: 79 / 65; 12: 99 / 66).
PAD_FROM = 7
# Past one block, LLVM vectorises most of a remainder itself: it is padded to a whole block
# only from this many modes (measured: 18, 20, 24 modes 81, 78, 86 us against 100 us in 32
# lanes; 26 and 28 even; 30 modes 108 against 101; 44 modes 128 against 123 in 48).
PAD_TAIL_FROM = 12
# Coefficients per lane and step length: cos, sin / omega, -omega sin, then the N_DATA
# weights of the step data in eta(h) and the N_DATA in eta'(h).
N_COEF = 3 + 2 * N_DATA
# The output row whose modulus |v + i w| has a continuous peak of its own, after the rows'
# (peaks[2 n_peak], where there is room): the root moment (``modulus_peak``).
MODULUS_ROW = 1
# max |u (1 - u)^2| = max |u^2 (1 - u)| on [0, 1]: the largest weight of an end slope in a
# cubic Hermite interpolant (whose value weights lie in [0, 1] and sum to 1).
HERMITE_SLOPE_BOUND = 4.0 / 27.0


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
def _step_peak(peak, x0, x1, m0, m1):
    """``peak`` raised to the largest |p| of the step's cubic Hermite p (see cubic_peak).

    |p| <= max(|x0|, |x1|) + HERMITE_SLOPE_BOUND (|m0| + |m1|) on the step, so the
    critical points are only sought when that bound passes the peak so far.
    """
    top = max(abs(x0), abs(x1))
    if top + HERMITE_SLOPE_BOUND * (abs(m0) + abs(m1)) <= peak:
        return peak
    return max(peak, top, cubic_peak(x0, x1, m0, m1))


@kernel
def _rotated(zr, zi, sr, si, ct, st, g):
    """(v, w, v', w') of a row from Z = zr + i zi, its sums sr + i si against eta'."""
    # Z' - i gamma Z: the derivative of Z e^{-i theta} before the rotation
    zdr = sr + g * zi
    zdi = si - g * zr
    return (
        zr * ct + zi * st,
        zi * ct - zr * st,
        zdr * ct + zdi * st,
        zdi * ct - zdr * st,
    )


@kernel(inline=True)
def _propagate(cf, data, s, state, n_lanes):
    """One exact step of every lane: state <- propagator state + weights . step data.

    ``cf`` (N_COEF, n_lanes) holds the coefficients of the step's length. One flat loop
    over the lanes, which LLVM vectorises (from VECTOR_LANES lanes on) as long as ``cf`` is
    the same array over the loop around it (the caller keeps it so over runs of one step
    length: a base that changes every step made the loop 3x slower); the step data are
    loaded once into scalars.
    """
    a0 = data[s, 0, 0]
    a1 = data[s, 0, 1]
    a2 = data[s, 0, 2]
    a3 = data[s, 0, 3]
    a4 = data[s, 0, 4]
    b0 = data[s, 1, 0]
    b1 = data[s, 1, 1]
    b2 = data[s, 1, 2]
    b3 = data[s, 1, 3]
    b4 = data[s, 1, 4]
    for k in range(n_lanes):
        c = cf[0, k]
        sn = cf[1, k]
        ms = cf[2, k]
        er = state[0, k]
        ei = state[1, k]
        dr = state[2, k]
        di = state[3, k]
        fer = cf[3, k] * a0 + cf[4, k] * a1 + cf[5, k] * a2 + cf[6, k] * a3 + cf[7, k] * a4
        fei = cf[3, k] * b0 + cf[4, k] * b1 + cf[5, k] * b2 + cf[6, k] * b3 + cf[7, k] * b4
        fdr = cf[8, k] * a0 + cf[9, k] * a1 + cf[10, k] * a2 + cf[11, k] * a3 + cf[12, k] * a4
        fdi = cf[8, k] * b0 + cf[9, k] * b1 + cf[10, k] * b2 + cf[11, k] * b3 + cf[12, k] * b4
        state[0, k] = c * er + sn * dr + fer
        state[1, k] = c * ei + sn * di + fei
        state[2, k] = ms * er + c * dr + fdr
        state[3, k] = ms * ei + c * di + fdi


@kernel(inline=True)
def free_tip_amplitude(er, ei, dr, di, omega, tip):
    """Largest |tip| of one mode's free vibration from its fixed-axes state (eta, eta').

    Free, the mode is eta = A e^{i omega s} + B e^{-i omega s}, a forward and a backward
    whirl with |A| = |eta - i eta'/omega| / 2, |B| = |eta + i eta'/omega| / 2; its tip
    (``tip`` eta) traces an ellipse of semi-major axis |tip| (|A| + |B|).
    """
    forward = math.hypot(er + di / omega, ei - dr / omega)
    backward = math.hypot(er - di / omega, ei + dr / omega)
    return 0.5 * abs(tip) * (forward + backward)


@kernel(sums=True)
def _solve_one(
    n_modes, n_lanes, rows, coef, h_unique, n_steps, hid, save, data, rot, gam,
    n_peak, bound, samples, peaks, states, state,
):  # fmt: skip
    """One case from rest over one forcing table; returns a status code.

    ``coef[j]`` holds the propagator and weights of step length j for n_lanes lanes: the
    case's n_modes modes, then zero lanes (whose state stays exactly 0). After each step
    the output rows are summed over the lanes (SIMD partial sums: SUM_OPTIONS) once for
    both uses: the peaks and divergence of the first ``n_peak`` rows, and the samples.
    The observation is written out here rather than in a helper: a helper taking the
    arrays would pay reference counting at every step, more than its work. ``state``
    (4, >= n_lanes) is the caller's: it holds the modal state at the run's end.
    """
    state[:, :] = 0.0
    prev = np.zeros((n_peak, 4))  # (v, w, v', w') of each watched row at the step's start
    sample = np.zeros(2 * rows.shape[0])  # (Re, Im) of every row after the step
    peaks[:] = 0.0
    n_rows = rows.shape[0]
    with_modulus = peaks.shape[0] > 2 * n_peak and n_peak > MODULUS_ROW  # (room; row watched)
    has_samples = samples.shape[0] > 0
    has_states = states.shape[0] > 0
    if save[0] >= 0:  # from rest: every output is 0
        if has_samples:
            samples[save[0], :] = 0.0
        if has_states:
            states[save[0], :, :n_modes] = 0.0
    start = 0
    while start < n_steps:  # runs of one step length (see _propagate)
        j = hid[start]
        stop = start + 1
        while stop < n_steps and hid[stop] == j:
            stop += 1
        cf = coef[j]
        h = h_unique[j]
        for s in range(start, stop):
            _propagate(cf, data, s, state, n_lanes)
            row = save[s + 1]
            keep = row >= 0 and has_samples
            ct = rot[s + 1, 0]
            st = rot[s + 1, 1]
            g = gam[s + 1]
            for r in range(n_rows if keep else n_peak):
                zr = 0.0
                zi = 0.0
                sr = 0.0
                si = 0.0
                for k in range(n_lanes):
                    c = rows[r, k]
                    zr += c * state[0, k]
                    zi += c * state[1, k]
                    sr += c * state[2, k]
                    si += c * state[3, k]
                v, w, vd, wd = _rotated(zr, zi, sr, si, ct, st, g)
                if not (math.isfinite(v) and math.isfinite(w)):
                    # every lane enters every row (0 * nan is nan): this sees any bad lane
                    return NONFINITE
                if r < n_peak:
                    if abs(v) > bound or abs(w) > bound:
                        return DIVERGED
                    peaks[2 * r] = _step_peak(peaks[2 * r], prev[r, 0], v, h * prev[r, 2], h * vd)
                    peaks[2 * r + 1] = _step_peak(
                        peaks[2 * r + 1], prev[r, 1], w, h * prev[r, 3], h * wd
                    )
                    if r == MODULUS_ROW and with_modulus:
                        peaks[2 * n_peak] = modulus_peak(
                            peaks[2 * n_peak], prev[r, 0], prev[r, 1], v, w,
                            h * prev[r, 2], h * prev[r, 3], h * vd, h * wd,
                        )  # fmt: skip
                    prev[r, 0] = v
                    prev[r, 1] = w
                    prev[r, 2] = vd
                    prev[r, 3] = wd
                sample[2 * r] = v
                sample[2 * r + 1] = w
            if keep:  # only once every row passed: a failed step stores nothing
                for i in range(sample.shape[0]):  # (loops, not slice copies: numba's
                    samples[row, i] = sample[i]  # shape-mismatch error costs ~3 s to compile)
            if row >= 0 and has_states:
                for q in range(4):
                    for k in range(n_modes):
                        states[row, q, k] = state[q, k]
        start = stop
    # a case watched nowhere (no peaks, no samples): a bad lane stays bad to the end
    for q in range(4):
        for k in range(n_lanes):
            if not math.isfinite(state[q, k]):
                return NONFINITE
    return OK


@kernel
def lanes_of(n):
    """Vector lanes a case of ``n`` modes runs in (see VECTOR_LANES, PAD_FROM, PAD_TAIL_FROM)."""
    if n < PAD_FROM:
        return n
    if n <= VECTOR_LANES:
        return VECTOR_LANES
    tail = n % VECTOR_LANES
    return n if tail < PAD_TAIL_FROM else n + VECTOR_LANES - tail


@kernel
def modal_batch_solve(
    n_modes, omega, phi_a, out_rows, basis_of, profile_of, delta,
    n_steps, n_h, h_unique, hid, save, data, rot, gam,
    n_peak, bound, samples, peaks, status, states, residual,
):  # fmt: skip
    """Run many prescribed-scene cases from rest, each on its basis and forcing table.

    Parameters
    ----------
    n_modes : ndarray of int, shape (n_basis,)
        Modes of each basis; basis b uses the first n_modes[b] entries along N (bases of
        fewer modes are padded, and the padding is not computed).
    omega, phi_a : ndarray, shape (n_basis, N)
        Natural frequencies and Phi^T a of each basis (``modal_bases.ModalBasis``).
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
    peaks : ndarray, shape (n_cases, 2 n_peak) or (n_cases, 2 n_peak + 1)
        Largest |Re| and |Im| of each monitored row over the run (continuous, see module);
        in the extra column, the largest |Re + i Im| of row MODULUS_ROW.
    status : ndarray of int, shape (n_cases,)
        Filled with each case's status code.
    states : ndarray, shape (n_cases, n_save, 4, N) or (n_cases, 0, 4, N)
        If not empty, Re eta, Im eta, Re eta', Im eta' at the sample times.
    residual : ndarray, shape (n_cases,)
        Filled with the largest |tip| of the free vibration from each case's end state
        (``free_tip_amplitude`` summed over its modes; rows[0] is the tip), NaN for a case
        that failed. It is the residual vibration once the hub is at rest at the end.
    """
    n = omega.shape[1]
    n_rows = out_rows.shape[1]
    width = lanes_of(n)
    most_h = 1  # step lengths of the longest table (h_unique is padded to n_nodes)
    for p in range(n_h.shape[0]):
        most_h = max(most_h, n_h[p])
    coef = np.zeros((most_h, N_COEF, width))
    rows = np.zeros((n_rows, width))
    A = np.empty(N_MOMENTS)
    B = np.empty(N_MOMENTS)
    state = np.zeros((4, width))
    for c in range(basis_of.shape[0]):
        b = basis_of[c]
        p = profile_of[c]
        nb = n_modes[b]
        nl = lanes_of(nb)
        for j in range(n_h[p]):
            step_coefficients(
                omega[b, :nb], phi_a[b, :nb], delta[c], h_unique[p, j],
                coef[j, 0:3, :nb], coef[j, 3 : 3 + N_DATA, :nb],
                coef[j, 3 + N_DATA :, :nb], A, B,
            )  # fmt: skip
            coef[j, :, nb:nl] = 0.0  # lanes left by a case of more modes
        for i in range(rows.shape[0]):
            for k in range(nb):
                rows[i, k] = out_rows[b, i, k]
        rows[:, nb:nl] = 0.0
        status[c] = _solve_one(
            nb, nl, rows, coef, h_unique[p], n_steps[p], hid[p], save[p], data[p], rot[p],
            gam[p], n_peak[c], bound, samples[c], peaks[c], states[c], state,
        )  # fmt: skip
        residual[c] = np.nan
        if status[c] == OK:
            amplitude = 0.0
            for k in range(nb):
                amplitude += free_tip_amplitude(
                    state[0, k], state[1, k], state[2, k], state[3, k], omega[b, k], rows[0, k]
                )
            residual[c] = amplitude
