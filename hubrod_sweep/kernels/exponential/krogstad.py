"""The torque scene's exponential integrator: one step of Krogstad's ETDRK4 in fixed axes.

With Z = (c + i e) e^{i theta} (the deflection in fixed axes) the rod's equations of the
torque scene are those of the prescribed scene (docs/model.md, "Fixed-axes form"), M Z'' +
K0 Z = delta a (gamma^2 - i gamma') e^{i theta}; in the M-orthonormal modes
(``dense_modes.modal_decoupling``: Z = phi q, phi_a = phi^T a) they are N independent
oscillators driven by one complex scalar,

    q_k'' + omega_k^2 q_k = phi_a,k f,    f = delta (gamma^2 - i gamma') e^{i theta}.

The hub needs no equation of its own: the angular momentum p obeys p' = E, so p(t) is the torque's
integral (``profiles.torque_drive``), and p = J0 gamma + Im(q^H q') + delta Im(e^{-i theta}
phi_a.q') + gamma delta Re(e^{-i theta} phi_a.q) (J0 = eta_H + eta_1 + delta^2 m_t) gives gamma from
the state; gamma' = (E + delta Im(e^{-i theta} sum_k phi_a,k omega_k^2 q_k)) / J_eff is the scalar
equation of docs/model.md ("Torque scene"). theta' = gamma.

Each step propagates the oscillators exactly (cos, sin of omega_k h) and integrates the
forcing with Krogstad's fourth-order exponential Runge-Kutta scheme (the phi_1..phi_3
functions of i omega_k h and i omega_k h / 2, ``krogstad_coefficients``); theta takes the
same stages, which for its zero linear part are classical RK4's. The stages' cos and sin
of theta are those of the step's start turned by the stage's angle (``rotation.turned``),
and the torque and angular momentum at the stage times are the caller's (``solve``). No
step limit comes from the highest mode,
and the forcing is small (no omega^2 in it), so errors in the stage values of gamma,
gamma' reach a fast mode divided by omega_k^2.

What does limit the step is the hub-rod coupling, which the stages treat explicitly:
gamma' depends on the rod through omega^2-weighted sums and the rod on gamma'. Where the
rod's inertia delta^2 phi_a.phi_a is large against the hub's J_eff (a light hub, a far
root) a long step amplifies; ``linear_step_map`` gives the step's map linearised at rest,
whose spectral radius the Python layer checks before a run.

Costs O(N) per stage: four sums over the modes, then the stage states, mode by mode. The
state is kept as rows of real and imaginary parts, and the coefficients as rows by kind
(shape (N_COEF, N)), so that the mode loops run over contiguous reals; the step's kernels
may reassociate and contract (``jit.SUM_OPTIONS``: SIMD partial sums and FMAs; still IEEE
for nan and inf, still the same bits for the same call).
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.exponential.rotation import turned
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF

# |z| below which phi_1..phi_3 come from their Taylor series (the recurrence phi_{k+1} =
# (phi_k - 1/k!) / z loses about log10(1/|z|^3) digits; at 0.5 the series' 18 terms are
# exact to round-off).
SERIES_BELOW = 0.5
SERIES_TERMS = 18
# Columns of the coefficient table (``krogstad_coefficients``): the free oscillator's
# propagator over h / 2 and h (cos, sin / omega, -omega sin of omega h / 2, then of omega h),
# then (q, q') pairs of the forcing weights of the stages and the update.
C_HALF, C_FULL = 0, 3
C_A, C_B, C_C1, C_C2, C_FU, C_FAB, C_FC = 6, 8, 10, 12, 14, 16, 18
N_COEF = 20


@kernel
def _phi_functions(z):
    """phi_1(z), phi_2(z), phi_3(z) of a complex z (phi_k = sum_j z^j / (j + k)!)."""
    if abs(z) < SERIES_BELOW:
        p1 = p2 = p3 = 0.0 + 0.0j
        term = 1.0 + 0.0j
        f1, f2, f3 = 1.0, 2.0, 6.0  # (j + 1)!, (j + 2)!, (j + 3)! at j = 0
        for j in range(SERIES_TERMS):
            p1 += term / f1
            p2 += term / f2
            p3 += term / f3
            term *= z
            f1 *= j + 2
            f2 *= j + 3
            f3 *= j + 4
        return p1, p2, p3
    p1 = (np.exp(z) - 1.0) / z
    p2 = (p1 - 1.0) / z
    p3 = (p2 - 0.5) / z
    return p1, p2, p3


@kernel
def krogstad_coefficients(omega, h, pa, coef):
    """Per-mode coefficients of one step of length h, written into ``coef``.

    A forcing F on q'' enters q and q' through real weights: for a function g of the
    2 x 2 operator L = [[0, 1], [-omega^2, 0]], g(hL) (0, F) = (Im g(i omega h) / omega,
    Re g(i omega h)) F. The forcing weights are multiplied by phi_a (the forcing of mode k
    is phi_a,k f).

    Parameters
    ----------
    omega, pa : ndarray, shape (N,)
    h : float
    coef : ndarray, shape (N_COEF, N)
    """
    for k in range(omega.shape[0]):
        w = omega[k]
        zh = 0.5j * w * h
        zf = 1.0j * w * h
        a1, a2, _ = _phi_functions(zh)
        b1, b2, b3 = _phi_functions(zf)
        for col, angle in ((C_HALF, 0.5 * w * h), (C_FULL, w * h)):
            coef[col, k] = math.cos(angle)
            coef[col + 1, k] = math.sin(angle) / w
            coef[col + 2, k] = -w * math.sin(angle)
        weights = (
            0.5 * h * a1,  # stage a: (h/2) phi_1(hL/2)
            h * a2,  # stage b: h phi_2(hL/2) (N_a - N_u)
            h * b1,  # stage c: h phi_1(hL) N_u
            2.0 * h * b2,  # ... + 2 h phi_2(hL) (N_b - N_u)
            h * (b1 - 3.0 * b2 + 4.0 * b3),  # update: N_u
            h * (2.0 * b2 - 4.0 * b3),  # N_a + N_b
            h * (4.0 * b3 - b2),  # N_c
        )
        for j in range(7):
            coef[C_A + 2 * j, k] = pa[k] * weights[j].imag / w
            coef[C_A + 2 * j + 1, k] = pa[k] * weights[j].real


@kernel(inline=True, sums=True)
def stage_rates(cos_t, sin_t, qr, qi, vr, vi, pa, w2pa, prm, j0, p, torque):
    """theta' (= gamma) and the forcing scalar f = fr + i fi at (theta, q, q'), given cos
    and sin of theta, the angular momentum p and the torque at the stage's time; q = qr +
    i qi, q' = vr + i vi."""
    delta = prm[P_DELTA]
    cqr = cqi = 0.0  # phi_a.q
    cvr = cvi = 0.0  # phi_a.q'
    qv = 0.0  # Im(q^H q')
    kqr = kqi = 0.0  # sum phi_a,k omega_k^2 q_k
    for k in range(qr.shape[0]):
        cqr += pa[k] * qr[k]
        cqi += pa[k] * qi[k]
        cvr += pa[k] * vr[k]
        cvi += pa[k] * vi[k]
        qv += qr[k] * vi[k] - qi[k] * vr[k]
        kqr += w2pa[k] * qr[k]
        kqi += w2pa[k] * qi[k]
    # Im e^{-i theta} phi_a.q', Re e^{-i theta} phi_a.q, Im e^{-i theta} (the omega^2 sum)
    back_cv = cos_t * cvi - sin_t * cvr
    back_cq = cos_t * cqr + sin_t * cqi
    back_kq = cos_t * kqi - sin_t * kqr
    gamma = (p - qv - delta * back_cv) / (j0 + delta * back_cq)
    gamma_dot = (torque + delta * back_kq) / prm[P_JEFF]
    g2 = gamma * gamma  # f = delta (gamma^2 - i gamma') e^{i theta}
    fr = delta * (g2 * cos_t + gamma_dot * sin_t)
    fi = delta * (g2 * sin_t - gamma_dot * cos_t)
    return gamma, fr, fi


