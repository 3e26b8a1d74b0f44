"""Accelerations of the two time-stepped scenes, in second-order form q'' = g(t, q, q').

Both scenes use the forms A = M^-1 K0 and b = M^-1 a that the caller computes once per
model, so no matrix is factorised during a run.

prescribed (eq. 26), q = (c, e):
    c'' =  2 gamma e' - A c + gamma^2 c + gamma' e + gamma^2 delta b
    e'' = -2 gamma c' - A e + gamma^2 e - gamma' c - gamma' delta b
torque (eq. 23), q = (theta, c, e), q' = (gamma, c', e'): with Rc = M^-1 (c-equation right
side) and Re likewise, eliminating c'' and e'' leaves
    J_eff gamma' = R_theta + (M e)^T Rc - (M c + delta a)^T Re
    c'' = Rc + e gamma',   e'' = Re - (c + delta b) gamma'
where J_eff = eta_H + eta_1 + delta^2 (m_t - a^T b) is constant (MODEL.md).
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF, P_T, PRESCRIBED
from hubrod_sweep.kernels.profiles import speed_profile, torque_profile

# Relative step of the forward-difference Jacobian (about sqrt of machine epsilon).
FD_STEP = 1.4901161193847656e-08


@kernel
def prescribed_accel(t, q, qd, prm, M, A, a, b, out):
    """Accelerations (c'', e'') of the prescribed scene, written into ``out``.

    Parameters
    ----------
    t : float
    q, qd : ndarray, shape (2N,)
        (c, e) and (c', e').
    prm : ndarray, shape (N_PARAMS,)
    M, A : ndarray, shape (N, N)
    a, b : ndarray, shape (N,)
    out : ndarray, shape (2N,)
    """
    n = b.shape[0]
    g, gd = speed_profile(t, prm[P_AMP], prm[P_T])
    g2 = g * g
    d = prm[P_DELTA]
    for i in range(n):
        ac = 0.0
        ae = 0.0
        for j in range(n):
            ac += A[i, j] * q[j]
            ae += A[i, j] * q[n + j]
        ci = q[i]
        ei = q[n + i]
        out[i] = 2.0 * g * qd[n + i] - ac + g2 * ci + gd * ei + g2 * d * b[i]
        out[n + i] = -2.0 * g * qd[i] - ae + g2 * ei - gd * ci - gd * d * b[i]


@kernel
def torque_accel(t, q, qd, prm, M, A, a, b, out):
    """Accelerations (gamma', c'', e'') of the torque scene, written into ``out``.

    Parameters
    ----------
    q, qd : ndarray, shape (2N + 1,)
        (theta, c, e) and (gamma, c', e').
    out : ndarray, shape (2N + 1,)
    Other parameters as in ``prescribed_accel``.
    """
    n = b.shape[0]
    d = prm[P_DELTA]
    g = qd[0]
    g2 = g * g
    torque = torque_profile(t, prm[P_AMP], prm[P_T])
    # R_theta = E - 2 gamma (delta a.c' + c.M c' + e.M e'); the couplings (M e).Rc and
    # (M c + delta a).Re are accumulated in the same pass
    r_theta_sum = 0.0
    coupling = 0.0
    rc = out[1 : n + 1]  # Rc and Re are built in place, then corrected by gamma'
    re = out[n + 1 :]
    for i in range(n):
        ac = 0.0
        ae = 0.0
        for j in range(n):
            ac += A[i, j] * q[1 + j]
            ae += A[i, j] * q[1 + n + j]
        ci = q[1 + i]
        ei = q[1 + n + i]
        rc[i] = 2.0 * g * qd[1 + n + i] + g2 * (d * b[i] + ci) - ac
        re[i] = -2.0 * g * qd[1 + i] + g2 * ei - ae
    for i in range(n):
        mc = 0.0
        me = 0.0
        mcd = 0.0
        med = 0.0
        for j in range(n):
            mc += M[i, j] * q[1 + j]
            me += M[i, j] * q[1 + n + j]
            mcd += M[i, j] * qd[1 + j]
            med += M[i, j] * qd[1 + n + j]
        r_theta_sum += d * a[i] * qd[1 + i] + q[1 + i] * mcd + q[1 + n + i] * med
        coupling += me * rc[i] - (mc + d * a[i]) * re[i]
    gdot = (torque - 2.0 * g * r_theta_sum + coupling) / prm[P_JEFF]
    out[0] = gdot
    for i in range(n):
        rc[i] += q[1 + n + i] * gdot
        re[i] -= (q[1 + i] + d * b[i]) * gdot


@kernel
def accel(scene, t, q, qd, prm, M, A, a, b, out):
    """q'' = g(t, q, q') of ``scene`` (an id from ``layout``), written into ``out``."""
    if scene == PRESCRIBED:
        prescribed_accel(t, q, qd, prm, M, A, a, b, out)
    else:
        torque_accel(t, q, qd, prm, M, A, a, b, out)


@kernel
def accel_jacobian(scene, t, q, qd, prm, M, A, a, b, g0, Jq, Jqd):
    """Jacobians dg/dq and dg/dq' at (t, q, q'), given g0 = g(t, q, q').

    Exact for the prescribed scene (linear); forward differences for the torque scene.

    Parameters
    ----------
    g0 : ndarray, shape (n,)
    Jq, Jqd : ndarray, shape (n, n)
        Filled in place.
    """
    nq = q.shape[0]
    if scene == PRESCRIBED:
        n = nq // 2
        g, gd = speed_profile(t, prm[P_AMP], prm[P_T])
        Jq[:, :] = 0.0
        Jqd[:, :] = 0.0
        for i in range(n):
            for j in range(n):
                Jq[i, j] = -A[i, j]
                Jq[n + i, n + j] = -A[i, j]
            Jq[i, i] += g * g
            Jq[n + i, n + i] += g * g
            Jq[i, n + i] = gd
            Jq[n + i, i] = -gd
            Jqd[i, n + i] = 2.0 * g
            Jqd[n + i, i] = -2.0 * g
        return
    work_q = q.copy()
    work_qd = qd.copy()
    g1 = np.empty(nq)
    for j in range(nq):
        hq = FD_STEP * max(1.0, abs(q[j]))
        work_q[j] = q[j] + hq
        accel(scene, t, work_q, qd, prm, M, A, a, b, g1)
        work_q[j] = q[j]
        for i in range(nq):
            Jq[i, j] = (g1[i] - g0[i]) / hq
        hd = FD_STEP * max(1.0, abs(qd[j]))
        work_qd[j] = qd[j] + hd
        accel(scene, t, q, work_qd, prm, M, A, a, b, g1)
        work_qd[j] = qd[j]
        for i in range(nq):
            Jqd[i, j] = (g1[i] - g0[i]) / hd
