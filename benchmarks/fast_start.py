"""Start-up cost: a 1-case study through the command line, one ``run()`` call, ``--help``,
and (with ``--cold``) the first run of every bundled study on an empty numba cache.

    python benchmarks/fast_start.py [--repeats 9] [--compare LABEL=PYTHON] [--cold] [--quick]
                                    [--out DIR]

1. ``python -m hubrod_sweep studies/fig05_prescribed.toml --output ... --quiet`` (one case),
   wall time with a warm numba cache. Target: <= 1 s.
2. ``hubrod_sweep.run`` of the same study in a warm process (the package imported and its
   kernels loaded), without and with an output file, against the solve alone
   (``worker.run_chunk`` of its one case). Target: run() <= 5 x solve + 20 ms.
3. ``python -m hubrod_sweep --help``. Target: <= 0.5 s.
4. ``--cold``: each study of ``studies/`` run once with an empty numba cache
   (``NUMBA_CACHE_DIR`` a new directory) and then again on the cache that run filled; the
   difference is the first run's compile cost (this interpreter only: it is the kernels').

Every interpreter (this one, and each ``--compare LABEL=PYTHON``, e.g. another checkout's
virtual environment) runs in a scratch directory, so it uses its own installed package;
their runs are interleaved, repeat by repeat, so that a machine shared with other work
loads them alike. Figures: median and range of the repeats. Writes ``fast_start.md`` to
``results/benchmarks`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
ONE_CASE = ROOT / "studies" / "fig05_prescribed.toml"
CLI_TARGET, HELP_TARGET = 1.0, 0.5  # [s]
RUN_FACTOR, RUN_FIXED = 5.0, 0.020  # run() <= RUN_FACTOR x solve + RUN_FIXED [s]
# Runs in a warm process: run() without and with an output file, and the solve alone.
RUN_OVERHEAD = """
import json, sys, time
import numpy as np
import hubrod_sweep
from hubrod_sweep import api
from hubrod_sweep.execute.worker import run_chunk
from hubrod_sweep.plan.grid import case_table
study, out, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
hubrod_sweep.run(study).close()  # kernels loaded, caches of the process filled
hubrod_sweep.run(study, output=out).close()
p = api.prepare(study)
def timed(call):
    times = []
    for _ in range(repeats):
        t = time.perf_counter(); call(); times.append(time.perf_counter() - t)
    return times
