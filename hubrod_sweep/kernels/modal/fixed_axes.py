"""Prescribed scene solved in fixed axes: N independent oscillators, propagated exactly.

With Z = (c + i e) e^{i theta} the prescribed scene is M Z'' + K0 Z = delta a F(tau), F = (gamma^2 -
i gamma') e^{i theta} (docs/model.md, "Fixed-axes form"). With the M-orthonormal eigenvectors Phi of
(K0, M) (Phi^T M Phi = I, Phi^T K0 Phi = diag(omega^2)) and Z = Phi eta, every mode obeys

    eta_k'' + omega_k^2 eta_k = delta p_k F(tau),   p = Phi^T a,

and a step of length h from s = 0 is, exactly (variation of constants),

    eta(h)  =  cos(omega h) eta(0) + sin(omega h)/omega eta'(0)
               + delta p_k int_0^h sin(omega (h - s))/omega F(s) ds
    eta'(h) = -omega sin(omega h) eta(0) + cos(omega h) eta'(0)
               + delta p_k int_0^h cos(omega (h - s)) F(s) ds.

Base-velocity form. F = H' with H = -i gamma e^{i theta} (-delta H is the velocity
i gamma delta e^{i theta} of the clamp), and inside one phase of eq. (27) H is analytic:
    H' = F = (gamma^2 - i gamma') e^{i theta},
    H'' = F' = (3 gamma gamma' + i (gamma^3 - gamma'')) e^{i theta}.
On each step H is replaced by its quintic Hermite interpolant P (values H, H', H'' at both
ends) and F by P', a quartic that matches F and F' at both ends and whose integral over the
step is H(h) - H(0) exactly (the impulse of the step is exact, so slow modes, whose kernel
is nearly constant, get the quadrature of a degree-5 rule). The two integrals of the kernels
times P' are evaluated exactly (Filon-type) through the moments

    A_m(x) = int_0^1 cos(x v) v^m dv,   B_m(x) = int_0^1 sin(x v)/x v^m dv,   x = omega h,

by their Taylor series for small x and by the exact recurrence (integration by parts) for
larger x, so the rule is accurate for any omega h: nothing limits the step but the
smoothness of the forcing (local error O(h^7), global O(h^6)). The propagator and the
weights depend only on (omega_k, h); they are computed once per step length.

gamma'' jumps at T, 2T, 3T: every step lies inside one phase (the caller puts nodes there)
and evaluates that phase's formulas at its two ends, so one-sided values are exact.

Outputs are rotating-frame quantities r . (c + i e) = e^{-i theta} (r^T Phi) eta for the
rows r (tip, root moment, ...): the caller passes out_rows = R Phi and gets the real and
imaginary part of each row (tip_v = Re, tip_w = Im for the tip row).

This module holds the step rule; ``forcing_tables`` builds the forcing tables and
``batch`` runs the cases with it.
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.profiles import speed_profile

TWO_PI = 2.0 * math.pi
# Below this omega h the kernel moments come from their Taylor series, above it from the
# upward recurrence (whose error growth m (m - 1) / x^2 stays below 3 for x >= 2, m <= 4).
SERIES_BELOW = 2.0
# Terms of that series: x^(2k) / (2k)! < 1e-21 at x = 2 for k = 14.
SERIES_TERMS = 14
# Number of moments: P' is a quartic in v, so A_0..A_4 and B_0..B_4.
N_MOMENTS = 5
# Data of one step, in the order of HERMITE: H(h) - H(0), h F(0), h^2 F'(0), h F(h), h^2 F'(h).
N_DATA = 5
# A step length within this relative distance of the previous one reuses its propagator and
# weights (spans between equally spaced samples differ by round-off only).
STEP_REUSE_RTOL = 1e-13

# Coefficient of v^m (v = 1 - u, the scaled time left to the end of the step) in P'(u) per
# unit of each datum: P = quintic Hermite of H on u in [0, 1] from H, dH/du, d2H/du2 at both
# ends (dH/du = h F, d2H/du2 = h^2 F'). Derived with sympy; the rows of H(0) and H(h) are
# opposite, so they combine into the difference H(h) - H(0).
HERMITE = (
    (0.0, 0.0, 30.0, -60.0, 30.0),  # H(h) - H(0)
    (0.0, 0.0, -12.0, 28.0, -15.0),  # h F(0)
    (0.0, 0.0, -1.5, 4.0, -2.5),  # h^2 F'(0)
    (1.0, 0.0, -18.0, 32.0, -15.0),  # h F(h)
    (0.0, -1.0, 4.5, -6.0, 2.5),  # h^2 F'(h)
)


@kernel
def profile_phase(t, gamma0, T, phase):
    """theta, gamma, gamma', gamma'' of eq. (27) from the formulas of one phase.

    Evaluating a phase's formulas at its end points gives the one-sided limits there
    (gamma'' jumps at T, 2T, 3T; theta, gamma, gamma' are continuous).

    Parameters
    ----------
    t : float
        Time.
    gamma0, T : float
        Steady speed ratio and phase duration.
    phase : int
        0 before the start, 1 spin-up [0, T], 2 steady [T, 2T], 3 spin-down [2T, 3T],
        4 at rest after 3T.

    Returns
    -------
    (theta, gamma, gamma_dot, gamma_ddot) : tuple of float
    """
    if phase == 1 or phase == 3:
        r = spin_time(t, T, phase)
        s = TWO_PI * r / T
        return spin_values(r, math.sin(s), math.cos(s), spin_coefficients(gamma0, T), phase)
    if phase == 2:
        return gamma0 * (t - 0.5 * T), gamma0, 0.0, 0.0
    if phase == 4:
        return 2.0 * gamma0 * T, 0.0, 0.0, 0.0
    return 0.0, 0.0, 0.0, 0.0


@kernel(inline=True)
def spin_time(t, T, phase):
    """Time r whose angle 2 pi r / T the formulas of spin-up (r = t) or spin-down use.

    In spin-down r = t - 3T lies in [-T, 0]: 2 pi t / T and 2 pi r / T differ by 6 pi, and
    the smaller angle keeps cos and sin accurate to round-off of the angle's own size.
    """
    return t if phase == 1 else t - 3.0 * T


@kernel(inline=True)
def spin_coefficients(gamma0, T):
    """The constants of a profile's spin formulas (``spin_values``), computed once per
    profile: gamma0 / (2T), gamma0 T / (2 pi)^2, gamma0 / T, gamma0 / (2 pi),
    2 pi gamma0 / T^2, 1.5 gamma0 T and T^2."""
    return (
        gamma0 / (2.0 * T),
        gamma0 * T / (TWO_PI * TWO_PI),
        gamma0 / T,
        gamma0 / TWO_PI,
        gamma0 * TWO_PI / (T * T),
        1.5 * gamma0 * T,
        T * T,
    )


@kernel(inline=True)
def spin_values(r, sn, cs, coef, phase):
    """theta, gamma, gamma', gamma'' of spin-up (phase 1) or spin-down (phase 3) at r.

    ``r`` from ``spin_time``; ``sn``, ``cs``: sin and cos of s = 2 pi r / T, given by the
    caller (libm in ``profile_phase``, a rotation along a run of nodes in
    ``forcing_walk``) so that both use the same formulas; ``coef``: ``spin_coefficients``.
    """
    half_rate, theta_amp, rate, gamma_amp, accel_amp, theta_mid, t2 = coef
    # 1 - cos s without cancellation near s = 0
    one_m_cos = sn * sn / (1.0 + cs) if cs > 0.0 else 1.0 - cs
    if phase == 1:
        theta = half_rate * (r * r) - theta_amp * one_m_cos
        gamma = rate * r - gamma_amp * sn
        return theta, gamma, rate * one_m_cos, accel_amp * sn
    theta = theta_mid - half_rate * (r * r - t2) + theta_amp * one_m_cos
    gamma = gamma_amp * sn - rate * r
    return theta, gamma, -rate * one_m_cos, -accel_amp * sn


@kernel
def phase_of(t, T):
    """Phase (as in ``profile_phase``) that contains time ``t``; ends belong to the left."""
    if t <= 0.0:
        return 0
    if t <= T:
        return 1
    if t <= 2.0 * T:
        return 2
    if t <= 3.0 * T:
        return 3
    return 4


@kernel
def theta_profile(t, gamma0, T):
    """Hub angle theta(t) = int_0^t gamma for the speed profile of eq. (27).

    theta = gamma0 t^2 / (2T) - gamma0 T (1 - cos(2 pi t / T)) / (4 pi^2)      on [0, T],
    theta = gamma0 T / 2 + gamma0 (t - T)                                       on [T, 2T],
    theta = 3 gamma0 T / 2 - gamma0 ((t - 3T)^2 - T^2) / (2T)
            + gamma0 T (1 - cos(2 pi t / T)) / (4 pi^2)                         on [2T, 3T],
    theta = 2 gamma0 T after 3T, 0 before 0 (continuous at T, 2T, 3T).

    Parameters
    ----------
    t, gamma0, T : float

    Returns
    -------
    theta : float
    """
    return profile_phase(t, gamma0, T, phase_of(t, T))[0]


@kernel
def profile_samples(tau, gamma0, T, gamma, theta):
    """gamma (as ``profiles.speed_profile``) and theta at the times ``tau``, in place.

    Parameters
    ----------
    tau : ndarray, shape (n,)
    gamma0, T : float
    gamma, theta : ndarray, shape (n,)
        Filled.
    """
    for i in range(tau.shape[0]):
        gamma[i] = speed_profile(tau[i], gamma0, T)[0]
        theta[i] = theta_profile(tau[i], gamma0, T)


@kernel
def kernel_moments(x, A, B):
    """Moments A_m = int_0^1 cos(x v) v^m dv and B_m = int_0^1 sin(x v)/x v^m dv.

    Taylor series for x < SERIES_BELOW (B is regular at x = 0), else the recurrence
    A_m = (sin x - m x B_{m-1}) / x, B_m = (m A_{m-1} - cos x + [m = 0]) / x^2.

    Parameters
    ----------
    x : float
        omega h >= 0.
    A, B : ndarray, shape (N_MOMENTS,)
        Filled in place.
    """
    nm = A.shape[0]
    if x < SERIES_BELOW:
        x2 = x * x
        for m in range(nm):
            sa = 0.0
            sb = 0.0
            term_a = 1.0  # (-1)^k x^(2k) / (2k)!
            term_b = 1.0  # (-1)^k x^(2k) / (2k + 1)!
            for k in range(SERIES_TERMS):
                sa += term_a / (m + 2 * k + 1)
                sb += term_b / (m + 2 * k + 2)
                term_a *= -x2 / ((2 * k + 1) * (2 * k + 2))
                term_b *= -x2 / ((2 * k + 2) * (2 * k + 3))
            A[m] = sa
            B[m] = sb
        return
    sn = math.sin(x)
    cs = math.cos(x)
    A[0] = sn / x
    B[0] = (1.0 - cs) / (x * x)
    for m in range(1, nm):
        A[m] = (sn - m * x * B[m - 1]) / x
        B[m] = (m * A[m - 1] - cs) / (x * x)


@kernel
def step_coefficients(omega, phi_a, delta, h, prop, w_eta, w_deta, A, B):
    """Propagator and forcing weights of one step of length ``h`` for every mode.

    Parameters
    ----------
    omega : ndarray, shape (N,)
        Natural frequencies (>= 0).
    phi_a : ndarray, shape (N,)
        p = Phi^T a.
    delta : float
        Eccentricity (the forcing is delta p_k F).
    h : float
        Step length.
    prop : ndarray, shape (3, N)
        Filled with cos(omega h), sin(omega h)/omega, -omega sin(omega h).
    w_eta, w_deta : ndarray, shape (N_DATA, N)
        Filled with the weights of the step data (``HERMITE`` order) in eta(h) and eta'(h).
    A, B : ndarray, shape (N_MOMENTS,)
        Work space.
    """
    n = omega.shape[0]
    for k in range(n):
        x = omega[k] * h
        kernel_moments(x, A, B)
        prop[0, k] = math.cos(x)
        prop[1, k] = h * A[0]  # sin(x)/omega = h sin(x)/x
        prop[2, k] = -omega[k] * math.sin(x)
        scale = delta * phi_a[k]
        for j in range(N_DATA):
            se = 0.0
            sd = 0.0
            for m in range(N_MOMENTS):
                se += HERMITE[j][m] * B[m]
                sd += HERMITE[j][m] * A[m]
            w_eta[j, k] = scale * h * se
            w_deta[j, k] = scale * sd


@kernel
def forcing_data(t, gamma0, T, phase):
    """H = -i gamma e^{i theta}, F = H' and F' = H'' at ``t``, and e^{i theta}.

    Parameters
    ----------
    t, gamma0, T : float
    phase : int
        Phase whose formulas are used (see ``profile_phase``).

    Returns
    -------
    tuple of float
        (Re H, Im H, Re F, Im F, Re F', Im F', cos theta, sin theta, gamma).
    """
    theta, g, gd, gdd = profile_phase(t, gamma0, T, phase)
    ct = math.cos(theta)
    st = math.sin(theta)
    return (*forcing_from_rotation(ct, st, g, gd, gdd), ct, st, g)


@kernel(inline=True)
def forcing_from_rotation(ct, st, g, gd, gdd):
    """H, F = H' and F' = H'' from e^{i theta} = (ct, st) and gamma, gamma', gamma''.

    Returns
    -------
    tuple of float
        (Re H, Im H, Re F, Im F, Re F', Im F').
    """
    g2 = g * g
    a = 3.0 * g * gd
    b = g2 * g - gdd
    return (
        g * st,
        -g * ct,
        g2 * ct + gd * st,
        g2 * st - gd * ct,
        a * ct - b * st,
        a * st + b * ct,
    )
