"""The insertion ordering that replaces numba's sorts (compile time) in the kernels."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep.kernels.ordering import stable_order


@pytest.mark.parametrize("n", [0, 1, 2, 7, 60])
def test_stable_order_is_numpys_stable_argsort(n):
    """The same permutation as np.argsort(kind="stable"), ties included, for random,
    sorted, reversed and tied values."""
    rng = np.random.default_rng(n)
    cases = [
        rng.standard_normal(n),
        np.sort(rng.standard_normal(n)),
        np.sort(rng.standard_normal(n))[::-1].copy(),
        rng.integers(0, 3, n).astype(float),  # many ties
    ]
    for x in cases:
        np.testing.assert_array_equal(stable_order(x), np.argsort(x, kind="stable"))
