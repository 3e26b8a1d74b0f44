"""Tolerance mode: the engine chooses N and dt itself to meet a target relative tip error.

With ``[time] target_error = tol`` a case of a time-stepped scene runs at the number of modes N
and the step dt chosen here, and records the choice (``N_chosen``, ``dt_chosen``) and its
estimate of the error reached (``error_estimate``). The error is the benchmarks': the
largest |tip - tip_ref| over the stored samples over the largest |tip_ref|, with
tip = tip_v + i tip_w and tip_ref converged in N and dt. It is estimated a posteriori from
a few cheap runs of the case itself, by three parts joined here:

- the run cache (``runs.RunCache``): every run of the case, made once, on the study's
  sample grid (*final*: its outputs can be returned) or, for the ladder's rungs where a
  run's cost is in its samples, on a coarser grid.
- the time model (``time_model.TimeModel``): the error D dt^p of the method's order p,
  D from one step halving at a small N (the time error is that of the low modes, which
  carry the response). Every step is stable and the sample spacing over a whole number,
  so the recorded choice reruns as an ordinary study.
- the space model (``space_model.SpaceModel``): the Galerkin error of N modes,
  E_N(t) = w(N) G(t) + s(N) H(t). w(N), the relative error of the first natural
  frequency, and s(N), the tail beyond mode N of the static tip compliance, are closed
  forms of the model (``error_model``) that carry the irregular, beta-dependent way the
  error falls with N (plateaus, lucky N), which a power law does not. G, H are fitted by
  least squares to the runs' differences; the error of any N is then max_t |w G + s H|
  (|s| by its envelope, so that a zero crossing of the tail is no lucky N), widened by
  the fit's misfit. A run not far above a run below it is also held to their difference
  (the guard): at low N the few rungs below can mislead the fit. With the hub free every
  accepted run is held so (a run at half its N is made if need be), and the guard also
  aims the next N: a mass near the clamp is resolved only from lambda_N beta ~ pi, and
  rungs below that mislead any fit.

The choice: the time probes and the first rungs (``first_runs``), then a loop: fit G, H;
if a final run's estimated space + time error is at most ACCEPT times the tolerance,
return the one estimated most accurate (its time error measured once more where the
method's order is measured); else run the smallest N estimated within AIM times the
tolerance, also by the guard where the record's ``predict_span`` lets the aim go past the
model's N (a run's cost barely growing with N). How a method is probed comes from its
record (``registry.Method.probing``), never from its name.

A case that fails (status 1-3) is returned as it is, with a NaN estimate; one needing more
than its method's ``n_cap`` modes is returned at that N with its (too large) estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.methods import registry
from hubrod_sweep.model import rod
from hubrod_sweep.tolerance.first_runs import N_FIRST, first_runs
from hubrod_sweep.tolerance.runs import Run, RunCache
from hubrod_sweep.tolerance.space_model import Fit, SpaceModel, case_shapes
from hubrod_sweep.tolerance.time_model import TimeModel

#: Largest tolerance accepted (the study's vocabulary checks the same range).
MAX_TOLERANCE = 0.1
# A run is accepted when its estimated error is at most ACCEPT * tolerance, so that an
# estimate as low as ACCEPT times the true error still meets the tolerance ...
ACCEPT = 0.75
# ... and the next N is aimed at an estimated error of AIM * tolerance.
AIM = 0.65
# Share of the accepted error left to the time error.
TIME_SHARE = 0.2
# A next N beyond EXTRAPOLATE times the largest N run gets a rung half-way first, so that
# no estimate rests on a long extrapolation.
EXTRAPOLATE = 12.0
# Runs per case at most (a guard: the ladder normally stops after 4-6).
MAX_RUNS = 16


@dataclass(frozen=True)
class Choice:
    """What tolerance mode chose for a case, and every run it made to get there."""

    run: Run
    error_estimate: float
    space_estimate: float
    time_estimate: float
    runs: tuple[Run, ...]
    misfit: float = 0.0


class _Controller:
    """One case's choice over its run cache, time model and space model (None for a
    one-mode rod, whose only choice is dt)."""

    def __init__(self, scene: str, inputs: Mapping) -> None:
        method = registry.get(method_of(scene, inputs))
        tol = float(inputs["target_error"])
        self.accept = ACCEPT * tol
        self.aim = AIM * tol
        self.n_max = method.n_cap
        self.span = method.probing.predict_span
        self.cache = RunCache(scene, inputs, method)
        self.time = TimeModel(self.cache, TIME_SHARE * ACCEPT * tol)
        one_mode = self.cache.models.kind == "liu"
        shapes = None if one_mode else case_shapes(scene, self.cache.inputs, self.n_max)
        self.space = None if one_mode else SpaceModel(self.cache, self.time, shapes)

    def choose(self) -> Choice:
        """Run the case until a final run is accepted (or the modes or runs run out)."""
        cache, time, space = self.cache, self.time, self.space
        failed = first_runs(cache, time, space, self.aim)
        if failed is not None:
            return self._finish(failed, math.nan, math.nan)
        if space is None:
            final = cache.run(1, time.step(1, final=True), final=True)
            return self._finish(final, 0.0, time.error(final.dt))
        while True:
            fit = space.fit()
            top = cache.ladder()[-1].n
            finals = cache.finals()
            frees = [space.free_estimate(r) for r in finals]
            done = self._accepted(fit, finals, frees)
            if done or len(cache.runs) >= MAX_RUNS or top >= self.n_max:
                if done:  # the one estimated the most accurate: it costs nothing more
                    best, e_best = min(done, key=lambda d: (d[1] + time.error(d[0].dt), d[0].n))
                    if time.recheck(best):  # its time error was more than thought
                        continue
                    below = space.missing_guard(best.n)
                    if below is not None and len(cache.runs) < MAX_RUNS:
                        cache.run(below, time.step(below, final=False), final=False)
                        continue  # (the guard now holds it: accepted again, or not)
                else:  # out of modes or runs: the most accurate, on the study's grid
                    best = cache.run(top, time.step(top, final=True), final=True)
                    if len(cache.runs) < MAX_RUNS and time.recheck(best):
                        continue
                    e_best = max(float(fit.errors([top])[0]), space.free_estimate(best))
                return self._finish(best, e_best, time.error(best.dt))
            aimed = [(r, f) for r, f in zip(finals, frees, strict=True) if r.n > max(N_FIRST)]
            shortfall = space.guard_shortfall(fit, aimed)
            target, final = self._next(fit, finals, top, shortfall)
            run = cache.run(target, time.step(target, final=final), final=final)
            if run.failed:
                return self._finish(run, math.nan, math.nan)

    def _accepted(self, fit: Fit, finals: list[Run], frees: list[float]) -> list:
        """(run, spatial estimate) of the final runs whose estimate meets ACCEPT."""
        e_final = fit.errors([r.n for r in finals]) if finals else []
        e_final = [max(float(e), f) for e, f in zip(e_final, frees, strict=True)]
        return [
            (r, e)
            for r, e in zip(finals, e_final, strict=True)
            if e + self.time.error(r.dt) <= self.accept
        ]

    def _next(self, fit: Fit, finals: list[Run], top: int, shortfall: float) -> tuple[int, bool]:
        """The next run's N and whether it is final (on the study's grid).

        The model's errors up to the first N its (non-increasing) bound clears, and on to
        ``predict_span`` times that; beyond, if no N there meets the target with its time
        error. Past any final run that missed; half-way first beyond EXTRAPOLATE.
        """
        bound = fit.bounds()
        clear = np.flatnonzero((bound <= self.aim) & (np.arange(bound.size) >= 2))
        last = int(clear[0]) if clear.size else self.n_max
        reach = min(self.n_max, max(last, math.ceil(self.span * last)))
        ns = np.arange(2, reach + 1)
        e_ns = fit.errors(ns)
        within = e_ns <= self.aim
        target = self._target(fit, ns[within].tolist(), e_ns[within].tolist(), shortfall)
        if target == self.n_max and reach < self.n_max:
            ns = np.arange(reach + 1, self.n_max + 1)
            target = self._target(fit, ns.tolist(), fit.errors(ns).tolist(), shortfall)
        step = self.time.step
        tried = [r.n for r in finals if r.n >= target and r.dt <= step(r.n, final=True)]
        if tried:
            target = min(self.n_max, max(tried) + 1)
        if self.space.guard_required:  # where the guard binds, it aims the next N too
            by_guard = [self.space.guard_target(r, self.aim) for r in finals]
            target = min(self.n_max, max([target, *by_guard]))
        if target > EXTRAPOLATE * top:
            return max(top + 1, math.ceil(target / 2)), False
        return target, True

    def _target(self, fit: Fit, ns: list[int], e_ns: list[float], shortfall: float) -> int:
        """The first of ``ns`` (model errors ``e_ns``) whose error with its time error is
        within the aim, also by the guard's prediction (times ``shortfall``) if that N is
        at most ``predict_span`` times the model's N."""
        by_model = None
        for n, e in zip(ns, e_ns, strict=True):
            e_t = self.time.error(self.time.step(n, final=True))
            if by_model is None and e + e_t <= self.aim:
                by_model = n
            if by_model is not None:
                if n > self.span * by_model:
                    return by_model
                if max(e, shortfall * self.space.predicted_free(fit, n)) + e_t <= self.aim:
                    return n
        return self.n_max if by_model is None else by_model

    def _finish(self, run: Run, e_s: float, e_t: float) -> Choice:
        misfit = self.space.misfit if self.space is not None else 0.0
        return Choice(run, e_s + e_t, e_s, e_t, tuple(self.cache.runs), misfit)


