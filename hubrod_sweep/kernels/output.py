"""What an integrator does with each accepted state: monitor, keep peaks, store samples.

Outputs are linear in the state: ``probe @ y``. The first ``n_peak`` rows are monitored at
every step (their largest |value| is kept and checked against the divergence bound); all
rows are stored at the sample times.
"""

from __future__ import annotations

import math

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.status import DIVERGED, NONFINITE, OK


@kernel
def observe(probe, n_peak, y, bound, peaks):
    """Update ``peaks`` (shape (n_peak,)) with |probe[:n_peak] @ y|; return a status."""
    ny = y.shape[0]
    for r in range(n_peak):
        s = 0.0
        for j in range(ny):
            s += probe[r, j] * y[j]
        v = abs(s)
        if not math.isfinite(v):
            return NONFINITE
        if v > peaks[r]:
            peaks[r] = v
        if v > bound:
            return DIVERGED
    for j in range(ny):
        if not math.isfinite(y[j]):
            return NONFINITE
    return OK


@kernel
def store(probe, y, row, samples):
    """samples[row] = probe @ y."""
    ny = y.shape[0]
    for r in range(probe.shape[0]):
        s = 0.0
        for j in range(ny):
            s += probe[r, j] * y[j]
        samples[row, r] = s


@kernel
def substeps(span, dt):
    """Number of equal steps of at most ``dt`` that cover ``span`` (at least one)."""
    n = int(math.ceil(span / dt - 1e-9))
    return max(n, 1)
