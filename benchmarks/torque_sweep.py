"""The 10,000-case torque summaries sweep on 1 and 2 workers (a benchmark, not a test).

    python benchmarks/torque_sweep.py [--rounds 5] [--check 12] [--main-python PYTHON]
                                      [--wait-idle S]

The study (``STUDY``): the torque scene by the exponential method at N 4, summaries only
(``store = "summary"``), E0 x eta_h x alpha x beta with 10 values each (E0 0.2-1, eta_h 5-20,
alpha 0-1, beta 0.2-1; delta 0.1, d/L 0.01), a pulse of T 10 over tau in [0, 15], dt = save_dt
= 0.05.

- Error: on ``--check`` random cases of the grid, the largest |tip - tip_ref| over the stored
  samples over the largest |tip_ref|, for tip_v and tip_w, the larger kept (as
  ``precision_common.py``), against the same case at dt / 16, whose own error is measured
  against dt / 32; and the relative error of the residual amplitude there. (The ``*_max``
  peaks are the largest over the steps, so they differ from the continuous peaks by the
  step's O(dt^2) sampling, which no step this size brings to 1e-6; their relative difference
  from the reference's is recorded too.)
- Time: each round runs the study on 1 and on 2 workers (threads or processes as the engine
  chooses by default), the order alternating from round to round, each in a fresh process:
  the run (``api.execute``: its workers, the chunks, the NetCDF file; a fresh process's
  first run also imports dask and loads the kernels), the same run again in that process,
  and, in another fresh process, the whole command ``python -m hubrod_sweep`` (imports and
  the study's checks too).
  Medians over the rounds, the spread (min-max) and the median of the rounds' 1 / 2 ratios.
- ``--main-python``: the Python of another checkout's install (e.g. the main branch's venv)
  runs the same study once on each worker count (the same child code, its own package),
  and its NetCDF file is compared with this code's: the largest relative difference of
  every variable.

``--wait-idle S``: wait up to S seconds for two free cores before the rounds. Figures go to
``results/benchmarks/torque_sweep.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULT_FILE = ROOT / "results" / "benchmarks" / "torque_sweep.md"
# Targets: wall time of the run on 2 workers [s], its speed-up over 1 worker, the error.
WALL_TARGET = 3.0
SPEEDUP_TARGET = 1.7
ERROR_TARGET = 1e-6
# Step refinements of the reference and of its own check.
REFINE, REFINE_CHECK = 16, 32
# Parallel capacity (``parallel_capacity``) at which --wait-idle starts, seconds between looks.
IDLE_CAPACITY = 1.8
IDLE_POLL = 10.0
# Iterations of the loop that measures the machine's parallel capacity (~0.1 s a thread).
CAPACITY_LOOP = 60_000_000
STUDY = """\
[study]
name = "torque_sweep"
scene = "torque"
store = "summary"
[system]
delta = 0.1
d_over_l = 0.01
N = 4
[torque]
T = 10.0
[time]
t_end = 15.0
dt = 0.05
save_dt = 0.05
integrator = "exponential"
[sweep]
E0 = { start = 0.2, stop = 1.0, num = 10 }
eta_h = { start = 5.0, stop = 20.0, num = 10 }
alpha = { start = 0.0, stop = 1.0, num = 10 }
beta = { start = 0.2, stop = 1.0, num = 10 }
"""
SUMMARIES = ("tip_v_max", "tip_w_max", "root_mv_max", "root_mw_max")


def child(study: str, workers: int, output: str, kind: str) -> None:
    """Run the study in this process and print the phases' seconds as JSON (``kind``:
    "auto", the engine's choice of worker kind, or "threads" or "processes")."""
    start = time.perf_counter()
    from hubrod_sweep import api

    imported = time.perf_counter()
    prepared = api.prepare(study)
    ready = time.perf_counter()
    processes = None if kind == "auto" else kind == "processes"
    ds, summary = api.execute(prepared, output=output, workers=workers, processes=processes)
    ds.close()
    done = time.perf_counter()
    ds, _ = api.execute(prepared, output=output, workers=workers, processes=processes)
    ds.close()
    again = time.perf_counter() - done
    print(json.dumps({
        "import": imported - start, "prepare": ready - imported, "run": done - ready,
        "again": again,
        "cases": summary.n_cases, "failed": summary.failed, "line": summary.line(),
        "processes": processes if processes is not None else _chosen(prepared, workers),
    }))  # fmt: skip


