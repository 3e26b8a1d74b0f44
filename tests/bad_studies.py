"""A generator of bad study files: wrong types, ranges, sizes, nesting, encodings, keys.

``bad_studies()`` returns a few hundred (name, file bytes) pairs, the same on every call
(a seeded generator), each of which the command line must refuse with exit status 2 and
one line (``tests/test_fuzz.py``). Every entry is a mutation of ``GOOD``, a valid
one-case study, that is invalid whatever the rest of the file says.

    python tests/bad_studies.py DIR   # writes them to DIR, to try by hand
"""

from __future__ import annotations

import json
import math
import random
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hubrod_sweep.study import limits

GOOD: dict[str, dict[str, Any]] = {
    "study": {"name": "fuzz", "scene": "prescribed", "store": "summary"},
    "system": {"alpha": 0.1, "beta": 1.0, "delta": 0.1, "N": 2},
    "motion": {"gamma0": 0.2, "T": 15.0},
    "time": {"t_end": 2.0, "dt": 0.01, "save_dt": 0.05, "integrator": "rk4"},
}
NUMBERS = [(s, k) for s, t in GOOD.items() for k, v in t.items() if isinstance(v, int | float)]
STRINGS = [("study", "name"), ("study", "scene"), ("study", "store"), ("time", "integrator")]
FLOATS = [(s, k) for s, k in NUMBERS if isinstance(GOOD[s][k], float)]


class Raw(str):
    """TOML text written as is (a date, a bare word)."""


