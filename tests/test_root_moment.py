"""``root_moment_max``: the largest |root_mv + i root_mw| over the run, by every method.

It lies between the larger of the two directions' peaks and their Pythagorean sum; it is the
largest modulus of a history stored at every step (the stepped methods watch the steps'
ends); the modal method's continuous peak agrees with RK4 at a small step.
"""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep import api
from hubrod_sweep.execute.worker import simulate
from tests.sweep_studies import PRESCRIBED, TORQUE, study

# The prescribed spin-up of tests/sweep_studies.py, long enough for the rod to whirl.
SPIN = {
    "alpha": 0.5, "beta": 0.8, "delta": 0.05, "gamma0": 1.0, "T": 3.0, "N": 4,
    "t_end": 12.0, "save_dt": 0.01, "dt": 0.01,
}  # fmt: skip
PULSE = {
    "alpha": 0.5, "beta": 1.0, "delta": 0.1, "eta_h": 5.0, "eta_1": 0.0, "E0": 1.0, "T": 3.0,
    "N": 4, "t_end": 12.0, "save_dt": 0.01, "dt": 0.01,
}  # fmt: skip
RUNS = [
    ("prescribed", "rk4", SPIN),
    ("prescribed", "newmark", SPIN),
    ("prescribed", "modal", SPIN),
    ("torque", "rk4", PULSE),
    ("torque", "newmark", PULSE),
    ("torque", "exponential", PULSE),
]


def _run(scene: str, method: str, case: dict) -> dict:
    return simulate(scene, {**case, "method": method, "integrator": method})


@pytest.mark.parametrize(("scene", "method", "case"), RUNS)
def test_between_the_larger_direction_and_the_pythagorean_sum(scene, method, case):
    out = _run(scene, method, case)
    mv, mw, both = out["root_mv_max"], out["root_mw_max"], out["root_moment_max"]
    assert out["status"] == 0 and min(mv, mw) > 1e-3
    assert max(mv, mw) <= both <= np.hypot(mv, mw)
    # the two directions peak at different times here: strictly inside the bounds
    assert max(mv, mw) * (1 + 1e-3) < both < np.hypot(mv, mw) * (1 - 1e-3)


@pytest.mark.parametrize(("scene", "method", "case"), [r for r in RUNS if r[1] != "modal"])
def test_stepped_methods_give_the_largest_modulus_of_every_step(scene, method, case):
    # save_dt = dt: every step's end is a stored sample, and the peak is watched there
    out = _run(scene, method, case)
    stored = float(np.hypot(out["root_mv"], out["root_mw"]).max())
    assert out["root_moment_max"] == pytest.approx(stored, rel=1e-14)


def test_modal_continuous_peak_agrees_with_rk4_at_a_small_step():
    # modal: 20 steps per unit time, samples far apart; its peaks are those of the continuous
    # solution (converged to 2e-8 here: dt = 0.01 moves them by less). RK4 at dt = 1e-3
    # watches every step's end, which lands within 1e-7 of the continuous peak.
    modal = _run("prescribed", "modal", {**SPIN, "dt": 0.05, "save_dt": 1.0})
    rk4 = _run("prescribed", "rk4", {**SPIN, "dt": 1e-3, "save_dt": 1.0})
    for name in ("root_mv_max", "root_mw_max", "root_moment_max"):
        assert modal[name] == pytest.approx(rk4[name], rel=1e-6), name
    # the largest modulus at the modal steps' ends alone misses it by far more
    ends = _run("prescribed", "modal", {**SPIN, "dt": 0.05, "save_dt": 0.05})
    sampled = float(np.hypot(ends["root_mv"], ends["root_mw"]).max())
    assert sampled < modal["root_moment_max"] * (1 - 1e-5)


@pytest.mark.parametrize(("base", "method"), [(PRESCRIBED, "modal"), (TORQUE, "rk4")])
def test_summaries_carry_the_combined_peak(base, method):
    spec = study(base, {"alpha": [0.1, 1.0]}, study={"store": "summary"})
    spec["time"]["integrator"] = method
    summary = api.run(spec, workers=1)
    full = api.run(study(base, {"alpha": [0.1, 1.0]}, time={"integrator": method}), workers=1)
    peak = summary.root_moment_max
    assert peak.dims == ("alpha",) and peak.attrs["units"] == "1"
    # (modal: the summaries run in case lanes, the full histories in mode lanes, whose row
    # sums differ in order)
    np.testing.assert_allclose(peak, full.root_moment_max, rtol=1e-13)
    low = np.maximum(summary.root_mv_max, summary.root_mw_max)
    assert (low <= peak).all() and (
        peak <= np.hypot(summary.root_mv_max, summary.root_mw_max)
    ).all()
