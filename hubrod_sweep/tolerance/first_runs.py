"""Tolerance mode's first runs of a case: the time probes and the first rungs N_FIRST.

The time probes calibrate the time model (``TimeModel.calibrate``); the rungs N_FIRST are
what the spatial fit starts from. Where the record says ``batched_first_runs`` they run
in one call with a guess of the final N (``first_guess``), which answers the case in that
call when the fit confirms it. Where it says ``shared_rungs`` a rung may take a time
probe's step, if its time error is small against its difference to the final runs.
"""

from __future__ import annotations

import math

from hubrod_sweep.tolerance.error_model import ErrorShapes, relative_difference
from hubrod_sweep.tolerance.runs import Run, RunCache
from hubrod_sweep.tolerance.space_model import SpaceModel
from hubrod_sweep.tolerance.time_model import TimeModel

# The first rungs of the N ladder (they fix G and H first).
N_FIRST = (2, 3, 5)
# A rung at a time probe's step (``shared_rungs``) is kept if its time error is at most
# RUNG_SHARE of its difference to the final runs: it moves the fit by about that share.
RUNG_SHARE = 0.1
# The guess of the final N: the smallest N whose error with |G|, |H| as large as a case's
# get (over max |tip|) is within the aim, up to GUESS_N_MAX (a run's cost up to there is
# mostly per call: a guess too high costs little, one too low a call more) ...
GUESS_G = 50.0
GUESS_H = 3.3
GUESS_N_MAX = 24
# ... else REACH_N if a typical case's |G|, |H| need at most REACH_N (a run's cost is
# nearly flat within a block of lanes, and a second call costs more than the modes).
TYPICAL_G = 8.6
TYPICAL_H = 0.9
REACH_N = 32


def first_guess(shapes: ErrorShapes, aim: float) -> int | None:
    """N of a final run made with the first rungs (see GUESS_G, REACH_N), or None.

    ``aim`` is the error the guess is aimed at; ``shapes`` go up to the case's largest N.
    """
    n_max = shapes.w.size - 1
    top = min(GUESS_N_MAX, n_max)
    reach = min(REACH_N, n_max)
    w = shapes.w[: reach + 1].tolist()  # (plain floats: a short loop)
    s_env = shapes.s_env[: reach + 1].tolist()
    for n in range(max(N_FIRST), top + 1):
        if w[n] * GUESS_G + s_env[n] * GUESS_H <= aim:
            return n
    for n in range(max(N_FIRST), reach + 1):
        if w[n] * TYPICAL_G + s_env[n] * TYPICAL_H <= aim:
            return reach
    return None


def first_runs(
    cache: RunCache, time: TimeModel, space: SpaceModel | None, aim: float
) -> Run | None:
    """The time probes (calibrating ``time``) and, with a ``space`` model, the first
    rungs; returns a failed run, if any.

    Without a space model (a one-mode rod) the probes are at N = 1. Batched, they are one
    call: n_time and the lower other first rung at the ladder's spacing P, n_time and the
    higher at P / 2 (unless guessed), and the guess of the final N on the study's grid.
    """
    n = cache.method.probing.n_time if space is not None else 1
    if cache.method.probing.batched_first_runs and space is not None:
        spacing = cache.stride * cache.save_dt
        low_n, high_n = (k for k in N_FIRST if k != n)
        probes = [(n, spacing), (low_n, spacing), (n, spacing / 2)]
        guess = first_guess(space.shapes, aim)
        if guess != high_n:  # (a guess at high_n is a rung on the ladder's grid too)
            probes.append((high_n, spacing / 2))
        final = None if guess is None else (guess, time.step(guess, final=True))
        runs = cache.run_probes(probes, final=final)
        coarse, fine = runs[0], runs[2]
    else:
        runs = time.probes(n)
        coarse, fine = runs
    failed = next((r for r in runs if r.failed), None) or time.calibrate(coarse, fine)
    if failed is not None or space is None:
        return failed
    return _first_rungs(cache, time, space, fine, coarse)


def _first_rungs(
    cache: RunCache, time: TimeModel, space: SpaceModel, probe: Run, coarse: Run
) -> Run | None:
    """The rungs N_FIRST at a step within the first rungs' time budget (those the probes
    made if they are); returns a failed run, if any.

    With ``shared_rungs`` the lower ones may take the fine or coarse ``probe``'s step
    (``_rung_at``), made from the lowest up so that the one below tells whether the coarse
    step may do (``_coarse_may_do``); the highest, if it is the probe's N, its step if its
    time error is within RUNG_SHARE of its error as the model fitted to them has it.
    """
    shared = cache.method.probing.shared_rungs
    top_n = max(N_FIRST)
    dt_top = time.step(top_n, final=False, first=True)
    made = [r for r in cache.runs if r.n == top_n and r.dt <= dt_top]
    if made:
        top = made[-1]
    elif shared and probe.n == top_n:
        top = probe  # (checked once the others are made)
    else:
        top = cache.run(top_n, dt_top, final=False)
        if top.failed:
            return top
    gaps: dict[int, float] = {}  # lower rung N -> its difference to the top
    for k in sorted(N_FIRST)[:-1]:
        dt = time.step(k, final=False, first=True)
        if any(r.n == k and r.dt <= dt for r in cache.runs):
            continue
        if shared:
            steps = [probe.dt]
            if coarse.dt > probe.dt and _coarse_may_do(time, space, k, coarse.dt, gaps, top_n):
                steps.insert(0, coarse.dt)
            if _rung_at(cache, time, k, steps, top, gaps):
                continue
        rung = cache.run(k, dt, final=False)
        if rung.failed:
            return rung
    if top.dt > dt_top:
        e_top = float(space.fit().errors([top_n])[0])
        if not time.error(top.dt) <= RUNG_SHARE * e_top:
            rung = cache.run(top_n, dt_top, final=False)
            if rung.failed:
                return rung
    return None


def _rung_at(
    cache: RunCache, time: TimeModel, n: int, steps: list[float], top: Run, gaps: dict
) -> bool:
    """Run a lower first rung N = n at ``steps``, coarsest first; True at the first whose
    time error is within RUNG_SHARE of its difference to ``top`` (kept in ``gaps``)."""
    for dt in steps:
        rung = cache.run(n, dt, final=False)
        if rung.failed:
            return False  # (the rung at its own step will say so)
        gaps[n] = relative_difference(rung.tip, top.tip)
        if time.error(dt) <= RUNG_SHARE * gaps[n]:
            return True
    return False


def _coarse_may_do(
    time: TimeModel, space: SpaceModel, n: int, dt: float, gaps: dict, top_n: int
) -> bool:
    """Whether the lower first rung N = n is tried at the coarse probe's step dt first.

    The lowest is (its difference to the top is the largest). One above a rung already
    made is if that rung's difference, scaled by the smaller ratio of the error shapes
    (w, s_env: from N = n to the top against from the rung below), would let it through.
    """
    below = [k for k in gaps if k < n]
    if not below:
        return True
    k = max(below)
    ratio = math.inf
    for shape in (space.shapes.w, space.shapes.s_env):
        span = abs(shape[k] - shape[top_n])
        if span > 0.0:
            ratio = min(ratio, abs(shape[n] - shape[top_n]) / span)
    if not math.isfinite(ratio):
        return False
    return time.error(dt) <= RUNG_SHARE * ratio * gaps[k]
