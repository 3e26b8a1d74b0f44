"""The speed profile along a run of nodes by complex rotations, with few libm calls.

A forcing table (``forcing_tables.forcing_table``) needs, at every node t of a profile,
e^{i theta(t)} and, in spin-up and spin-down, cos and sin of s = 2 pi r / T
(``fixed_axes.spin_time``): four libm calls per node if each is evaluated on its own, and
they are most of a table's cost. Along the nodes both angles move by small, known amounts:

- s moves by 2 pi d / T over a step of length d. Steps of one profile have few distinct
  lengths, so e^{i 2 pi d / T} comes from libm once per length ``d_ref`` and is corrected to
  first order for the round-off between equal steps (``angle_step``); d = t_b - t_a is the
  difference of the node times themselves, so the increments add up to the angle of the
  last node, not of a sum of step lengths.
- theta moves by dtheta = theta(t_b) - theta(t_a), with theta from the phase's formulas at
  both ends (``fixed_axes.spin_values``, the same as the plain evaluation); |dtheta| is at
  most gamma0 d, and e^{i dtheta} comes from its Taylor polynomial (``small_rotation``).

Each rotation adds a few units of round-off, so the walk starts again from libm values
(``anchor``, bit for bit the plain evaluation) at every phase change and every
ANCHOR_EVERY steps, which bounds the drift to about ANCHOR_EVERY ulps of the angle.
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.fixed_axes import (
    TWO_PI,
    profile_phase,
    spin_coefficients,
    spin_time,
    spin_values,
)

# Steps between two libm anchors of a walk (the drift grows about linearly with it).
ANCHOR_EVERY = 32
# |x| up to which ``small_rotation`` uses its polynomial: the first term left out,
# x^16 / 16!, is below 1e-18 there.
POLY_BELOW = 0.5
# |x| up to which the polynomials stop at x^8 and x^9 (x^10 / 10! < 1e-18 there).
SHORT_POLY_BELOW = 0.07
# A step length further than this (relative) from ``d_ref`` gets its own libm rotation; the
# first-order correction's error (d - d_ref)^2 (2 pi / T)^2 / 2 stays below round-off.
STEP_REFRESH_RTOL = 1e-9
# Taylor coefficients (-1)^k / (2k)! of cos and (-1)^k / (2k + 1)! of sin, k = 1..7.
C2, C4, C6, C8 = -1.0 / 2.0, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0
C10, C12, C14 = -1.0 / 3628800.0, 1.0 / 479001600.0, -1.0 / 87178291200.0
S3, S5, S7, S9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
S11, S13, S15 = -1.0 / 39916800.0, 1.0 / 6227020800.0, -1.0 / 1307674368000.0


@kernel(inline=True)
def small_rotation(x):
    """cos x and sin x: Taylor polynomials for |x| <= POLY_BELOW (shorter ones for
    |x| <= SHORT_POLY_BELOW), libm beyond."""
    if abs(x) > POLY_BELOW:
        return math.cos(x), math.sin(x)
    x2 = x * x
    if abs(x) <= SHORT_POLY_BELOW:
        c = 1.0 + x2 * (C2 + x2 * (C4 + x2 * (C6 + x2 * C8)))
        return c, x * (1.0 + x2 * (S3 + x2 * (S5 + x2 * (S7 + x2 * S9))))
    c_high = C8 + x2 * (C10 + x2 * (C12 + x2 * C14))
    s_high = S9 + x2 * (S11 + x2 * (S13 + x2 * S15))
    c = 1.0 + x2 * (C2 + x2 * (C4 + x2 * (C6 + x2 * c_high)))
    s = x * (1.0 + x2 * (S3 + x2 * (S5 + x2 * (S7 + x2 * s_high))))
    return c, s


@kernel(inline=True)
def rotate(c, s, fc, fs):
    """(c + i s) (fc + i fs)."""
    return c * fc - s * fs, s * fc + c * fs


@kernel
def anchor(t, gamma0, T, phase):
    """The profile at ``t`` from libm, as ``fixed_axes.forcing_data`` evaluates it.

    Returns
    -------
    tuple of float
        (theta, gamma, gamma', gamma'', cos s, sin s, cos theta, sin theta); cos s, sin s
        are 1, 0 outside spin-up and spin-down.
    """
    cs, sn = 1.0, 0.0
    if phase == 1 or phase == 3:
        r = spin_time(t, T, phase)
        s = TWO_PI * r / T
        sn = math.sin(s)
        cs = math.cos(s)
        theta, g, gd, gdd = spin_values(r, sn, cs, spin_coefficients(gamma0, T), phase)
    else:
        theta, g, gd, gdd = profile_phase(t, gamma0, T, phase)
    return theta, g, gd, gdd, cs, sn, math.cos(theta), math.sin(theta)


@kernel(inline=True)
def angle_step(d, T, d_ref, fc, fs):
    """e^{i 2 pi d / T} from that of a reference step ``d_ref`` (``fc``, ``fs``).

    Returns ``(fc', fs', d_ref', fc, fs)``: the rotation of ``d``, and the reference for the
    next step (``d`` itself, with its libm rotation, when it is not close to ``d_ref``).
    """
    if abs(d - d_ref) > STEP_REFRESH_RTOL * d_ref:
        d_ref = d
        fc = math.cos(TWO_PI * d / T)
        fs = math.sin(TWO_PI * d / T)
    e = (d - d_ref) * (TWO_PI / T)
    return fc - fs * e, fs + fc * e, d_ref, fc, fs


@kernel(inline=True)
def walk(ta, tb, gamma0, T, coef, phase, theta, cs, sn, ct, st, d_ref, fc, fs):
    """The profile at ``tb`` from its state at ``ta`` (same phase, 1, 2 or 3).

    ``coef``: ``fixed_axes.spin_coefficients`` of the profile; ``theta``, ``cs``, ``sn``,
    ``ct``, ``st``: theta, cos s, sin s, cos theta, sin theta at ``ta``; ``d_ref``, ``fc``,
    ``fs``: the reference step of ``angle_step``.

    Returns
    -------
    tuple
        (theta, gamma, gamma', gamma'', cos s, sin s, cos theta, sin theta) at ``tb`` and the
        reference step (d_ref, fc, fs) for the next call.
    """
    if phase == 2:  # steady: ``fixed_axes.profile_phase``'s formulas, inlined
        theta_b, g, gd, gdd = gamma0 * (tb - 0.5 * T), gamma0, 0.0, 0.0
    else:
        rc, rs, d_ref, fc, fs = angle_step(tb - ta, T, d_ref, fc, fs)
        cs, sn = rotate(cs, sn, rc, rs)
        theta_b, g, gd, gdd = spin_values(spin_time(tb, T, phase), sn, cs, coef, phase)
    dc, ds = small_rotation(theta_b - theta)
    ct, st = rotate(ct, st, dc, ds)
    return theta_b, g, gd, gdd, cs, sn, ct, st, d_ref, fc, fs
