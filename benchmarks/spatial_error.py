"""Spatial error: the tip error against the number of modes N, and the cheapest (N, dt, method).

Run on demand from the repository root:

    python benchmarks/spatial_error.py [--wait-idle 600]    (a few minutes)
    python benchmarks/spatial_error.py --quick --out DIR     (seconds: small N, short run)

For the Fig. 5 prescribed case and the Fig. 8 torque case (``precision_common``):

- the spatial error: the tip series at N modes, converged in time, against the one at
  N = 40 (relative l-inf over tip_v and tip_w, as everywhere in these benchmarks). In time
  "converged" means: the modal method at save_dt / 8 (prescribed; its time error is at
  round-off), RK4 at its stability limit or save_dt / 32 if smaller (torque). The N = 40
  reference is checked against a second solution (RK4 at N = 40 for the prescribed scene,
  RK4 at half the step for the torque scene);
- the total error (space and time) of every (method, N, dt) of a ladder (rk4, newmark, and
  modal for the prescribed scene, exponential for the torque scene) against the same
  reference, and the cheapest run reaching 1e-2, 1e-4 and 1e-6.

Writes ``spatial_error.csv`` (error against N), ``spatial_error_cheapest.csv`` (the cheapest
run per target), ``spatial_error_runs.csv`` (every run), ``spatial_error.json`` and
``spatial_error.png`` to ``results/benchmarks`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys

import numpy as np
import precision_common as pc

from hubrod_sweep.methods import step_limits
from hubrod_sweep.scenes import common as scenes

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# Number of modes of the reference.
N_REFERENCE = 40
# Mode counts examined.
N_VALUES = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24)
# Targets of total relative tip error.
TARGETS = (1e-2, 1e-4, 1e-6)
# Runs are made only for N whose spatial error is below the loosest target times this
# (a larger N cannot be cheaper for a target it already misses in space alone).
SPATIAL_MARGIN = 1.0
# "Converged in time": modal at save_dt / MODAL_SUBSTEPS; RK4 at save_dt / m with m the
# larger of its smallest stable m and RK4_CONVERGED_M (time error ~1e-9 at N = 4; at large
# N the stability limit is far below that), halved again for the reference's check.
MODAL_SUBSTEPS = 8
RK4_CONVERGED_M = 32
# Ladders (dt = save_dt / m): RK4 from its smallest stable m times these factors.
RK4_FACTORS = (1.0, 1.5, 2.0, 3.0, 4.0, 8.0)
NEWMARK_M = (1, 2, 4, 8, 16, 32, 64, 128, 256)
MODAL_M = (1, 2, 4)
# Quick mode.
QUICK_T_END = 2.0
QUICK_N_REFERENCE = 8
QUICK_N_VALUES = (2, 4)
QUICK_RK4_FACTORS = (1.0, 2.0)
QUICK_NEWMARK_M = (8,)
QUICK_MODAL_M = (1,)
QUICK_REPEATS = 1
# Timing repeats (median) of the ladder runs.
REPEATS = 5
RUN_FIELDS = ("case", "method", "N", "dt", "error", "seconds", "other_load")


def smallest_stable_m(case: pc.Case) -> int:
    """The smallest m for which RK4 accepts dt = save_dt / m."""
    save_dt = case.inputs["save_dt"]
    rate = step_limits.fastest_rate(case.scene, case.inputs, scenes.build_model(case.inputs))
    m = max(1, math.ceil(save_dt * rate / step_limits.RK4_STABILITY))
    while not pc.rk4_stable(case, save_dt / m):
        m += 1
    return m


def converged(case: pc.Case, finer: bool = False) -> dict:
    """The tip series of ``case`` converged in time (see the module docstring)."""
    save_dt = case.inputs["save_dt"]
    if case.scene == "prescribed" and not finer:
        return pc.run_engine(case, "modal", save_dt / MODAL_SUBSTEPS)
    m = max(smallest_stable_m(case), RK4_CONVERGED_M) * (2 if finer else 1)
    return pc.run_engine(case, "rk4", save_dt / m)


def ladder(case: pc.Case, quick: bool) -> list[tuple[str, float]]:
    """(method, dt) of the runs made at this case's N."""
    save_dt = case.inputs["save_dt"]
    m_min = smallest_stable_m(case)
    factors = QUICK_RK4_FACTORS if quick else RK4_FACTORS
    runs = [("rk4", save_dt / m) for m in sorted({math.ceil(m_min * f) for f in factors})]
    runs += [("newmark", save_dt / m) for m in (QUICK_NEWMARK_M if quick else NEWMARK_M)]
    if case.scene == "prescribed":
        runs += [("modal", save_dt / m) for m in (QUICK_MODAL_M if quick else MODAL_M)]
    else:
        runs += [("exponential", save_dt / m) for m in (QUICK_MODAL_M if quick else MODAL_M)]
    return runs


