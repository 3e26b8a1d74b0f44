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
(``scenes.step_size``), which at large N usually sets dt. Every step is the sample spacing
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
first rungs on the same coarser grid, with steps of the coarser spacing where its time
error allows, one run per call.
RK4 and Newmark runs (cost set by the steps) use the study's grid throughout, so an
accepted rung is itself the answer; their rod matrices are built once and truncated (the
modes of N are the first N of any larger set, bit for bit).

A run is accepted when its estimated space + time error is at most ``ACCEPT`` times the
tolerance. A case that fails (status 1-3) is returned as it is, with a NaN estimate; one
needing more than ``N_MAX_OF[method]`` modes is returned at that N with its (too large)
estimate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep import modal
from hubrod_sweep.config import TOLERANCE_METHODS
from hubrod_sweep.error_model import (
    error_shapes,
    fit_model,
    relative_difference,
    space_bounds,
    space_errors,
)
from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.tolerance_runs import MAX_SUBSTEPS, Run, RunLadder

#: Order of the time error of each method.
METHOD_ORDER = {"rk4": 4, "newmark": 2, "modal": 6, "exponential": 4}
#: Method of each scene in tolerance mode unless the study names one.
DEFAULT_METHOD = TOLERANCE_METHODS
#: Outputs tolerance mode adds to a case (its choice and its error estimate).
OUTPUTS = ("N_chosen", "dt_chosen", "error_estimate")
#: Largest tolerance accepted (config checks the same range).
MAX_TOLERANCE = 0.1

