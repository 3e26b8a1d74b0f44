"""The forcing tables of several speed profiles in one kernel call.

``fixed_axes.forcing_tables`` used to build each profile's time grid, count its steps,
allocate its arrays and fill them with a handful of small calls per profile; that fixed
work was about 20 us a profile, as much as filling an 800-step table. Here the whole list
is one call: grids (``time_nodes``, the merge of ``scenes.time_grid``), step counts,
tables (``modal_batch.forcing_table``) and the speed samples, padded to the longest.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.fixed_axes import N_DATA, profile_samples
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal_batch import count_steps, forcing_table
from hubrod_sweep.kernels.ordering import stable_order
from hubrod_sweep.kernels.profiles import speed_samples
from hubrod_sweep.kernels.time_nodes import time_nodes

# Breakpoints of a speed profile besides t_end: T, 2T, 3T (eq. 27).
N_BREAKS = 3


@kernel
def _grid(T, t_end, save_dt, min_gap):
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
        The profiles (``fixed_axes.PROFILE_KEYS``).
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
        profile's own samples, theta 0): the fields of ``fixed_axes.ForcingTables``.
    """
    k = gamma0.shape[0]
    n_save = np.empty(k, dtype=np.int64)
    n_nodes = np.empty(k, dtype=np.int64)
    n_steps = np.empty(k, dtype=np.int64)
    grids = []
    for p in range(k):
        n_save[p], (nodes, rows) = _grid(T[p], t_end[p], save_dt[p], node_merge * dt[p])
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
