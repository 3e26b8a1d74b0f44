"""Tolerance mode: the engine chooses N and dt itself to meet a target relative tip error.

With ``[time] tolerance = tol`` a case of the prescribed or torque scene runs at the number
of modes N and the step dt chosen here, and records the choice (``N_chosen``,
``dt_chosen``) and its estimate of the error reached (``error_estimate``). The error is
that of the benchmarks: the largest |tip - tip_ref| over the stored samples, with
tip = tip_v + i tip_w, over the largest |tip_ref|, tip_ref converged in N and dt.

Both errors are estimated a posteriori from runs of the case itself, kept few and cheap:

**Time.** The method's error is D dt^p with its known order p (``METHOD_ORDER``). D comes
from one step halving at a small N (``N_TIME``): the time error is that of the low modes,
which carry the response, so it barely depends on N (the difference of the two runs is
1 - 2^-p of the coarser one's error). RK4's steps stay within its stability limit
(``methods.step_limits``), which at large N usually sets dt. Every step is the sample spacing
over a whole number, so the recorded choice can be rerun as an ordinary study.

**Space.** How the Galerkin error depends on N is known from the model itself, before any
run (``error_shapes``): the error of the N-mode tip series is, to a good approximation,

    E_N(t) = w(N) G(t) + s(N) H(t),

where w(N) is the relative error of the first natural frequency of the N-mode model (it
sets the phase drift of the dynamic response; from the secular equation of the rank-one
mass matrix M = I + alpha phi(beta) phi(beta)^T) and s(N) the signed tail of the static
tip compliance sum_{i > N} phi_i(1) a_i / lambda_i^4 (the quasi-static response of the
modes left out). Both are cheap closed forms, and both carry the irregular,
beta-dependent way the error falls with N (plateaus, lucky N), which a power law in N does
not. The unknown time series G, H follow from the differences of a few runs (``N_FIRST``)
by least squares, sample by sample (``fit_errors``); the error of any N is then
max_t |w(N) G + s(N) H| (``space_errors``, with |s| replaced by its envelope
max_{j >= N} |s(j)| so that a zero crossing of the tail is not taken for a lucky N),
widened when the fit leaves part of the runs' differences unexplained (its misfit). The
smallest N meeting the target is run next and enters the fit; it is accepted when its
estimate holds, else the next N is tried. A run not far above a run below it
(``FREE_GUARD``, by scene) is also held to their difference (``free_estimate``): at low N
the few rungs below can mislead the fit.

**Reuse.** The modal method's cost is mostly per call (any step is stable), so its first
rungs run on a coarser grid of samples (``PROBE_SAMPLES``, a subset of the stored ones),
all in one kernel call (``run_probes``, ``fixed_axes.solve_galerkin``: bases, tables and
runs together) and without watching peaks, together with a guess of the final run
(``first_guess``), so that a confirmed guess answers the case in one call; a final run on
the study's grid enters the fit on the ladder's samples.
The exponential method (torque scene; any step is stable unless the hub is light) runs its
first rungs on the same coarser grid, straight to its kernel (the rod prepared once per
N, ``RunLadder._exponential_probe``). Its cost is in its steps, about the same at any N,
so each run counts: the order comes from two halved steps where the hub-rod coupling is
weak (``WEAK_COUPLING``), from three elsewhere; the rungs take a time probe's step where
its time error is small against their differences (``RUNG_SHARE``; the coarse probe's
first, where the rung below says it will do); and the next N is aimed where the guard of
FREE_GUARD will accept it too (``predicted_free``, ``predict_span``; the prediction scaled
by how far the guard of the runs aimed so far exceeded it, ``_free_scale``), not one N at
a time.
RK4 and Newmark runs (cost set by the steps) use the study's grid throughout, so an
accepted rung is itself the answer; their rod matrices are built once and truncated (the
modes of N are the first N of any larger set, bit for bit).

A run is accepted when its estimated space + time error is at most ``ACCEPT`` times the
tolerance. A case that fails (status 1-3) is returned as it is, with a NaN estimate; one
needing more than its method's ``n_cap`` modes is returned at that N with its (too large)
estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.methods import registry
from hubrod_sweep.model import rod as modal
from hubrod_sweep.tolerance.error_model import (
    fit_model,
    relative_difference,
    space_bounds,
    space_errors,
)
from hubrod_sweep.tolerance.first_runs import (
    ACCEPT,
    AIM,
    FAILED,
    N_FIRST,
    FirstRuns,
)
from hubrod_sweep.tolerance.runs import Run

#: Largest tolerance accepted (the study's vocabulary checks the same range).
MAX_TOLERANCE = 0.1

# A fit whose estimate of the largest N run moves by a fraction f when any one run below
# it is left out (its misfit) widens the spatial estimates by 1 + MISFIT_FACTOR * f.
MISFIT_FACTOR = 1.0
# A next N more than EXTRAPOLATE times the largest N run so far gets a rung half-way
# first (on the ladder's grid), so that no estimate rests on a long extrapolation. (8 made
# the heavy Fig. 5-like case at 1e-6 run a rung at 27 between 5 and 54; a final run that
# misses is followed by another in any case.)
EXTRAPOLATE = 12.0
# A run within FREE_REACH times the N of a run below it (by at least MIN_RATIO) is also
# held to the difference between the two, d / ((N / N_below)^Q_FREE - 1): a guard, at low
# N, against a model fitted to the few rungs below it. By scene: with the hub free the
# error falls more slowly and less regularly in N (the tangential modes' mass is
# M - hub a a^T); on random torque cases with the mass near the clamp (beta ~ 0.1,
# alpha 3-5) the fit's estimate was 2-3x low and 3 of 90 case/tolerance pairs missed (up
# to 1.9x) with the prescribed scene's (2.5, 4); with (4, 2.5) none did ((4, 3) still
# missed one at 1.01, (4, 2) costs a case of ``benchmarks/tolerance_cost.py`` N 7 for 6).
MIN_RATIO = 1.5
# The next N is aimed where the guard too will accept it, if that is at most the record's
# ``probing.predict_span`` times the N the model alone asks for: where a run's cost barely
# grows with N (the torque case of ``benchmarks/tolerance_cost.py`` at 1e-4: the model
# asked for 5, the guard then for 6, then 7; aimed at 7 at once it took one final run, not
# 3). Not for RK4 and Newmark, whose runs at the stability limit cost like N^4.
FREE_GUARD = {"prescribed": (2.5, 4.0), "torque": (4.0, 2.5)}  # (FREE_REACH, Q_FREE)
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


class _Chooser(FirstRuns):
    """The state of one case's choice: its runs and time-error model (``FirstRuns``), the
    fit of the spatial error, the ladder's next N."""

    def __init__(self, scene: str, inputs: Mapping) -> None:
        method = registry.get(method_of(scene, inputs))
        size = method.probing.model_size or method.n_cap
        super().__init__(scene, inputs, method, size, method.n_cap)
        self.misfit = 0.0  # of the last fit of G, H
        self._ladder: tuple[int, list[Run]] = (-1, [])  # (runs made, ladder) when last built
        self.free_scale = 1.0  # (``_free_scale``)
        self._fitted: tuple = (None, None)  # ((runs made, p, d_time), space_errors()) last

    def ladder(self) -> list[Run]:
        """One run per N, by increasing N: the final one if any, else the finest step."""
        if self._ladder[0] == len(self.runs):  # (runs are only ever added)
            return self._ladder[1]
        best: dict[int, Run] = {}
        for r in self.runs:
            old = best.get(r.n)
            if old is None or (r.final, -r.dt) > (old.final, -old.dt):
                best[r.n] = r
        self._ladder = (len(self.runs), [best[n] for n in sorted(best)])
        return self._ladder[1]

    def space_errors(self):
        """The spatial error model fitted to the runs so far: a function of an array of N.

        Also returns a function giving the cheap bound of every N (``space_bounds``), both
        widened by the fit's misfit.
        """
        key = (len(self.runs), self.p, self.d_time)  # (runs are only ever added)
        if self._fitted[0] == key:
            return self._fitted[1]
        rungs = self.ladder()
        gh, self.misfit, scale = fit_model(
            self.shapes,
            [r.n for r in rungs],
            [r.tip for r in rungs],
            [r.dt**self.p for r in rungs],
            self.k_time,
        )
        widen = 1.0 + MISFIT_FACTOR * self.misfit

        def errors(ns) -> np.ndarray:
            return space_errors(self.shapes, gh, scale, ns) * widen

        def bounds() -> np.ndarray:
            return space_bounds(self.shapes, gh, scale) * widen

        self._fit = (gh, scale)
        self._fitted = (key, (errors, bounds))
        return errors, bounds

    def _target(self, ns: list[int], e_ns: list[float]) -> int:
        """The next N: the first of ``ns`` (model errors ``e_ns`` within AIM * tolerance)
        whose error, time error included, is within AIM * tolerance, also as the guard
        will have it (``predicted_free``) if that is at most ``predict_span`` times the N of
        the model alone (beyond, intermediate runs make the guard's reference nearer)."""
        budget = AIM * self.tol
        span = self.info.probing.predict_span
        by_model = None
        for n, e in zip(ns, e_ns, strict=True):
            e_t = self.time_error(self.step(n, final=True))
            if by_model is None and e + e_t <= budget:
                by_model = n
            if by_model is not None:
                if n > span * by_model:
                    return by_model
                if max(e, self.free_scale * self.predicted_free(n)) + e_t <= budget:
                    return n
        return self.n_max if by_model is None else by_model

    def predicted_free(self, n: int) -> float:
        """The guard of FREE_GUARD a run at N = n would get, from the last fit.

        The difference to the nearest run below (``free_estimate``) as the model has it,
        max |E_below - E_n|, so that the next N is aimed where the guard will not send
        the ladder one N further (each final run costs about a whole case). (0 beyond
        FREE_REACH, as the guard's: ``predict_span`` keeps that from drawing the aim past it.)
        """
        guard = self._guard_below(n)
        gh, scale = self._fit  # (not widened by the misfit: the guard is not)
        if guard is None or scale <= 0.0:
            return 0.0
        b, divisor = guard[0].n, guard[1]
        w, s = self.shapes.w, self.shapes.s
        diff = (w[b] - w[n]) * gh[0] + (s[b] - s[n]) * gh[1]
        return float(np.abs(diff).max()) / scale / divisor

    def _free_scale(self, finals: list[Run], frees: list[float]) -> float:
        """How many times its prediction (``predicted_free``, from the fit) the guard of an
        aimed run (above N_FIRST) made so far came out, at least 1: the aim's factor on
        the prediction; ``frees``: the guards of ``finals`` (``free_estimate``).
        (Validation seed 0, case 11 at 1e-5: the guard of N 39 against N 21 was 1.8 times
        the fit's; aimed without it, the ladder went N 39, 40, ..., 46 at dt 0.00125, one
        run at a time.)"""
        scale = 1.0
        for r, free in zip(finals, frees, strict=True):
            if r.n > max(N_FIRST):
                predicted = self.predicted_free(r.n)
                if predicted > 0.0:
                    scale = max(scale, free / predicted)
        return scale

    def _guard_below(self, n: int) -> tuple[Run, float] | None:
        """The run the guard of FREE_GUARD holds a run at N = n to, and the divisor of
        their difference, (N / N_below)^Q_FREE - 1; None where the guard does not apply."""
        reach, q_free = FREE_GUARD[self.scene]
        below = [r for r in self.ladder() if r.n * MIN_RATIO <= n]
        if not below or n > reach * below[-1].n:
            return None
        return below[-1], (n / below[-1].n) ** q_free - 1.0

    def free_estimate(self, run: Run) -> float:
        """The guard of FREE_GUARD: the difference to the nearest run below, scaled."""
        guard = self._guard_below(run.n)
        if guard is None:
            return 0.0
        below, divisor = guard
        return relative_difference(below.tip, run.tip) / divisor

    # ------------------------------------------------------------------ the choice

    def choose(self) -> Choice:
        failed = self.first_runs()
        if failed is not None:
            return self.finish(failed, math.nan, math.nan)
        if self.fixed_n is not None:  # Liu's model: one mode, only dt to choose
            final = self.run(1, self.step(1, final=True), final=True)
            return self.finish(final, 0.0, self.time_error(final.dt))
        while True:
            errors, bounds = self.space_errors()
            top = self.ladder()[-1].n
            finals = [r for r in self.runs if r.final and r.returnable]
            frees = [self.free_estimate(r) for r in finals]
            self.free_scale = self._free_scale(finals, frees)
            e_final = errors([r.n for r in finals]) if finals else []
            e_final = [max(float(e), f) for e, f in zip(e_final, frees, strict=True)]
            done = [
                (r, float(e))
                for r, e in zip(finals, e_final, strict=True)
                if e + self.time_error(r.dt) <= ACCEPT * self.tol
            ]
            if done or len(self.runs) >= MAX_RUNS or top >= self.n_max:
                if done:
                    # of the runs already made that meet the target, the one estimated
                    # the most accurate: it costs nothing more (seed 9 of the validation,
                    # case 12: the cheapest, N 3, was estimated 6.9e-4 and 1.15e-3 off
                    # for 1e-3; N 5, estimated 4.9e-4, is 2.6e-4 off)
                    best, e_best = min(
                        done, key=lambda d: (d[1] + self.time_error(d[0].dt), d[0].n)
                    )
                    if self.time_recheck(best):  # its time error was more than thought
                        continue
                else:  # out of modes or runs: the most accurate, on the study's grid
                    best = self.run(top, self.step(top, final=True), final=True)
                    e_best = max(float(errors([top])[0]), self.free_estimate(best))
                return self.finish(best, e_best, self.time_error(best.dt))
            # the model's errors up to the first N that the (non-increasing) bound clears
            bound = bounds()
            clear = np.flatnonzero((bound <= AIM * self.tol) & (np.arange(bound.size) >= 2))
            last = int(clear[0]) if clear.size else self.n_max
            # ... and on to where the guard may accept (``_target``: within ``predict_span`` of
            # the model's N; the validation's torque cases went N 9, 10, ..., 13 one run
            # at a time when the aim stopped at the bound's N)
            span = self.info.probing.predict_span
            reach = min(self.n_max, max(last, math.ceil(span * last)))
            ns = np.arange(2, reach + 1)
            e_ns = errors(ns)
            within = e_ns <= AIM * self.tol
            target = self._target(ns[within].tolist(), e_ns[within].tolist())
            if target == self.n_max and reach < self.n_max:
                # cleared in space, not with the time error added: look beyond the bound
                ns = np.arange(reach + 1, self.n_max + 1)
                e_ns = errors(ns)
                target = self._target(ns.tolist(), e_ns.tolist())
            # an N already run on the study's grid (at a step still fine enough) missed:
            # go beyond it
            tried = [r.n for r in finals if r.n >= target and r.dt <= self.step(r.n, final=True)]
            if tried:
                target = min(self.n_max, max(tried) + 1)
            if target > EXTRAPOLATE * top:
                target = max(top + 1, math.ceil(target / 2))
                final = False
            else:
                final = True
            run = self.run(target, self.step(target, final=final), final=final)
            if run.out["status"] in FAILED:
                return self.finish(run, math.nan, math.nan)

    def finish(self, run: Run, e_s: float, e_t: float) -> Choice:
        return Choice(
            run=run,
            error_estimate=e_s + e_t,
            space_estimate=e_s,
            time_estimate=e_t,
            runs=tuple(self.runs),
            misfit=self.misfit,
        )


