"""Prescribed hub speed (eq. 27) and hub torque (eq. 28) as scalar kernels."""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel

TWO_PI = 2.0 * math.pi


@kernel
def speed_profile(t, gamma0, T):
    """Speed ratio gamma and its rate gamma' at time t for the profile of eq. (27).

    Spin-up on [0, T], steady gamma0 on [T, 2T], spin-down on [2T, 3T], rest after.
    gamma' is continuous; gamma'' jumps at T, 2T, 3T.

    Returns
    -------
    (gamma, gamma_dot) : tuple of float
    """
    if t <= 0.0:
        return 0.0, 0.0
    s = TWO_PI * t / T
    if t <= T:
        return gamma0 * t / T - gamma0 / TWO_PI * math.sin(s), gamma0 / T * (1.0 - math.cos(s))
    if t <= 2.0 * T:
        return gamma0, 0.0
    if t <= 3.0 * T:
        return (
            -gamma0 * (t - 3.0 * T) / T + gamma0 / TWO_PI * math.sin(s),
            -gamma0 / T * (1.0 - math.cos(s)),
        )
    return 0.0, 0.0


@kernel
def torque_profile(t, E0, T):
    """Torque ratio E(t) of eq. (28): E0 sin(2 pi t / T) on [0, T], zero after."""
    if t <= 0.0 or t >= T:
        return 0.0
    return E0 * math.sin(TWO_PI * t / T)


@kernel
def speed_samples(tau, gamma0, T, gamma, gamma_dot):
    """gamma and gamma' of eq. (27) at the times ``tau`` (shape (n,)), written in place."""
    for i in range(tau.shape[0]):
        gamma[i], gamma_dot[i] = speed_profile(tau[i], gamma0, T)


@kernel(inline=True)
def pulse_phase(t, T):
    """cos and sin of the torque pulse's phase 2 pi t / T (libm)."""
    angle = TWO_PI * t / T
    return math.cos(angle), math.sin(angle)


@kernel
def torque_drive(t, E0, T):
    """Angular momentum p(t) (the integral of E over [0, t]) and torque E(t) of eq. (28).

    p = E0 T / (2 pi) (1 - cos(2 pi t / T)) on [0, T]; the pulse is a whole period of the
    sine, so p is zero again from T on (the hub and rod end with no net angular momentum).

    Returns
    -------
    (p, E) : tuple of float
    """
    if t <= 0.0 or t >= T:
        return 0.0, 0.0
    cos_phase, sin_phase = pulse_phase(t, T)
    return _drive(cos_phase, sin_phase, E0, T)


@kernel(inline=True)
def _drive(cos_phase, sin_phase, E0, T):
    """(p, E) within the pulse from cos and sin of its phase 2 pi t / T."""
    return E0 * T / TWO_PI * (1.0 - cos_phase), E0 * sin_phase


@kernel
def torque_drive_stages(t, h, E0, T, cos_half, sin_half, c, s, out):
    """``torque_drive`` at t, t + h/2 and t + h into the rows of ``out`` (shape (3, 2)).

    ``c``, ``s``: cos and sin of the pulse's phase at t (``pulse_phase``, or those this
    returned for the step before); those at t + h/2 and t + h by turning it twice by the
    half step's phase pi h / T, whose cos and sin (``cos_half``, ``sin_half``) the caller
    makes once per step size: the same values to round-off, no libm call.

    Returns
    -------
    (c, s) : cos and sin of the phase at t + h (unchanged after the pulse)
    """
    if t >= T:  # (after the pulse: no torque, no momentum)
        out[:, :] = 0.0
        return c, s
    for i in range(3):
        if i > 0:
            c, s = c * cos_half - s * sin_half, s * cos_half + c * sin_half
        ti = t + 0.5 * h * i
        if ti <= 0.0 or ti >= T:
            out[i, 0], out[i, 1] = 0.0, 0.0
        else:
            out[i, 0], out[i, 1] = _drive(c, s, E0, T)
    return c, s
