"""Run a study from Python: ``hubrod_sweep.run("study.toml", N=8) -> xarray.Dataset``.

The command line (``hubrod_sweep.cli``) is a thin layer over :func:`prepare` and
:func:`execute`. A small run goes in this process (``execute.inprocess``), a larger one on
dask (``execute.cluster``); xarray and distributed are imported only when a run needs them.
"""

from __future__ import annotations

import os
import shutil
import stat
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hubrod_sweep.execute import casestore, inprocess
from hubrod_sweep.execute.progress import Progress, format_seconds
from hubrod_sweep.kernels.status import FLAGS, describe
from hubrod_sweep.output import netcdf
from hubrod_sweep.plan.chunks import choose_processes, plan_chunks
from hubrod_sweep.plan.grid import Grid, make_grid
from hubrod_sweep.plan.layout import Layout, error_attrs, make_layout
from hubrod_sweep.study.limits import format_bytes
from hubrod_sweep.study.load import ConfigError, Study, load_study, with_inputs

if TYPE_CHECKING:
    import xarray as xr

# Longest file name of a file system [bytes] (the output's hidden temporary name adds to its).
NAME_MAX = 255
RESULTS_DIR = "results"  # of the default output results/<name>.nc (in the working directory)
# Suffix of the sidecar directory of an unfinished run's chunks: results/x.nc -> results/x.ckpt/
SIDECAR_SUFFIX = ".ckpt"


@dataclass(frozen=True)
class Prepared:
    """A validated study with its case grid and output layout; nothing has run yet."""

    study: Study
    grid: Grid
    layout: Layout


@dataclass
class RunSummary:
    """What a run did: cases, how many were reused, wall time, outcome counts, output file."""

    name: str
    n_cases: int
    reused: int
    seconds: float
    status_counts: dict[int, int] = field(default_factory=dict)
    output: Path | None = None
    errors: dict[int, str] = field(default_factory=dict)  # case -> message (CASE_ERROR)
    # of ``seconds``, spent by numba compiling kernels (their first use on a machine)
    compile_seconds: float = 0.0
    damaged: int = 0  # chunks of the resumed case store that failed their checksums, rerun

    def by_outcome(self) -> dict[str, dict[int, int]]:
        """The non-zero statuses and their case counts, as ``failed`` (the numbers are not
        usable) or ``flagged`` (kept, but beyond the linear model's range: ``status.FLAGS``)."""
        groups: dict[str, dict[int, int]] = {"failed": {}, "flagged": {}}
        for code, k in sorted(self.status_counts.items()):
            if code != 0 and k:
                groups["flagged" if code in FLAGS else "failed"][code] = k
        return groups

    @property
    def failed(self) -> int:
        """Cases that failed (``by_outcome``)."""
        return sum(self.by_outcome()["failed"].values())

    @property
    def flagged(self) -> int:
        """Cases whose numbers are kept but flagged (``by_outcome``)."""
        return sum(self.by_outcome()["flagged"].values())

    def line(self) -> str:
        """One line for the terminal: cases, wall time (and the compile time in it), rate
        (without the compile time), outcomes by status, output."""
        run = self.n_cases - self.reused
        working = self.seconds - min(self.compile_seconds, self.seconds)
        rate = f", {run / working:.1f} cases/s" if working > 0 and run else ""
        notes = [f"{self.reused} reused from an interrupted run"] if self.reused else []
        if self.damaged:
            notes.append(f"{self.damaged} damaged chunks of its case store recomputed")
        reused = f" ({', '.join(notes)})" if notes else ""
        noun = "case" if self.n_cases == 1 else "cases"
        text = f"{self.name}: {self.n_cases} {noun}{reused} in {format_seconds(self.seconds)}"
        if self.compile_seconds > 0:
            text += f" ({format_seconds(self.compile_seconds)} of it compiling kernels)"
        outcomes = [
            f"{sum(group.values())} {label}: "
            + "; ".join(f"{k} {describe(code)} (status {code})" for code, k in group.items())
            for label, group in self.by_outcome().items()
            if group
        ]
        outcome = "; ".join(outcomes) if outcomes else "all ok"
        where = f" -> {self.output}" if self.output else ""
        return f"{text}{rate}; {outcome}{where}"


