"""Write a finished study to NetCDF-4: compressed, chunked, and atomically.

The file is written under a temporary name in the target directory and renamed over the
target with ``os.replace`` only once it is complete, so a reader never sees half a file and
a failed write leaves nothing behind. The temporary file is created exclusively
(``tempfile.mkstemp``: a link planted at its name is never followed) and checked to be
the same file before the rename; those a killed run left are removed by the next run
writing the same output (:func:`remove_stale_temporaries`). Data is copied from the case
store in slabs of at most ``SLAB_BYTES``, so writing needs little memory however large the
grid.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hubrod_sweep.output.attrs import coordinate_attrs, variable_attrs
from hubrod_sweep.output.si import T_ATTRS, time_seconds
from hubrod_sweep.plan.layout import Layout
from hubrod_sweep.study.sample import CASE_AXIS

ZLIB_LEVEL = 4  # zlib compression level of every variable (1 fastest .. 9 smallest)
CHUNK_BYTES = 1 << 20  # target size of one HDF5 chunk [bytes]
# Largest block copied from the case store into the file at once [bytes].
SLAB_BYTES = 64 << 20


def chunk_shape(shape: tuple[int, ...], itemsize: int, target: int = CHUNK_BYTES) -> tuple:
    """HDF5 chunk shape of about ``target`` bytes, filled from the last dimension: full
    trailing dimensions, at most one partial dimension, ones before it.
    """
    budget = max(1, target // itemsize)
    chunk = [1] * len(shape)
    size = 1
    for d in reversed(range(len(shape))):
        chunk[d] = max(1, min(shape[d], budget // size))
        size *= chunk[d]
        if chunk[d] < shape[d]:
            break
    return tuple(chunk)


def slabs(
    grid_shape: tuple[int, ...], case_bytes: int, chunk: tuple[int, ...] = ()
) -> Iterator[tuple[tuple, int, int]]:
    """Blocks of cases that are contiguous in flat order and rectangular in the grid.

    Yields (key, start, stop): the index into the variable's swept dimensions (shape
    ``grid_shape``) and the flat case range it covers. ``case_bytes``: one case's part of the
    variable; ``chunk``: the HDF5 chunk shape over the swept dimensions, so that steps are
    whole chunks where possible.
    """
    if not grid_shape:
        yield (), 0, 1
        return
    per_slab = max(1, SLAB_BYTES // max(1, case_bytes))
    g = len(grid_shape)
    k = next(
        (d for d in range(g) if math.prod(grid_shape[d + 1 :]) <= per_slab),
        g - 1,
    )
    inner = math.prod(grid_shape[k + 1 :])
    step = max(1, per_slab // inner)
    if chunk and chunk[k] <= step:
        step -= step % chunk[k]
    for lead in np.ndindex(*grid_shape[:k]):
        base = int(np.ravel_multi_index(lead + (0,) * (g - k), grid_shape)) if lead else 0
        for j in range(0, grid_shape[k], step):
            stop = min(grid_shape[k], j + step)
            yield (*lead, slice(j, stop)), base + j * inner, base + stop * inner


TEMP_SUFFIX = ".tmp.nc"
# Free bytes below which a failed write is reported as a full disk.
FULL_DISK_BYTES = 1 << 20


def temporary_prefix(path: Path, pid: int | None = None) -> str:
    """Start of the hidden names next to ``path`` that process ``pid`` writes before the
    rename: ``.<stem>.<pid>.`` (then a random part and ``TEMP_SUFFIX``)."""
    return f".{path.stem}.{os.getpid() if pid is None else pid}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files of ``path`` that killed runs left (their process is gone);
    return them. Only regular files of this engine's naming are touched."""
    path = Path(path)
    head = f".{path.stem}."
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(path.parent):
            name = entry.name
            if not (name.startswith(head) and name.endswith(TEMP_SUFFIX)):
                continue
            pid = name[len(head) :].split(".")[0]
            if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
                continue
            if entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _full_disk(directory: Path) -> bool:
    try:
        return shutil.disk_usage(directory).free < FULL_DISK_BYTES
    except OSError:
        return False


