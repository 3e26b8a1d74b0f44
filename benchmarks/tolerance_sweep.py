"""Tolerance mode over a whole sweep against the one (N, dt) a user would pick for it.

    python benchmarks/tolerance_sweep.py [--cases 1000] [--seed 0] [--scenes prescribed torque]
                                         [--tolerances 1e-4 1e-6] [--rounds 3]
    python benchmarks/tolerance_sweep.py --quick --out DIR                      (seconds)

A user sweeping many designs at a tolerance would otherwise choose one N and one step for the whole
sweep: the cheapest that meets the tolerance on every case. For ``--cases`` random cases per scene
(``random_cases.draw_wide``: the mass anywhere on the rod, beta from 0.01, light and heavy hubs),
this finds that uniform choice by a search over N and dt = save_dt / m against converged references
(the modal method at N 192 and save_dt / 4 for the prescribed scene; the exponential method at N 192
and save_dt / 16 for the torque scene, above every candidate N, each checked against a run at N 144
and against one at twice its step;
a case whose reference is not converged to a tenth of the tolerance is left out of that tolerance's
comparison, and counted), then times the tolerance-mode sweep and the uniform sweep side by side
(alternately, ``--rounds`` times; medians), each as one chunk through the worker
(``execute.worker.run_chunk``, one process). It records for tolerance mode how many cases report
their target met and how many of those miss it against the reference (by more than 1x and 1.5x), and
the same for the uniform choice.

Writes ``tolerance_sweep.json`` and ``tolerance_sweep.md`` to ``results/benchmarks`` (or
``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import statistics
import sys
import time

import numpy as np
from random_cases import draw_wide

from hubrod_sweep.execute.worker import run_chunk
from hubrod_sweep.tolerance import error_model

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
SAVE_DT = 0.05
# Method of each scene (tolerance mode's default there; the uniform choice uses the same).
METHOD = {"prescribed": "modal", "torque": "exponential"}
# References: (N, steps per sample) and the N of their check run.
REFERENCE = {"prescribed": (192, 4, 144), "torque": (192, 16, 144)}
QUICK_REFERENCE = {"prescribed": (32, 2, 24), "torque": (24, 2, 18)}
# The uniform choice's candidates: N and steps per sample.
CANDIDATE_N = (2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128)
# A reference is good enough for a tolerance when its own error is below this share of it.
REFERENCE_SHARE = 0.1
CANDIDATE_M = (1, 2, 4, 8, 16)
FIELDS = ("tip_v", "tip_w", "status")
TOL_FIELDS = (*FIELDS, "N_chosen", "dt_chosen", "error_estimate")


def tips(out: dict) -> np.ndarray:
    return np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])


def errors(out: dict, ref: np.ndarray) -> np.ndarray:
    """Relative tip error of every case (max over samples over the reference's max)."""
    t = tips(out)
    return np.array([error_model.relative_difference(t[i], ref[i]) for i in range(len(ref))])


def run(scene: str, cases: list[dict], fields=FIELDS, **fixed) -> tuple[dict, float]:
    """The cases as one chunk: outputs and wall seconds."""
    t0 = time.perf_counter()
    out = run_chunk(scene, [{**c, **fixed} for c in cases], fields)
    return out, time.perf_counter() - t0


def references(scene: str, cases: list[dict], quick: bool) -> tuple[np.ndarray, np.ndarray]:
    """The converged tips and each reference's own error: the larger of its error in N
    (against a run at fewer modes) and in dt (its difference to a run at twice the step,
    over 2^2 - 1: the lowest order the methods fall to)."""
    n, m, n_check = (QUICK_REFERENCE if quick else REFERENCE)[scene]
    fixed = {"integrator": METHOD[scene], "target_error": None}
    ref, _ = run(scene, cases, N=n, dt=SAVE_DT / m, **fixed)
    check, _ = run(scene, cases, N=n_check, dt=SAVE_DT / m, **fixed)
    coarse, _ = run(scene, cases, N=n, dt=2.0 * SAVE_DT / m, **fixed)
    ref_tips = tips(ref)
    in_dt = errors(coarse, ref_tips) / 3.0
    return ref_tips, np.maximum(errors(check, ref_tips), in_dt)  # (NaN: step refused, left out)


def uniform_choice(scene: str, cases: list[dict], ref: np.ndarray, tol: float) -> dict:
    """The cheapest single (N, dt) meeting ``tol`` on every case (None if none does)."""
    best = None
    for m in CANDIDATE_M:
        for n in CANDIDATE_N:
            out, seconds = run(scene, cases, N=n, dt=SAVE_DT / m, integrator=METHOD[scene])
            worst = float(np.max(errors(out, ref)))
            if worst <= tol:
                if best is None or seconds < best["seconds"]:
                    best = {"N": n, "m": m, "dt": SAVE_DT / m, "worst": worst, "seconds": seconds}
                break  # (more modes at this step only cost more)
    return best


def tolerance_run(scene: str, cases: list[dict], ref: np.ndarray, tol: float) -> dict:
    out, seconds = run(scene, cases, TOL_FIELDS, target_error=tol, integrator=METHOD[scene])
    err = errors(out, ref)
    est = np.asarray(out["error_estimate"], dtype=float)
    met = est <= tol  # the case says its target is met
    return {
        "seconds": seconds,
        "worst_over_tol": float(np.nanmax(err) / tol),
        "reported_met": int(met.sum()),
        "met_but_missed": int((met & (err > tol)).sum()),
        "met_but_missed_1_5x": int((met & (err > 1.5 * tol)).sum()),
        "estimate_over_true_median": float(np.nanmedian(est / np.maximum(err, 1e-300))),
        "failed": int((np.asarray(out["status"]) % 4 != 0).sum()),  # statuses other than 0, 4
        "N_median": float(np.median(out["N_chosen"])),
    }


def timed_pair(scene, cases, tol, uniform, rounds) -> tuple[float, float]:
    """Median wall seconds of the tolerance-mode and the uniform sweep, alternated."""
    t_tol, t_uni = [], []
    for _ in range(rounds):
        t_tol.append(run(scene, cases, TOL_FIELDS, target_error=tol, integrator=METHOD[scene])[1])
        fixed = {"N": uniform["N"], "dt": uniform["dt"], "integrator": METHOD[scene]}
        t_uni.append(run(scene, cases, **fixed)[1])
    return statistics.median(t_tol), statistics.median(t_uni)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", nargs="*", default=["prescribed", "torque"])
    parser.add_argument("--tolerances", nargs="*", type=float, default=[1e-4, 1e-6])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="a few short cases")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    count = 6 if args.quick else args.cases
    tols = args.tolerances[:1] if args.quick else args.tolerances
    rng = np.random.default_rng(args.seed)
    rows = []
    for scene in args.scenes:
        cases = [draw_wide(scene, rng, t_end=3.0 if args.quick else None) for _ in range(count)]
        for c in cases:
            c.update(save_dt=SAVE_DT, substep=False, shortcuts=True, N=4, dt=SAVE_DT)
        ref, ref_err = references(scene, cases, args.quick)
        run(scene, cases[:2], TOL_FIELDS, target_error=tols[0], integrator=METHOD[scene])  # (warm)
        for tol in tols:
            good = ref_err <= REFERENCE_SHARE * tol
            kept, kept_ref = [c for c, g in zip(cases, good, strict=True) if g], ref[good]
            uniform = uniform_choice(scene, kept, kept_ref, tol)
            tmode = tolerance_run(scene, kept, kept_ref, tol)
            row = {"scene": scene, "tolerance": tol, "cases": len(kept), "drawn": count,
                   "tolerance_mode": tmode, "uniform": uniform,
                   "reference_error_max": float(np.max(ref_err[good]))}  # fmt: skip
            if uniform is not None:
                row["seconds_tolerance"], row["seconds_uniform"] = timed_pair(
                    scene, kept, tol, uniform, 1 if args.quick else args.rounds
                )
                row["ratio"] = row["seconds_tolerance"] / row["seconds_uniform"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"quick": args.quick, "seed": args.seed, "rows": rows}
    (args.out / "tolerance_sweep.json").write_text(json.dumps(summary, indent=2))
    (args.out / "tolerance_sweep.md").write_text(markdown(rows))
    return 0


def markdown(rows: list[dict]) -> str:
    lines = [
        "| scene | tol | cases | tolerance mode | uniform (N, dt) | uniform | ratio "
        "| met, missed > 1x / 1.5x | worst / tol | reference error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        u, t = r["uniform"], r["tolerance_mode"]
        uni = f"N {u['N']}, {u['dt']:g}" if u else "none meets it"
        lines.append(
            f"| {r['scene']} | {r['tolerance']:g} | {r['cases']} "
            f"| {r.get('seconds_tolerance', math.nan):.3f} s | {uni} "
            f"| {r.get('seconds_uniform', math.nan):.3f} s | {r.get('ratio', math.nan):.2f} "
            f"| {t['reported_met']}, {t['met_but_missed']} / {t['met_but_missed_1_5x']} "
            f"| {t['worst_over_tol']:.2f} | {r['reference_error_max']:.1e} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
