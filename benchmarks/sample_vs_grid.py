"""A sampled design against a grid of as many cases: wall time side by side (a benchmark).

    python benchmarks/sample_vs_grid.py [--cases 131072] [--repeats 3] [--workers 2]
    python benchmarks/sample_vs_grid.py --split [--cases 4096]   (in one process: where it goes)

Both are summaries-only prescribed studies (N = 4, modal method, steps of 0.125 over tau in
[0, 60]) run with ``python -m hubrod_sweep`` to a NetCDF file in a temporary directory, as
a user would: the grid is the alpha x beta sweep of ``sweep_100k.py`` (one speed profile,
every case its own rod), the sample a scrambled Sobol design over alpha, beta, delta,
gamma0 and T (every case its own rod and its own profile, so nothing is shared between
cases). A Sobol design takes a power of two points: ``--cases`` is rounded to one. The two
runs alternate (sample, grid, sample, grid, ...) after one warm-up of each, so that a drift
of the machine's speed touches both; each pair gives one ratio, and the medians of the times
and of the ratios are printed (goal: the sample within 1.5 times the grid). Writes
``results/benchmarks/sample_vs_grid.md``.

``--split`` times, in one process and interleaved, ``methods.modal.run_batch`` on the
sample's and the grid's cases (the sample in both kernel layouts) and the sample's forcing
tables alone (``PROFILE_BLOCK`` profiles per call, as the batch makes them), and writes
``results/benchmarks/sample_vs_grid_split.md``.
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


RECORD = Path(__file__).resolve().parents[1] / "results" / "benchmarks"
SUMMARIES = ["tip_v_max", "tip_w_max", "root_mv_max", "root_mw_max", "status"]


def _columns(n: int, sampled: bool) -> dict:
    """The cases of the grid or of the sample as ``run_batch`` columns."""
    import numpy as np
    from scipy.stats import qmc

    x = qmc.Sobol(5, seed=1).random(n)
    alpha, beta = x[:, 0], 0.1 + 0.9 * x[:, 1]
    if sampled:
        delta, gamma0 = 0.5 * x[:, 2], 0.05 + 0.45 * x[:, 3]
        T = 2.0 * 15.0 ** x[:, 4]  # log scale over [2, 30]
    else:
        delta, gamma0, T = np.full(n, 0.1), np.full(n, 0.2), np.full(n, 15.0)
    same = {"N": 4, "model": "galerkin", "dt": 0.125, "save_dt": 0.125, "t_end": 60.0}
    return {"alpha": alpha, "beta": beta, "delta": delta, "gamma0": gamma0, "T": T,
            **{k: np.full(n, v) for k, v in same.items()}}  # fmt: skip


def split(n: int, rounds: int = 5) -> str:
    """Where a sample's time goes, against the grid's, in one process (module docstring)."""
    import numpy as np

    from hubrod_sweep.kernels.modal.case_lanes import (
        CASE_LANE_BLOCKS,
        MODE_LANES,
        OWN_TABLE_LANES,
    )
    from hubrod_sweep.methods import modal

    sample, grid = _columns(n, True), _columns(n, False)
    profiles = np.column_stack([sample[k] for k in modal.PROFILE_KEYS])

    def tables():
        for b in range(0, n, modal.PROFILE_BLOCK):
            modal.forcing_tables(profiles[b : b + modal.PROFILE_BLOCK], with_theta=False)

    runs = {
        "grid (one profile; case lanes)": lambda: modal.run_batch(grid, SUMMARIES),
        "sample, mode lanes": lambda: modal.run_batch(sample, SUMMARIES, layout=MODE_LANES),
        "sample, case lanes": lambda: modal.run_batch(sample, SUMMARIES, layout=CASE_LANE_BLOCKS),
        "sample, own-table lanes": lambda: modal.run_batch(
            sample, SUMMARIES, layout=OWN_TABLE_LANES
        ),
        "sample's forcing tables alone": tables,
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for fn in runs.values():
        fn()  # compile and warm
    for _ in range(rounds):
        for name, fn in runs.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    lines = [
        f"# A sample's time against a grid's, in one process ({n} cases, N 4, modal, summaries)",
        "",
        f"`python benchmarks/sample_vs_grid.py --split --cases {n}`: {rounds} interleaved "
        "rounds, median (min-max) per case.",
        "",
        "| run | per case | range |",
        "| --- | --- | --- |",
    ]
    for name, ts in times.items():
        lines.append(f"| {name} | {1e6 * statistics.median(ts) / n:.1f} us | "
                     f"{1e6 * min(ts) / n:.1f}-{1e6 * max(ts) / n:.1f} us |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1 << 17)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--split", action="store_true", help="where the time goes, in-process")
    args = parser.parse_args()
    n = 1 << round(math.log2(args.cases))
    if args.split:
        text = split(n)
        (RECORD / "sample_vs_grid_split.md").write_text(text, encoding="utf-8")
        print(text)
        return 0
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
    summary = (
        f"{n} cases, {args.workers} workers: sample {statistics.median(times['sample']):.1f} s, "
        f"grid {statistics.median(times['grid']):.1f} s (medians); ratio {ratio:.2f} "
        f"(median of {len(ratios)} pairs, goal <= {GOAL})"
    )
    print(summary)
    pairs = ", ".join(f"{s:.1f} / {g:.1f} s" for s, g in zip(times["sample"], times["grid"],
                                                             strict=True))  # fmt: skip
    (RECORD / "sample_vs_grid.md").write_text(
        "# A Sobol sample against a grid of as many cases, through the command line\n\n"
        f"`python benchmarks/sample_vs_grid.py --cases {n} --repeats {args.repeats} "
        f"--workers {args.workers}`\n\n{summary}.\n\nPairs (sample / grid): {pairs}.\n",
        encoding="utf-8",
    )
    return 0 if ratio <= GOAL else 1


if __name__ == "__main__":
    sys.exit(main())