def study(name: str, base: pc.Case, quick: bool, wait: float) -> dict:
    """Spatial error curve, every ladder run and the cheapest run per target of one case."""
    n_ref = QUICK_N_REFERENCE if quick else N_REFERENCE
    ref_case = pc.with_n(base, n_ref)
    ref = converged(ref_case)
    check = converged(ref_case, finer=True) if base.scene == "torque" else None
    if base.scene == "prescribed":
        # RK4 at N = 40 (a different method) checks the modal reference
        m = max(smallest_stable_m(ref_case), RK4_CONVERGED_M)
        check = pc.run_engine(ref_case, "rk4", ref_case.inputs["save_dt"] / m)
    check_diff = pc.tip_error(check["tip_v"], check["tip_w"], ref["tip_v"], ref["tip_w"])
    print(f"{name}: reference N = {n_ref}, check difference {check_diff:.2e}", flush=True)
    repeats = QUICK_REPEATS if quick else REPEATS
    # quick runs only check that everything runs: no long batches, no load checks
    batch = 0.0 if quick else pc.MIN_BATCH_SECONDS
    retries = 0 if quick else pc.LOAD_RETRIES
    spatial, runs = [], []
    idle = pc.wait_for_idle(wait)
    for n in QUICK_N_VALUES if quick else N_VALUES:
        case = pc.with_n(base, n)
        out = converged(case)
        err_n = pc.tip_error(out["tip_v"], out["tip_w"], ref["tip_v"], ref["tip_w"])
        spatial.append({"case": name, "N": n, "spatial_error": err_n})
        print(f"  N = {n:2d}: spatial error {err_n:.3e}", flush=True)
        if err_n > max(TARGETS) * SPATIAL_MARGIN:
            continue
        for method, dt in ladder(case, quick):
            seconds, _, out, load = pc.timed(
                lambda m=method, dt=dt, case=case: pc.run_engine(case, m, dt),
                repeats,
                min_batch=batch,
                retries=retries,
            )
            err = pc.tip_error(out["tip_v"], out["tip_w"], ref["tip_v"], ref["tip_w"])
            runs.append(
                {
                    "case": name,
                    "method": method,
                    "N": n,
                    "dt": dt,
                    "error": err,
                    "seconds": seconds,
                    "other_load": load,
                }
            )
    cheapest = []
    for target in TARGETS:
        ok = [r for r in runs if r["error"] <= target]
        best = min(ok, key=lambda r: r["seconds"]) if ok else None
        cheapest.append({"case": name, "target": target, **(best or {"method": "none"})})
        if best:
            print(
                f"  error <= {target:g}: {best['method']} N = {best['N']} dt = {best['dt']:.4g}"
                f" ({1e3 * best['seconds']:.3f} ms, error {best['error']:.2e})"
            )
        else:
            print(f"  error <= {target:g}: not reached")
    return {
        "reference": {"N": n_ref, "check_difference": check_diff, "idle_fraction": idle},
        "spatial": spatial,
        "runs": runs,
        "cheapest": cheapest,
    }


def write_csv(path: pathlib.Path, rows: list[dict], fields) -> None:
    """Rows as CSV with the given columns (missing ones left empty)."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def plot(path: pathlib.Path, results: dict) -> None:
    """Spatial error against N, and total error against time of every run, per case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 2, figsize=(11.0, 4.2 * len(results)), squeeze=False)
    for row, (name, res) in enumerate(results.items()):
        ax = axes[row, 0]
        ns = [s["N"] for s in res["spatial"]]
        ax.semilogy(ns, [s["spatial_error"] for s in res["spatial"]], "o-")
        for t in TARGETS:
            ax.axhline(t, color="0.6", linestyle="--", linewidth=1)
        ax.set_xlabel("N (modes per direction)")
        ax.set_ylabel(f"tip error vs N = {res['reference']['N']}")
        ax.set_title(f"{name}: spatial error (converged in time)")
        ax.grid(True, which="both", alpha=0.3)
        ax = axes[row, 1]
        for method, marker in (
            ("rk4", "o"),
            ("newmark", "s"),
            ("modal", "D"),
            ("exponential", "P"),
        ):
            pts = [(r["error"], r["seconds"]) for r in res["runs"] if r["method"] == method]
            pts = [(e, s) for e, s in pts if np.isfinite(e) and e > 0]
            if pts:
                e, s = zip(*pts, strict=True)
                ax.loglog(e, s, marker, label=method, alpha=0.6)
        for c in res["cheapest"]:
            if c["method"] != "none":
                ax.loglog(c["error"], c["seconds"], "k*", markersize=12)
                ax.annotate(f"N={c['N']}", (c["error"], c["seconds"]), fontsize=8)
        for t in TARGETS:
            ax.axvline(t, color="0.6", linestyle="--", linewidth=1)
        ax.set_xlabel("total relative tip error")
        ax.set_ylabel("time per case [s]")
        ax.set_title(f"{name}: every (method, N, dt); cheapest per target starred")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """Run the study; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small N, short interval")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--wait-idle", type=float, default=0.0, help="max wait for idle CPU [s]")
    args = parser.parse_args(argv)
    all_cases = pc.cases(QUICK_T_END if args.quick else None)
    bases = {"fig05": all_cases["fig05_N4"], "fig08": all_cases["fig08_N4"]}
    results = {name: study(name, base, args.quick, args.wait_idle) for name, base in bases.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    spatial = [s for r in results.values() for s in r["spatial"]]
    runs = [s for r in results.values() for s in r["runs"]]
    cheapest = [s for r in results.values() for s in r["cheapest"]]
    write_csv(args.out / "spatial_error.csv", spatial, ("case", "N", "spatial_error"))
    write_csv(args.out / "spatial_error_runs.csv", runs, RUN_FIELDS)
    write_csv(args.out / "spatial_error_cheapest.csv", cheapest, ("target", *RUN_FIELDS))
    (args.out / "spatial_error.json").write_text(json.dumps(results, indent=2))
    plot(args.out / "spatial_error.png", results)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