def _coordinate(nc: Any, name: str, values: np.ndarray, dim: str | None = None) -> None:
    """A coordinate variable; ``dim``: the dimension of a non-dimension coordinate."""
    dims = (dim or name,)
    if values.dtype == object:
        var = nc.createVariable(name, str, dims)
    else:
        var = nc.createVariable(name, values.dtype, dims, fill_value=False)
    var.setncatts(coordinate_attrs(name, sampled=dim is not None))
    var[:] = values


def _variable(nc: Any, layout: Layout, store: Any, name: str) -> None:
    shape, dtype = layout.shape(name), layout.dtype(name)
    options: dict[str, Any] = {}
    if shape:
        chunk = chunk_shape(shape, dtype.itemsize)
        options = {"zlib": True, "complevel": ZLIB_LEVEL, "shuffle": True, "chunksizes": chunk}
    fill = np.nan if dtype.kind == "f" else False
    var = nc.createVariable(name, dtype, layout.dims(name), fill_value=fill, **options)
    var.setncatts(variable_attrs(name))
    names = ["t"] if "tau" in layout.dims(name) and "t" in nc.variables else []
    if CASE_AXIS in layout.dims(name):
        names += list(layout.case_coords)
    if names:  # (CF: the auxiliary coordinates: t [s] beside tau, the sampled inputs)
        var.setncattr("coordinates", " ".join(names))
    tail = layout.tail_shape(name)
    case_bytes = math.prod(tail) * dtype.itemsize
    grid_shape = layout.grid.shape
    grid_chunk = chunk_shape(shape, dtype.itemsize)[: len(grid_shape)] if shape else ()
    for key, start, stop in slabs(grid_shape, case_bytes, grid_chunk):
        block = store.read(name, start, stop)
        if not grid_shape:
            var[...] = block[0]
            continue
        k = len(key) - 1
        rows = key[k].stop - key[k].start
        var[key] = block.reshape(rows, *grid_shape[k + 1 :], *tail)


def write_netcdf(
    layout: Layout, store: Any, path: str | os.PathLike, attrs: Mapping[str, Any] | None = None
) -> Path:
    """Write a finished study to ``path`` (temporary name, then ``os.replace``); return it.

    ``store``: the filled case store; ``path``'s directory must exist; ``attrs``: global
    attributes known only after the run (``layout.error_attrs``).
    """
    import netCDF4  # (late: validating a study and checking its output need no netCDF4)

    path = Path(path)
    fd, name = tempfile.mkstemp(TEMP_SUFFIX, temporary_prefix(path), path.parent)
    tmp = Path(name)
    try:
        created = os.fstat(fd)
        os.fchmod(fd, 0o666 & ~_umask())  # as a file the library created itself
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
            nc.setncatts({**layout.attrs, **(attrs or {})})
            for name, values in layout.coords.items():
                nc.createDimension(name, values.size)
            for name, values in layout.coords.items():
                _coordinate(nc, name, values)
            t = time_seconds(layout.coords, layout.attrs)
            if t is not None:
                nc.createVariable("t", t.dtype, ("tau",), fill_value=False).setncatts(T_ATTRS)
                nc.variables["t"][:] = t
            for name, values in layout.case_coords.items():
                _coordinate(nc, name, values, CASE_AXIS)
            for name in layout.variables:
                _variable(nc, layout, store, name)
        now = os.lstat(tmp)
        if not stat.S_ISREG(now.st_mode) or (now.st_dev, now.st_ino) != (
            created.st_dev,
            created.st_ino,
        ):
            raise OSError(f"the temporary file {tmp} was replaced while being written")
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            if stat.S_ISREG(os.lstat(tmp).st_mode):
                tmp.unlink()
        # the library reports a full disk as an HDF error or even EACCES: name it
        full = isinstance(exc, Exception) and getattr(exc, "errno", None) != errno.ENOSPC
        if full and _full_disk(path.parent):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path)) from exc
        raise
    finally:
        os.close(fd)
    return path
