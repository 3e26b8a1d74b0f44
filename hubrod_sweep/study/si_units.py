"""Studies in SI units: ``[system.physical]``, ``[motion.physical]``, ``[time.physical]``.

The dimensionless inputs of docs/model.md ("SI inputs") from a rod's SI data (mass, length,
diameter, Young's modulus, density, hub radius and inertia, mass position) and the SI times and
speeds converted with the rod's time scale sqrt(E I / (rho A L^4)).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from hubrod_sweep.study.vocabulary import (
    ConfigError,
    at_least,
    check_keys,
    coerce,
    greater_than,
    sub_table,
)

PHYSICAL_SPECS = {k: ("float", *greater_than(0)) for k in ("m", "L", "d", "E", "rho", "J_H")}
PHYSICAL_SPECS["r0"] = ("float", *at_least(0))
PHYSICAL_SPECS["b"] = ("float", *at_least(0))
PHYSICAL_KEYS = ("m", "L", "d", "E", "rho", "r0", "J_H", "b")
#: Units and names of the [system.physical] keys (``b`` is optional).
PHYSICAL_UNITS_AND_NAMES: dict[str, tuple[str, str]] = {
    "m": ("kg", "concentrated mass"),
    "L": ("m", "rod length"),
    "d": ("m", "rod diameter (circular cross-section)"),
    "E": ("Pa", "Young's modulus of the rod"),
    "rho": ("kg/m^3", "density of the rod"),
    "r0": ("m", "distance of the clamp from the hub's axis"),
    "J_H": ("kg m^2", "moment of inertia of the hub"),
    "b": ("m", "height of the mass above the clamp"),
}


def system_from_si(phys: Mapping, source: str, beta_given: bool) -> dict[str, Any]:
    check_keys(phys, PHYSICAL_KEYS, "system.physical.", source)
    for k in PHYSICAL_KEYS[:-1]:
        if k not in phys:
            problem = "required key is missing (give m, L, d, E, rho, r0 and J_H)"
            raise ConfigError(source, f"system.physical.{k}", None, problem)
    p = {
        k: coerce(k, phys[k], source, f"system.physical.{k}", PHYSICAL_SPECS)
        for k in PHYSICAL_KEYS
        if k in phys
    }
    m, L, d, E, rho, r0, J_H = (p[k] for k in PHYSICAL_KEYS[:-1])
    area, inertia = math.pi * d**2 / 4, math.pi * d**4 / 64
    out = {
        "alpha": m / (rho * area * L),
        "delta": r0 / L,
        "eta_h": J_H / (rho * area * L**3),
        "eta_1": d**2 / (8 * L**2),
        "physical": tuple(p.items()),
        "time_scale": math.sqrt(E * inertia / (rho * area * L**4)),
    }
    if "b" in p:
        if p["b"] > L:
            raise ConfigError(source, "system.physical.b", p["b"], f"must be <= L = {L!r}")
        if beta_given:
            problem = "give either system.beta or system.physical.b, not both"
            raise ConfigError(source, "system.beta", None, problem)
        out["beta"] = p["b"] / L
    return out


# SI keys of [motion.physical] / [time.physical] -> (dimensionless input, conversion kind):
# a speed in rad/s is divided by the time scale, a time in s multiplied by it.
SI_TIMES = {
    "motion": {"omega": ("gamma0", "speed"), "T": ("T", "time")},
    "time": {"t_end": ("t_end", "time"), "dt": ("dt", "time"), "save_dt": ("save_dt", "time")},
}
#: Units of the SI values of each conversion kind of SI_TIMES.
SI_UNITS = {"speed": "rad/s", "time": "s"}


def times_from_si(table: Mapping, section: str, time_scale: float | None, source: str) -> dict:
    """Dimensionless motion or time inputs from their SI form in ``[<section>.physical]``."""
    if "physical" not in table:
        return {}
    phys = sub_table(table, "physical", source, f"{section}.")
    keys = SI_TIMES[section]
    check_keys(phys, keys, f"{section}.physical.", source)
    if time_scale is None:
        problem = "needs [system.physical] (its time scale converts seconds and rad/s)"
        raise ConfigError(source, f"{section}.physical", None, problem)
    out = {}
    for key, raw in phys.items():
        name, kind = keys[key]
        dotted = f"{section}.physical.{key}"
        if name in table:
            problem = f"give either {section}.{name} or {dotted}, not both"
            raise ConfigError(source, dotted, raw, problem)
        value = coerce(name, raw, source, dotted)
        out[name] = value / time_scale if kind == "speed" else value * time_scale
    return out
