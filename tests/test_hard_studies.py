"""Each study of ``studies/hard/`` run end to end, with the behaviour it is there to show."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import hubrod_sweep
from hubrod_sweep import cli
from hubrod_sweep.kernels import status
from hubrod_sweep.model import exact
from hubrod_sweep.study.load import ConfigError

HARD = pathlib.Path(__file__).resolve().parents[1] / "studies" / "hard"


def run(name: str, **overrides):
    return hubrod_sweep.run(HARD / f"{name}.toml", workers=1, **overrides)


def test_many_modes_newmark_and_modal_agree():
    ds = run("many_modes")
    assert np.all(ds.status == status.OK)
    nm, md = ds.tip_v_max.sel(integrator="newmark"), ds.tip_v_max.sel(integrator="modal")
    assert float(np.abs(nm / md - 1).max()) < 1e-3  # Newmark's O(dt^2) error at dt = 0.01
    # 40 -> 60 modes changes the tip peak by less than 1e-4 (spatial convergence)
    assert abs(float(md.sel(N=60) / md.sel(N=40)) - 1) < 1e-4


def test_rk4_beyond_stability_is_refused_before_running():
    with pytest.raises(ConfigError, match="largest stable dt"):
        run("rk4_beyond_stability")


def test_rk4_substep_runs_and_is_accurate():
    ds = run("rk4_substep")
    ref = run("rk4_substep", integrator="modal", dt=0.05)
    assert int(ds.status) == status.OK
    err = float(np.abs(ds.tip_v - ref.tip_v).max() / np.abs(ref.tip_v).max())
    assert err < 1e-6


def test_heavy_mass_is_finite_and_flagged_beyond_the_linear_range():
    ds = run("heavy_mass")
    assert np.all(np.isfinite(ds.tip_v))
    big = np.maximum(ds.tip_v_max, ds.tip_w_max) > 0.1
    assert np.array_equal(ds.status == status.LINEAR_LIMIT, big)
    assert bool(big.all())  # alpha >= 19.65 at gamma0 = 0.2 bends the rod past 0.1 L


def test_resonance_cases_are_finite_and_flagged():
    ds = run("resonance")
    assert np.all(np.isfinite(ds.tip_v))
    assert np.all(ds.status == status.LINEAR_LIMIT)
    # the response near resonance dwarfs the subcritical Fig. 5 one (6.4e-4)
    assert float(ds.tip_v_max.min()) > 100 * 6.4e-4


def test_light_hub_passes_the_critical_speed():
    ds = run("light_hub")
    assert float(ds.gamma.max()) > 2.0 * 2.0166  # omega_1 of this rod is 2.0166
    assert int(ds.status) == status.LINEAR_LIMIT and bool(np.isfinite(ds.theta).all())


def test_long_run_both_methods_finish():
    ds = run("long_run")
    assert np.all(ds.status == status.OK)
    late = ds.sel(tau=slice(100.0, None))
    assert float(np.abs(late.gamma).max()) < 1e-5  # the hub stays nearly at rest
    # the two methods agree on where the hub ended up
    theta = ds.theta.isel(tau=-1)
    assert float(abs(theta.sel(integrator="rk4") - theta.sel(integrator="newmark"))) < 1e-4


def test_degenerate_limits():
    ds = run("degenerate")
    assert np.all(ds.status == status.OK)
    assert float(np.abs(ds.tip_v.sel(delta=0.0)).max()) == 0.0
    assert float(np.abs(ds.tip_w.sel(delta=0.0)).max()) == 0.0
    at_clamp = ds.tip_v.sel(alpha=2.0, beta=0.0, delta=0.1)
    no_mass = ds.tip_v.sel(alpha=0.0, beta=0.0, delta=0.1)
    assert float(np.abs(at_clamp - no_mass).max()) < 1e-12 * float(np.abs(no_mass).max())


def test_divergence_is_recorded_per_case_and_counted(tmp_path, capsys):
    out = tmp_path / "div.nc"
    code = cli.main(
        [str(HARD / "divergence.toml"), "--output", str(out), "--quiet", "--workers", "1"]
    )
    stdout, _ = capsys.readouterr()
    assert code == 0 and out.is_file()
    import xarray as xr

    with xr.open_dataset(out) as ds:
        codes = ds.status.values
    assert codes[0] in (status.OK, status.LINEAR_LIMIT)
    assert set(codes[1:]) <= {status.NEWTON_FAILED, status.NONFINITE, status.DIVERGED}
    assert "2 failed" in stdout or "failed" in stdout


def test_exact_frequencies_study_against_galerkin():
    ds = run("exact_frequencies")
    galerkin = run("exact_frequencies", model="galerkin", N=60)
    rel = (galerkin.frequency.sel(mode=1) - ds.frequency.sel(mode=1)) / ds.frequency.sel(mode=1)
    assert float(rel.min()) > -1e-12 and float(rel.max()) < 1e-7
    np.testing.assert_allclose(
        ds.frequency.sel(alpha=1.0, beta=1.0).values[::2],
        exact.tip_mass_frequencies(1.0, 2),
        rtol=1e-12,
    )