def _chosen(prepared, workers: int) -> bool:
    from hubrod_sweep.plan import chunks

    return chunks.choose_processes(prepared.grid, workers)


def run_child(python: str, study: Path, workers: int, output: Path, kind: str = "auto") -> dict:
    """``child`` in a fresh process of ``python``."""
    command = [python, str(Path(__file__).resolve()), "--child", str(study), str(workers)]
    done = subprocess.run([*command, str(output), kind], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def run_cli(study: Path, workers: int, output: Path) -> float:
    """Wall time of ``python -m hubrod_sweep`` on the study [s]."""
    start = time.perf_counter()
    command = [sys.executable, "-m", "hubrod_sweep", str(study), "--output", str(output)]
    subprocess.run([*command, "--workers", str(workers), "--quiet"], check=True)
    return time.perf_counter() - start


def tip_error(out: dict, ref: dict) -> float:
    """Largest |tip - tip_ref| over the largest |tip_ref|, tip_v and tip_w, the larger."""
    import numpy as np

    return max(
        float(np.abs(out[k] - ref[k]).max() / np.abs(ref[k]).max()) for k in ("tip_v", "tip_w")
    )


def errors(study: Path, n_check: int, seed: int = 1) -> dict:
    """The error figures of the module docstring on ``n_check`` random cases."""
    import numpy as np

    from hubrod_sweep import api
    from hubrod_sweep.execute.worker import simulate

    grid = api.prepare(study).grid
    picks = np.random.default_rng(seed).choice(grid.n_cases, n_check, replace=False)
    worst = {"tip": 0.0, "reference": 0.0, "residual": 0.0, "peaks": 0.0}
    for i in picks.tolist():
        case = grid.case_inputs(i)
        dt = float(case["dt"])
        out = simulate("torque", case)
        ref = simulate("torque", {**case, "dt": dt / REFINE})
        ref2 = simulate("torque", {**case, "dt": dt / REFINE_CHECK})
        worst["tip"] = max(worst["tip"], tip_error(out, ref))
        worst["reference"] = max(worst["reference"], tip_error(ref, ref2))
        res = abs(out["residual_amplitude"] / ref["residual_amplitude"] - 1.0)
        worst["residual"] = max(worst["residual"], res)
        peaks = max(abs(out[k] / ref[k] - 1.0) for k in SUMMARIES)
        worst["peaks"] = max(worst["peaks"], peaks)
    return {**worst, "cases": n_check}


def compare(path_a: Path, path_b: Path) -> dict[str, float]:
    """Largest relative difference of every variable the two output files share (inf where
    their NaNs differ)."""
    import numpy as np
    import xarray as xr

    out = {}
    with xr.open_dataset(path_a) as a, xr.open_dataset(path_b) as b:
        for name in (v for v in a.data_vars if v in b.data_vars):
            x, y = a[name].values.astype(float), b[name].values.astype(float)
            if not np.array_equal(np.isnan(x), np.isnan(y)):
                out[name] = float("inf")
                continue
            both = ~np.isnan(x)
            scale = np.maximum(np.abs(x[both]), np.finfo(float).tiny)
            out[name] = float((np.abs(x[both] - y[both]) / scale).max(initial=0.0))
    return out


def parallel_capacity(repeats: int = 3) -> float:
    """How much faster two threads do twice the work of one, here and now: a trivial numba
    loop that holds no GIL, timed in one thread and in two at once (2.0 on two idle cores;
    1.0 when the machine gives this process one core's worth, whatever its threads)."""
    import threading

    import numba

    @numba.njit(nogil=True, cache=False)
    def spin(n):
        s = 0.0
        for i in range(n):
            s += (i % 7) * 1e-9
        return s

    spin(10)
    ratios = []
    for _ in range(repeats):
        start = time.perf_counter()
        spin(CAPACITY_LOOP)
        one = time.perf_counter() - start
        threads = [threading.Thread(target=spin, args=(CAPACITY_LOOP,)) for _ in range(2)]
        start = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        ratios.append(2.0 * one / (time.perf_counter() - start))
    return statistics.median(ratios)


def wait_idle(seconds: float) -> float:
    """Wait up to ``seconds`` for two free cores (``parallel_capacity`` >= IDLE_CAPACITY)."""
    end = time.monotonic() + seconds
    while parallel_capacity(1) < IDLE_CAPACITY and time.monotonic() < end:
        time.sleep(IDLE_POLL)
    return os.getloadavg()[0]


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} ({min(values):.3f}-{max(values):.3f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--check", type=int, default=12, help="cases of the error check")
    parser.add_argument("--main-python", help="Python of another install to time and compare")
    parser.add_argument("--wait-idle", type=float, default=0.0, metavar="S")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), args.child[2], args.child[3])
        return
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        study = work / "torque_sweep.toml"
        study.write_text(STUDY)
        error = errors(study, args.check)
        print(f"error {error}", flush=True)
        load_before = wait_idle(args.wait_idle) if args.wait_idle else os.getloadavg()[0]
        capacity_before = parallel_capacity()
        runs: dict[int, list[dict]] = {1: [], 2: []}
        other: list[dict] = []  # 2 workers of the kind the engine does not choose
        cli: dict[int, list[float]] = {1: [], 2: []}
        for r in range(args.rounds):
            order = (1, 2) if r % 2 == 0 else (2, 1)
            for k in order:
                runs[k].append(run_child(sys.executable, study, k, work / f"w{k}.nc"))
            kind = "threads" if runs[2][-1]["processes"] else "processes"
            other.append(run_child(sys.executable, study, 2, work / "other.nc", kind))
            for k in order:
                cli[k].append(run_cli(study, k, work / f"cli{k}.nc"))
            print(f"round {r}: run {[runs[k][-1]['run'] for k in (1, 2)]}, "
                  f"command {[cli[k][-1] for k in (1, 2)]}", flush=True)  # fmt: skip
        load_after = os.getloadavg()[0]
        capacity = (capacity_before, parallel_capacity())
        main_runs, differences = {}, None
        if args.main_python:
            for k in (1, 2):
                main_runs[k] = run_child(args.main_python, study, k, work / f"main{k}.nc")
            differences = compare(work / "main2.nc", work / "w2.nc")
    loads = (load_before, load_after, *capacity)
    write_report(args, error, runs, other, cli, main_runs, differences, loads)


