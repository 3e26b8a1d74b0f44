"""Summaries of many prescribed-scene cases with the cases in the vector lanes.

The step rule, forcing tables and peaks are those of ``batch`` (exact modal propagation,
continuous peaks from each step's cubic Hermite). ``batch`` puts one case's modes in the
vector lanes, which a case of few modes cannot fill (``batch.lanes_of``: below PAD_FROM
modes its loops run scalar). Here a block of CASE_LANES cases with the same forcing table
and the same number of modes fills the lanes instead: every loop over the block's lanes
is a flat loop over the cases (the modes are looped outside it), so it vectorises at any
N. ``layout_of`` chooses between the layouts (and ``own_table_lanes``, whose lanes each
take their own table).

Only the summaries come out (peaks and status: no samples, no states), with every case
watched at every step. A case that fails (non-finite or past the divergence bound) gets
the status and the peaks ``batch`` gives it; its lane is then zeroed (coefficients, state
and the previous outputs), so that it stays 0 and leaves its peaks as they are while the
block's other cases run on (``lane_peaks``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.batch import (
    N_COEF,
    free_tip_amplitude,
)
from hubrod_sweep.kernels.modal.fixed_axes import N_DATA, N_MOMENTS, step_coefficients
from hubrod_sweep.kernels.modal.lane_peaks import raise_peaks, settle_lanes
from hubrod_sweep.kernels.status import NONFINITE, OK

# Cases in one block: the width of the lane loops.
CASE_LANES = 32
# Cases of fewer modes than this run in case lanes (summaries only); from this N on the
# mode lanes of ``batch`` cost less per case.
CASE_LANES_BELOW = 16

# Fewest cases per table, on average, for blocks that share a table to win over lanes with
# their own tables: at 4 modes and 4096 cases, 8 cases per table ran 1.36x slower sharing,
# 16 1.23x faster, 32 1.8x faster.
CASE_LANES_FILL = 16

# Layouts of a batch (``layout_of``): a case's modes in the lanes, cases of one forcing table
# in the lanes, cases each with its own table in the lanes (``own_table_lanes``).
MODE_LANES = 0
CASE_LANE_BLOCKS = 1
OWN_TABLE_LANES = 2


def layout_of(n_modes: int, summaries_only: bool, cases_per_block: float = CASE_LANES) -> int:
    """The layout a batch of cases of at most ``n_modes`` modes runs in, by measurement.

    The case lanes hold summaries only; they win below CASE_LANES_BELOW modes.
    ``cases_per_block`` is the batch's mean number of cases per (forcing table, number of
    modes): from CASE_LANES_FILL on, cases that share a table fill the lanes of a block;
    below it (a sampled design gives every case a table of its own) each lane takes its own
    table (``own_table_lanes``), which costs a table per case but fills every block
    (benchmarks/modal_throughput.py and benchmarks/sample_vs_grid.py --split time them).
    """
    if not summaries_only or n_modes >= CASE_LANES_BELOW:
        return MODE_LANES
    return CASE_LANE_BLOCKS if cases_per_block >= CASE_LANES_FILL else OWN_TABLE_LANES


@kernel(inline=True)
def _propagate_block(cf, data, s, state):
    """One exact step of every mode of every lane (``batch._propagate``, cases in lanes).

    ``state`` (4, n L) and ``cf`` (N_COEF, n L) hold mode k of lane l at k L + l: one flat
    loop over all of them, long enough for LLVM's vector path at any n.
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
    for q in range(state.shape[1]):
        c = cf[0, q]
        sn = cf[1, q]
        ms = cf[2, q]
        er = state[0, q]
        ei = state[1, q]
        dr = state[2, q]
        di = state[3, q]
        w0 = cf[3, q]
        w1 = cf[4, q]
        w2 = cf[5, q]
        w3 = cf[6, q]
        w4 = cf[7, q]
        d0 = cf[8, q]
        d1 = cf[9, q]
        d2 = cf[10, q]
        d3 = cf[11, q]
        d4 = cf[12, q]
        state[0, q] = c * er + sn * dr + (w0 * a0 + w1 * a1 + w2 * a2 + w3 * a3 + w4 * a4)
        state[1, q] = c * ei + sn * di + (w0 * b0 + w1 * b1 + w2 * b2 + w3 * b3 + w4 * b4)
        state[2, q] = ms * er + c * dr + (d0 * a0 + d1 * a1 + d2 * a2 + d3 * a3 + d4 * a4)
        state[3, q] = ms * ei + c * di + (d0 * b0 + d1 * b1 + d2 * b2 + d3 * b3 + d4 * b4)


