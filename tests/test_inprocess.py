"""Runs in this process, without a cluster: the same output, the same crash safety.

A run that names no scheduler and no kind of worker goes through ``execute.inprocess``: on
one thread for little estimated work, on a pool of threads where threads suit it; these
tests hold both to the cluster path's file and to its record of finished chunks when the
process is killed or interrupted.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

from hubrod_sweep import api, cli
from hubrod_sweep.execute import casestore, cluster, inprocess
from hubrod_sweep.plan import chunks
from tests.sweep_studies import PRESCRIBED, TORQUE, study

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
[study]
name = "inprocess"
scene = "prescribed"
[system]
delta = 0.1
N = 3
[motion]
gamma0 = 0.2
T = 2.0
[time]
t_end = 3.0
dt = 0.01
save_dt = 0.05
integrator = "rk4"
[sweep]
alpha = [0.0, 0.1, 0.3, 0.5]
beta = [0.5, 1.0]
"""
N_CHUNKS = 8  # with --chunk-size 1
STOP_AFTER = 3  # chunks stored before the run is killed or interrupted


def _no_cluster(*args, **kwargs):
    raise AssertionError("a small run started a cluster")


@pytest.mark.parametrize(
    "base",
    [
        study(PRESCRIBED, {"alpha": [0.0, 0.2], "delta": [0.05, 0.1], "N": [2, 4]}),
        study(TORQUE, {"E0": [0.5, 1.0], "beta": [0.5, 1.0]}, study={"store": "summary"}),
    ],
    ids=["prescribed", "torque"],
)
def test_a_small_run_goes_in_process_and_gives_the_cluster_s_dataset(base, monkeypatch):
    assert inprocess.runs_in_process(api.prepare(base).grid)
    with monkeypatch.context() as patched:
        patched.setattr(cluster, "connect", _no_cluster)
        here = api.run(base, chunk_size=2)
    on_dask = api.run(base, workers=2, processes=False, chunk_size=3)
    xr.testing.assert_identical(here, on_dask)


def test_the_choice_follows_the_estimated_work_and_explicit_workers(monkeypatch):
    grid = api.prepare(study(PRESCRIBED, {"alpha": [0.0, 0.1]})).grid
    assert inprocess.runs_in_process(grid)
    assert not inprocess.runs_in_process(grid, scheduler="tcp://127.0.0.1:1")
    assert not inprocess.runs_in_process(grid, processes=False)
    assert not inprocess.runs_in_process(grid, processes=True)
    monkeypatch.setattr(inprocess, "IN_PROCESS_SECONDS", 0.0)
    assert not inprocess.runs_in_process(grid)


def test_a_longer_run_takes_a_pool_of_threads_here_and_gives_the_cluster_s_dataset(
    monkeypatch,
):
    base = study(PRESCRIBED, {"alpha": [0.0, 0.2, 0.4], "delta": [0.05, 0.1], "N": [2, 4]})
    grid = api.prepare(base).grid
    monkeypatch.setattr(inprocess, "IN_PROCESS_SECONDS", 0.0)  # (as if the work were long)
    assert inprocess.local_threads(grid, workers=2) == 2
    with monkeypatch.context() as patched:
        patched.setattr(cluster, "connect", _no_cluster)
        here = api.run(base, workers=2, chunk_size=1)
    on_dask = api.run(base, workers=2, processes=False, chunk_size=3)
    xr.testing.assert_identical(here, on_dask)


def test_the_pool_is_taken_only_where_threads_suit_the_run(monkeypatch):
    grid = api.prepare(study(PRESCRIBED, {"alpha": [0.0, 0.1]})).grid
    assert inprocess.local_threads(grid, workers=4) == 1  # (little work: one thread)
    monkeypatch.setattr(inprocess, "IN_PROCESS_SECONDS", 0.0)
    assert inprocess.local_threads(grid, workers=3) == 3
    assert inprocess.local_threads(grid, workers=None) == (os.cpu_count() or 1)
    assert inprocess.local_threads(grid, scheduler="tcp://127.0.0.1:1") == 0
    assert inprocess.local_threads(grid, processes=False) == 0  # (asked for dask threads)
    assert inprocess.local_threads(grid, processes=True) == 0
    monkeypatch.setattr(chunks, "AUTO_PROCESSES_SECONDS", 0.0)  # long, and in Python:
    monkeypatch.setattr(chunks, "THREADS_PYTHON_SHARE", -1.0)  # processes win
    assert inprocess.local_threads(grid, workers=2) == 0


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """The study file and its output written through a (thread) cluster."""
    directory = tmp_path_factory.mktemp("inprocess")
    (directory / "study.toml").write_text(STUDY)
    argv = ["study.toml", "--output", "reference.nc", "--threads", "--workers", "2", "--quiet"]
    with contextlib.chdir(directory):
        assert cli.main(argv) == cli.EXIT_OK
    return directory