# First rungs of the N ladder (they fix G and H), and the one of them the time estimate
# (step halving) is made at. (2, 3, 4) makes RK4 cheaper where 4 modes do, but on 75
# random torque case/tolerance pairs it missed once (1.02 of the tolerance) and came within
# 0.84-0.86 three times, with estimates 1.5x low: (2, 3, 5) had no miss, worst 0.86.
N_FIRST = (2, 3, 5)
N_TIME = 2
# ... except for the exponential method (torque scene), whose time error grows with N where
# the rod's inertia is not small against the hub's (order reduction from the explicit
# coupling through the fast modes; on a random case with delta = 0.28, eta_h = 1.05, the
# step-halving difference at dt = 0.0125 was 2e-6 at N = 2, 3.5e-5 at N = 5, 5.4e-5 at
# N = 17): it halves at the highest first rung, at little cost (its runs' cost barely
# grows with N).
N_TIME_OF = {"exponential": max(N_FIRST)}
# Methods whose order is measured (a third, finer run at N_TIME) rather than assumed: the
# exponential method's drops from 4 towards 2.5 in the same cases (N = 48 there: step
# halving differences 5.8e-4, 1.1e-4, 1.9e-5); the order used is the one seen, at least
# MIN_ORDER.
MEASURED_ORDER = ("exponential",)
MIN_ORDER = 2.0
# ... but not where the coupling is weak: the rod's inertia against the hub's, bounded by
# delta^2 m_t / (eta_h + eta_1) (``torque_exponential.stable_at_any_n``), at most
# WEAK_COUPLING. The order falls through the coupling (the case above: 0.15); where it is
# weak the order is taken as 4 from two halved steps (the torque case of
# ``benchmarks/tolerance_cost.py``, 1.1e-3: differences 3.88e-5, 1.69e-6, 1.28e-7 at dt =
# 0.25 / 2^k, N 5). Still at N_TIME_OF: the time error grows with N there too (the
# untuned torque case of tests/test_tolerance.py, 6e-3: 2.7e-7 at N 2 and 3, 5.9e-7 at
# N 5, 6.5e-7 at N 24, dt = 0.05).
WEAK_COUPLING = 1e-2
# Largest N tolerance mode uses, by method (the modal method's cost barely grows with N,
# the exponential one's like N, RK4's and Newmark's like N^4 at the stability limit); a
# case needing more is returned at that N with its larger estimate.
N_MAX_OF = {"modal": 128, "rk4": 64, "newmark": 64, "exponential": 96}
N_MAX = max(N_MAX_OF.values())
# N of the one rod model the stepped methods' runs are truncated from (a larger one is
# built if a run needs it), by method if not N_MAX_OF's: the exponential method rarely
# needs more than 32 modes (a model of 96 costs 80 us, of 32 57 us).
N_MODEL_OF = {"exponential": 32}
# Accept a run when its estimated error is at most ACCEPT * tolerance ... (on 530 random
# prescribed and 75 torque case/tolerance pairs the estimates were 0.73 of the true error
# at the lowest: at 0.85 one pair ended 1.01 over its tolerance)
ACCEPT = 0.75
# ... and aim the next N at an estimated error of AIM * tolerance.
AIM = 0.65
# A fit whose estimate of the largest N run moves by a fraction f when any one run below
# it is left out (its misfit) widens the spatial estimates by 1 + MISFIT_FACTOR * f.
MISFIT_FACTOR = 1.0
# Share of the accepted error left to the time error.
TIME_SHARE = 0.2
# Factor on the step-halving time estimate (it extrapolates from a coarser step).
TIME_SAFETY = 2.0
# Time error the first rungs may have, relative (their differences are far larger).
RUNG_TIME_FLOOR = 1e-6
# ... or, for the methods of SHARED_RUNGS, RUNG_SHARE of the rung's difference to the
# final runs (its time error moves the fit of G, H by about that share of it): for the
# rungs below the highest, their difference to the highest; for the highest, its error as
# the model fitted to them has it. The exponential method's rungs at 1e-6 then take the
# time probe's step, not a half or a quarter of it.
RUNG_SHARE = 0.1
SHARED_RUNGS = ("exponential",)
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
# The next N is aimed where the guard too will accept it, if that is at most PREDICT_SPAN
# times the N the model alone asks for, by method: where a run's cost barely grows with
# N (the torque case of ``benchmarks/tolerance_cost.py`` at 1e-4: the model asked for 5,
# the guard then for 6, then 7; aimed at 7 at once it took one final run, not 3). Not for
# RK4 and Newmark, whose runs at the stability limit cost like N^4 (a torque case at 1e-5
# took N 19 for 17), nor (not measured) the modal method.
PREDICT_SPAN = {"exponential": 2.0}
FREE_GUARD = {"prescribed": (2.5, 4.0), "torque": (4.0, 2.5)}  # (FREE_REACH, Q_FREE)
# The modal method's first rungs store about this many samples (every k-th stored one).
PROBE_SAMPLES = 150
# The modal method's first call also runs a guess of the final N (``first_guess``), from
# the model with these |G|, |H| over the largest |tip| (the largest of 80 random
# prescribed case/tolerance pairs: 50 and 3.3, medians 8.6 and 0.90): a guess too low
# costs a call more, one too high a little per mode (a run's cost at N <= GUESS_N_MAX is
# mostly per call). No guess is made beyond GUESS_N_MAX, where the cost is in the modes.
GUESS_G = 50.0
GUESS_H = 3.3
GUESS_N_MAX = 24
# Beyond GUESS_N_MAX, a case whose model with a typical case's |G|, |H| (TYPICAL_G,
# TYPICAL_H: the medians of the same 80 pairs) needs at most REACH_N modes still gets a
# final run in the first call, at REACH_N: a run's cost is nearly flat within its block of
# lanes (``modal_batch.lanes_of``: 28 to 32 modes run in 32; Fig.-5-like case, 800 steps:
# 152 us at N 23, 159 us at N 32, 187 us at N 40), and a second call costs more than the
# modes. On 180 random case/tolerance pairs (seed 7) 41 were so guessed: 37 needed no more
# than REACH_N; for 4 the guessed run was a rung of the ladder like any other.
TYPICAL_G = 8.6
TYPICAL_H = 0.9
REACH_N = 32
# Runs per case at most (a guard: the ladder normally stops after 4-6).
MAX_RUNS = 16
# Statuses after which a run's numbers cannot be compared (non-finite, diverged, Newton).
FAILED = (status_codes.NONFINITE, status_codes.DIVERGED, status_codes.NEWTON_FAILED)


@dataclass(frozen=True)
class Choice:
    """What tolerance mode chose for a case, and every run it made to get there."""

    run: Run
    error_estimate: float
    space_estimate: float
    time_estimate: float
    runs: tuple[Run, ...]
    misfit: float = 0.0


