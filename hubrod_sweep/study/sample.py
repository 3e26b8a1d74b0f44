"""The ``[sample]`` table: a sampled design over some inputs, and its points.

A sample is one ``case`` axis whose values are records of inputs: ``n`` points (``n (d + 2)``
for ``saltelli``) drawn in the box ``low <= x <= high`` of the ``d`` sampled inputs by
``scipy.stats.qmc``, each input on a linear or a logarithmic scale. ``[sweep]`` axes cross it.

The ``saltelli`` design is the one the Sobol indices of ``analysis.sensitivity`` read: a Sobol
base of ``2 d`` columns gives the matrices A (its first ``d`` columns) and B (the last ``d``);
``AB_i`` is A with column ``i`` taken from B. Cases are in the standard order (the one SALib
uses without second-order indices): for each base point ``j`` the ``d + 2`` rows A_j, AB_1j,
..., AB_dj, B_j (``SALTELLI_LAYOUT``).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.study.vocabulary import (
    SPECS,
    TIME_KEYS,
    ConfigError,
    check_keys,
    coerce,
    suggest,
)

CASE_AXIS = "case"  # the axis (and dimension) of the sampled points
DESIGNS = ("sobol", "halton", "lhs", "random", "saltelli")
# Designs whose n must be a power of two (the balance properties of a Sobol sequence).
POWER_OF_TWO = ("sobol", "saltelli")
SCALES = ("linear", "log")
# Keys of [sample] that are not inputs.
SAMPLE_KEYS = ("design", "n", "seed")
RANGE_KEYS = ("low", "high", "scale")
# Inputs that can be sampled: the real-valued inputs of a case; not the time grid (it fixes
# the arrays' shapes), target_error, or d_over_l (sample eta_1).
SAMPLEABLE: tuple[str, ...] = tuple(
    name
    for name, (kind, *_) in SPECS.items()
    if kind == "float" and name not in (*TIME_KEYS, "target_error", "d_over_l")
)
SALTELLI_LAYOUT = (
    "saltelli order: for each base point j (0 <= j < sample_n) the cases "
    "j (d + 2) + 0: A_j, j (d + 2) + i for 1 <= i <= d: AB_i,j (A_j with input i from B_j), "
    "j (d + 2) + d + 1: B_j; d inputs in the order of sampled_inputs"
)


@dataclass(frozen=True)
class SampledInput:
    """One sampled input: its range and scale."""

    name: str
    low: float
    high: float
    scale: str = "linear"


@dataclass(frozen=True)
class Sample:
    """A validated ``[sample]`` table: the design, its size and seed, the sampled inputs."""

    design: str
    n: int
    seed: int
    inputs: tuple[SampledInput, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """Sampled input names, in file order."""
        return tuple(s.name for s in self.inputs)

    @property
    def n_cases(self) -> int:
        """Number of points: ``n``, or ``n (d + 2)`` for the saltelli design."""
        d = len(self.inputs)
        return self.n * (d + 2) if self.design == "saltelli" else self.n


def _nearest_power_of_two(n: int) -> int:
    low = 1 << (n.bit_length() - 1)
    return low if n - low <= 2 * low - n else 2 * low


def _integer(raw: object, source: str, key: str, least: int) -> int:
    if isinstance(raw, bool) or not isinstance(raw, numbers.Integral) or raw < least:
        raise ConfigError(source, key, raw, f"must be an integer >= {least}")
    return int(raw)


def _sampled_input(name: str, raw: object, source: str) -> SampledInput:
    key = f"sample.{name}"
    if name not in SAMPLEABLE:
        problem = "cannot be sampled (sample a real-valued input" + suggest(name, SAMPLEABLE) + ")"
        raise ConfigError(source, key, None, problem)
    if not isinstance(raw, Mapping):
        raise ConfigError(source, key, raw, "must be a table { low, high [, scale] }")
    check_keys(raw, RANGE_KEYS, key + ".", source)
    for k in ("low", "high"):
        if k not in raw:
            raise ConfigError(source, f"{key}.{k}", None, "required key is missing")
    low = coerce(name, raw["low"], source, f"{key}.low")
    high = coerce(name, raw["high"], source, f"{key}.high")
    if low >= high:
        raise ConfigError(source, f"{key}.high", high, f"must be > low = {low!r}")
    scale = raw.get("scale", "linear")
    if scale not in SCALES:
        problem = f"unknown scale; valid: {', '.join(map(repr, SCALES))}"
        raise ConfigError(source, f"{key}.scale", scale, problem)
    if scale == "log" and low <= 0:
        raise ConfigError(source, f"{key}.low", low, "must be > 0 with scale = 'log'")
    return SampledInput(name, low, high, scale)


def parse_sample(table: Mapping, source: str) -> Sample | None:
    """The validated ``[sample]`` table, or None if it is empty.

    Each input's ``low`` and ``high`` are checked as the input itself is (so every point in
    between is valid too: every input's valid range is an interval).
    """
    if not table:
        return None
    if "design" not in table:
        raise ConfigError(source, "sample.design", None, "required key is missing")
    design = table["design"]
    if design not in DESIGNS:
        problem = f"unknown design; valid: {', '.join(map(repr, DESIGNS))}"
        raise ConfigError(source, "sample.design", design, problem)
    if "n" not in table:
        raise ConfigError(source, "sample.n", None, "required key is missing")
    n = _integer(table["n"], source, "sample.n", 1)
    if design in POWER_OF_TWO and n & (n - 1):
        nearest = _nearest_power_of_two(n)
        problem = f"must be a power of two for design {design!r} (nearest: {nearest})"
        raise ConfigError(source, "sample.n", n, problem)
    seed = _integer(table.get("seed", 0), source, "sample.seed", 0)
    inputs = tuple(
        _sampled_input(str(k), v, source) for k, v in table.items() if k not in SAMPLE_KEYS
    )
    if not inputs:
        raise ConfigError(source, "sample", None, "no input to sample; give name = { low, high }")
    return Sample(design, n, seed, inputs)


def unit_points(sample: Sample) -> np.ndarray:
    """The design's points in the unit cube, shape (n_cases, d), cases in sample order."""
    from scipy.stats import qmc  # (late: loading and refusing a study stay quick)

    d = len(sample.inputs)
    if sample.design == "saltelli":
        base = qmc.Sobol(2 * d, scramble=True, seed=sample.seed).random_base2(
            int(math.log2(sample.n))
        )
        a, b = base[:, :d], base[:, d:]
        blocks = [a]
        for i in range(d):
            ab = a.copy()
            ab[:, i] = b[:, i]
            blocks.append(ab)
        blocks.append(b)
        return np.stack(blocks, axis=1).reshape(sample.n_cases, d)
    if sample.design == "sobol":
        engine = qmc.Sobol(d, scramble=True, seed=sample.seed)
        return engine.random_base2(int(math.log2(sample.n)))
    if sample.design == "halton":
        return qmc.Halton(d, scramble=True, seed=sample.seed).random(sample.n)
    if sample.design == "lhs":
        return qmc.LatinHypercube(d, seed=sample.seed).random(sample.n)
    return np.random.default_rng(sample.seed).random((sample.n, d))


def sample_points(sample: Sample) -> np.ndarray:
    """The design's points in the inputs' units, shape (n_cases, d), within [low, high]."""
    unit = unit_points(sample)
    out = np.empty_like(unit)
    for k, s in enumerate(sample.inputs):
        if s.scale == "log":
            lo, hi = math.log(s.low), math.log(s.high)
            out[:, k] = np.exp(lo + unit[:, k] * (hi - lo))
        else:
            out[:, k] = s.low + unit[:, k] * (s.high - s.low)
        np.clip(out[:, k], s.low, s.high, out=out[:, k])
    return out


def without_inputs(sample: Sample | None, names: Iterable[str]) -> Sample | None:
    """``sample`` without the inputs ``names`` (given another way); None if none is left."""
    if sample is None:
        return None
    kept = tuple(s for s in sample.inputs if s.name not in set(names))
    if len(kept) == len(sample.inputs):
        return sample
    return dataclasses.replace(sample, inputs=kept) if kept else None
