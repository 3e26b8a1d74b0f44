"""The modes scene's ``critical_speed_ratio``: the steady speed at which the lowest
rotating-frame frequency vanishes, omega_1 of the rod at rest (docs/model.md, "Steady
rotation"); in rad/s through ``to_si`` for a study given in SI."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import hubrod_sweep
from hubrod_sweep import cli
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import exact
from hubrod_sweep.scenes import common, modes
from tests.sweep_studies import MODES, study


@pytest.mark.parametrize(("alpha", "beta"), [(0.1, 1.0), (2.0, 0.6)])
def test_critical_speed_ratio_is_the_exact_first_frequency(alpha, beta):
    case = {"alpha": alpha, "beta": beta, "N": 30, "gamma": 0.7, "count": 3}
    out = simulate("modes", case)
    first = exact.point_mass_frequencies(alpha, beta, 1)[0]
    # Galerkin converges from above, at N = 30 to within 1e-6 (tests/test_modes.py)
    assert out["critical_speed_ratio"] == pytest.approx(first, rel=1e-6)
    assert out["critical_speed_ratio"] >= first * (1 - 1e-13)


@pytest.mark.parametrize("shortcuts", [True, False])
def test_lowest_rotating_frequency_vanishes_at_the_critical_speed(shortcuts):
    case = {"alpha": 0.5, "beta": 0.8, "N": 6, "count": 4, "shortcuts": shortcuts}
    critical = simulate("modes", {**case, "gamma": 0.0})["critical_speed_ratio"]
    # the same value at every gamma: a property of the rod
    assert simulate("modes", {**case, "gamma": 3.0})["critical_speed_ratio"] == critical
    # the 4N x 4N state-space problem at that speed has a zero frequency (a double root:
    # it comes out at the square root of round-off), and none below it
    mu = modes.rotating_frequencies(common.build_model(case), critical)
    assert mu[0] < 1e-6 and mu[1] > 0.1
    at = simulate("modes", {**case, "gamma": critical})["frequency"]
    assert at[0] < 1e-6
    below = simulate("modes", {**case, "gamma": 0.99 * critical})["frequency"]
    assert below[0] == pytest.approx(0.01 * critical, rel=1e-6)


def test_critical_speed_through_the_cli(tmp_path, capsys):
    path = tmp_path / "modes.toml"
    lines = [
        '[study]\nname = "crit"\nscene = "modes"',
        "[system]\nN = 8\nbeta = 1.0",
        "[modes]\ncount = 2",
        "[sweep]\nalpha = [0.0, 1.0]\ngamma = [0.0, 1.0, 2.0]",
    ]
    path.write_text("\n".join(lines) + "\n")
    output = tmp_path / "crit.nc"
    code = cli.main([str(path), "--output", str(output), "--workers", "1", "--quiet"])
    assert code == cli.EXIT_OK, capsys.readouterr().err
    with xr.open_dataset(output) as ds:
        crit = ds.critical_speed_ratio
        assert crit.dims == ("alpha", "gamma") and crit.attrs["units"] == "1"
        assert "critical hub speed" in crit.attrs["long_name"]
        np.testing.assert_array_equal(crit.values, crit.values[:, :1].repeat(3, axis=1))
        np.testing.assert_allclose(crit.values[:, 0], ds.omega.isel(mode=0, gamma=0), rtol=0)
        # alpha = 0: the bare cantilever's 3.5160 (N = 8 is converged to 1e-4)
        assert float(crit.sel(alpha=0.0, gamma=0.0)) == pytest.approx(3.5160153, rel=1e-4)


def test_critical_speed_in_radians_per_second():
    physical = {"m": 0.3, "L": 0.3, "d": 0.003, "E": 100e9, "rho": 7.2e3, "r0": 0.1, "J_H": 0.01}
    spec = study(MODES, {"gamma": [0.0, 1.0]}, system={"physical": physical})
    del spec["system"]["alpha"]
    spec["modes"].pop("gamma")
    ds = hubrod_sweep.run(spec, workers=1)
    si = hubrod_sweep.to_si(ds)
    ei = 100e9 * math.pi * 0.003**4 / 64
    omega_0 = math.sqrt(ei / (7.2e3 * math.pi * 0.003**2 / 4 * 0.3**4))
    assert si.critical_speed_ratio.attrs["units"] == "rad/s"
    np.testing.assert_allclose(si.critical_speed_ratio, ds.critical_speed_ratio * omega_0)
    # Table 1's rod (alpha = 19.65): omega_1 = 0.39 omega_0, about 12 rad/s
    first = exact.point_mass_frequencies(float(ds.attrs["alpha"]), 1.0, 1)[0]
    assert float(si.critical_speed_ratio[0]) == pytest.approx(first * omega_0, rel=1e-3)
