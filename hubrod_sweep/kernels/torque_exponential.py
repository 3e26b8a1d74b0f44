"""The torque scene by an exponential integrator: Krogstad's ETDRK4 in fixed axes.

With Z = (c + i e) e^{i theta} (the deflection in fixed axes) the rod's equations of the
torque scene are those of the prescribed scene (MODEL.md), M Z'' + K0 Z = delta a (gamma^2 -
i gamma') e^{i theta}; in the M-orthonormal modes (``bases.modal_decoupling``: Z = phi q,
phi_a = phi^T a) they are N independent oscillators driven by one complex scalar,

    q_k'' + omega_k^2 q_k = phi_a,k f,    f = delta (gamma^2 - i gamma') e^{i theta}.

The hub needs no equation of its own: the angular momentum p obeys p' = E, so p(t) is the
torque's integral (``profiles.torque_drive``), and p = J0 gamma + Im(q^H q') + delta
Im(e^{-i theta} phi_a.q') + gamma delta Re(e^{-i theta} phi_a.q) (J0 = eta_H + eta_1 +
delta^2 m_t) gives gamma from the state; gamma' = (E + delta Im(e^{-i theta}
sum_k phi_a,k omega_k^2 q_k)) / J_eff is the scalar equation of MODEL.md. theta' = gamma.

Each step propagates the oscillators exactly (cos, sin of omega_k h) and integrates the
forcing with Krogstad's fourth-order exponential Runge-Kutta scheme (the phi_1..phi_3
functions of i omega_k h and i omega_k h / 2, ``krogstad_coefficients``); theta takes the
same stages, which for its zero linear part are classical RK4's. The stages' cos and sin
of theta and of the torque's phase are those of the step's start turned by the stage's
angle (``rotation.turned``, ``profiles.torque_drive_stages``): libm calls were most of a
step's fixed cost. No step limit comes from the highest mode, and the forcing is small (no
omega^2 in it), so errors in the stage values of gamma, gamma' reach a fast mode divided by
omega_k^2.

What does limit the step is the hub-rod coupling, which the stages treat explicitly:
gamma' depends on the rod through omega^2-weighted sums and the rod on gamma'. Where the
rod's inertia delta^2 phi_a.phi_a is large against the hub's J_eff (a light hub, a far
root) a long step amplifies; ``linear_step_map`` gives the step's map linearised at rest,
whose spectral radius the Python layer checks before a run.

Costs O(N) per stage: four sums over the modes, then the stage states, mode by mode. The
step's kernels may reassociate and contract (``jit.SUM_OPTIONS``: SIMD partial sums and
FMAs in the mode loops; still IEEE for nan and inf, still the same bits for the same
call). Both together: N = 4 520 -> 438 ns a step, N = 25 1388 -> 1063 ns
(``benchmarks/exponential_step.py``).
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.layout import P_AMP, P_DELTA, P_JEFF, P_T
from hubrod_sweep.kernels.output import LARGEST_FLOAT, substeps
from hubrod_sweep.kernels.profiles import torque_drive, torque_drive_stages
from hubrod_sweep.kernels.rotation import turned
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK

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
# Columns of a sample row: the monitored outputs, theta, gamma, then (with the state) the
# rotating-frame modal coordinates x, s (c = phi x, e = phi s) and their rates.
N_SAMPLE_HEAD = 6
# Steps within this relative difference share one set of coefficients: sample spacings
# differ by round-off, and coefficients made for h + 1e-16 h change the step by as little.
H_REUSE = 1e-12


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
    coef : ndarray, shape (N, N_COEF)
    """
    for k in range(omega.shape[0]):
        w = omega[k]
        zh = 0.5j * w * h
        zf = 1.0j * w * h
        a1, a2, _ = _phi_functions(zh)
        b1, b2, b3 = _phi_functions(zf)
        for col, angle in ((C_HALF, 0.5 * w * h), (C_FULL, w * h)):
            coef[k, col] = math.cos(angle)
            coef[k, col + 1] = math.sin(angle) / w
            coef[k, col + 2] = -w * math.sin(angle)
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
            coef[k, C_A + 2 * j] = pa[k] * weights[j].imag / w
            coef[k, C_A + 2 * j + 1] = pa[k] * weights[j].real


