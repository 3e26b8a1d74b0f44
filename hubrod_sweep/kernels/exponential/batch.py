"""A chunk of torque-scene cases by Krogstad steps in one call (``solve``, case after case).

Each case runs ``solve.torque_exponential_solve`` on its rod's modes and its time grid with
arrays of the same types as a call for one case (contiguous rows), so its numbers are those
of that call. One call for the chunk keeps the loop over the cases out of Python and the
GIL released for all of it (worker threads run chunks side by side).
"""

from __future__ import annotations

from hubrod_sweep.kernels.exponential.solve import torque_exponential_solve
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.status import CASE_ERROR


@kernel
def torque_exponential_batch(
    prm, j0, omega, pa, tip_row, root_row, rod_of, nodes, node_start, save_rows, grid_of, dt,
    run, bound, samples, peaks, status, anchor_every,
):  # fmt: skip
    """Run case i of the chunk if ``run[i]``, else give it CASE_ERROR.

    Parameters
    ----------
    prm : ndarray, shape (m, N_PARAMS)
        Each case's parameter vector (``solve.torque_exponential_solve``); ``j0`` (m,).
    omega, pa, tip_row, root_row : ndarray, shape (n_rods, N)
        The rods' modes (``solve.torque_exponential_solve``); case i uses row ``rod_of[i]``.
    nodes, save_rows : ndarray, shape (total_nodes,)
        The time grids' nodes and sample rows end to end: grid g is
        ``node_start[g]:node_start[g + 1]``; case i runs on grid ``grid_of[i]``.
    dt : ndarray, shape (m,)
        Each case's largest step.
    run : ndarray of bool, shape (m,)
    bound : float
        Divergence bound on the monitored outputs.
    samples : ndarray, shape (m, n_rows, width)
        Case i's sample rows (``solve.torque_exponential_solve``).
    peaks : ndarray, shape (m, 4) or (m, 5)
    status : ndarray of int64, shape (m,)
        Filled.
    anchor_every : int
    """
    for i in range(prm.shape[0]):
        if not run[i]:
            status[i] = CASE_ERROR
            continue
        b = rod_of[i]
        g = grid_of[i]
        start, stop = node_start[g], node_start[g + 1]
        status[i] = torque_exponential_solve(
            prm[i], j0[i], omega[b], pa[b], tip_row[b], root_row[b], nodes[start:stop],
            save_rows[start:stop], dt[i], bound, samples[i], peaks[i], anchor_every,
        )  # fmt: skip