@kernel(inline=True)
def _free(coef, col, k, qr, qi, vr, vi):
    """Mode k's state propagated freely over the step of ``coef``'s columns from ``col``
    (C_HALF or C_FULL): the free oscillator's (qr, qi, vr, vi)."""
    c, s, ms = coef[col, k], coef[col + 1, k], coef[col + 2, k]
    return (
        c * qr[k] + s * vr[k],
        c * qi[k] + s * vi[k],
        ms * qr[k] + c * vr[k],
        ms * qi[k] + c * vi[k],
    )


@kernel(sums=True)
def krogstad_step(h, theta, cos_t, sin_t, q, v, coef, pa, w2pa, prm, j0, drive, work):
    """One step of length h from (theta, q, q'): q, v updated in place; new theta.

    ``q``, ``v``: shape (2, N), the real and imaginary parts of q and q' as rows (the mode
    loops then run over contiguous reals, no complex products with a zero part).
    ``coef``: shape (N_COEF, N) (``krogstad_coefficients``). ``cos_t``, ``sin_t``: of
    theta. ``drive``: shape (3, 2), the angular momentum and the torque at the stage times
    t, t + h/2, t + h. ``work``: shape (12, N), the stage states q_a, v_a, q_b, v_b, q_c,
    v_c, each as a real and an imaginary row.
    """
    n = q.shape[1]
    qr, qi, vr, vi = q[0], q[1], v[0], v[1]
    p, torque = drive[0, 0], drive[0, 1]
    g_u, fur, fui = stage_rates(cos_t, sin_t, qr, qi, vr, vi, pa, w2pa, prm, j0, p, torque)
    for k in range(n):  # stage a
        hr, hi, hvr, hvi = _free(coef, C_HALF, k, qr, qi, vr, vi)
        wq, wv = coef[C_A, k], coef[C_A + 1, k]
        work[0, k] = hr + wq * fur
        work[1, k] = hi + wq * fui
        work[2, k] = hvr + wv * fur
        work[3, k] = hvi + wv * fui
    cos_a, sin_a = turned(theta, cos_t, sin_t, 0.5 * h * g_u)
    p, torque = drive[1, 0], drive[1, 1]
    g_a, far, fai = stage_rates(
        cos_a, sin_a, work[0], work[1], work[2], work[3], pa, w2pa, prm, j0, p, torque
    )
    dr, di = far - fur, fai - fui
    for k in range(n):  # stage b
        wq, wv = coef[C_B, k], coef[C_B + 1, k]
        work[4, k] = work[0, k] + wq * dr
        work[5, k] = work[1, k] + wq * di
        work[6, k] = work[2, k] + wv * dr
        work[7, k] = work[3, k] + wv * di
    cos_b, sin_b = turned(theta, cos_t, sin_t, 0.5 * h * g_a)
    g_b, fbr, fbi = stage_rates(
        cos_b, sin_b, work[4], work[5], work[6], work[7], pa, w2pa, prm, j0, p, torque
    )
    dr, di = fbr - fur, fbi - fui
    for k in range(n):  # stage c
        hr, hi, hvr, hvi = _free(coef, C_FULL, k, qr, qi, vr, vi)
        uq, uv = coef[C_C1, k], coef[C_C1 + 1, k]
        wq, wv = coef[C_C2, k], coef[C_C2 + 1, k]
        work[8, k] = hr + uq * fur + wq * dr
        work[9, k] = hi + uq * fui + wq * di
        work[10, k] = hvr + uv * fur + wv * dr
        work[11, k] = hvi + uv * fui + wv * di
    cos_c, sin_c = turned(theta, cos_t, sin_t, h * g_b)
    p, torque = drive[2, 0], drive[2, 1]
    g_c, fcr, fci = stage_rates(
        cos_c, sin_c, work[8], work[9], work[10], work[11], pa, w2pa, prm, j0, p, torque
    )
    abr, abi = far + fbr, fai + fbi
    for k in range(n):  # the update
        hr, hi, hvr, hvi = _free(coef, C_FULL, k, qr, qi, vr, vi)
        uq, abq, cq = coef[C_FU, k], coef[C_FAB, k], coef[C_FC, k]
        uv, abv, cv = coef[C_FU + 1, k], coef[C_FAB + 1, k], coef[C_FC + 1, k]
        qr[k] = hr + uq * fur + abq * abr + cq * fcr
        qi[k] = hi + uq * fui + abq * abi + cq * fci
        vr[k] = hvr + uv * fur + abv * abr + cv * fcr
        vi[k] = hvi + uv * fui + abv * abi + cv * fci
    return theta + h / 6.0 * (g_u + 2.0 * (g_a + g_b) + g_c)


