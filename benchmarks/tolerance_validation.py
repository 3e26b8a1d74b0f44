"""Tolerance mode on random cases: does the chosen (N, dt) meet the tolerance?

Run on demand from the repository root:

    python benchmarks/tolerance_validation.py [--count 40] [--seed 0]   (a few minutes)
    python benchmarks/tolerance_validation.py --quick --out DIR         (seconds)

Draws ``--count`` random cases per scene (mass, position, eccentricity, profile or torque,
run length) and runs each in tolerance mode at several tolerances; the error reached is
measured against a reference converged in N and dt (prescribed: the modal method at
N = 128 and save_dt / 2; torque: RK4 at N = 48 at its stability limit), with the relative
tip error of ``benchmarks/work_precision.py``. Reports every failure (error above the
tolerance), the worst error / tolerance, how far the estimates are from the truth, and
the cost of each tolerance-mode case (median of COST_REPEATS warm calls).

Writes ``tolerance_validation_<what>_seed<seed>.json`` to ``results/benchmarks`` (or
``--out``), <what> naming the scenes run: ``prescribed`` and, for the torque scene, its
method (``exponential`` unless ``--torque-method`` says otherwise).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import pathlib
import sys
import time

import numpy as np
import tolerance_cost as tc
from random_cases import draw

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.tolerance import error_model

print = functools.partial(print, flush=True)

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
TOLERANCES = {"prescribed": (1e-3, 1e-4, 1e-5, 1e-6), "torque": (1e-3, 1e-4, 1e-5)}
# References: (N, steps per sample, None for RK4 at its stability limit).
REFERENCE = {"prescribed": (128, 2), "torque": (48, None)}
# Quick mode: few short cases, small references.
QUICK = {"count": 2, "t_end": 3.0, "reference": {"prescribed": (24, 2), "torque": (12, None)}}
QUICK_TOLERANCES = (1e-3,)
# Timed calls of each tolerance-mode case (after the one whose choice is checked): the
# median is its cost, recorded per row and summed per scene and tolerance.
COST_REPEATS = 3


def reference(scene: str, inputs: dict, n_ref: int, m_ref: int | None) -> np.ndarray:
    m = m_ref or tc.stable_m(scene, inputs, n_ref)
    return tc.tip(tc.run(scene, inputs, n_ref, m))


def main(argv=None) -> int:
    """Run the validation; returns the exit status (1 if any case missed its tolerance)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=40, help="random cases per scene")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", nargs="*", default=list(TOLERANCES))
    parser.add_argument("--quick", action="store_true", help="a few short cases")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument(
        "--torque-method",
        choices=("rk4", "exponential"),
        help="method of the torque cases in tolerance mode (default: the engine's; the "
        "reference is RK4's either way)",
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    methods = {"torque": args.torque_method} if args.torque_method else {}
    rng = np.random.default_rng(args.seed)
    rows = []
    for scene in args.scenes:
        count = QUICK["count"] if args.quick else args.count
        n_ref, m_ref = (QUICK["reference"] if args.quick else REFERENCE)[scene]
        for i in range(count):
            inputs = draw(scene, rng)
            if args.quick:
                inputs["t_end"] = min(inputs["t_end"], QUICK["t_end"])
            t0 = time.perf_counter()
            ref = reference(scene, inputs, n_ref, m_ref)
            t_ref = time.perf_counter() - t0
            tols = QUICK_TOLERANCES if args.quick else TOLERANCES[scene]
            for tol in tols:
                case = {**inputs, "target_error": tol}
                if scene in methods:
                    case["integrator"] = methods[scene]
                out = simulate(scene, case)
                achieved = error_model.relative_difference(tc.tip(out), ref)
                seconds = []  # (warm: the call above compiled or loaded what it needs)
                for _ in range(COST_REPEATS):
                    t0 = time.perf_counter()
                    simulate(scene, case)
                    seconds.append(time.perf_counter() - t0)
                rows.append(
                    {
                        "scene": scene,
                        "case": i,
                        "inputs": inputs,
                        "tolerance": tol,
                        "N_chosen": int(out["N_chosen"]),
                        "dt_chosen": float(out["dt_chosen"]),
                        "error_estimate": float(out["error_estimate"]),
                        "error_achieved": achieved,
                        "status": int(out["status"]),
                        "met": bool(achieved <= tol),
                        "runs": int(out["tolerance_runs"]),
                        "seconds": float(np.median(seconds)),
                    }
                )
            worst = max(r["error_achieved"] / r["tolerance"] for r in rows[-len(tols) :])
            print(
                f"{scene} {i}: reference {t_ref:.1f} s, worst error / tol {worst:.2f}", flush=True
            )
    failures = [r for r in rows if not r["met"]]
    ratios = [r["error_achieved"] / r["tolerance"] for r in rows]
    spread = [
        r["error_estimate"] / r["error_achieved"]
        for r in rows
        if r["error_achieved"] > 0.0 and math.isfinite(r["error_estimate"])
    ]
    summary = {
        "quick": args.quick,
        "seed": args.seed,
        "methods": methods,
        "pairs": len(rows),
        "failures": len(failures),
        "worst_error_over_tolerance": max(ratios),
        "median_error_over_tolerance": float(np.median(ratios)),
        "estimate_over_error_range": [min(spread), max(spread)] if spread else None,
        "seconds_by_scene_and_tolerance": {
            f"{scene} {tol:g}": sum(
                r["seconds"] for r in rows if r["scene"] == scene and r["tolerance"] == tol
            )
            for scene, tol in sorted({(r["scene"], r["tolerance"]) for r in rows})
        },
        "failed": failures,
        "rows": rows,
    }
    what = "_".join(
        "prescribed" if s == "prescribed" else (args.torque_method or "exponential")
        for s in args.scenes
    )
    name = f"tolerance_validation_{what}_seed{args.seed}.json"
    (args.out / name).write_text(json.dumps(summary, indent=2))
    print(
        f"{len(rows)} case/tolerance pairs, {len(failures)} failures; worst error / tolerance "
        f"{summary['worst_error_over_tolerance']:.2f}, median "
        f"{summary['median_error_over_tolerance']:.2f}; estimate / error in "
        f"[{spread and min(spread):.2f}, {spread and max(spread):.2f}]"
    )
    for key, total in summary["seconds_by_scene_and_tolerance"].items():
        print(f"  {key}: {1e3 * total:.1f} ms in tolerance mode over its cases")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
