"""The 100,000-case sweep: wall time, cases per second, peak memory (a benchmark, not a test).

    python benchmarks/sweep_100k.py [--cases 100000] [--workers 2] [--scheduler ADDRESS]

Runs ``python -m hubrod_sweep`` on a summaries-only prescribed alpha x beta sweep (N = 4,
the paper's Fig. 5 profile over tau in [0, 60]; by default the modal method with steps of
0.125, ``--method rk4 --dt 0.01`` gives the earlier RK4 figure), written to a NetCDF file in
a temporary directory, exactly as a user would. The run's stderr is a pseudo-terminal, so
its progress bar is on (echoed here when this script's stderr is a terminal). Peak
resident memory is sampled from /proc over the whole process tree (the command and every
worker process it starts), and the largest single process is taken from
``getrusage(RUSAGE_CHILDREN)``. Targets: at most 30 s wall, the tree under 2 GiB, and the
summaries within a relative error of 1e-5: the error is measured on ``--check`` random
cases of the written file against a reference (modal method, steps of 0.002, whose own
error is checked on a few cases against RK4 at dt = 0.0005, an independent kernel). The
figures go to ``results/benchmarks/sweep_100k.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import pty
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hubrod_sweep.execute.worker import simulate

ROOT = Path(__file__).resolve().parents[1]
# Where the figures are written, relative to the repository root.
RESULT_FILE = ROOT / "results" / "benchmarks" / "sweep_100k.json"
# Values of beta in the grid; alpha gets cases // BETAS values.
BETAS = 100
# Memory target of the whole process tree [bytes].
MEMORY_TARGET = 2 << 30
# Wall-time target of the sweep [s] and the relative error its summaries must meet.
WALL_TARGET = 30.0
ERROR_TARGET = 1e-5
# Step of the reference solution (modal method) and of its independent RK4 check.
REFERENCE_DT = 0.002
RK4_CHECK_DT = 0.0005
# Cases of the reference checked against RK4 (each costs ~0.1 s).
RK4_CHECKS = 5
# Summaries compared.
SUMMARIES = ("tip_v_max", "tip_w_max", "root_mv_max", "root_mw_max", "root_moment_max")
# Load average below which --wait-idle starts the run, and how long it waits at most [s].
IDLE_LOAD = 0.6
IDLE_WAIT = 900
# Seconds between two samples of the process tree's memory.
SAMPLE_SECONDS = 0.2
# Page size for /proc/<pid>/statm [bytes].
PAGE = os.sysconf("SC_PAGE_SIZE")
# Control sequences and carriage returns of the progress bar, stripped from its last line.
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")

STUDY = """\
[study]
name = "sweep_{cases}"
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
dt = {dt}
save_dt = {save_dt}
integrator = "{method}"
[sweep]
alpha = {{ start = 0.0, stop = 1.0, num = {alphas} }}
beta = {{ start = 0.0, stop = 1.0, num = {betas} }}
"""


def _children() -> dict[int, list[int]]:
    """Parent pid -> child pids, from /proc."""
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
        tree.setdefault(ppid, []).append(int(entry))
    return tree


def tree_rss(root: int) -> tuple[int, int]:
    """Summed resident memory of ``root`` and its descendants [bytes], and their count."""
    tree, todo, total, count = _children(), [root], 0, 0
    while todo:
        pid = todo.pop()
        todo.extend(tree.get(pid, ()))
        try:
            with open(f"/proc/{pid}/statm") as f:
                total += int(f.read().split()[1]) * PAGE
            count += 1
        except OSError:  # a process that just ended
            pass
    return total, count


class TreeSampler:
    """Peak summed resident memory of a process tree, sampled in a thread."""

    def __init__(self, root: int) -> None:
        self.root, self.peak, self.most_processes = root, 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            rss, count = tree_rss(self.root)
            self.peak = max(self.peak, rss)
            self.most_processes = max(self.most_processes, count)
            self._stop.wait(SAMPLE_SECONDS)

    def start(self) -> TreeSampler:
        """Start sampling."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop sampling."""
        self._stop.set()
        self._thread.join()


def _drain(fd: int, lines: list[str], echo: bool) -> None:
    """Read the child's terminal until it closes; keep its last lines (bar redraws)."""
    buffer, redraws = "", 0
    while True:
        try:
            data = os.read(fd, 4096)
        except OSError:
            break
        if not data:
            break
        text = data.decode(errors="replace")
        if echo:
            sys.stderr.write(text)
            sys.stderr.flush()
        redraws += text.count("\r[")
        buffer = (buffer + text)[-4096:]
    lines.append(f"redraws: {redraws}")
    lines.extend(ANSI.sub("", part).strip() for part in re.split(r"[\r\n]", buffer) if part)


def study_text(cases: int, method: str, dt: float) -> str:
    """The benchmark's study (samples every step: the summaries are all it stores)."""
    return STUDY.format(
        cases=cases, alphas=cases // BETAS, betas=BETAS, method=method, dt=dt, save_dt=dt
    )