class _Chooser(RunLadder):
    """The state of one case's choice: its runs (``RunLadder``), the time-error model, the
    fit."""

    def __init__(self, scene: str, inputs: Mapping) -> None:
        method = method_of(scene, inputs)
        # the modal method builds only the first rungs' models (its final runs build their
        # own bases); the stepped methods truncate every run's model from one
        size = max(N_FIRST) if method == "modal" else N_MODEL_OF.get(method, N_MAX_OF[method])
        super().__init__(scene, inputs, method, size, PROBE_SAMPLES)
        self.tol = float(inputs["tolerance"])
        self.p = METHOD_ORDER[self.method]
        self.fixed_n = 1 if self.models.kind == "liu" else None
        self.d_time = 0.0  # time error = d_time * dt^p (relative) ...
        # ... = dt^p * k_time (series on the ladder's samples)
        self.k_time = np.zeros(self.rows.size, dtype=complex)
        self.misfit = 0.0  # of the last fit of G, H
        self._ladder: tuple[int, list[Run]] = (-1, [])  # (runs made, ladder) when last built
        self.n_max = N_MAX_OF[self.method]
        hub = 0.0
        if scene == "torque":
            delta = float(inputs["delta"])
            j0 = float(inputs["eta_h"]) + float(inputs["eta_1"])
            hub = delta**2 / (j0 + delta**2 * (1.0 + float(inputs["alpha"])))
        self.shapes = (
            None
            if self.fixed_n
            else error_shapes(float(inputs["alpha"]), float(inputs["beta"]), self.n_max, hub)
        )

    # ------------------------------------------------------------------ steps

    def time_error(self, dt: float) -> float:
        """Estimated time error of a run with step dt."""
        return TIME_SAFETY * self.d_time * dt**self.p

    def step(self, n: int, final: bool, first: bool = False) -> float:
        """The step of a run at N = n: stable, and its time error within the time share.

        The first rungs (``first``), whose differences are far larger than the tolerance,
        only need a time error below RUNG_TIME_FLOOR.
        """
        spacing = self.save_dt if final or self.stride == 1 else self.stride * self.save_dt
        m = self.stable_substeps(n, spacing)
        budget = TIME_SHARE * ACCEPT * self.tol
        if first:
            budget = max(budget, RUNG_TIME_FLOOR)
        if self.d_time > 0.0:
            dt_ok = (budget / (TIME_SAFETY * self.d_time)) ** (1.0 / self.p)
            m = max(m, math.ceil(spacing / dt_ok * (1.0 - 1e-12)))
        return spacing / min(m, MAX_SUBSTEPS)

    # ------------------------------------------------------------------ estimates

    def first_guess(self) -> int | None:
        """N of a final run made together with the modal method's first rungs, or None.

        The smallest N (at least the highest first rung) whose error from the model with
        G and H as large as a case's get (``GUESS_G``, ``GUESS_H``) is within AIM *
        tolerance, if that is at most ``GUESS_N_MAX``; else REACH_N if the model with a
        typical case's G and H needs at most REACH_N; else None. A guess that the fit
        then confirms is the answer, and the case costs one call; one that it does not is
        a rung of the ladder like any other.
        """
        top = min(GUESS_N_MAX, self.n_max)
        reach = min(REACH_N, self.n_max)
        w = self.shapes.w[: reach + 1].tolist()  # (plain floats: a short loop, no arrays)
        s_env = self.shapes.s_env[: reach + 1].tolist()
        for n in range(max(N_FIRST), top + 1):
            if w[n] * GUESS_G + s_env[n] * GUESS_H <= AIM * self.tol:
                return n
        for n in range(max(N_FIRST), reach + 1):
            if w[n] * TYPICAL_G + s_env[n] * TYPICAL_H <= AIM * self.tol:
                return reach
        return None

    def first_runs(self) -> Run | None:
        """The time estimate (step halving at N_TIME) and the first rungs N_FIRST.

        Sets d_time; returns a failed run, if any. The modal method runs them all in one
        call (``run_probes``): N_TIME and the smaller other first rung at the ladder's
        spacing P, N_TIME and the larger at P / 2.
        """
        weak = self._weak_coupling()
        n = self.fixed_n or N_TIME_OF.get(self.method, N_TIME)
        spacing = self.stride * self.save_dt
        paired = self.method == "modal" and self.fixed_n is None and self.scene == "prescribed"
        if paired:
            low_n, high_n = (k for k in N_FIRST if k != N_TIME)
            probes = [(n, spacing), (low_n, spacing), (n, spacing / 2)]
            guess = self.first_guess()
            if guess != high_n:  # the highest first rung is needed on the ladder's grid
                probes.append((high_n, spacing / 2))
            final = None if guess is None else (guess, self.step(guess, final=True))
            runs = self.run_probes(probes, final=final)
            coarse, fine = runs[0], runs[2]
            firsts = runs
        else:
            m = self.stable_substeps(n, spacing)
            coarse = self.run(n, spacing / m, final=False)
            fine = self.run(n, spacing / (2 * m), final=False)
            firsts = [coarse, fine]
        for r in firsts:
            if r.out["status"] in FAILED:
                return r
        self._time_model(coarse, fine)
        if self.method in MEASURED_ORDER and not weak:
            # the order from three halved steps, unless the lowest order allowed already
            # lets the study's step through (the estimate from the finer two)
            self.p = MIN_ORDER
            self._time_model(coarse, fine)
            final_m = self.stable_substeps(n, self.save_dt)
            if self.step(n, final=True) < self.save_dt / final_m * (1.0 - 1e-12):
                self.p = METHOD_ORDER[self.method]
                finer = self.run(n, fine.dt / 2, final=False)
                if finer.out["status"] in FAILED:
                    return finer
                self._time_model(*self._measure_order(coarse, fine, finer))
        if self.fixed_n is None:
            return self._first_rungs(fine)
        return None

    def _first_rungs(self, probe: Run) -> Run | None:
        """The first rungs N_FIRST at a step within the time share (those made by the
        time estimate if they are); returns a failed run, if any.

        For the methods of SHARED_RUNGS the rungs may take the time probe's step instead
        (``_rung_at``): the lower ones if their time error is within RUNG_SHARE of their
        difference to the highest, the highest (if it is the probe's N) if within
        RUNG_SHARE of its own error as the model fitted to them has it.
        """
        shared = self.method in SHARED_RUNGS
        top_n = max(N_FIRST)
        dt_top = self.step(top_n, final=False, first=True)
        made = [r for r in self.runs if r.n == top_n and r.dt <= dt_top]
        if made:
            top = made[-1]
        elif shared and probe.n == top_n:
            top = probe  # (for now: checked once the others are made)
        else:
            top = self.run(top_n, dt_top, final=False)
            if top.out["status"] in FAILED:
                return top
        for k in sorted(N_FIRST, reverse=True)[1:]:
            dt = self.step(k, final=False, first=True)
            if any(r.n == k and r.dt <= dt for r in self.runs):
                continue
            if shared and self._rung_at(k, probe, top):
                continue
            rung = self.run(k, dt, final=False)
            if rung.out["status"] in FAILED:
                return rung
        if top.dt > dt_top:
            e_top = float(self.space_errors()[0]([top_n])[0])
            if not self.time_error(top.dt) <= RUNG_SHARE * e_top:
                rung = self.run(top_n, dt_top, final=False)
                if rung.out["status"] in FAILED:
                    return rung
        return None

    def _weak_coupling(self) -> bool:
        """Whether the hub-rod coupling is too weak to lower the exponential method's
        order (WEAK_COUPLING): its time error is then taken at N_TIME, of order 4."""
        if self.method != "exponential" or self.models.kind != "galerkin":
            return False
        inputs = self.inputs
        eta = float(inputs["eta_h"]) + float(inputs["eta_1"])
        m_t = self.models.get(2).m_t
        return eta > 0.0 and float(inputs["delta"]) ** 2 * m_t / eta <= WEAK_COUPLING

    def _time_model(self, coarse: Run, fine: Run) -> None:
        """d_time and the time error's series K from two runs at halved steps, order p."""
        diff = relative_difference(coarse.tip, fine.tip)
        err = diff / (1.0 - 2.0**-self.p) if math.isfinite(diff) else 0.0
        self.d_time = err / coarse.dt**self.p
        # the time error's series K (error = dt^p K), which the fit of the spatial error
        # takes off every run's tip: near the final N the runs' differences are no larger
        # than their time errors
        if math.isfinite(diff):
            self.k_time = (coarse.tip - fine.tip) / (coarse.dt**self.p - fine.dt**self.p)

    def _rung_at(self, n: int, probe: Run, top: Run) -> bool:
        """Run a first rung N = n below the highest (``top``) at the step of a time probe;
        keep it (True) if its time error is within RUNG_SHARE of its difference to
        ``top`` (about its difference to the final runs, against which it then moves the
        estimates by that share of its time error), else False."""
        rung = self.run(n, probe.dt, final=False)
        if rung.out["status"] in FAILED:
            return False  # (the rung at the time share's step will say so)
        gap = relative_difference(rung.tip, top.tip)
        return self.time_error(probe.dt) <= RUNG_SHARE * gap

    def _measure_order(self, coarse: Run, fine: Run, finer: Run) -> tuple[Run, Run]:
        """Set p to the order seen over three halved steps (within [MIN_ORDER, p]).

        Returns the finer pair, from which the time error is then estimated.
        """
        d1 = relative_difference(coarse.tip, fine.tip)
        d2 = relative_difference(fine.tip, finer.tip)
        if math.isfinite(d1) and d1 > 0.0 and math.isfinite(d2) and d2 > 0.0:
            self.p = min(self.p, max(MIN_ORDER, math.log2(d1 / d2)))
        return fine, finer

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

        self._fit = (gh, scale, widen)
        return errors, bounds

    def _target(self, ns: list[int], e_ns: list[float]) -> int:
        """The next N: the first of ``ns`` (model errors ``e_ns`` within AIM * tolerance)
        whose error, time error included, is within AIM * tolerance, also as the guard
        will have it (``predicted_free``) if that is at most PREDICT_SPAN times the N of
        the model alone (beyond, intermediate runs make the guard's reference nearer)."""
        budget = AIM * self.tol
        span = PREDICT_SPAN.get(self.method, 1.0)
        by_model = None
        for n, e in zip(ns, e_ns, strict=True):
            e_t = self.time_error(self.step(n, final=True))
            if by_model is None and e + e_t <= budget:
                by_model = n
            if by_model is not None:
                if n > span * by_model:
                    return by_model
                if max(e, self.predicted_free(n)) + e_t <= budget:
                    return n
        return self.n_max if by_model is None else by_model

    def predicted_free(self, n: int) -> float:
        """The guard of FREE_GUARD a run at N = n would get, from the last fit.

        The difference to the nearest run below (``free_estimate``) as the model has it,
        max |E_below - E_n|, so that the next N is aimed where the guard will not send
        the ladder one N further (each final run costs about a whole case). (0 beyond
        FREE_REACH, as the guard's: PREDICT_SPAN keeps that from drawing the aim past it.)
        """
        reach, q_free = FREE_GUARD[self.scene]
        below = [r for r in self.ladder() if r.n * MIN_RATIO <= n]
        if not below or n > reach * below[-1].n:
            return 0.0
        gh, scale, _ = self._fit  # (not widened by the misfit: the guard is not)
        if scale <= 0.0:
            return 0.0
        b = below[-1].n
        w, s = self.shapes.w, self.shapes.s
        diff = (w[b] - w[n]) * gh[0] + (s[b] - s[n]) * gh[1]
        rho = n / b
        return float(np.abs(diff).max()) / scale / (rho**q_free - 1.0)

    def free_estimate(self, run: Run) -> float:
        """The guard of FREE_GUARD: the difference to the nearest run below, scaled."""
        reach, q_free = FREE_GUARD[self.scene]
        below = [r for r in self.ladder() if r.n * MIN_RATIO <= run.n]
        if not below or run.n > reach * below[-1].n:
            return 0.0
        rho = run.n / below[-1].n
        return relative_difference(below[-1].tip, run.tip) / (rho**q_free - 1.0)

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
            e_final = errors([r.n for r in finals]) if finals else []
            e_final = [
                max(float(e), self.free_estimate(r)) for r, e in zip(finals, e_final, strict=True)
            ]
            done = [
                (r, float(e))
                for r, e in zip(finals, e_final, strict=True)
                if e + self.time_error(r.dt) <= ACCEPT * self.tol
            ]
            if done or len(self.runs) >= MAX_RUNS or top >= self.n_max:
                if done:  # the cheapest run already made that meets the target
                    best, e_best = min(done, key=lambda d: (d[0].n, -d[0].dt))
                else:  # out of modes or runs: the most accurate, on the study's grid
                    best = self.run(top, self.step(top, final=True), final=True)
                    e_best = max(float(errors([top])[0]), self.free_estimate(best))
                return self.finish(best, e_best, self.time_error(best.dt))
            # the model's errors up to the first N that the (non-increasing) bound clears
            bound = bounds()
            clear = np.flatnonzero((bound <= AIM * self.tol) & (np.arange(bound.size) >= 2))
            last = int(clear[0]) if clear.size else self.n_max
            ns = np.arange(2, last + 1)
            e_ns = errors(ns)
            within = e_ns <= AIM * self.tol
            target = self._target(ns[within].tolist(), e_ns[within].tolist())
            if target == self.n_max and last < self.n_max:
                # cleared in space, not with the time error added: look beyond the bound
                ns = np.arange(last + 1, self.n_max + 1)
                e_ns = errors(ns)
                target = self._target(ns.tolist(), e_ns.tolist())
            # an N already run on the study's grid missed: go beyond it
            tried = [r.n for r in finals if r.n >= target]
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
    return str(inputs.get("method") or DEFAULT_METHOD[scene])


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
    if scene not in DEFAULT_METHOD:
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
