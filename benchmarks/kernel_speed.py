"""Time per RK4 step of the kernel alone and of a whole case.

Run on demand from the repository root:

    python benchmarks/kernel_speed.py                 ->  results/benchmarks/kernel_speed.json
    python benchmarks/kernel_speed.py --label L --out DIR   ->  DIR/kernel_speed_L.json

(``--label`` names a file of its own, e.g. to compare two versions of the code run in
turn).

"kernel" times the scene's RK4 kernel on arguments prepared once (what the integrator
costs: ``kernels.rk4.solve.rk4_modal_solve``);
"case" times ``execute.worker.simulate`` (what a user pays per case, model set-up and output
packing included). Both after a warm-up call (compile excluded), as the median and the
minimum of repeats (the minimum is the figure least disturbed by other load). Checksums
of the stored tip samples are recorded so that a kernel change can be checked to leave the
results unchanged beyond round-off.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time

import numpy as np
import precision_common as pc

from hubrod_sweep.execute.worker import simulate

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# Repeats per timing.
REPEATS = 31
QUICK_REPEATS = 2
QUICK_T_END = 1.0
# (case, dt): dt near the largest stable RK4 step of each case.
RUNS = (("fig05_N4", 0.02), ("fig05_N12", 0.002), ("fig08_N4", 0.02))


def timings(fn, repeats: int) -> tuple[float, float]:
    """(median, min) wall time of ``fn()`` over ``repeats`` calls after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def measure(quick: bool) -> list[dict]:
    """Kernel and case timings of every entry of ``RUNS``."""
    all_cases = pc.cases(QUICK_T_END if quick else None)
    repeats = QUICK_REPEATS if quick else REPEATS
    rows = []
    for name, dt in RUNS:
        case = all_cases[name]
        call = pc.kernel_call(case, dt)
        steps = pc.engine_steps(case, dt)
        kernel_s, kernel_min = timings(call, repeats)
        samples = call()
        inputs = pc.engine_inputs(case, "rk4", dt)
        case_s, case_min = timings(
            lambda scene=case.scene, inputs=inputs: simulate(scene, inputs), repeats
        )
        rows.append(
            {
                "case": name,
                "dt": dt,
                **timing_row(steps, (kernel_s, kernel_min), (case_s, case_min), samples),
            }
        )
    return rows


def timing_row(steps: int, kernel: tuple, case: tuple, samples: np.ndarray) -> dict:
    """A row's figures: steps, the kernel's (median, min) per step, the case's (median,
    min) and checksums of the stored tip samples (columns 0, 1 of ``samples``)."""
    return {
        "steps": int(steps),
        "kernel_seconds": kernel[0],
        "kernel_step_ns": 1e9 * kernel[0] / steps,
        "kernel_min_step_ns": 1e9 * kernel[1] / steps,
        "case_seconds": case[0],
        "case_min_seconds": case[1],
        "tip_v_checksum": float(np.abs(samples[:, 0]).sum()),
        "tip_w_checksum": float(np.abs(samples[:, 1]).sum()),
    }


def run(argv, description: str, prefix: str, measure, name) -> int:
    """The command line of a timing script: measure (``measure(quick)``, a list of rows
    with ``timing_row``'s figures), write ``<prefix>.json`` (``<prefix>_<label>.json``
    with a label) and print a line per row, headed by ``name(row)``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--label", default="", help="suffix of the output file")
    parser.add_argument("--quick", action="store_true", help="short interval, few repeats")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--wait-idle", type=float, default=0.0, help="max wait for idle CPU [s]")
    args = parser.parse_args(argv)
    idle = pc.wait_for_idle(args.wait_idle)
    rows = measure(args.quick)
    for r in rows:
        r["idle_fraction_before"] = idle
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / (f"{prefix}_{args.label}.json" if args.label else f"{prefix}.json")
    path.write_text(json.dumps(rows, indent=2))
    for r in rows:
        print(
            f"{name(r)} steps={r['steps']:6d} kernel {r['kernel_step_ns']:7.1f} ns/step "
            f"(min {r['kernel_min_step_ns']:7.1f})  case {1e3 * r['case_seconds']:7.3f} ms "
            f"(min {1e3 * r['case_min_seconds']:7.3f})"
        )
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    """Measure and write ``kernel_speed.json``; returns the exit status."""
    name = lambda r: f"{r['case']:10s} dt={r['dt']:<6g}"  # noqa: E731
    return run(argv, __doc__.split("\n\n")[0], "kernel_speed", measure, name)


if __name__ == "__main__":
    sys.exit(main())
