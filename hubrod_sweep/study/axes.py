"""One axis of the ``[sweep]`` table: its values from a list or a {start, stop, num} table."""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from hubrod_sweep.study.vocabulary import SPECS, ConfigError, check_keys, coerce


def axis_values(name: str, raw: Any, source: str, key: str) -> list[Any]:
    """The values of one ``[sweep]`` axis: a list, or a table {start, stop, num}.

    Each value is checked as the input itself would be; duplicates are refused.
    """
    kind = SPECS[name][0]
    if isinstance(raw, Mapping):
        if kind == "str":
            raise ConfigError(source, key, dict(raw), "give a list of values for this input")
        check_keys(raw, ("start", "stop", "num"), key + ".", source)
        for k in ("start", "stop", "num"):
            if k not in raw:
                raise ConfigError(source, f"{key}.{k}", None, "required key is missing")
        # any finite number (the values themselves are checked below)
        ends = [coerce("gamma0", raw[k], source, f"{key}.{k}") for k in ("start", "stop")]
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
    out = [coerce(name, v, source, key) for v in values]
    seen: set[Any] = set()
    for v in out:
        if v in seen:
            raise ConfigError(source, key, v, "duplicate value in the sweep axis")
        seen.add(v)
    return out
