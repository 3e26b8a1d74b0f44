"""Classical fixed-step RK4 over the scenes' first-order form y = (q, q').

``rk4_step`` is the textbook step (four calls of ``derivative``); ``rk4_solve`` does the same
arithmetic, stage for stage, with the per-step costs that are not arithmetic on the state
taken out (at N = 4 they were most of the step):

- the forcing (the speed profile's sin and cos, or the torque's sin) is evaluated twice
  per step, at t + h/2 (shared by stages 2 and 3) and at t + h (which is also stage 1 of
  the next step), not four times;
- the stage loop and the scene's rates sit in ``rk4_solve`` itself. In a function that
  calls one LLVM has not inlined (the torque scene's rates are too large to inline),
  numba's reference-count pruning leaves an increment and a decrement of every array
  argument in place (seen in the LLVM IR), each an atomic operation: done per stage, in
  a helper, that cost more than the whole prescribed right-hand side at N = 4. In
  ``rk4_solve`` it happens once per run;
- no slice views (each one is a reference-counted object), no array swaps: y is updated
  in place;
- outputs are summed over their nonzero columns only (``output.observe_support``).

The results are those of ``rk4_step`` to round-off: stage 4 of a step is evaluated at
t0 + (j + 1) h (at the node itself for the last sub-step) rather than at (t0 + j h) + h,
an ulp away.

``rk4_solve_decoupled`` is RK4 on the prescribed scene in M-orthonormal modal coordinates
c = phi z, e = phi s (phi^T M phi = I, phi^T K0 phi = diag(omega^2), from
``bases.modal_decoupling``). After M^-1 every gyroscopic, centrifugal and Euler term of eq. (26)
is a scalar times the identity, so the 4N equations fall apart into N independent ones:
    z_k'' =  2 gamma s_k' - (omega_k^2 - gamma^2) z_k + gamma' s_k + gamma^2 delta (phi^T a)_k
    s_k'' = -2 gamma z_k' - (omega_k^2 - gamma^2) s_k - gamma' z_k - gamma' delta (phi^T a)_k
RK4 commutes with a constant linear change of variables, so this is the solution of
``rk4_solve`` to round-off, with the same stability limit; a stage costs O(N), not O(N^2),
and each mode's four numbers stay in registers through the whole step.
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
from hubrod_sweep.kernels.rhs import prescribed_rates, torque_rates
from hubrod_sweep.kernels.status import OK

# Stages of the classical RK4 scheme.
N_STAGES = 4
# A mode whose four modal numbers sum below this in magnitude is set to exactly zero. RK4
# damps the modes near its stability limit (|R| per step down to 0.5, at h omega = sqrt 6):
# in a phase without forcing such a mode decays into subnormal numbers and stays there in a
# rounding limit cycle, every operation on it a microcode assist (measured: 2.5x the time
# per step, fig05 N = 12 at its limit). 1e-250 keeps each product of the step (h u,
# omega^2 z) normal, and is far below anything an output resolves.
UNDERFLOW_GUARD = 1e-250
# Blocks (z, s, z', s') of the modal state, N entries each.
N_BLOCKS = 4


@kernel
def forcing(scene, t, prm):
    """The scene's time-dependent input at t: (gamma, gamma') or (torque, 0.0)."""
    if scene == PRESCRIBED:
        return speed_profile(t, prm[P_AMP], prm[P_T])
    return torque_profile(t, prm[P_AMP], prm[P_T]), 0.0


@kernel
def velocity_part(z, out, io):
    """out[io : io + nq] = q' of the state z = (q, q'): the first half of y'."""
    nq = z.shape[0] // 2
    for i in range(nq):
        out[io + i] = z[nq + i]


