"""NetCDF output: exact round trip, compression and chunking, slabs, temp-then-rename."""

from __future__ import annotations

import math

import netCDF4
import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import api
from hubrod_sweep.execute.casestore import MemoryStore
from hubrod_sweep.output import netcdf
from hubrod_sweep.output.netcdf import chunk_shape, slabs
from hubrod_sweep.plan.chunks import plan_chunks
from tests.sweep_studies import MODES, PRESCRIBED, TORQUE, study

SUMMARY = {"store": "summary"}
ROUND_TRIPS = {
    "ragged_N_and_strings": study(PRESCRIBED, {"integrator": ["rk4", "newmark"], "N": [2, 3]}),
    "single_case": PRESCRIBED,
    "summary": study(PRESCRIBED, {"alpha": [0.0, 0.1], "beta": [0.5, 1.0]}, study=SUMMARY),
    "torque_d_over_l": study(TORQUE, {"d_over_l": [0.01, 0.02]}),
    "modes": study(MODES, {"gamma": [0.0, 1.0], "count": [2, 3]}),
}


@pytest.mark.parametrize("name", sorted(ROUND_TRIPS))
def test_round_trip_is_identical(tmp_path, name):
    in_memory = api.run(ROUND_TRIPS[name], workers=2)
    path = tmp_path / "out.nc"
    with api.run(ROUND_TRIPS[name], output=path, workers=2) as returned:
        xr.testing.assert_identical(in_memory, returned)
    with xr.open_dataset(path, engine="netcdf4") as reread:
        xr.testing.assert_identical(in_memory, reread)


def test_variables_are_compressed_and_chunked(tmp_path):
    path = tmp_path / "out.nc"
    api.run(study(PRESCRIBED, {"alpha": [0.0, 0.1, 0.2]}), output=path, workers=1).close()
    with netCDF4.Dataset(path) as nc:
        assert nc.data_model == "NETCDF4"
        for name in ("tip_v", "c", "tip_v_max", "status"):
            var = nc[name]
            assert var.filters()["zlib"] is True, name
            assert var.chunking() != "contiguous", name
        assert "_FillValue" not in nc["status"].ncattrs()
        assert "_FillValue" not in nc["alpha"].ncattrs()


def test_chunk_shape_fills_from_the_last_dimension():
    assert chunk_shape((10, 20, 1201), 8, target=1 << 20) == (5, 20, 1201)
    assert chunk_shape((3, 4), 8) == (3, 4)
    assert chunk_shape((7, 10**6), 8, target=8000) == (1, 1000)
    for shape in [(10, 20, 1201), (5, 3), (2, 300000)]:
        chunk = chunk_shape(shape, 8, target=50000)
        assert math.prod(chunk) * 8 <= 50000 or chunk[-1] == 1
        partial = [d for d in range(len(shape)) if chunk[d] < shape[d]]
        assert all(chunk[d] == 1 for d in range(partial[0])) if partial else True


@pytest.mark.parametrize("shape", [(), (7,), (3, 5), (2, 3, 4), (4, 1, 6)])
@pytest.mark.parametrize("budget", [8, 24, 200, 10**6])
def test_slabs_are_contiguous_rectangles_covering_each_case_once(monkeypatch, shape, budget):
    monkeypatch.setattr(netcdf, "SLAB_BYTES", budget)
    n = math.prod(shape)
    flat = np.arange(n).reshape(shape)
    covered = []
    for key, start, stop in slabs(shape, 8):
        block = flat[key] if shape else flat
        assert np.array_equal(np.ravel(block), np.arange(start, stop))
        covered.extend(range(start, stop))
    assert covered == list(range(n))


def test_small_slabs_write_the_same_file(tmp_path, monkeypatch):
    s = study(PRESCRIBED, {"alpha": [0.0, 0.1, 0.2], "N": [2, 3]})
    reference = api.run(s, workers=1)
    monkeypatch.setattr(netcdf, "SLAB_BYTES", 100)
    with api.run(s, output=tmp_path / "x.nc", workers=1) as ds:
        xr.testing.assert_identical(reference, ds)


def _filled_store(s):
    prepared = api.prepare(s)
    ds = api.run(s, workers=1)
    store = MemoryStore(prepared.layout, plan_chunks(prepared.grid))
    n = prepared.grid.n_cases
    for name in prepared.layout.variables:
        store._arrays[name][:] = ds[name].values.reshape(n, *prepared.layout.tail_shape(name))
    return prepared, store


def test_a_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    prepared, store = _filled_store(study(PRESCRIBED, {"alpha": [0.0, 0.1]}))
    target = tmp_path / "out.nc"
    written = []
    real = netcdf._variable

    def failing(nc, layout, store, name):
        if written:
            raise OSError("disk full")
        written.append(name)
        real(nc, layout, store, name)

    monkeypatch.setattr(netcdf, "_variable", failing)
    with pytest.raises(OSError, match="disk full"):
        netcdf.write_netcdf(prepared.layout, store, target)
    assert written and list(tmp_path.iterdir()) == []
    target.write_bytes(b"old")
    with pytest.raises(OSError, match="disk full"):
        written.clear()
        netcdf.write_netcdf(prepared.layout, store, target)
    assert target.read_bytes() == b"old" and list(tmp_path.iterdir()) == [target]


def test_the_file_appears_only_when_complete(tmp_path, monkeypatch):
    prepared, store = _filled_store(PRESCRIBED)
    target = tmp_path / "out.nc"
    seen = []
    real = netcdf._variable

    def spying(nc, layout, store, name):
        seen.append(target.exists())
        real(nc, layout, store, name)

    monkeypatch.setattr(netcdf, "_variable", spying)
    netcdf.write_netcdf(prepared.layout, store, target)
    assert seen and not any(seen) and target.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["out.nc"]
