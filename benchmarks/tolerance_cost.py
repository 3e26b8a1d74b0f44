"""Tolerance mode against the best hand-picked (N, dt): error reached and cost, three cases.

Run on demand from the repository root:

    python benchmarks/tolerance_cost.py [--wait-idle 600]   (about fifteen minutes)
    python benchmarks/tolerance_cost.py --quick --out DIR   (seconds: short runs, small N)

For three cases that ``hubrod_sweep.tolerance.controller`` was not tuned on (it was tuned on the
paper's Fig. 5 and Fig. 8 cases and on random validation sets) and the tolerances 1e-4 and
1e-6:

- the error tolerance mode reaches, against a reference converged in N and dt (the
  prescribed scene: the modal method at N = 160 and save_dt / 4, checked against N = 128
  at save_dt / 2; the torque scene: RK4 at N = 96 at its stability limit, checked against
  N = 64: a torque case at N = 64 can still be 1e-7 off, too much to judge 1e-6), with the
  relative tip error of ``benchmarks/work_precision.py`` (largest |tip - tip_ref| over the
  stored samples over the largest |tip_ref|, tip = tip_v + i tip_w);
- the cost of a tolerance-mode case (``execute.worker.simulate`` with ``tolerance``: the selection
  and the chosen run) and of the chosen run alone (``execute.worker.simulate`` at N_chosen,
  dt_chosen);
- the best hand-picked (N, dt): the cheapest pair of a grid (every N from 2, steps
  save_dt / m) that meets the tolerance against the reference, with the same method
  (modal for the prescribed scene, RK4 for the torque scene unless ``--torque-method
  exponential``; the reference is RK4's either way). For each N the coarsest
  admissible step is tried first (RK4: the largest stable one), finer ones only if it
  misses; the N are walked up until one meets the tolerance, and the few cheapest
  candidates are timed;
- the ratios: tolerance mode / best and chosen run / best (target: tolerance mode <= 2).

Cost is wall time per case, compile excluded: a warm-up call, then the median of repeats
(``precision_common.timed``, which also measures the load of other processes); the
figures in the table and the ratios are those of a second, interleaved measurement of
tolerance mode, the chosen run and every timed candidate (``interleaved``: ROUNDS rounds,
each timing all of them), so that a slow spell of the machine hits both sides of a ratio. BLAS runs
single-threaded (``--blas-threads``): on this shared 2-vCPU machine a threaded eigen-solve
at N >= 32 costs several times a single-threaded one, on both sides of a ratio.

Writes ``tolerance_cost.json``, ``tolerance_cost.csv`` and ``tolerance_cost.md`` to
``results/benchmarks`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import os
import sys


def _blas_threads(argv: list[str]) -> str:
    """The value of --blas-threads in ``argv`` (default 1)."""
    if "--blas-threads" in argv[:-1]:
        return argv[argv.index("--blas-threads") + 1]
    return "1"


if __name__ == "__main__":  # before numpy is imported: BLAS reads its thread count once
    for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_name, _blas_threads(sys.argv))

import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import precision_common as pc  # noqa: E402

from hubrod_sweep.execute.worker import simulate  # noqa: E402
from hubrod_sweep.methods import step_limits  # noqa: E402
from hubrod_sweep.methods.case import check_step  # noqa: E402
from hubrod_sweep.methods.step_limits import StabilityError  # noqa: E402
from hubrod_sweep.scenes import common as scenes  # noqa: E402
from hubrod_sweep.tolerance import error_model  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
TOLERANCES = (1e-4, 1e-6)
# Target of issue 7: a tolerance-mode case costs at most this many best hand-picked runs.
TARGET_RATIO = 2.0
# The three cases (none of them used to tune tolerance mode).
CASES = {
    "prescribed_mid": (
        "prescribed",
        {"alpha": 0.5, "beta": 0.6, "delta": 0.2, "gamma0": 1.0, "T": 10.0, "t_end": 40.0},
    ),
    "prescribed_heavy": (
        "prescribed",
        {"alpha": 5.0, "beta": 0.8, "delta": 0.1, "gamma0": 0.5, "T": 15.0, "t_end": 60.0},
    ),
    "torque_mid_mass": (
        "torque",
        {
            "alpha": 0.4,
            "beta": 0.75,
            "delta": 0.08,
            "eta_h": 8.0,
            "eta_1": 0.01**2 / 8.0,
            "E0": 1.5,
            "T": 25.0,
            "t_end": 40.0,
        },
    ),
}
COMMON = {"save_dt": pc.SAVE_DT, "model": "galerkin"}
METHOD = {"prescribed": "modal", "torque": "rk4"}
# Method of the references, whatever METHOD says.
REFERENCE_METHOD = {"prescribed": "modal", "torque": "rk4"}
# References (N, steps per sample or None for RK4 at its stability limit) and their checks.
REFERENCE = {"prescribed": ((160, 4), (128, 2)), "torque": ((96, None), (64, None))}
# Hand-picked grid: steps per sample tried when the coarsest admissible one misses, as
# multiples of it, and the number of N beyond the first that meets the tolerance timed too.
M_FACTORS = (1, 2, 4, 8)
EXTRA_N = 2
# Interleaved re-measurement of the ratio's sides: rounds, and the time each item's calls
# take per round at least (this VM has slow spells its load figures do not show: a
# tolerance-mode case and the best run timed minutes apart differed by 2x for nothing).
ROUNDS = 15
ROUND_SECONDS = 0.05
QUICK_ROUNDS = 1
# Largest N of the hand-picked grid.
N_GRID_MAX = 64
# Quick mode: short runs, small references, loose tolerances.
QUICK_T_END = 4.0
QUICK_TOLERANCES = (1e-3, 1e-4)
QUICK_REFERENCE = {"prescribed": ((32, 4), (24, 2)), "torque": ((16, None), (12, None))}
QUICK_N_GRID_MAX = 16
QUICK_REPEATS = 1
CSV_FIELDS = (
    "case",
    "scene",
    "method",
    "tolerance",
    "N_chosen",
    "dt_chosen",
    "error_estimate",
    "error_achieved",
    "tolerance_met",
    "tolerance_seconds",
    "chosen_run_seconds",
    "best_N",
    "best_dt",
    "best_error",
    "best_seconds",
    "ratio_tolerance_to_best",
    "ratio_chosen_to_best",
    "target_met",
    "selection_runs",
)


def case_inputs(name: str, quick: bool) -> tuple[str, dict]:
    """The scene and full inputs of case ``name`` (its horizon cut to QUICK_T_END if quick)."""
    scene, inputs = CASES[name]
    inputs = {**inputs, **COMMON}
    if quick:
        inputs["t_end"] = min(inputs["t_end"], QUICK_T_END)
    return scene, inputs


def tip(out) -> np.ndarray:
    return np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])


def stable_m(scene: str, inputs: dict, n: int) -> int:
    """Smallest m for which RK4 accepts dt = save_dt / m at N = n."""
    case = {**inputs, "N": n, "integrator": "rk4", "substep": False}
    model = scenes.build_model(case)
    rate = step_limits.fastest_rate(scene, case, model)
    m = max(1, math.ceil(case["save_dt"] * rate / step_limits.RK4_STABILITY))
    while True:
        try:
            step_limits.rk4_step(scene, {**case, "dt": case["save_dt"] / m}, model)
            return m
        except StabilityError:
            m += 1


def first_m(scene: str, inputs: dict, n: int) -> int:
    """Coarsest admissible steps per sample: 1 for the modal method, RK4's stability limit,
    the exponential method's coupling limit (``torque_exponential.check_step``)."""
    if METHOD[scene] == "modal":
        return 1
    if METHOD[scene] == "exponential":
        m = 1
        while True:
            case = {**inputs, "N": n, "dt": inputs["save_dt"] / m, "integrator": "exponential"}
            try:
                check_step(scene, case)
                return m
            except StabilityError:
                m += 1
    return stable_m(scene, inputs, n)


