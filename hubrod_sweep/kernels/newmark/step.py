"""Newmark's method on q'' = g(t, q, q'), with a Newton (chord) solve of each step.

Average acceleration (newmark_beta = 1/4, newmark_gamma = 1/2) is unconditionally stable
for the linear scene and second-order accurate. The unknown of a step is the new
acceleration x; the residual x - g(t1, q1(x), q1'(x)) is driven to zero with the Jacobian
I - h^2 beta dg/dq - h gamma dg/dq' factorised once per step. The prescribed scene is linear,
so its exact Jacobian converges in one iteration; the torque scene's state-dependent mass
matrix needs a few.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.newmark.lu import lu_factor, lu_solve
from hubrod_sweep.kernels.output import (
    observe_support,
    start_outputs,
    store_support,
    substeps,
)
from hubrod_sweep.kernels.rhs import accel, accel_jacobian
from hubrod_sweep.kernels.status import NEWTON_FAILED, NONFINITE, OK

# Average-acceleration parameters (trapezoidal rule): unconditionally stable, order 2.
NEWMARK_BETA = 0.25
NEWMARK_GAMMA = 0.5
# Newton stops when the step changes q and q' by at most NEWTON_TOL relative (max-norm) ...
NEWTON_TOL = 1e-12
# ... or gives up after this many iterations.
NEWTON_MAX_ITER = 25
# A factorisation kept from earlier steps is rebuilt when it needs more iterations than this.
REFRESH_AFTER = 3
# ... or when the step size differs by more than this fraction from the one it was built for.
JAC_STEP_CHANGE = 0.01


@kernel(inline=True)
def _corrected(qs, qds, x, hb, hg, q1, qd1):
    """The step's new state for the acceleration x: q1 = qs + h^2 beta x, q1' = qds + h gamma x.

    ``qs``, ``qds``: the parts known before the new acceleration (the predictors).
    """
    for i in range(x.shape[0]):
        q1[i] = qs[i] + hb * x[i]
        qd1[i] = qds[i] + hg * x[i]


@kernel
def newmark_step(
    scene, t1, h, q, qd, acc, prm, M, A, a, b, nm_beta, nm_gamma, tol, max_iter,
    q1, qd1, x, g, qs, qds, Jq, Jqd, Jmat, piv, jac_h, dx,
):  # fmt: skip
    """One Newmark step to time ``t1``; new (q, q', q'') go into (q1, qd1, x).

    The inputs q, qd, acc are not modified. ``Jmat``/``piv`` carry the LU factors of the
    iteration matrix between steps and ``jac_h[0]`` the step they were built for (0: none):
    a factorisation is reused while it converges within ``REFRESH_AFTER`` iterations and is
    rebuilt at the current iterate otherwise (chord method). Other arrays are work space.

    Returns
    -------
    status : int
    """
    nq = q.shape[0]
    hb = h * h * nm_beta
    hg = h * nm_gamma
    for i in range(nq):
        qs[i] = q[i] + h * qd[i] + h * h * (0.5 - nm_beta) * acc[i]
        qds[i] = qd[i] + h * (1.0 - nm_gamma) * acc[i]
        x[i] = acc[i]
    _corrected(qs, qds, x, hb, hg, q1, qd1)
    accel(scene, t1, q1, qd1, prm, M, A, a, b, g)
    # a factorisation for a step within JAC_STEP_CHANGE of h still converges (chord method)
    refresh = abs(jac_h[0] - h) > JAC_STEP_CHANGE * h
    fresh = False
    for it in range(max_iter):
        if refresh:
            accel_jacobian(scene, t1, q1, qd1, prm, M, A, a, b, g, Jq, Jqd)
            for i in range(nq):
                for j in range(nq):
                    Jmat[i, j] = -hb * Jq[i, j] - hg * Jqd[i, j]
                Jmat[i, i] += 1.0
            if not lu_factor(Jmat, piv):
                jac_h[0] = 0.0
                return NEWTON_FAILED
            jac_h[0] = h
            refresh = False
            fresh = True
        for i in range(nq):
            dx[i] = g[i] - x[i]
        lu_solve(Jmat, piv, dx)
        step = 0.0
        for i in range(nq):
            x[i] += dx[i]
            step = max(step, abs(dx[i]))
        _corrected(qs, qds, x, hb, hg, q1, qd1)
        if not np.isfinite(step):
            return NONFINITE
        accel(scene, t1, q1, qd1, prm, M, A, a, b, g)
        # converged when the change of the new state, not of the acceleration, is below
        # tol: the acceleration carries the round-off of A q (|A| ~ lambda_N^4) itself
        q_size = 0.0
        qd_size = 0.0
        for i in range(nq):
            q_size = max(q_size, abs(q1[i]))
            qd_size = max(qd_size, abs(qd1[i]))
        if hb * step <= tol * q_size and hg * step <= tol * qd_size:
            return OK
        if not fresh and it + 1 >= REFRESH_AFTER:
            refresh = True
    return NEWTON_FAILED


@kernel
def newmark_solve(
    scene, prm, M, A, a, b, y0, t_nodes, save_rows, dt, probe, n_peak, bound,
    nm_beta, nm_gamma, tol, max_iter, samples, peaks,
):  # fmt: skip
    """Integrate with Newmark steps of at most ``dt``, landing on every node.

    Parameters
    ----------
    scene : int
        ``layout.PRESCRIBED`` or ``layout.TORQUE``.
    prm : ndarray, shape (N_PARAMS,)
    M, A : ndarray, shape (N, N)
    a, b : ndarray, shape (N,)
    y0 : ndarray, shape (ny,)
        Initial state (q, q'); it holds the state at the run's end (or after the last
        step that converged) on return.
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
    nm_beta, nm_gamma : float
        Newmark's parameters.
    tol : float
        Newton's tolerance (relative change of q and q', max-norm).
    max_iter : int
        Newton's iteration cap.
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
    ny = y0.shape[0]
    nq = ny // 2
    q = y0[:nq].copy()
    qd = y0[nq:].copy()
    acc = np.empty(nq)
    accel(scene, t_nodes[0], q, qd, prm, M, A, a, b, acc)
    q1 = np.empty(nq)
    qd1 = np.empty(nq)
    x = np.empty(nq)
    g = np.empty(nq)
    qs = np.empty(nq)
    qds = np.empty(nq)
    Jq = np.empty((nq, nq))
    Jqd = np.empty((nq, nq))
    Jmat = np.empty((nq, nq))
    piv = np.empty(nq, dtype=np.int64)
    jac_h = np.zeros(1)
    dx = np.empty(nq)
    y = y0  # (the state after each step: the caller reads the end state)
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    for k in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[k]
        span = t_nodes[k + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        for j in range(nsub):
            status = newmark_step(
                scene, t0 + (j + 1) * h, h, q, qd, acc, prm, M, A, a, b, nm_beta, nm_gamma,
                tol, max_iter, q1, qd1, x, g, qs, qds, Jq, Jqd, Jmat, piv, jac_h, dx,
            )  # fmt: skip
            if status != OK:
                return status
            q, q1 = q1, q
            qd, qd1 = qd1, qd
            acc, x = x, acc
            y[:nq] = q
            y[nq:] = qd
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[k + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[k + 1], samples)
    return OK
