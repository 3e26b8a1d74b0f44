"""Classical fixed-step RK4 over the scenes' first-order form y = (q, q')."""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.output import observe, store, substeps
from hubrod_sweep.kernels.rhs import accel
from hubrod_sweep.kernels.status import OK


@kernel
def derivative(scene, t, y, prm, M, A, a, b, out):
    """y' = (q', g(t, q, q')) for y = (q, q'), written into ``out``."""
    nq = y.shape[0] // 2
    out[:nq] = y[nq:]
    accel(scene, t, y[:nq], y[nq:], prm, M, A, a, b, out[nq:])


@kernel
def rk4_step(scene, t, h, y, prm, M, A, a, b, y_new, k1, k2, k3, k4, tmp):
    """One classical RK4 step from (t, y) to t + h; the result goes into ``y_new``.

    ``y`` is not modified; k1..k4 and tmp are work arrays of the state's shape.
    """
    ny = y.shape[0]
    derivative(scene, t, y, prm, M, A, a, b, k1)
    for i in range(ny):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    derivative(scene, t + 0.5 * h, tmp, prm, M, A, a, b, k2)
    for i in range(ny):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    derivative(scene, t + 0.5 * h, tmp, prm, M, A, a, b, k3)
    for i in range(ny):
        tmp[i] = y[i] + h * k3[i]
    derivative(scene, t + h, tmp, prm, M, A, a, b, k4)
    for i in range(ny):
        y_new[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@kernel
def rk4_solve(
    scene, prm, M, A, a, b, y0, t_nodes, save_rows, dt, probe, n_peak, bound, samples, peaks
):
    """Integrate from t_nodes[0] to t_nodes[-1] with RK4 steps of at most ``dt``.

    Every node is landed on exactly (breakpoints of the forcing and sample times).

    Parameters
    ----------
    scene : int
        ``layout.PRESCRIBED`` or ``layout.TORQUE``.
    prm : ndarray, shape (N_PARAMS,)
    M, A : ndarray, shape (N, N)
    a, b : ndarray, shape (N,)
    y0 : ndarray, shape (ny,)
        Initial state (q, q').
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration must land on.
    save_rows : ndarray of int, shape (n_nodes,)
        Row of ``samples`` to fill at each node, or -1.
    dt : float
        Largest step.
    probe : ndarray, shape (n_out, ny)
        Outputs are probe @ y.
    n_peak : int
        The first n_peak outputs are monitored at every step.
    bound : float
        Divergence bound on |monitored output|.
    samples : ndarray, shape (n_save, n_out)
        Filled at the save nodes (rows after a failure are left untouched).
    peaks : ndarray, shape (n_peak,)
        Largest |output| over the steps, filled.

    Returns
    -------
    status : int
        A code from ``status``.
    """
    ny = y0.shape[0]
    y = y0.copy()
    y_new = np.empty(ny)
    k1 = np.empty(ny)
    k2 = np.empty(ny)
    k3 = np.empty(ny)
    k4 = np.empty(ny)
    tmp = np.empty(ny)
    peaks[:] = 0.0
    status = observe(probe, n_peak, y, bound, peaks)
    if status != OK:
        return status
    if save_rows[0] >= 0:
        store(probe, y, save_rows[0], samples)
    for k in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[k]
        span = t_nodes[k + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        for j in range(nsub):
            rk4_step(scene, t0 + j * h, h, y, prm, M, A, a, b, y_new, k1, k2, k3, k4, tmp)
            y, y_new = y_new, y
            status = observe(probe, n_peak, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[k + 1] >= 0:
            store(probe, y, save_rows[k + 1], samples)
    return OK