def run(scene: str, inputs: dict, n: int, m: int, method: str | None = None) -> dict:
    """One ordinary run at N = n, dt = save_dt / m, the scene's method (or ``method``)."""
    method = method or METHOD[scene]
    case = {**inputs, "N": n, "dt": inputs["save_dt"] / m, "integrator": method}
    return simulate(scene, case)


def reference_m(scene: str, inputs: dict, n: int) -> int:
    """Steps per sample of a reference run: 1 (modal), RK4's stability limit."""
    return 1 if REFERENCE_METHOD[scene] == "modal" else stable_m(scene, inputs, n)


def reference(scene: str, inputs: dict, quick: bool) -> tuple[np.ndarray, dict]:
    """The converged tip series and how it was made and checked."""
    (n_ref, m_ref), (n_chk, m_chk) = (QUICK_REFERENCE if quick else REFERENCE)[scene]
    t0 = time.perf_counter()
    how = REFERENCE_METHOD[scene]
    ref = tip(run(scene, inputs, n_ref, m_ref or reference_m(scene, inputs, n_ref), how))
    chk = tip(run(scene, inputs, n_chk, m_chk or reference_m(scene, inputs, n_chk), how))
    info = {
        "N": n_ref,
        "steps_per_sample": m_ref or "RK4 stability limit",
        "check_N": n_chk,
        "check_difference": error_model.relative_difference(chk, ref),
        "seconds": time.perf_counter() - t0,
    }
    return ref, info


