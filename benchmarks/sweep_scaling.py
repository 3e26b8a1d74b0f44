"""The prescribed summaries sweep at 1e3, 1e4, 1e5 (and 1e6) cases: cost per case and memory.

    python benchmarks/sweep_scaling.py [--rounds 2] [--largest 1000000]   (minutes)
    python benchmarks/sweep_scaling.py --quick --out DIR                  (seconds: 100 cases)

The sweep of ``sweep_100k.py`` (summaries only, N 4, the paper's Fig. 5 profile over tau in
[0, 60], the modal method with steps of 0.125, alpha x beta) run through the command line
(``python -m hubrod_sweep study.toml --output x.nc``, 2 workers, warm numba cache), one fresh
process per run, at each size and a 1-case run, in interleaved rounds (1, 1e3, 1e4, 1e5 per
round). The largest size (1e6) joins the rounds only if the first round's 1e5 run says it
takes under ``--budget`` seconds; otherwise it is reported as skipped with that estimate.

Per run: wall time and wall time per case; the run time the command reports on its last
line (its imports and checks left out) per case; the peak resident memory of the command's
process (``os.wait4``'s rusage of the child, maxrss: the largest single process among it
and the worker processes it waited for) and the peak summed over its process tree (sampled,
``sweep_100k.TreeSampler``). Per size: the difference of the median walls from the previous
size over the cases added (the start-up cancels). Error: the summaries' relative error on
random cases of the 1e3 run against ``sweep_100k.check_accuracy``'s reference.

Writes ``sweep_scaling.md`` and ``sweep_scaling.json`` to the results directory
(``results/benchmarks`` unless ``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

import sweep_100k as s100k

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
SIZES = (1_000, 10_000, 100_000)
LARGEST = 1_000_000
QUICK_SIZES = (100,)
# Steps of the modal method (= save_dt: summaries only), as sweep_100k.py.
DT = 0.125
WORKERS = 2
# Run the largest size only if its estimated wall time is below this [s].
BUDGET_SECONDS = 60.0
# The run time the command reports on its last line ("... cases in 4.2 s" or "in 3m05s").
REPORTED = re.compile(r" in (?:(\d+)m(\d+)s|([0-9.]+) s)")
# Cases of the smallest run whose summaries are checked against the reference.
CHECK_CASES = 50
QUICK_CHECK_CASES = 2


def study_text(cases: int) -> str:
    """``sweep_100k``'s study with ``cases`` cases (alpha x beta, up to 100 beta values)."""
    betas = min(s100k.BETAS, cases)
    if cases % betas:
        raise SystemExit(f"cases must be a multiple of {betas}")
    return s100k.STUDY.format(
        cases=cases, alphas=cases // betas, betas=betas, method="modal", dt=DT, save_dt=DT
    )


def run_once(cases: int, check: int = 0) -> dict:
    """One sweep of ``cases`` cases through the command line, in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        study = pathlib.Path(tmp) / "study.toml"
        study.write_text(study_text(cases))
        output = pathlib.Path(tmp) / "sweep.nc"
        argv = [sys.executable, "-m", "hubrod_sweep", str(study), "--output", str(output)]
        argv += ["--workers", str(WORKERS)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        sampler = s100k.TreeSampler(proc.pid).start()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        sampler.stop()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out, err = proc.stdout.read(), proc.stderr.read()
        if proc.returncode != 0:
            raise SystemExit(f"the sweep failed ({proc.returncode}): {out}{err[-2000:]}")
        accuracy = s100k.check_accuracy(output, check) if check else {}
    return {
        "cases": cases,
        "wall_s": wall,
        "maxrss_bytes": usage.ru_maxrss * 1024,  # Linux: kB
        "tree_peak_bytes": sampler.peak,
        "summary_line": out.strip(),
        "reported_s": reported_seconds(out),
        **accuracy,
    }


def reported_seconds(line: str) -> float:
    """The run time in the command's summary line (after its imports and argument checks)."""
    m = REPORTED.search(line)
    if not m:
        return math.nan
    return float(m[3]) if m[3] else 60.0 * int(m[1]) + int(m[2])


def spread(xs: list[float]) -> dict:
    """Median, min and max."""
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "n": len(xs)}


def summarise(runs: list[dict], sizes) -> dict[int, dict]:
    """Per size: wall, per case, marginal per case (less the same round's 1-case run), memory."""
    out = {}
    for size in sizes:
        mine = [r for r in runs if r["cases"] == size]
        marginal = [
            (r["wall_s"] - r["one_case_wall_s"]) / size
            for r in mine
            if math.isfinite(r["one_case_wall_s"])
        ]
        out[size] = {
            "wall_s": spread([r["wall_s"] for r in mine]),
            "reported_per_case_s": spread([r["reported_s"] / size for r in mine]),
            "per_case_s": spread([r["wall_s"] / size for r in mine]),
            "marginal_per_case_s": spread(marginal) if marginal else None,
            "maxrss_bytes": spread([r["maxrss_bytes"] for r in mine]),
            "tree_peak_bytes": spread([r["tree_peak_bytes"] for r in mine]),
        }
    return out


