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
where J_eff = eta_H + eta_1 + delta^2 (m_t - a^T b) is constant (docs/model.md, "Torque scene").

``prescribed_rates`` / ``torque_rates`` take the forcing already evaluated (gamma, gamma'
or the torque); ``accel`` evaluates it at t and calls them.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF, P_T, PRESCRIBED
from hubrod_sweep.kernels.profiles import speed_profile, torque_profile

# Relative step of the forward-difference Jacobian (about sqrt of machine epsilon).
FD_STEP = 1.4901161193847656e-08


# Offset of the rod's entries (c, e or c', e') in the torque scene's q and q', after theta
# and gamma.
ROD = 1


@kernel
def prescribed_rates(g, gd, d, q, qd, A, b, out):
    """Accelerations (c'', e'') of the prescribed scene for given gamma, gamma'.

    Parameters
    ----------
    g, gd : float
        Speed ratio gamma and its rate gamma'.
    d : float
        Eccentricity delta.
    q, qd : ndarray, shape (2N,)
        (c, e) and (c', e').
    A : ndarray, shape (N, N)
    b : ndarray, shape (N,)
    out : ndarray, shape (2N,)
        (c'', e''), written.
    """
    n = b.shape[0]
    g2 = g * g
    for i in range(n):
        # c and e share A: one pass over its row gives both products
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
def torque_rates(torque, d, j_eff, q, qd, M, A, a, b, out):
    """Accelerations (gamma', c'', e'') of the torque scene for a given hub torque.

    Parameters
    ----------
    torque : float
        Torque ratio E at the current time.
    d, j_eff : float
        Eccentricity delta and the constant coefficient J_eff of gamma'.
    q, qd : ndarray, shape (2N + 1,)
        (theta, c, e) and (gamma, c', e').
    M, A : ndarray, shape (N, N)
    a, b : ndarray, shape (N,)
    out : ndarray, shape (2N + 1,)
        (gamma', c'', e''), written.
    """
    # three small kernels rather than one: numba then drops every reference-count update
    # on the arrays (it keeps them in a function this size, at a cost of a few atomic
    # operations per call, as dear as the arithmetic at N = 4)
    g = qd[0]
    _free_rod_rates(g, d, q, qd, A, b, out)
    r_theta_sum, coupling = _hub_coupling(d, q, qd, M, a, out)
    gdot = (torque - 2.0 * g * r_theta_sum + coupling) / j_eff
    out[0] = gdot
    _add_hub_rate(gdot, d, q, b, out)


@kernel
def _free_rod_rates(g, d, q, qd, A, b, out):
    """Rc, Re (the rod's accelerations at gamma' = 0) into the rod's entries of ``out``."""
    n = b.shape[0]
    g2 = g * g
    for i in range(n):
        ac = 0.0
        ae = 0.0
        for j in range(n):
            ac += A[i, j] * q[ROD + j]
            ae += A[i, j] * q[ROD + n + j]
        ci = q[ROD + i]
        ei = q[ROD + n + i]
        out[ROD + i] = 2.0 * g * qd[ROD + n + i] + g2 * (d * b[i] + ci) - ac
        out[ROD + n + i] = -2.0 * g * qd[ROD + i] + g2 * ei - ae


@kernel
def _hub_coupling(d, q, qd, M, a, out):
    """delta a.c' + c.M c' + e.M e' and (M e).Rc - (M c + delta a).Re, in one pass over M.

    The hub equation reads J_eff gamma' = E - 2 gamma (first) + (second); Rc, Re are the
    rod's entries of ``out`` (``_free_rod_rates``).
    """
    n = a.shape[0]
    r_theta_sum = 0.0
    coupling = 0.0
    for i in range(n):
        mc = 0.0
        me = 0.0
        mcd = 0.0
        med = 0.0
        for j in range(n):
            mc += M[i, j] * q[ROD + j]
            me += M[i, j] * q[ROD + n + j]
            mcd += M[i, j] * qd[ROD + j]
            med += M[i, j] * qd[ROD + n + j]
        r_theta_sum += d * a[i] * qd[ROD + i] + q[ROD + i] * mcd + q[ROD + n + i] * med
        coupling += me * out[ROD + i] - (mc + d * a[i]) * out[ROD + n + i]
    return r_theta_sum, coupling


@kernel
def _add_hub_rate(gdot, d, q, b, out):
    """c'' = Rc + e gamma', e'' = Re - (c + delta b) gamma', in place in ``out``."""
    n = b.shape[0]
    for i in range(n):
        out[ROD + i] += q[ROD + n + i] * gdot
        out[ROD + n + i] -= (q[ROD + i] + d * b[i]) * gdot


@kernel
def accel(scene, t, q, qd, prm, M, A, a, b, out):
    """q'' = g(t, q, q') of ``scene`` (an id from ``layout``), written into ``out``.

    Parameters
    ----------
    scene : int
    t : float
    q, qd : ndarray, shape (2N,) or (2N + 1,)
        (c, e) and (c', e') (prescribed), or (theta, c, e) and (gamma, c', e') (torque).
    prm : ndarray, shape (N_PARAMS,)
    M, A : ndarray, shape (N, N)
    a, b : ndarray, shape (N,)
    out : ndarray, shape of q
    """
    if scene == PRESCRIBED:
        g, gd = speed_profile(t, prm[P_AMP], prm[P_T])
        prescribed_rates(g, gd, prm[P_DELTA], q, qd, A, b, out)
    else:
        torque = torque_profile(t, prm[P_AMP], prm[P_T])
        torque_rates(torque, prm[P_DELTA], prm[P_JEFF], q, qd, M, A, a, b, out)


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