@kernel
def linear_step_map(h, omega, pa, prm, j0, eps):
    """The step's map linearised at rest, on the tangential state (Im q, Im q').

    At rest (no torque, gamma = 0, theta = 0) the radial parts Re q are free oscillators,
    propagated exactly; the tangential ones couple to the hub through gamma'. Column j is
    (step(eps e_j) ) / eps (the quadratic terms are O(eps)).

    Returns
    -------
    ndarray, shape (2N, 2N)
    """
    n = omega.shape[0]
    rest = prm.copy()
    rest[P_AMP] = 0.0
    w2pa = omega * omega * pa
    coef = np.empty((N_COEF, n))
    krogstad_coefficients(omega, h, pa, coef)
    work = np.empty((12, n))
    drive = np.zeros((3, 2))  # no torque, no momentum
    out = np.empty((2 * n, 2 * n))
    for j in range(2 * n):
        q = np.zeros((2, n))  # (real and imaginary rows)
        v = np.zeros((2, n))
        if j < n:
            q[1, j] = eps
        else:
            v[1, j - n] = eps
        krogstad_step(h, 0.0, 1.0, 0.0, q, v, coef, pa, w2pa, rest, j0, drive, work)
        for k in range(n):
            out[k, j] = q[1, k] / eps
            out[n + k, j] = v[1, k] / eps
    return out