print(json.dumps({
    "run": timed(lambda: hubrod_sweep.run(study).close()),
    "run_file": timed(lambda: hubrod_sweep.run(study, output=out).close()),
    "solve": timed(lambda: run_chunk(p.grid.scene, case_table(p.grid, np.arange(1)),
                                     p.layout.variables)),
}))
"""


def wall(argv: list[str], cwd: Path, env: dict | None = None) -> float:
    """Wall seconds of one command (which must succeed)."""
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{done.stdout}{done.stderr}")
    return seconds


def spread(times: list[float], scale: float = 1.0, digits: int = 2) -> str:
    """``median [min, max]`` of ``times`` times ``scale``."""
    m, lo, hi = (scale * f(times) for f in (statistics.median, min, max))
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def interleaved(commands: dict[str, list[str]], repeats: int, cwd: Path) -> dict[str, list]:
    """Wall times of each command, ``repeats`` rounds of one run of each in turn (after one
    warm-up round)."""
    for argv in commands.values():
        wall(argv, cwd)
    times: dict[str, list] = {label: [] for label in commands}
    for _ in range(repeats):
        for label, argv in commands.items():
            times[label].append(wall(argv, cwd))
    return times


def cold_starts(python: str, scratch: Path, quick: bool) -> list[tuple[str, float, float]]:
    """(study, cold seconds, warm seconds) of every bundled study, each on a numba cache of
    its own that starts empty."""
    rows = []
    studies = sorted((ROOT / "studies").glob("*.toml"))
    for study in studies[:2] if quick else studies:
        cache = Path(tempfile.mkdtemp(prefix="numba_cache_", dir=scratch))
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        argv = [python, "-m", "hubrod_sweep", str(study), "--output", "cold.nc", "--quiet"]
        cold = wall(argv, scratch, env)
        warm = wall(argv, scratch, env)
        rows.append((study.name, cold, warm))
        print(f"  {study.name}: cold {cold:.1f} s, warm {warm:.1f} s", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--compare", action="append", default=[], metavar="LABEL=PYTHON")
    parser.add_argument("--cold", action="store_true", help="also time first runs, cold cache")
    parser.add_argument("--quick", action="store_true", help="few repeats (checks the script)")
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    args = parser.parse_args()
    repeats = 2 if args.quick else args.repeats
    pythons = {"this": sys.executable}
    for item in args.compare:
        label, _, python = item.partition("=")
        pythons[label] = python
    scratch = Path(tempfile.mkdtemp(prefix="fast_start_"))
    lines = [
        "# Start-up cost (benchmarks/fast_start.py)",
        "",
        f"`{' '.join(['python', 'benchmarks/fast_start.py', *sys.argv[1:]])}`: "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start; "
        f"median [min, max] of {repeats} interleaved repeats, warm numba cache.",
        "",
    ]

    study = str(ONE_CASE)
    cli = {
        label: [py, "-m", "hubrod_sweep", study, "--output", f"{label}.nc", "--quiet"]
        for label, py in pythons.items()
    }
    helps = {label: [py, "-m", "hubrod_sweep", "--help"] for label, py in pythons.items()}
    floors = {
        "interpreter (`python -c pass`)": [sys.executable, "-c", "pass"],
        "numba imported, one cached kernel loaded": [
            sys.executable,
            "-c",
            "import numpy as np; from hubrod_sweep.kernels.time_nodes import time_nodes;"
            " time_nodes(10, 0.1, np.zeros(3), 0.5)",
        ],
    }
    print("1-case study through the command line, --help ...", flush=True)
    times = interleaved({**{f"cli {k}": v for k, v in cli.items()},
                         **{f"help {k}": v for k, v in helps.items()},
                         **floors}, repeats, scratch)  # fmt: skip
    lines += [
        f"## 1. One case through the command line (target <= {CLI_TARGET:g} s), --help "
        f"(target <= {HELP_TARGET:g} s)",
        "",
        f"`python -m hubrod_sweep studies/{ONE_CASE.name} --output X.nc --quiet`, "
        "`python -m hubrod_sweep --help`; the last two rows are floors no run goes below "
        "(this interpreter).",
        "",
        "| command | interpreter | wall [s] |",
        "| --- | --- | --- |",
    ]
    for label in pythons:
        lines.append(f"| 1-case study | {label} | {spread(times[f'cli {label}'])} |")
    for label in pythons:
        lines.append(f"| --help | {label} | {spread(times[f'help {label}'])} |")
    for label in floors:
        lines.append(f"| {label} | this | {spread(times[label])} |")

    print("run() against the solve ...", flush=True)
    lines += [
        "",
        f"## 2. `hubrod_sweep.run` of the 1-case study in a warm process (target <= "
        f"{RUN_FACTOR:g} x solve + {RUN_FIXED * 1e3:g} ms)",
        "",
        "| interpreter | run() [ms] | run(output=...) [ms] | solve [ms] | target [ms] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, py in pythons.items():
        argv = [py, "-c", RUN_OVERHEAD, study, str(scratch / f"run_{label}.nc"), str(repeats * 3)]
        done = subprocess.run(argv, cwd=scratch, capture_output=True, text=True, check=True)
        got = json.loads(done.stdout.strip().splitlines()[-1])
        target = RUN_FACTOR * statistics.median(got["solve"]) + RUN_FIXED
        cells = [spread(got[k], 1e3, 1) for k in ("run", "run_file", "solve")]
        lines.append(f"| {label} | {' | '.join(cells)} | {target * 1e3:.1f} |")

    if args.cold:
        lines += [
            "",
            "## 4. First run of each bundled study on an empty numba cache",
            "",
            "`python -m hubrod_sweep studies/X.toml --output cold.nc --quiet` with "
            "`NUMBA_CACHE_DIR` a new directory, then again on the cache it filled (one run "
            "each).",
            "",
            "| study | cold [s] | warm [s] | cold - warm [s] |",
            "| --- | --- | --- | --- |",
        ]
        print("cold first runs ...", flush=True)
        for name, cold, warm in cold_starts(sys.executable, scratch, args.quick):
            lines.append(f"| {name} | {cold:.1f} | {warm:.1f} | {cold - warm:.1f} |")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fast_start.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
