"""Is tolerance mode honest on random torque cases with the mass anywhere on the rod?

Run on demand from the repository root:

    python benchmarks/tolerance_honesty.py [--count 400] [--seed 20]   (about an hour)
    python benchmarks/tolerance_honesty.py --quick --out DIR           (seconds)

Draws ``--count`` random torque cases over a designer's range (``random_cases.draw_wide``:
beta from 0.01, light and heavy hubs, mass ratio log-uniform, each run to its own t_end of
``random_cases.draw``), runs each in tolerance mode at 1e-3, 1e-5 and 1e-7, and measures
the error reached against a reference converged in N and dt that does not come from the
engine's estimate: the exponential method at N = N_REF, with steps halved until a halving
changes the tip by less than TIME_REF (``converged_steps``). Its own errors are measured too
(in N against N = N_CHECK, in dt the last halving's change) and reported per case.

A case is *dishonest* if it reports ``target_met`` while its error is above 1.5 times the
tolerance. Writes ``tolerance_honesty_seed<seed>.json`` to ``results/benchmarks`` (or
``--out``): every row, the dishonest ones, and per tolerance how many met, how many were
flagged, the worst error over tolerance among the met, and estimate over error.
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
from random_cases import draw, draw_wide

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.tolerance import error_model

print = functools.partial(print, flush=True)

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
TOLERANCES = (1e-3, 1e-5, 1e-7)
# The reference (N, first steps per sample) and the N its own error is measured against;
# its steps are doubled (at N_TIME, up to M_MAX) until a doubling changes the tip by less
# than TIME_REF.
N_REF, M_REF, N_CHECK = 320, 16, 224
N_TIME, M_MAX, TIME_REF = 96, 1024, 2e-9
# A case that reports its target met is honest while its error is at most this times the
# tolerance.
HONEST = 1.5
QUICK = {"count": 2, "t_end": 3.0, "n_ref": 24, "n_check": 16, "tolerances": (1e-3,)}


def stable_run(inputs: dict, n: int, m: int) -> tuple[np.ndarray, int]:
    """The tip series at N = n and the smallest of m, 2 m, 4 m, ... steps per sample the
    exponential method's step check lets through (a light hub needs more), and that."""
    while True:
        try:
            return tc.tip(tc.run("torque", inputs, n, m, method="exponential")), m
        except StabilityError:
            m *= 2


def converged_steps(inputs: dict) -> tuple[int, float]:
    """Steps per sample converged to TIME_REF (doubled until a doubling changes the tip
    by less, at N = N_TIME: the time error is the low modes'), and that last change."""
    tip, m = stable_run(inputs, N_TIME, M_REF)
    while m < M_MAX:
        finer, m2 = stable_run(inputs, N_TIME, 2 * m)
        change = error_model.relative_difference(tip, finer)
        tip, m = finer, m2
        if change < TIME_REF:
            return m, change
    return m, change


def reference(inputs: dict, n_ref: int, n_check: int) -> tuple[np.ndarray, dict]:
    """The reference tip series (N = n_ref at converged steps) and its own errors: in N
    (against N = n_check) and in dt (the last doubling's change)."""
    m, time_change = converged_steps(inputs)
    ref, _ = stable_run(inputs, n_ref, m)
    check, _ = stable_run(inputs, n_check, m)
    space = error_model.relative_difference(check, ref)
    return ref, {"steps_per_sample": m, "space": space, "time": time_change}


def row(i: int, inputs: dict, tol: float, ref: np.ndarray, ref_error: dict) -> dict:
    """One tolerance-mode run of a case and what it reached."""
    t0 = time.perf_counter()
    out = simulate("torque", {**inputs, "target_error": tol})
    seconds = time.perf_counter() - t0
    achieved = error_model.relative_difference(tc.tip(out), ref)
    met = bool(out["target_met"])
    return {
        "case": i,
        "inputs": inputs,
        "tolerance": tol,
        "status": int(out["status"]),
        "N_chosen": int(out["N_chosen"]),
        "dt_chosen": float(out["dt_chosen"]),
        "error_estimate": float(out["error_estimate"]),
        "error_achieved": achieved,
        "reference_error": ref_error,
        "target_met": met,
        "dishonest": met and achieved > HONEST * tol,
        "runs": int(out["tolerance_runs"]),
        "seconds": seconds,
    }


def summarise(rows: list[dict], tols) -> dict:
    """Per tolerance: met, flagged, dishonest, worst error / tolerance of the met."""
    by_tol = {}
    for tol in tols:
        rs = [r for r in rows if r["tolerance"] == tol]
        met = [r for r in rs if r["target_met"]]
        spread = [
            r["error_estimate"] / r["error_achieved"]
            for r in rs
            if r["error_achieved"] > 0.0 and math.isfinite(r["error_estimate"])
        ]
        by_tol[f"{tol:g}"] = {
            "cases": len(rs),
            "met": len(met),
            "flagged": len(rs) - len(met),
            "dishonest": sum(r["dishonest"] for r in rs),
            "worst_met_error_over_tolerance": max(
                (r["error_achieved"] / tol for r in met), default=None
            ),
            "estimate_over_error_range": [min(spread), max(spread)] if spread else None,
            "nonzero_status": sum(r["status"] != 0 for r in rs),
            "seconds": sum(r["seconds"] for r in rs),
        }
    return by_tol


def main(argv=None) -> int:
    """Run the check; returns 1 if any case is dishonest."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=400, help="random torque cases")
    parser.add_argument("--seed", type=int, default=20)
    parser.add_argument("--quick", action="store_true", help="a few short cases")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    count = QUICK["count"] if args.quick else args.count
    tols = QUICK["tolerances"] if args.quick else TOLERANCES
    n_ref, n_check = (QUICK["n_ref"], QUICK["n_check"]) if args.quick else (N_REF, N_CHECK)
    rows = []
    for i in range(count):
        inputs = draw_wide("torque", rng, t_end=0.0)
        inputs["t_end"] = QUICK["t_end"] if args.quick else draw("torque", rng)["t_end"]
        ref, ref_error = reference(inputs, n_ref, n_check)
        rows.extend(row(i, inputs, tol, ref, ref_error) for tol in tols)
        last = rows[-len(tols) :]
        print(
            f"{i}: beta {inputs['beta']:.3f} alpha {inputs['alpha']:.2f} reference error "
            f"{ref_error['space']:.1e} in N, {ref_error['time']:.1e} in dt; "
            + ", ".join(
                f"{r['tolerance']:g}: N {r['N_chosen']} {r['error_achieved'] / r['tolerance']:.2f}"
                f"{'' if r['target_met'] else ' flagged'}{' DISHONEST' if r['dishonest'] else ''}"
                for r in last
            )
        )
    summary = {
        "quick": args.quick,
        "seed": args.seed,
        "reference": {"method": "exponential", "N": n_ref, "checked_against_N": n_check,
                      "steps_converged_to": TIME_REF},
        "honest_factor": HONEST,
        "by_tolerance": summarise(rows, tols),
        "dishonest": [r for r in rows if r["dishonest"]],
        "rows": rows,
    }  # fmt: skip
    (args.out / f"tolerance_honesty_seed{args.seed}.json").write_text(json.dumps(summary, indent=2))
    for tol, s in summary["by_tolerance"].items():
        print(f"  {tol}: {s}")
    return 1 if summary["dishonest"] else 0


if __name__ == "__main__":
    sys.exit(main())
