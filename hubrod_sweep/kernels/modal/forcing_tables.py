"""The modal method's forcing tables: what the steps of one speed profile need of it.

A table (``forcing_table``) holds the step lengths, the forcing data of every step, e^{i
theta} and gamma at every node; it depends only on the speed profile (gamma0, T) and the
time grid, so every case with the same profile shares one. ``profile_tables`` makes those
of a whole list of profiles in one call (a profile's fixed work of grid, step count and
arrays is as much as filling an 800-step table): grids (``time_nodes``, the merge of
``scenes.time_grid``), step counts, tables and the speed samples, padded to the longest.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.fixed_axes import (
    N_DATA,
    STEP_REUSE_RTOL,
    forcing_from_rotation,
    phase_of,
    profile_samples,
    spin_coefficients,
)
from hubrod_sweep.kernels.modal.forcing_walk import ANCHOR_EVERY, anchor, walk
from hubrod_sweep.kernels.ordering import stable_order
from hubrod_sweep.kernels.output import substeps
from hubrod_sweep.kernels.profiles import speed_samples
from hubrod_sweep.kernels.time_nodes import time_nodes

# Breakpoints of a speed profile besides t_end: T, 2T, 3T (eq. 27).
N_BREAKS = 3
# The phase at rest after 3T (``fixed_axes.profile_phase``): its forcing data do not depend
# on the time, so a step there reuses those of the step before.
AT_REST = 4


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
    start = anchor(t_nodes[0], gamma0, T, phase_of(t_nodes[0], T))
    rot[0, 0] = start[6]
    rot[0, 1] = start[7]
    gam[0] = start[1]
    save[0] = save_rows[0]
    # span, step, n_h, length and index of the span before (int64, not literals: one
    # signature of phase_run for the first call and the others)
    zero = np.int64(0)
    cursor = (zero, zero, zero, -1.0, zero - 1)
    ref = (-1.0, 1.0, 0.0)  # reference step of ``forcing_walk.angle_step``
    while cursor[0] < t_nodes.shape[0] - 1:
        kn = cursor[0]
        h = span_steps(t_nodes[kn], t_nodes[kn + 1], dt)[1]
        cursor, ref = phase_run(
            phase_of(t_nodes[kn] + 0.5 * h, T), t_nodes, save_rows, dt, gamma0, T, cursor, ref,
            h_unique, hid, save, data, rot, gam,
        )  # fmt: skip
    return cursor[2]


@kernel
def phase_run(phase, t_nodes, save_rows, dt, gamma0, T, cursor, ref,
              h_unique, hid, save, data, rot, gam):  # fmt: skip
    """Fill ``forcing_table``'s rows from span ``cursor[0]`` on, while the spans' steps lie
    in ``phase``.

    The run starts from libm values of this phase's formulas at its first node (at a
    breakpoint, the one-sided gamma''); ``ref`` is the walk's reference step
    (``forcing_walk.angle_step``), kept from run to run. At rest the data do not change and
    the loop (``rest_run``) holds no walk: kept apart, each loop's body holds only its
    phase's work.

    Returns
    -------
    (cursor, ref) at the end of the run.
    """
    kn, s, n_h, h_prev, idx = cursor
    d_ref, fc, fs = ref
    theta, g, gd, gdd, cs, sn, ct, st = anchor(t_nodes[kn], gamma0, T, phase)
    h0r, h0i, f0r, f0i, g0r, g0i = forcing_from_rotation(ct, st, g, gd, gdd)
    if phase == AT_REST:
        left = (h0r, h0i, f0r, f0i, g0r, g0i)
        cursor = rest_run(t_nodes, save_rows, dt, cursor, left, ct, st, g,
                          h_unique, hid, save, data, rot, gam)  # fmt: skip
        return cursor, ref
    bound = phase * T
    coef = spin_coefficients(gamma0, T)
    since_anchor = 0
    while kn < t_nodes.shape[0] - 1:
        nsub, h = span_steps(t_nodes[kn], t_nodes[kn + 1], dt)
        if t_nodes[kn] + 0.5 * h > bound:
            break
        if h != h_prev:
            idx, n_h = length_index(h, h_unique, n_h)
            h_prev = h
        for j in range(nsub):
            ta = t_nodes[kn] + j * h
            tb = t_nodes[kn + 1] if j == nsub - 1 else ta + h
            since_anchor += 1
            if since_anchor == ANCHOR_EVERY or phase == 0:
                theta, g, gd, gdd, cs, sn, ct, st = anchor(tb, gamma0, T, phase)
                since_anchor = 0
            else:
                theta, g, gd, gdd, cs, sn, ct, st, d_ref, fc, fs = walk(
                    ta, tb, gamma0, T, coef, phase, theta, cs, sn, ct, st, d_ref, fc, fs
                )
            h1r, h1i, f1r, f1i, g1r, g1i = forcing_from_rotation(ct, st, g, gd, gdd)
            row = save_rows[kn + 1] if j == nsub - 1 else -1
            store_step(data, hid, save, rot, gam, s, h, idx, row, ct, st, g,
                       h0r, h0i, f0r, f0i, g0r, g0i, h1r, h1i, f1r, f1i, g1r, g1i)  # fmt: skip
            h0r, h0i, f0r, f0i, g0r, g0i = h1r, h1i, f1r, f1i, g1r, g1i
            s += 1
        kn += 1
    return (kn, s, n_h, h_prev, idx), (d_ref, fc, fs)


@kernel
def rest_run(t_nodes, save_rows, dt, cursor, left, ct, st, g,
             h_unique, hid, save, data, rot, gam):  # fmt: skip
    """``phase_run`` at rest after 3T, to the last node: the data of every step are those
    of ``left`` (no forcing), e^{i theta} and gamma (0) those at 3T."""
    kn, s, n_h, h_prev, idx = cursor
    h0r, h0i, f0r, f0i, g0r, g0i = left
    while kn < t_nodes.shape[0] - 1:
        nsub, h = span_steps(t_nodes[kn], t_nodes[kn + 1], dt)
        if h != h_prev:
            idx, n_h = length_index(h, h_unique, n_h)
            h_prev = h
        for j in range(nsub):
            row = save_rows[kn + 1] if j == nsub - 1 else -1
            store_step(data, hid, save, rot, gam, s, h, idx, row, ct, st, g,
                       h0r, h0i, f0r, f0i, g0r, g0i, h0r, h0i, f0r, f0i, g0r, g0i)  # fmt: skip
            s += 1
        kn += 1
    return kn, s, n_h, h_prev, idx


@kernel
def span_steps(t0, t1, dt):
    """Number and length of the equal steps of at most ``dt`` from node ``t0`` to ``t1``."""
    nsub = substeps(t1 - t0, dt)
    return nsub, (t1 - t0) / nsub


@kernel
def length_index(h, h_unique, n_h):
    """Index of ``h`` among the first ``n_h`` step lengths (within STEP_REUSE_RTOL), ``h``
    appended if it is none of them, and the new n_h. (A call, not inlined: an array passed
    to an inlined helper costs a reference count per call.)
    """
    for j in range(n_h):
        if abs(h - h_unique[j]) <= STEP_REUSE_RTOL * h:
            return j, n_h
    h_unique[n_h] = h
    return n_h, n_h + 1


@kernel(inline=True)
def store_step(data, hid, save, rot, gam, s, h, idx, row, ct, st, g,
               h0r, h0i, f0r, f0i, g0r, g0i, h1r, h1i, f1r, f1i, g1r, g1i):  # fmt: skip
    """Row ``s`` of the table: the step's data (``fixed_axes.HERMITE`` order) from H, F, F'
    at its two ends, and the node after it."""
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
    save[s + 1] = row
    rot[s + 1, 0] = ct
    rot[s + 1, 1] = st
    gam[s + 1] = g


@kernel
def profile_grid(T, t_end, save_dt, min_gap):
    """Nodes and sample rows of one profile: the grid of ``scenes.time_grid``."""
    n_save = int(math.floor(t_end / save_dt + 1e-9)) + 1
    extra = np.empty(N_BREAKS + 1)
    count = 0
    for t in (T, 2.0 * T, 3.0 * T, t_end):
        if 0.0 < t <= t_end:
            extra[count] = t
            count += 1
    extra = extra[:count]
    return n_save, time_nodes(n_save, save_dt, extra[stable_order(extra)], min_gap)


@kernel
def profile_tables(gamma0, T, t_end, save_dt, dt, node_merge, with_theta):
    """Forcing tables and samples of k profiles, padded to the longest.

    Parameters
    ----------
    gamma0, T, t_end, save_dt, dt : ndarray, shape (k,)
        The profiles (``methods.modal.PROFILE_KEYS``).
    node_merge : float
        Nodes within node_merge * dt of the one before are merged (``scenes.NODE_MERGE``).
    with_theta : bool
        Fill theta at the samples (else zeros).

    Returns
    -------
    tuple of ndarray
        n_steps (k,), n_h (k,), h_unique (k, max_nodes), hid (k, max_steps),
        save (k, max_steps + 1), data (k, max_steps, 2, N_DATA), rot (k, max_steps + 1, 2),
        gam (k, max_steps + 1), tau, gamma, gamma_dot, theta (k, max_save; NaN after a
        profile's own samples, theta 0): the fields of ``methods.modal.ForcingTables``.
    """
    k = gamma0.shape[0]
    n_save = np.empty(k, dtype=np.int64)
    n_nodes = np.empty(k, dtype=np.int64)
    n_steps = np.empty(k, dtype=np.int64)
    grids = []
    for p in range(k):
        n_save[p], (nodes, rows) = profile_grid(T[p], t_end[p], save_dt[p], node_merge * dt[p])
        n_nodes[p] = nodes.shape[0]
        n_steps[p] = count_steps(nodes, dt[p])
        grids.append((nodes, rows))
    steps = max(1, n_steps.max()) if k else 1
    most_nodes = max(1, n_nodes.max()) if k else 1
    most_save = max(1, n_save.max()) if k else 1
    n_h = np.zeros(k, dtype=np.int64)
    h_unique = np.zeros((k, most_nodes))
    hid = np.zeros((k, steps), dtype=np.int64)
    save = np.full((k, steps + 1), -1, dtype=np.int64)
    data = np.zeros((k, steps, 2, N_DATA))
    rot = np.zeros((k, steps + 1, 2))
    gam = np.zeros((k, steps + 1))
    tau = np.full((k, most_save), np.nan)
    gamma = np.full((k, most_save), np.nan)
    gamma_dot = np.full((k, most_save), np.nan)
    theta = np.zeros((k, most_save))
    work = np.empty(most_save)
    for p in range(k):
        nodes, rows = grids[p]
        n_h[p] = forcing_table(
            nodes, rows, dt[p], gamma0[p], T[p],
            h_unique[p], hid[p], save[p], data[p], rot[p], gam[p],
        )  # fmt: skip
        own = n_save[p]
        for i in range(own):
            tau[p, i] = i * save_dt[p]
        speed_samples(tau[p, :own], gamma0[p], T[p], gamma[p, :own], gamma_dot[p, :own])
        if with_theta:
            profile_samples(tau[p, :own], gamma0[p], T[p], work[:own], theta[p, :own])
    return n_steps, n_h, h_unique, hid, save, data, rot, gam, tau, gamma, gamma_dot, theta
