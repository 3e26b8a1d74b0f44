"""Tolerance mode's fast runs of the exponential method (for ``tolerance.runs.RunCache``).

The rod's kernel inputs are prepared once per N (``exponential.prepare``) and each time
grid made once; a rung on the ladder's coarser grid keeps its tips only. The step is
checked as a study's case checks it, unless the hub-rod coupling is weak enough for the
step to be stable at any N (``exponential.stable_at_any_n``). Bit for bit what a study
with the same N and dt computes: the same preparation and kernel.
"""

from __future__ import annotations

import math
from typing import Any

from hubrod_sweep.methods import exponential
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.scenes import common


class Ladder:
    """The exponential method's runs of one case; ``ladder`` is the case's ``RunCache``.

    Its runs are returned, not kept: the cache keeps them.
    """

    def __init__(self, ladder: Any) -> None:
        self.ladder = ladder
        self.prepared: dict[int, exponential.Prepared] = {}  # by N
        self.grids: dict[tuple[float, float], common.TimeGrid] = {}  # (spacing, dt) -> grid
        self.any_n: dict[float, bool] = {}  # dt -> whether every N's step check passes
        self._coupling: float | None = None  # (``coupling_bound``, once computed)

    def run(self, n: int, dt: float, spacing: float, final: bool):
        """A run of the case: a rung (tips only) or a final run with every output."""
        lad = self.ladder
        if lad.models.kind != "galerkin":
            return None
        prep, grid = self.grid(n, spacing, dt)
        if final:
            return lad.as_run(n, dt, spacing, exponential.run_outputs(prep, grid, dt), final)
        samples, _, status = exponential.solve(prep, grid, dt)
        tip = samples[:, 0] + 1j * samples[:, 1]
        return lad.new_run(n, dt, spacing, {"status": status}, tip, final=False, returnable=False)

    def grid(self, n: int, spacing: float, dt: float):
        """The prepared rod of N = n and the checked time grid of a run (raises
        ``StabilityError``); both are made once and reused."""
        lad = self.ladder
        if n not in self.prepared:
            self.prepared[n] = exponential.prepare(lad.inputs, lad.models.get(n))
        t_end = float(lad.inputs["t_end"])
        if (spacing, dt) not in self.grids:
            self.grids[spacing, dt] = common.time_grid(
                t_end, spacing, dt, (float(lad.inputs["T"]),)
            )
        prep = self.prepared[n]
        grid = self.grids[spacing, dt]
        if not self._stable_at_any_n(dt):
            exponential.checked_grid(prep, t_end, spacing, dt, grid)
        return prep, grid

    def allows(self, n: int, spacing: float, dt: float) -> bool:
        """Whether a run at N = n, step dt on samples ``spacing`` apart passes the check."""
        try:
            self.grid(n, spacing, dt)
        except StabilityError:
            return False
        return True

    def stable_substeps(self, n: int, spacing: float, most: int) -> int:
        """Smallest m = 2^k (at most ``most``) for which spacing / m passes the check."""
        # the coupling's limit is rarely met (a light hub): the first m is nearly always it
        if self._stable_at_any_n(spacing):  # (the usual case: no modes needed)
            return 1
        m = 1
        while m < most:
            try:
                self.grid(n, spacing, spacing / m)
                return m
            except StabilityError:
                m *= 2
        return most

    def _stable_at_any_n(self, dt: float) -> bool:
        """``exponential.stable_at_any_n`` for a run of this case with step dt."""
        if dt not in self.any_n:
            self.any_n[dt] = self._bound_clears(dt)
        return self.any_n[dt]

    def _bound_clears(self, dt: float) -> bool:
        bound = self.coupling_bound()
        if not math.isfinite(bound):
            return False
        inputs = self.ladder.inputs
        eta = float(inputs["eta_h"]) + float(inputs["eta_1"])
        n_steps = math.ceil(float(inputs["t_end"]) / dt) + 2  # (at least the grid's)
        e0, t_pulse = float(inputs["E0"]), float(inputs["T"])
        return exponential.stable_at_any_n(dt, n_steps, e0, t_pulse, eta, bound)

    def coupling_bound(self) -> float:
        """``exponential.coupling_bound`` of the case (inf where it does not hold: not a
        Galerkin rod, or no hub inertia)."""
        if self._coupling is None:
            lad = self.ladder
            eta = float(lad.inputs["eta_h"]) + float(lad.inputs["eta_1"])
            if lad.models.kind != "galerkin" or not eta > 0.0:
                self._coupling = math.inf
            else:
                m_t = lad.models.get(2).m_t
                self._coupling = exponential.coupling_bound(float(lad.inputs["delta"]), eta, m_t)
        return self._coupling