@kernel(inline=True)
def propagate_lane(cf, lane_data, state, q, ln):
    """``_propagate_block``'s step of one mode, at q, of the case in lane ``ln``, with that
    lane's step data ``lane_data[:, :, ln]`` (2, N_DATA, lanes)."""
    fer = 0.0
    fei = 0.0
    fdr = 0.0
    fdi = 0.0
    for d in range(N_DATA):
        a = lane_data[0, d, ln]
        b = lane_data[1, d, ln]
        fer += cf[3 + d, q] * a
        fei += cf[3 + d, q] * b
        fdr += cf[3 + N_DATA + d, q] * a
        fdi += cf[3 + N_DATA + d, q] * b
    c = cf[0, q]
    er = state[0, q]
    ei = state[1, q]
    dr = state[2, q]
    di = state[3, q]
    state[0, q] = c * er + cf[1, q] * dr + fer
    state[1, q] = c * ei + cf[1, q] * di + fei
    state[2, q] = cf[2, q] * er + c * dr + fdr
    state[3, q] = cf[2, q] * ei + c * di + fdi


def lane_value(x, ln):
    """``x[ln]`` for an array of one value per lane, ``x`` for one value shared by all lanes
    (compiled away: ``observe_block`` serves the blocks that share a table, whose lanes
    share theta and gamma, and those that do not)."""
    return x if np.ndim(x) == 0 else x[ln]


@overload(lane_value, inline="always")
def _lane_value(x, ln):
    if isinstance(x, types.Array):
        return lambda x, ln: x[ln]
    return lambda x, ln: x


