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
from hubrod_sweep.study import limits
from hubrod_sweep.study.load import ConfigError, Study
from hubrod_sweep.study.sample import CASE_AXIS, SALTELLI_LAYOUT
from hubrod_sweep.version import __version__

CONVENTIONS = "CF-1.8"  # the CF conventions the attributes follow (checked by cfchecks)
# The paper whose model the engine solves (docs/model.md): the files' ``references``.
REFERENCES = (
    'Fang, Xiao, Li & Zhang, "On dynamics of a rotating hub-flexible rod-concentrated mass '
    'system considering rigid-flexible coupling effect", J. Vibroengineering 22(5), 2020'
)
FLOAT_DTYPE = outputs.FLOAT_DTYPE
STATUS_DTYPE = outputs.STATUS_DTYPE
WHIRLS = modes.WHIRLS  # values of the whirl coordinate: forward (with the hub), backward
# Not stored with time.target_error: the modal coordinates' shape depends on the N chosen.
NOT_WITH_TOLERANCE = ("c", "e")
# Inputs that time.target_error chooses per case (the variables N_chosen and dt_chosen).
CHOSEN_PER_CASE = ("N", "dt")


def tolerance_mode(grid: Grid) -> bool:
    """Whether the grid's cases choose N and dt themselves (time.target_error set or swept)."""
    return grid.base.get("target_error") is not None or "target_error" in grid.names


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

    def case_bytes(self) -> int:
        """Bytes of one case's part of all the variables (uncompressed)."""
        return _case_bytes(self.variables, self.tails)

    def nbytes(self) -> int:
        """Bytes of all the variables, uncompressed: the case store's size on disk."""
        return self.grid.n_cases * self.case_bytes()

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
        "source": f"hubrod_sweep {__version__} (model: docs/model.md, methods: docs/methods.md)",
        "history": f"hubrod_sweep {__version__}: study {info.name} from {study.source}",
        "references": REFERENCES,
        "study_file": study.source,
        "study_text": study.text,
        "swept_inputs": " ".join(n for n in grid.names if n != CASE_AXIS) or None,
    }
    # an input's attribute has one type whatever the study: a swept or sampled input's
    # values are its coordinate, an input chosen per case its *_chosen variable: none
    chosen = CHOSEN_PER_CASE if tolerance_mode(grid) else ()
    sampled = grid.sample.names if grid.sample is not None else ()  # (coordinates along case)
    for name, value in grid.base.items():
        if name not in grid.names and name not in chosen and name not in sampled:
            attrs[name] = value
    attrs.update(sample_attrs(grid))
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


def _case_bytes(variables: tuple[str, ...], tails: Mapping[str, int]) -> int:
    total = 0
    for name in variables:
        decl = declaration(name)
        total += int(np.prod([tails[d] for d in decl.dims], dtype=np.int64)) * decl.dtype.itemsize
    return total


def _check_size(study: Study, grid: Grid, variables: tuple[str, ...], tails: Mapping) -> None:
    """Refuse an output beyond ``limits.MAX_CASE_BYTES`` a case or ``MAX_OUTPUT_BYTES``."""
    per_case = _case_bytes(variables, tails)
    total = grid.n_cases * per_case
    b = limits.format_bytes
    hint = "sweep fewer cases, shorten t_end, raise save_dt or use store = 'summary'"
    if per_case > limits.MAX_CASE_BYTES:
        problem = (
            f"one case's output would take {b(per_case)}, over the limit of "
            f"{b(limits.MAX_CASE_BYTES)}; shorten t_end, raise save_dt, lower N or use "
            "store = 'summary'"
        )
        raise ConfigError(study.source, "", None, problem)
    if total > limits.MAX_OUTPUT_BYTES:
        problem = (
            f"the output would take {b(total)} ({grid.n_cases} cases x {b(per_case)}), over "
            f"the limit of {b(limits.MAX_OUTPUT_BYTES)}; {hint}"
        )
        raise ConfigError(study.source, "", None, problem)


def make_layout(study: Study, grid: Grid) -> Layout:
    """Decide the variables, dimensions and coordinates of ``study``'s output (``grid``:
    ``grid.make_grid(study)``).

    Raises ConfigError if ``save_dt`` is swept while full time histories are stored (their
    ``tau`` would differ from case to case), or if the output would exceed its size limits
    (``study.limits``), before any of it is allocated.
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
    _check_size(study, grid, variables, tails)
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
