"""The largest modulus of a complex cubic Hermite over one step: the combined root moment.

On each step the modal method knows an output row z = v + i w and its rate at both ends, and
the cubic Hermite p(u) (p(0) = z0, p(1) = z1, p'(0) = m0, p'(1) = m1, m = h z') follows it
to O(h^4), as for the components (``batch.cubic_peak``). The largest |p(u)| on [0, 1] is at
an end or where |p|^2, a real polynomial of degree 6, has an interior maximum: a root of its
derivative D (degree 5) at which D falls through 0. The roots are isolated by the signs of
D's Bernstein coefficients on dyadic pieces of [0, 1]: their number of sign changes bounds
the number of roots on the piece and has its parity, so a piece with none has no root, one
with one change has exactly one (found by the Illinois method), and one with more is
halved. A step is only searched when its control points z0, z0 + m0/3, z1 - m1/3, z1
reach past the peak so far (``inner_hull_squared``: the convex hull of the control polygon
holds the curve), and then only when the Bernstein coefficients of |p|^2 do too
(``bound_squared``, a tighter bound from a few products of the same points). In a sweep
fewer than 1 % of the steps get that far.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel

THIRD = 1.0 / 3.0
# A piece this many halvings deep that still shows two or more sign changes holds a double
# root of D (or two within 2^-MAX_DEPTH): |p| is taken at its ends and midpoint, which on a
# piece that narrow are within O(4^-MAX_DEPTH) of its largest value.
MAX_DEPTH = 12
# The root of D is taken once its bracket or its last correction is this narrow: |p|^2 is
# flat at a maximum, so an error e in u changes it by O(e^2).
ROOT_TOL = 1e-12
ROOT_MAX_ITER = 100
# C(j, k) / C(5, k): D's power coefficients on a piece to its Bernstein coefficients.
_BERNSTEIN = np.array(
    [[math.comb(j, k) / math.comb(5, k) if k <= j else 0.0 for k in range(6)] for j in range(6)]
)


@kernel(inline=True)
def squared_coefficients(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i):
    """The Bernstein coefficients b1 .. b5 of |p(u)|^2 on [0, 1] (degree 6; b0 = |z0|^2 and
    b6 = |z1|^2), from p's control points P0 = z0, P1 = z0 + m0/3, P2 = z1 - m1/3, P3 = z1:
    b_k = sum over i + j = k of C(3, i) C(3, j) / C(6, k) Re(P_i conj(P_j)). Each is a mean of
    such products, so max(b0 .. b6) bounds |p|^2 by at most the largest |P_k|^2."""
    ar = z0r + THIRD * m0r
    ai = z0i + THIRD * m0i
    br = z1r - THIRD * m1r
    bi = z1i - THIRD * m1i
    b1 = z0r * ar + z0i * ai
    b2 = 0.4 * (z0r * br + z0i * bi) + 0.6 * (ar * ar + ai * ai)
    b3 = 0.1 * (z0r * z1r + z0i * z1i) + 0.9 * (ar * br + ai * bi)
    b4 = 0.4 * (ar * z1r + ai * z1i) + 0.6 * (br * br + bi * bi)
    b5 = br * z1r + bi * z1i
    return b1, b2, b3, b4, b5


@kernel(inline=True)
def inner_hull_squared(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i):
    """max(|P1|^2, |P2|^2) of p's inner control points: with |z0|^2 and |z1|^2, a bound of
    |p(u)|^2 on [0, 1] (the control polygon's convex hull holds the curve), cheaper than
    ``bound_squared``."""
    ar = z0r + THIRD * m0r
    ai = z0i + THIRD * m0i
    br = z1r - THIRD * m1r
    bi = z1i - THIRD * m1i
    return max(ar * ar + ai * ai, br * br + bi * bi)


@kernel(inline=True)
def bound_squared(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i):
    """A bound of |p(u)|^2 on [0, 1]: its largest Bernstein coefficient
    (``squared_coefficients``; the end ones are |z0|^2 and |z1|^2)."""
    b1, b2, b3, b4, b5 = squared_coefficients(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i)
    ends = max(z0r * z0r + z0i * z0i, z1r * z1r + z1i * z1i)
    return max(max(ends, max(b1, b2)), max(b3, max(b4, b5)))


@kernel
def _horner(c, u):
    s = 0.0
    for k in range(c.shape[0] - 1, -1, -1):
        s = s * u + c[k]
    return s


@kernel
def _sign_changes(f, lo, w, g):
    """Sign changes of the Bernstein coefficients of f (power form, degree 5) on [lo, lo + w],
    and whether f falls there: its first nonzero coefficient positive, its last negative.

    ``g`` (6,) is work space: f(lo + w t) in powers of t (a Taylor shift, then a scaling).
    """
    n = f.shape[0] - 1
    for k in range(n + 1):
        g[k] = f[k]
    for i in range(n):
        for k in range(n - 1, i - 1, -1):
            g[k] += lo * g[k + 1]
    scale = 1.0
    for k in range(n + 1):
        g[k] *= scale
        scale *= w
    changes = 0
    first = 0.0
    last = 0.0
    for j in range(n + 1):
        b = 0.0
        for k in range(j + 1):
            b += _BERNSTEIN[j, k] * g[k]
        if b != 0.0:
            if last != 0.0 and (b > 0.0) != (last > 0.0):
                changes += 1
            first = b if first == 0.0 else first
            last = b
    return changes, first > 0.0 and last < 0.0


@kernel
def _falling_root(f, lo, hi):
    """The root of f in (lo, hi), its only one there, where f falls through 0.

    An end may be a root itself (a neighbouring piece's, exactly 0): the bracket is halved
    until both ends have their signs, then narrowed by the Illinois method.
    """
    fl = _horner(f, lo)
    fr = _horner(f, hi)
    while not (fl > 0.0 and fr < 0.0):
        mid = 0.5 * (lo + hi)
        fm = _horner(f, mid)
        if fm == 0.0 or hi - lo <= ROOT_TOL:
            return mid
        if fm > 0.0:
            lo, fl = mid, fm
        else:
            hi, fr = mid, fm
    side = 0
    u = 0.5 * (lo + hi)
    for _ in range(ROOT_MAX_ITER):
        new = (lo * fr - hi * fl) / (fr - fl)
        done = abs(new - u) <= ROOT_TOL or hi - lo <= ROOT_TOL
        u = new
        if done:
            break
        fu = _horner(f, u)
        if fu == 0.0:
            break
        if fu > 0.0:
            lo, fl = u, fu
            if side == 1:
                fr *= 0.5
            side = 1
        else:
            hi, fr = u, fu
            if side == -1:
                fl *= 0.5
            side = -1
    return u


@kernel(inline=True)
def _modulus(ar, ai, br, bi, cr, ci, dr, di, u):
    """|((a u + b) u + c) u + d|."""
    pr = ((ar * u + br) * u + cr) * u + dr
    pi = ((ai * u + bi) * u + ci) * u + di
    return math.sqrt(pr * pr + pi * pi)


@kernel
def modulus_peak(peak, z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i):
    """``peak`` raised to the largest |p(u)| on [0, 1], ends included (module docstring).

    z0, z1: the row at the step's ends; m0, m1: h times its rate there (real and imaginary
    parts).
    """
    ends = max(z0r * z0r + z0i * z0i, z1r * z1r + z1i * z1i)
    hull = max(ends, inner_hull_squared(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i))
    if hull <= peak * peak:
        return peak  # (the whole step stays within the peak so far)
    best = max(peak, math.sqrt(ends))
    if bound_squared(z0r, z0i, z1r, z1i, m0r, m0i, m1r, m1i) <= best * best:
        return best  # (no point inside the step beats its ends or the peak so far)
    # p = ((a u + b) u + c) u + d
    ar = 2.0 * z0r + m0r - 2.0 * z1r + m1r
    ai = 2.0 * z0i + m0i - 2.0 * z1i + m1i
    br = -3.0 * z0r - 2.0 * m0r + 3.0 * z1r - m1r
    bi = -3.0 * z0i - 2.0 * m0i + 3.0 * z1i - m1i
    cr, ci, dr, di = m0r, m0i, z0r, z0i
    # |p|^2 = sum_k e_k u^k; its derivative D = sum_k (k + 1) e_(k+1) u^k
    e1 = 2.0 * (cr * dr + ci * di)
    e2 = cr * cr + ci * ci + 2.0 * (br * dr + bi * di)
    e3 = 2.0 * (ar * dr + ai * di + br * cr + bi * ci)
    e4 = br * br + bi * bi + 2.0 * (ar * cr + ai * ci)
    e5 = 2.0 * (ar * br + ai * bi)
    e6 = ar * ar + ai * ai
    f = np.array([e1, 2.0 * e2, 3.0 * e3, 4.0 * e4, 5.0 * e5, 6.0 * e6])
    g = np.empty(6)
    depth = 0
    index = 0
    while True:
        w = 0.5**depth
        lo = index * w
        changes, falls = _sign_changes(f, lo, w, g)
        if changes >= 2 and depth < MAX_DEPTH:
            depth += 1
            index *= 2
            continue
        if changes >= 2:  # (at MAX_DEPTH)
            for u in (lo, lo + 0.5 * w, lo + w):
                best = max(best, _modulus(ar, ai, br, bi, cr, ci, dr, di, u))
        elif changes == 1 and falls:  # (one root: a maximum of |p|^2)
            u = _falling_root(f, lo, lo + w)
            best = max(best, _modulus(ar, ai, br, bi, cr, ci, dr, di, u))
        index += 1  # the next piece: up while this was a right half
        while index % 2 == 0 and depth > 0:
            index //= 2
            depth -= 1
        if depth == 0:
            return best
