"""Study files: read, validate and sweep the inputs of a hub-rod study.

A study is a TOML file (or a dict with the same structure) whose keys are described in
``CONTRACT.md``. :func:`load_study` turns it into a frozen :class:`Study`; every problem is
reported as one :class:`ConfigError` naming the file, the dotted key, the value and what is
wrong.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import numbers
import os
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SCENES = ("prescribed", "torque", "modes")
MODELS = ("galerkin", "liu", "exact")
#: Structural models each scene can use ("exact": the two-segment frequency equation).
SCENE_MODELS: dict[str, tuple[str, ...]] = {
    "prescribed": ("galerkin", "liu"),
    "torque": ("galerkin",),
    "modes": ("galerkin", "liu", "exact"),
}
STORES = ("full", "summary")
METHODS = ("rk4", "newmark", "modal")
#: Time integration methods each time-stepped scene can use ("modal": exact propagation of
#: the fixed-axes oscillators, prescribed scene only).
SCENE_METHODS: dict[str, tuple[str, ...]] = {
    "prescribed": ("rk4", "newmark", "modal"),
    "torque": ("rk4", "newmark"),
    "modes": METHODS,
}

_TIME_INPUTS = ("t_end", "dt", "save_dt", "method", "tolerance")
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
    "method": ("", "time integration method"),
    "model": ("", "structural model"),
    "tolerance": ("1", "target relative tip error (N and dt chosen per case)"),
}

SWEEPABLE: tuple[str, ...] = tuple(INPUT_UNITS_AND_NAMES)
OVERRIDABLE: tuple[str, ...] = (*SWEEPABLE, "output", "name", "store", "shortcuts")

_NAME_RE = re.compile(r"[A-Za-z0-9_.-]+")
_PHYS_DIMLESS = ("alpha", "delta", "eta_h", "eta_1", "d_over_l")
_TIME_KEYS = ("t_end", "dt", "save_dt")


def _ge(lo: float) -> tuple[Callable[[Any], bool], str]:
    return (lambda x: x >= lo), f"must be >= {lo}"


def _gt(lo: float) -> tuple[Callable[[Any], bool], str]:
    return (lambda x: x > lo), f"must be > {lo}"


def _one_of(choices: tuple[str, ...], what: str) -> tuple[Callable[[Any], bool], str]:
    return (lambda s: s in choices), f"unknown {what}; valid: {', '.join(map(repr, choices))}"


_ANY: tuple[None, str] = (None, "")
# bare name -> (kind, test, problem when the test fails)
_SPECS: dict[str, tuple[str, Callable[[Any], bool] | None, str]] = {
    "alpha": ("float", *_ge(0)),
    "beta": ("float", lambda x: 0 <= x <= 1, "must be in [0, 1]"),
    "delta": ("float", *_ge(0)),
    "eta_h": ("float", *_gt(0)),
    "eta_1": ("float", *_ge(0)),
    "d_over_l": ("float", *_ge(0)),
    "N": ("int", lambda x: 1 <= x <= 200, "must be in [1, 200]"),
    "gamma0": ("float", *_ANY),
    "T": ("float", *_gt(0)),
    "E0": ("float", *_ANY),
    "gamma": ("float", *_ge(0)),
    "count": ("int", *_ge(1)),
    "t_end": ("float", *_gt(0)),
    "dt": ("float", *_gt(0)),
    "save_dt": ("float", *_gt(0)),
    "method": ("str", *_one_of(METHODS, "method")),
    "model": ("str", *_one_of(MODELS, "model")),
    "tolerance": ("float", lambda x: 0 < x <= 0.1, "must be in (0, 0.1]"),
    "store": ("str", *_one_of(STORES, "store")),
    "substep": ("bool", *_ANY),
    "shortcuts": ("bool", *_ANY),
    "scene": ("str", *_one_of(SCENES, "scene")),
    "name": ("str", _NAME_RE.fullmatch, "must be non-empty and use only A-Z a-z 0-9 _ . -"),
    "output": ("str", bool, "must not be empty"),
}
_PHYS_SPECS = {k: ("float", *_gt(0)) for k in ("m", "L", "d", "E", "rho", "J_H")}
_PHYS_SPECS["r0"] = ("float", *_ge(0))
_PHYS_SPECS["b"] = ("float", *_ge(0))
_PHYS_ORDER = ("m", "L", "d", "E", "rho", "r0", "J_H", "b")

_SECTIONS: dict[str, tuple[str, ...]] = {
    "study": ("name", "scene", "output", "model", "store", "shortcuts"),
    "system": ("alpha", "beta", "delta", "eta_h", "eta_1", "d_over_l", "N", "physical"),
    "motion": ("gamma0", "T", "physical"),
    "torque": ("E0", "T"),
    "modes": ("gamma", "count"),
    "time": ("t_end", "dt", "method", "save_dt", "substep", "tolerance", "physical"),
    "sweep": (),
}
# bare name -> (Study attribute, field); "T" depends on the scene
_FIELDS = {n: (s, n) for s, ks in _SECTIONS.items() for n in ks if s != "sweep"}
_FIELDS.update({n: ("info", n) for n in _SECTIONS["study"]})
_FIELDS["d_over_l"] = ("system", "eta_1")


class ConfigError(ValueError):
    """An invalid study: one line naming the source, the dotted key, the value and the problem.

    Parameters
    ----------
    source : str
        Path of the study file, or ``"<dict>"``.
    key : str
        Dotted key such as ``"system.beta"``; ``""`` for file-level problems.
    value : object
        The offending value, or None.
    problem : str
        What is wrong.
    """

    def __init__(self, source: str, key: str, value: Any, problem: str) -> None:
        self.source, self.key, self.value, self.problem = str(source), key, value, problem
        head = key
        if value is not None:
            head = f"{key} = {value!r}" if key else repr(value)
        text = f"{self.source}: {head}: {problem}" if head else f"{self.source}: {problem}"
        super().__init__(text.replace("\r", " ").replace("\n", " "))

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return type(self), (self.source, self.key, self.value, self.problem)


@dataclass(frozen=True)
class StudyInfo:
    """The ``[study]`` table: name, scene, output path, model, storage mode and shortcuts."""

    name: str
    scene: str
    output: str | None = None
    model: str = "galerkin"
    store: str = "full"
    # use the grid's exact structure (response linear in delta, modes from one eigen-solve,
    # shared speed profile); false computes every case directly (for checking)
    shortcuts: bool = True


@dataclass(frozen=True)
class System:
    """Dimensionless system inputs; ``physical`` and ``time_scale`` [1/s] if given in SI."""

    alpha: float = 0.0
    beta: float = 1.0
    delta: float = 0.0
    eta_h: float = 1.0
    eta_1: float = 0.0
    N: int = 4
    physical: tuple[tuple[str, float], ...] | None = None
    time_scale: float | None = None


@dataclass(frozen=True)
class Motion:
    """Prescribed speed profile of eq. (27): steady speed ratio and phase duration."""

    gamma0: float = 0.2
    T: float = 15.0


@dataclass(frozen=True)
class Torque:
    """Applied hub torque of eq. (28): amplitude and phase duration."""

    E0: float = 1.0
    T: float = 40.0


@dataclass(frozen=True)
class Modes:
    """Modes scene: steady speed ratio and how many frequencies to report."""

    gamma: float = 0.0
    count: int = 4


@dataclass(frozen=True)
class Time:
    """Time integration: end time, step, method and spacing of stored samples."""

    t_end: float = 60.0
    dt: float = 0.01
    method: str = "rk4"
    save_dt: float = 0.05
    substep: bool = False  # take smaller steps when dt is beyond RK4's stability limit
    # target relative tip error: N and dt are then chosen per case (hubrod_sweep.tolerance)
    tolerance: float | None = None


@dataclass(frozen=True)
class Study:
    """A validated study: the inputs, the sweep axes ``(name, values)``, the text and source."""

    info: StudyInfo
    system: System
    motion: Motion
    torque: Torque
    modes: Modes
    time: Time
    sweep: tuple[tuple[str, tuple], ...]
    text: str
    source: str
    # (bare name, dotted key) of every input given explicitly: in the file, swept or
    # overridden (time.tolerance refuses an explicit N or dt)
    given: tuple[tuple[str, str], ...] = ()

    @property
    def n_cases(self) -> int:
        """Number of cases in the sweep grid (1 without a sweep)."""
        return math.prod(len(values) for _, values in self.sweep)

    def replace_inputs(self, **values: Any) -> Study:
        """Return a copy with inputs replaced by bare name; see :func:`with_inputs`."""
        return with_inputs(self, **values)


def _suggest(name: str, valid: Iterable[str]) -> str:
    valid = list(valid)
    close = difflib.get_close_matches(name, valid, n=1)
    return f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"


def _coerce(name: str, value: Any, source: str, key: str, specs: Mapping = _SPECS) -> Any:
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
        raise ConfigError(source, key, value, problem)
    return value


def _table(data: Mapping, name: str, source: str, prefix: str = "") -> Mapping:
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        raise ConfigError(source, prefix + name, table, "must be a table")
    return table


def _check_keys(table: Mapping, valid: Iterable[str], prefix: str, source: str) -> None:
    valid = tuple(valid)
    for k in table:
        if k not in valid:
            what = "section" if not prefix else "key"
            raise ConfigError(source, prefix + str(k), None, f"unknown {what}" + _suggest(k, valid))


def _check_used(name: str, scene: str, source: str, key: str, value: Any) -> None:
    if name not in SCENE_INPUTS[scene]:
        used = ", ".join(SCENE_INPUTS[scene])
        raise ConfigError(source, key, value, f"not used by scene {scene!r} (it uses {used})")


def _check_model(model: str, scene: str, source: str, key: str) -> None:
    if model not in SCENE_MODELS[scene]:
        valid = ", ".join(map(repr, SCENE_MODELS[scene]))
        raise ConfigError(source, key, model, f"not a model of scene {scene!r} (valid: {valid})")


def _time_problem(t_end: float, dt: float, save_dt: float, chosen_dt: bool = False) -> str | None:
    ratio = save_dt / dt
    # with time.tolerance the step is chosen per case (a whole fraction of save_dt)
    if not chosen_dt and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio):
        return f"save_dt = {save_dt!r} is not a whole multiple of dt = {dt!r}"
    if save_dt > t_end:
        return f"save_dt = {save_dt!r} must be <= t_end = {t_end!r}"
    return None


def _field(name: str, scene: str, source: str) -> tuple[str, str]:
    if name == "T":
        if scene not in ("prescribed", "torque"):
            raise ConfigError(source, "T", None, f"T is not an input of scene {scene!r}")
        return ("motion" if scene == "prescribed" else "torque"), "T"
    return _FIELDS[name]


def _dotted(name: str, scene: str) -> str:
    if name == "T" and scene in ("prescribed", "torque"):
        return ("motion" if scene == "prescribed" else "torque") + ".T"
    section = _FIELDS[name][0] if name in _FIELDS else ""
    return f"{'study' if section == 'info' else section}.{name}".lstrip(".")


def _physical(phys: Mapping, source: str, beta_given: bool) -> dict[str, Any]:
    _check_keys(phys, _PHYS_ORDER, "system.physical.", source)
    for k in _PHYS_ORDER[:-1]:
        if k not in phys:
            problem = "required key is missing (give m, L, d, E, rho, r0 and J_H)"
            raise ConfigError(source, f"system.physical.{k}", None, problem)
    p = {
        k: _coerce(k, phys[k], source, f"system.physical.{k}", _PHYS_SPECS)
        for k in _PHYS_ORDER
        if k in phys
    }
    m, L, d, E, rho, r0, J_H = (p[k] for k in _PHYS_ORDER[:-1])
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
_PHYS_TIMES = {
    "motion": {"omega": ("gamma0", "speed"), "T": ("T", "time")},
    "time": {"t_end": ("t_end", "time"), "dt": ("dt", "time"), "save_dt": ("save_dt", "time")},
}


def _physical_times(table: Mapping, section: str, system: System, source: str) -> dict:
    """Dimensionless motion or time inputs from their SI form in ``[<section>.physical]``."""
    if "physical" not in table:
        return {}
    phys = _table(table, "physical", source, f"{section}.")
    keys = _PHYS_TIMES[section]
    _check_keys(phys, keys, f"{section}.physical.", source)
    if system.time_scale is None:
        problem = "needs [system.physical] (its time scale converts seconds and rad/s)"
        raise ConfigError(source, f"{section}.physical", None, problem)
    out = {}
    for key, raw in phys.items():
        name, kind = keys[key]
        dotted = f"{section}.physical.{key}"
        if name in table:
            problem = f"give either {section}.{name} or {dotted}, not both"
            raise ConfigError(source, dotted, raw, problem)
        value = _coerce(name, raw, source, dotted)
        out[name] = value / system.time_scale if kind == "speed" else value * system.time_scale
    return out


def _build_system(table: Mapping, source: str) -> System:
    kw = {k: _coerce(k, v, source, f"system.{k}") for k, v in table.items() if k != "physical"}
    if "d_over_l" in kw:
        if "eta_1" in kw:
            problem = "give either eta_1 or d_over_l, not both"
            raise ConfigError(source, "system.d_over_l", kw["d_over_l"], problem)
        kw["eta_1"] = kw.pop("d_over_l") ** 2 / 8
    if "physical" in table:
        phys = _table(table, "physical", source, "system.")
        for k in _PHYS_DIMLESS:
            if k in table:
                problem = "not allowed together with [system.physical], which sets it"
                raise ConfigError(source, f"system.{k}", table[k], problem)
        kw.update(_physical(phys, source, "beta" in table))
    return System(**kw)


def _build(data: Mapping, source: str, text: str) -> tuple[Study, Mapping]:
    _check_keys(data, _SECTIONS, "", source)
    tables = {s: _table(data, s, source) for s in _SECTIONS}
    for s, keys in _SECTIONS.items():
        if s != "sweep":
            _check_keys(tables[s], keys, f"{s}.", source)
    for k in ("name", "scene"):
        if k not in tables["study"]:
            raise ConfigError(source, f"study.{k}", None, "required key is missing")

    def coerced(s: str) -> dict[str, Any]:
        kw = {k: _coerce(k, v, source, f"{s}.{k}") for k, v in tables[s].items() if k != "physical"}
        return kw

    system = _build_system(tables["system"], source)
    time_kw, motion_kw = coerced("time"), coerced("motion")
    time_kw.update(_physical_times(tables["time"], "time", system, source))
    motion_kw.update(_physical_times(tables["motion"], "motion", system, source))
    time = Time(**time_kw)
    given = _given(tables)
    problem = _time_problem(time.t_end, time.dt, time.save_dt, chosen_dt="tolerance" in given)
    if problem:
        key = next((k for k in ("save_dt", "dt", "t_end") if k in tables["time"]), "save_dt")
        raise ConfigError(source, f"time.{key}", getattr(time, key), problem)
    info = StudyInfo(**coerced("study"))
    _check_model(info.model, info.scene, source, "study.model")
    if time.method not in SCENE_METHODS[info.scene]:
        valid = ", ".join(map(repr, SCENE_METHODS[info.scene]))
        problem = f"not a method of scene {info.scene!r} (valid: {valid})"
        raise ConfigError(source, "time.method", time.method, problem)
    parts = (Motion(**motion_kw), Torque(**coerced("torque")), Modes(**coerced("modes")))
    study = Study(info, system, *parts, time, (), text, source, tuple(given.items()))
    if "tolerance" in given:
        study = _tolerance_mode(study, given)
    return study, tables["sweep"]


def _given(tables: Mapping[str, Mapping]) -> dict[str, str]:
    """Bare name -> dotted key of every input the file gives (its tables and its sweep)."""
    given: dict[str, str] = {}
    for section, table in tables.items():
        for key in table:
            if section == "sweep":
                given[str(key)] = f"sweep.{key}"
            elif key != "physical":
                given[str(key)] = f"{section}.{key}"
            elif section in _PHYS_TIMES and isinstance(table[key], Mapping):
                for sub in table[key]:
                    if sub in _PHYS_TIMES[section]:
                        given[_PHYS_TIMES[section][sub][0]] = f"{section}.physical.{sub}"
    return given


# Inputs that time.tolerance chooses per case: giving one explicitly is an error.
CHOSEN_BY_TOLERANCE = ("N", "dt")
# Method of each time-stepped scene in tolerance mode unless the study names one.
TOLERANCE_METHODS = {"prescribed": "modal", "torque": "rk4"}


def _tolerance_mode(study: Study, given: Mapping[str, str]) -> Study:
    """Check and apply what time.tolerance implies (``given``: as :func:`_given`).

    N and dt must not be given (they are chosen per case); the modes scene has no time
    steps; the prescribed scene defaults to the modal method; substep is set, so that the
    nominal dt the grid carries never meets RK4's stability check (the chosen steps
    respect it themselves).
    """
    src, scene, key = study.source, study.info.scene, given["tolerance"]
    if scene not in TOLERANCE_METHODS:
        problem = (
            f"tolerance applies to the time-stepped scenes ({', '.join(TOLERANCE_METHODS)}),"
            f" not to scene {scene!r}"
        )
        raise ConfigError(src, key, study.time.tolerance, problem)
    for name in CHOSEN_BY_TOLERANCE:
        if name in given:
            where = given[name]
            value = None if where.startswith("sweep.") else input_value(study, name)
            problem = f"{key} chooses N and dt itself; remove {where}"
            raise ConfigError(src, where, value, problem)
    changes: dict[str, Any] = {"substep": True}
    if "method" not in given:
        changes["method"] = TOLERANCE_METHODS[scene]
    return dataclasses.replace(study, time=dataclasses.replace(study.time, **changes))


def _aliases(names: Iterable[str]) -> set[str]:
    names = set(names)
    return names | {"eta_1", "d_over_l"} if names & {"eta_1", "d_over_l"} else names


def _replace(study: Study, values: Mapping[str, Any], key_of: Callable[[str], str]) -> Study:
    src, scene = study.source, study.info.scene
    if "eta_1" in values and "d_over_l" in values:
        raise ConfigError(src, key_of("d_over_l"), None, "give either eta_1 or d_over_l")
    physical = dict(study.system.physical or ())
    groups: dict[str, dict[str, Any]] = {}
    for name, raw in values.items():
        key = key_of(name)
        if name not in OVERRIDABLE:
            raise ConfigError(src, key, raw, "unknown input" + _suggest(name, OVERRIDABLE))
        if name in SWEEPABLE:
            _check_used(name, scene, src, key, raw)
        if (name in _PHYS_DIMLESS and physical) or (name == "beta" and "b" in physical):
            problem = "set by [system.physical]; remove that table to give it directly"
            raise ConfigError(src, key, raw, problem)
        if name == "output" and (raw is None or isinstance(raw, os.PathLike)):
            value = None if raw is None else _coerce(name, os.fspath(raw), src, key)
        else:
            value = _coerce(name, raw, src, key)
        if name == "model":
            _check_model(value, scene, src, key)
        if name == "method" and value not in SCENE_METHODS[scene]:
            valid = ", ".join(map(repr, SCENE_METHODS[scene]))
            raise ConfigError(src, key, value, f"not a method of scene {scene!r} (valid: {valid})")
        attr, field = _field(name, scene, src)
        groups.setdefault(attr, {})[field] = value**2 / 8 if name == "d_over_l" else value
    new = {attr: dataclasses.replace(getattr(study, attr), **kw) for attr, kw in groups.items()}
    given = dict(study.given)
    given.update({name: key_of(name) for name in values})
    if "time" in new:
        t = new["time"]
        problem = _time_problem(t.t_end, t.dt, t.save_dt, chosen_dt="tolerance" in given)
        if problem:
            name = [n for n in values if n in _TIME_KEYS][-1]
            raise ConfigError(src, key_of(name), values[name], problem)
    gone = _aliases(values)
    sweep = tuple(axis for axis in study.sweep if axis[0] not in gone)
    out = dataclasses.replace(study, **new, sweep=sweep, given=tuple(given.items()))
    return _tolerance_mode(out, given) if "tolerance" in given else out


def _axis_values(name: str, raw: Any, source: str, key: str) -> list[Any]:
    kind = _SPECS[name][0]
    if isinstance(raw, Mapping):
        if kind == "str":
            raise ConfigError(source, key, dict(raw), "give a list of values for this input")
        _check_keys(raw, ("start", "stop", "num"), key + ".", source)
        for k in ("start", "stop", "num"):
            if k not in raw:
                raise ConfigError(source, f"{key}.{k}", None, "required key is missing")
        # any finite number (the values themselves are checked below)
        ends = [_coerce("gamma0", raw[k], source, f"{key}.{k}") for k in ("start", "stop")]
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, numbers.Integral) or num < 1:
            raise ConfigError(source, f"{key}.num", num, "must be an integer >= 1")
        values = [float(x) for x in np.linspace(ends[0], ends[1], int(num))]
        if kind == "int":
            for x in values:
                if abs(x - round(x)) > 1e-9 * max(1.0, abs(x)):
                    problem = f"{name} takes whole numbers; start/stop/num give {x!r}"
                    raise ConfigError(source, key, dict(raw), problem)
            values = [round(x) for x in values]
    elif isinstance(raw, list | tuple | np.ndarray):
        values = raw.tolist() if isinstance(raw, np.ndarray) else list(raw)
        if not values:
            raise ConfigError(source, key, values, "empty list; give at least one value")
    else:
        problem = "must be a list of values or a table {start, stop, num}"
        raise ConfigError(source, key, raw, problem)
    out = [_coerce(name, v, source, key) for v in values]
    seen: set[Any] = set()
    for v in out:
        if v in seen:
            raise ConfigError(source, key, v, "duplicate value in the sweep axis")
        seen.add(v)
    return out


def _with_sweep(base: Study, table: Mapping, skip: set[str]) -> Study:
    src, scene = base.source, base.info.scene
    axes: list[tuple[str, tuple]] = []
    for name, raw in table.items():
        key = f"sweep.{name}"
        if name not in SWEEPABLE:
            raise ConfigError(src, key, None, "unknown sweep key" + _suggest(name, SWEEPABLE))
        _check_used(name, scene, src, key, None)
        if name in skip:
            continue
        values = _axis_values(name, raw, src, key)
        for v in values:
            _replace(base, {name: v}, lambda n, key=key: key)
        axes.append((name, tuple(values)))
    names = [n for n, _ in axes]
    if "eta_1" in names and "d_over_l" in names:
        raise ConfigError(src, "sweep.d_over_l", None, "sweep either eta_1 or d_over_l")
    timed = [(n, v) for n, v in axes if n in _TIME_KEYS]
    if len(timed) > 1:
        for combo in itertools.product(*(v for _, v in timed)):
            t = {k: getattr(base.time, k) for k in _TIME_KEYS}
            t.update(zip((n for n, _ in timed), combo, strict=True))
            chosen = "tolerance" in dict(base.given)
            problem = _time_problem(t["t_end"], t["dt"], t["save_dt"], chosen_dt=chosen)
            if problem:
                raise ConfigError(src, f"sweep.{timed[-1][0]}", combo[-1], problem)
    return dataclasses.replace(base, sweep=tuple(axes))


def _read(study: str | os.PathLike | Mapping) -> tuple[str, str, Mapping]:
    if isinstance(study, Mapping):
        return "<dict>", repr(dict(study)), study
    if not isinstance(study, str | os.PathLike):
        raise TypeError(f"study must be a path or a dict, not {type(study).__name__}")
    source = str(os.fspath(study))
    try:
        text = Path(source).read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(source, "", None, "study file does not exist") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(source, "", None, f"study file is not UTF-8 text ({exc})") from None
    except OSError as exc:  # a directory, no permission, ...
        raise ConfigError(
            source, "", None, f"cannot read study file: {exc.strerror or exc}"
        ) from None
    try:
        return source, text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", None, f"malformed TOML: {exc}") from None


def load_study(study: str | os.PathLike | Mapping, **overrides: Any) -> Study:
    """Read and validate a study.

    Parameters
    ----------
    study : str, os.PathLike or dict
        Path of a TOML study file, or a dict with the same structure.
    **overrides
        Inputs replaced by bare name (any sweepable input, ``output``, ``name``, ``store``),
        validated like the file's own values. Overriding a swept input drops that axis.

    Returns
    -------
    Study
        The validated study.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or any key or value is invalid.
    """
    source, text, data = _read(study)
    base, sweep_table = _build(data, source, text)
    if overrides:
        base = _replace(base, overrides, lambda n: f"overrides.{n}")
    return _with_sweep(base, sweep_table, _aliases(overrides))


def with_inputs(study: Study, **values: Any) -> Study:
    """Return a new study with inputs replaced by bare name and re-validated.

    Used to build one case of a sweep: the replaced inputs are removed from ``sweep``.

    Parameters
    ----------
    study : Study
        The study to start from.
    **values
        New values by bare name (as for :func:`load_study` overrides).

    Returns
    -------
    Study
        The new study.
    """
    return _replace(study, values, lambda n: _dotted(n, study.info.scene))


def input_value(study: Study, name: str) -> Any:
    """Read an input by its bare name (``"alpha"``, ``"T"``, ``"method"``, ...).

    Parameters
    ----------
    study : Study
        The study.
    name : str
        A bare input name; ``T`` is the motion or torque phase duration depending on the scene.

    Returns
    -------
    object
        The value (``d_over_l`` is computed from ``eta_1``).
    """
    if name == "scene":
        return study.info.scene
    if name not in _FIELDS and name != "T":
        raise ConfigError(study.source, name, None, "unknown input" + _suggest(name, OVERRIDABLE))
    attr, field = _field(name, study.info.scene, study.source)
    value = getattr(getattr(study, attr), field)
    return math.sqrt(8 * value) if name == "d_over_l" else value
