"""The one place that sets the jit options of every kernel."""

from __future__ import annotations

import hashlib
import pathlib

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


# Where the digest of the kernels' sources is kept, beside numba's cache files.
SOURCES_STAMP = "kernel_sources.sha256"


def drop_stale_caches(folder: pathlib.Path | None = None) -> bool:
    """Drop numba's cache files of the kernels if any kernel source changed since they were
    written; returns whether they were dropped.

    ``cache=True`` keys a kernel's cached code by the stamp of its own file only, and that
    code holds the kernels it calls compiled in: after an edit of ``bases.py``,
    ``galerkin_runs`` (whose file did not change) still ran the old secular solver from
    the cache. So the digest of every source in ``folder`` (default: this package) is kept
    beside the caches, and the caches go when it changes. (A read-only install is left
    alone: it has no caches beside its sources, and a fresh install stamps every file.)
    """
    folder = pathlib.Path(__file__).parent if folder is None else folder
    sources = sorted(folder.glob("*.py"))
    digest = hashlib.sha256(b"".join(p.name.encode() + p.read_bytes() for p in sources))
    cache = folder / "__pycache__"
    stamp = cache / SOURCES_STAMP
    try:
        if stamp.read_text() == digest.hexdigest():
            return False
    except OSError:
        pass
    try:
        for path in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return False
    return True


drop_stale_caches()  # (once per process, before any kernel is compiled or loaded)
