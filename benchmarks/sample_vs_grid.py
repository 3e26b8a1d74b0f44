"""A sampled design against a grid of as many cases: wall time side by side (a benchmark).

    python benchmarks/sample_vs_grid.py [--cases 131072] [--repeats 3] [--workers 2]

Both are summaries-only prescribed studies (N = 4, modal method, steps of 0.125 over tau in
[0, 60]) run with ``python -m hubrod_sweep`` to a NetCDF file in a temporary directory, as
a user would: the grid is the alpha x beta sweep of ``sweep_100k.py`` (one speed profile,
every case its own rod), the sample a scrambled Sobol design over alpha, beta, delta,
gamma0 and T (every case its own rod and its own profile, so nothing is shared between
cases). A Sobol design takes a power of two points: ``--cases`` is rounded to one. The two
runs alternate (sample, grid, sample, grid, ...) after one warm-up of each, so that a drift
of the machine's speed touches both; each pair gives one ratio, and the medians of the times
and of the ratios are printed (goal: the sample within 1.5 times the grid).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL = 1.5  # the sample's wall time over the grid's, at most
BETAS = 128  # values of beta in the grid; alpha gets cases // BETAS

COMMON = """\
[study]
name = "{name}"
scene = "prescribed"
store = "summary"
[time]
t_end = 60.0
dt = 0.125
save_dt = 0.125
integrator = "modal"
"""
GRID = (
    COMMON
    + """\
[system]
delta = 0.1
N = 4
[motion]
gamma0 = 0.2
T = 15.0
[sweep]
alpha = {{ start = 0.0, stop = 1.0, num = {alphas} }}
beta = {{ start = 0.1, stop = 1.0, num = {betas} }}
"""
)
SAMPLE = (
    COMMON
    + """\
[system]
N = 4
[sample]
design = "sobol"
n = {n}
seed = 1
alpha = {{ low = 0.0, high = 1.0 }}
beta = {{ low = 0.1, high = 1.0 }}
delta = {{ low = 0.0, high = 0.5 }}
gamma0 = {{ low = 0.05, high = 0.5 }}
T = {{ low = 2.0, high = 30.0, scale = "log" }}
"""
)


def run(study: Path, workers: int) -> float:
    """Wall time [s] of one run of ``study`` through the command line."""
    command = [sys.executable, "-m", "hubrod_sweep", str(study), "--quiet",
               "--workers", str(workers), "--output", str(study.with_suffix(".nc"))]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1 << 17)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    n = 1 << round(math.log2(args.cases))
    with tempfile.TemporaryDirectory() as tmp:
        grid, sample = Path(tmp) / "grid.toml", Path(tmp) / "sample.toml"
        grid.write_text(GRID.format(name="grid", alphas=n // BETAS, betas=BETAS))
        sample.write_text(SAMPLE.format(name="sample", n=n))
        run(sample, args.workers), run(grid, args.workers)  # warm-up: caches, compiled kernels
        times: dict[str, list[float]] = {"sample": [], "grid": []}
        for _ in range(args.repeats):
            times["sample"].append(run(sample, args.workers))
            times["grid"].append(run(grid, args.workers))
            print(f"sample {times['sample'][-1]:.1f} s, grid {times['grid'][-1]:.1f} s", flush=True)
    ratios = [s / g for s, g in zip(times["sample"], times["grid"], strict=True)]
    ratio = statistics.median(ratios)
    print(f"{n} cases, {args.workers} workers: sample {statistics.median(times['sample']):.1f} s, "
          f"grid {statistics.median(times['grid']):.1f} s (medians); ratio {ratio:.2f} "
          f"(median of {len(ratios)} pairs, goal <= {GOAL})")  # fmt: skip
    return 0 if ratio <= GOAL else 1


if __name__ == "__main__":
    sys.exit(main())
