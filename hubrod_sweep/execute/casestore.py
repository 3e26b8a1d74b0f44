"""Where finished chunks go while a sweep runs: flat per-case arrays, in memory or on disk.

Each stored variable is a flat array of shape (n_cases, *tail) in case order. A chunk's rows
are padded to the full tail (NaN beyond a shorter case's ``tau`` or ``mode_index``) and
written at their case numbers, whatever order chunks finish in. :class:`DiskStore` keeps
the arrays in raw files written with ``os.pwrite``, so memory stays bounded however large
the grid is, and records finished chunks so that an interrupted run can resume. A resume is
refused (:class:`ResumeRefused`) when the recorded study differs from the one being run:
its text hash, or the fingerprint of its grid, outputs and engine version.

A sidecar is data from disk, not truth. It is created with a marker file (``MARKER``), and a
directory without one is never reused or removed (:class:`NotOurs`): it may be the user's.
Each finished chunk is logged with the size and SHA-256 of its bytes; a resumed store
verifies every logged chunk against its files, and a chunk that fails (a damaged or
truncated file, a forged log entry) is run again (``damaged`` counts them).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import stat
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hubrod_sweep.plan.layout import Layout
from hubrod_sweep.version import __version__

STORE_FORMAT = 1  # version of the on-disk store; a store of another version is not resumed
MANIFEST = "manifest.json"  # names the study the store belongs to
PLAN = "plan.npz"  # the chunk plan: flat case numbers and chunk bounds
DONE_LOG = "done.log"  # append-only, finished chunk numbers, one a line
ERROR_LOG = "errors.log"  # errors of the cases of finished chunks: JSON [case, message] a line
MARKER = "hubrod_sweep.sidecar"  # written first: the directory is this engine's (JSON digest)
# A line of the done log: chunk number, bytes of its rows, SHA-256 of those bytes.
DONE_ENTRY = re.compile(r"(\d+) (\d+) ([0-9a-f]{64})")
# What a chunk's write is given of its cases' errors: (flat case number, message).
CaseErrors = Sequence[tuple[int, str]]


def pad_rows(layout: Layout, name: str, rows: np.ndarray) -> np.ndarray:
    """Rows of one chunk, shape (n, *case_tail), padded to (n, *layout.tail_shape(name))."""
    rows = np.asarray(rows)
    full = layout.tail_shape(name)
    if rows.shape[1:] == full:
        return np.ascontiguousarray(rows, dtype=layout.dtype(name))
    out = np.full((rows.shape[0], *full), layout.fill(name), dtype=layout.dtype(name))
    out[(slice(None), *(slice(0, n) for n in rows.shape[1:]))] = rows
    return out


def fingerprint(layout: Layout) -> str:
    """Hash of everything that fixes a store's content: inputs, axes, variables, version."""
    grid = layout.grid
    ident = {
        "format": STORE_FORMAT,
        "version": __version__,
        "scene": grid.scene,
        "base": sorted((k, repr(v)) for k, v in grid.base.items()),
        "axes": [(n, [repr(v) for v in values]) for n, values in grid.axes],
        "variables": list(layout.variables),
        "tails": sorted(layout.tails.items()),
    }
    if grid.sampled:  # the sampled points (a sample's axis holds case numbers only)
        digests = {k: hashlib.sha256(v.tobytes()).hexdigest() for k, v in grid.sampled.items()}
        ident["sampled"] = digests
    return hashlib.sha256(json.dumps(ident).encode()).hexdigest()


def study_hash(layout: Layout) -> str:
    """SHA-256 of the study text the layout was made from (its ``study_text`` attribute)."""
    text = str(layout.attrs.get("study_text") or "")
    return hashlib.sha256(text.encode()).hexdigest()


class ResumeRefused(Exception):
    """A sidecar store that ``--resume`` must not continue: it belongs to another study.

    ``directory``: the sidecar; ``reason``: what differs, e.g. ``"the study text differs"``.
    """

    def __init__(self, directory: Path, reason: str) -> None:
        self.directory, self.reason = Path(directory), reason
        super().__init__(f"{directory}: {reason}")


