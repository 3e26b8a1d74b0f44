"""Tolerance mode's spatial-error model of one case: G, H fitted to its runs, and the guard.

The error of the N-mode tip series is E_N(t) = w(N) G(t) + s(N) H(t) (the closed-form
shapes w, s and the least squares are ``error_model``'s). The fit takes one run per N
(``RunCache.ladder``), each less its time error (``TimeModel``), and its estimates are
widened by its misfit. The guard holds a run not far above a run below it to their
difference too (``free_estimate``): at low N the few rungs below can mislead the fit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.tolerance.error_model import (
    ErrorShapes,
    error_shapes,
    fit_model,
    relative_difference,
    space_bounds,
    space_errors,
)
from hubrod_sweep.tolerance.runs import Run, RunCache
from hubrod_sweep.tolerance.time_model import TimeModel

# A fit whose estimate of its largest N moves by a fraction f when any one run below is
# left out widens its estimates by 1 + MISFIT_FACTOR * f.
MISFIT_FACTOR = 1.0
# The guard holds a run at N to the nearest run below it at N_below <= N / MIN_RATIO, if
# N <= reach * N_below, by d / ((N / N_below)^q - 1), d their difference.
MIN_RATIO = 1.5
# (reach, q, required) by scene: with the hub free the error falls more slowly and less
# regularly in N (the tangential modes' mass is M - hub a a^T), so the guard reaches
# further; and there it is required: every run accepted above GUARD_FROM modes is held to
# a run at about half its N (``missing_guard``). The reason is a mass near the clamp: on
# the short clamp segment it has a local mode that the modes resolve only from
# lambda_N beta ~ pi (``resolved_n``). Below that the local mode's phase error is radians,
# its error saturates at its amplitude (far below w(N) G), and a fit on such rungs
# understates the error of every N above; a difference between two unresolved N is then
# taken as the error itself (the error need not fall with N there). Between resolved N it
# falls as w(N) does (about N^-3 for a point mass, the tail of sum phi_i(beta)^2 /
# lambda_i^4), so the difference divided by (N / N_below)^q - 1 with q below 3 bounds it.
FREE_GUARD = {"prescribed": (2.5, 4.0, False), "torque": (4.0, 2.5, True)}
# Runs at this N or below need no guard run (they are the first rungs themselves).
GUARD_FROM = 5


@dataclass(frozen=True)
class Fit:
    """G, H (``gh``) fitted to the runs, the anchor's max |tip| and the fit's misfit."""

    shapes: ErrorShapes
    gh: np.ndarray
    scale: float
    misfit: float

    def errors(self, ns: Sequence[int] | np.ndarray) -> np.ndarray:
        """The estimated spatial error of each N in ``ns``, widened by the misfit."""
        widen = 1.0 + MISFIT_FACTOR * self.misfit
        return space_errors(self.shapes, self.gh, self.scale, ns) * widen

    def bounds(self) -> np.ndarray:
        """A cheap non-increasing bound of every N's error (``space_bounds``), widened."""
        widen = 1.0 + MISFIT_FACTOR * self.misfit
        return space_bounds(self.shapes, self.gh, self.scale) * widen


def case_shapes(scene: str, inputs: dict, n_max: int) -> ErrorShapes:
    """The error shapes of a case up to N = n_max (with a free hub in the torque scene)."""
    alpha = float(inputs["alpha"])
    hub = 0.0
    if scene == "torque":  # delta^2 / J0, J0 the hub's inertia with the rod's
        delta = float(inputs["delta"])
        j0 = float(inputs["eta_h"]) + float(inputs["eta_1"])
        hub = delta**2 / (j0 + delta**2 * (1.0 + alpha))
    return error_shapes(alpha, float(inputs["beta"]), n_max, hub)


def resolved_n(inputs: dict) -> int:
    """The smallest N whose modes resolve the mass's distance from the clamp,
    lambda_N beta >= pi with lambda_N ~ (N - 1/2) pi (0 without a mass)."""
    alpha, beta = float(inputs["alpha"]), float(inputs["beta"])
    if alpha <= 0.0 or beta <= 0.0:
        return 0
    return math.ceil(1.0 / beta + 0.5)


