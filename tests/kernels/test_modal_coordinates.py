"""The modal coordinates c, e of the modal method, built in the kernel as output rows."""

from __future__ import annotations

import numpy as np

from hubrod_sweep.methods import modal
from tests.kernels.test_modal_layouts import random_cases


def test_coordinates_from_the_kernel_equal_those_of_the_modal_states():
    cases = random_cases(60, seed=7)
    rows = modal.run_batch(cases, ["c", "e", "tip_v", "status"])
    states = modal.run_batch(cases, ["state", "tip_v", "status"])  # Phi eta e^{-i theta}
    n = rows["c"].shape[-1]
    np.testing.assert_array_equal(rows["status"], states["status"])
    np.testing.assert_array_equal(rows["tip_v"], states["tip_v"])
    for name, part in (("c", states["state"][..., :n]), ("e", states["state"][..., n : 2 * n])):
        got = rows[name]
        assert got.shape == part.shape
        np.testing.assert_array_equal(np.isnan(got), np.isnan(part))  # unfilled samples
        scale = np.nanmax(np.abs(part), axis=(1, 2), keepdims=True)
        assert np.all(scale[np.isfinite(scale)] > 0.0)
        assert np.nanmax(np.abs(got - part) / scale) <= 1e-12


def test_the_padding_modes_of_a_case_of_fewer_modes_are_zero():
    cases = random_cases(12, seed=2)
    cases["delta"][:] = 0.01
    cases["N"][:] = 3
    cases["N"][0] = 6
    for key in ("gamma0", "T", "t_end", "save_dt", "dt"):  # one time grid: no unfilled rows
        cases[key][:] = cases[key][0]
    out = modal.run_batch(cases, ["c", "e"])
    assert np.all(out["c"][1:, :, 3:] == 0.0) and np.all(out["e"][1:, :, 3:] == 0.0)
    assert np.all(np.abs(out["c"][1:, 1:, :3]).max(axis=1) > 0.0)