class NotOurs(Exception):
    """A path where a sidecar goes that this engine did not create (no marker file)."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        super().__init__(f"{directory} exists and was not made by hubrod_sweep (no {MARKER})")


def is_ours(directory: str | os.PathLike) -> bool:
    """Whether ``directory`` is a real directory (not a link) holding this engine's marker."""
    directory = Path(directory)
    try:
        if not stat.S_ISDIR(os.lstat(directory).st_mode):
            return False
        marker = json.loads((directory / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(marker, dict) and isinstance(marker.get("study_sha256"), str)


def check_ours(directory: str | os.PathLike) -> None:
    """Raise NotOurs if something exists at ``directory`` that is not this engine's sidecar."""
    if os.path.lexists(directory) and not is_ours(directory):
        raise NotOurs(Path(directory))


def read_manifest(directory: str | os.PathLike) -> dict | None:
    """The manifest of the store in ``directory``; None without a (readable) one, which
    means the store was never completely created, so holds no finished chunk.
    """
    try:
        manifest = json.loads((Path(directory) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def check_resume(layout: Layout, directory: str | os.PathLike) -> bool:
    """Whether the sidecar ``directory`` holds a store a resumed run of ``layout`` may continue.

    False when there is none (the whole grid runs). Raises ResumeRefused when the store was
    recorded for another study text, grid, outputs, engine version or store format.
    """
    check_ours(directory)
    manifest = read_manifest(directory)
    if manifest is None:
        return False
    directory = Path(directory)
    if manifest.get("format") != STORE_FORMAT:
        found = manifest.get("format")
        raise ResumeRefused(directory, f"store format {found!r}, not {STORE_FORMAT}")
    if manifest.get("study_sha256") != study_hash(layout):
        raise ResumeRefused(directory, "the study text differs")
    if manifest.get("fingerprint") != fingerprint(layout):
        raise ResumeRefused(directory, "the inputs, grid, outputs or engine version differ")
    return True


def _runs(indices: np.ndarray) -> list[tuple[int, int, int]]:
    """Contiguous runs of increasing case numbers: (case start, position start, length)."""
    breaks = np.flatnonzero(np.diff(indices) != 1) + 1
    starts = np.r_[0, breaks]
    stops = np.r_[breaks, indices.size]
    return [(int(indices[a]), int(a), int(b - a)) for a, b in zip(starts, stops, strict=True)]


class MemoryStore:
    """Case arrays held in memory (for runs that write no file); ``chunks``: the chunk plan
    (flat case numbers of each chunk).
    """

    def __init__(self, layout: Layout, chunks: Sequence[np.ndarray]) -> None:
        self.layout = layout
        self.chunks = list(chunks)
        self.done: set[int] = set()
        self.errors: dict[int, str] = {}  # case -> message of each case that raised an error
        n = layout.grid.n_cases
        self._arrays = {
            name: np.full((n, *layout.tail_shape(name)), layout.fill(name), layout.dtype(name))
            for name in layout.variables
        }

    def write(
        self, chunk_id: int, results: Mapping[str, np.ndarray], errors: CaseErrors = ()
    ) -> None:
        """Store the rows of chunk ``chunk_id`` (results: name -> (n, *case_tail)) and the
        errors of its cases ((case, message))."""
        indices = self.chunks[chunk_id]
        for name in self.layout.variables:
            self._arrays[name][indices] = pad_rows(self.layout, name, results[name])
        self.errors.update(errors)
        self.done.add(chunk_id)

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Cases ``start:stop`` of variable ``name``, shape (stop - start, *tail)."""
        return self._arrays[name][start:stop]

    def close(self, remove: bool = False) -> None:
        """Nothing to release (for symmetry with :class:`DiskStore`)."""


class DiskStore:
    """Case arrays in raw files in a sidecar directory, with a resumable record of chunks.

    ``directory`` is created, and emptied unless ``resume`` finds a matching store there; a
    resumed store keeps its recorded chunk plan instead of ``chunks`` and takes over its
    finished chunks whose bytes match their logged checksums (their number: ``resumed``;
    the logged chunks that did not match: ``damaged``). Raises ResumeRefused with ``resume``
    when ``directory`` holds the store of another study, NotOurs when something not made
    by this engine is at ``directory``.
    """

    def __init__(
        self,
        layout: Layout,
        directory: str | os.PathLike,
        chunks: Sequence[np.ndarray],
        resume: bool = False,
    ) -> None:
        self.layout = layout
        self.directory = Path(directory)
        self._print = fingerprint(layout)
        self.done: set[int] = set()
        self.damaged = 0
        self._sums: dict[int, str] = {}  # chunk -> its done-log entry
        plan = self._load_plan() if resume and check_resume(layout, self.directory) else None
        if plan is None:
            self._create(chunks)
        else:
            self.chunks = plan
        self._fds = {name: self._open_bin(name) for name in layout.variables}
        if plan is not None:
            self.done = self._load_done()
        self.errors = self._load_errors()  # case -> message, of the chunks done
        self.resumed = len(self.done)
        self._log = open(self.directory / DONE_LOG, "a", encoding="ascii")
        self._error_log = open(self.directory / ERROR_LOG, "a", encoding="utf-8")

    def _open_bin(self, name: str) -> int:
        """The raw file of ``name``, created if missing, at its full size (a truncated
        file's missing rows fail their checksums)."""
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        fd = os.open(self.directory / f"{name}.bin", flags, 0o644)
        size = self.layout.grid.n_cases * self._row_bytes(name)
        if os.fstat(fd).st_size != size:
            os.ftruncate(fd, size)
        return fd

    def _load_plan(self) -> list[np.ndarray] | None:
        """The recorded chunk plan, or None if it is unreadable or not a partition of the
        grid's cases (the store then starts over)."""
        try:
            with np.load(self.directory / PLAN) as plan:
                cases, bounds = plan["cases"], plan["bounds"]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        n = self.layout.grid.n_cases
        ok = (
            cases.shape == (n,)
            and bounds.ndim == 1
            and bounds.size >= 1
            and bounds[0] == 0
            and bounds[-1] == n
            and bool(np.all(np.diff(bounds) > 0))
            and np.array_equal(np.sort(cases), np.arange(n))
        )
        return np.split(cases.astype(np.int64), bounds[1:-1]) if ok else None

    def _load_done(self) -> set[int]:
        """The logged chunks whose bytes match their size and checksum; the log rewritten
        with them alone. Other complete lines (damaged chunks, forged or garbled entries)
        count in ``damaged``."""
        log = self.directory / DONE_LOG
        try:
            text = log.read_text(encoding="ascii", errors="replace")
        except FileNotFoundError:
            text = ""
        # only newline-terminated entries count: a kill may leave a partial last line
        failed: set[str] = set()  # first words of the lines that did not verify
        for line in filter(None, text.split("\n")[:-1]):
            match = DONE_ENTRY.fullmatch(line)
            if match and int(match.group(1)) < len(self.chunks) and self._verify(match):
                self._sums[int(match.group(1))] = line
            else:
                failed.add(line.split(" ")[0])
        self.damaged = len(failed - {str(c) for c in self._sums})
        # rewrite the log clean, so that appended entries never extend a partial line
        log.write_text("".join(f"{self._sums[c]}\n" for c in sorted(self._sums)), "ascii")
        return set(self._sums)

    def _chunk_bytes(self, chunk_id: int) -> Iterator[tuple[int, int, int]]:
        """(file descriptor, offset, length) of every block of chunk ``chunk_id``'s rows, in
        the order its checksum covers them."""
        runs = _runs(self.chunks[chunk_id])
        for name in self.layout.variables:
            row = self._row_bytes(name)
            for case, _, length in runs:
                yield self._fds[name], case * row, length * row

    def _verify(self, entry: re.Match) -> bool:
        """Whether the rows of the chunk a done-log entry names have its size and SHA-256."""
        digest, size = hashlib.sha256(), 0
        for fd, offset, length in self._chunk_bytes(int(entry.group(1))):
            data = os.pread(fd, length, offset)
            digest.update(data)
            size += len(data)
        return size == int(entry.group(2)) and digest.hexdigest() == entry.group(3)

    def _load_errors(self) -> dict[int, str]:
        """The errors recorded for the chunks done (a chunk's are written before it is
        logged done, so a killed run's partial entries belong to chunks not done)."""
        path = self.directory / ERROR_LOG
        if not path.exists():
            return {}
        done_cases = {int(c) for k in self.done for c in self.chunks[k]}
        errors = {}
        for line in path.read_text(encoding="utf-8", errors="replace").split("\n")[:-1]:
            try:
                case, message = json.loads(line)
            except (ValueError, TypeError):
                continue
            if case in done_cases:
                errors[int(case)] = str(message)
        path.write_text("".join(json.dumps([c, m]) + "\n" for c, m in sorted(errors.items())))
        return errors

    def _create(self, chunks: Sequence[np.ndarray]) -> None:
        check_ours(self.directory)
        if os.path.lexists(self.directory):
            shutil.rmtree(self.directory)
        self.directory.mkdir(parents=True)
        marker = {"study_sha256": study_hash(self.layout), "fingerprint": self._print}
        (self.directory / MARKER).write_text(json.dumps(marker), encoding="utf-8")
        self.chunks = [np.asarray(c, dtype=np.int64) for c in chunks]
        bounds = np.cumsum([0, *(c.size for c in self.chunks)])
        cases = np.concatenate(self.chunks) if self.chunks else np.zeros(0, np.int64)
        np.savez(self.directory / PLAN, cases=cases, bounds=bounds)
        n = self.layout.grid.n_cases
        for name in self.layout.variables:
            with open(self.directory / f"{name}.bin", "wb") as f:
                f.truncate(n * self._row_bytes(name))
        (self.directory / DONE_LOG).write_text("")
        manifest = {
            "format": STORE_FORMAT,
            "fingerprint": self._print,
            "study_sha256": study_hash(self.layout),
            "chunks": len(chunks),
        }
        # the manifest last: a store without one is never resumed
        (self.directory / MANIFEST).write_text(json.dumps(manifest))

    def _row_bytes(self, name: str) -> int:
        return int(np.prod(self.layout.tail_shape(name))) * self.layout.dtype(name).itemsize

    def write(
        self, chunk_id: int, results: Mapping[str, np.ndarray], errors: CaseErrors = ()
    ) -> None:
        """Store the rows of chunk ``chunk_id`` and the errors of its cases ((case,
        message)), then record the chunk as finished."""
        runs = _runs(self.chunks[chunk_id])
        digest, size = hashlib.sha256(), 0
        for name in self.layout.variables:
            rows = pad_rows(self.layout, name, results[name])
            row = self._row_bytes(name)
            for case, pos, length in runs:
                data = rows[pos : pos + length].tobytes()
                _write_all(self._fds[name], data, case * row, self.directory / f"{name}.bin")
                digest.update(data)
                size += len(data)
        for case, message in errors:
            self._error_log.write(json.dumps([int(case), message]) + "\n")
            self.errors[int(case)] = message
        self._error_log.flush()
        entry = f"{chunk_id} {size} {digest.hexdigest()}"
        self._sums[chunk_id] = entry
        self._log.write(f"{entry}\n")
        self._log.flush()
        self.done.add(chunk_id)

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Cases ``start:stop`` of variable ``name``, shape (stop - start, *tail)."""
        row = self._row_bytes(name)
        data = os.pread(self._fds[name], (stop - start) * row, start * row)
        tail = self.layout.tail_shape(name)
        return np.frombuffer(data, dtype=self.layout.dtype(name)).reshape(stop - start, *tail)

    def close(self, remove: bool = False) -> None:
        """Close the files; with ``remove`` delete the sidecar directory."""
        for fd in self._fds.values():
            os.close(fd)
        self._fds = {}
        self._log.close()
        self._error_log.close()
        if remove and is_ours(self.directory):
            shutil.rmtree(self.directory, ignore_errors=True)


def _write_all(fd: int, data: bytes, offset: int, path: Path) -> None:
    """``os.pwrite`` all of ``data`` at ``offset``; a full disk raises ENOSPC."""
    view = memoryview(data)
    while view:
        try:
            written = os.pwrite(fd, view, offset)
        except OSError as exc:  # (named, for the one-line error)
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        if written == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        view, offset = view[written:], offset + written


def status_counts(store: Any, n_cases: int, block: int = 1 << 20) -> dict[int, int]:
    """How many cases ended with each status code, read from ``store`` in blocks."""
    counts: dict[int, int] = {}
    for start in range(0, n_cases, block):
        part = store.read("status", start, min(n_cases, start + block))
        codes, number = np.unique(part, return_counts=True)
        for code, k in zip(codes.tolist(), number.tolist(), strict=True):
            counts[code] = counts.get(code, 0) + k
    return counts
