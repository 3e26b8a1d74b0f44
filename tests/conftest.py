"""Shared test inputs: the paper's cases, as plain input mappings."""

from __future__ import annotations

import pytest

# The paper's Fig. 5 case (prescribed spin-up, steady rotation, spin-down).
FIG05 = {
    "alpha": 0.1,
    "beta": 1.0,
    "delta": 0.1,
    "N": 4,
    "gamma0": 0.2,
    "T": 15.0,
    "t_end": 60.0,
    "dt": 0.01,
    "save_dt": 0.05,
    "integrator": "rk4",
    "model": "galerkin",
}

# The paper's Fig. 8 case (torque-driven hub).
FIG08 = {
    "alpha": 0.5,
    "beta": 1.0,
    "delta": 0.05,
    "N": 4,
    "E0": 1.0,
    "T": 40.0,
    "eta_h": 20.0,
    "eta_1": 0.01**2 / 8.0,
    "t_end": 50.0,
    "dt": 0.005,
    "save_dt": 0.05,
    "integrator": "rk4",
    "model": "galerkin",
}


@pytest.fixture
def fig05() -> dict:
    return dict(FIG05)


@pytest.fixture
def fig08() -> dict:
    return dict(FIG08)


@pytest.fixture(scope="session")
def reference():
    """The Fig. 8 case by DOP853 on the dense transcription of eq. (23) (made once for the
    torque tests of every method)."""
    from tests.test_torque import fig08_dop853

    return fig08_dop853()
