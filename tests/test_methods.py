"""A method is one module plus one registry record, and nothing else changes.

``tests/euler_method.py`` (explicit Euler, first order) is registered here and run through
the command line like any method: the study file names it, the vocabulary accepts it, the
plan, the worker and the output take it from its record.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import cli
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.methods import registry

EULER = registry.Method(
    name="euler",
    module="tests.euler_method",
    scenes=("prescribed",),
    order=1,
    n_cap=8,
    summary="explicit Euler (a test's method)",
    cost=registry.Cost(case=1e-4, step=1e-6),
)
CASE = {
    "alpha": 0.5, "beta": 0.7, "delta": 0.2, "N": 2, "gamma0": 0.3, "T": 1.0,
    "t_end": 2.0, "save_dt": 0.1, "model": "galerkin", "substep": False, "shortcuts": True,
}  # fmt: skip


@pytest.fixture
def euler():
    registry.register(EULER)
    yield EULER
    registry.unregister(EULER.name)


def tip_error(dt: float) -> float:
    out = simulate("prescribed", {**CASE, "integrator": "euler", "dt": dt})
    ref = simulate("prescribed", {**CASE, "integrator": "rk4", "dt": 1e-3})
    return float(np.abs(out["tip_v"] - ref["tip_v"]).max() / np.abs(ref["tip_v"]).max())


def test_a_registered_method_runs_and_converges_at_its_order(euler):
    coarse, fine = tip_error(2e-4), tip_error(1e-4)
    assert fine < 0.05
    assert 1.6 < coarse / fine < 2.4  # first order


def test_a_registered_method_runs_a_study_through_the_command_line(euler, tmp_path):
    study = tmp_path / "euler.toml"
    study.write_text(
        '[study]\nname = "euler"\nscene = "prescribed"\n'
        "[system]\nalpha = 0.5\nbeta = 0.7\ndelta = 0.2\nN = 2\n"
        "[motion]\ngamma0 = 0.3\nT = 1.0\n"
        '[time]\nt_end = 2.0\nsave_dt = 0.1\ndt = 1e-4\nintegrator = "euler"\n'
        "[sweep]\ndelta = [0.1, 0.2]\n"
    )
    out = tmp_path / "euler.nc"
    code = cli.main([str(study), "--output", str(out), "--workers", "1", "--quiet"])
    assert code == 0
    ds = xr.open_dataset(out)
    direct = simulate("prescribed", {**CASE, "integrator": "euler", "dt": 1e-4})
    np.testing.assert_allclose(ds.tip_v.sel(delta=0.2).values, direct["tip_v"], rtol=1e-12)
    assert ds.attrs["integrator"] == "euler" and (ds.status.values == 0).all()


def test_an_unregistered_method_is_refused_with_the_valid_names(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text('[study]\nname = "bad"\nscene = "prescribed"\n[time]\nintegrator = "euler"\n')
    assert cli.main([str(study), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "unknown method" in err and "'modal'" in err and "euler" in err
