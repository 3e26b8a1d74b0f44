"""Sobol indices (analysis.sensitivity): the Ishigami function's analytic indices, and the
engine's exact structure (a summary proportional to delta; an input that does not enter)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import hubrod_sweep
from hubrod_sweep.analysis.sensitivity import SensitivityError, sensitivity
from hubrod_sweep.cli import main
from hubrod_sweep.study.sample import Sample, SampledInput, sample_points

A, B = 7.0, 0.1  # the Ishigami function's usual constants


def ishigami_indices() -> tuple[np.ndarray, np.ndarray]:
    """Analytic (S1, ST) of sin x1 + A sin^2 x2 + B x3^4 sin x1, x uniform on [-pi, pi]^3."""
    pi4 = math.pi**4
    v1 = 0.5 * (1 + B * pi4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * math.pi**8 * (1 / 18 - 1 / 50)
    total = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / total, np.array([v1 + v13, v2, v13]) / total


def ishigami_dataset(n: int) -> xr.Dataset:
    """A Dataset laid out as a study's on a saltelli sample, of the Ishigami function."""
    ranges = tuple(SampledInput(f"x{i}", -math.pi, math.pi) for i in (1, 2, 3))
    sample = Sample("saltelli", n, 5, ranges)
    x = sample_points(sample)
    f = np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])
    attrs = {"sample_design": "saltelli", "sample_n": n, "sampled_inputs": "x1 x2 x3"}
    return xr.Dataset({"f": ("case", f)}, attrs=attrs)


def test_ishigami_indices_lie_in_their_intervals():
    s1, st = ishigami_indices()
    result = sensitivity(ishigami_dataset(4096), of="f", resamples=300)
    r = result.sel(output="f")
    for name, exact in (("S1", s1), ("ST", st)):
        low, high = r[f"{name}_low"].values, r[f"{name}_high"].values
        assert np.all(low <= exact) and np.all(exact <= high), (name, low, exact, high)
        assert np.all(high - low < 0.1)  # the intervals are tight enough to mean something
        np.testing.assert_allclose(r[name].values, exact, atol=0.03)


def test_refuses_a_dataset_without_a_saltelli_sample():
    ds = ishigami_dataset(8)
    with pytest.raises(SensitivityError, match="no output 'g'"):
        sensitivity(ds, of="g")
    ds.attrs["sample_design"] = "sobol"
    with pytest.raises(SensitivityError, match="saltelli"):
        sensitivity(ds, of="f")


STUDY = {
    "study": {"name": "delta_beta", "scene": "prescribed", "store": "summary"},
    "system": {"N": 4, "alpha": 0.0},  # no tip mass: its position beta does not enter
    "time": {"integrator": "modal", "t_end": 30.0},
    "sample": {
        "design": "saltelli",
        "n": 64,
        "seed": 2,
        "delta": {"low": 0.05, "high": 1.0},
        "beta": {"low": 0.1, "high": 1.0},
    },
}


def test_engine_indices_of_delta_and_of_an_input_that_does_not_enter(tmp_path):
    path = tmp_path / "delta_beta.nc"
    ds = hubrod_sweep.run(STUDY, output=path, workers=1, processes=False)
    delta = ds["delta"].values
    tip = ds["tip_v_max"].values
    np.testing.assert_allclose(tip / delta, tip[0] / delta[0], rtol=1e-9)  # tip ~ delta
    r = hubrod_sweep.sensitivity(ds, of=["tip_v_max", "root_mv_max"], resamples=200)
    for name in ("tip_v_max", "root_mv_max"):
        got = r.sel(output=name)
        # beta does not enter: f(AB_beta) = f(A) exactly, so ST = 0 and S1 = 0
        assert abs(float(got.ST.sel(input="beta"))) < 1e-12
        assert abs(float(got.S1.sel(input="beta"))) < 1e-12
        # f = c delta: delta explains all of the variance (ST = 1 exactly in expectation)
        for index in ("S1", "ST"):
            value = got[index].sel(input="delta")
            assert float(got[f"{index}_low"].sel(input="delta")) <= 1.0
            assert 1.0 <= float(got[f"{index}_high"].sel(input="delta"))
            assert abs(float(value) - 1.0) < 0.1
    ds.close()
    assert main(["sensitivity", str(path), "--of", "tip_v_max", "--resamples", "50"]) == 0
    with xr.open_dataset(tmp_path / "delta_beta.sensitivity.nc") as written:
        assert list(written["input"].values) == ["delta", "beta"]
    assert main(["sensitivity", str(path), "--of", "nothing"]) == 2


def test_plot_draws_a_bar_chart_of_a_sensitivity_file(tmp_path):
    from hubrod_sweep.analysis.sensitivity import CONTENT
    from hubrod_sweep.output import plot

    assert plot.SENSITIVITY_CONTENT == CONTENT
    path = tmp_path / "ishigami.sensitivity.nc"
    sensitivity(ishigami_dataset(64), of="f", resamples=20).to_netcdf(path, engine="netcdf4")
    assert main(["plot", str(path)]) == 0
    assert (tmp_path / "ishigami.sensitivity_sensitivity.png").stat().st_size > 1000