def run(cases: int, workers: int, scheduler: str | None, text: str, check: int) -> dict:
    """Run the sweep once through the command line and measure it."""
    if cases % BETAS:
        raise SystemExit(f"--cases must be a multiple of {BETAS}")
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "study.toml"
        study.write_text(text)
        output = Path(tmp) / "sweep.nc"
        argv = [sys.executable, "-m", "hubrod_sweep", str(study), "--output", str(output)]
        argv += ["--scheduler", scheduler] if scheduler else ["--workers", str(workers)]
        master, slave = pty.openpty()
        lines: list[str] = []
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        load_before = os.getloadavg()[0]
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=slave, text=True, env=env)
        os.close(slave)
        reader = threading.Thread(target=_drain, args=(master, lines, sys.stderr.isatty()))
        reader.start()
        sampler = TreeSampler(proc.pid).start()
        stdout, _ = proc.communicate()
        wall = time.perf_counter() - t0
        sampler.stop()
        reader.join(timeout=10)
        os.close(master)
        if proc.returncode != 0:
            raise SystemExit(f"the sweep failed ({proc.returncode}): {stdout}{lines[-3:]}")
        size = output.stat().st_size
        accuracy = check_accuracy(output, check) if check > 0 else {"checked_cases": 0}
    largest = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # Linux: kB
    return {
        "cases": cases,
        "workers": None if scheduler else workers,
        "scheduler": scheduler,
        "wall_seconds": wall,
        "cases_per_second": cases / wall,
        "peak_rss_process_tree_bytes": sampler.peak,
        "peak_rss_largest_process_bytes": largest,
        "processes_in_tree": sampler.most_processes,
        "memory_target_bytes": MEMORY_TARGET,
        "meets_memory_target": sampler.peak < MEMORY_TARGET,
        "file_bytes": size,
        "summary_line": stdout.strip(),
        "progress_bar_redraws": int(lines[0].split()[-1]) if lines else 0,
        "progress_bar_last_line": next((x for x in reversed(lines) if "cases/s" in x), None),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg()[0],
        "wall_target_seconds": WALL_TARGET,
        "meets_wall_target": wall <= WALL_TARGET,
        **accuracy,
    }


def check_accuracy(output: Path, count: int) -> dict:
    """Relative error of the written summaries on ``count`` random cases, vs a reference."""
    import numpy as np
    import xarray as xr

    from hubrod_sweep import api
    from hubrod_sweep.methods import modal as fixed_axes

    with xr.open_dataset(output) as ds:
        ds = ds.load()
    prepared = api.prepare(_study_dict(ds))
    grid = prepared.grid
    rng = np.random.default_rng(0)
    picks = rng.choice(grid.n_cases, size=min(count, grid.n_cases), replace=False)
    cases = [grid.case_inputs(int(i)) for i in picks]
    fine = [{**c, "dt": REFERENCE_DT, "save_dt": REFERENCE_DT} for c in cases]
    ref = fixed_axes.run_batch(fine, [*SUMMARIES, "status"])
    flat = {name: ds[name].values.reshape(-1) for name in SUMMARIES}
    errors = np.max([np.abs(flat[n][picks] - ref[n]) / ref[n] for n in SUMMARIES], axis=0)
    # the reference against an independent kernel (RK4 peaks are step maxima: O(dt^2))
    rk4_gap = 0.0
    for case in fine[:RK4_CHECKS]:
        rk4 = simulate("prescribed", {**case, "integrator": "rk4", "dt": RK4_CHECK_DT})
        j = fine.index(case)
        gap = max(abs(rk4[n] - ref[n][j]) / ref[n][j] for n in SUMMARIES)
        rk4_gap = max(rk4_gap, float(gap))
    return {
        "checked_cases": int(picks.size),
        "max_relative_error_of_summaries": float(errors.max()),
        "median_relative_error_of_summaries": float(np.median(errors)),
        "error_target": ERROR_TARGET,
        "meets_error_target": bool(errors.max() <= ERROR_TARGET),
        "reference": f"modal method, dt = save_dt = {REFERENCE_DT}",
        "reference_vs_rk4_max_relative_gap": rk4_gap,
        "rk4_check_dt": RK4_CHECK_DT,
    }


def _study_dict(ds) -> dict:
    """The study the file was written from, as a dict (its text is in the attributes)."""
    import tomllib

    return tomllib.loads(ds.attrs["study_text"])


def wait_idle() -> float:
    """Wait (at most IDLE_WAIT s) until the 1-minute load average falls below IDLE_LOAD."""
    start = time.monotonic()
    while os.getloadavg()[0] > IDLE_LOAD and time.monotonic() - start < IDLE_WAIT:
        time.sleep(5)
    return os.getloadavg()[0]


def main() -> None:
    """Command line of the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--scheduler", help="run on this dask scheduler instead")
    parser.add_argument("--output", type=Path, default=RESULT_FILE)
    parser.add_argument("--method", default="modal", help="time integration method")
    parser.add_argument("--dt", type=float, default=0.125, help="time step (= save_dt)")
    parser.add_argument("--check", type=int, default=200, help="cases checked for accuracy")
    parser.add_argument("--wait-idle", action="store_true", help="wait for a quiet machine")
    args = parser.parse_args()
    import hubrod_sweep

    if args.wait_idle:
        wait_idle()
    text = study_text(args.cases, args.method, args.dt)
    figures = run(args.cases, args.workers, args.scheduler, text, args.check)
    record = {
        "hubrod_sweep_version": hubrod_sweep.__version__,
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "study": text,
        **figures,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")
    gib = figures["peak_rss_process_tree_bytes"] / 2**30
    print(
        f"{args.cases} cases in {figures['wall_seconds']:.1f} s, "
        f"{figures['cases_per_second']:.0f} cases/s, peak RSS (process tree) {gib:.2f} GiB, "
        f"max relative error of the summaries "
        f"{figures.get('max_relative_error_of_summaries', math.nan):.2g}"
        f" ({figures['checked_cases']} cases) -> {args.output}"
    )


if __name__ == "__main__":
    main()