def prepare(study: str | os.PathLike | Mapping | Study, **overrides: Any) -> Prepared:
    """Validate a study and fix its grid and output layout.

    ``study`` is a study file, a dict of its structure or a loaded ``Study``; ``overrides``
    replace inputs by bare name (``study.load.load_study``). Raises ConfigError for any
    invalid input.
    """
    if isinstance(study, Study):
        loaded = with_inputs(study, **overrides) if overrides else study
    else:
        loaded = load_study(study, **overrides)
    grid = make_grid(loaded)
    return Prepared(study=loaded, grid=grid, layout=make_layout(loaded, grid))


def output_path(study: Study, output: str | os.PathLike | None = None) -> Path:
    """The output file: ``output``, else ``[study].output``, else ``results/<name>.nc``."""
    if output is not None:
        return Path(output)
    if study.info.output:
        return Path(study.info.output)
    return Path(RESULTS_DIR) / f"{study.info.name}.nc"


def sidecar(path: Path) -> Path:
    """Directory holding the finished chunks of an unfinished run writing ``path``."""
    return path.with_name(path.stem + SIDECAR_SUFFIX)


def _check_output(study: Study, path: Path) -> None:
    """Refuse an output path that cannot be written or holds what is not ours: too long a
    name, an existing non-regular file (a directory, device or link), a sidecar directory
    this engine did not make."""
    source, shown = study.source, str(path)
    longest = max((len(os.fsencode(p)) for p in path.parts), default=0)
    if longest > NAME_MAX or len(os.fsencode(netcdf.temporary_prefix(path))) + 20 > NAME_MAX:
        problem = f"a file name is too long (at most {NAME_MAX - 30} bytes for the output's)"
        raise ConfigError(source, "output", shown[:80], problem)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise ConfigError(source, "output", shown, f"cannot use: {exc.strerror or exc}") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise ConfigError(source, "output", shown, "is a directory, not a file")
    if mode is not None and not stat.S_ISREG(mode):
        problem = "exists and is not a regular file (a device, pipe or link); choose another path"
        raise ConfigError(source, "output", shown, problem)
    try:
        casestore.check_ours(sidecar(path))
    except casestore.NotOurs as exc:
        raise _not_ours(study, path, exc) from None


