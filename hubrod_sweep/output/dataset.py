"""What a study's output holds: variables, dimensions, coordinates and their metadata.

The metadata of every output variable is declared once, by its scene
(``scenes.outputs``; tolerance mode's choice by ``tolerance.OUTPUTS``), of every other
coordinate in ``COORDINATES`` (swept inputs take theirs from the study vocabulary's
``INPUT_UNITS_AND_NAMES``). A
:class:`Layout` fixes, before anything runs, which variables a study stores and their full
shapes; :func:`build_dataset` turns a filled case store into the labelled
``xarray.Dataset`` and ``netcdf.write_netcdf`` writes the same content to disk.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

import hubrod_sweep
from hubrod_sweep import tolerance
from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.plan.grid import Grid
from hubrod_sweep.scenes import SCENES, common, modes, outputs
from hubrod_sweep.study.load import INPUT_UNITS_AND_NAMES, ConfigError, Study

# CF conventions version the attributes follow.
CONVENTIONS = "CF-1.10"
FLOAT_DTYPE = outputs.FLOAT_DTYPE
STATUS_DTYPE = outputs.STATUS_DTYPE

# name -> (units, long_name, description) of every coordinate that is not a swept input.
COORDINATES: dict[str, tuple[str, str, str]] = {
    "tau": ("1", "dimensionless time", "t sqrt(EI / (rho A L^4)), the stored samples"),
    "mode": ("1", "frequency number", "1 = lowest frequency"),
    "mode_index": ("1", "clamped-free mode number i", "index of the mode shape phi_i"),
    "branch_mode": ("1", "mode number k of a branch", "k-th natural frequency at rest"),
    "whirl": ("1", "whirl direction", "1: forward (with the hub), -1: backward"),
}

# Values of the whirl coordinate: forward (with the hub), backward.
WHIRLS = modes.WHIRLS

# Value of a global input attribute whose input is a sweep axis.
SWEPT_ATTR = "swept (see the coordinate of that name)"
# With time.tolerance: the variables not stored (the modal coordinates' shape depends on
# the N chosen per case).
NOT_WITH_TOLERANCE = ("c", "e")
# Value of the global attributes N and dt with time.tolerance.
CHOSEN_ATTR = "chosen per case (see the variable {name}_chosen)"


def tolerance_mode(grid: Grid) -> bool:
    """Whether the grid's cases choose N and dt themselves (time.tolerance set or swept)."""
    return grid.base.get("tolerance") is not None or "tolerance" in grid.names


def clean_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Attributes as a NetCDF file gives them back, so in-memory and on-disk Datasets agree.

    None and empty sequences are dropped, bools become 0/1, sequences become arrays and
    one-element sequences scalars.
    """
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if value is None:
            continue
        if isinstance(value, bool | np.bool_):
            value = int(value)
        elif isinstance(value, list | tuple | np.ndarray):
            value = np.asarray(value)
            if value.size == 0:
                continue
            if value.size == 1:
                value = value.reshape(()).item()
        out[key] = value
    return out


def status_attrs() -> dict[str, Any]:
    """CF flag attributes of ``status``: flag_values, flag_meanings and readable messages."""
    codes = sorted(status_codes.MESSAGES)
    names = {
        getattr(status_codes, n): n.lower()
        for n in dir(status_codes)
        if n.isupper() and isinstance(getattr(status_codes, n), int)
    }
    return {
        "flag_values": np.array(codes, dtype=STATUS_DTYPE),
        "flag_meanings": " ".join(names.get(c, f"code_{c}") for c in codes),
        "flag_descriptions": "; ".join(f"{c}: {status_codes.MESSAGES[c]}" for c in codes),
    }


def declaration(name: str) -> outputs.Output:
    """The declaration of output variable ``name`` (by its scene, or tolerance mode)."""
    for out in tolerance.OUTPUTS:
        if out.name == name:
            return out
    for scene in SCENES.values():
        for out in scene.outputs:
            if out.name == name:
                return out
    raise KeyError(name)


def variable_attrs(name: str) -> dict[str, Any]:
    """Attributes of output variable ``name`` from its declaration (plus flags for status)."""
    out = declaration(name)
    attrs = {"long_name": out.long_name, "units": out.units, "description": out.description}
    if name == "status":
        attrs.update(status_attrs())
    return clean_attrs(attrs)


def coordinate_attrs(name: str) -> dict[str, Any]:
    """Attributes of coordinate ``name``: a tail coordinate or a swept input."""
    if name in COORDINATES:
        units, long_name, description = COORDINATES[name]
    else:
        units, long_name = INPUT_UNITS_AND_NAMES[name]
        description = f"swept input {name}"
    return clean_attrs({"long_name": long_name, "units": units or None, "description": description})


def axis_array(values: tuple) -> np.ndarray:
    """A swept axis as a coordinate array: int64, float64 or (strings) object."""
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=FLOAT_DTYPE)


def case_tails(scene: str, inputs: Mapping[str, Any]) -> dict[str, int]:
    """Sizes of the tail dimensions of one case's arrays (tau, mode_index, mode)."""
    if not SCENES[scene].time_stepped:
        count = int(inputs["count"])
        return {"mode": count, "branch_mode": count, "whirl": len(WHIRLS)}
    n_save = common.n_samples(float(inputs["t_end"]), float(inputs["save_dt"]))
    return {"tau": n_save, "mode_index": common.model_size(inputs)}