# A run whose process gets ``signal`` once STOP_AFTER chunks are stored (on a pool of
# ``threads`` threads: the run counts as long).
STOPPED_RUN = """\
import os, signal, sys
from hubrod_sweep import cli
from hubrod_sweep.execute import casestore, inprocess
if {threads} > 1:
    inprocess.IN_PROCESS_SECONDS = 0.0
write = casestore.DiskStore.write
def stopping(self, *args, **kwargs):
    write(self, *args, **kwargs)
    if len(self.done) == {stop}:
        os.kill(os.getpid(), signal.{signal})
casestore.DiskStore.write = stopping
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("stop", ["SIGKILL", "SIGINT"])
def test_a_killed_or_interrupted_run_in_process_keeps_its_chunks_for_resume(
    workdir, tmp_path, capsys, monkeypatch, stop, threads
):
    target = tmp_path / "x.nc"
    code = STOPPED_RUN.format(stop=STOP_AFTER, signal=stop, threads=threads)
    argv = ["study.toml", "--output", str(target), "--chunk-size", "1", "--quiet"]
    argv += ["--workers", str(threads)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code, *argv],
        cwd=workdir, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    if stop == "SIGKILL":
        assert done.returncode == -signal.SIGKILL, done.stderr
    else:  # Ctrl-C: taken after the chunk being stored, one line, exit 130
        assert done.returncode == cli.EXIT_INTERRUPTED, done.stderr
        assert done.stderr == "error: interrupted; rerun with --resume to continue\n"
    sidecar = api.sidecar(target)
    assert [p.name for p in tmp_path.iterdir()] == [sidecar.name]  # no file, no temporary
    stored = (sidecar / casestore.DONE_LOG).read_text().count("\n")
    if threads == 1 or stop == "SIGKILL":
        assert stored == STOP_AFTER
    else:  # (the chunks running at Ctrl-C are finished and stored too)
        assert STOP_AFTER <= stored < N_CHUNKS

    monkeypatch.chdir(workdir)
    assert cli.main([*argv, "--resume"]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert f"{N_CHUNKS} cases ({stored} reused from an interrupted run)" in out
    assert [p.name for p in tmp_path.iterdir()] == ["x.nc"]
    with xr.open_dataset(target) as a, xr.open_dataset(workdir / "reference.nc") as b:
        xr.testing.assert_identical(a.load(), b.load())


@pytest.mark.parametrize("threads", [1, 2])
def test_the_command_line_of_a_run_here_imports_no_cluster_or_xarray(tmp_path, threads):
    """Neither importing the command line nor a whole run in this process (small, on one
    thread; or taken as long, on a pool of two) loads distributed, dask, xarray or
    scipy.optimize (numba's own start loads parts of scipy)."""
    (tmp_path / "s.toml").write_text(STUDY)
    heavy = ("distributed", "dask", "xarray", "pandas", "scipy.optimize")
    code = (
        "import sys\n"
        "import hubrod_sweep.cli as cli\n"
        "from hubrod_sweep.execute import inprocess\n"
        f"inprocess.IN_PROCESS_SECONDS = {0.5 if threads == 1 else 0.0}\n"
        f"heavy = {heavy!r}\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
        f"argv = ['s.toml', '--output', 'o.nc', '--quiet', '--workers', '{threads}']\n"
        "assert cli.main(argv) == 0\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "[]" and lines[-1] == "[]", done.stdout
    assert (tmp_path / "o.nc").is_file()
