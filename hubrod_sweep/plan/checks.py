"""Checks of a whole grid before anything runs: inputs that cannot run together.

Liu's massless-rod model needs a mass; a time step beyond its method's limit in any case
is refused with the case named.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hubrod_sweep import columns
from hubrod_sweep.columns import CaseTable
from hubrod_sweep.methods import case as methods
from hubrod_sweep.methods import registry
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.scenes import SCENES
from hubrod_sweep.study.load import ConfigError, Study

# (A grid here is a ``plan.grid.Grid``, which calls these checks: not imported, no cycle.)
Grid = Any

# Combinations whose step bounds are computed at once (``_steps_clear``): bounds memory.
BOUND_BLOCK = 1 << 16
# Inputs a step check (``methods.check_step``) reads.
STABILITY_KEYS = (
    "model", "alpha", "beta", "N", "dt", "integrator", "substep",
    "gamma0", "E0", "T", "eta_h", "eta_1", "delta",
)  # fmt: skip


def _values_of(grid: Grid, name: str) -> tuple:
    """Every value ``name`` takes in the grid."""
    for updates in grid.updates:
        if any(name in upd for upd in updates):
            return tuple(upd.get(name, grid.base[name]) for upd in updates)
    return (grid.base[name],)


def _check_liu(study: Study, grid: Grid) -> None:
    if "liu" in _values_of(grid, "model") and min(_values_of(grid, "alpha")) <= 0.0:
        key = "sweep.alpha" if "alpha" in grid.names else "system.alpha"
        problem = "Liu's massless-rod model (study.model = 'liu') needs alpha > 0"
        raise ConfigError(study.source, key, min(_values_of(grid, "alpha")), problem)


def _worst_case(grid: Grid, method: str) -> dict[str, Any] | None:
    """Inputs whose stability implies every case's, or None if there is no such bound.

    Adding mass only lowers the rod's frequencies (M >= I), so alpha = 0 bounds the Galerkin
    model from above; the rate grows with N, |gamma0|, |E0| T and falls with eta_h + eta_1.
    """
    models = set(_values_of(grid, "model"))
    if len(models) != 1:
        return None
    worst = dict(grid.base)
    worst["alpha"] = 0.0 if models == {"galerkin"} else min(_values_of(grid, "alpha"))
    worst["integrator"] = method
    worst["substep"] = all(_values_of(grid, "substep"))
    for name, pick in (("N", max), ("dt", max), ("T", max), ("eta_h", min), ("eta_1", min)):
        if name in worst:
            worst[name] = pick(_values_of(grid, name))
    for name in ("gamma0", "E0"):
        if name in worst:
            worst[name] = max(_values_of(grid, name), key=abs)
    if "delta" in worst and grid.scene == "torque":
        worst["delta"] = 0.0
    return worst


def preflight(study: Study, grid: Grid) -> None:
    """Check every case's time step against its method's limit before anything runs
    (``methods.check_step``: RK4's stability limit, the exponential method's coupling).

    Where the one method's limit is monotone in the inputs (``worst_case_checkable``),
    one check of a worst case (:func:`_worst_case`) usually covers the grid; otherwise
    each distinct combination of the inputs the check reads is checked. Raises ConfigError
    naming the input, the limit and the case.
    """
    if not SCENES[grid.scene].time_stepped:
        return
    limited = [registry.get(m) for m in set(_values_of(grid, "integrator"))]
    limited = [m for m in limited if m.step_limit]
    if not limited:
        return
    worst = None
    if len(limited) == 1 and limited[0].worst_case_checkable:
        worst = _worst_case(grid, limited[0].name)
    if worst is not None:
        try:
            methods.check_step(grid.scene, worst)
            return
        except StabilityError:
            pass
    axes = [
        k
        for k, updates in enumerate(grid.updates)
        if any(key in upd for upd in updates for key in STABILITY_KEYS)
    ]
    sizes = [len(grid.axes[k][1]) for k in axes]
    clear = _steps_clear(grid, axes, sizes)
    for flat in np.flatnonzero(~clear).tolist():
        combo = tuple(int(j) for j in np.unravel_index(flat, sizes)) if sizes else ()
        inputs = dict(grid.base)
        for k, j in zip(axes, combo, strict=True):
            inputs.update(grid.updates[k][j])
        try:
            methods.check_step(grid.scene, inputs)
        except StabilityError as exc:
            case = ", ".join(
                f"{grid.axes[k][0]} = {grid.axes[k][1][j]!r}"
                for k, j in zip(axes, combo, strict=True)
            )
            problem = exc.problem + (f" (in the case {case})" if case else "")
            raise ConfigError(study.source, exc.key, exc.value, problem) from None


def _steps_clear(grid: Grid, axes: list[int], sizes: list[int]) -> np.ndarray:
    """For each combination of the ``axes`` values (C order), whether its step surely
    passes, by the methods' bounds for many cases at once (``steps_clear``, if a method's
    module has one), BOUND_BLOCK combinations at a time; the others are checked one by one."""
    total = math.prod(sizes)
    clear = np.zeros(total, dtype=bool)
    updates = tuple(grid.updates[k] for k in axes)
    for start in range(0, total, BOUND_BLOCK):
        flat = np.arange(start, min(total, start + BOUND_BLOCK))
        index = np.unravel_index(flat, sizes) if sizes else ()
        positions = np.array(index, dtype=np.int64).reshape(len(sizes), flat.size)
        cases = CaseTable(dict(grid.base), updates, positions).columns()
        integrators = np.asarray(cases["integrator"])
        for name in np.unique(integrators).tolist():
            bound = getattr(registry.get(name).code(), "steps_clear", None)
            if bound is not None:
                rows = np.flatnonzero(integrators == name)
                clear[flat[rows]] = bound(grid.scene, columns.take(cases, rows))
    return clear


def check_grid(study: Study, grid: Grid) -> None:
    """Refuse a grid some case of which cannot run (ConfigError naming it)."""
    _check_liu(study, grid)
    preflight(study, grid)
