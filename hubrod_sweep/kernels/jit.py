"""The one place that sets the jit options of every kernel."""

from __future__ import annotations

import numba

# njit: nopython mode; cache: compile once per machine, not once per process;
# nogil: dask threads can run kernels side by side; fastmath off: results are reproducible
# bit for bit and IEEE semantics (nan checks) hold; error_model numpy: no ZeroDivisionError
# branches in the hot loop.
JIT_OPTIONS = {
    "cache": True,
    "nogil": True,
    "fastmath": False,
    "error_model": "numpy",
}
# Sums over vector lanes (``kernel(fn, sums=True)``): reassociation only, so LLVM may split a
# dot product into SIMD partial sums. Still IEEE for nan and inf (no nnan / ninf), still
# deterministic: the same call gives the same bits, whatever the chunking of a sweep.
SUM_OPTIONS = {**JIT_OPTIONS, "fastmath": {"reassoc", "contract"}}


def kernel(fn=None, *, sums: bool = False, inline: bool = False):
    """Compile ``fn`` with the package-wide options.

    ``sums``: SUM_OPTIONS. ``inline``: numba inlines the body into its callers (a helper
    called once per step, whose call would cost more than its work).
    """
    options = SUM_OPTIONS if sums else JIT_OPTIONS
    if inline:
        options = {**options, "inline": "always"}
    if fn is None:
        return lambda f: numba.njit(**options)(f)
    return numba.njit(**options)(fn)
