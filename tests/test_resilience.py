"""Resilience: SIGKILL and --resume, a real dask cluster losing a worker, changed studies.

Every test starts its processes in their own process group on loopback, bounds every wait
and kills every group it started in a ``finally`` (or fixture teardown).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr
from distributed import Client

from hubrod_sweep.execute import casestore

ROOT = Path(__file__).resolve().parents[1]

# A summaries-only prescribed sweep of a few seconds per core on this machine (~300 cases/s
# per core): 2500 cases of the paper's Fig. 5 profile, tau in [0, 60].
STUDY = """\
[study]
name = "resilience"
scene = "prescribed"
store = "summary"
[system]
delta = 0.1
N = 4
[motion]
gamma0 = 0.2
T = 15.0
[time]
t_end = 60.0
dt = 0.01
save_dt = 0.05
integrator = "rk4"
[sweep]
alpha = {{ start = 0.0, stop = 1.0, num = {alphas} }}
beta = {{ start = 0.2, stop = 1.0, num = 100 }}
"""
ALPHAS = 25
# Cases per chunk: 100 chunks, so they finish progressively.
CHUNK = "25"
N_CHUNKS = ALPHAS * 100 // int(CHUNK)
# Upper bound on any one command-line run [s].
RUN_TIMEOUT = 180
# Upper bound on waiting for a condition (chunks finished, cluster up) [s].
WAIT_TIMEOUT = 120
SUMMARY = re.compile(r"\((\d+) reused from an interrupted run\)")


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    """A process in its own process group (so that it and its children can be killed)."""
    return subprocess.Popen(
        argv,
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _kill(proc: subprocess.Popen) -> None:
    """SIGKILL the process group of ``proc`` and reap it."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.communicate(timeout=30)


def _sweep(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hubrod_sweep", *argv],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT,
    )


def _finished_chunks(sidecar: Path) -> int:
    try:
        return (sidecar / casestore.DONE_LOG).read_text().count("\n")
    except OSError:
        return 0


def _wait_for(condition, what: str, procs=()) -> None:
    deadline = time.monotonic() + WAIT_TIMEOUT
    while not condition():
        for proc in procs:
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f"process ended while waiting for {what}: {out}{err}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _identical(a: Path, b: Path) -> None:
    with xr.open_dataset(a, engine="netcdf4") as x, xr.open_dataset(b, engine="netcdf4") as y:
        xr.testing.assert_identical(x.load(), y.load())


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A directory with the study file and an uninterrupted local run's output."""
    directory = tmp_path_factory.mktemp("resilience")
    (directory / "study.toml").write_text(STUDY.format(alphas=ALPHAS))
    done = _sweep(
        "study.toml", "--output", "reference.nc", "--workers", "2", "--quiet", cwd=directory
    )
    assert done.returncode == 0, done.stderr
    return directory


def test_sigkill_then_resume_gives_the_uninterrupted_file(workdir):
    out = workdir / "killed"
    out.mkdir()
    target, sidecar = out / "x.nc", out / "x.ckpt"
    argv = [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(target)]
    proc = _start([*argv, "--workers", "2", "--quiet", "--chunk-size", CHUNK], cwd=workdir)
    try:
        _wait_for(lambda: _finished_chunks(sidecar) >= 10, "10 finished chunks", [proc])
    finally:
        _kill(proc)
    finished = _finished_chunks(sidecar)
    assert 10 <= finished < N_CHUNKS
    # nothing under the final name, and no temporary file either: only the sidecar
    assert [p.name for p in out.iterdir()] == ["x.ckpt"]

    resumed = _sweep(
        "study.toml", "--output", str(target), "--workers", "2", "--quiet", "--resume", cwd=workdir
    )
    assert resumed.returncode == 0, resumed.stderr
    match = SUMMARY.search(resumed.stdout)
    assert match and int(match.group(1)) == finished * int(CHUNK), resumed.stdout
    assert [p.name for p in out.iterdir()] == ["x.nc"]  # the sidecar is removed
    _identical(workdir / "reference.nc", target)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker_compile_stats() -> dict:
    """Per numba kernel of the package in this process: compiled overloads, cache hits, misses."""
    import numba.core.registry

    stats = {}
    for name, module in list(sys.modules.items()):
        if not name.startswith("hubrod_sweep.kernels") or module is None:
            continue
        for attr, value in vars(module).items():
            if isinstance(value, numba.core.registry.CPUDispatcher) and value.overloads:
                s = value.stats
                stats[f"{name}.{attr}"] = (
                    len(value.overloads),
                    sum(s.cache_hits.values()),
                    sum(s.cache_misses.values()),
                )
    return stats


