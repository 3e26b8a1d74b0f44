"""The libm-free turns of the exponential method's step, against libm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hubrod_sweep.kernels.exponential import rotation
from hubrod_sweep.kernels.exponential.solve import ANCHOR_EVERY
from hubrod_sweep.kernels.profiles import pulse_phase, torque_drive, torque_drive_stages
from hubrod_sweep.methods import exponential as torque_exponential
from hubrod_sweep.scenes import common as scenes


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
        c, s = pulse_phase(t, pulse)
        c1, s1 = torque_drive_stages(t, h, e0, pulse, math.cos(half), math.sin(half), c, s, out)
        for i, ti in enumerate((t, t + 0.5 * h, t + h)):
            p, e = torque_drive(ti, e0, pulse)
            assert abs(out[i, 0] - p) <= 1e-14 * scale, (t, h, i)
            assert abs(out[i, 1] - e) <= 1e-14 * e0, (t, h, i)
        if t < pulse:  # the phase at t + h, for the next step
            c_end, s_end = pulse_phase(t + h, pulse)
            assert abs(c1 - c_end) <= 1e-15 and abs(s1 - s_end) <= 1e-15, (t, h)
        else:
            assert (c1, s1) == (c, s)


def test_anchored_turns_do_not_drift_over_a_long_run():
    """The step's cos and sin of theta and of the pulse's phase, turned from step to step
    and made anew every ANCHOR_EVERY steps, give the same run as libm at every step
    (anchor_every = 1) to round-off over 16000 steps, the hub turned by some 490 rad.

    The run itself amplifies round-off to a few 1e-13 (anchored every 4, 16 or 64 steps:
    3.3e-13, 3.3e-13, 1.7e-13 of the largest tip); never anchored it is 7.7e-13 off: no
    drift seen here, and the anchor bounds it on longer runs. A turn off by 1e-15 a step
    would show as 1.6e-11.
    """
    case = {
        "alpha": 0.4, "beta": 0.75, "delta": 0.08, "eta_h": 1.0, "eta_1": 1e-5,
        "E0": 0.02, "T": 400.0, "t_end": 800.0, "N": 4, "model": "galerkin",
    }  # fmt: skip
    prep = torque_exponential.prepare(case, scenes.build_model(case))
    grid = torque_exponential.checked_grid(prep, case["t_end"], 0.05, 0.05)
    runs = {
        k: torque_exponential.solve(prep, grid, 0.05, anchor_every=k)[0]
        for k in (1, ANCHOR_EVERY, 10**9)
    }
    assert runs[ANCHOR_EVERY][-1, 4] > 400.0  # (theta at the end)
    tips = {k: run[:, :2] for k, run in runs.items()}
    scale = np.abs(tips[1]).max()
    assert np.abs(tips[ANCHOR_EVERY] - tips[1]).max() / scale < 1e-12
    assert np.abs(tips[10**9] - tips[1]).max() / scale < 1e-11
