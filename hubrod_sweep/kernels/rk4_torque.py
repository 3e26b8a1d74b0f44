"""RK4 on the torque scene in M-orthonormal modal coordinates: O(N) per stage, not O(N^2).

The coupled ``rk4.rk4_solve`` evaluates ``rhs.torque_rates`` at every stage: the products
A c, A e (A = M^-1 K0) and M c, M e, M c', M e' are six N x N matrix-vector products, the
whole cost of a stage once N passes a few modes. With the modes of ``bases.modal_decoupling``
(phi^T M phi = I, phi^T K0 phi = diag(omega^2), phi_a = phi^T a) and c = phi x, e = phi s:

    M^-1 = phi phi^T,   A phi = phi diag(omega^2),   b = M^-1 a = phi phi_a,

so the rod's free accelerations Rc = phi Rx, Re = phi Rs are per mode,
    Rx =  2 gamma s' + gamma^2 (delta phi_a + x) - omega^2 x
    Rs = -2 gamma x' + gamma^2 s - omega^2 s,
and every M-weighted product of the hub equation is a plain dot product:
    delta a.c' + c.M c' + e.M e' = delta phi_a.x' + x.x' + s.s'
    (M e).Rc - (M c + delta a).Re = s.Rx - (x + delta phi_a).Rs
    J_eff gamma' = E - 2 gamma (first) + (second)
    x'' = Rx + s gamma',   s'' = Rs - (x + delta phi_a) gamma',   theta' = gamma.
Unlike the prescribed scene (``rk4.rk4_solve_decoupled``) the modes do not fall apart: gamma'
depends on all of them through the two sums, and each mode's acceleration on gamma'. A stage
is therefore a pass over the modes that forms the stage state, Rx, Rs and the two sums,
then gamma', then each mode's Euler terms (s gamma', -(x + delta phi_a) gamma'). The last
part is folded into the next stage's pass (mode k's next stage state needs only mode k's
rates) and, for stage 4, into the update: five O(N) passes per step. The work arrays are
mode-major (one row per mode), so each pass runs on a few base pointers with indices that
are loop counters or constants (no negative-index selects, no register spills).

RK4 commutes with a constant linear change of variables, so this is the solution of
``rk4_solve`` (scene TORQUE) to round-off, with the same stability limit (the stages are
the same linear combinations, only expressed in another basis); the same torque values are
used (t + h/2 for stages 2 and 3, t + h for stage 4 and the next step's stage 1). The state
is laid out as the physical one, y = (theta, x, s, gamma, x', s'), so the outputs are
``probe @ y`` with the rod's blocks of each probe row multiplied by phi
(``torque_modal_probe``). Measured on Fig. 8 at 0.95 of the stability limit: 140 / 290 /
530 ns per step at N = 4 / 12 / 24 against 455 / 2000 / 6600 for ``rk4_solve``; outputs
within 1e-13 of it up to N = 12. At N = 24 the root moments differ by 2e-12: the float64
eigenvectors (``bases.modal_decoupling``, accurate to ~1e-12 there) change the problem by
that much. With the basis computed in 40 digits, this kernel is 2e-14 / 1.2e-13 (root_mv /
root_mw) from the same RK4 steps in 80-bit arithmetic, as ``rk4_solve`` is (2e-14 / 1.3e-13).

The hub couples every mode to every other (through gamma' and the delta phi_a gamma'
forcing), so from rest no mode decays into subnormal numbers; ``rk4.UNDERFLOW_GUARD`` is
kept for the modes nothing drives (delta = 0 with a vibrating initial state), at one
comparison per mode and step.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF, P_T
from hubrod_sweep.kernels.output import (
    observe_support,
    start_outputs,
    store_support,
    substeps,
)
from hubrod_sweep.kernels.profiles import torque_profile
from hubrod_sweep.kernels.rk4 import N_STAGES, UNDERFLOW_GUARD
from hubrod_sweep.kernels.status import OK

# Rod blocks of the torque state (c, e, c', e') or (x, s, x', s'), N entries each.
N_ROD_BLOCKS = 4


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


@kernel
def rk4_solve_torque_decoupled(
    prm, w2, phi_a, y0, t_nodes, save_rows, dt, probe, n_peak, bound, samples, peaks
):
    """RK4 on the torque scene in modal coordinates (see the module docstring).

    Same nodes, steps, torque evaluations (at t + h/2 for stages 2 and 3, at t + h for
    stage 4 and the next step's stage 1), monitoring and storage as ``rk4.rk4_solve`` with
    ``scene = TORQUE``; only the rod's coordinates are modal, c = phi x, e = phi s, so
    ``probe`` maps the state to the outputs directly (``torque_modal_probe``).

    Parameters
    ----------
    prm : ndarray, shape (N_PARAMS,)
        E0, T, delta, J_eff at P_AMP, P_T, P_DELTA, P_JEFF.
    w2 : ndarray, shape (N,)
        omega_k^2 (``bases.modal_decoupling``).
    phi_a : ndarray, shape (N,)
        phi^T a.
    y0 : ndarray, shape (4N + 2,)
        Initial modal state (theta, x, s, gamma, x', s').
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration must land on.
    save_rows : ndarray of int, shape (n_nodes,)
        Row of ``samples`` to fill at each node, or -1.
    dt : float
        Largest step.
    probe : ndarray, shape (n_out, 4N + 2)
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
    n = w2.shape[0]
    nq = 2 * n + 1
    ny = 2 * nq
    e0 = prm[P_AMP]
    period = prm[P_T]
    j_eff = prm[P_JEFF]
    dp = np.empty(n)  # delta phi_a
    for i in range(n):
        dp[i] = prm[P_DELTA] * phi_a[i]
    y = y0.copy()
    # 2-D views of y's rod blocks, made once per run: [0, i] is x_i (x'_i), [1, i] s_i (s'_i)
    yq = y[1:nq].reshape((2, n))
    yv = y[nq + 1 : ny].reshape((2, n))
    # mode by mode: the rates (x', s', x'', s'') of stage k (0..3) in columns 4 k .. 4 k + 3,
    # then x, s of the last stage
    # evaluated (for its Euler terms). One row per mode: one base pointer in the loops, and
    # every index is a loop counter or a constant (numba's negative-index wraparound is
    # then folded away); offsets into a flat array cost a select per access and spills.
    work = np.empty((n, N_STAGES * N_ROD_BLOCKS + 2))
    zo = N_STAGES * N_ROD_BLOCKS
    last = (N_STAGES - 1) * N_ROD_BLOCKS
    kh = np.empty((N_STAGES, 2))  # theta' (= gamma) and gamma' of each stage
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    e_start = torque_profile(t_nodes[0], e0, period)
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        h6 = h / 6.0
        for j in range(nsub):
            # the last sub-step ends on the node itself, so the torque there is exact
            t_end = t_nodes[node + 1] if j == nsub - 1 else t0 + (j + 1) * h
            e_mid = torque_profile(t0 + j * h + 0.5 * h, e0, period)  # stages 2, 3
            e_end = torque_profile(t_end, e0, period)  # stage 4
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
            gd = (e_start - cor * r_theta_sum + coupling) / j_eff
            kh[0, 0] = g
            kh[0, 1] = gd
            # stages 2, 3, 4 at y + h/2 k1, y + h/2 k2, y + h k3
            for stage in range(1, N_STAGES):
                torque = e_end if stage == N_STAGES - 1 else e_mid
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
                x = yq[0, i] + h6 * (work[i, 0] + 2.0 * (work[i, 4] + work[i, 8]) + work[i, 12])
                s = yq[1, i] + h6 * (work[i, 1] + 2.0 * (work[i, 5] + work[i, 9]) + work[i, 13])
                u = yv[0, i] + h6 * (work[i, 2] + 2.0 * (work[i, 6] + work[i, 10]) + work[i, 14])
                v = yv[1, i] + h6 * (work[i, 3] + 2.0 * (work[i, 7] + work[i, 11]) + work[i, 15])
                # (NaN compares false: a non-finite mode is kept, to be reported)
                if abs(x) + abs(s) + abs(u) + abs(v) < UNDERFLOW_GUARD:
                    x = s = u = v = 0.0
                yq[0, i] = x
                yq[1, i] = s
                yv[0, i] = u
                yv[1, i] = v
            y[0] = y[0] + h6 * (kh[0, 0] + 2.0 * (kh[1, 0] + kh[2, 0]) + kh[3, 0])
            y[nq] = y[nq] + h6 * (kh[0, 1] + 2.0 * (kh[1, 1] + kh[2, 1]) + kh[3, 1])
            e_start = e_end  # stage 1 of the next step
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[node + 1], samples)
    return OK
