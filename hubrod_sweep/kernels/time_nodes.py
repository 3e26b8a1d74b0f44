"""The nodes a time-stepped run lands on: sample times merged with the forcing's breakpoints.

``scenes.time_grid`` in one pass: the sample times k save_dt and the breakpoints (each
sorted) are merged like a stable sort of their concatenation, and a node within ``min_gap``
of the one before it joins it (keeping the earlier time and any sample row).
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel


@kernel
def time_nodes(n_save, save_dt, extra, min_gap):
    """Merged nodes and their sample rows.

    Parameters
    ----------
    n_save : int
        Number of samples, at k save_dt for k < n_save.
    save_dt : float
    extra : ndarray, shape (n_extra,)
        Breakpoints (and the end time), ascending, each in (0, t_end].
    min_gap : float
        Nodes at most this far after the previous one are merged into its node.

    Returns
    -------
    nodes : ndarray, shape (n_nodes,)
    rows : ndarray of int64, shape (n_nodes,)
        Sample row of each node, or -1.
    """
    n_extra = extra.shape[0]
    nodes = np.empty(n_save + n_extra)
    rows = np.empty(n_save + n_extra, dtype=np.int64)
    i = 0
    j = 0
    count = 0
    prev = 0.0
    while i < n_save or j < n_extra:
        if j >= n_extra or (i < n_save and i * save_dt <= extra[j]):
            t = i * save_dt
            r = i
            i += 1
        else:
            t = extra[j]
            r = -1
            j += 1
        if count > 0 and t - prev <= min_gap:
            rows[count - 1] = max(rows[count - 1], r)
        else:
            nodes[count] = t
            rows[count] = r
            count += 1
        prev = t
    return nodes[:count].copy(), rows[:count].copy()
