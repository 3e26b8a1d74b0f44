"""The 100,000-case sweep: wall time, cases per second, peak memory (a benchmark, not a test).

    python benchmarks/sweep_100k.py [--cases 100000] [--workers 2] [--scheduler ADDRESS]

Runs ``python -m hubrod_sweep`` on a summaries-only prescribed alpha x beta sweep (N = 4,
the paper's Fig. 5 profile over tau in [0, 60], dt = 0.01, RK4), written to a NetCDF file
in a temporary directory, exactly as a user would. The run's stderr is a pseudo-terminal,
so its progress bar is on (echoed here when this script's stderr is a terminal). Peak
resident memory is sampled from /proc over the whole process tree (the command and every
worker process it starts), and the largest single process is taken from
``getrusage(RUSAGE_CHILDREN)``. Target: the tree under 2 GiB. The figures go to
``results/benchmarks/sweep_100k.json``.
"""

from __future__ import annotations

import argparse
import json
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

ROOT = Path(__file__).resolve().parents[1]
# Where the figures are written, relative to the repository root.
RESULT_FILE = ROOT / "results" / "benchmarks" / "sweep_100k.json"
# Values of beta in the grid; alpha gets cases // BETAS values.
BETAS = 100
# Memory target of the whole process tree [bytes].
MEMORY_TARGET = 2 << 30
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
dt = 0.01
save_dt = 0.05
method = "rk4"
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


def run(cases: int, workers: int, scheduler: str | None) -> dict:
    """Run the sweep once through the command line and measure it."""
    if cases % BETAS:
        raise SystemExit(f"--cases must be a multiple of {BETAS}")
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "study.toml"
        study.write_text(STUDY.format(cases=cases, alphas=cases // BETAS, betas=BETAS))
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
    }


def main() -> None:
    """Command line of the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--scheduler", help="run on this dask scheduler instead")
    parser.add_argument("--output", type=Path, default=RESULT_FILE)
    args = parser.parse_args()
    import hubrod_sweep

    figures = run(args.cases, args.workers, args.scheduler)
    record = {
        "hubrod_sweep_version": hubrod_sweep.__version__,
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "study": STUDY.format(cases=args.cases, alphas=args.cases // BETAS, betas=BETAS),
        **figures,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")
    gib = figures["peak_rss_process_tree_bytes"] / 2**30
    print(
        f"{args.cases} cases in {figures['wall_seconds']:.1f} s, "
        f"{figures['cases_per_second']:.0f} cases/s, peak RSS (process tree) {gib:.2f} GiB "
        f"-> {args.output}"
    )


if __name__ == "__main__":
    main()