# Values of the wrong type for a number, and for a string.
NOT_A_NUMBER = ['"0.1"', "true", [0.1], {"a": 1}, Raw("1979-05-27T07:32:00Z")]
NOT_A_STRING = [1, 2.5, True, ["rk4"], {"a": "b"}]
OUT_OF_RANGE = [
    ("system", "alpha", -1.0), ("system", "beta", 1.5), ("system", "beta", -0.1),
    ("system", "delta", -0.5), ("system", "N", 0), ("system", "N", 201), ("system", "N", 2.5),
    ("system", "N", -3), ("motion", "T", 0.0), ("motion", "T", -3.0), ("time", "t_end", 0.0),
    ("time", "t_end", -1.0), ("time", "dt", 0.0), ("time", "dt", -0.01),
    ("time", "save_dt", 0.0), ("time", "save_dt", 0.055), ("time", "save_dt", 5.0),
    ("time", "target_error", 0.0), ("time", "target_error", 0.5), ("time", "substep", 1),
    ("study", "scene", "spin"), ("study", "store", "all"), ("study", "model", "fem"),
    ("study", "model", "exact"), ("time", "integrator", "euler"), ("study", "name", ""),
    ("study", "name", "a b"), ("study", "name", "../x"), ("study", "name", "."),
    ("study", "name", "x" * (limits.MAX_NAME_LENGTH + 1)), ("study", "name", "é"),
    ("study", "shortcuts", "yes"), ("study", "output", ""), ("system", "N", 40),
    ("system", "N", 10**30),
]  # fmt: skip
# Sizes beyond ``study.limits``: (section, key, value) changes of GOOD, or a [sweep] table.
TOO_LARGE = [
    {"time": {"dt": 1e-9}},
    {"time": {"t_end": 1e300}},
    {"time": {"t_end": 1e9, "integrator": "newmark"}, "study": {"store": "full"}},
    {"time": {"t_end": 1e7, "dt": 0.05, "integrator": "newmark"}},
    {"sweep": {"alpha": {"start": 0.0, "stop": 1.0, "num": 10**9}}},
    {"sweep": {k: {"start": 0.0, "stop": 1.0, "num": 1000} for k in ("alpha", "beta", "delta")}},
    {"sweep": {"alpha": {"start": 0.0, "stop": 1.0, "num": limits.MAX_AXIS_VALUES + 1}}},
    {"sweep": {"gamma0": [round(0.001 * k, 3) for k in range(limits.MAX_AXIS_VALUES + 1)]}},
    {"study": {"scene": "modes"}, "modes": {"count": 10**9}, "time": None, "motion": None},
    {"study": {"scene": "modes"}, "modes": {"count": 0}, "time": None, "motion": None},
]
UNKNOWN = [
    {"sytem": {"alpha": 0.1}}, {"Time": {"dt": 0.01}}, {"sweeps": {"alpha": [0.1]}},
    {"system": {"alpah": 0.1}}, {"system": {"bta": 1.0}}, {"system": {"n": 2}},
    {"time": {"t_ned": 2.0}}, {"time": {"metod": "rk4"}}, {"study": {"nmae": "x"}},
    {"time": {"N": 2}}, {"system": {"dt": 0.01}}, {"modes": {"gamma0": 0.2}},
    {"sweep": {"alpah": [0.1, 0.2]}}, {"sweep": {"E0": [1.0, 2.0]}},
    {"sweep": {"count": [1, 2]}}, {"sweep": {"store": ["full"]}},
    {"system": {"physical": {"m": 1.0}}}, {"system": {"physical": 3}},
    {"system": {"physical": {"m": 1.0, "L": 1.0, "d": 0.01, "E": 2e11, "rho": 7800.0,
                             "r0": 0.1, "J_H": 1.0}}},
    {"motion": {"physical": {"omega": 1.0}}}, {"time": {"target_error": 1e-3}},
    {"system": {"d_over_l": 0.01, "eta_1": 0.1}, "study": {"scene": "torque"}, "motion": None},
]  # fmt: skip
BAD_SWEEPS = [
    {"alpha": []}, {"alpha": [0.1, 0.1]}, {"alpha": "0.1"}, {"alpha": 0.1},
    {"alpha": {"start": 0.0, "stop": 1.0}}, {"alpha": {"start": 0.0, "stop": 1.0, "num": 0}},
    {"alpha": {"start": 0.0, "stop": 1.0, "num": 2.5}},
    {"alpha": {"start": 0.0, "stop": 1.0, "num": True}},
    {"alpha": {"start": 0.0, "stop": 1.0, "num": -3}},
    {"alpha": {"start": 0.0, "stop": 1.0, "num": 3, "step": 1}},
    {"alpha": {"start": "a", "stop": 1.0, "num": 3}}, {"beta": [0.5, "x"]},
    {"beta": [0.5, 1.5]}, {"N": {"start": 1, "stop": 2, "num": 3}}, {"N": [2, 2.5]},
    {"integrator": {"start": 0, "stop": 1, "num": 2}}, {"integrator": ["rk4", "euler"]},
    {"dt": [0.01, 0.03]}, {"save_dt": [0.05, 0.055]}, {"dt": [0.01, 0.0]},
    {"alpha": [[0.1]]}, {"alpha": [{"a": 1}]}, {"model": ["galerkin", "exact"]},
    {"eta_1": [0.1], "d_over_l": [0.1]}, {"alpha": [math.nan]}, {"T": [math.inf]},
]  # fmt: skip


def _value(v: Any) -> str:
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def toml(data: dict[str, dict[str, Any]]) -> str:
    """A study dict as TOML text (sections of scalars, lists and inline tables)."""
    lines = []
    for section, table in data.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def changed(changes: dict[str, dict[str, Any] | None]) -> dict[str, dict[str, Any]]:
    """GOOD with sections updated by ``changes`` (None drops a section)."""
    data = {s: dict(t) for s, t in GOOD.items()}
    for section, table in changes.items():
        if table is None:
            data.pop(section, None)
        else:
            data.setdefault(section, {}).update(table)
    return data


def _changes() -> Iterator[tuple[str, dict]]:
    """(name, changes of GOOD) of each single mutation."""
    for section, key in NUMBERS:
        for k, v in enumerate(NOT_A_NUMBER):
            yield f"type-{key}-{k}", {section: {key: Raw(v) if isinstance(v, str) else v}}
    for section, key in STRINGS:
        for k, v in enumerate(NOT_A_STRING):
            yield f"type-{key}-{k}", {section: {key: v}}
    for k, (section, key, v) in enumerate(OUT_OF_RANGE):
        yield f"range-{key}-{k}", {section: {key: v}}
    for section, key in FLOATS:
        for v in (math.nan, math.inf, -math.inf):
            yield f"nonfinite-{key}-{v}", {section: {key: v}}
    for k, change in enumerate(TOO_LARGE):
        yield f"size-{k}", change
    for k, change in enumerate(UNKNOWN):
        yield f"unknown-{k}", change
    for k, sweep in enumerate(BAD_SWEEPS):
        yield f"sweep-{k}", {"sweep": sweep}