@kernel
def derivative(scene, t, y, prm, M, A, a, b, out):
    """y' = (q', g(t, q, q')) for y = (q, q'), written into ``out``."""
    nq = y.shape[0] // 2
    f0, f1 = forcing(scene, t, prm)
    velocity_part(y, out, 0)
    if scene == PRESCRIBED:
        prescribed_rates(f0, f1, prm[P_DELTA], y, 0, y, nq, A, b, out, nq)
    else:
        torque_rates(f0, prm[P_DELTA], prm[P_JEFF], y, 0, y, nq, M, A, a, b, out, nq)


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
    nq = ny // 2
    d = prm[P_DELTA]
    j_eff = prm[P_JEFF]
    y = y0.copy()
    k = np.empty(N_STAGES * ny)  # k1..k4, one after the other
    z = np.empty(ny)  # the state a stage is evaluated at
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    f_start = forcing(scene, t_nodes[0], prm)
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        for j in range(nsub):
            # the last sub-step ends on the node itself, so the forcing there is exact
            t_end = t_nodes[node + 1] if j == nsub - 1 else t0 + (j + 1) * h
            f_mid = forcing(scene, t0 + j * h + 0.5 * h, prm)
            f_end = forcing(scene, t_end, prm)
            for stage in range(N_STAGES):
                f0, f1 = f_start if stage == 0 else (f_end if stage == N_STAGES - 1 else f_mid)
                ko = stage * ny
                # z = y, y + h/2 k1, y + h/2 k2, y + h k3 (the loops are written out here:
                # a helper that numba does not inline costs a call per stage)
                if stage == 0:
                    for i in range(ny):
                        z[i] = y[i]
                else:
                    c = h if stage == N_STAGES - 1 else 0.5 * h
                    for i in range(ny):
                        z[i] = y[i] + c * k[ko - ny + i]
                for i in range(nq):
                    k[ko + i] = z[nq + i]
                if scene == PRESCRIBED:
                    prescribed_rates(f0, f1, d, z, 0, z, nq, A, b, k, ko + nq)
                else:
                    torque_rates(f0, d, j_eff, z, 0, z, nq, M, A, a, b, k, ko + nq)
            for i in range(ny):
                y[i] = y[i] + h / 6.0 * (k[i] + 2.0 * (k[ny + i] + k[2 * ny + i]) + k[3 * ny + i])
            f_start = f_end  # stage 1 of the next step
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[node + 1], samples)
    return OK


@kernel
def modal_probe(probe, phi):
    """Output rows on the modal state (z, s, z', s'): probe @ blockdiag(phi, phi, phi, phi).

    Parameters
    ----------
    probe : ndarray, shape (n_out, 4N)
        Rows on y = (c, e, c', e'), with c = phi z, e = phi s.
    phi : ndarray, shape (N, N)

    Returns
    -------
    ndarray, shape (n_out, 4N)
        A block of zeros stays exactly zero, so each row keeps its support
        (``output.row_support``).
    """
    n = phi.shape[0]
    n_out = probe.shape[0]
    out = np.zeros((n_out, N_BLOCKS * n))
    for r in range(n_out):
        for block in range(N_BLOCKS):
            o = block * n
            for j in range(n):
                acc = 0.0
                for i in range(n):
                    acc += probe[r, o + i] * phi[i, j]
                out[r, o + j] = acc
    return out