def write_report(args, error, runs, other, cli, main_runs, differences, loads) -> None:
    """results/benchmarks/torque_sweep.md."""
    run = {k: [r["run"] for r in runs[k]] for k in (1, 2)}
    ratio_run = [a / b for a, b in zip(run[1], run[2], strict=True)]
    warm = {k: [r["again"] for r in runs[k]] for k in (1, 2)}
    ratio_warm = [a / b for a, b in zip(warm[1], warm[2], strict=True)]
    ratio_cli = [a / b for a, b in zip(cli[1], cli[2], strict=True)]
    prep = [r["prepare"] for k in (1, 2) for r in runs[k]]
    imports = [r["import"] for k in (1, 2) for r in runs[k]]
    median_2 = statistics.median(run[2])
    verdict = (
        f"2 workers: {median_2:.2f} s (target <= {WALL_TARGET:g} s: "
        f"{'met' if median_2 <= WALL_TARGET else 'missed'}); 1 / 2 workers "
        f"{statistics.median(ratio_run):.2f}x in a fresh process, "
        f"{statistics.median(ratio_warm):.2f}x run again (target >= {SPEEDUP_TARGET:g}x: "
        f"{'met' if statistics.median(ratio_run) >= SPEEDUP_TARGET else 'missed'}, "
        f"{'met' if statistics.median(ratio_warm) >= SPEEDUP_TARGET else 'missed'})"
    )
    lines = [
        "# 10,000-case torque summaries sweep, 1 and 2 workers",
        "",
        "Written by `benchmarks/torque_sweep.py` (its docstring says what is measured):",
        "",
        f"    python benchmarks/torque_sweep.py --rounds {args.rounds} --check {args.check}"
        + (" --main-python PYTHON" if args.main_python else ""),
        "",
        'Study: torque scene, exponential method, N 4, `store = "summary"`, E0 x eta_h x alpha'
        " x beta, 10 values each (10,000 cases), T 10, tau in [0, 15], dt = save_dt = 0.05.",
        "",
        f"Error (on {error['cases']} random cases, against dt / {REFINE}): tip "
        f"{error['tip']:.2g} (target <= {ERROR_TARGET:g}); the reference's own against dt / "
        f"{REFINE_CHECK}: {error['reference']:.2g}; residual amplitude {error['residual']:.2g} "
        f"relative; the step-sampled peaks differ from the reference's by up to "
        f"{error['peaks']:.2g} relative.",
        "",
        f"Machine: {os.cpu_count()} cores, Python {platform.python_version()}, load average "
        f"{loads[0]:.2f} before the rounds and {loads[1]:.2f} after, shared with other jobs."
        " Two threads of a numba loop without the GIL ran "
        f"{loads[2]:.2f}x and {loads[3]:.2f}x as fast as one, before and after the rounds"
        " (2 on two free cores): the most any 2-worker run could gain here.",
        "",
        f"Times [s], median (min-max) over {args.rounds} interleaved rounds, each run in a fresh"
        " process:",
        "",
        f"The engine chose {'processes' if runs[2][0]['processes'] else 'threads'} for 2 workers.",
        "",
        "| | 1 worker | 2 workers | 1 / 2 (median of rounds) |",
        "| --- | --- | --- | --- |",
        f"| run (`api.execute`) | {spread(run[1])} | {spread(run[2])} | "
        f"{statistics.median(ratio_run):.2f} ({min(ratio_run):.2f}-{max(ratio_run):.2f}) |",
        f"| the run again in the same process | {spread(warm[1])} | {spread(warm[2])} | "
        f"{statistics.median(ratio_warm):.2f} ({min(ratio_warm):.2f}-{max(ratio_warm):.2f}) |",
        f"| run, 2 workers as {'threads' if other[0]['processes'] is False else 'processes'} "
        f"(not the engine's choice) | | {spread([r['run'] for r in other])} | "
        f"{statistics.median([a / r['run'] for a, r in zip(run[1], other, strict=True)]):.2f} |",
        f"| whole command | {spread(cli[1])} | {spread(cli[2])} | "
        f"{statistics.median(ratio_cli):.2f} ({min(ratio_cli):.2f}-{max(ratio_cli):.2f}) |",
        "",
        f"Besides the run: imports {spread(imports)}, the study's validation and step checks "
        f"(`api.prepare`) {spread(prep)}.",
        "",
        verdict,
    ]
    if main_runs:
        lines += [
            "",
            "The same child code on the other install (`--main-python`), one run each: run "
            f"{main_runs[1]['run']:.3f} s on 1 worker, {main_runs[2]['run']:.3f} s on 2; "
            f"prepare {main_runs[1]['prepare']:.3f} s, {main_runs[2]['prepare']:.3f} s. "
            f"Against its 2-worker run, this code's is {main_runs[2]['run'] / median_2:.1f}x "
            "faster (median).",
            "",
            "Largest relative difference of every variable of the two 2-worker files: "
            + ", ".join(f"{k} {v:.2g}" for k, v in differences.items())
            + ".",
        ]
    RESULT_FILE.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
