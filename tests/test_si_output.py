"""A study given in SI units gives its output in SI too: ``t`` in seconds beside ``tau``, and
``hubrod_sweep.to_si`` for deflections in m, moments in N m and the hub's speed in rad/s."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import hubrod_sweep
from tests.sweep_studies import PRESCRIBED, study

# Table 1 of the paper, spun up to 2 rad/s over 15 s (studies/fig02_table1_spinup.toml), 1 s.
SI_STUDY = """\
[study]
name = "si"
scene = "prescribed"
[system]
N = 4
[system.physical]
m = 0.3
L = 0.3
d = 0.003
E = 100e9
rho = 7.2e3
r0 = 0.1
J_H = 0.01
[motion.physical]
omega = 2.0
T = 15.0
[time]
integrator = "modal"
[time.physical]
t_end = 1.0
dt = 1e-3
save_dt = 0.01
[sweep]
model = ["galerkin", "liu"]
"""
L, D, E, RHO = 0.3, 0.003, 100e9, 7.2e3
EI = E * math.pi * D**4 / 64
OMEGA_0 = math.sqrt(EI / (RHO * math.pi * D**2 / 4 * L**4))  # 31.06 rad/s (docs/model.md)


@pytest.fixture(scope="module")
def si_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("si") / "si.toml"
    path.write_text(SI_STUDY)
    output = path.with_suffix(".nc")
    return hubrod_sweep.run(path, output=output, workers=1), output


def test_time_in_seconds_beside_tau(si_run):
    ds, _ = si_run
    assert OMEGA_0 == pytest.approx(31.06, abs=0.01)
    assert ds.t.dims == ("tau",) and ds.t.attrs["units"] == "s"
    assert ds.t.values[-1] == pytest.approx(1.0) and ds.t.values[1] == pytest.approx(0.01)
    np.testing.assert_allclose(ds.t.values, ds.tau.values / OMEGA_0, rtol=1e-12)
    assert ds.tip_v.sel(model="galerkin").swap_dims(tau="t").sel(t=0.5).size == 1


def test_to_si_gives_metres_newton_metres_and_radians_per_second(si_run):
    ds, output = si_run
    with xr.open_dataset(output) as on_disk:
        assert "t" in on_disk.coords and on_disk.t.attrs["units"] == "s"
        for si in (hubrod_sweep.to_si(ds), hubrod_sweep.to_si(on_disk.load())):
            for name in ("tip_v", "tip_w", "tip_v_max"):
                assert si[name].attrs["units"] == "m"
                np.testing.assert_allclose(si[name], ds[name] * L, rtol=1e-12)
            assert si.root_mv.attrs["units"] == "N m"
            np.testing.assert_allclose(si.root_mv, ds.root_mv * EI / L, rtol=1e-12)
            assert si.tau.attrs["units"] == "1" and si.t.attrs["units"] == "s"
            # the study's speed profile in rad/s: w t / 15 - w / (2 pi) sin(2 pi t / 15)
            t = si.t.values
            speed = 2.0 * t / 15 - 2.0 / (2 * math.pi) * np.sin(2 * math.pi * t / 15)
            assert si.gamma.attrs["units"] == "rad/s"
            np.testing.assert_allclose(si.gamma.isel(model=0), speed, rtol=1e-9, atol=1e-14)
            # the slow spin-up bends Liu's massless rod quasi-statically: the tip mass's
            # tangential load m r0 dOmega/dt over the cantilever's stiffness 3 E I / L^3
            accel = 2.0 / 15 * (1 - math.cos(2 * math.pi / 15))  # dOmega/dt at 1 s
            static = 0.3 * 0.1 * accel * L**3 / (3 * EI)
            tip_w = float(si.tip_w.sel(model="liu").isel(tau=-1))
            assert si.tip_w.attrs["units"] == "m" and tip_w == pytest.approx(-static, rel=1e-3)


def test_a_dimensionless_study_has_no_seconds():
    ds = hubrod_sweep.run(study(PRESCRIBED), workers=1)
    assert "t" not in ds.coords
    with pytest.raises(ValueError, match="not a study given in SI"):
        hubrod_sweep.to_si(ds)


def test_root_stress_in_pascal(si_run):
    ds, output = si_run
    with xr.open_dataset(output) as on_disk:
        for si in (hubrod_sweep.to_si(ds), hubrod_sweep.to_si(on_disk.load())):
            stress = si.root_stress_max
            assert stress.attrs["units"] == "Pa" and stress.dims == ("model",)
            # by hand: sigma = M c / I for the solid circle, M in N m, c = d / 2,
            # I = pi d^4 / 64, i.e. 32 M / (pi d^3)
            moment = si.root_moment_max
            assert moment.attrs["units"] == "N m"
            np.testing.assert_allclose(stress, 32 * moment / (math.pi * D**3), rtol=1e-12)
            # and from the dimensionless peak: E d / (2 L) = 5e8 Pa per unit of E I / L
            np.testing.assert_allclose(stress, ds.root_moment_max * 5e8, rtol=1e-12)
    # Liu's massless rod, spun up slowly: the tip mass's tangential load m r0 dOmega/dt at
    # the end of the lever L bends the clamp by about that load times L (quasi-static)
    accel = 2.0 / 15 * (1 - math.cos(2 * math.pi / 15))  # dOmega/dt at 1 s
    liu = float(hubrod_sweep.to_si(ds).root_stress_max.sel(model="liu"))
    assert liu == pytest.approx(32 * 0.3 * 0.1 * accel * L / (math.pi * D**3), rel=0.05)
