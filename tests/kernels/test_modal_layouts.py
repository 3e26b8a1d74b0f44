"""The modal batch kernel's two lane layouts give the same summaries, case by case."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.kernels.modal.batch import _step_peak
from hubrod_sweep.kernels.modal.case_lanes import (
    CASE_LANE_BLOCKS,
    CASE_LANES,
    MODE_LANES,
    OWN_TABLE_LANES,
    layout_of,
)
from hubrod_sweep.kernels.modal.lane_peaks import hermite_peak
from hubrod_sweep.methods import modal
from hubrod_sweep.scenes.outputs import PEAK_NAMES

SUMMARIES = list(PEAK_NAMES)  # (the root moment's modulus too)


def random_cases(n: int, seed: int) -> dict[str, np.ndarray]:
    """``n`` random prescribed cases over a few profiles and N, some of them diverging."""
    rng = np.random.default_rng(seed)
    profile = rng.integers(0, 3, n)  # cases share a few forcing tables
    delta = 10.0 ** rng.uniform(-3.0, 0.0, n)
    delta[rng.choice(n, 6, replace=False)] = 1e9  # past the divergence bound
    return {
        "alpha": rng.uniform(0.0, 2.0, n),
        "beta": rng.uniform(0.0, 1.0, n),
        "N": rng.integers(2, 9, n),
        "delta": delta,
        "gamma0": np.array([0.2, 0.6, 1.5])[profile],
        "T": np.array([15.0, 4.0, 2.0])[profile],
        "t_end": np.array([30.0, 14.0, 7.0])[profile],
        "save_dt": np.array([0.125, 0.1, 0.05])[profile],
        "dt": np.array([0.125, 0.05, 0.05])[profile],
    }


def test_case_lanes_give_the_mode_lanes_summaries_on_random_cases():
    cases = random_cases(200, seed=3)
    fields = [*SUMMARIES, "status"]
    modes = modal.run_batch(cases, fields, layout=MODE_LANES)
    lanes = modal.run_batch(cases, fields, layout=CASE_LANE_BLOCKS)
    np.testing.assert_array_equal(lanes["status"], modes["status"])
    assert (modes["status"] == status_codes.DIVERGED).sum() >= 6  # failures are compared too
    assert (modes["status"] == status_codes.OK).sum() > 100
    for name in SUMMARIES:
        np.testing.assert_allclose(lanes[name], modes[name], rtol=1e-12, atol=0.0)
        assert np.all(modes[name][modes["status"] == status_codes.OK] > 0.0)


def sampled_cases(n: int, seed: int) -> dict[str, np.ndarray]:
    """``n`` random cases of a sampled design: every case its own profile, and cases that
    differ in N, t_end (some ending before 3T), save_dt and dt; some diverge or are NaN."""
    rng = np.random.default_rng(seed)
    cases = random_cases(n, seed)
    cases["gamma0"] = rng.uniform(0.05, 1.5, n)
    cases["T"] = np.exp(rng.uniform(np.log(0.5), np.log(30.0), n))
    cases["t_end"] = rng.choice([20.0, 60.0], n)
    cases["save_dt"] = rng.choice([0.125, 0.1], n)
    cases["dt"] = rng.choice([0.125, 0.05], n)
    cases["delta"][rng.choice(n, 2, replace=False)] = np.nan
    return cases


def test_own_table_lanes_give_the_mode_lanes_summaries_on_sampled_cases():
    cases = sampled_cases(240, seed=4)
    fields = [*SUMMARIES, "residual_amplitude", "status"]
    modes = modal.run_batch(cases, fields, layout=MODE_LANES)
    lanes = modal.run_batch(cases, fields, layout=OWN_TABLE_LANES)
    np.testing.assert_array_equal(lanes["status"], modes["status"])
    assert (modes["status"] == status_codes.DIVERGED).sum() >= 4
    assert (modes["status"] == status_codes.NONFINITE).sum() == 2
    assert (modes["status"] == status_codes.OK).sum() > 100
    for name in SUMMARIES:
        np.testing.assert_allclose(lanes[name], modes[name], rtol=1e-12, atol=0.0)
    residual = modes["residual_amplitude"]
    assert 0 < np.isnan(residual).sum() < residual.size - 100  # (motion not ended, failed)
    scale = np.nanmax(residual)
    np.testing.assert_allclose(
        lanes["residual_amplitude"], residual, rtol=1e-12, atol=1e-13 * scale
    )


def test_a_failing_case_leaves_the_other_cases_of_its_block_alone():
    cases = random_cases(CASE_LANES, seed=5)
    cases["delta"][:] = 0.01
    cases["N"][:] = 4
    alone = modal.run_batch(cases, SUMMARIES, layout=CASE_LANE_BLOCKS)
    cases["delta"][7] = np.inf  # non-finite from the first step on
    mixed = modal.run_batch(cases, [*SUMMARIES, "status"], layout=CASE_LANE_BLOCKS)
    assert mixed["status"][7] == status_codes.NONFINITE
    keep = np.arange(CASE_LANES) != 7
    assert np.all(mixed["status"][keep] != status_codes.NONFINITE)
    for name in SUMMARIES:
        np.testing.assert_array_equal(mixed[name][keep], alone[name][keep])


def test_layout_follows_the_modes_and_what_is_stored():
    assert layout_of(4, True) == CASE_LANE_BLOCKS
    assert layout_of(4, False) == MODE_LANES  # samples or states: mode lanes only
    assert layout_of(40, True) == MODE_LANES
    assert layout_of(4, True, cases_per_block=1.0) == OWN_TABLE_LANES  # a table per case


@pytest.mark.parametrize("seed", range(3))
def test_branch_free_peak_equals_the_bounded_one(seed):
    rng = np.random.default_rng(seed)
    for x0, x1, m0, m1, peak in rng.normal(size=(2000, 5)):
        peak = abs(peak)
        assert hermite_peak(peak, x0, x1, m0, m1) == pytest.approx(
            _step_peak(peak, x0, x1, m0, m1), rel=1e-14
        )