def _keys(change: dict) -> set[tuple[str, str]]:
    return {(s, k) for s, t in change.items() if t is not None for k in t}


def _pairs(rng: random.Random, count: int) -> Iterator[tuple[str, dict]]:
    """Two single mutations at once, of different keys and keeping every section."""
    single = [(n, c) for n, c in _changes() if None not in c.values() and "sweep" not in c]
    made = 0
    while made < count:
        (a, one), (b, two) = rng.sample(single, 2)
        if _keys(one) & _keys(two):
            continue
        merged = {s: {**one.get(s, {}), **two.get(s, {})} for s in {*one, *two}}
        yield f"pair-{made}-{a}+{b}", merged
        made += 1


def _nested(depth: int, kind: str) -> str:
    if kind == "array":
        return "a = " + "[" * depth + "]" * depth + "\n"
    if kind == "table":
        return "a = " + "{ b = " * depth + "1" + " }" * depth + "\n"
    return "[" + ".".join(["a"] * depth) + "]\n"


def _raw_cases(rng: random.Random) -> Iterator[tuple[str, bytes]]:
    good = toml(GOOD)
    for depth in (10, 1000, 100_000):
        for kind in ("array", "table", "header"):
            yield f"nested-{kind}-{depth}", (good + _nested(depth, kind)).encode()
    yield "dotted-key", (good + ".".join(["a"] * 100_000) + " = 1\n").encode()
    yield "nested-alpha", good.replace("alpha = 0.1", "alpha = " + "[" * 50 + "]" * 50).encode()
    yield "too-big", (good + "#" * limits.MAX_STUDY_BYTES + "\n").encode()
    yield "utf16", good.encode("utf-16")
    yield "latin1", good.replace('"fuzz"', '"caf\u00e9"').encode("latin-1")
    yield "nul", good.replace("[time]", "[time]\0").encode()
    yield "empty", b""
    yield "bare-word", good.replace('"rk4"', "rk4").encode()
    yield "duplicate-key", (good + "[system]\nalpha = 0.2\n").encode()
    yield "duplicate-table", good.replace("[time]", "[system]\n[time]").encode()
    for k in range(10):
        yield f"binary-{k}", rng.randbytes(rng.randrange(1, 400))
    end = good.index('scene = "prescribed"') + len('scene = "prescribed')
    for k, cut in enumerate(sorted(rng.sample(range(1, end), 12))):
        yield f"cut-{k}", good[:cut].encode()
    for k in range(12):  # random printable garbage spliced into the file
        at = rng.randrange(len(good))
        junk = "".join(rng.choice("[]{}=\"'#,.\n") for _ in range(rng.randrange(1, 8)))
        text = good[:at] + junk + good[at:]
        yield f"splice-{k}", (text + "\n[[study]]\n").encode()  # (an array of tables: bad)


def bad_studies(seed: int = 24, pairs: int = 60) -> list[tuple[str, bytes]]:
    """Every bad study: (a name, the file's bytes); ``pairs`` of them combine two
    mutations."""
    rng = random.Random(seed)
    changes = [*_changes(), *_pairs(rng, pairs)]
    cases = [(name, toml(changed(change)).encode()) for name, change in changes]
    cases.append(("missing-name", b'[study]\nscene = "prescribed"\n'))
    cases.append(("missing-scene", b'[study]\nname = "fuzz"\n'))
    return cases + list(_raw_cases(rng))


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, data in bad_studies():
        (out / f"{name}.toml").write_bytes(data)
    print(f"{len(bad_studies())} bad studies in {out}")