def write_markdown(path: pathlib.Path, s: dict) -> None:
    """The table of sizes."""

    def us(t):
        return f"{1e6 * t['median']:.2f} ({1e6 * t['min']:.2f} .. {1e6 * t['max']:.2f})"

    def mib(t):
        return f"{t['median'] / 2**20:.0f} ({t['min'] / 2**20:.0f} .. {t['max'] / 2**20:.0f})"

    acc = s["accuracy"]
    lines = [
        "# Prescribed summaries sweep against its size (modal, N 4, tau in [0, 60])",
        "",
        f"Command line, {WORKERS} workers, warm numba cache, a fresh process per run; "
        f"median (min .. max) over {s['rounds']} interleaved rounds. From the previous size: "
        "the difference of the median walls over the cases added; reported: the run time on "
        "the command's last line (its imports and checks left out) over the cases. The "
        "engine picks threads or worker processes by the run's estimated cost "
        "(`plan/chunks.py`, `choose_processes`): the process tree peak shows which. "
        f"Error of the summaries on {acc.get('checked_cases', 0)} random cases of the first "
        "run: "
        f"{acc.get('max_relative_error_of_summaries', float('nan')):.1e} (max relative, "
        f"against {acc.get('reference', '-')}).",
        "",
        f"1-case run: {s['one_case_wall_s']['median']:.2f} s wall (median).",
        "",
        "| cases | wall [s] | per case [us] | from the previous size [us a case] | run time "
        "the command reports, per case [us] | maxrss of the command [MiB] | process tree peak "
        "[MiB] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    previous = None
    for size, r in s["sizes"].items():
        w = r["wall_s"]
        step = "-"
        if previous is not None:
            # median walls: the start-up cancels, the cases added remain
            gain = (w["median"] - previous[1]) / (int(size) - previous[0])
            step = f"{1e6 * gain:.2f}"
        previous = (int(size), w["median"])
        lines.append(
            f"| {int(size):,} | {w['median']:.2f} ({w['min']:.2f} .. {w['max']:.2f}) | "
            f"{us(r['per_case_s'])} | {step} | {us(r['reported_per_case_s'])} | "
            f"{mib(r['maxrss_bytes'])} | "
            f"{mib(r['tree_peak_bytes'])} |"
        )
    if s.get("largest_skipped"):
        lines += ["", s["largest_skipped"]]
    path.write_text("\n".join(lines) + "\n")


def show(res: dict, r: int) -> None:
    """One line per run."""
    print(
        f"  round {r + 1}: {res['cases']:9,d} cases {res['wall_s']:8.2f} s (reported "
        f"{res['reported_s']:.1f} s), maxrss {res['maxrss_bytes'] / 2**20:.0f} MiB, tree "
        f"{res['tree_peak_bytes'] / 2**20:.0f} MiB",
        flush=True,
    )


def estimate_seconds(runs: list[dict], size: int, start_up: float, largest: int) -> float:
    """Wall time of ``largest`` cases judged from the last ``size``-case run's reported time."""
    last = next(r for r in reversed(runs) if r["cases"] == size)
    return start_up + last["reported_s"] / size * largest


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--quick", action="store_true", help="100 cases once (no 1-case run, no warm-up)"
    )
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds")
    parser.add_argument("--largest", type=int, default=LARGEST, help="the size run if cheap")
    parser.add_argument("--budget", type=float, default=BUDGET_SECONDS, help="its wall limit")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    args = parser.parse_args(argv)
    sizes = QUICK_SIZES if args.quick else SIZES
    rounds = 1 if args.quick else args.rounds
    if not args.quick:
        print("warm-up (numba cache)", flush=True)
        run_once(sizes[0])
    runs, ones = [], []
    all_sizes, skipped = list(sizes), ""
    for r in range(rounds):
        one = {"wall_s": float("nan")} if args.quick else run_once(1)
        ones.append(one["wall_s"])
        for size in list(all_sizes):
            first = r == 0 and size == sizes[0]
            check = (QUICK_CHECK_CASES if args.quick else CHECK_CASES) if first else 0
            runs.append(run_once(size, check) | {"one_case_wall_s": one["wall_s"], "round": r})
            show(runs[-1], r)
        if r == 0 and not args.quick:
            estimate = estimate_seconds(runs, sizes[-1], one["wall_s"], args.largest)
            if estimate <= args.budget:
                all_sizes.append(args.largest)
                runs.append(run_once(args.largest) | {"one_case_wall_s": one["wall_s"], "round": r})
                show(runs[-1], r)
            else:
                skipped = (
                    f"{args.largest:,} cases not run: estimated {estimate:.0f} s from the "
                    f"{sizes[-1]:,}-case run, over the {args.budget:g} s budget."
                )
                print(skipped)
    accuracy = next((r for r in runs if "checked_cases" in r), {})
    accuracy = {k: v for k, v in accuracy.items() if k not in ("cases", "wall_s", "round")}
    summary = {
        "quick": args.quick,
        "rounds": rounds,
        "workers": WORKERS,
        "study": study_text(sizes[0]),
        "one_case_wall_s": spread(ones),
        "sizes": summarise(runs, all_sizes),
        "largest_skipped": skipped,
        "accuracy": accuracy,
        "runs": runs,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sweep_scaling.json").write_text(json.dumps(summary, indent=2))
    write_markdown(args.out / "sweep_scaling.md", summary)
    print((args.out / "sweep_scaling.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
