"""What an integrator does with each accepted state: monitor, keep peaks, store samples.

Outputs are linear in the state: ``probe @ y``. The first ``n_peak`` rows are monitored at
every step (their largest |value| is kept and checked against the divergence bound); all
rows are stored at the sample times. Rows MODULUS_RE and MODULUS_IM (the root moment's two
directions) also have the peak of their modulus, where ``peaks`` has room for it.

An output row is nonzero only over one block of the state (the tip row over c, say), so
``row_support`` finds each row's nonzero column range once per run and
``observe_support`` / ``store_support`` sum over it alone: the same numbers as the dense
``probe @ y`` bit for bit (the skipped terms are exact zeros) for a quarter of its work at
N = 4. Every time-stepping integrator uses them.
"""

from __future__ import annotations

import math

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK

# The largest finite float64: |x| <= it is false exactly when x is NaN or infinite.
LARGEST_FLOAT = float(np.finfo(np.float64).max)
# Monitored rows whose modulus |row MODULUS_RE + i row MODULUS_IM| has a peak of its own,
# after the rows' peaks (peaks[n_peak]): the root moment, radial and tangential
# (``scenes.common.probes``; ``scenes.outputs.PEAK_NAMES`` is the peaks' order).
MODULUS_RE = 2
MODULUS_IM = 3


@kernel
def row_support(probe):
    """Column range [lo[r], hi[r]) holding every nonzero of row r of ``probe``.

    Returns
    -------
    lo, hi : ndarray of int64, shape (n_out,)
        An all-zero row gets the empty range lo = hi = 0.
    """
    n_out, ny = probe.shape
    lo = np.zeros(n_out, dtype=np.int64)
    hi = np.zeros(n_out, dtype=np.int64)
    for r in range(n_out):
        first = ny
        last = -1
        for j in range(ny):
            if probe[r, j] != 0.0:
                first = min(first, j)
                last = j
        if last >= 0:
            lo[r] = first
            hi[r] = last + 1
    return lo, hi


@kernel
def all_finite(y):
    """True if no entry of ``y`` is NaN or infinite.

    |x| <= the largest float is false exactly for NaN and +-inf; and-ing booleans (unlike
    an early return) lets the loop run in SIMD lanes.
    """
    finite = True
    for j in range(y.shape[0]):
        finite &= abs(y[j]) <= LARGEST_FLOAT
    return finite


@kernel
def observe_support(probe, n_peak, lo, hi, y, bound, peaks):
    """Update ``peaks`` with |probe[:n_peak] @ y| (rows summed over their support); status.

    The whole state is checked for NaN/Inf first: a non-finite entry outside a row's
    support would be missed by the restricted sums. With a place for it (``peaks`` longer
    than n_peak, which then covers MODULUS_RE and MODULUS_IM) peaks[n_peak] is raised to
    the rows' modulus.

    Parameters
    ----------
    probe : ndarray, shape (n_out, ny)
    n_peak : int
        The first n_peak rows are monitored.
    lo, hi : ndarray of int64, shape (n_out,)
        From ``row_support``.
    y : ndarray, shape (ny,)
    bound : float
    peaks : ndarray, shape (n_peak,) or (n_peak + 1,)
        Updated in place.

    Returns
    -------
    status : int
    """
    if not all_finite(y):
        return NONFINITE
    re = 0.0
    im = 0.0
    for r in range(n_peak):
        s = 0.0
        for j in range(lo[r], hi[r]):
            s += probe[r, j] * y[j]
        re = s if r == MODULUS_RE else re
        im = s if r == MODULUS_IM else im
        v = abs(s)
        if not math.isfinite(v):
            return NONFINITE
        if v > peaks[r]:
            peaks[r] = v
        if v > bound:
            return DIVERGED
    if peaks.shape[0] > n_peak:
        m2 = re * re + im * im
        if m2 > peaks[n_peak] * peaks[n_peak]:
            peaks[n_peak] = math.sqrt(m2)
    return OK


@kernel
def store_support(probe, lo, hi, y, row, samples):
    """samples[row] = probe @ y, each row summed over its support (bit for bit the same)."""
    for r in range(probe.shape[0]):
        s = 0.0
        for j in range(lo[r], hi[r]):
            s += probe[r, j] * y[j]
        samples[row, r] = s


@kernel
def start_outputs(probe, n_peak, y, bound, peaks, first_row, samples):
    """What every integrator does with the initial state, before its first step.

    Finds the rows' supports, resets ``peaks`` and observes ``y`` (``observe_support``),
    and stores it in sample row ``first_row`` if that is >= 0 and the state is sound.

    Returns
    -------
    lo, hi : ndarray of int64, shape (n_out,)
        From ``row_support``.
    status : int
    """
    lo, hi = row_support(probe)
    peaks[:] = 0.0
    status = observe_support(probe, n_peak, lo, hi, y, bound, peaks)
    if status == OK and first_row >= 0:
        store_support(probe, lo, hi, y, first_row, samples)
    return lo, hi, status


@kernel(inline=True)
def substeps(span, dt):
    """Number of equal steps of at most ``dt`` that cover ``span`` (at least one)."""
    n = int(math.ceil(span / dt - 1e-9))
    return max(n, 1)