@kernel(inline=True, sums=True)
def _rates(cos_t, sin_t, q, v, pa, w2pa, prm, j0, p, torque):
    """theta' (= gamma) and the forcing scalar f at (theta, q, q'), given cos and sin of
    theta, the angular momentum p and the torque at the stage's time."""
    delta = prm[P_DELTA]
    cq = 0.0 + 0.0j  # phi_a.q
    cv = 0.0 + 0.0j  # phi_a.q'
    qv = 0.0  # Im(q^H q')
    kq = 0.0 + 0.0j  # sum phi_a,k omega_k^2 q_k
    for k in range(q.shape[0]):
        qk = q[k]
        vk = v[k]
        cq += pa[k] * qk
        cv += pa[k] * vk
        qv += qk.real * vk.imag - qk.imag * vk.real
        kq += w2pa[k] * qk
    back = complex(cos_t, -sin_t)  # e^{-i theta}
    gamma = (p - qv - delta * (back * cv).imag) / (j0 + delta * (back * cq).real)
    gamma_dot = (torque + delta * (back * kq).imag) / prm[P_JEFF]
    f = delta * complex(gamma * gamma, -gamma_dot) * complex(cos_t, sin_t)
    return gamma, f


@kernel(sums=True)
def krogstad_step(h, theta, cos_t, sin_t, q, v, coef, pa, w2pa, prm, j0, drive, work):
    """One step of length h from (theta, q, q'): q, v updated in place; new theta.

    ``cos_t``, ``sin_t``: of theta. ``drive``: shape (3, 2), the angular momentum and the
    torque at the stage times t, t + h/2, t + h. ``work``: complex, shape (6, N), the stage
    states (q_a, v_a, q_b, v_b, q_c, v_c).
    """
    n = q.shape[0]
    g_u, f_u = _rates(cos_t, sin_t, q, v, pa, w2pa, prm, j0, drive[0, 0], drive[0, 1])
    for k in range(n):  # stage a
        qh = coef[k, C_HALF] * q[k] + coef[k, C_HALF + 1] * v[k]
        vh = coef[k, C_HALF + 2] * q[k] + coef[k, C_HALF] * v[k]
        work[0, k] = qh + coef[k, C_A] * f_u
        work[1, k] = vh + coef[k, C_A + 1] * f_u
    cos_a, sin_a = turned(theta, cos_t, sin_t, 0.5 * h * g_u)
    g_a, f_a = _rates(cos_a, sin_a, work[0], work[1], pa, w2pa, prm, j0, drive[1, 0], drive[1, 1])
    d = f_a - f_u
    for k in range(n):  # stage b
        work[2, k] = work[0, k] + coef[k, C_B] * d
        work[3, k] = work[1, k] + coef[k, C_B + 1] * d
    cos_b, sin_b = turned(theta, cos_t, sin_t, 0.5 * h * g_a)
    g_b, f_b = _rates(cos_b, sin_b, work[2], work[3], pa, w2pa, prm, j0, drive[1, 0], drive[1, 1])
    d = f_b - f_u
    for k in range(n):  # stage c
        q1 = coef[k, C_FULL] * q[k] + coef[k, C_FULL + 1] * v[k]
        v1 = coef[k, C_FULL + 2] * q[k] + coef[k, C_FULL] * v[k]
        work[4, k] = q1 + coef[k, C_C1] * f_u + coef[k, C_C2] * d
        work[5, k] = v1 + coef[k, C_C1 + 1] * f_u + coef[k, C_C2 + 1] * d
    cos_c, sin_c = turned(theta, cos_t, sin_t, h * g_b)
    g_c, f_c = _rates(cos_c, sin_c, work[4], work[5], pa, w2pa, prm, j0, drive[2, 0], drive[2, 1])
    f_ab = f_a + f_b
    for k in range(n):  # the update
        q1 = coef[k, C_FULL] * q[k] + coef[k, C_FULL + 1] * v[k]
        v1 = coef[k, C_FULL + 2] * q[k] + coef[k, C_FULL] * v[k]
        q[k] = q1 + coef[k, C_FU] * f_u + coef[k, C_FAB] * f_ab + coef[k, C_FC] * f_c
        v[k] = v1 + coef[k, C_FU + 1] * f_u + coef[k, C_FAB + 1] * f_ab + coef[k, C_FC + 1] * f_c
    return theta + h / 6.0 * (g_u + 2.0 * (g_a + g_b) + g_c)


@kernel(sums=True)
def _observe(cos_t, sin_t, q, tip_row, root_row, bound, peaks, out):
    """Monitored outputs of the state into out[0:4]; peaks updated; status."""
    back = complex(cos_t, -sin_t)
    tip = 0.0 + 0.0j
    root = 0.0 + 0.0j
    for k in range(q.shape[0]):
        tip += tip_row[k] * q[k]
        root += root_row[k] * q[k]
    tip *= back
    root *= back
    out[0] = tip.real
    out[1] = tip.imag
    out[2] = root.real
    out[3] = root.imag
    for r in range(4):
        a = abs(out[r])
        if not a <= LARGEST_FLOAT:
            return NONFINITE
        if a > peaks[r]:
            peaks[r] = a
        if a > bound:
            return DIVERGED
    return OK


