"""The labelled output: a finished run's arrays as an ``xarray.Dataset``.

Every variable's and coordinate's attributes come from ``output.attrs``.
:func:`build_dataset` turns a filled case store into the Dataset; ``netcdf.write_netcdf``
writes the same content to disk.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr

from hubrod_sweep.output.attrs import COORDINATES, coordinate_attrs, status_attrs, variable_attrs
from hubrod_sweep.output.si import time_coordinate
from hubrod_sweep.plan.layout import Layout
from hubrod_sweep.study.sample import CASE_AXIS

__all__ = ["COORDINATES", "build_dataset", "coordinate_attrs", "status_attrs", "variable_attrs"]


def build_dataset(layout: Layout, arrays: Mapping[str, np.ndarray]) -> xr.Dataset:
    """The labelled Dataset of a finished run: variables with dims ``layout.dims(name)``,
    coordinates and attributes as declared, and ``t`` in seconds for a study given in SI.
    ``arrays``: each stored variable, shape (n_cases, *layout.tail_shape(name)), cases in
    flat C order.
    """
    coords = {
        name: xr.Variable((name,), values, attrs=coordinate_attrs(name))
        for name, values in layout.coords.items()
    }
    t = time_coordinate(layout.coords, layout.attrs)  # seconds, for a study given in SI
    if t is not None:
        coords["t"] = t
    for name, values in layout.case_coords.items():
        coords[name] = xr.Variable((CASE_AXIS,), values, attrs=coordinate_attrs(name, True))
    data_vars = {
        name: xr.Variable(
            layout.dims(name),
            np.asarray(arrays[name]).reshape(layout.shape(name)),
            attrs=variable_attrs(name),
        )
        for name in layout.variables
    }
    return xr.Dataset(data_vars, coords=coords, attrs=dict(layout.attrs))
