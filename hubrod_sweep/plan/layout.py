"""What a study's output holds, known before it runs: variables, shapes, coordinates.

A :class:`Layout` fixes which variables a study stores (its scene's declarations,
``scenes.outputs``, by ``[study] store``; tolerance mode's choice), their full shapes, the
coordinates and the global attributes. The case store fills it (``execute``) and the
output stage labels and writes it (``output``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hubrod_sweep.plan.grid import Grid
from hubrod_sweep.scenes import SCENES, common, modes, outputs
from hubrod_sweep.study.load import ConfigError, Study
from hubrod_sweep.study.sample import CASE_AXIS, SALTELLI_LAYOUT
from hubrod_sweep.version import __version__

CONVENTIONS = "CF-1.10"  # the CF conventions the attributes follow
FLOAT_DTYPE = outputs.FLOAT_DTYPE
STATUS_DTYPE = outputs.STATUS_DTYPE
WHIRLS = modes.WHIRLS  # values of the whirl coordinate: forward (with the hub), backward
# Value of a global input attribute whose input is a sweep axis.
SWEPT_ATTR = "swept (see the coordinate of that name)"
# Value of a global input attribute whose input is sampled.
SAMPLED_ATTR = "sampled (see the coordinate of that name, along case)"
# Not stored with time.tolerance: the modal coordinates' shape depends on the N chosen.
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


def declaration(name: str) -> outputs.Output:
    """The declaration of output variable ``name`` (by its scene, or tolerance mode's)."""
    for out in outputs.TOLERANCE_OUTPUTS:
        if out.name == name:
            return out
    for scene in SCENES.values():
        for out in scene.outputs:
            if out.name == name:
                return out
    raise KeyError(name)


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

    ``variables``: stored output variables, in output order; ``tails``: size of each tail
    dimension (tau, mode, mode_index) they use; ``coords``: values of every dimension
    coordinate (the sample's ``case``, swept axes, then tails); ``attrs``: global attributes.
    """

    grid: Grid
    variables: tuple[str, ...]
    tails: Mapping[str, int]
    coords: Mapping[str, np.ndarray]
    attrs: Mapping[str, Any]

    @property
    def case_coords(self) -> dict[str, np.ndarray]:
        """Coordinates along ``case`` that are not dimensions: each sampled input's values."""
        return {name: v.astype(FLOAT_DTYPE) for name, v in self.grid.sampled.items()}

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
        "hubrod_sweep_version": __version__,
        "study_file": study.source,
        "study_text": study.text,
        "swept_inputs": " ".join(n for n in grid.names if n != CASE_AXIS) or None,
    }
    for name, value in grid.base.items():
        attrs[name] = SWEPT_ATTR if name in grid.names else value
    attrs.update(sample_attrs(grid))
    if tolerance_mode(grid):
        attrs.update({name: CHOSEN_ATTR.format(name=name) for name in ("N", "dt")})
    for name, value in study.system.physical or ():
        attrs[f"physical_{name}"] = value
    if study.system.time_scale is not None:
        attrs["time_scale"] = study.system.time_scale
        attrs["time_scale_units"] = "1/s"
    return clean_attrs(attrs)


def sample_attrs(grid: Grid) -> dict[str, Any]:
    """Global attributes of a sampled design: design, n, seed, the inputs and their ranges,
    and for the saltelli design the order of its cases (``sample_layout``)."""
    sample = grid.sample
    if sample is None:
        return {}
    attrs: dict[str, Any] = {
        "sample_design": sample.design,
        "sample_n": sample.n,
        "sample_seed": sample.seed,
        "sampled_inputs": " ".join(sample.names),
        "sample_low": [s.low for s in sample.inputs],
        "sample_high": [s.high for s in sample.inputs],
        "sample_scale": " ".join(s.scale for s in sample.inputs),
    }
    if sample.design == "saltelli":
        attrs["sample_layout"] = SALTELLI_LAYOUT
    attrs.update({name: SAMPLED_ATTR for name in sample.names})
    return attrs


# Errors of cases listed in the file's ``case_errors`` attribute at most (the rest counted).
ERRORS_LISTED = 20


def error_attrs(grid: Grid, errors: Mapping[int, str]) -> dict[str, Any]:
    """The ``case_errors`` attribute: each failed case (status CASE_ERROR), its swept
    values and its error's message, in case order (ERRORS_LISTED of them at most)."""
    if not errors:
        return {}
    lines = []
    for case in sorted(errors)[:ERRORS_LISTED]:
        where = ", ".join(f"{k} = {v!r}" for k, v in grid.case_values(case).items())
        lines.append(f"case {case}" + (f" ({where})" if where else "") + f": {errors[case]}")
    if len(errors) > ERRORS_LISTED:
        lines.append(f"and {len(errors) - ERRORS_LISTED} more")
    return {"case_errors": "; ".join(lines)}


def make_layout(study: Study, grid: Grid) -> Layout:
    """Decide the variables, dimensions and coordinates of ``study``'s output (``grid``:
    ``grid.make_grid(study)``).

    Raises ConfigError if ``save_dt`` is swept while full time histories are stored (their
    ``tau`` would differ from case to case).
    """
    scene, store = study.info.scene, study.info.store
    variables = SCENES[scene].stored(store)
    if tolerance_mode(grid):
        kept = [v for v in variables if v not in (*NOT_WITH_TOLERANCE, "status")]
        variables = (*kept, *(o.name for o in outputs.TOLERANCE_OUTPUTS), "status")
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
