"""Time per step of the exponential method's kernel (torque scene), for before/after runs.

Run on demand from the repository root:

    python benchmarks/exponential_step.py --label before  ->  .../exponential_step_before.json
    python benchmarks/exponential_step.py --label after   ->  .../exponential_step_after.json

(in results/benchmarks unless ``--out`` says otherwise). Run the two versions alternately,
a few rounds each, and compare the minima: this machine has slow spells.

"kernel" times ``torque_exponential.solve`` on a rod prepared once (the integrator's
cost); "case" times ``scenes.simulate`` (model, set-up and outputs included). The case
is the torque case of ``tolerance_cost.py`` at dt = save_dt = 0.05 (800 steps) for
several N; the stored tip samples' checksums show that a change left the results unchanged
beyond round-off.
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
import tolerance_cost as tc

from hubrod_sweep import scenes, torque_exponential

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# Repeats per timing (each one run of the case).
REPEATS = 51
QUICK_REPEATS = 2
QUICK_T_END = 1.0
# Numbers of modes timed (the per-step cost is a fixed part plus a part per mode).
NS = (2, 4, 7, 25)
QUICK_NS = (2, 4)
DT = 0.05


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
    scene, inputs = tc.CASES["torque_mid_mass"]
    inputs = {**inputs, **tc.COMMON, "method": "exponential", "dt": DT}
    if quick:
        inputs["t_end"] = QUICK_T_END
    repeats = QUICK_REPEATS if quick else REPEATS
    rows = []
    for n in QUICK_NS if quick else NS:
        case = {**inputs, "N": n}
        prep = torque_exponential.prepare(case, scenes.build_model(case))
        grid = torque_exponential.checked_grid(prep, case["t_end"], case["save_dt"], DT)
        steps = grid.nodes.size - 1  # (one step per sample spacing at dt = save_dt)
        kernel_s, kernel_min = timings(
            lambda prep=prep, grid=grid: torque_exponential.solve(prep, grid, DT), repeats
        )
        samples = torque_exponential.solve(prep, grid, DT)[0]
        case_s, case_min = timings(lambda case=case: scenes.simulate(scene, case), repeats)
        rows.append(
            {
                "N": n,
                "dt": DT,
                "steps": int(steps),
                "kernel_step_ns": 1e9 * kernel_s / steps,
                "kernel_min_step_ns": 1e9 * kernel_min / steps,
                "case_seconds": case_s,
                "case_min_seconds": case_min,
                "tip_v_checksum": float(np.abs(samples[:, 0]).sum()),
                "tip_w_checksum": float(np.abs(samples[:, 1]).sum()),
            }
        )
    return rows


def main(argv=None) -> int:
    """Measure and write ``exponential_step_<label>.json``; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--label", default="now", help="suffix of the output file")
    parser.add_argument("--quick", action="store_true", help="short interval, few repeats")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--wait-idle", type=float, default=0.0, help="max wait for idle CPU [s]")
    args = parser.parse_args(argv)
    idle = pc.wait_for_idle(args.wait_idle)
    rows = measure(args.quick)
    for r in rows:
        r["idle_fraction_before"] = idle
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"exponential_step_{args.label}.json"
    path.write_text(json.dumps(rows, indent=2))
    for r in rows:
        print(
            f"N {r['N']:3d} steps={r['steps']:5d} kernel {r['kernel_step_ns']:7.1f} ns/step "
            f"(min {r['kernel_min_step_ns']:7.1f})  case {1e3 * r['case_seconds']:7.3f} ms "
            f"(min {1e3 * r['case_min_seconds']:7.3f})"
        )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
