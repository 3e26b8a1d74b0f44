"""Stable ordering of short arrays, without numba's sort implementations.

``np.argsort(kind="mergesort")`` and ``np.sort`` bring numba's generic sort code into
every kernel that calls them, some 7 s of compile time on a fresh machine for arrays of at
most a few hundred values that arrive nearly sorted (secular roots, a profile's four
breakpoints). Insertion does them in O(n) when they are sorted and keeps ties in order.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel


@kernel
def stable_order(x):
    """The permutation that sorts ``x`` ascending, ties kept in their order (as
    ``np.argsort(x, kind="stable")`` for values that are not NaN).

    Parameters
    ----------
    x : ndarray, shape (n,)

    Returns
    -------
    ndarray of int64, shape (n,)
    """
    n = x.shape[0]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        j = i
        while j > 0 and x[order[j - 1]] > x[i]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    return order