def timer(quick: bool):
    """pc.timed with the settings of the mode (quick: one repeat, no load checks)."""
    repeats = QUICK_REPEATS if quick else pc.REPEATS
    batch = 0.0 if quick else pc.MIN_BATCH_SECONDS
    retries = 0 if quick else pc.LOAD_RETRIES

    def timed(fn):
        seconds, _, out, load = pc.timed(fn, repeats, min_batch=batch, retries=retries)
        return seconds, out, load

    return timed


def hand_picked(scene, inputs, ref, tol, timed, n_max) -> dict:
    """The cheapest (N, dt) of the grid that meets ``tol`` against ``ref``."""
    candidates, tried = [], []
    first_ok = None
    for n in range(2, n_max + 1):
        m0 = first_m(scene, inputs, n)
        for factor in M_FACTORS:
            m = m0 * factor
            err = error_model.relative_difference(tip(run(scene, inputs, n, m)), ref)
            tried.append({"N": n, "m": m, "error": err})
            if err <= tol:
                candidates.append((n, m, err))
                break
            # a finer step does not help a run whose error is spatial (halving changed
            # little): stop refining this N
            if factor > 1 and err > 0.5 * tried[-2]["error"]:
                break
        if candidates and first_ok is None:
            first_ok = n
        if first_ok is not None and n >= first_ok + EXTRA_N:
            break
    if not candidates:
        return {"N": None, "dt": None, "error": math.nan, "seconds": math.nan, "tried": tried}
    timings = []
    for n, m, err in candidates:
        seconds, _, load = timed(lambda n=n, m=m: run(scene, inputs, n, m))
        timings.append({"N": n, "dt": inputs["save_dt"] / m, "error": err, "seconds": seconds})
        timings[-1]["other_load"] = load
    best = min(timings, key=lambda r: r["seconds"])
    return {**best, "timed": timings, "tried": tried}


def interleaved(fns: dict, rounds: int) -> dict:
    """Median over ``rounds`` of each function's time per call, all timed in every round.

    Each round calls every function in turn, each enough times to take ROUND_SECONDS, so
    a slow spell of the machine hits every side of a ratio alike.
    """
    reps = {}
    for key, fn in fns.items():
        fn()  # warm-up
        t0 = time.perf_counter()
        fn()
        reps[key] = max(1, math.ceil(ROUND_SECONDS / max(time.perf_counter() - t0, 1e-9)))
    times: dict = {key: [] for key in fns}
    for _ in range(rounds):
        for key, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(reps[key]):
                fn()
            times[key].append((time.perf_counter() - t0) / reps[key])
    return {key: float(np.median(t)) for key, t in times.items()}