@kernel
def rk4_solve_decoupled(
    prm, w2, phi_a, y0, t_nodes, save_rows, dt, probe, n_peak, bound, samples, peaks
):
    """RK4 on the prescribed scene in modal coordinates (see the module docstring).

    Same nodes, steps, forcing evaluations (at t + h/2 and t + h), monitoring and storage as
    ``rk4_solve`` with ``scene = PRESCRIBED``; only the state is y = (z, s, z', s'), with
    c = phi z, e = phi s, so ``probe`` maps it to the outputs directly (``modal_probe``).

    Parameters
    ----------
    prm : ndarray, shape (N_PARAMS,)
    w2 : ndarray, shape (N,)
        omega_k^2 (``bases.modal_decoupling``).
    phi_a : ndarray, shape (N,)
        phi^T a.
    y0 : ndarray, shape (4N,)
        Initial modal state (z, s, z', s').
    t_nodes : ndarray, shape (n_nodes,)
        Increasing times the integration must land on.
    save_rows : ndarray of int, shape (n_nodes,)
        Row of ``samples`` to fill at each node, or -1.
    dt : float
        Largest step.
    probe : ndarray, shape (n_out, 4N)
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
    gamma0 = prm[P_AMP]
    period = prm[P_T]
    d = prm[P_DELTA]
    y = y0.copy()
    lo, hi, status = start_outputs(probe, n_peak, y, bound, peaks, save_rows[0], samples)
    if status != OK:
        return status
    g1, gd1 = speed_profile(t_nodes[0], gamma0, period)
    for node in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[node]
        span = t_nodes[node + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        hh = 0.5 * h
        h6 = h / 6.0
        for j in range(nsub):
            # the last sub-step ends on the node itself, so the forcing there is exact
            t_end = t_nodes[node + 1] if j == nsub - 1 else t0 + (j + 1) * h
            g2, gd2 = speed_profile(t0 + j * h + 0.5 * h, gamma0, period)  # stages 2, 3
            g4, gd4 = speed_profile(t_end, gamma0, period)  # stage 4
            # per stage: 2 gamma (Coriolis), gamma^2 (centrifugal), gamma' (Euler)
            cor1, cen1 = 2.0 * g1, g1 * g1
            cor2, cen2 = 2.0 * g2, g2 * g2
            cor4, cen4 = 2.0 * g4, g4 * g4
            # one mode at a time, the whole step in scalars (the stage loop written out:
            # nothing is stored between stages)
            for k in range(n):
                x = y[k]
                s = y[n + k]
                u = y[2 * n + k]
                v = y[3 * n + k]
                f = d * phi_a[k]
                # stage 1 at (t, y)
                w = w2[k] - cen1
                du1 = cor1 * v - w * x + gd1 * s + cen1 * f
                dv1 = -cor1 * u - w * s - gd1 * x - gd1 * f
                # stage 2 at (t + h/2, y + h/2 k1)
                x2 = x + hh * u
                s2 = s + hh * v
                u2 = u + hh * du1
                v2 = v + hh * dv1
                w = w2[k] - cen2
                du2 = cor2 * v2 - w * x2 + gd2 * s2 + cen2 * f
                dv2 = -cor2 * u2 - w * s2 - gd2 * x2 - gd2 * f
                # stage 3 at (t + h/2, y + h/2 k2)
                x3 = x + hh * u2
                s3 = s + hh * v2
                u3 = u + hh * du2
                v3 = v + hh * dv2
                du3 = cor2 * v3 - w * x3 + gd2 * s3 + cen2 * f
                dv3 = -cor2 * u3 - w * s3 - gd2 * x3 - gd2 * f
                # stage 4 at (t + h, y + h k3)
                x4 = x + h * u3
                s4 = s + h * v3
                u4 = u + h * du3
                v4 = v + h * dv3
                w = w2[k] - cen4
                du4 = cor4 * v4 - w * x4 + gd4 * s4 + cen4 * f
                dv4 = -cor4 * u4 - w * s4 - gd4 * x4 - gd4 * f
                x = x + h6 * (u + 2.0 * (u2 + u3) + u4)
                s = s + h6 * (v + 2.0 * (v2 + v3) + v4)
                u = u + h6 * (du1 + 2.0 * (du2 + du3) + du4)
                v = v + h6 * (dv1 + 2.0 * (dv2 + dv3) + dv4)
                # (NaN compares false: a non-finite mode is kept, to be reported)
                if abs(x) + abs(s) + abs(u) + abs(v) < UNDERFLOW_GUARD:
                    x = s = u = v = 0.0
                y[k] = x
                y[n + k] = s
                y[2 * n + k] = u
                y[3 * n + k] = v
            g1, gd1 = g4, gd4  # stage 1 of the next step
            status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            store_support(probe, lo, hi, y, save_rows[node + 1], samples)
    return OK
