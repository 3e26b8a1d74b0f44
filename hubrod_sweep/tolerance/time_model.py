"""Tolerance mode's time-error model: the error D dt^p of a run with step dt, and its steps.

D comes from one step halving at a small N (the record's ``probing.n_time``): the time
error is that of the low modes, which carry the response, so it barely depends on N. Where
the record says ``measured_order`` and the hub-rod coupling is not weak, the order p is
measured over three halved steps (the exponential method's falls from 4 towards 2.5 there);
where the record says ``measured_order`` at all, the time error of an accepted run at a
high N is measured on that run (at a tight tolerance it is not the low modes' alone).
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.tolerance.error_model import relative_difference
from hubrod_sweep.tolerance.runs import MAX_SUBSTEPS, Run, RunCache

# Lowest order a measured order is taken as.
MIN_ORDER = 2.0
# The order is not measured (the record's is used) where the coupling bound, the rod's
# inertia against the hub's (``RunCache.coupling_bound``), is at most this: it barely falls.
WEAK_COUPLING = 1e-2
# Factor on the step-halving estimate (it extrapolates from a coarser step).
TIME_SAFETY = 2.0
# With a measured order, an accepted run at N >= RECHECK_FROM n_time has its time error
# measured on it: it grows with N beyond the first rungs', and the order there may be
# below the one measured at n_time, so a step the model extrapolated to is measured too.
RECHECK_FROM = 3
# Time error allowed to a first rung, at least: its differences are far larger.
RUNG_TIME_FLOOR = 1e-6


class TimeModel:
    """The time error of one case's runs: order p, D (``d_time``) and its series K.

    Parameters
    ----------
    cache : RunCache
        The case's runs (the probes are made through it, the steps checked by it).
    budget : float
        The time error a final run may have.
    """

    def __init__(self, cache: RunCache, budget: float) -> None:
        self.cache = cache
        self.budget = budget
        method = cache.method
        self.order = method.order
        self.p = method.order
        self.d_time = 0.0  # relative time error = d_time * dt^p ...
        self.k_time = np.zeros(cache.rows.size, dtype=complex)  # ... = dt^p K on the samples
        # (the order falls through the hub-rod coupling: measured only where it is not weak)
        self.measured = method.probing.measured_order and not (
            cache.coupling_bound() <= WEAK_COUPLING
        )
        self._rechecked: set[tuple[int, float]] = set()  # (N, dt) of the runs measured

    def error(self, dt: float) -> float:
        """Estimated relative time error of a run with step dt."""
        return TIME_SAFETY * self.d_time * dt**self.p

    def step(self, n: int, final: bool, first: bool = False) -> float:
        """The step of a run at N = n: stable, its time error within the budget, and the
        sample spacing over a whole number; a first rung (``first``) is allowed
        RUNG_TIME_FLOOR at least."""
        cache = self.cache
        spacing = cache.save_dt if final or cache.stride == 1 else cache.stride * cache.save_dt
        m = cache.stable_substeps(n, spacing)
        budget = max(self.budget, RUNG_TIME_FLOOR) if first else self.budget
        if self.d_time > 0.0:
            dt_ok = (budget / (TIME_SAFETY * self.d_time)) ** (1.0 / self.p)
            m = max(m, math.ceil(spacing / dt_ok * (1.0 - 1e-12)))
        m = min(m, MAX_SUBSTEPS)
        # a limit that is not monotone in the step (the hub coupling's) may refuse a finer
        # step than one it allows: the next finer step it allows, never one it refuses
        if not cache.method.worst_case_checkable:
            while m < MAX_SUBSTEPS and not cache.allows(n, spacing / m, final):
                m += 1
        return spacing / m

    def probes(self, n: int) -> list[Run]:
        """The two time probes at N = n on the ladder's grid: a stable step and its half."""
        spacing = self.cache.stride * self.cache.save_dt
        m = self.cache.stable_substeps(n, spacing)
        return [self.cache.run(n, spacing / k, final=False) for k in (m, 2 * m)]

    def calibrate(self, coarse: Run, fine: Run) -> Run | None:
        """D and K from the time probes ``coarse``, ``fine`` (a halved step); with a
        measured order, p from a third probe at half ``fine``'s step, unless the lowest
        order allowed already lets the study's step through. Returns a failed run, if any."""
        self._fit_pair(coarse, fine)
        if not self.measured:
            return None
        self.p = MIN_ORDER
        self._fit_pair(coarse, fine)
        n, save_dt = coarse.n, self.cache.save_dt
        final_m = self.cache.stable_substeps(n, save_dt)
        if self.step(n, final=True) < save_dt / final_m * (1.0 - 1e-12):
            self.p = self.order
            finer = self.cache.run(n, fine.dt / 2, final=False)
            if finer.failed:
                return finer
            d1 = relative_difference(coarse.tip, fine.tip)
            d2 = relative_difference(fine.tip, finer.tip)
            if math.isfinite(d1) and d1 > 0.0 and math.isfinite(d2) and d2 > 0.0:
                self.p = min(self.p, max(MIN_ORDER, math.log2(d1 / d2)))
            self._fit_pair(fine, finer)
        return None

    def recheck(self, run: Run) -> bool:
        """Measure the time error of an accepted run where it may exceed the model's.

        Where the record measures the order (even if the coupling is weak: at a high N and
        a tight tolerance the time error is not the low modes' alone), a run at
        N >= RECHECK_FROM n_time (each (N, dt) once) is
        rerun at half its step, or where the method's check refuses that step (a light
        hub's coupling can refuse a finer step it lets a coarser one through) at twice it.
        If the time error so seen is more than the model gave, the model is taken from this
        pair, and if the run's time error is then beyond the budget True is returned: the
        run is to be judged again (and the run then accepted, at the step the new model
        asks, is measured in turn).
        """
        key = (run.n, run.dt)
        if (
            not self.cache.method.probing.measured_order
            or key in self._rechecked
            or run.n < RECHECK_FROM * self.cache.method.probing.n_time
        ):
            return False
        self._rechecked.add(key)
        spacing = self.cache.stride * self.cache.save_dt  # (of a rung: final=False)
        within = 2.0 * spacing / run.dt <= MAX_SUBSTEPS * (1.0 + 1e-12)
        if within and self.cache.allows(run.n, run.dt / 2, final=False):
            coarse, fine = run, self.cache.run(run.n, run.dt / 2, final=False)
        elif self.cache.allows(run.n, 2.0 * run.dt, final=False):
            coarse, fine = self.cache.run(run.n, 2.0 * run.dt, final=False), run
        else:
            return False
        if coarse.failed or fine.failed:
            return False
        err = relative_difference(coarse.tip, fine.tip) / (1.0 - 2.0**-self.p)
        if not err > self.d_time * coarse.dt**self.p:
            return False
        self._fit_pair(coarse, fine)
        return self.error(run.dt) > self.budget  # (below it, the run's step still does)

    def _fit_pair(self, coarse: Run, fine: Run) -> None:
        """D and K (time error dt^p K, which the spatial fit takes off every run's tip:
        near the final N the runs' differences are no larger than their time errors) from
        two runs at halved steps, at order p."""
        diff = relative_difference(coarse.tip, fine.tip)
        err = diff / (1.0 - 2.0**-self.p) if math.isfinite(diff) else 0.0
        self.d_time = err / coarse.dt**self.p
        if math.isfinite(diff):
            self.k_time = (coarse.tip - fine.tip) / (coarse.dt**self.p - fine.dt**self.p)
