"""Tolerance mode's first runs: the time error's model and the first rungs of the N ladder.

``FirstRuns`` is the part of a case's choice (``controller._Chooser``) made before the spatial error
is fitted: the step halving that gives the time error D dt^p (with p measured where the method's
record says ``measured_order`` and the hub-rod coupling is not weak), the step of every run (stable,
its time error within the time share), the first rungs N_FIRST that the fit of G, H starts from, and
the modal method's guess of the final N made in the same call. ``controller``'s module docstring
describes the whole method; the constants here are its error budget and first-run settings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.methods import registry
from hubrod_sweep.tolerance.error_model import error_shapes, relative_difference
from hubrod_sweep.tolerance.runs import MAX_SUBSTEPS, Run, RunLadder

# First rungs of the N ladder (they fix G and H), and the one of them the time estimate
# (step halving) is made at. (2, 3, 4) makes RK4 cheaper where 4 modes do, but on 75
# random torque case/tolerance pairs it missed once (1.02 of the tolerance) and came within
# 0.84-0.86 three times, with estimates 1.5x low: (2, 3, 5) had no miss, worst 0.86.
N_FIRST = (2, 3, 5)
# The step is halved at the record's ``probing.n_time`` (2 unless the method's time error
# grows with N, as the exponential method's does where the rod's inertia is not small
# against the hub's: order reduction from the explicit coupling through the fast modes;
# it halves at the highest first rung, at little cost, its runs' cost barely growing
# with N). Where the record says ``measured_order``, the order is measured from a third,
# finer run: the exponential method's drops from 4 towards 2.5 in such cases; the order
# used is the one seen, at least MIN_ORDER.
MIN_ORDER = 2.0
# ... but not where the coupling is weak: the rod's inertia against the hub's, bounded by
# delta^2 m_t / (eta_h + eta_1) (``torque_exponential.stable_at_any_n``), at most
# WEAK_COUPLING. The order falls through the coupling (the case above: 0.15); where it is
# weak the order is taken as 4 from two halved steps (the torque case of
# ``benchmarks/tolerance_cost.py``, 1.1e-3: differences 3.88e-5, 1.69e-6, 1.28e-7 at dt =
# 0.25 / 2^k, N 5). Still at n_time: the time error grows with N there too (the
# untuned torque case of tests/test_tolerance.py, 6e-3: 2.7e-7 at N 2 and 3, 5.9e-7 at
# N 5, 6.5e-7 at N 24, dt = 0.05).
WEAK_COUPLING = 1e-2
# Accept a run when its estimated error is at most ACCEPT * tolerance ... (on 530 random
# prescribed and 75 torque case/tolerance pairs the estimates were 0.73 of the true error
# at the lowest: at 0.85 one pair ended 1.01 over its tolerance)
ACCEPT = 0.75
# ... and aim the next N at an estimated error of AIM * tolerance.
AIM = 0.65
# Share of the accepted error left to the time error.
TIME_SHARE = 0.2
# Factor on the step-halving time estimate (it extrapolates from a coarser step).
TIME_SAFETY = 2.0
# Where the coupling is not weak, the time error of an accepted run at N >= RECHECK_FROM
# times n_time is measured on it (its step halved, once per case): it grows with N
# beyond the first rungs' (a random case, seed 9 of ``benchmarks/tolerance_validation.py``
# with the mass near the clamp, delta = 0.27, eta_h = 1.5: estimated 3e-7 from N 5, 8e-6
# at N 89, which then missed 1e-5 by 1.07x).
RECHECK_FROM = 3
# Time error the first rungs may have, relative (their differences are far larger).
RUNG_TIME_FLOOR = 1e-6
# ... or, for a method whose record says ``shared_rungs``, RUNG_SHARE of the rung's difference to
# the final runs (its time error moves the fit of G, H by about that share of it): for the rungs
# below the highest, their difference to the highest; for the highest, its error as the model fitted
# to them has it. The exponential method's rungs at 1e-6 then take the time probe's step, not a half
# or a quarter of it.
RUNG_SHARE = 0.1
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
# Statuses after which a run's numbers cannot be compared (non-finite, diverged, Newton).
FAILED = (status_codes.NONFINITE, status_codes.DIVERGED, status_codes.NEWTON_FAILED)


class FirstRuns(RunLadder):
    """A case's runs (``RunLadder``) with its time-error model and its first rungs.

    Subclasses provide ``space_errors()`` (the fitted spatial model, a function of an
    array of N first), which the highest first rung's check uses.

    Parameters
    ----------
    scene, inputs, method : as ``RunLadder`` (``method`` its record)
    model_size : int
        N of the one rod model the stepped methods' runs are truncated from.
    n_max : int
        Largest N of the case's choice (the error shapes are made up to it).
    """

    def __init__(
        self,
        scene: str,
        inputs: Mapping,
        method: registry.Method,
        model_size: int,
        n_max: int,
    ) -> None:
        super().__init__(scene, inputs, method, model_size, PROBE_SAMPLES)
        self.tol = float(inputs["tolerance"])
        self.p = self.info.order
        self.fixed_n = 1 if self.models.kind == "liu" else None
        self.d_time = 0.0  # time error = d_time * dt^p (relative) ...
        # ... = dt^p * k_time (series on the ladder's samples)
        self.k_time = np.zeros(self.rows.size, dtype=complex)
        self.n_max = n_max
        self._rechecked = False  # (``time_recheck`` made)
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
        """The time estimate (step halving at n_time) and the first rungs N_FIRST.

        Sets d_time; returns a failed run, if any. The modal method runs them all in one
        call (``run_probes``): n_time and the smaller other first rung at the ladder's
        spacing P, n_time and the larger at P / 2.
        """
        weak = self._weak_coupling()
        n = self.fixed_n or self.info.probing.n_time
        spacing = self.stride * self.save_dt
        paired = self.info.probing.batched_first_runs and self.fixed_n is None
        if paired:
            low_n, high_n = (k for k in N_FIRST if k != n)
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
        if self.info.probing.measured_order and not weak:
            # the order from three halved steps, unless the lowest order allowed already
            # lets the study's step through (the estimate from the finer two)
            self.p = MIN_ORDER
            self._time_model(coarse, fine)
            final_m = self.stable_substeps(n, self.save_dt)
            if self.step(n, final=True) < self.save_dt / final_m * (1.0 - 1e-12):
                self.p = self.info.order
                finer = self.run(n, fine.dt / 2, final=False)
                if finer.out["status"] in FAILED:
                    return finer
                self._time_model(*self._measure_order(coarse, fine, finer))
        if self.fixed_n is None:
            return self._first_rungs(fine, coarse)
        return None

    def _first_rungs(self, probe: Run, coarse: Run) -> Run | None:
        """The first rungs N_FIRST at a step within the time share (those made by the
        time estimate if they are); returns a failed run, if any.

        For a method whose record says ``shared_rungs`` the rungs may take a time probe's step
        instead (``_rung_at``): the lower ones if their time error is within RUNG_SHARE of their
        difference to the highest, the highest (if it is the probe's N) if within RUNG_SHARE of its
        own error as the model fitted to them has it. The lower ones are made from the lowest up, so
        that the difference of the one below tells whether the coarse probe's step may do
        (``_coarse_may_do``).
        """
        shared = self.info.probing.shared_rungs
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
        gaps: dict[int, float] = {}  # lower rung N -> its difference to the top
        for k in sorted(N_FIRST)[:-1]:
            dt = self.step(k, final=False, first=True)
            if any(r.n == k and r.dt <= dt for r in self.runs):
                continue
            if shared:
                steps = [probe.dt]
                if coarse.dt > probe.dt and self._coarse_may_do(k, coarse.dt, gaps, top_n):
                    steps.insert(0, coarse.dt)
                if self._rung_at(k, steps, top, gaps):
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

    def time_recheck(self, run: Run) -> bool:
        """Measure the time error of an accepted run where it may exceed the model's.

        For a method whose order is measured, with the coupling not weak, once per case, a run
        at N >= RECHECK_FROM n_time is rerun at half its step (on the ladder's grid).
        If the time error so seen is more than the model gave, the model is taken from
        this pair (d_time, K) and True returned: the run is to be judged again.
        """
        n_time = self.info.probing.n_time
        if (
            not self.info.probing.measured_order
            or self._rechecked
            or run.n < RECHECK_FROM * n_time
            or self._weak_coupling()
        ):
            return False
        self._rechecked = True
        half = self.run(run.n, run.dt / 2, final=False)
        if half.out["status"] in FAILED:
            return False
        diff = relative_difference(run.tip, half.tip)
        err = diff / (1.0 - 2.0**-self.p)
        if not err > self.d_time * run.dt**self.p:
            return False
        self._time_model(run, half)
        return True

    def _weak_coupling(self) -> bool:
        """Whether the hub-rod coupling is too weak to lower the exponential method's
        order (WEAK_COUPLING): its order is then taken as 4, from two halved steps."""
        return self.info.probing.measured_order and self.coupling_bound() <= WEAK_COUPLING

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

    def _rung_at(self, n: int, steps: list[float], top: Run, gaps: dict[int, float]) -> bool:
        """Run a first rung N = n below the highest (``top``) at the steps of time probes,
        coarsest first; keep the first (True) whose time error is within RUNG_SHARE of its
        difference to ``top`` (about its difference to the final runs, against which it
        then moves the estimates by that share of its time error), else False. The
        difference is kept in ``gaps``."""
        for dt in steps:
            rung = self.run(n, dt, final=False)
            if rung.out["status"] in FAILED:
                return False  # (the rung at the time share's step will say so)
            gaps[n] = relative_difference(rung.tip, top.tip)
            if self.time_error(dt) <= RUNG_SHARE * gaps[n]:
                return True
        return False

    def _coarse_may_do(self, n: int, dt: float, gaps: dict[int, float], top_n: int) -> bool:
        """Whether a lower first rung N = n is tried at the coarse probe's step dt first.

        The lowest is (its difference to the top is the largest: on 40 random torque
        cases the coarse step did for it every time). One above a rung already made is if
        that rung's difference, scaled by the smaller ratio of the error shapes (w and
        s_env of ``error_shapes``: from N = n to the top, against from the rung below),
        would let it through: a guess, which only saves a run or costs one.
        """
        below = [k for k in gaps if k < n]
        if not below:
            return True
        k = max(below)
        ratio = math.inf
        for shape in (self.shapes.w, self.shapes.s_env):
            span = abs(shape[k] - shape[top_n])
            if span > 0.0:
                ratio = min(ratio, abs(shape[n] - shape[top_n]) / span)
        if not math.isfinite(ratio):
            return False
        return self.time_error(dt) <= RUNG_SHARE * ratio * gaps[k]

    def _measure_order(self, coarse: Run, fine: Run, finer: Run) -> tuple[Run, Run]:
        """Set p to the order seen over three halved steps (within [MIN_ORDER, p]).

        Returns the finer pair, from which the time error is then estimated.
        """
        d1 = relative_difference(coarse.tip, fine.tip)
        d2 = relative_difference(fine.tip, finer.tip)
        if math.isfinite(d1) and d1 > 0.0 and math.isfinite(d2) and d2 > 0.0:
            self.p = min(self.p, max(MIN_ORDER, math.log2(d1 / d2)))
        return fine, finer
