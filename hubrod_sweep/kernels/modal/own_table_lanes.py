"""Summaries of cases that share no forcing table, with the cases in the vector lanes.

A sampled design gives every case its own speed profile (gamma0, T), so no two cases share
a forcing table, and a block of ``case_lanes`` (one table for all its lanes) would hold one
case. Here each lane of a block of CASE_LANES cases carries its own table
(``forcing_tables.forcing_table``), and the lanes step in lockstep: step s of every lane at
once. The step data, e^{i theta} and gamma are then per lane (gathered for each step into
lane vectors), and so is the step length:

- every lane's table is mostly steps of one length, the block's *common* length (the
  samples' spacing split to at most dt), whose coefficients take the vector step;
- around the breakpoints T, 2T, 3T (which differ from lane to lane) a lane takes steps of
  other lengths, and after its last step (tables differ in length by a few steps) it
  stands still. At such a step the lane's modes are stepped again from their state before
  it, with its own coefficients (or left as they were), after the vector step; the peaks
  take each lane's own step length.

The arithmetic of a lane is that of ``batch`` on its case, so the summaries agree with
both other layouts to round-off. Cases in a block have the same number of modes, dt and
save_dt (``order`` sorts them so, and by T, so that a block's breakpoints fall on few
steps).
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.batch import N_COEF
from hubrod_sweep.kernels.modal.case_lanes import (
    CASE_LANES,
    block_rows,
    block_scratch,
    lane_coefficients,
    observe_block,
    propagate_lane,
    store_block,
)
from hubrod_sweep.kernels.modal.fixed_axes import N_DATA, STEP_REUSE_RTOL, phase_of
from hubrod_sweep.kernels.modal.forcing_tables import (
    AT_REST,
    count_steps,
    forcing_table,
    length_index,
    profile_grid,
    span_steps,
)
from hubrod_sweep.kernels.modal.lane_peaks import raise_peaks, settle_lanes
from hubrod_sweep.kernels.status import NONFINITE, OK

# A lane's step after its table's last: it stands still (``_gather_step``).
STANDS_STILL = -1


@kernel
def own_table_lanes_solve(
    n_modes, omega, phi_a, out_rows, basis_of, delta,
    gamma0, T, t_end, save_dt, dt, node_merge, order, bound, peaks, status, residual,
):  # fmt: skip
    """The summaries of many cases, each with its own profile, CASE_LANES at a time.

    Parameters as ``case_lanes.case_lanes_solve`` takes them, except that each case c has
    its own profile (``gamma0[c]``, ``T[c]``, ``t_end[c]``, ``save_dt[c]``, ``dt[c]``; the
    grid of ``forcing_tables.profile_grid`` with nodes merged within ``node_merge`` dt) instead
    of a shared table, and ``order``: the cases sorted by number of modes, dt, save_dt and
    then T (a block takes consecutive cases of one number of modes, dt and save_dt).
    """
    prop, w_eta, w_deta, A, B, block_peaks, block_status = block_scratch(omega, out_rows)
    m = order.shape[0]
    start = 0
    while start < m:
        first = order[start]
        nb = n_modes[basis_of[first]]
        stop = start + 1
        while stop < m and stop - start < CASE_LANES:
            c = order[stop]
            if n_modes[basis_of[c]] != nb or dt[c] != dt[first] or save_dt[c] != save_dt[first]:
                break
            stop += 1
        cases = order[start:stop]
        n_steps, n_motion, n_h, h_unique, hid, data, rot, gam = _lane_tables(
            cases, gamma0, T, t_end, save_dt, dt, node_merge
        )
        common = _common_length(h_unique[0], hid[0, : n_steps[0]], n_h[0])
        length_of = np.zeros((CASE_LANES, h_unique.shape[1]), dtype=np.int64)
        coef = np.zeros((1 + n_h.max(), N_COEF, nb * CASE_LANES))
        for ln in range(cases.shape[0]):
            c = cases[ln]
            b = basis_of[c]
            shared = False
            for j in range(n_h[ln]):
                h = h_unique[ln, j]
                # the common length (within STEP_REUSE_RTOL) in coef[0], by its own value
                own = 0 if abs(h - common) <= STEP_REUSE_RTOL * common else 1 + j
                shared = shared or own == 0
                length_of[ln, j] = own
                lane_coefficients(
                    coef[own], ln, omega[b], phi_a[b], delta[c], h, nb, prop, w_eta, w_deta, A, B
                )
            if not shared:  # (every step of the lane is re-stepped: coef[0] only lays out)
                lane_coefficients(
                    coef[0], ln, omega[b], phi_a[b], delta[c], common, nb,
                    prop, w_eta, w_deta, A, B,
                )  # fmt: skip
        rows = block_rows(out_rows, basis_of, cases, nb)
        state = np.empty((4, nb * CASE_LANES))
        _solve_own_block(
            coef, rows, cases.shape[0], n_steps, n_motion, h_unique, hid, length_of,
            data, rot, gam, bound, state, block_peaks, block_status,
        )  # fmt: skip
        store_block(
            cases, block_status, block_peaks, state, omega, out_rows, basis_of, nb,
            peaks, status, residual,
        )  # fmt: skip
        start = stop


@kernel
def _lane_tables(cases, gamma0, T, t_end, save_dt, dt, node_merge):
    """The forcing table of every case of a block, lane-major (``forcing_table``'s arrays
    with a leading lane axis, padded to the block's longest), and each lane's steps in
    motion (``n_motion``).

    After 3T the hub is at rest: the step data are 0, theta and gamma stay those of 3T, so a
    table holds the motion's steps only, and of the steps at rest just their lengths
    (``hid``, as ``forcing_table`` would give them).
    """
    grids = []
    n_steps = np.zeros(CASE_LANES, dtype=np.int64)
    n_motion = np.zeros(CASE_LANES, dtype=np.int64)
    rest_from = np.zeros(CASE_LANES, dtype=np.int64)
    most_nodes = 1
    for ln in range(cases.shape[0]):
        c = cases[ln]
        nodes, rows = profile_grid(T[c], t_end[c], save_dt[c], node_merge * dt[c])[1]
        grids.append((nodes, rows))
        rest_from[ln] = _rest_node(nodes, dt[c], T[c])
        n_motion[ln] = count_steps(nodes[: rest_from[ln] + 1], dt[c])
        n_steps[ln] = n_motion[ln] + count_steps(nodes[rest_from[ln] :], dt[c])
        most_nodes = max(most_nodes, nodes.shape[0])
    steps = max(1, n_steps.max())
    n_h = np.zeros(CASE_LANES, dtype=np.int64)
    h_unique = np.zeros((CASE_LANES, most_nodes))
    hid = np.zeros((CASE_LANES, steps), dtype=np.int64)
    save = np.empty(steps + 1, dtype=np.int64)  # (sample rows: not needed here)
    data = np.empty((CASE_LANES, max(1, n_motion.max()), 2, N_DATA))
    rot = np.empty((CASE_LANES, max(1, n_motion.max()) + 1, 2))
    gam = np.empty((CASE_LANES, max(1, n_motion.max()) + 1))
    for ln in range(cases.shape[0]):
        c = cases[ln]
        nodes, rows = grids[ln]
        k = rest_from[ln] + 1
        n_h[ln] = forcing_table(
            nodes[:k], rows[:k], dt[c], gamma0[c], T[c],
            h_unique[ln], hid[ln], save, data[ln], rot[ln], gam[ln],
        )  # fmt: skip
        n_h[ln] = _rest_lengths(nodes, k - 1, dt[c], n_motion[ln], h_unique[ln], n_h[ln], hid[ln])
    return n_steps, n_motion, n_h, h_unique, hid, data, rot, gam


@kernel
def _rest_node(nodes, dt, T):
    """The node from which the hub is at rest (the first span whose steps lie after 3T, as
    ``forcing_table`` tells the phases apart), or the last node."""
    for kn in range(nodes.shape[0] - 1):
        h = span_steps(nodes[kn], nodes[kn + 1], dt)[1]
        if phase_of(nodes[kn] + 0.5 * h, T) == AT_REST:
            return kn
    return nodes.shape[0] - 1


@kernel
def _rest_lengths(nodes, first, dt, s, h_unique, n_h, hid):
    """``hid`` of the steps at rest, from node ``first`` on and from step ``s`` on (the step
    lengths as ``forcing_table`` finds them); returns the new n_h."""
    for kn in range(first, nodes.shape[0] - 1):
        nsub, h = span_steps(nodes[kn], nodes[kn + 1], dt)
        j, n_h = length_index(h, h_unique, n_h)
        for _ in range(nsub):
            hid[s] = j
            s += 1
    return n_h


@kernel
def _common_length(h_unique, hid, n_h):
    """The step length a table takes most often."""
    counts = np.zeros(max(n_h, 1), dtype=np.int64)
    for s in range(hid.shape[0]):
        counts[hid[s]] += 1
    return h_unique[np.argmax(counts)]


@kernel(inline=True)
def _gather_step(s, n_used, n_steps, n_motion, h_unique, hid, length_of, data, rot, gam,
                 lane_data, ct, st, g, hs, which):  # fmt: skip
    """Step s of every lane's table into lane vectors (a lane at rest: data 0, theta that
    of 3T, gamma 0); returns the lanes whose step is not of the common length (``which``:
    1 + the index of its length, or STANDS_STILL; else 0) and the lanes in motion."""
    odd = 0
    moving = 0
    for ln in range(n_used):
        if s < n_motion[ln]:
            for i in range(2):
                for d in range(N_DATA):
                    lane_data[i, d, ln] = data[ln, s, i, d]
            ct[ln] = rot[ln, s + 1, 0]
            st[ln] = rot[ln, s + 1, 1]
            g[ln] = gam[ln, s + 1]
            moving += 1
        elif s == n_motion[ln]:  # (at rest from here on: these stay)
            for i in range(2):
                for d in range(N_DATA):
                    lane_data[i, d, ln] = 0.0
            ct[ln] = rot[ln, s, 0]
            st[ln] = rot[ln, s, 1]
            g[ln] = 0.0 if s < n_steps[ln] else gam[ln, s]  # (a run ending in motion)
        if s < n_steps[ln]:
            j = hid[ln, s]
            hs[ln] = h_unique[ln, j]
            which[ln] = length_of[ln, j]
        else:
            hs[ln] = 0.0
            which[ln] = STANDS_STILL
        odd += 1 if which[ln] != 0 else 0
    return odd, moving


@kernel(inline=True)
def _propagate_free(cf, state):
    """One step of every mode of every lane without forcing (every lane at rest)."""
    for q in range(state.shape[1]):
        c = cf[0, q]
        er = state[0, q]
        ei = state[1, q]
        dr = state[2, q]
        di = state[3, q]
        state[0, q] = c * er + cf[1, q] * dr
        state[1, q] = c * ei + cf[1, q] * di
        state[2, q] = cf[2, q] * er + c * dr
        state[3, q] = cf[2, q] * ei + c * di


@kernel(inline=True)
def _propagate_own(cf, lane_data, state):
    """One exact step of every mode of every lane, each lane with its own step data
    (``case_lanes._propagate_block`` with the data per lane)."""
    n_modes = state.shape[1] // CASE_LANES
    for k in range(n_modes):
        for ln in range(CASE_LANES):
            propagate_lane(cf, lane_data, state, k * CASE_LANES + ln, ln)


@kernel
def _restep_lanes(coef, lane_data, which, before, state):
    """The lanes whose step is not of the common length, stepped again from ``before``
    (4, modes, lanes; their state before the step) with their own coefficients."""
    n_modes = state.shape[1] // CASE_LANES
    for ln in range(CASE_LANES):
        j = which[ln]
        if j == 0:
            continue
        for k in range(n_modes):
            q = k * CASE_LANES + ln
            for i in range(4):
                state[i, q] = before[i, k, ln]
            if j != STANDS_STILL:
                propagate_lane(coef[j], lane_data, state, q, ln)


@kernel
def _solve_own_block(
    coef, rows, n_used, n_steps, n_motion, h_unique, hid, length_of, data, rot, gam,
    bound, state, peaks, status,
):  # fmt: skip
    """One block of cases from rest, each over its own table: peaks and status per lane.

    ``coef[0]`` holds every lane's coefficients of the common length, ``coef[1 + j]`` those
    of a lane's own length j (``length_of``); ``state``, ``peaks`` and ``status`` as in
    ``case_lanes._solve_block``. Once every lane is at rest, a step has no forcing terms.
    """
    n_rows = rows.shape[0]
    n_modes = state.shape[1] // CASE_LANES
    out = np.empty((n_rows, 4, CASE_LANES))
    prev = np.zeros((n_rows, 4, CASE_LANES))
    need = np.zeros(CASE_LANES, dtype=np.bool_)
    lane_data = np.zeros((2, N_DATA, CASE_LANES))
    before = np.empty((4, n_modes, CASE_LANES))
    ct = np.ones(CASE_LANES)
    st = np.zeros(CASE_LANES)
    g = np.zeros(CASE_LANES)
    hs = np.zeros(CASE_LANES)
    which = np.zeros(CASE_LANES, dtype=np.int64)
    state[:] = 0.0
    peaks[:] = 0.0
    status[:] = OK
    cf = coef[0]
    for s in range(n_steps.max()):
        odd, moving = _gather_step(
            s, n_used, n_steps, n_motion, h_unique, hid, length_of, data, rot, gam,
            lane_data, ct, st, g, hs, which,
        )  # fmt: skip
        if odd:
            for ln in range(CASE_LANES):
                if which[ln] != 0:
                    for k in range(n_modes):
                        for i in range(4):
                            before[i, k, ln] = state[i, k * CASE_LANES + ln]
        if moving:
            _propagate_own(cf, lane_data, state)
        else:
            _propagate_free(cf, state)
        if odd:
            _restep_lanes(coef, lane_data, which, before, state)
        if observe_block(rows, state, ct, st, g, bound, out):
            settle_lanes(out, prev, peaks, status, hs, bound, coef, state)
        else:
            raise_peaks(out, prev, peaks, hs, need)
    for q in range(state.shape[1]):  # (as batch: a state watched nowhere may be bad)
        for i in range(4):
            if status[q % CASE_LANES] == OK and not math.isfinite(state[i, q]):
                status[q % CASE_LANES] = NONFINITE