@dataclass(frozen=True)
class Layout:
    """Everything about a study's output that is known before it runs.

    Attributes
    ----------
    grid : Grid
        The case grid.
    variables : tuple of str
        Stored output variables, in output order.
    tails : Mapping of str to int
        Size of each tail dimension (tau, mode, mode_index) that the variables use.
    coords : Mapping of str to ndarray
        Values of every dimension coordinate: swept axes, then tails.
    attrs : Mapping
        Global attributes.
    """

    grid: Grid
    variables: tuple[str, ...]
    tails: Mapping[str, int]
    coords: Mapping[str, np.ndarray]
    attrs: Mapping[str, Any]

    def dims(self, name: str) -> tuple[str, ...]:
        """Dimensions of variable ``name``: the swept keys in study order, then its tail."""
        return (*self.grid.names, *declaration(name).dims)

    def tail_shape(self, name: str) -> tuple[int, ...]:
        """Shape of one case's part of variable ``name``."""
        return tuple(self.tails[d] for d in declaration(name).dims)

    def shape(self, name: str) -> tuple[int, ...]:
        """Full shape of variable ``name``."""
        return (*self.grid.shape, *self.tail_shape(name))

    def dtype(self, name: str) -> np.dtype:
        """Data type of variable ``name``."""
        return declaration(name).dtype

    def fill(self, name: str) -> Any:
        """Value of unfilled (padding) entries of ``name``: NaN, or -1 for integers."""
        return declaration(name).fill


def _global_attrs(study: Study, grid: Grid) -> dict[str, Any]:
    info = study.info
    attrs: dict[str, Any] = {
        "title": f"hubrod_sweep {info.scene} study {info.name}",
        "Conventions": CONVENTIONS,
        "study_name": info.name,
        "scene": info.scene,
        "store": info.store,
        "hubrod_sweep_version": hubrod_sweep.__version__,
        "study_file": study.source,
        "study_text": study.text,
        "swept_inputs": " ".join(grid.names) or None,
    }
    for name, value in grid.base.items():
        attrs[name] = SWEPT_ATTR if name in grid.names else value
    if tolerance_mode(grid):
        attrs.update({name: CHOSEN_ATTR.format(name=name) for name in ("N", "dt")})
    for name, value in study.system.physical or ():
        attrs[f"physical_{name}"] = value
    if study.system.time_scale is not None:
        attrs["time_scale"] = study.system.time_scale
        attrs["time_scale_units"] = "1/s"
    return clean_attrs(attrs)


def make_layout(study: Study, grid: Grid) -> Layout:
    """Decide the variables, dimensions and coordinates of ``study``'s output.

    Parameters
    ----------
    study : Study
    grid : Grid
        ``grid.make_grid(study)``.

    Returns
    -------
    Layout

    Raises
    ------
    ConfigError
        If ``save_dt`` is swept while full time histories are stored (their ``tau`` would
        differ from case to case).
    """
    scene, store = study.info.scene, study.info.store
    variables = SCENES[scene].stored(store)
    if tolerance_mode(grid):
        kept = [v for v in variables if v not in (*NOT_WITH_TOLERANCE, "status")]
        variables = (*kept, *(o.name for o in tolerance.OUTPUTS), "status")
    tail_dims = {d for v in variables for d in declaration(v).dims}
    if "tau" in tail_dims and "save_dt" in grid.names:
        problem = (
            "save_dt cannot be swept with study.store = 'full' (the samples would differ "
            "between cases); use store = 'summary' or one study per save_dt"
        )
        raise ConfigError(study.source, "sweep.save_dt", None, problem)
    tails: dict[str, int] = {}
    longest: dict[str, Any] = {}
    for members in grid.groups():
        inputs = grid.case_inputs(int(members[0]))
        for dim, size in case_tails(scene, inputs).items():
            if dim in tail_dims and size > tails.get(dim, 0):
                tails[dim], longest[dim] = size, inputs
    coords = {name: axis_array(values) for name, values in grid.axes}
    if "tau" in tails:
        t = longest["tau"]
        coords["tau"] = common.time_grid(
            float(t["t_end"]), float(t["save_dt"]), float(t["dt"])
        ).tau.astype(FLOAT_DTYPE)
    for dim in ("mode", "mode_index", "branch_mode"):
        if dim in tails:
            coords[dim] = np.arange(1, tails[dim] + 1, dtype=np.int64)
    if "whirl" in tails:
        coords["whirl"] = np.array(WHIRLS, dtype=np.int64)
    return Layout(
        grid=grid,
        variables=variables,
        tails=tails,
        coords=coords,
        attrs=_global_attrs(study, grid),
    )


def build_dataset(layout: Layout, arrays: Mapping[str, np.ndarray]) -> xr.Dataset:
    """The labelled Dataset of a finished run.

    Parameters
    ----------
    layout : Layout
    arrays : Mapping of str to ndarray
        Each stored variable with shape (n_cases, *layout.tail_shape(name)), cases in flat
        C order.

    Returns
    -------
    xarray.Dataset
        Variables with dims ``layout.dims(name)``, coordinates and attributes as declared.
    """
    coords = {
        name: xr.Variable((name,), values, attrs=coordinate_attrs(name))
        for name, values in layout.coords.items()
    }
    data_vars = {
        name: xr.Variable(
            layout.dims(name),
            np.asarray(arrays[name]).reshape(layout.shape(name)),
            attrs=variable_attrs(name),
        )
        for name in layout.variables
    }
    return xr.Dataset(data_vars, coords=coords, attrs=dict(layout.attrs))
