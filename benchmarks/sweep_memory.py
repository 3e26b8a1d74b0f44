"""Memory and throughput of the sweep engine (run on demand, not part of the tests).

    python benchmarks/sweep_memory.py [--cases 20000] [--small 1000] [--skip-memory]

1. A summaries-only prescribed sweep of ``--cases`` cases (N = 4, tau in [0, 60],
   dt = 0.01), written to a NetCDF file as the command line does, on 1 worker, on 2 workers
   as the engine chooses by default (processes for a run this long) and on 2 threads:
   peak resident memory and cases per second. Target: under 1 GiB.
   Peak memory is sampled over the whole process tree (worker processes included).
2. A ``--small``-case sweep of the same cases on 1 worker and on 2 (threads, and processes):
   cases per second, the speed-up of 2 workers over 1 (target >= 1.7) and the share of
   worker time spent outside the compiled kernels (threads only: the solvers that
   ``scenes`` calls are wrapped with a timer).

Each configuration runs in a fresh Python process so that peak-memory figures do not mix.
The figures go to ``results/benchmarks/sweep_throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

# Where the figures are written, relative to the repository root.
RESULT_FILE = Path("results/benchmarks/sweep_throughput.json")
# Grid of the benchmark: alpha x beta, N = 4, the paper's Fig. 5 profile over tau in [0, 60].
BETAS = 100
# Memory target [bytes].
MEMORY_TARGET = 1 << 30
# Speed-up target of 2 workers over 1.
SPEEDUP_TARGET = 1.7
# Grid sizes of --quick (memory run, speed-up run): seconds, for checking the script works.
QUICK_CASES, QUICK_SMALL = 400, 100
# Seconds between two samples of the process tree's memory.
TREE_SAMPLE_SECONDS = 0.2
# With --wait-idle, a run starts only once this share of the CPUs is idle (other users).
IDLE_NEEDED = 0.9


def benchmark_study(cases: int, store: str) -> dict:
    """A prescribed alpha x beta sweep with ``cases`` cases (beta has BETAS values or fewer)."""
    betas = min(BETAS, cases)
    if cases % betas:
        raise SystemExit(f"--cases must be a multiple of {betas}")
    return {
        "study": {"name": f"bench_{cases}", "scene": "prescribed", "store": store},
        "system": {"delta": 0.1, "N": 4},
        "motion": {"gamma0": 0.2, "T": 15.0},
        "time": {"t_end": 60.0, "dt": 0.01, "save_dt": 0.05, "integrator": "rk4"},
        "sweep": {
            "alpha": {"start": 0.0, "stop": 1.0, "num": cases // betas},
            "beta": {"start": 0.0, "stop": 1.0, "num": betas},
        },
    }


class KernelClock:
    """Wraps the compiled solvers that ``scenes`` calls and adds up the time spent in them."""

    def __init__(self) -> None:
        from numba.core.registry import CPUDispatcher

        from hubrod_sweep.scenes import common as scenes

        self.seconds = 0.0
        self.calls = 0
        self._lock = threading.Lock()
        self.wrapped = []
        for name, obj in list(vars(scenes).items()):
            if isinstance(obj, CPUDispatcher) and name.endswith("_solve"):
                setattr(scenes, name, self._wrap(obj))
                self.wrapped.append(name)

    def _wrap(self, kernel):
        def timed(*args):
            t0 = time.perf_counter()
            try:
                return kernel(*args)
            finally:
                dt = time.perf_counter() - t0
                with self._lock:
                    self.seconds += dt
                    self.calls += 1

        return timed


def peak_rss_bytes() -> dict:
    """Peak resident set size of this process and of its largest waited-for child [bytes]."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kB
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    return {"self": own, "children": children}


def cpu_seconds() -> float:
    """User + system CPU time of this process and its waited-for children [s]."""
    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        usage = resource.getrusage(who)
        total += usage.ru_utime + usage.ru_stime
    return total


