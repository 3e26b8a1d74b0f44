"""The study file's vocabulary: every key, its kind and range, its units, and its errors.

What ``load`` reads a study with and what the Dataset labels its inputs with
(``INPUT_UNITS_AND_NAMES``), declared once: the scenes, models, methods and stores; the
inputs each scene uses; the kind and valid range of every key (``SPECS``) and the section
it sits in (``SECTIONS``, ``FIELDS``); ``ConfigError``, the one error of an invalid study,
and the helpers that check a value or a table against them.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from hubrod_sweep.methods import registry
from hubrod_sweep.study.limits import MAX_MODE_COUNT, MAX_NAME_LENGTH

SCENES = ("prescribed", "torque", "modes")
MODELS = ("galerkin", "liu", "exact")
#: Structural models each scene can use ("exact": the two-segment frequency equation).
SCENE_MODELS: dict[str, tuple[str, ...]] = {
    "prescribed": ("galerkin", "liu"),
    "torque": ("galerkin",),
    "modes": ("galerkin", "liu", "exact"),
}
STORES = ("full", "summary")
#: Scenes that step in time (the modes scene solves an eigenproblem).
TIME_STEPPED = ("prescribed", "torque")


def scene_methods(scene: str) -> tuple[str, ...]:
    """The time integration methods ``scene`` can use (``methods.registry``: each method's
    record names its scenes); the modes scene does not step in time and accepts any."""
    if scene in TIME_STEPPED:
        return registry.for_scene(scene)
    return registry.names()


def _methods_problem() -> str:
    return f"unknown method; valid: {', '.join(map(repr, registry.names()))}"


_TIME_INPUTS = ("t_end", "dt", "save_dt", "integrator", "target_error")
_TORQUE_REST = ("N", "E0", "T", *_TIME_INPUTS)
#: Inputs each scene uses, by bare name; only these may be swept or overridden.
SCENE_INPUTS: dict[str, tuple[str, ...]] = {
    "prescribed": ("alpha", "beta", "delta", "N", "gamma0", "T", *_TIME_INPUTS, "model"),
    "torque": ("alpha", "beta", "delta", "eta_h", "eta_1", "d_over_l", *_TORQUE_REST),
    "modes": ("alpha", "beta", "N", "gamma", "count", "model"),
}

#: Units and long name of every sweepable input, by bare name.
INPUT_UNITS_AND_NAMES: dict[str, tuple[str, str]] = {
    "alpha": ("1", "mass ratio m/(rho A L)"),
    "beta": ("1", "mass position ratio b/L"),
    "delta": ("1", "hub radius ratio r0/L"),
    "eta_h": ("1", "hub inertia ratio J_H/(rho A L^3)"),
    "eta_1": ("1", "cross-section rotary inertia ratio (d/L)^2/8"),
    "d_over_l": ("1", "slenderness ratio d/L"),
    "N": ("1", "number of modes per direction"),
    "gamma0": ("1", "steady speed ratio of the profile"),
    "T": ("1", "duration of one phase (dimensionless time)"),
    "E0": ("1", "dimensionless torque amplitude"),
    "gamma": ("1", "steady speed ratio"),
    "count": ("1", "number of rotating-frame frequencies reported"),
    "t_end": ("1", "end of the run (dimensionless time)"),
    "dt": ("1", "time step (dimensionless time)"),
    "save_dt": ("1", "spacing of stored samples (dimensionless time)"),
    "integrator": ("", "time integration method"),
    "model": ("", "structural model"),
    "target_error": ("1", "target relative tip error (N and dt chosen per case)"),
}

SWEEPABLE: tuple[str, ...] = tuple(INPUT_UNITS_AND_NAMES)
OVERRIDABLE: tuple[str, ...] = (*SWEEPABLE, "output", "name", "store", "shortcuts")

_NAME_RE = re.compile(r"[A-Za-z0-9_.-]+")
SET_BY_PHYSICAL = ("alpha", "delta", "eta_h", "eta_1", "d_over_l")
TIME_KEYS = ("t_end", "dt", "save_dt")


def at_least(lo: float) -> tuple[Callable[[Any], bool], str]:
    return (lambda x: x >= lo), f"must be >= {lo}"


def greater_than(lo: float) -> tuple[Callable[[Any], bool], str]:
    return (lambda x: x > lo), f"must be > {lo}"


def _one_of(choices: tuple[str, ...], what: str) -> tuple[Callable[[Any], bool], str]:
    return (lambda s: s in choices), f"unknown {what}; valid: {', '.join(map(repr, choices))}"


_ANY: tuple[None, str] = (None, "")
# bare name -> (kind, test, problem when the test fails)
SPECS: dict[str, tuple[str, Callable[[Any], bool] | None, str | Callable[[], str]]] = {
    "alpha": ("float", *at_least(0)),
    "beta": ("float", lambda x: 0 <= x <= 1, "must be in [0, 1]"),
    "delta": ("float", *at_least(0)),
    "eta_h": ("float", *greater_than(0)),
    "eta_1": ("float", *at_least(0)),
    "d_over_l": ("float", *at_least(0)),
    "N": ("int", lambda x: 1 <= x <= 200, "must be in [1, 200]"),
    "gamma0": ("float", *_ANY),
    "T": ("float", *greater_than(0)),
    "E0": ("float", *_ANY),
    "gamma": ("float", *at_least(0)),
    "count": ("int", lambda x: 1 <= x <= MAX_MODE_COUNT, f"must be in [1, {MAX_MODE_COUNT}]"),
    "t_end": ("float", *greater_than(0)),
    "dt": ("float", *greater_than(0)),
    "save_dt": ("float", *greater_than(0)),
    "integrator": ("str", lambda s: s in registry.names(), _methods_problem),
    "model": ("str", *_one_of(MODELS, "model")),
    "target_error": ("float", lambda x: 0 < x <= 0.1, "must be in (0, 0.1]"),
    "store": ("str", *_one_of(STORES, "store")),
    "substep": ("bool", *_ANY),
    "shortcuts": ("bool", *_ANY),
    "scene": ("str", *_one_of(SCENES, "scene")),
    "name": (
        "str",
        lambda s: len(s) <= MAX_NAME_LENGTH and _NAME_RE.fullmatch(s) and s not in (".", ".."),
        f"must be 1 to {MAX_NAME_LENGTH} characters of A-Z a-z 0-9 _ . - (not . or ..)",
    ),
    "output": ("str", bool, "must not be empty"),
}
SECTIONS: dict[str, tuple[str, ...]] = {
    "study": ("name", "scene", "output", "model", "store", "shortcuts"),
    "system": ("alpha", "beta", "delta", "eta_h", "eta_1", "d_over_l", "N", "physical"),
    "motion": ("gamma0", "T", "physical"),
    "torque": ("E0", "T"),
    "modes": ("gamma", "count"),
    "time": ("t_end", "dt", "integrator", "save_dt", "substep", "target_error", "physical"),
    "sweep": (),
    "sample": (),
}
# bare name -> (Study attribute, field); "T" depends on the scene
FIELDS = {n: (s, n) for s, ks in SECTIONS.items() for n in ks if s not in ("sweep", "sample")}
FIELDS.update({n: ("info", n) for n in SECTIONS["study"]})
FIELDS["d_over_l"] = ("system", "eta_1")


class ConfigError(ValueError):
    """An invalid study: one line naming the source, the dotted key, the value and the problem.

    ``source``: path of the study file, or ``"<dict>"``; ``key``: dotted, such as
    ``"system.beta"``, ``""`` for file-level problems; ``value``: the offending one, or None.
    """

    def __init__(self, source: str, key: str, value: Any, problem: str) -> None:
        self.source, self.key, self.value, self.problem = str(source), key, value, problem
        head = key if len(key) <= VALUE_SHOWN else key[: VALUE_SHOWN - 3] + "..."
        if value is not None:
            shown = _short_repr(value)
            head = f"{key} = {shown}" if key else shown
        text = f"{self.source}: {head}: {problem}" if head else f"{self.source}: {problem}"
        super().__init__(text.replace("\r", " ").replace("\n", " "))

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return type(self), (self.source, self.key, self.value, self.problem)


#: Names that are not keys -> the key to use: ``method`` and ``tolerance`` are keywords of
#: xarray's ``sel``, so that ``ds.sel(method="rk4")`` could not select a coordinate.
RENAMED = {"method": "integrator", "tolerance": "target_error"}


def unknown(name: str, valid: Iterable[str], what: str, prefix: str = "") -> str:
    """The problem of an unknown key ``prefix + name``: the key to use for a name of
    ``RENAMED``, else the closest valid one."""
    valid = list(valid)
    if RENAMED.get(name) in valid:
        new = RENAMED[name]
        return f"use {prefix}{new} ({name!r} is a keyword of xarray's sel)"
    return f"unknown {what}" + suggest(name, valid)


# Characters of a value's repr shown in a ConfigError before it is cut short.
VALUE_SHOWN = 80


def _short_repr(value: Any) -> str:
    try:
        text = repr(value)
    except RecursionError:  # a value nested too deeply to print
        text = f"<{type(value).__name__}>"
    return text if len(text) <= VALUE_SHOWN else text[: VALUE_SHOWN - 3] + "..."


def suggest(name: str, valid: Iterable[str]) -> str:
    valid = list(valid)
    close = difflib.get_close_matches(name, valid, n=1)
    return f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"


def coerce(name: str, value: Any, source: str, key: str, specs: Mapping = SPECS) -> Any:
    kind, test, problem = specs[name]
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(source, key, value, f"must be true or false, not {value!r}")
    elif kind == "str":
        if not isinstance(value, str):
            raise ConfigError(source, key, value, f"must be a string, not {type(value).__name__}")
    elif isinstance(value, bool | np.bool_) or not isinstance(
        value, numbers.Integral if kind == "int" else numbers.Real
    ):
        what = "an integer" if kind == "int" else "a number"
        raise ConfigError(source, key, value, f"must be {what}, not {type(value).__name__}")
    elif kind == "int":
        value = int(value)
    else:
        try:
            value = float(value)
        except OverflowError:
            value = math.inf
        if not math.isfinite(value):
            raise ConfigError(source, key, value, "must be finite")
    if test is not None and not test(value):
        raise ConfigError(source, key, value, problem() if callable(problem) else problem)
    return value


def sub_table(data: Mapping, name: str, source: str, prefix: str = "") -> Mapping:
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        raise ConfigError(source, prefix + name, table, "must be a table")
    return table


def check_keys(table: Mapping, valid: Iterable[str], prefix: str, source: str) -> None:
    valid = tuple(valid)
    for k in table:
        if k not in valid:
            what = "section" if not prefix else "key"
            raise ConfigError(source, prefix + str(k), None, unknown(str(k), valid, what, prefix))
