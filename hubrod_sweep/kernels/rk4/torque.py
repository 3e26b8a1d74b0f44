"""The RK4 step of the torque scene in M-orthonormal modal coordinates: O(N) per stage.

Coupled, a stage evaluates ``rhs.torque_rates``: the products A c, A e (A = M^-1 K0) and
M c, M e, M c', M e' are six N x N matrix-vector products, the whole cost of a stage once
N passes a few modes. With the modes of ``dense_modes.modal_decoupling`` (phi^T M phi = I,
phi^T K0 phi = diag(omega^2), phi_a = phi^T a) and c = phi x, e = phi s:

    M^-1 = phi phi^T,   A phi = phi diag(omega^2),   b = M^-1 a = phi phi_a,

so the rod's free accelerations Rc = phi Rx, Re = phi Rs are per mode,
    Rx =  2 gamma s' + gamma^2 (delta phi_a + x) - omega^2 x
    Rs = -2 gamma x' + gamma^2 s - omega^2 s,
and every M-weighted product of the hub equation is a plain dot product:
    delta a.c' + c.M c' + e.M e' = delta phi_a.x' + x.x' + s.s'
    (M e).Rc - (M c + delta a).Re = s.Rx - (x + delta phi_a).Rs
    J_eff gamma' = E - 2 gamma (first) + (second)
    x'' = Rx + s gamma',   s'' = Rs - (x + delta phi_a) gamma',   theta' = gamma.
Unlike the prescribed scene (``prescribed``) the modes do not fall apart: gamma' depends on
all of them through the two sums, and each mode's acceleration on gamma'. A stage is
therefore a pass over the modes that forms the stage state, Rx, Rs and the two sums, then
gamma', then each mode's Euler terms (s gamma', -(x + delta phi_a) gamma'). The last part is
folded into the next stage's pass (mode k's next stage state needs only mode k's rates)
and, for stage 4, into the update: five O(N) passes per step. The work array is mode-major
(one row per mode), so each pass runs on a few base pointers with indices that are loop
counters or constants (no negative-index selects, no register spills).

RK4 commutes with a constant linear change of variables, so this is RK4 on the coupled
form to round-off, with the same stability limit (the stages are the same linear
combinations, in another basis). The state is laid out as the physical one, y = (theta, x,
s, gamma, x', s'), so the outputs are ``probe @ y`` with the rod's blocks of each probe row
multiplied by phi (``torque_modal_probe``). At N = 24 the float64 eigenvectors
(``dense_modes.modal_decoupling``, accurate to ~1e-12 there) change the problem by about
2e-12 of the root moments; with the basis in 40 digits the step is as close to RK4 in
80-bit arithmetic as the coupled form is.

The hub couples every mode to every other (through gamma' and the delta phi_a gamma'
forcing), so from rest no mode decays into subnormal numbers; ``stages.UNDERFLOW_GUARD`` is
kept for the modes nothing drives (delta = 0 with a vibrating initial state).
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.rk4.stages import N_STAGES, flushed, rk4_update

# Rod blocks of the torque state (c, e, c', e') or (x, s, x', s'), N entries each.
N_ROD_BLOCKS = 4
# Columns of a mode's row of the work array: the rates (x', s', x'', s'') of stage k (0..3)
# in columns 4 k .. 4 k + 3, then x, s of the last stage evaluated (for its Euler terms).
WORK_COLUMNS = N_STAGES * N_ROD_BLOCKS + 2


@kernel(inline=True)
def torque_step(h, h6, torque_1, torque_2, torque_4, j_eff, w2, dp, y, yq, yv, work, kh):
    """One RK4 step of the hub and every mode, in place.

    ``y``: the state (theta, x, s, gamma, x', s'); ``yq``, ``yv``: its rod blocks (x, s) and
    (x', s') as rows (views, shape (2, N)). ``torque_1``, ``torque_2``, ``torque_4``: the
    torque at t, t + h/2 and t + h; ``dp``: delta phi_a; ``h6`` = h / 6. ``work`` (shape (N,
    WORK_COLUMNS)) and ``kh`` (shape (N_STAGES, 2): theta' and gamma' of each stage) are
    work space.
    """
    n = w2.shape[0]
    nq = 2 * n + 1
    zo = N_STAGES * N_ROD_BLOCKS
    last = (N_STAGES - 1) * N_ROD_BLOCKS
    # stage 1 at (t, y): Rx, Rs and the two sums of the hub equation
    g = y[nq]
    cor = 2.0 * g
    cen = g * g
    r_theta_sum = 0.0
    coupling = 0.0
    for i in range(n):
        x = yq[0, i]
        s = yq[1, i]
        u = yv[0, i]
        v = yv[1, i]
        f = dp[i]
        rx = cor * v + cen * (f + x) - w2[i] * x
        rs = -cor * u + cen * s - w2[i] * s
        r_theta_sum += f * u + x * u + s * v
        coupling += s * rx - (x + f) * rs
        work[i, 0] = u
        work[i, 1] = v
        work[i, 2] = rx  # x'' and s'' lack their Euler terms until gamma' is known
        work[i, 3] = rs
        work[i, zo] = x
        work[i, zo + 1] = s
    gd = (torque_1 - cor * r_theta_sum + coupling) / j_eff
    kh[0, 0] = g
    kh[0, 1] = gd
    # stages 2, 3, 4 at y + h/2 k1, y + h/2 k2, y + h k3
    for stage in range(1, N_STAGES):
        torque = torque_4 if stage == N_STAGES - 1 else torque_2
        c = h if stage == N_STAGES - 1 else 0.5 * h
        p = N_ROD_BLOCKS * (stage - 1)
        o = N_ROD_BLOCKS * stage
        g = y[nq] + c * kh[stage - 1, 1]
        cor = 2.0 * g
        cen = g * g
        r_theta_sum = 0.0
        coupling = 0.0
        for i in range(n):
            # the previous stage's Euler terms: its rates of mode i are then complete
            ax = work[i, p + 2] + work[i, zo + 1] * gd
            a_s = work[i, p + 3] - (work[i, zo] + dp[i]) * gd
            work[i, p + 2] = ax
            work[i, p + 3] = a_s
            x = yq[0, i] + c * work[i, p]
            s = yq[1, i] + c * work[i, p + 1]
            u = yv[0, i] + c * ax
            v = yv[1, i] + c * a_s
            f = dp[i]
            rx = cor * v + cen * (f + x) - w2[i] * x
            rs = -cor * u + cen * s - w2[i] * s
            r_theta_sum += f * u + x * u + s * v
            coupling += s * rx - (x + f) * rs
            work[i, o] = u
            work[i, o + 1] = v
            work[i, o + 2] = rx
            work[i, o + 3] = rs
            work[i, zo] = x
            work[i, zo + 1] = s
        gd = (torque - cor * r_theta_sum + coupling) / j_eff
        kh[stage, 0] = g
        kh[stage, 1] = gd
    # stage 4's Euler terms and the update, mode by mode
    for i in range(n):
        work[i, last + 2] += work[i, zo + 1] * gd
        work[i, last + 3] -= (work[i, zo] + dp[i]) * gd
        yq[0, i], yq[1, i], yv[0, i], yv[1, i] = flushed(
            rk4_update(yq[0, i], work[i, 0], work[i, 4], work[i, 8], work[i, 12], h6),
            rk4_update(yq[1, i], work[i, 1], work[i, 5], work[i, 9], work[i, 13], h6),
            rk4_update(yv[0, i], work[i, 2], work[i, 6], work[i, 10], work[i, 14], h6),
            rk4_update(yv[1, i], work[i, 3], work[i, 7], work[i, 11], work[i, 15], h6),
        )
    y[0] = rk4_update(y[0], kh[0, 0], kh[1, 0], kh[2, 0], kh[3, 0], h6)
    y[nq] = rk4_update(y[nq], kh[0, 1], kh[1, 1], kh[2, 1], kh[3, 1], h6)


@kernel
def torque_modal_probe(probe, phi):
    """Output rows on the modal torque state: probe @ blockdiag(1, phi, phi, 1, phi, phi).

    Parameters
    ----------
    probe : ndarray, shape (n_out, 4N + 2)
        Rows on y = (theta, c, e, gamma, c', e'), with c = phi x, e = phi s.
    phi : ndarray, shape (N, N)

    Returns
    -------
    ndarray, shape (n_out, 4N + 2)
        Rows on y = (theta, x, s, gamma, x', s'): the theta and gamma entries are copied, a
        block of zeros stays exactly zero, so each row keeps its support
        (``output.row_support``).
    """
    n = phi.shape[0]
    nq = 2 * n + 1
    n_out = probe.shape[0]
    out = np.zeros((n_out, 2 * nq))
    for r in range(n_out):
        out[r, 0] = probe[r, 0]
        out[r, nq] = probe[r, nq]
        for block in range(N_ROD_BLOCKS):
            # c, e at 1, 1 + N; c', e' at nq + 1, nq + 1 + N
            o = 1 + (block % 2) * n + (block // 2) * nq
            for j in range(n):
                acc = 0.0
                for i in range(n):
                    acc += probe[r, o + i] * phi[i, j]
                out[r, o + j] = acc
    return out