class TreeMemory:
    """Samples the summed resident memory of this process and all its descendants."""

    def __init__(self, every: float = TREE_SAMPLE_SECONDS) -> None:
        import psutil

        self._me = psutil.Process()
        self.peak = 0
        self._every = every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _total(self) -> int:
        total = self._me.memory_info().rss
        for child in self._me.children(recursive=True):
            try:
                total += child.memory_info().rss
            except Exception:  # a child that just ended
                pass
        return total

    def _run(self) -> None:
        while not self._stop.is_set():
            self.peak = max(self.peak, self._total())
            self._stop.wait(self._every)

    def __enter__(self) -> TreeMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def one_run(cases: int, store: str, workers: int, mode: str) -> dict:
    """Run one configuration in this process and measure it (the child side).

    ``mode`` is ``threads``, ``processes`` or ``auto`` (the engine's default choice).
    """
    from hubrod_sweep import api
    from hubrod_sweep.plan import chunks

    prepared = api.prepare(benchmark_study(cases, store))
    processes = {"threads": False, "processes": True, "auto": None}[mode]
    chosen = chunks.choose_processes(prepared.grid, workers) if processes is None else processes
    clock = None if chosen else KernelClock()
    # compile or load the kernels before timing (cache=True makes this a load)
    api.run(benchmark_study(1, store) | {"sweep": {}}, workers=1)
    if clock is not None:
        clock.seconds, clock.calls = 0.0, 0
    load_before = os.getloadavg()[0]
    cpu_before = cpu_seconds()
    with tempfile.TemporaryDirectory() as tmp, TreeMemory() as tree:
        t0 = time.perf_counter()
        ds, _ = api.execute(
            prepared, output=Path(tmp) / "bench.nc", workers=workers, processes=processes
        )
        wall = time.perf_counter() - t0
        cpu = cpu_seconds() - cpu_before
        size = os.path.getsize(Path(tmp) / "bench.nc")
        ok = int(np.count_nonzero(ds.status.values == 0))
        ds.close()
    out = {
        "cases": cases,
        "store": store,
        "workers": workers,
        "mode": mode,
        "processes": chosen,
        "wall_seconds": wall,
        "cases_per_second": cases / wall,
        "ok_cases": ok,
        "file_bytes": size,
        "peak_rss_bytes": {**peak_rss_bytes(), "process_tree_sum": tree.peak},
        # cores this run actually got: well below `workers` means other load on the machine
        "cpu_seconds": cpu,
        "cores_used": cpu / wall,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg()[0],
    }
    if clock is not None:
        busy = wall * workers
        out["kernel_seconds"] = clock.seconds
        out["kernel_calls"] = clock.calls
        out["share_outside_kernels"] = 1.0 - clock.seconds / busy
        out["kernel_ms_per_case"] = 1e3 * clock.seconds / max(1, clock.calls)
        out["outside_ms_per_case"] = 1e3 * (busy - clock.seconds) / cases
    return out


def idle_fraction(seconds: float = 2.0) -> float:
    """Share of the machine's CPU time that was idle over ``seconds`` (from /proc/stat)."""

    def sample() -> tuple[int, int]:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
        return fields[3] + fields[4], sum(fields)  # idle + iowait, total

    idle0, total0 = sample()
    time.sleep(seconds)
    idle1, total1 = sample()
    return (idle1 - idle0) / max(1, total1 - total0)


def wait_for_idle(max_wait: float) -> float:
    """Wait (at most ``max_wait`` s) until other load leaves the CPUs IDLE_NEEDED idle."""
    deadline = time.monotonic() + max_wait
    idle = idle_fraction()
    while idle < IDLE_NEEDED and time.monotonic() < deadline:
        idle = idle_fraction()
    return idle


