"""The torque scene from rest by Krogstad steps (``krogstad``): the run and its outputs.

The cos and sin of theta and of the torque pulse's phase at a step's start are turned from
those of the step before (``rotation.turned``, ``profiles.torque_drive_stages``) and made
anew by libm every ANCHOR_EVERY steps: libm calls would be most of a step's fixed cost.
Steps of one length share one set of coefficients (``krogstad.krogstad_coefficients``).
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.exponential.krogstad import (
    N_COEF,
    krogstad_coefficients,
    krogstad_step,
    stage_rates,
)
from hubrod_sweep.kernels.exponential.rotation import turned
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_T
from hubrod_sweep.kernels.output import LARGEST_FLOAT, substeps
from hubrod_sweep.kernels.profiles import pulse_phase, torque_drive, torque_drive_stages
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK

# Columns of a sample row: the monitored outputs, theta, gamma, then (with the state) the
# rotating-frame modal coordinates x, s (c = phi x, e = phi s) and their rates.
N_SAMPLE_HEAD = 6
# cos and sin of theta and of the pulse's phase are turned from one step to the next and
# made anew by libm every ANCHOR_EVERY steps: each turn adds a few ulp of error, which
# the anchor keeps from building up over a long run.
ANCHOR_EVERY = 16
# Steps within this relative difference share one set of coefficients: sample spacings
# differ by round-off, and coefficients made for h + 1e-16 h change the step by as little.
H_REUSE = 1e-12


@kernel(sums=True)
def _observe(cos_t, sin_t, q, tip_row, root_row, bound, peaks, out):
    """Monitored outputs of the state (q: shape (2, N), as ``krogstad_step``'s) into
    out[0:4]; peaks updated (peaks[4], if there, the root moment's modulus); status."""
    tr = ti = rr = ri = 0.0
    for k in range(q.shape[1]):
        tr += tip_row[k] * q[0, k]
        ti += tip_row[k] * q[1, k]
        rr += root_row[k] * q[0, k]
        ri += root_row[k] * q[1, k]
    out[0] = tr * cos_t + ti * sin_t  # (times e^{-i theta})
    out[1] = ti * cos_t - tr * sin_t
    out[2] = rr * cos_t + ri * sin_t
    out[3] = ri * cos_t - rr * sin_t
    for r in range(4):
        a = abs(out[r])
        if not a <= LARGEST_FLOAT:
            return NONFINITE
        if a > peaks[r]:
            peaks[r] = a
        if a > bound:
            return DIVERGED
    if peaks.shape[0] > 4:
        m2 = out[2] * out[2] + out[3] * out[3]
        if m2 > peaks[4] * peaks[4]:
            peaks[4] = math.sqrt(m2)
    return OK


@kernel
def _store(theta, c, s, q, v, pa, w2pa, prm, j0, p, torque, head, row, samples):
    """Sample row ``row``: the monitored outputs (``head``), theta, gamma, and the state if
    ``samples`` has room for it (x + i s = e^{-i theta} q, x' + i s' = e^{-i theta} (q' -
    i gamma q)); c, s: cos and sin of theta; p, torque: the drive at the sample's time; q,
    v: shape (2, N), as ``krogstad_step``'s."""
    gamma, _, _ = stage_rates(c, s, q[0], q[1], v[0], v[1], pa, w2pa, prm, j0, p, torque)
    for r in range(4):
        samples[row, r] = head[r]
    samples[row, 4] = theta
    samples[row, 5] = gamma
    n = q.shape[1]
    if samples.shape[1] >= N_SAMPLE_HEAD + 4 * n:
        for k in range(n):
            qr, qi = q[0, k], q[1, k]
            dr, di = v[0, k] + gamma * qi, v[1, k] - gamma * qr  # q' - i gamma q
            o = N_SAMPLE_HEAD + k
            samples[row, o] = qr * c + qi * s
            samples[row, o + n] = qi * c - qr * s
            samples[row, o + 2 * n] = dr * c + di * s
            samples[row, o + 3 * n] = di * c - dr * s


@kernel(sums=True)
def torque_exponential_solve(
    prm, j0, omega, pa, tip_row, root_row, t_nodes, save_rows, dt, bound, samples, peaks,
    anchor_every,
):  # fmt: skip
    """The torque scene from rest by Krogstad steps (module docstring).

    Parameters
    ----------
    prm : ndarray, shape (N_PARAMS,)
        E0, T, delta, J_eff at P_AMP, P_T, P_DELTA, P_JEFF.
    j0 : float
        eta_H + eta_1 + delta^2 m_t.
    omega, pa : ndarray, shape (N,)
        Rest frequencies and phi^T a of ``dense_modes.modal_decoupling``.
    tip_row, root_row : ndarray, shape (N,)
        The tip and root-moment rows on the modal coordinates (row @ phi).
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration lands on.
    save_rows : ndarray of int, shape (n_nodes,)
        Row of ``samples`` to fill at each node, or -1.
    dt : float
        Largest step.
    bound : float
        Divergence bound on the monitored outputs.
    samples : ndarray, shape (n_save, N_SAMPLE_HEAD) or (n_save, N_SAMPLE_HEAD + 4N)
        Filled at the save nodes: tip_v, tip_w, root_mv, root_mw, theta, gamma (and the
        rotating-frame modal state x, s, x', s' if there is room).
    peaks : ndarray, shape (4,) or (5,)
        Largest |monitored output| over the steps, filled (and the largest root-moment
        modulus |root_mv + i root_mw| in the fifth).
    anchor_every : int
        cos and sin of theta and of the pulse's phase are turned from one step to the next
        (``rotation.turned``, ``profiles.torque_drive_stages``) and made anew by libm
        every this many steps (ANCHOR_EVERY; 1: at every step).

    Returns
    -------
    status : int
    """
    n = omega.shape[0]
    q = np.zeros((2, n))  # (real and imaginary rows: ``krogstad_step``)
    v = np.zeros((2, n))
    w2pa = np.empty(n)
    for k in range(n):
        w2pa[k] = omega[k] * omega[k] * pa[k]
    work = np.empty((12, n))
    coef = np.empty((N_COEF, n))
    head = np.zeros(4)
    peaks[:] = 0.0
    theta = 0.0
    cos_t, sin_t = 1.0, 0.0
    drive = np.empty((3, 2))
    if save_rows[0] >= 0:
        p, torque = torque_drive(t_nodes[0], prm[P_AMP], prm[P_T])
        _store(theta, cos_t, sin_t, q, v, pa, w2pa, prm, j0, p, torque, head, save_rows[0], samples)
    h_coef = -1.0  # the step the coefficients were made for
    cos_half, sin_half = 1.0, 0.0
    cos_p, sin_p = 1.0, 0.0  # of the pulse's phase at the step's start
    count = 0  # steps made
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        if abs(h - h_coef) > H_REUSE * h:  # (the sample spacings differ by round-off)
            krogstad_coefficients(omega, h, pa, coef)
            h_coef = h
            half = math.pi * h / prm[P_T]  # (the torque pulse's phase over h / 2)
            cos_half, sin_half = math.cos(half), math.sin(half)
        for j in range(nsub):
            t = t0 + j * h
            if count % anchor_every == 0:  # (cos and sin anew from libm: no drift)
                cos_t, sin_t = math.cos(theta), math.sin(theta)
                cos_p, sin_p = pulse_phase(t, prm[P_T])
            count += 1
            cos_p, sin_p = torque_drive_stages(
                t, h, prm[P_AMP], prm[P_T], cos_half, sin_half, cos_p, sin_p, drive
            )
            start = theta
            theta = krogstad_step(
                h, theta, cos_t, sin_t, q, v, coef, pa, w2pa, prm, j0, drive, work
            )
            cos_t, sin_t = turned(start, cos_t, sin_t, theta - start)
            status = _observe(cos_t, sin_t, q, tip_row, root_row, bound, peaks, head)
            if status != OK:
                return status
        row = save_rows[node + 1]
        if row >= 0:  # (the drive at the node: the last step's end, drive[2])
            p, torque = drive[2, 0], drive[2, 1]
            _store(theta, cos_t, sin_t, q, v, pa, w2pa, prm, j0, p, torque, head, row, samples)
    return OK