def _make_parent(study: Study, path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        problem = f"cannot create the output directory ({exc.strerror or exc})"
        raise ConfigError(study.source, "output", str(path), problem) from None
    if not os.access(path.parent, os.W_OK):
        raise ConfigError(study.source, "output", str(path), "output directory is not writable")


def _not_ours(study: Study, path: Path, exc: casestore.NotOurs) -> ConfigError:
    problem = (
        f"{exc.directory}/ exists and was not made by hubrod_sweep (no {casestore.MARKER} "
        f"in it), so it is neither reused nor removed; move it away or choose another output"
    )
    return ConfigError(study.source, "output", str(path), problem)


def _allocated(directory: Path) -> int:
    """Bytes the files of ``directory`` occupy on disk (0 if there is none)."""
    total = 0
    if casestore.is_ours(directory):
        for entry in os.scandir(directory):
            if entry.is_file(follow_symlinks=False):
                total += entry.stat(follow_symlinks=False).st_blocks * 512
    return total


def _check_space(study: Study, layout: Layout, path: Path) -> None:
    """Refuse a run whose case store and file would not fit in the free space beside
    ``path``: the store takes ``layout.nbytes()`` (less what a resumed one holds), the
    file at most as much (compression only shrinks it)."""
    store = max(0, layout.nbytes() - _allocated(sidecar(path)))
    need = store + layout.nbytes()
    existing = next((p for p in path.absolute().parents if p.is_dir()), None)
    try:
        free = shutil.disk_usage(existing or path.parent).free
    except OSError:
        return
    if need > free:
        problem = (
            f"needs up to {format_bytes(need)} of disk (case store {format_bytes(store)} + "
            f"file {format_bytes(layout.nbytes())} uncompressed), but only {format_bytes(free)}"
            f" is free on the output's file system; free space, or choose another output"
        )
        raise ConfigError(study.source, "output", str(path), problem)


def _refusal(study: Study, path: Path, exc: casestore.ResumeRefused) -> ConfigError:
    problem = (
        f"cannot resume {path}: the study changed since the interrupted run whose finished "
        f"chunks are kept in {exc.directory}/ ({exc.reason}); rerun without --resume to "
        "start over, or restore the study"
    )
    return ConfigError(study.source, "", None, problem)


def _check_resume(study: Study, layout: Layout, path: Path) -> None:
    try:
        casestore.check_resume(layout, sidecar(path))
    except casestore.ResumeRefused as exc:
        raise _refusal(study, path, exc) from None


def _open_store(study: Study, layout: Layout, path: Path | None, chunks, resume: bool) -> Any:
    """Where finished chunks go: a sidecar on disk beside ``path`` (kept for --resume),
    or memory when nothing is written."""
    if path is None:
        return casestore.MemoryStore(layout, chunks)
    try:
        return casestore.DiskStore(layout, sidecar(path), chunks, resume)
    except casestore.ResumeRefused as exc:
        raise _refusal(study, path, exc) from None
    except casestore.NotOurs as exc:
        raise _not_ours(study, path, exc) from None


def _run_chunks(run: Any, store: Any, bar: Progress) -> None:
    """Run the chunks not yet done with ``run()`` (a case's own failure is its status, not
    the run's); on any failure the store is closed and kept (a DiskStore for --resume)."""
    try:
        run()
    except BaseException:
        store.close(remove=False)
        raise
    finally:
        bar.close()


def _run_here(
    prepared: Prepared, path: Path | None, options: dict, threads: int
) -> tuple[Any, int]:
    """Every chunk run on ``threads`` threads of this process (``execute.inprocess``);
    returns the filled store and how many of its cases a resumed run reused. ``options``:
    chunk_size, progress and resume of :func:`execute`."""
    chunks = plan_chunks(prepared.grid, threads, options["chunk_size"])
    store = _open_store(prepared.study, prepared.layout, path, chunks, options["resume"])
    reused = _reused(store)
    bar = Progress(prepared.grid.n_cases, enabled=options["progress"], done=reused)
    _run_chunks(lambda: inprocess.execute(prepared.layout, store, bar.advance, threads), store, bar)
    return store, reused


def _run_on_dask(
    prepared: Prepared,
    path: Path | None,
    options: dict,
    workers: int | None,
    scheduler: str | None,
    processes: bool | None,
    worker_timeout: float | None,
) -> tuple[Any, int]:
    """Every chunk run on dask workers (``execute.cluster``); returns as :func:`_run_here`."""
    from hubrod_sweep.execute import cluster  # (late: imports distributed)

    grid, layout = prepared.grid, prepared.layout
    if processes is None:
        processes = choose_processes(grid, workers)
    timeout = cluster.WORKER_TIMEOUT if worker_timeout is None else worker_timeout
    with cluster.connect(workers, scheduler, processes) as client:
        chunks = plan_chunks(grid, sum(client.nthreads().values()), options["chunk_size"])
        store = _open_store(prepared.study, layout, path, chunks, options["resume"])
        reused = _reused(store)
        bar = Progress(grid.n_cases, enabled=options["progress"], done=reused)
        _run_chunks(
            lambda: cluster.execute(client, layout, store, bar.advance, worker_timeout=timeout),
            store,
            bar,
        )
    return store, reused


def _reused(store: Any) -> int:
    """Cases of the chunks a resumed store already holds."""
    return sum(store.chunks[c].size for c in store.done)


def execute(
    prepared: Prepared,
    output: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    resume: bool = False,
    chunk_size: int | None = None,
    processes: bool | None = None,
    worker_timeout: float | None = None,
    open_result: bool = True,
) -> tuple[xr.Dataset | None, RunSummary]:
    """Run a prepared study; write it to ``output`` if given; return (Dataset, RunSummary).

    ``output`` is written under a temporary name, then renamed, and the Dataset is opened
    lazily from it; without it nothing is written and the Dataset is built in memory.
    ``workers`` defaults to ``os.cpu_count()``; ``scheduler`` is the address of an existing
    dask.distributed scheduler; ``progress`` shows a bar on stderr for runs longer than a
    couple of seconds. ``resume`` reuses the chunks an interrupted run writing the same
    ``output`` finished (without its sidecar the whole grid runs). ``chunk_size`` is cases
    per chunk (default: chosen per group from the estimated case cost). ``processes``: local
    workers are dask processes or threads; by default a run goes in this process without
    dask, on one thread for little work and on ``workers`` threads where threads suit it
    (``inprocess.local_threads``), else on dask processes (``chunks.choose_processes``).
    ``worker_timeout``: seconds without any worker before the run gives up
    (``cluster.NoWorkers``; default ``cluster.WORKER_TIMEOUT``).
    ``open_result``: False makes no Dataset (None is returned in its place). Raises
    ConfigError for an unusable ``output``, or with ``resume`` when the sidecar was left by
    a run of another study (changed text, inputs, grid or engine version).
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    start = time.perf_counter()
    study, grid, layout = prepared.study, prepared.grid, prepared.layout
    path = Path(output) if output is not None else None
    if path is not None:
        _check_output(study, path)
        if resume:  # refuse a changed study before starting any worker
            _check_resume(study, layout, path)
        _check_space(study, layout, path)
        _make_parent(study, path)
        netcdf.remove_stale_temporaries(path)
    options = {"chunk_size": chunk_size, "progress": progress, "resume": resume}
    threads = inprocess.local_threads(grid, workers, scheduler, processes)
    if threads:
        store, reused = _run_here(prepared, path, options, threads)
    else:
        where = (workers, scheduler, processes, worker_timeout)
        store, reused = _run_on_dask(prepared, path, options, *where)
    summary = RunSummary(
        name=study.info.name,
        n_cases=grid.n_cases,
        reused=reused,
        seconds=time.perf_counter() - start,
        status_counts=casestore.status_counts(store, grid.n_cases),
        output=path,
        errors=dict(store.errors),
        damaged=getattr(store, "damaged", 0),
    )
    attrs = error_attrs(grid, summary.errors)
    if path is None:
        if not open_result:
            return None, summary
        from hubrod_sweep.output.dataset import build_dataset  # (late: imports xarray)

        n = grid.n_cases
        ds = build_dataset(layout, {name: store.read(name, 0, n) for name in layout.variables})
        ds.attrs.update(attrs)
        return ds, summary
    try:
        netcdf.write_netcdf(layout, store, path, attrs)
    except BaseException:
        store.close(remove=False)
        raise
    store.close(remove=True)
    summary.seconds = time.perf_counter() - start
    if not open_result:
        return None, summary
    import xarray as xr  # (late: the command line writes the file and opens nothing)

    return xr.open_dataset(path, engine="netcdf4"), summary


def run(
    study: str | os.PathLike | Mapping | Study,
    output: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    *,
    resume: bool = False,
    chunk_size: int | None = None,
    processes: bool | None = None,
    **overrides: Any,
) -> xr.Dataset:
    """Run a study and return its labelled Dataset: ``execute(prepare(study, **overrides))``.

    ``overrides`` replace inputs by bare name, e.g. ``N=8``; the other arguments are those
    of :func:`execute` (``scheduler`` e.g. ``tcp://host:port``). Dims: the swept keys in
    study order, then ``tau``/``mode`` (and ``mode_index``). Raises ConfigError for invalid
    input, or a resume of a changed study.
    """
    prepared = prepare(study, **overrides)
    ds, _ = execute(
        prepared,
        output=output,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        resume=resume,
        chunk_size=chunk_size,
        processes=processes,
    )
    return ds
