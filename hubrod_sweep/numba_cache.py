"""Stale numba caches of the kernels are dropped before any kernel is loaded.

``cache=True`` keys a kernel's cached code by the stamp of its own file only, yet that code
holds the kernels it calls compiled in (an edit of ``kernels/bases.py`` would leave
``kernels.modal.galerkin_runs`` running the old code). So the digest of every kernel source is
kept beside the caches, and the caches go when it changes. The package runs this on import
(``hubrod_sweep/__init__.py``): the kernels themselves import nothing but numba, numpy and
math.

A run that compiles kernels (their first use on a machine, or after such an edit) is
silent for up to half a minute before its first case ends; ``compile_notice`` says why.
"""

from __future__ import annotations

import contextlib
import pathlib
import sys
import threading
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TextIO

# The kernels' folder, whose ``__pycache__`` holds numba's cache files.
KERNELS = pathlib.Path(__file__).parent / "kernels"
# The digest of the kernels' sources, beside numba's cache files. A CRC-32: it only has to
# see a change, and zlib comes with numpy, while importing hashlib slows every start.
SOURCES_STAMP = "kernel_sources.crc32"


def drop_stale_caches(folder: pathlib.Path = KERNELS) -> bool:
    """Drop numba's cache files in the ``__pycache__`` folders of ``folder`` and its
    sub-folders if any source there changed since they were written; returns whether they
    were dropped.

    (A read-only install is left alone: numba then caches elsewhere, and a fresh install
    stamps every file anew.)
    """
    sources = sorted(folder.rglob("*.py"))
    digest = 0
    for path in sources:
        name = path.relative_to(folder).as_posix().encode()
        digest = zlib.crc32(path.read_bytes(), zlib.crc32(name, digest))
    text = f"{digest:08x} {len(sources)}"
    cache = folder / "__pycache__"
    stamp = cache / SOURCES_STAMP
    try:
        if stamp.read_text() == text:
            return False
    except OSError:
        pass
    try:
        for path in [*folder.rglob("__pycache__/*.nbi"), *folder.rglob("__pycache__/*.nbc")]:
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(text)
    except OSError:
        return False
    return True


# What a run says once when numba starts compiling a kernel in its process.
COMPILE_NOTICE = (
    "note: numba is compiling the kernels this run needs (their first use on this "
    "machine: up to about half a minute); later runs load them from its cache"
)


@dataclass
class Compilations:
    """The numba compilations seen in this process: how many started, and the wall seconds
    spent in them (outermost compilations only: a kernel compiles its callees inside its
    own)."""

    started: int = 0
    seconds: float = 0.0


@contextlib.contextmanager
def compile_notice(stream: TextIO | None = None, quiet: bool = False) -> Iterator[Compilations]:
    """Within the block, say COMPILE_NOTICE once on ``stream`` (stderr by default; nothing
    if ``quiet``) when numba starts to compile a kernel in this process (a kernel loaded
    from the cache is not compiled and says nothing), and count the compilations and their
    time, so that a run's rate can leave it out. Kernels compiled in worker processes are
    not seen.
    """
    from numba.core import event  # (here: the package's import does not load numba)

    out = stream if stream is not None else sys.stderr
    seen = Compilations()
    lock = threading.Lock()  # (thread workers may start compiling side by side)
    depth = threading.local()  # this thread's open compilations, and when the first began

    class _Notice(event.Listener):
        def on_start(self, _event) -> None:
            level = getattr(depth, "level", 0)
            depth.level = level + 1
            if level == 0:
                depth.since = time.perf_counter()
            with lock:
                seen.started += 1
                if seen.started == 1 and not quiet:
                    out.write(COMPILE_NOTICE + "\n")
                    out.flush()

        def on_end(self, _event) -> None:
            depth.level = getattr(depth, "level", 1) - 1
            if depth.level == 0:
                with lock:
                    seen.seconds += time.perf_counter() - depth.since

    listener = _Notice()
    event.register("numba:compile", listener)
    try:
        yield seen
    finally:
        event.unregister("numba:compile", listener)