@kernel
def _store(t, theta, q, v, pa, w2pa, prm, j0, head, row, samples):
    """Sample row ``row``: the monitored outputs (``head``), theta, gamma, and the state if
    ``samples`` has room for it (x + i s = e^{-i theta} q, x' + i s' = e^{-i theta} (q' -
    i gamma q))."""
    p, torque = torque_drive(t, prm[P_AMP], prm[P_T])
    gamma, _ = _rates(math.cos(theta), math.sin(theta), q, v, pa, w2pa, prm, j0, p, torque)
    for r in range(4):
        samples[row, r] = head[r]
    samples[row, 4] = theta
    samples[row, 5] = gamma
    n = q.shape[0]
    if samples.shape[1] >= N_SAMPLE_HEAD + 4 * n:
        back = complex(math.cos(theta), -math.sin(theta))
        for k in range(n):
            z = back * q[k]
            zd = back * (v[k] - 1j * gamma * q[k])
            o = N_SAMPLE_HEAD + k
            samples[row, o] = z.real
            samples[row, o + n] = z.imag
            samples[row, o + 2 * n] = zd.real
            samples[row, o + 3 * n] = zd.imag


@kernel(sums=True)
def torque_exponential_solve(
    prm, j0, omega, pa, tip_row, root_row, t_nodes, save_rows, dt, bound, samples, peaks
):
    """The torque scene from rest by Krogstad steps (module docstring).

    Parameters
    ----------
    prm : ndarray, shape (N_PARAMS,)
        E0, T, delta, J_eff at P_AMP, P_T, P_DELTA, P_JEFF.
    j0 : float
        eta_H + eta_1 + delta^2 m_t.
    omega, pa : ndarray, shape (N,)
        Rest frequencies and phi^T a of ``bases.modal_decoupling``.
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
    peaks : ndarray, shape (4,)
        Largest |monitored output| over the steps, filled.

    Returns
    -------
    status : int
    """
    n = omega.shape[0]
    q = np.zeros(n, dtype=np.complex128)
    v = np.zeros(n, dtype=np.complex128)
    w2pa = np.empty(n)
    for k in range(n):
        w2pa[k] = omega[k] * omega[k] * pa[k]
    work = np.empty((6, n), dtype=np.complex128)
    coef = np.empty((n, N_COEF))
    head = np.zeros(4)
    peaks[:] = 0.0
    theta = 0.0
    cos_t, sin_t = 1.0, 0.0
    drive = np.empty((3, 2))
    if save_rows[0] >= 0:
        _store(t_nodes[0], theta, q, v, pa, w2pa, prm, j0, head, save_rows[0], samples)
    h_coef = -1.0  # the step the coefficients were made for
    cos_half, sin_half = 1.0, 0.0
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
            torque_drive_stages(t0 + j * h, h, prm[P_AMP], prm[P_T], cos_half, sin_half, drive)
            theta = krogstad_step(
                h, theta, cos_t, sin_t, q, v, coef, pa, w2pa, prm, j0, drive, work
            )
            cos_t = math.cos(theta)
            sin_t = math.sin(theta)
            status = _observe(cos_t, sin_t, q, tip_row, root_row, bound, peaks, head)
            if status != OK:
                return status
        if save_rows[node + 1] >= 0:
            t1 = t_nodes[node + 1]
            _store(t1, theta, q, v, pa, w2pa, prm, j0, head, save_rows[node + 1], samples)
    return OK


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
    coef = np.empty((n, N_COEF))
    krogstad_coefficients(omega, h, pa, coef)
    work = np.empty((6, n), dtype=np.complex128)
    drive = np.zeros((3, 2))  # no torque, no momentum
    out = np.empty((2 * n, 2 * n))
    for j in range(2 * n):
        q = np.zeros(n, dtype=np.complex128)
        v = np.zeros(n, dtype=np.complex128)
        if j < n:
            q[j] = 1j * eps
        else:
            v[j - n] = 1j * eps
        krogstad_step(h, 0.0, 1.0, 0.0, q, v, coef, pa, w2pa, rest, j0, drive, work)
        for k in range(n):
            out[k, j] = q[k].imag / eps
            out[n + k, j] = v[k].imag / eps
    return out