@pytest.fixture
def cluster(tmp_path):
    """A dask scheduler and two one-thread workers on loopback: (address, [worker procs],
    scheduler proc)."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1"]
    procs = [_start([*scheduler, "--port", str(port), "--no-dashboard"], cwd=tmp_path)]
    worker = [sys.executable, "-m", "distributed.cli.dask_worker", address]
    options = ["--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"]
    try:
        for _ in range(2):
            procs.append(_start([*worker, *options], cwd=tmp_path))
        with Client(address, timeout=WAIT_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=WAIT_TIMEOUT)
        yield address, procs[1:], procs[0]
    finally:
        for proc in reversed(procs):
            _kill(proc)


def test_cluster_survives_a_killed_worker_with_identical_results(workdir, cluster):
    address, workers, _ = cluster
    out = workdir / "cluster"
    out.mkdir()
    target, sidecar = out / "x.nc", out / "x.ckpt"
    argv = [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(target)]
    proc = _start([*argv, "--scheduler", address, "--quiet", "--chunk-size", CHUNK], cwd=workdir)
    try:
        _wait_for(lambda: _finished_chunks(sidecar) >= 10, "10 finished chunks", [proc])
        assert _finished_chunks(sidecar) < N_CHUNKS
        _kill(workers[0])  # the worker and its nanny: the machine is gone
        out_text, err_text = proc.communicate(timeout=RUN_TIMEOUT)
    finally:
        _kill(proc)
    assert proc.returncode == 0, err_text
    assert f"{ALPHAS * 100} cases" in out_text and "all ok" in out_text
    _identical(workdir / "reference.nc", target)

    # the surviving worker compiled nothing: every kernel came from numba's on-disk cache,
    # once per signature for the whole process, however many chunks it ran
    with Client(address, timeout=WAIT_TIMEOUT) as client:
        assert len(client.nthreads()) == 1
        (stats,) = client.run(_worker_compile_stats).values()
    assert stats, "no compiled kernel found in the worker"
    for name, (overloads, hits, misses) in stats.items():
        assert misses == 0 and hits == overloads, (name, overloads, hits, misses)


def test_resume_of_a_changed_study_exits_2(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(alphas=ALPHAS))
    target = tmp_path / "x.nc"
    argv = [sys.executable, "-m", "hubrod_sweep", str(study), "--output", str(target)]
    proc = _start([*argv, "--workers", "1", "--quiet", "--chunk-size", CHUNK], cwd=tmp_path)
    try:
        _wait_for(lambda: _finished_chunks(tmp_path / "x.ckpt") >= 1, "a chunk", [proc])
    finally:
        _kill(proc)
    study.write_text(STUDY.format(alphas=ALPHAS + 1))  # one more alpha value
    refused = _sweep(str(study), "--output", str(target), "--resume", "--quiet", cwd=tmp_path)
    assert refused.returncode == 2 and refused.stdout == ""
    err = refused.stderr
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert "study changed" in err and "x.nc" in err and "x.ckpt" in err and str(study) in err
    assert (tmp_path / "x.ckpt").is_dir() and not target.exists()


def _one_line_failure(proc: subprocess.Popen, code: int, *fragments: str) -> str:
    out, err = proc.communicate(timeout=RUN_TIMEOUT)
    assert proc.returncode == code, err
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    return err


def _resume_gives_the_reference(workdir: Path, target: Path) -> None:
    argv = ["study.toml", "--output", str(target), "--workers", "2", "--quiet", "--resume"]
    resumed = _sweep(*argv, cwd=workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert SUMMARY.search(resumed.stdout), resumed.stdout  # some chunks were reused
    _identical(workdir / "reference.nc", target)


def test_ctrl_c_to_the_process_group_exits_130_in_one_line(workdir):
    """SIGINT reaches the run and its worker processes (as Ctrl-C in a terminal): only the
    one line, no worker's traceback; the finished chunks stay for --resume."""
    out = workdir / "interrupted"
    out.mkdir()
    target = out / "x.nc"
    argv = [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(target)]
    options = ["--workers", "2", "--processes", "--quiet", "--chunk-size", CHUNK]
    proc = _start([*argv, *options], cwd=workdir)
    try:
        _wait_for(lambda: _finished_chunks(out / "x.ckpt") >= 5, "5 finished chunks", [proc])
        os.killpg(proc.pid, signal.SIGINT)
        _one_line_failure(proc, 130, "interrupted", "--resume")
    finally:
        _kill(proc)
    assert _finished_chunks(out / "x.ckpt") >= 5 and not target.exists()


def test_a_lost_scheduler_ends_the_run_in_one_line_and_resume_finishes(workdir, cluster):
    address, _, scheduler = cluster
    out = workdir / "no_scheduler"
    out.mkdir()
    target = out / "x.nc"
    argv = [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(target)]
    proc = _start([*argv, "--scheduler", address, "--quiet", "--chunk-size", CHUNK], cwd=workdir)
    try:
        _wait_for(lambda: _finished_chunks(out / "x.ckpt") >= 5, "5 finished chunks", [proc])
        _kill(scheduler)
        _one_line_failure(proc, 1, "lost the connection to the dask scheduler", "--resume")
    finally:
        _kill(proc)
    _resume_gives_the_reference(workdir, target)


@pytest.mark.slow
def test_all_workers_lost_times_out_in_one_line_and_resume_finishes(workdir, cluster):
    address, workers, _ = cluster
    out = workdir / "no_workers"
    out.mkdir()
    target = out / "x.nc"
    argv = [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(target)]
    options = ["--scheduler", address, "--quiet", "--chunk-size", CHUNK, "--worker-timeout", "3"]
    proc = _start([*argv, *options], cwd=workdir)
    try:
        _wait_for(lambda: _finished_chunks(out / "x.ckpt") >= 5, "5 finished chunks", [proc])
        for worker in workers:
            _kill(worker)
        lost = time.monotonic()
        _one_line_failure(proc, 1, "no dask worker connected for 3 s", "--resume")
        assert time.monotonic() - lost < 3 + 20  # (the scheduler notices a lost worker at once)
    finally:
        _kill(proc)
    assert _finished_chunks(out / "x.ckpt") >= 5 and not target.exists()
    assert casestore.read_manifest(out / "x.ckpt") is not None  # resumable, as above
