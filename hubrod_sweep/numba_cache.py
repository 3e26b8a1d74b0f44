"""Stale numba caches of the kernels are dropped before any kernel is loaded.

``cache=True`` keys a kernel's cached code by the stamp of its own file only, and that code
holds the kernels it calls compiled in: after an edit of ``kernels/bases.py``,
``kernels.galerkin_runs`` (whose file did not change) still ran the old secular solver from
the cache. So the digest of every kernel source is kept beside the caches, and the caches
go when it changes. The package runs this on import (``hubrod_sweep/__init__.py``): the
kernels themselves import nothing but numba, numpy and math.
"""

from __future__ import annotations

import pathlib
import zlib

# The kernels' folder, whose ``__pycache__`` holds numba's cache files.
KERNELS = pathlib.Path(__file__).parent / "kernels"
# Where the digest of the kernels' sources is kept, beside numba's cache files (a CRC-32:
# it only has to see a change, and zlib is loaded with numpy, where hashlib's import
# would add some 5 ms to every process's start).
SOURCES_STAMP = "kernel_sources.crc32"


def drop_stale_caches(folder: pathlib.Path = KERNELS) -> bool:
    """Drop numba's cache files in ``folder/__pycache__`` if any source in ``folder``
    changed since they were written; returns whether they were dropped.

    (A read-only install is left alone: numba then caches elsewhere, and a fresh install
    stamps every file anew.)
    """
    sources = sorted(folder.glob("*.py"))
    digest = 0
    for path in sources:
        digest = zlib.crc32(path.read_bytes(), zlib.crc32(path.name.encode(), digest))
    text = f"{digest:08x} {len(sources)}"
    cache = folder / "__pycache__"
    stamp = cache / SOURCES_STAMP
    try:
        if stamp.read_text() == text:
            return False
    except OSError:
        pass
    try:
        for path in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(text)
    except OSError:
        return False
    return True
