"""Classical fixed-step RK4 over either scene, in the rod's M-orthonormal modal coordinates.

One run is a loop over the nodes (breakpoints of the forcing and sample times, each landed
on exactly), each covered by equal sub-steps; a step is the scene's (``prescribed``,
``torque``), its outputs are monitored after it and stored at the nodes. The costs of a
step that are not arithmetic on the state are taken out:

- the forcing (the speed profile's sin and cos, or the torque's sin) is evaluated twice per
  step, at t + h/2 (shared by stages 2 and 3) and at t + h (which is also stage 1 of the
  next step), not four times; stage 4 is evaluated at t0 + (j + 1) h, at the node itself
  for the last sub-step;
- the steps are inlined (``jit.kernel(inline=True)``): a call that LLVM does not inline
  keeps a reference-count increment and decrement of every array argument, each an atomic
  operation, as dear as the arithmetic of a step at N = 4;
- no slice views made per step, no array swaps: y is updated in place;
- outputs are summed over their nonzero columns only (``output.observe_support``).
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF, P_T, PRESCRIBED
from hubrod_sweep.kernels.output import (
    observe_support,
    start_outputs,
    store_support,
    substeps,
)
from hubrod_sweep.kernels.profiles import speed_profile, torque_profile
from hubrod_sweep.kernels.rk4.prescribed import prescribed_step
from hubrod_sweep.kernels.rk4.stages import N_STAGES
from hubrod_sweep.kernels.rk4.torque import WORK_COLUMNS, torque_step
from hubrod_sweep.kernels.status import OK


@kernel
def forcing(scene, t, prm):
    """The scene's time-dependent input at t: (gamma, gamma') or (torque, 0.0)."""
    if scene == PRESCRIBED:
        return speed_profile(t, prm[P_AMP], prm[P_T])
    return torque_profile(t, prm[P_AMP], prm[P_T]), 0.0


@kernel
def rk4_modal_solve(
    scene, prm, w2, phi_a, y0, t_nodes, save_rows, dt, probe, n_peak, bound, samples, peaks
):
    """Integrate from t_nodes[0] to t_nodes[-1] with RK4 steps of at most ``dt``.

    Parameters
    ----------
    scene : int
        ``layout.PRESCRIBED`` or ``layout.TORQUE``.
    prm : ndarray, shape (N_PARAMS,)
    w2 : ndarray, shape (N,)
        omega_k^2 (``dense_modes.modal_decoupling``).
    phi_a : ndarray, shape (N,)
        phi^T a.
    y0 : ndarray, shape (4N,) or (4N + 2,)
        Initial modal state: (z, s, z', s') (prescribed) or (theta, x, s, gamma, x', s')
        (torque), with c = phi z (phi x), e = phi s; it holds the state at the run's end
        (or at its failure) on return.
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration must land on.
    save_rows : ndarray of int, shape (n_nodes,)
        Row of ``samples`` to fill at each node, or -1.
    dt : float
        Largest step.
    probe : ndarray, shape (n_out, y0.size)
        Outputs are probe @ y (rows on the modal state: ``prescribed.modal_probe``,
        ``torque.torque_modal_probe``).
    n_peak : int
        The first n_peak outputs are monitored at every step.
    bound : float
        Divergence bound on |monitored output|.
    samples : ndarray, shape (n_save, n_out)
        Filled at the save nodes (rows after a failure are left untouched).
    peaks : ndarray, shape (n_peak,) or (n_peak + 1,)
        Largest |output| over the steps, filled; the extra entry: the largest root-moment
        modulus (``output.observe_support``).

    Returns
    -------
    status : int
        A code from ``status``.
    """
    n = w2.shape[0]
    ny = y0.shape[0]
    dp = np.empty(n)  # delta phi_a
    for i in range(n):
        dp[i] = prm[P_DELTA] * phi_a[i]
    y = y0  # (integrated in place: the caller reads the end state)
    # 2-D views of y's rod blocks, made once per run: [0, i] is z_i (z'_i), [1, i] s_i (s'_i);
    # the torque state has theta before them and gamma between
    hub = (ny - 4 * n) // 2
    yq = y[hub : hub + 2 * n].reshape((2, n))
    yv = y[ny - 2 * n :].reshape((2, n))
    work = np.empty((n, WORK_COLUMNS))
    kh = np.empty((N_STAGES, 2))
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    f_start = forcing(scene, t_nodes[0], prm)
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        h6 = h / 6.0
        for j in range(nsub):
            # the last sub-step ends on the node itself, so the forcing there is exact
            t_end = t_nodes[node + 1] if j == nsub - 1 else t0 + (j + 1) * h
            f_mid = forcing(scene, t0 + j * h + 0.5 * h, prm)  # stages 2, 3
            f_end = forcing(scene, t_end, prm)  # stage 4
            if scene == PRESCRIBED:
                prescribed_step(h, h6, f_start, f_mid, f_end, w2, dp, yq, yv)
            else:
                j_eff = prm[P_JEFF]
                torque_step(
                    h, h6, f_start[0], f_mid[0], f_end[0], j_eff, w2, dp, y, yq, yv, work, kh
                )
            f_start = f_end  # stage 1 of the next step
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[node + 1], samples)
    return OK