def method_of(scene: str, inputs: Mapping) -> str:
    """The method tolerance mode runs ``inputs`` with (the scene's default if not named)."""
    return str(inputs.get("method") or registry.default_for(scene))


def choose(scene: str, inputs: Mapping) -> Choice:
    """Choose N and dt for one case with ``inputs['tolerance']`` and run it.

    Parameters
    ----------
    scene : str
        ``prescribed`` or ``torque``.
    inputs : Mapping
        The case's inputs (``grid.case_inputs``) with ``tolerance`` set; its ``N`` and
        ``dt`` are not read.

    Returns
    -------
    Choice
    """
    if registry.default_for(scene) is None:
        raise ValueError(f"tolerance mode applies to the time-stepped scenes, not {scene!r}")
    tol = inputs.get("tolerance")
    if tol is None or not 0.0 < float(tol) <= MAX_TOLERANCE:
        raise ValueError(f"tolerance must be in (0, {MAX_TOLERANCE}], got {tol!r}")
    return _Chooser(scene, inputs).choose()


def simulate(
    scene: str,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: modal.RodModel | None = None,
) -> dict:
    """One case in tolerance mode: the outputs of the chosen run plus the choice.

    Same outputs as ``scenes.simulate_prescribed`` / ``simulate_torque`` plus ``N_chosen``
    (int), ``dt_chosen`` and ``error_estimate`` (the estimated relative tip error), and
    for diagnostics ``space_estimate``, ``time_estimate``, ``method_chosen`` and
    ``tolerance_runs`` (how many runs the choice took). ``model`` (a rod model for the
    study's fixed N) is ignored: N is chosen here. The modal coordinates c, e and the
    state have a shape that depends on N and are refused.
    """
    del model  # the worker's model is for the study's fixed N, which is not used
    if with_modal or full_state:
        raise ValueError(
            "tolerance mode chooses N per case, so the modal coordinates c, e (and the "
            "state) have no common shape; they are not available with time.tolerance"
        )
    choice = choose(scene, inputs)
    out = dict(choice.run.out)
    out["N_chosen"] = int(choice.run.n)
    out["dt_chosen"] = float(choice.run.dt)
    out["error_estimate"] = float(choice.error_estimate)
    out["space_estimate"] = float(choice.space_estimate)
    out["time_estimate"] = float(choice.time_estimate)
    out["method_chosen"] = method_of(scene, inputs)
    out["tolerance_runs"] = len(choice.runs)
    out["fit_misfit"] = float(choice.misfit)
    return out