def spawn(cases: int, store: str, workers: int, mode: str, wait: float = 0.0) -> dict:
    """Run one configuration in a fresh interpreter and return its figures."""
    idle = wait_for_idle(wait) if wait > 0 else None
    cmd = [sys.executable, __file__, "--child", str(cases), store, str(workers), mode]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"benchmark child failed:\n{done.stderr}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["idle_fraction_before"] = idle
    mib = result["peak_rss_bytes"]["process_tree_sum"] / 2**20
    kind = "process" if result["processes"] else "thread"
    what = f"{cases} cases, {workers} {kind}(s) [{mode}]"
    extra = ""
    if "share_outside_kernels" in result:
        extra = f", {100 * result['share_outside_kernels']:.1f}% outside kernels"
    cores = f", {result['cores_used']:.2f} cores used"
    rate = result["cases_per_second"]
    print(f"{what}: {rate:.1f} cases/s, peak RSS (all processes) {mib:.0f} MiB{extra}{cores}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=20000, help="cases of the memory run")
    parser.add_argument("--small", type=int, default=1000, help="cases of the speed-up run")
    parser.add_argument("--skip-memory", action="store_true", help="only the speed-up run")
    parser.add_argument(
        "--quick", action="store_true", help=f"small grids ({QUICK_CASES} and {QUICK_SMALL})"
    )
    parser.add_argument(
        "--out", type=Path, default=RESULT_FILE.parent, help="directory of the JSON file"
    )
    parser.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        metavar="S",
        help="before each run wait up to S seconds for the machine to be idle",
    )
    parser.add_argument("--child", nargs=4, metavar=("CASES", "STORE", "WORKERS", "MODE"))
    args = parser.parse_args()
    if args.child:
        cases, store, workers, mode = args.child
        print(json.dumps(one_run(int(cases), store, int(workers), mode)))
        return

    import hubrod_sweep

    if args.quick:
        args.cases, args.small = QUICK_CASES, QUICK_SMALL
    result_file = args.out / RESULT_FILE.name
    report = {
        "quick": args.quick,
        "hubrod_sweep_version": hubrod_sweep.__version__,
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "study": benchmark_study(args.small, "summary"),
    }
    wait = args.wait_idle
    one = spawn(args.small, "summary", 1, "threads", wait)
    two = {m: spawn(args.small, "summary", 2, m, wait) for m in ("threads", "processes")}
    rate = {m: r["cases_per_second"] / one["cases_per_second"] for m, r in two.items()}
    report["throughput"] = {
        "runs": [one, *two.values()],
        "speedup_2_threads_over_1": rate["threads"],
        "speedup_2_processes_over_1": rate["processes"],
        "target": SPEEDUP_TARGET,
        "meets_target": max(rate.values()) >= SPEEDUP_TARGET,
        "share_outside_kernels_1_worker": one["share_outside_kernels"],
    }
    print(
        f"speed-up of 2 workers over 1: threads {rate['threads']:.2f}, processes "
        f"{rate['processes']:.2f} (target {SPEEDUP_TARGET})"
    )
    if not args.skip_memory:
        big = [
            spawn(args.cases, "summary", 1, "threads", wait),
            spawn(args.cases, "summary", 2, "auto", wait),
            spawn(args.cases, "summary", 2, "threads", wait),
        ]
        peak = max(r["peak_rss_bytes"]["process_tree_sum"] for r in big)
        report["memory"] = {
            "runs": big,
            "peak_rss_bytes_all_processes": peak,
            "target_bytes": MEMORY_TARGET,
            "meets_target": peak < MEMORY_TARGET,
            "speedup_2_workers_default_over_1": big[1]["cases_per_second"]
            / big[0]["cases_per_second"],
            "speedup_2_threads_over_1": big[2]["cases_per_second"] / big[0]["cases_per_second"],
        }
        print(f"peak RSS of the {args.cases}-case runs: {peak / 2**20:.0f} MiB (target < 1 GiB)")
    elif result_file.exists():  # keep the figures of the last memory run
        previous = json.loads(result_file.read_text())
        if "memory" in previous:
            report["memory"] = previous["memory"]
    result_file.parent.mkdir(parents=True, exist_ok=True)
    result_file.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {result_file}")


if __name__ == "__main__":
    main()
