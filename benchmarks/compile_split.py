"""Which kernels a run compiles and what each costs on an empty numba cache (a benchmark).

    python benchmarks/compile_split.py [STUDY.toml] [--top 30] [--out DIR]

Runs, in a child process whose ``NUMBA_CACHE_DIR`` is a new empty directory, either
``hubrod_sweep.run`` of STUDY (no output file) or, without one, a small built-in case list:
``methods.modal.run_batch`` of 64 cases of ``sample_vs_grid.py``'s sample (every case its
own rod and speed profile) in the own-table lane layout. Numba's event recorder
(``numba:compile`` events) gives, for every function compiled, its total time (from the
start to the end of its compilation, the functions it compiles on the way included) and
its own time (the total less that of the functions compiled inside it); a function
compiled for several signatures is listed once, with the number of signatures and the sums.
Own times add up to the time spent compiling. Writes ``compile_split.md`` to
``results/benchmarks`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
BUILT_IN_CASES = 64


def run_built_in() -> None:
    """``run_batch`` of BUILT_IN_CASES cases of the sample, own-table lanes."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from sample_vs_grid import SUMMARIES, _columns

    from hubrod_sweep.kernels.modal.case_lanes import OWN_TABLE_LANES
    from hubrod_sweep.methods import modal

    modal.run_batch(_columns(BUILT_IN_CASES, True), SUMMARIES, layout=OWN_TABLE_LANES)


def run_study(path: str) -> None:
    """``hubrod_sweep.run`` of the study at ``path``, no output file."""
    import hubrod_sweep

    hubrod_sweep.run(path).close()


def own_times(buffer: list) -> list[tuple[str, float, float]]:
    """(name, own, total) of every compilation in the recorder's ``buffer``, in order."""
    stack: list[list] = []
    done = []
    for ts, event in buffer:
        fn = event.data["dispatcher"].py_func
        name = f"{fn.__module__}.{fn.__qualname__}"
        if event.is_start:
            stack.append([name, ts, 0.0])
            continue
        name, start, inner = stack.pop()
        total = ts - start
        done.append((name, total - inner, total))
        if stack:
            stack[-1][2] += total
    return done


def child(study: str | None) -> None:
    """Run the case list under numba's event recorder; print the times as JSON."""
    start = time.perf_counter()
    from numba.core import event

    recorder = event.RecordingListener()
    event.register("numba:compile", recorder)
    run_study(study) if study else run_built_in()
    wall = time.perf_counter() - start
    print(json.dumps({"wall": wall, "compiles": own_times(recorder.buffer)}))


def by_function(compiles: list) -> list[tuple[str, int, float, float]]:
    """(name, signatures, own, total) per function, the largest own time first."""
    table: dict[str, list] = {}
    for name, own, total in compiles:
        row = table.setdefault(name, [0, 0.0, 0.0])
        row[0] += 1
        row[1] += own
        row[2] += total
    return sorted(((n, *r) for n, r in table.items()), key=lambda r: -r[2])


def report(study: str | None, result: dict, top: int) -> str:
    """The markdown page of one measurement."""
    rows = by_function(result["compiles"])
    compiling = sum(r[2] for r in rows)
    what = f"`hubrod_sweep.run('{study}')`" if study else (
        f"`methods.modal.run_batch` of {BUILT_IN_CASES} cases of `sample_vs_grid.py`'s "
        "sample, own-table lanes"
    )  # fmt: skip
    args = " ".join(sys.argv[1:])
    lines = [
        "# What a run compiles on an empty numba cache (benchmarks/compile_split.py)",
        "",
        f"`python benchmarks/compile_split.py {args}`".replace(" `", "`"),
        "",
        f"Run: {what}, in a process with an empty `NUMBA_CACHE_DIR`; "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start.",
        "",
        f"Wall time (import included) {result['wall']:.1f} s, of which compiling "
        f"{compiling:.1f} s in {len(result['compiles'])} compilations of {len(rows)} "
        f"functions. The {min(top, len(rows))} largest by own time:",
        "",
        "| function | signatures | own [s] | total [s] |",
        "| --- | --- | --- | --- |",
    ]
    for name, n_sig, own, total in rows[:top]:
        lines.append(
            f"| `{name.removeprefix('hubrod_sweep.')}` | {n_sig} | {own:.2f} | {total:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", nargs="?", help="a study file (default: the built-in cases)")
    parser.add_argument("--top", type=int, default=30, help="functions listed")
    parser.add_argument("--out", type=Path, default=OUT_DIR)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.study)
        return 0
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cmd = [sys.executable, __file__, "--child"] + ([args.study] if args.study else [])
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    if done.returncode:
        sys.stderr.write(done.stderr)
        return done.returncode
    page = report(args.study, json.loads(done.stdout.splitlines()[-1]), args.top)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compile_split.md").write_text(page)
    print(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
