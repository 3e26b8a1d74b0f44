"""Study files: read, validate and sweep the inputs of a hub-rod study.

A study is a TOML file (or a dict with the same structure) whose keys are described in
``docs/study-file.md``. :func:`load_study` turns it into a frozen :class:`Study`; every problem is
reported as one :class:`ConfigError` naming the file, the dotted key, the value and what is
wrong.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import stat
import sys
import tomllib
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from hubrod_sweep.methods import registry
from hubrod_sweep.study import limits
from hubrod_sweep.study.axes import axis_values
from hubrod_sweep.study.sample import parse_sample, without_inputs
from hubrod_sweep.study.si_units import SI_TIMES, system_from_si, times_from_si
from hubrod_sweep.study.types import Modes, Motion, Study, StudyInfo, System, Time, Torque
from hubrod_sweep.study.vocabulary import (
    FIELDS,
    INPUT_UNITS_AND_NAMES,
    MODELS,
    OVERRIDABLE,
    SCENE_INPUTS,
    SCENE_MODELS,
    SCENES,
    SECTIONS,
    SET_BY_PHYSICAL,
    STORES,
    SWEEPABLE,
    TIME_KEYS,
    TIME_STEPPED,
    ConfigError,
    check_keys,
    coerce,
    scene_methods,
    sub_table,
    suggest,
    unknown,
)

# The vocabulary's public names are part of this module's interface (imported from here).
__all__ = [
    "INPUT_UNITS_AND_NAMES",
    "MODELS",
    "OVERRIDABLE",
    "SCENES",
    "SCENE_INPUTS",
    "SCENE_MODELS",
    "STORES",
    "SWEEPABLE",
    "ConfigError",
    "Study",
    "input_value",
    "load_study",
    "with_inputs",
]


def _check_used(name: str, scene: str, source: str, key: str, value: Any) -> None:
    if name not in SCENE_INPUTS[scene]:
        used = ", ".join(SCENE_INPUTS[scene])
        raise ConfigError(source, key, value, f"not used by scene {scene!r} (it uses {used})")


def _check_model(model: str, scene: str, source: str, key: str) -> None:
    if model not in SCENE_MODELS[scene]:
        valid = ", ".join(map(repr, SCENE_MODELS[scene]))
        raise ConfigError(source, key, model, f"not a model of scene {scene!r} (valid: {valid})")


def _time_problem(t_end: float, dt: float, save_dt: float, chosen_dt: bool = False) -> str | None:
    """What is wrong with these times together, or None: save_dt a whole multiple of dt
    (unless the step is chosen), save_dt <= t_end, and the steps and samples of a case
    within their bounds (``limits``)."""
    if not chosen_dt and t_end / dt > limits.MAX_STEPS_PER_CASE:
        return (
            f"t_end / dt = {t_end / dt:.3g} time steps per case, over the limit of "
            f"{limits.MAX_STEPS_PER_CASE:.0e}; use a larger dt or a shorter t_end"
        )
    if t_end / save_dt + 1 > limits.MAX_SAMPLES_PER_CASE:
        return (
            f"t_end / save_dt = {t_end / save_dt:.3g} stored samples per case, over the limit "
            f"of {limits.MAX_SAMPLES_PER_CASE:.0e}; use a larger save_dt or a shorter t_end"
        )
    ratio = save_dt / dt
    # with time.target_error the step is chosen per case (a whole fraction of save_dt)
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
    return FIELDS[name]


def _dotted(name: str, scene: str) -> str:
    if name == "T" and scene in ("prescribed", "torque"):
        return ("motion" if scene == "prescribed" else "torque") + ".T"
    section = FIELDS[name][0] if name in FIELDS else ""
    return f"{'study' if section == 'info' else section}.{name}".lstrip(".")


def _build_system(table: Mapping, source: str) -> System:
    kw = {k: coerce(k, v, source, f"system.{k}") for k, v in table.items() if k != "physical"}
    if "d_over_l" in kw:
        if "eta_1" in kw:
            problem = "give either eta_1 or d_over_l, not both"
            raise ConfigError(source, "system.d_over_l", kw["d_over_l"], problem)
        kw["eta_1"] = kw.pop("d_over_l") ** 2 / 8
    if "physical" in table:
        phys = sub_table(table, "physical", source, "system.")
        for k in SET_BY_PHYSICAL:
            if k in table:
                problem = "not allowed together with [system.physical], which sets it"
                raise ConfigError(source, f"system.{k}", table[k], problem)
        kw.update(system_from_si(phys, source, "beta" in table))
    return System(**kw)


def _build(data: Mapping, source: str, text: str) -> tuple[Study, Mapping]:
    check_keys(data, SECTIONS, "", source)
    tables = {s: sub_table(data, s, source) for s in SECTIONS}
    for s, keys in SECTIONS.items():
        if s not in ("sweep", "sample"):
            check_keys(tables[s], keys, f"{s}.", source)
    for k in ("name", "scene"):
        if k not in tables["study"]:
            raise ConfigError(source, f"study.{k}", None, "required key is missing")

    def coerced(s: str) -> dict[str, Any]:
        return {
            k: coerce(k, v, source, f"{s}.{k}") for k, v in tables[s].items() if k != "physical"
        }

    system = _build_system(tables["system"], source)
    time_kw, motion_kw = coerced("time"), coerced("motion")
    time_kw.update(times_from_si(tables["time"], "time", system.time_scale, source))
    motion_kw.update(times_from_si(tables["motion"], "motion", system.time_scale, source))
    time = Time(**time_kw)
    given = _given(tables)
    problem = _time_problem(time.t_end, time.dt, time.save_dt, chosen_dt="target_error" in given)
    if problem:
        order = ("dt", "t_end") if "time steps" in problem else ("save_dt", "dt", "t_end")
        key = next((k for k in order if k in tables["time"]), order[0])
        raise ConfigError(source, f"time.{key}", getattr(time, key), problem)
    info = StudyInfo(**coerced("study"))
    _check_model(info.model, info.scene, source, "study.model")
    if time.integrator not in scene_methods(info.scene):
        valid = ", ".join(map(repr, scene_methods(info.scene)))
        problem = f"not a method of scene {info.scene!r} (valid: {valid})"
        raise ConfigError(source, "time.integrator", time.integrator, problem)
    parts = (Motion(**motion_kw), Torque(**coerced("torque")), Modes(**coerced("modes")))
    study = Study(info, system, *parts, time, (), text, source, tuple(given.items()))
    if "target_error" in given:
        study = _tolerance_mode(study, given)
    return study, tables["sweep"]


def _given(tables: Mapping[str, Mapping]) -> dict[str, str]:
    """Bare name -> dotted key of every input the file gives (its tables and its sweep)."""
    given: dict[str, str] = {}
    for section, table in tables.items():
        if section == "sample":
            continue  # (its inputs are added with the sample: _with_sample)
        for key in table:
            if section == "sweep":
                given[str(key)] = f"sweep.{key}"
            elif key != "physical":
                given[str(key)] = f"{section}.{key}"
            elif section in SI_TIMES and isinstance(table[key], Mapping):
                for sub in table[key]:
                    if sub in SI_TIMES[section]:
                        given[SI_TIMES[section][sub][0]] = f"{section}.physical.{sub}"
    return given


# Inputs that time.target_error chooses per case: giving one explicitly is an error.
CHOSEN_BY_TOLERANCE = ("N", "dt")


def _tolerance_mode(study: Study, given: Mapping[str, str]) -> Study:
    """Check and apply what time.target_error implies (``given``: as :func:`_given`).

    N and dt must not be given (they are chosen per case); the modes scene has no time steps;
    the method defaults by scene (``registry.default_for``); substep is set, so that the nominal
    dt the grid carries never meets RK4's stability check (the chosen steps respect it).
    """
    src, scene, key = study.source, study.info.scene, given["target_error"]
    if scene not in TIME_STEPPED:
        problem = (
            f"target_error applies to the time-stepped scenes ({', '.join(TIME_STEPPED)}),"
            f" not to scene {scene!r}"
        )
        raise ConfigError(src, key, study.time.target_error, problem)
    for name in CHOSEN_BY_TOLERANCE:
        if name in given:
            where = given[name]
            value = None if where.startswith("sweep.") else input_value(study, name)
            problem = f"{key} chooses N and dt itself; remove {where}"
            raise ConfigError(src, where, value, problem)
    changes: dict[str, Any] = {"substep": True}
    if "integrator" not in given:
        changes["integrator"] = registry.default_for(scene)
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
            raise ConfigError(src, key, raw, unknown(name, OVERRIDABLE, "input"))
        if name in SWEEPABLE:
            _check_used(name, scene, src, key, raw)
        if (name in SET_BY_PHYSICAL and physical) or (name == "beta" and "b" in physical):
            problem = "set by [system.physical]; remove that table to give it directly"
            raise ConfigError(src, key, raw, problem)
        if name == "output" and (raw is None or isinstance(raw, os.PathLike)):
            value = None if raw is None else coerce(name, os.fspath(raw), src, key)
        else:
            value = coerce(name, raw, src, key)
        if name == "model":
            _check_model(value, scene, src, key)
        if name == "integrator" and value not in scene_methods(scene):
            valid = ", ".join(map(repr, scene_methods(scene)))
            raise ConfigError(src, key, value, f"not a method of scene {scene!r} (valid: {valid})")
        attr, field = _field(name, scene, src)
        groups.setdefault(attr, {})[field] = value**2 / 8 if name == "d_over_l" else value
    new = {attr: dataclasses.replace(getattr(study, attr), **kw) for attr, kw in groups.items()}
    given = dict(study.given)
    given.update({name: key_of(name) for name in values})
    if "time" in new:
        t = new["time"]
        problem = _time_problem(t.t_end, t.dt, t.save_dt, chosen_dt="target_error" in given)
        if problem:
            name = [n for n in values if n in TIME_KEYS][-1]
            raise ConfigError(src, key_of(name), values[name], problem)
    gone = _aliases(values)
    sweep = tuple(axis for axis in study.sweep if axis[0] not in gone)
    sample = without_inputs(study.sample, gone)
    out = dataclasses.replace(study, **new, sweep=sweep, sample=sample, given=tuple(given.items()))
    return _tolerance_mode(out, given) if "target_error" in given else out


def _with_sweep(base: Study, table: Mapping, skip: set[str]) -> Study:
    src, scene = base.source, base.info.scene
    _check_grid_size(table, src, skip)
    axes: list[tuple[str, tuple]] = []
    for name, raw in table.items():
        key = f"sweep.{name}"
        if name not in SWEEPABLE:
            raise ConfigError(src, key, None, unknown(name, SWEEPABLE, "sweep key", "sweep."))
        _check_used(name, scene, src, key, None)
        if name in skip:
            continue
        values = axis_values(name, raw, src, key)
        for v in values:
            _replace(base, {name: v}, lambda n, key=key: key)
        axes.append((name, tuple(values)))
    names = [n for n, _ in axes]
    if "eta_1" in names and "d_over_l" in names:
        raise ConfigError(src, "sweep.d_over_l", None, "sweep either eta_1 or d_over_l")
    timed = [(n, v) for n, v in axes if n in TIME_KEYS]
    if len(timed) > 1:
        for combo in itertools.product(*(v for _, v in timed)):
            t = {k: getattr(base.time, k) for k in TIME_KEYS}
            t.update(zip((n for n, _ in timed), combo, strict=True))
            chosen = "target_error" in dict(base.given)
            problem = _time_problem(t["t_end"], t["dt"], t["save_dt"], chosen_dt=chosen)
            if problem:
                raise ConfigError(src, f"sweep.{timed[-1][0]}", combo[-1], problem)
    return dataclasses.replace(base, sweep=tuple(axes))


def _axis_length(raw: Any) -> int:
    """Values a raw ``[sweep]`` entry gives (0 if it is not a list or a {num} table)."""
    if isinstance(raw, Mapping):
        num = raw.get("num")
        return num if isinstance(num, int) and not isinstance(num, bool) else 0
    return len(raw) if isinstance(raw, list | tuple) else 0


def _check_grid_size(table: Mapping, source: str, skip: set[str]) -> None:
    """Refuse an axis or a grid beyond ``limits`` before any value is made."""
    lengths = {}
    for name, raw in table.items():
        if name not in skip:
            lengths[name] = max(1, _axis_length(raw))
    for name, n in lengths.items():
        if n > limits.MAX_AXIS_VALUES:
            problem = f"{n} values, over the limit of {limits.MAX_AXIS_VALUES} per axis"
            raise ConfigError(source, f"sweep.{name}", None, problem)
    n_cases = math.prod(lengths.values())
    if n_cases > limits.MAX_CASES:
        sizes = " x ".join(f"{n} {name}" for name, n in lengths.items())
        problem = (
            f"{sizes} = {n_cases:.3g} cases, over the limit of {limits.MAX_CASES:.0e}; "
            "sweep fewer values, or split the study"
        )
        raise ConfigError(source, "sweep", None, problem)


def _read_text(source: str) -> str:
    """The text of a study file: a regular file of at most ``MAX_STUDY_BYTES``, UTF-8."""
    with open(source, "rb") as f:  # (not a directory: EISDIR)
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(source, "", None, "not a regular file (a device, pipe or socket)")
        data = f.read(limits.MAX_STUDY_BYTES + 1)
    if len(data) > limits.MAX_STUDY_BYTES:
        size = limits.format_bytes(max(info.st_size, len(data)))
        limit = limits.format_bytes(limits.MAX_STUDY_BYTES)
        raise ConfigError(source, "", None, f"study file of {size}, over the limit of {limit}")
    return data.decode("utf-8")


def _key_depth(text: str) -> int:
    """The most parts of a dotted key or a table header in TOML ``text`` (roughly: dots
    before a line's ``=``, or inside its header's brackets)."""
    deepest = 0
    for line in text.splitlines():
        line = line.lstrip()
        if line.startswith("["):
            head = line.split("]", 1)[0]
        elif "=" in line and not line.startswith("#"):
            head = line.split("=", 1)[0]
        else:
            continue
        deepest = max(deepest, head.count(".") + 1)
    return deepest


def _with_sample(study: Study, table: Mapping, skip: set[str]) -> Study:
    """``study`` with its ``[sample]`` table (inputs in ``skip``, the overridden ones, left
    out). A sampled input must not also be given in a table or swept; both ends of its range
    are validated as the input itself (the range of every input is an interval).
    """
    sample = without_inputs(parse_sample(table, study.source), skip)
    if sample is None:
        return study
    given = dict(study.given)
    for name in sample.names:
        key = f"sample.{name}"
        for alias in sorted(_aliases([name])):
            if alias in given:
                problem = f"also given as {given[alias]}; sample it or give it, not both"
                raise ConfigError(study.source, key, None, problem)
        for end in ("low", "high"):
            s = next(s for s in sample.inputs if s.name == name)
            _replace(study, {name: getattr(s, end)}, lambda n, k=f"{key}.{end}": k)
        given[name] = key
    return dataclasses.replace(study, sample=sample, given=tuple(given.items()))


def _read(study: str | os.PathLike | Mapping) -> tuple[str, str, Mapping]:
    if isinstance(study, Mapping):
        return "<dict>", repr(dict(study)), study
    if not isinstance(study, str | os.PathLike):
        raise TypeError(f"study must be a path or a dict, not {type(study).__name__}")
    source = str(os.fspath(study))
    try:
        text = _read_text(source)
    except FileNotFoundError:
        raise ConfigError(source, "", None, "study file does not exist") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(source, "", None, f"study file is not UTF-8 text ({exc})") from None
    except OSError as exc:  # a directory, no permission, ...
        raise ConfigError(
            source, "", None, f"cannot read study file: {exc.strerror or exc}"
        ) from None
    if _key_depth(text) > limits.MAX_KEY_DEPTH:
        raise ConfigError(source, "", None, "malformed TOML: nested too deeply")
    try:
        return source, text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", None, f"malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(source, "", None, "malformed TOML: nested too deeply") from None


def load_study(study: str | os.PathLike | Mapping, **overrides: Any) -> Study:
    """Read and validate a study: a TOML file's path, or a dict of the same structure.

    ``overrides`` replace inputs by bare name (any sweepable input, ``output``, ``name``,
    ``store``), validated like the file's own values; overriding a swept input drops that axis
    and says so (a ``SweptInputOverridden`` warning: the result has one dimension fewer).
    Raises ConfigError if the file cannot be read, is not TOML, or any key or value is invalid.
    """
    source, text, data = _read(study)
    base, sweep_table = _build(data, source, text)
    if overrides:
        base = _replace(base, overrides, lambda n: f"overrides.{n}")
    for name in _aliases(overrides) & {str(k) for k in sweep_table}:
        given = ", ".join(f"{k} = {v!r}" for k, v in overrides.items() if k in _aliases({name}))
        message = (
            f"{source}: {given} replaces the axis sweep.{name}: the result has no {name} "
            "dimension (leave it out to keep the sweep)"
        )
        warnings.warn(message, SweptInputOverridden, stacklevel=_first_caller_outside())
    swept = _with_sweep(base, sweep_table, _aliases(overrides))
    return _with_sample(swept, sub_table(data, "sample", source), _aliases(overrides))


def _first_caller_outside() -> int:
    """The ``stacklevel`` (seen from the caller of this function) of the first frame outside
    this package: a warning then names the user's line, whether through ``run`` or not."""
    package = str(Path(__file__).resolve().parents[1])
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


class SweptInputOverridden(UserWarning):
    """An override replaced a swept input: its axis is gone from the study."""


def with_inputs(study: Study, **values: Any) -> Study:
    """A new study with inputs replaced by bare name (as :func:`load_study`'s overrides) and
    re-validated; the replaced inputs leave ``sweep`` (this builds one case of a sweep).
    """
    return _replace(study, values, lambda n: _dotted(n, study.info.scene))


def input_value(study: Study, name: str) -> Any:
    """An input by its bare name (``"alpha"``, ``"T"``, ``"integrator"``, ...).

    ``T`` is the motion or torque phase duration by scene; ``d_over_l`` is computed from
    ``eta_1``.
    """
    if name == "scene":
        return study.info.scene
    if name not in FIELDS and name != "T":
        raise ConfigError(study.source, name, None, "unknown input" + suggest(name, OVERRIDABLE))
    attr, field = _field(name, study.info.scene, study.source)
    value = getattr(getattr(study, attr), field)
    return math.sqrt(8 * value) if name == "d_over_l" else value