def method_of(scene: str, inputs: Mapping) -> str:
    """The method tolerance mode runs ``inputs`` with (the scene's default if not named)."""
    return str(inputs.get("integrator") or registry.default_for(scene))


def choose(scene: str, inputs: Mapping) -> Choice:
    """Choose N and dt for one case with ``inputs['target_error']`` and run it.

    Parameters
    ----------
    scene : str
        A time-stepped scene (``prescribed`` or ``torque``).
    inputs : Mapping
        The case's inputs (``grid.case_inputs``) with ``tolerance`` set; its ``N`` and
        ``dt`` are not read.

    Returns
    -------
    Choice
    """
    if registry.default_for(scene) is None:
        raise ValueError(f"tolerance mode applies to the time-stepped scenes, not {scene!r}")
    tol = inputs.get("target_error")
    if tol is None or not 0.0 < float(tol) <= MAX_TOLERANCE:
        raise ValueError(f"tolerance must be in (0, {MAX_TOLERANCE}], got {tol!r}")
    return _Controller(scene, inputs).choose()


def simulate(
    scene: str,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """One case in tolerance mode: the outputs of the chosen run plus the choice.

    Same outputs as ``scenes.simulate_prescribed`` / ``simulate_torque`` plus ``N_chosen``
    (int), ``dt_chosen``, ``error_estimate`` (the estimated relative tip error),
    ``target_met`` (1 if that estimate is within the tolerance, else 0), and
    for diagnostics ``space_estimate``, ``time_estimate``, ``method_chosen``,
    ``tolerance_runs`` (how many runs the choice took) and ``fit_misfit``. ``model`` (a rod
    model for the study's fixed N) is ignored: N is chosen here. The modal coordinates c, e
    and the state have a shape that depends on N and are refused.
    """
    del model  # the worker's model is for the study's fixed N, which is not used
    if with_modal or full_state:
        raise ValueError(
            "tolerance mode chooses N per case, so the modal coordinates c, e (and the "
            "state) have no common shape; they are not available with time.target_error"
        )
    choice = choose(scene, inputs)
    out = dict(choice.run.out)
    out["N_chosen"] = int(choice.run.n)
    out["dt_chosen"] = float(choice.run.dt)
    out["error_estimate"] = float(choice.error_estimate)
    estimate, tol = choice.error_estimate, float(inputs["target_error"])
    out["target_met"] = int(math.isfinite(estimate) and estimate <= tol)
    out["space_estimate"] = float(choice.space_estimate)
    out["time_estimate"] = float(choice.time_estimate)
    out["method_chosen"] = method_of(scene, inputs)
    out["tolerance_runs"] = len(choice.runs)
    out["fit_misfit"] = float(choice.misfit)
    return out