class SpaceModel:
    """The spatial error of one case's runs: the fit of G, H (redone as runs are added or
    the time model changes) and the guard of FREE_GUARD."""

    def __init__(self, cache: RunCache, time: TimeModel, shapes: ErrorShapes) -> None:
        self.cache = cache
        self.time = time
        self.shapes = shapes
        self.reach, self.q_free, self.guard_required = FREE_GUARD[cache.scene]
        self.resolved = resolved_n(cache.inputs) if self.guard_required else 0
        self._fit: tuple[tuple | None, Fit | None] = (None, None)  # (key, fit) of the last

    @property
    def misfit(self) -> float:
        """The misfit of the last fit made (0 before any)."""
        return 0.0 if self._fit[1] is None else self._fit[1].misfit

    def fit(self) -> Fit:
        """The model fitted to the runs so far, one per N, less their time errors."""
        key = (len(self.cache.runs), self.time.p, self.time.d_time)  # (runs only added)
        if self._fit[0] != key:
            rungs = self.cache.ladder()
            gh, misfit, scale = fit_model(
                self.shapes,
                [r.n for r in rungs],
                [r.tip for r in rungs],
                [r.dt**self.time.p for r in rungs],
                self.time.k_time,
            )
            self._fit = (key, Fit(self.shapes, gh, scale, misfit))
        return self._fit[1]

    def guard_below(self, n: int) -> tuple[Run, float] | None:
        """The run the guard holds a run at N = n to and the divisor of their difference,
        (N / N_below)^q - 1; None where the guard does not apply."""
        below = [r for r in self.cache.ladder() if r.n * MIN_RATIO <= n]
        if not below or n > self.reach * below[-1].n:
            return None
        if below[-1].n < self.resolved:  # the error need not fall between unresolved N
            return below[-1], 1.0
        return below[-1], (n / below[-1].n) ** self.q_free - 1.0

    def missing_guard(self, n: int) -> int | None:
        """The N of the rung a run at N = n still needs below it where the scene requires
        the guard (half its N), or None if it has one or needs none."""
        if not self.guard_required or n <= GUARD_FROM or self.guard_below(n) is not None:
            return None
        return n // 2

    def guard_target(self, run: Run, aim: float) -> int:
        """The N the guard's estimate of ``run`` points to for an error of ``aim``: past
        twice the resolved N where the run is held to an unresolved one (the next run's
        guard is then resolved), else by the error's fall (N_below / N)^q."""
        guard = self.guard_below(run.n)
        free = self.free_estimate(run)
        if guard is None or free <= aim:
            return run.n
        if guard[0].n < self.resolved:
            return max(run.n + 1, 2 * self.resolved)
        return max(run.n + 1, math.ceil(run.n * (free / aim) ** (1.0 / self.q_free)))

    def free_estimate(self, run: Run) -> float:
        """The guard's estimate of a run's error: its scaled difference to the run below."""
        guard = self.guard_below(run.n)
        if guard is None:
            return 0.0
        below, divisor = guard
        return relative_difference(below.tip, run.tip) / divisor

    def predicted_free(self, fit: Fit, n: int) -> float:
        """The guard a run at N = n would get, as ``fit`` has the difference to the run
        below, max |E_below - E_n| (not widened by the misfit: the guard is not)."""
        guard = self.guard_below(n)
        if guard is None or fit.scale <= 0.0:
            return 0.0
        b, divisor = guard[0].n, guard[1]
        w, s = self.shapes.w, self.shapes.s
        diff = (w[b] - w[n]) * fit.gh[0] + (s[b] - s[n]) * fit.gh[1]
        return float(np.abs(diff).max()) / fit.scale / divisor

    def guard_shortfall(self, fit: Fit, guarded: list[tuple[Run, float]]) -> float:
        """How many times its prediction the guard of each (run, its guard) came out, at
        least 1: the factor the next N's aim puts on the prediction."""
        scale = 1.0
        for r, free in guarded:
            predicted = self.predicted_free(fit, r.n)
            if predicted > 0.0:
                scale = max(scale, free / predicted)
        return scale
