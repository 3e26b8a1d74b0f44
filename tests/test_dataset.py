"""The labelled Dataset: dims and coords by swept keys, metadata, padding of ragged sweeps."""

from __future__ import annotations

import numpy as np
import pytest

from hubrod_sweep import api
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status
from hubrod_sweep.output.dataset import COORDINATES, status_attrs
from hubrod_sweep.plan.layout import clean_attrs
from hubrod_sweep.scenes import SCENES, outputs
from hubrod_sweep.study.load import INPUT_UNITS_AND_NAMES, ConfigError
from hubrod_sweep.version import __version__
from tests.sweep_studies import MODES, PRESCRIBED, TORQUE, study


def test_every_stored_variable_has_metadata_and_dims():
    for scene in SCENES.values():
        for store in ("full", "summary"):
            for name in scene.stored(store):
                out = scene.output(name)
                assert out.long_name and out.description and isinstance(out.units, str)
                assert set(out.dims) <= set(COORDINATES)


def test_dims_and_coords_named_by_swept_keys_in_study_order():
    ds = api.run(study(PRESCRIBED, {"beta": [1.0, 0.5], "gamma0": [0.1, 0.2, 0.3]}), workers=1)
    assert ds.tip_v.dims == ("beta", "gamma0", "tau")
    assert ds.tip_v_max.dims == ("beta", "gamma0") and ds.status.dims == ("beta", "gamma0")
    assert ds.c.dims == ("beta", "gamma0", "tau", "mode_index")
    assert list(ds.beta.values) == [1.0, 0.5] and list(ds.gamma0.values) == [0.1, 0.2, 0.3]
    assert list(ds.dims) == ["beta", "gamma0", "tau", "mode_index"]
    for name in ("beta", "gamma0"):
        units, long_name = INPUT_UNITS_AND_NAMES[name]
        assert ds[name].attrs["units"] == units and ds[name].attrs["long_name"] == long_name
    # the values sit where the coordinates say
    one = simulate("prescribed", {**api.prepare(PRESCRIBED).grid.base, "beta": 0.5})
    assert np.array_equal(ds.tip_w.sel(beta=0.5, gamma0=0.2).values, one["tip_w"])
    assert ds.tip_w_max.sel(beta=0.5, gamma0=0.2).item() == one["tip_w_max"]


def test_variables_carry_units_long_name_and_status_flags():
    ds = api.run(PRESCRIBED, workers=1)
    for name in ds.data_vars:
        out = SCENES["prescribed"].output(name)
        assert ds[name].attrs["units"] == out.units
        assert ds[name].attrs["long_name"] == out.long_name
        assert ds[name].attrs["comment"] == out.description
    for name in ("tau", "mode_index"):
        assert ds[name].attrs["long_name"] == COORDINATES[name][1]
    flags = ds.status.attrs
    assert list(flags["flag_values"]) == sorted(status.MESSAGES)
    assert flags["flag_meanings"].split()[0] == "ok"
    assert len(flags["flag_meanings"].split()) == len(status.MESSAGES)
    assert status.MESSAGES[status.DIVERGED] in flags["flag_descriptions"]
    assert status_attrs()["flag_values"].dtype == np.int32


def test_single_case_has_only_tail_dims_and_global_attributes():
    ds = api.run(PRESCRIBED, workers=1)
    assert ds.tip_v.dims == ("tau",) and ds.tip_v_max.dims == () and ds.status.dims == ()
    assert ds.tau.size == 61 and ds.tau.values[-1] == pytest.approx(3.0)
    attrs = ds.attrs
    assert attrs["hubrod_sweep_version"] == __version__
    assert attrs["scene"] == "prescribed" and attrs["integrator"] == "rk4" and attrs["dt"] == 0.01
    assert attrs["model"] == "galerkin" and attrs["study_file"] == "<dict>"
    assert attrs["study_text"] and "swept_inputs" not in attrs


def test_summary_store_keeps_only_summaries():
    ds = api.run(study(PRESCRIBED, {"alpha": [0.0, 0.1]}, study={"store": "summary"}), workers=1)
    summaries = {"tip_v_max", "tip_w_max", "root_mv_max", "root_mw_max", "root_moment_max"}
    assert set(ds.data_vars) == {*summaries, "residual_amplitude", "status"}
    assert summaries == {p.name for p in outputs.PEAKS}
    assert "tau" not in ds.dims and ds.attrs["store"] == "summary"
    assert "alpha" not in ds.attrs  # its values are the coordinate
    assert ds.attrs["swept_inputs"] == "alpha"


def test_sweep_over_n_pads_modal_coordinates_and_matches_single_runs():
    ds = api.run(study(PRESCRIBED, {"alpha": [0.0, 0.2], "N": [2, 5, 3]}), workers=2)
    assert ds.c.sizes["mode_index"] == 5
    assert list(ds.mode_index.values) == [1, 2, 3, 4, 5]
    base = api.prepare(PRESCRIBED).grid.base
    for alpha in (0.0, 0.2):
        for n in (2, 5, 3):
            one = simulate("prescribed", {**base, "alpha": alpha, "N": n}, with_modal=True)
            part = ds.sel(alpha=alpha, N=n)
            for name in ("tip_v", "tip_w", "root_mv", "root_mw", "gamma", "tip_v_max", "status"):
                assert np.array_equal(part[name].values, one[name]), name
            assert np.array_equal(part.c.values[:, :n], one["c"])
            assert np.array_equal(part.e.values[:, :n], one["e"])
            assert np.all(np.isnan(part.c.values[:, n:])) and np.all(np.isnan(part.e.values[:, n:]))


def test_t_end_sweep_pads_tau_to_the_longest():
    ds = api.run(study(TORQUE, {"t_end": [1.0, 2.0]}), workers=1)
    assert ds.tau.size == 41 and ds.theta.dims == ("t_end", "tau")
    short = ds.theta.sel(t_end=1.0).values
    assert np.all(np.isfinite(short[:21])) and np.all(np.isnan(short[21:]))
    assert np.all(np.isfinite(ds.theta.sel(t_end=2.0).values))


def test_save_dt_sweep_needs_summary_store():
    s = study(PRESCRIBED, {"save_dt": [0.05, 0.1]})
    with pytest.raises(ConfigError, match="save_dt") as err:
        api.prepare(s)
    assert err.value.key == "sweep.save_dt"
    ds = api.run(study(s, study={"store": "summary"}), workers=1)
    assert ds.tip_v_max.dims == ("save_dt",)


def test_modes_count_sweep_pads_frequencies():
    ds = api.run(study(MODES, {"count": [2, 4]}), workers=1)
    assert ds.frequency.dims == ("count", "mode") and ds.mode.size == 4
    assert np.all(np.isnan(ds.frequency.sel(count=2).values[2:]))
    assert np.all(np.isfinite(ds.frequency.sel(count=4).values))


def test_string_axis_is_an_object_coordinate():
    ds = api.run(study(PRESCRIBED, {"integrator": ["rk4", "newmark"]}), workers=1)
    assert ds.integrator.dtype == object and list(ds.integrator.values) == ["rk4", "newmark"]
    assert "units" not in ds.integrator.attrs
    assert "integrator" not in ds.attrs


def test_clean_attrs():
    out = clean_attrs({"a": None, "b": True, "c": [1, 2], "d": [3], "e": [], "f": "x", "g": 1.5})
    assert out.keys() == {"b", "c", "d", "f", "g"}
    assert out["b"] == 1 and isinstance(out["b"], int)
    assert isinstance(out["c"], np.ndarray) and out["d"] == 3
