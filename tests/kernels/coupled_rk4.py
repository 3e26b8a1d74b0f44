"""RK4 on the coupled form (q, q') of either scene: the lockstep tests' independent solver.

The package runs RK4 in modal coordinates only (``kernels.rk4.solve.rk4_modal_solve``); this
is the same scheme on the physical state, each stage one call of ``rhs.accel``, with the
same nodes, sub-steps, stage times (t, t + h/2, t + h/2 and t + h, the last sub-step ending
on the node itself), monitoring and storage, so the two agree to round-off. Compiled
without numba's cache: a cached copy would keep an old ``rhs`` compiled in.
"""

from __future__ import annotations

import numba
import numpy as np

from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.output import observe_support, start_outputs, store_support, substeps
from hubrod_sweep.kernels.rhs import accel
from hubrod_sweep.kernels.status import OK
from hubrod_sweep.methods import step_limits
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes.outputs import PEAK_NAMES


@numba.njit(error_model="numpy")
def rk4_solve(
    scene, prm, M, A, a, b, y0, t_nodes, save_rows, dt, probe, n_peak, bound, samples, peaks
):
    """Integrate y = (q, q') from t_nodes[0] to t_nodes[-1] with RK4 steps of at most ``dt``.

    Arguments and result as ``rk4_modal_solve``, on the physical state and with the model's
    M, A = M^-1 K0, a, b = M^-1 a in place of its modes.
    """
    ny = y0.shape[0]
    nq = ny // 2
    y = y0.copy()
    kq = np.empty((4, nq))  # the stages' q' and q''
    kv = np.empty((4, nq))
    zq = np.empty(nq)  # the state a stage is evaluated at
    zv = np.empty(nq)
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        for j in range(nsub):
            t = t0 + j * h
            t_end = t_nodes[node + 1] if j == nsub - 1 else t0 + (j + 1) * h
            for stage in range(4):
                c = 0.0 if stage == 0 else (h if stage == 3 else 0.5 * h)
                for i in range(nq):
                    zq[i] = y[i] if stage == 0 else y[i] + c * kq[stage - 1, i]
                    zv[i] = y[nq + i] if stage == 0 else y[nq + i] + c * kv[stage - 1, i]
                    kq[stage, i] = zv[i]
                ts = t if stage == 0 else (t_end if stage == 3 else t + 0.5 * h)
                accel(scene, ts, zq, zv, prm, M, A, a, b, kv[stage])
            for i in range(nq):
                y[i] += h / 6.0 * (kq[0, i] + 2.0 * (kq[1, i] + kq[2, i]) + kq[3, i])
                y[nq + i] += h / 6.0 * (kv[0, i] + 2.0 * (kv[1, i] + kv[2, i]) + kv[3, i])
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[node + 1], samples)
    return OK


SCENE_IDS = {"prescribed": layout.PRESCRIBED, "torque": layout.TORQUE}


def coupled_integrate(scene, inputs, model, prm, grid, probe):
    """What ``methods.rk4.integrate`` returns, by RK4 on the coupled form."""
    A, b = model.derived()
    dt = step_limits.rk4_step(scene, inputs, model)
    n_out, ny = probe.shape
    with_state = np.vstack([probe, np.eye(ny)])  # (the last sample's state: the end state)
    samples = np.full((grid.tau.size, n_out + ny), np.nan)
    peaks = np.zeros(len(PEAK_NAMES))
    status = rk4_solve(
        SCENE_IDS[scene], prm, model.M, A, model.a, b, np.zeros(ny), grid.nodes,
        grid.save_rows, dt, with_state, len(common.MONITORED), common.DIVERGENCE_BOUND,
        samples, peaks,
    )  # fmt: skip
    return int(status), samples[:, :n_out], peaks, samples[-1, n_out:]
