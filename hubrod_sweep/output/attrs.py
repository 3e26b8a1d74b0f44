"""Attributes of the output's variables and coordinates, from their declarations.

Every output variable's metadata comes from its declaration (``scenes.outputs``, found by
``plan.layout.declaration``), every other coordinate's from ``COORDINATES`` (swept inputs
take theirs from the study vocabulary's ``INPUT_UNITS_AND_NAMES``). Plain dicts: both the
Dataset (``dataset``) and the file (``netcdf``) take them from here, and writing a file
needs no xarray.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.plan.layout import STATUS_DTYPE, clean_attrs, declaration
from hubrod_sweep.study.load import INPUT_UNITS_AND_NAMES

# name -> (units, long_name, comment) of every coordinate that is not a swept input.
COORDINATES: dict[str, tuple[str, str, str]] = {
    "tau": ("1", "dimensionless time", "t sqrt(EI / (rho A L^4)), the stored samples"),
    "mode": ("1", "frequency number", "1 = lowest frequency"),
    "mode_index": ("1", "clamped-free mode number i", "index of the mode shape phi_i"),
    "branch_mode": ("1", "mode number k of a branch", "k-th natural frequency at rest"),
    "whirl": ("1", "whirl direction", "1: forward (with the hub), -1: backward"),
    "case": ("1", "case number of the sampled design", "the sampled inputs are coordinates"),
}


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


def variable_attrs(name: str) -> dict[str, Any]:
    """Attributes of output variable ``name`` from its declaration (plus flags for status)."""
    out = declaration(name)
    attrs = {"long_name": out.long_name, "units": out.units, "comment": out.description}
    if name == "status":
        attrs.update(status_attrs())
    return clean_attrs(attrs)


def coordinate_attrs(name: str, sampled: bool = False) -> dict[str, Any]:
    """Attributes of coordinate ``name``: a tail coordinate, a swept or a sampled input."""
    if name in COORDINATES:
        units, long_name, description = COORDINATES[name]
    else:
        units, long_name = INPUT_UNITS_AND_NAMES[name]
        description = f"{'sampled' if sampled else 'swept'} input {name}"
    return clean_attrs({"long_name": long_name, "units": units or None, "comment": description})
