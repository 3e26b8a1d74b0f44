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


def kernel(fn):
    """Compile ``fn`` with the package-wide options."""
    return numba.njit(**JIT_OPTIONS)(fn)
