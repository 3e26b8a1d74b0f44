"""Fault matrix of a run (run on demand, not part of the tests): kill -9 at points of a run.

    python benchmarks/fault_matrix.py [--workdir DIR]

A full-history prescribed sweep (1000 cases, 100 chunks, about 130 MiB of output) runs on
two local worker processes. Each row kills the run's process group with SIGKILL at one
point (before the case store exists, after k finished chunks, during the final NetCDF
write), then runs ``--resume``, and compares the result with an uninterrupted run's file:
the same bytes (``cmp``), and no temporary or sidecar left. Prints a Markdown table (the
one in ``docs/reliability.md``).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDY = """\
[study]
name = "faults"
scene = "prescribed"
store = "full"
[system]
delta = 0.1
N = 4
[time]
t_end = 60.0
dt = 0.01
save_dt = 0.05
integrator = "rk4"
[sweep]
alpha = { start = 0.0, stop = 1.0, num = 40 }
beta = { start = 0.2, stop = 1.0, num = 25 }
"""
CHUNK = "10"  # cases per chunk: 100 chunks
N_CHUNKS = 100
TIMEOUT = 300  # [s] for any one wait


def _argv(output: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "hubrod_sweep", "study.toml", "--output", str(output),
            "--workers", "2", "--processes", "--quiet", "--chunk-size", CHUNK, *extra]  # fmt: skip


def _chunks(sidecar: Path) -> int:
    try:
        return (sidecar / "done.log").read_text().count("\n")
    except OSError:
        return 0


def _temporaries(directory: Path) -> list[Path]:
    return [p for p in directory.iterdir() if p.name.endswith(".tmp.nc")]


def _kill_when(
    directory: Path, condition: Callable[[], bool], delay: float = 0.0, *extra: str
) -> str:
    """Start a run writing ``directory/x.nc`` (options ``extra``), SIGKILL its group once
    ``condition()`` holds (then ``delay`` s); return what was on disk at the kill."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(_argv(directory / "x.nc", *extra), cwd=directory.parent, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + TIMEOUT
    try:
        while not condition():
            if proc.poll() is not None or time.monotonic() > deadline:
                return "run ended before the kill point"
            time.sleep(0.01)
        time.sleep(delay)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    chunks = _chunks(directory / "x.ckpt")
    temps = len(_temporaries(directory))
    output = "exists" if (directory / "x.nc").exists() else "absent"
    return f"{chunks} chunks logged, {temps} temporary file(s), x.nc {output}"


def _resume(directory: Path, reference: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(_argv(directory / "x.nc", "--resume"), cwd=directory.parent, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)  # fmt: skip
    if done.returncode != 0:
        return f"resume exit {done.returncode}: {done.stderr.strip()}"
    same = filecmp.cmp(directory / "x.nc", reference, shallow=False)
    left = [p.name for p in directory.iterdir() if p.name != "x.nc"]
    reused = done.stdout.split("(")[1].split(" reused")[0] if "reused" in done.stdout else "0"
    same_bytes = "yes" if same else "NO"
    return f"exit 0, {reused} cases reused, same bytes: {same_bytes}, left: {left or 'nothing'}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="faults-"))
    work.mkdir(parents=True, exist_ok=True)
    (work / "study.toml").write_text(STUDY)
    reference = work / "reference.nc"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run(_argv(reference), cwd=work, env=env, check=True, timeout=TIMEOUT)
    points: list[tuple[str, Callable[[Path], Callable[[], bool]], float]] = [
        ("0.5 s after the start (no case store yet)", lambda d: lambda: True, 0.5),
        ("the case store just created", lambda d: (d / "x.ckpt" / "manifest.json").exists, 0.0),
    ]
    for k in (1, 10, 50, 90, 99):
        reached = lambda d, k=k: lambda: _chunks(d / "x.ckpt") >= k  # noqa: E731
        points.append((f"{k} chunks finished", reached, 0.0))
    points += [
        ("all 100 chunks finished", lambda d: lambda: _chunks(d / "x.ckpt") >= N_CHUNKS, 0.0),
        ("during the final write", lambda d: lambda: bool(_temporaries(d)), 0.3),
    ]
    print("| kill -9 at | on disk at the kill | `--resume` |")
    print("| --- | --- | --- |")
    for k, (label, condition, delay) in enumerate(points):
        directory = work / f"k{k}"
        directory.mkdir()
        state = _kill_when(directory, condition(directory), delay)
        print(f"| {label} | {state} | {_resume(directory, reference)} |", flush=True)
    directory = work / "twice"
    directory.mkdir()
    _kill_when(directory, lambda: _chunks(directory / "x.ckpt") >= 30)
    again = _kill_when(directory, lambda: _chunks(directory / "x.ckpt") >= 60, 0, "--resume")
    print(f"| 30 chunks, then again during --resume at 60 | {again} | "
          f"{_resume(directory, reference)} |")  # fmt: skip


if __name__ == "__main__":
    main()
