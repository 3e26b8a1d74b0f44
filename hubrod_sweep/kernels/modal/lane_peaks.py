"""The peaks of a block of cases in the vector lanes: raised every step, lane by lane.

``raise_peaks`` takes a step in which no lane failed: a vector pass of bounds, then the
critical points of the step's cubic Hermite (``hermite_peak``, branch-free) and of the root
moment's modulus (``modulus_peak``) only in the lanes whose bound passes their peak.
``settle_lanes`` takes the others lane by lane, as ``batch`` does, and zeroes a lane that
failed. Both lane layouts (``case_lanes``, ``own_table_lanes``) use them; each lane's step
length is its own (``hs``).
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.batch import HERMITE_SLOPE_BOUND, MODULUS_ROW, _step_peak
from hubrod_sweep.kernels.modal.modulus_peak import THIRD, modulus_peak
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE


@kernel(inline=True)
def hermite_peak(peak, x0, x1, m0, m1):
    """``batch._step_peak`` without branches, inlined into the loops over lanes.

    Both interior critical points of the cubic Hermite are evaluated and selected (the
    arithmetic of ``batch.cubic_peak``); where ``_step_peak`` skips them (its bound is below
    the peak so far) they are below the peak too, so the result is the same. (A call of
    ``_step_peak`` per lane costs more than this arithmetic.)
    """
    a = 2.0 * x0 + m0 - 2.0 * x1 + m1
    b = -3.0 * x0 - 2.0 * m0 + 3.0 * x1 - m1
    disc = b * b - 3.0 * a * m0
    q = -(b + math.copysign(math.sqrt(max(disc, 0.0)), b))
    u1 = q / (3.0 * a)
    u2 = m0 / q
    p1 = abs(((a * u1 + b) * u1 + m0) * u1 + x0)
    p2 = abs(((a * u2 + b) * u2 + m0) * u2 + x0)
    real = disc >= 0.0
    p1 = p1 if real & (a != 0.0) & (u1 > 0.0) & (u1 < 1.0) else 0.0
    p2 = p2 if real & (q != 0.0) & (u2 > 0.0) & (u2 < 1.0) else 0.0
    return max(max(peak, abs(x0)), max(abs(x1), max(p1, p2)))


@kernel
def _kill_lane(lane, coef, state, prev):
    """Zero lane ``lane`` of a block: it then stays 0 and raises no peak."""
    n_lanes = prev.shape[2]
    for q in range(lane, state.shape[1], n_lanes):
        for j in range(coef.shape[0]):
            for i in range(coef.shape[1]):
                coef[j, i, q] = 0.0
        for i in range(state.shape[0]):
            state[i, q] = 0.0
    for r in range(prev.shape[0]):
        for i in range(prev.shape[1]):
            prev[r, i, lane] = 0.0


@kernel
def settle_lanes(out, prev, peaks, status, hs, bound, coef, state):
    """The peaks of a step, lane by lane as ``batch`` does: a step in which some lane failed
    (or whose lanes took steps of different lengths: ``hs`` holds each lane's).

    A lane that fails gets its status and is zeroed (``_kill_lane``); the rows before the
    failing one still raise their peaks, as in ``batch._solve_one``.
    """
    for lane in range(out.shape[2]):
        h = hs[lane]
        for r in range(out.shape[0]):
            v = out[r, 0, lane]
            w = out[r, 1, lane]
            if not (math.isfinite(v) and math.isfinite(w)):
                status[lane] = NONFINITE
                _kill_lane(lane, coef, state, prev)
                break
            if abs(v) > bound or abs(w) > bound:
                status[lane] = DIVERGED
                _kill_lane(lane, coef, state, prev)
                break
            vd = out[r, 2, lane]
            wd = out[r, 3, lane]
            peaks[2 * r, lane] = _step_peak(
                peaks[2 * r, lane], prev[r, 0, lane], v, h * prev[r, 2, lane], h * vd
            )
            peaks[2 * r + 1, lane] = _step_peak(
                peaks[2 * r + 1, lane], prev[r, 1, lane], w, h * prev[r, 3, lane], h * wd
            )
            m = 2 * out.shape[0]  # (the modulus row of ``peaks``, squared, if it has one)
            if r == MODULUS_ROW and peaks.shape[0] > m:
                best = modulus_peak(
                    math.sqrt(peaks[m, lane]), prev[r, 0, lane], prev[r, 1, lane], v, w,
                    h * prev[r, 2, lane], h * prev[r, 3, lane], h * vd, h * wd,
                )  # fmt: skip
                peaks[m, lane] = best * best
            prev[r, 0, lane] = v
            prev[r, 1, lane] = w
            prev[r, 2, lane] = vd
            prev[r, 3, lane] = wd


@kernel(inline=True)
def raise_peaks(out, prev, peaks, hs, need):
    """Every lane's peaks raised by the step (no lane failed in it; ``hs``: each lane's step
    length).

    A vector pass tests every lane's bound (``batch._step_peak``); only the lanes whose
    bound passes their peak seek the critical points of their cubic (a square root and two
    divisions, most of the cost where every lane took them).
    """
    n_lanes = out.shape[2]
    for r in range(out.shape[0]):
        count = 0
        for ln in range(n_lanes):
            h = hs[ln]
            pv = peaks[2 * r, ln]
            pw = peaks[2 * r + 1, ln]
            bv = max(abs(prev[r, 0, ln]), abs(out[r, 0, ln])) + HERMITE_SLOPE_BOUND * h * (
                abs(prev[r, 2, ln]) + abs(out[r, 2, ln])
            )
            bw = max(abs(prev[r, 1, ln]), abs(out[r, 1, ln])) + HERMITE_SLOPE_BOUND * h * (
                abs(prev[r, 3, ln]) + abs(out[r, 3, ln])
            )
            hit = (bv > pv) | (bw > pw)
            need[ln] = hit
            count += 1 if hit else 0
        if count:
            for ln in range(n_lanes):
                if need[ln]:
                    h = hs[ln]
                    peaks[2 * r, ln] = hermite_peak(
                        peaks[2 * r, ln], prev[r, 0, ln], out[r, 0, ln],
                        h * prev[r, 2, ln], h * out[r, 2, ln],
                    )  # fmt: skip
                    peaks[2 * r + 1, ln] = hermite_peak(
                        peaks[2 * r + 1, ln], prev[r, 1, ln], out[r, 1, ln],
                        h * prev[r, 3, ln], h * out[r, 3, ln],
                    )  # fmt: skip
        if r == MODULUS_ROW and peaks.shape[0] > 2 * out.shape[0]:
            _raise_modulus(out, prev, peaks, 2 * out.shape[0], hs, need)
        for i in range(4):
            for ln in range(n_lanes):
                prev[r, i, ln] = out[r, i, ln]


@kernel(inline=True)
def _raise_modulus(out, prev, peaks, m, hs, need):
    """Every lane's peak of |v + i w| of row MODULUS_ROW raised by the step; ``peaks[m]``
    holds its square.

    A vector pass raises it to the step's end and tests the inner control points of the
    step's cubic against it (``modulus_peak.inner_hull_squared``, written out with h / 3
    taken once); only the lanes where they pass it go on to ``modulus_peak``.
    """
    r = MODULUS_ROW
    count = 0
    for ln in range(out.shape[2]):
        third_h = THIRD * hs[ln]
        z1r = out[r, 0, ln]
        z1i = out[r, 1, ln]
        ar = prev[r, 0, ln] + third_h * prev[r, 2, ln]
        ai = prev[r, 1, ln] + third_h * prev[r, 3, ln]
        br = z1r - third_h * out[r, 2, ln]
        bi = z1i - third_h * out[r, 3, ln]
        top = max(peaks[m, ln], z1r * z1r + z1i * z1i)  # (z0: the step before's end, in it)
        peaks[m, ln] = top
        hit = max(ar * ar + ai * ai, br * br + bi * bi) > top
        need[ln] = hit
        count += 1 if hit else 0
    if count:
        for ln in range(out.shape[2]):
            if need[ln]:
                h = hs[ln]
                best = modulus_peak(
                    math.sqrt(peaks[m, ln]), prev[r, 0, ln], prev[r, 1, ln], out[r, 0, ln],
                    out[r, 1, ln], h * prev[r, 2, ln], h * prev[r, 3, ln], h * out[r, 2, ln],
                    h * out[r, 3, ln],
                )  # fmt: skip
                peaks[m, ln] = best * best
