"""The libm-free turns of the exponential method's step, against libm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hubrod_sweep.kernels import rotation
from hubrod_sweep.kernels.profiles import torque_drive, torque_drive_stages


@pytest.mark.parametrize(
    "largest", [1e-9, rotation.SHORT_BELOW, rotation.SERIES_BELOW, 3.0], ids=str
)
def test_turned_is_cos_and_sin_of_the_turned_angle(largest):
    """Both series (and libm beyond them) give cos, sin of angle + d to round-off: within
    3 ulp of 1 of the long-double values (a series one term short is off by 2e-14 at
    SERIES_BELOW, 7e-13 at SHORT_BELOW)."""
    rng = np.random.default_rng(7)
    angles = rng.uniform(-4.0, 4.0, 4000)
    turns = rng.uniform(-largest, largest, 4000)
    exact = angles.astype(np.longdouble) + turns.astype(np.longdouble)
    worst = 0.0
    for angle, d, x in zip(angles, turns, exact, strict=True):
        c, s = rotation.turned(angle, math.cos(angle), math.sin(angle), d)
        worst = max(worst, float(abs(c - np.cos(x))), float(abs(s - np.sin(x))))
    assert worst <= 3 * 2.2e-16


def test_torque_drive_stages_are_torque_drive_at_the_three_stage_times():
    """p and E at t, t + h/2, t + h, to round-off of the largest, also where the step
    starts at 0, ends on the pulse's end T, straddles it, or lies after it."""
    e0, pulse = 1.5, 25.0
    out = np.empty((3, 2))
    scale = e0 * pulse / math.pi  # (the largest p)
    for t, h in [(0.0, 0.05), (3.3, 0.05), (12.5, 0.25), (24.95, 0.05), (24.9, 0.2),
                 (30.0, 0.05), (1.0, 6.0)]:  # fmt: skip
        half = math.pi * h / pulse
        torque_drive_stages(t, h, e0, pulse, math.cos(half), math.sin(half), out)
        for i, ti in enumerate((t, t + 0.5 * h, t + h)):
            p, e = torque_drive(ti, e0, pulse)
            assert abs(out[i, 0] - p) <= 1e-14 * scale, (t, h, i)
            assert abs(out[i, 1] - e) <= 1e-14 * e0, (t, h, i)
