"""cos and sin of an angle turned by a small step, from those of the angle: no libm call.

The exponential method's step needs cos and sin of the hub angle at three stages and of
the torque pulse's phase at three times, and those of the next step's start; as libm
calls they were most of the step's fixed cost. Each is a small turn d of an angle whose
cos and sin are known, so the angle-addition formula with the Taylor series of cos d and
sin d (Horner in d^2) gives them to round-off (the step's kernel makes them anew by libm
every ``ANCHOR_EVERY`` steps, so that the round-off does not build up).
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel

# |d| up to which the series are used: their first term left out, d^15 / 15! (sin) and
# d^16 / 16! (cos), is then below 2.3e-17 (cos and sin are at most 1: a fifth of an ulp of
# 1); beyond, libm of the whole angle ...
SERIES_BELOW = 0.5
# ... and up to which the short ones (to d^7 and d^8; left out, d^9 / 9! and d^10 / 10!,
# below 4e-17) do: a stage's turn is usually h gamma / 2 ~ 0.01-0.1, and each term is a
# step of a Horner chain, whose latency is the cost.
SHORT_BELOW = 0.0625
# Coefficients of sin d / d and cos d in x = d^2, highest power first (for Horner).
SIN_SERIES = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(6, -1, -1))
COS_SERIES = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(7, -1, -1))
SIN_SHORT = SIN_SERIES[-4:]
COS_SHORT = COS_SERIES[-5:]


@kernel(inline=True)
def turned(angle, cos_a, sin_a, d):
    """(cos, sin) of angle + d, given cos_a, sin_a of ``angle``.

    By cos_a cos d - sin_a sin d and sin_a cos d + cos_a sin d, with cos d and sin d
    from their series (short ones for |d| <= SHORT_BELOW) for |d| <= SERIES_BELOW; else
    math.cos and math.sin of angle + d.
    """
    size = abs(d)
    if not size <= SERIES_BELOW:
        return math.cos(angle + d), math.sin(angle + d)
    x = d * d
    sin_d = 0.0
    cos_d = 0.0
    if size <= SHORT_BELOW:
        for c in SIN_SHORT:
            sin_d = sin_d * x + c
        for c in COS_SHORT:
            cos_d = cos_d * x + c
    else:
        for c in SIN_SERIES:
            sin_d = sin_d * x + c
        for c in COS_SERIES:
            cos_d = cos_d * x + c
    sin_d *= d
    return cos_a * cos_d - sin_a * sin_d, sin_a * cos_d + cos_a * sin_d
