"""SI units for a study given in SI (``[system.physical]``): time in seconds, outputs in SI.

The engine solves the dimensionless model of docs/model.md; a study given in SI carries its
rod's data and time scale ``omega_0 = sqrt(E I / (rho A L^4))`` as global attributes
(``physical_*``, ``time_scale``). From them :func:`time_coordinate` gives the coordinate ``t``
[s] stored beside ``tau`` (``t = tau / omega_0``), and :func:`to_si` converts the outputs of
a Dataset, in memory or read from its file: deflections and modal coordinates in m (times
L), moments in N m (times E I / L), the hub's speed and frequencies in rad/s (times
omega_0), the hub's acceleration in rad/s^2, a chosen step in s; and it adds the peak bending
stress at the clamp ``root_stress_max`` [Pa] (the combined peak moment over the section
modulus of the solid circular rod, ``root_moment_max`` times E d / (2 L)).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

# SI quantity of each dimensionless output: (the scale's name in :func:`scales`, SI units).
SI_QUANTITIES: dict[str, tuple[str, str]] = {
    **{
        n: ("length", "m")
        for n in ("tip_v", "tip_w", "tip_v_max", "tip_w_max", "residual_amplitude", "c", "e")
    },
    **{
        n: ("moment", "N m")
        for n in ("root_mv", "root_mw", "root_mv_max", "root_mw_max", "root_moment_max")
    },
    **{
        n: ("rate", "rad/s")
        for n in ("gamma", "frequency", "omega", "branch_frequency", "critical_speed_ratio")
    },
    "gamma_dot": ("rate2", "rad/s^2"),
    "dt_chosen": ("time", "s"),
}
# Long names of the outputs whose dimensionless long name names its units.
SI_LONG_NAMES = {
    "tip_v": "radial tip deflection",
    "tip_w": "tangential tip deflection",
    "residual_amplitude": "tip amplitude of the residual vibration",
    "root_mv": "bending moment at the clamp, radial direction",
    "root_mw": "bending moment at the clamp, tangential direction",
    "gamma": "hub angular speed",
    "gamma_dot": "hub angular acceleration",
    "dt_chosen": "time step chosen by time.target_error",
    "root_moment_max": "largest bending moment at the clamp over the run, both directions",
    "critical_speed_ratio": "critical hub angular speed",
}
# Outputs only SI gives: name -> (the dimensionless output it scales, the scale, SI units,
# long name, comment).
SI_DERIVED: dict[str, tuple[str, str, str, str, str]] = {
    "root_stress_max": (
        "root_moment_max", "stress", "Pa", "peak bending stress at the clamp",
        "largest |M| c / I over the run at the outer fibre c = d / 2 of the solid circular "
        "section, I = pi d^4 / 64: root_moment_max E d / (2 L) (docs/model.md)",
    ),
}  # fmt: skip
T_ATTRS = {
    "long_name": "time",
    "standard_name": "time",
    "units": "s",
    "comment": "tau / omega_0, omega_0 = sqrt(E I / (rho A L^4)) the global time_scale",
}


def time_seconds(coords: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> np.ndarray | None:
    """The values of the coordinate ``t`` [s] on dimension ``tau`` (its attributes:
    ``T_ATTRS``), or None when there is no ``tau`` or no time scale (a study not given in SI)."""
    scale = attrs.get("time_scale")
    if "tau" not in coords or scale is None:
        return None
    return np.asarray(coords["tau"]) / float(scale)


def time_coordinate(coords: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> Any:
    """:func:`time_seconds` as an ``xarray.Variable``, or None."""
    import xarray as xr  # (late: writing a file needs only the values)

    t = time_seconds(coords, attrs)
    return None if t is None else xr.Variable(("tau",), t, attrs=T_ATTRS)


def scales(attrs: Mapping[str, Any]) -> dict[str, float]:
    """The factors from the dimensionless outputs to SI, by quantity, from the global
    attributes of a study given in SI. Raises ValueError for any other study."""
    try:
        omega0 = float(attrs["time_scale"])
        length, modulus, d = (float(attrs[f"physical_{k}"]) for k in ("L", "E", "d"))
    except KeyError:
        raise ValueError("not a study given in SI units (no [system.physical])") from None
    stiffness = modulus * math.pi * d**4 / 64  # E I of the circular rod [N m^2]
    return {
        "length": length,
        "moment": stiffness / length,
        "rate": omega0,
        "rate2": omega0**2,
        "time": 1 / omega0,
        # M c / I with M = m E I / L, c = d / 2: E d / (2 L) per unit of E I / L
        "stress": modulus * d / (2 * length),
    }


def to_si(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with its outputs in SI units and the coordinate ``t`` [s] (``SI_QUANTITIES``:
    which, and in what units), plus the outputs of ``SI_DERIVED`` (the root stress) where
    ``ds`` has what they scale; every ``units`` attribute says which. The swept inputs and
    ``tau`` stay dimensionless. Raises ValueError if ``ds`` is not from a study given in SI.
    """
    factor = scales(ds.attrs)
    out = ds.copy()
    for name, (source, quantity, units, long_name, comment) in SI_DERIVED.items():
        if source in ds.data_vars:
            attrs = {"long_name": long_name, "units": units, "comment": comment}
            out[name] = (ds[source] * factor[quantity]).assign_attrs(attrs)
    for name, (quantity, units) in SI_QUANTITIES.items():
        if name in out.data_vars:
            attrs = {**out[name].attrs, "units": units}
            attrs["long_name"] = SI_LONG_NAMES.get(name, attrs.get("long_name"))
            out[name] = (out[name] * factor[quantity]).assign_attrs(attrs)
    t = time_coordinate(out.coords, out.attrs)
    if t is not None and "t" not in out.coords:
        out = out.assign_coords(t=t)
    return out
