"""What every RK4 step shares: the stages' weights, and the floor below which a mode is zero.

Classical RK4: stages at y, y + h/2 k1, y + h/2 k2, y + h k3 (the forcing at t, t + h/2,
t + h/2, t + h), the update y + h/6 (k1 + 2 (k2 + k3) + k4).
"""

from __future__ import annotations

from hubrod_sweep.kernels.jit import kernel

# Stages of the classical RK4 scheme.
N_STAGES = 4
# A mode whose four modal numbers sum below this in magnitude is set to exactly zero. RK4
# damps the modes near its stability limit (|R| per step down to 0.5, at h omega = sqrt 6):
# in a phase without forcing such a mode decays into subnormal numbers and stays there in a
# rounding limit cycle, every operation on it a microcode assist that slows the whole step
# (fig05 N = 12 at its limit). 1e-250 keeps each product of the step (h u, omega^2 z)
# normal, and is far below anything an output resolves.
UNDERFLOW_GUARD = 1e-250


@kernel
def rk4_update(y, k1, k2, k3, k4, h6):
    """y + h/6 (k1 + 2 (k2 + k3) + k4) of one entry, ``h6`` = h / 6.

    (Scalars only, as ``flushed``: LLVM inlines the call, and no reference count is kept.)
    """
    return y + h6 * (k1 + 2.0 * (k2 + k3) + k4)


@kernel
def flushed(x, s, u, v):
    """The mode's four numbers, or four zeros if they sum below UNDERFLOW_GUARD in size.

    (NaN compares false: a non-finite mode is kept, to be reported.)
    """
    if abs(x) + abs(s) + abs(u) + abs(v) < UNDERFLOW_GUARD:
        return 0.0, 0.0, 0.0, 0.0
    return x, s, u, v