@kernel(inline=True)
def observe_block(rows, state, ct, st, g, bound, out):
    """(v, w, v', w') of every row and lane after a step; returns the lanes that failed.

    ``ct``, ``st``, ``g``: cos theta, sin theta and gamma at the step's end, of every
    lane (arrays) or shared by all (floats). Row sums run over the modes in order for each
    lane (no reassociation is needed: the lanes are the vector).
    """
    n_lanes = out.shape[2]
    failed = 0
    for r in range(rows.shape[0]):
        for ln in range(n_lanes):
            out[r, 0, ln] = 0.0
            out[r, 1, ln] = 0.0
            out[r, 2, ln] = 0.0
            out[r, 3, ln] = 0.0
        for k in range(state.shape[1] // n_lanes):
            for ln in range(n_lanes):
                q = k * n_lanes + ln
                c = rows[r, q]
                out[r, 0, ln] += c * state[0, q]
                out[r, 1, ln] += c * state[1, q]
                out[r, 2, ln] += c * state[2, q]
                out[r, 3, ln] += c * state[3, q]
        for ln in range(n_lanes):
            # (batch._rotated, written out: a call in a lane loop stops its vectorising)
            zr = out[r, 0, ln]
            zi = out[r, 1, ln]
            gl = lane_value(g, ln)
            zdr = out[r, 2, ln] + gl * zi
            zdi = out[r, 3, ln] - gl * zr
            c = lane_value(ct, ln)
            s = lane_value(st, ln)
            v = zr * c + zi * s
            w = zi * c - zr * s
            vd = zdr * c + zdi * s
            wd = zdi * c - zdr * s
            out[r, 0, ln] = v
            out[r, 1, ln] = w
            out[r, 2, ln] = vd
            out[r, 3, ln] = wd
            # (not <=: a nan fails it)
            ok = (abs(v) <= bound) & (abs(w) <= bound)
            failed += 0 if ok else 1
    return failed


@kernel
def _solve_block(coef, rows, h_unique, n_steps, hid, data, rot, gam, bound, state, peaks, status):
    """One block of cases from rest over one forcing table: peaks and status per lane.

    ``coef`` (n_h, N_COEF, n lanes), ``rows`` (n_rows, n lanes) and ``state`` (4, n lanes)
    with mode k of lane l at k lanes + l (``_propagate_block``); ``state``, ``peaks``
    (2 n_rows, lanes; a row more: the square of the modulus peak of row MODULUS_ROW) and
    ``status`` (lanes) are filled.
    """
    n_rows = rows.shape[0]
    n_lanes = status.shape[0]
    out = np.empty((n_rows, 4, n_lanes))
    prev = np.zeros((n_rows, 4, n_lanes))
    need = np.zeros(n_lanes, dtype=np.bool_)
    hs = np.empty(n_lanes)  # (every lane's step length)
    state[:] = 0.0
    peaks[:] = 0.0
    status[:] = OK
    start = 0
    while start < n_steps:  # runs of one step length (as in batch._solve_one)
        j = hid[start]
        stop = start + 1
        while stop < n_steps and hid[stop] == j:
            stop += 1
        cf = coef[j]
        hs[:] = h_unique[j]
        for s in range(start, stop):
            _propagate_block(cf, data, s, state)
            if observe_block(rows, state, rot[s + 1, 0], rot[s + 1, 1], gam[s + 1], bound, out):
                settle_lanes(out, prev, peaks, status, hs, bound, coef, state)
            else:
                raise_peaks(out, prev, peaks, hs, need)
        start = stop
    for q in range(state.shape[1]):  # (as batch: a state watched nowhere may be bad)
        for i in range(4):
            if status[q % n_lanes] == OK and not math.isfinite(state[i, q]):
                status[q % n_lanes] = NONFINITE


@kernel
def case_lanes_solve(
    n_modes, omega, phi_a, out_rows, basis_of, profile_of, delta, order,
    n_steps, n_h, h_unique, hid, data, rot, gam, bound, peaks, status, residual,
):  # fmt: skip
    """The summaries of many cases, CASE_LANES at a time (``batch.modal_batch_solve``'s).

    Arguments as ``batch.modal_batch_solve`` takes them (every case watched: peaks of every
    output row, and the free vibration's amplitude ``residual``), besides ``order``: the
    cases sorted by forcing table, then by modes (a block takes consecutive cases of one
    table and one number of modes).
    """
    prop, w_eta, w_deta, A, B, block_peaks, block_status = block_scratch(omega, out_rows)
    m = order.shape[0]
    start = 0
    while start < m:
        p = profile_of[order[start]]
        nb = n_modes[basis_of[order[start]]]
        stop = start + 1
        while (
            stop < m
            and stop - start < CASE_LANES
            and profile_of[order[stop]] == p
            and n_modes[basis_of[order[stop]]] == nb
        ):
            stop += 1
        coef = np.zeros((n_h[p], N_COEF, nb * CASE_LANES))
        rows = block_rows(out_rows, basis_of, order[start:stop], nb)
        for ln in range(stop - start):
            c = order[start + ln]
            for j in range(n_h[p]):
                lane_coefficients(
                    coef[j], ln, omega[basis_of[c]], phi_a[basis_of[c]], delta[c],
                    h_unique[p, j], nb, prop, w_eta, w_deta, A, B,
                )  # fmt: skip
        state = np.empty((4, nb * CASE_LANES))
        _solve_block(
            coef, rows, h_unique[p], n_steps[p], hid[p], data[p], rot[p], gam[p],
            bound, state, block_peaks, block_status,
        )  # fmt: skip
        store_block(
            order[start:stop], block_status, block_peaks, state, omega, out_rows, basis_of, nb,
            peaks, status, residual,
        )  # fmt: skip
        start = stop


@kernel
def block_scratch(omega, out_rows):
    """Work arrays of a block's set-up (``lane_coefficients``) and of its peaks (a row more:
    the modulus peak squared) and status."""
    n = omega.shape[1]
    block_peaks = np.zeros((2 * out_rows.shape[1] + 1, CASE_LANES))
    block_status = np.zeros(CASE_LANES, dtype=np.int64)
    scratch = (np.empty((3, n)), np.empty((N_DATA, n)), np.empty((N_DATA, n)))
    return (*scratch, np.empty(N_MOMENTS), np.empty(N_MOMENTS), block_peaks, block_status)


@kernel
def lane_coefficients(cf, ln, omega, phi_a, delta, h, nb, prop, w_eta, w_deta, A, B):
    """The step coefficients (``fixed_axes.step_coefficients``) of length ``h`` of the
    ``nb`` modes of the case in lane ``ln``, into ``cf`` (N_COEF, nb CASE_LANES)."""
    step_coefficients(
        omega[:nb], phi_a[:nb], delta, h, prop[:, :nb], w_eta[:, :nb], w_deta[:, :nb], A, B
    )
    for k in range(nb):
        q = k * CASE_LANES + ln
        for i in range(3):
            cf[i, q] = prop[i, k]
        for i in range(N_DATA):
            cf[3 + i, q] = w_eta[i, k]
            cf[3 + N_DATA + i, q] = w_deta[i, k]


@kernel
def block_rows(out_rows, basis_of, cases, nb):
    """The output rows of a block's ``cases`` (at most CASE_LANES), mode k of lane l at
    k CASE_LANES + l; lanes past the cases are 0."""
    rows = np.zeros((out_rows.shape[1], nb * CASE_LANES))
    for ln in range(cases.shape[0]):
        b = basis_of[cases[ln]]
        for i in range(out_rows.shape[1]):
            for k in range(nb):
                rows[i, k * CASE_LANES + ln] = out_rows[b, i, k]
    return rows


@kernel
def store_block(
    cases, block_status, block_peaks, state, omega, out_rows, basis_of, nb,
    peaks, status, residual,
):  # fmt: skip
    """A block's status, peaks (the modulus from its square) and residual amplitudes (from
    the end state, ``free_tip_amplitude``; NaN for a case that failed) into its cases'."""
    n_rows = out_rows.shape[1]
    for ln in range(cases.shape[0]):
        c = cases[ln]
        b = basis_of[c]
        status[c] = block_status[ln]
        for i in range(min(peaks.shape[1], 2 * n_rows)):
            peaks[c, i] = block_peaks[i, ln]
        if peaks.shape[1] > 2 * n_rows:  # (room for the modulus)
            peaks[c, 2 * n_rows] = math.sqrt(block_peaks[2 * n_rows, ln])
        residual[c] = np.nan
        if block_status[ln] == OK:
            amplitude = 0.0
            for k in range(nb):
                q = k * CASE_LANES + ln
                amplitude += free_tip_amplitude(
                    state[0, q], state[1, q], state[2, q], state[3, q], omega[b, k],
                    out_rows[b, 0, k],
                )  # fmt: skip
            residual[c] = amplitude