def study(name, scene, inputs, tols, quick, wait) -> list[dict]:
    """Every tolerance of one case: the tolerance-mode run, its cost and the best pair."""
    ref, ref_info = reference(scene, inputs, quick)
    print(
        f"{name}: reference N = {ref_info['N']} (check N = {ref_info['check_N']}: "
        f"{ref_info['check_difference']:.2e}, {ref_info['seconds']:.1f} s)",
        flush=True,
    )
    timed = timer(quick)
    n_max = QUICK_N_GRID_MAX if quick else N_GRID_MAX
    rows = []
    for tol in tols:
        pc.wait_for_idle(wait)
        case = {**inputs, "target_error": tol, "integrator": METHOD[scene]}
        out = simulate(scene, case)
        achieved = error_model.relative_difference(tip(out), ref)
        t_tol, _, load_tol = timed(lambda case=case: simulate(scene, case))
        n, dt = out["N_chosen"], out["dt_chosen"]
        chosen = {**inputs, "N": n, "dt": dt, "integrator": out["method_chosen"]}
        t_one, _, _ = timed(lambda chosen=chosen: simulate(scene, chosen))
        best = hand_picked(scene, inputs, ref, tol, timed, n_max)
        # the ratio's sides again, interleaved: tolerance mode, the chosen run, every
        # candidate of the hand-picked grid
        fns = {
            "tolerance": lambda case=case: simulate(scene, case),
            "chosen": lambda chosen=chosen: simulate(scene, chosen),
        }
        for c in best.get("timed", []):
            m = round(inputs["save_dt"] / c["dt"])
            fns[(c["N"], m)] = lambda n=c["N"], m=m: run(scene, inputs, n, m)
        side = interleaved(fns, QUICK_ROUNDS if quick else ROUNDS)
        for c in best.get("timed", []):
            c["interleaved_seconds"] = side[(c["N"], round(inputs["save_dt"] / c["dt"]))]
        if best.get("timed"):
            pick = min(best["timed"], key=lambda c: c["interleaved_seconds"])
            best.update({k: pick[k] for k in ("N", "dt", "error")})
            best["seconds"] = pick["interleaved_seconds"]
        t_tol, t_one = side["tolerance"], side["chosen"]
        ratio = t_tol / best["seconds"]
        row = {
            "case": name,
            "scene": scene,
            "method": out["method_chosen"],
            "tolerance": tol,
            "N_chosen": n,
            "dt_chosen": dt,
            "error_estimate": out["error_estimate"],
            "error_achieved": achieved,
            "tolerance_met": bool(achieved <= tol),
            "tolerance_seconds": t_tol,
            "chosen_run_seconds": t_one,
            "best_N": best["N"],
            "best_dt": best["dt"],
            "best_error": best["error"],
            "best_seconds": best["seconds"],
            "ratio_tolerance_to_best": ratio,
            "ratio_chosen_to_best": t_one / best["seconds"],
            "target_met": bool(ratio <= TARGET_RATIO),
            "selection_runs": out["tolerance_runs"],
            "other_load_tolerance_timing": load_tol,
            "best_candidates": best.get("timed", []),
            "reference": ref_info,
        }
        rows.append(row)
        print(
            f"  tol {tol:g}: N {n} dt {dt:.4g}, error {achieved:.2e} (estimate "
            f"{out['error_estimate']:.2e}); {1e3 * t_tol:.3f} ms in tolerance mode, "
            f"{1e3 * t_one:.3f} ms the chosen run alone; best hand-picked N {best['N']} "
            f"dt {best['dt'] or math.nan:.4g} ({best['error']:.2e}) {1e3 * best['seconds']:.3f} ms;"
            f" ratio {ratio:.2f} ({'met' if ratio <= TARGET_RATIO else 'MISSED'})",
            flush=True,
        )
    return rows


def write_outputs(out_dir: pathlib.Path, rows: list[dict], quick: bool) -> None:
    """JSON (everything), CSV (one row per case and tolerance) and a markdown table."""
    summary = {
        "quick": quick,
        "target_ratio": TARGET_RATIO,
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "rows": rows,
        "all_tolerances_met": all(r["tolerance_met"] for r in rows),
        "all_targets_met": all(r["target_met"] for r in rows),
    }
    (out_dir / "tolerance_cost.json").write_text(json.dumps(summary, indent=2, default=float))
    with (out_dir / "tolerance_cost.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| case | tol | N, dt chosen | error (estimate) | tolerance mode | chosen run | "
        "best hand-picked N, dt | best | ratio |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['tolerance']:g} | {r['N_chosen']}, {r['dt_chosen']:.4g} | "
            f"{r['error_achieved']:.2e} ({r['error_estimate']:.2e}) | "
            f"{1e3 * r['tolerance_seconds']:.3f} ms | {1e3 * r['chosen_run_seconds']:.3f} ms | "
            f"{r['best_N']}, {r['best_dt'] or math.nan:.4g} | {1e3 * r['best_seconds']:.3f} ms | "
            f"{r['ratio_tolerance_to_best']:.2f} |"
        )
    (out_dir / "tolerance_cost.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs, small N")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--cases", nargs="*", help="only these cases")
    parser.add_argument(
        "--blas-threads", default="1", help="BLAS threads (read before numpy is imported)"
    )
    parser.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        help="before each tolerance, wait up to this many seconds for an idle CPU",
    )
    parser.add_argument(
        "--torque-method",
        default=METHOD["torque"],
        choices=("rk4", "exponential"),
        help="method of the torque cases, on both sides of the ratio (default rk4)",
    )
    args = parser.parse_args(argv)
    METHOD["torque"] = args.torque_method
    args.out.mkdir(parents=True, exist_ok=True)
    tols = QUICK_TOLERANCES if args.quick else TOLERANCES
    rows = []
    for name in args.cases or list(CASES):
        scene, inputs = case_inputs(name, args.quick)
        rows.extend(study(name, scene, inputs, tols, args.quick, args.wait_idle))
    write_outputs(args.out, rows, args.quick)
    print((args.out / "tolerance_cost.md").read_text())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
