"""A lower bound for RK4: floating-point work per step and per case, and the share of peak.

Run on demand from the repository root:

    python benchmarks/rk4_roofline.py            ->  results/benchmarks/rk4_roofline.json
    python benchmarks/rk4_roofline.py --quick --out DIR

- Work: the floating-point operations per RK4 step, counted from the loops of
  ``kernels/rk4/`` and ``kernels/output.py`` (loop-invariant products
  such as 2 gamma counted once per evaluation, as the compiler hoists them); the speed
  profile's sin and cos are counted apart. Per case: times the steps of the run that
  reaches a relative tip error of 1e-6 (from ``work_precision_summary.json`` when present,
  else the largest stable step).
- Peak: one core's double-precision rate, estimated by a numpy matmul (OpenBLAS, one
  thread: the OMP/OPENBLAS/MKL thread counts are set to 1 in a subprocess).
- Where the time goes: the step is split into the kernels it runs (2 profile
  evaluations and the monitoring), each timed alone in a loop, next to the measured whole
  step; the mode loops (both scenes run in modal coordinates: ``rk4.prescribed_step``,
  ``rk4.torque_step``) are what the measured step leaves.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import numba
import numpy as np
import precision_common as pc

from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.output import observe_support, row_support
from hubrod_sweep.kernels.rk4.solve import forcing
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.scenes import torque as torque_scene

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# Matrix order of the peak measurement, and its repeats (the best is kept).
MATMUL_ORDER = 2048
MATMUL_REPEATS = 5
QUICK_MATMUL_ORDER = 512
# Mode counts of the per-step scaling table, and its (shortened) interval.
N_VALUES = (1, 2, 4, 8, 12, 16, 24, 32)
SCALING_T_END = 5.0
QUICK_N_VALUES = (4,)
# Steps of each micro-benchmark loop, and repeats of every timing (the minimum is kept:
# these are costs of code, not of a case, and the minimum is least disturbed by other load).
MICRO_STEPS = 20000
REPEATS = 9
QUICK_REPEATS = 2
# Times in the spin-up phase (where the profile's sin and cos are evaluated) for the
# forcing micro-benchmark.
SPIN_UP_TIME = 7.0
# Operations of one profile evaluation besides its sin and cos (eq. 27, spin-up phase).
PROFILE_FLOPS = 12
# Decoupled prescribed RK4: operations per mode and step, and per step besides the modes.
MODE_FLOPS = 108
STEP_FLOPS = 6
# Decoupled torque RK4, per mode and step: stage 1 22 (Rx 6, Rs 5, the hub sums 6 + 5),
# stages 2-4 35 each (the previous stage's Euler terms 5, the stage state 8, then as stage
# 1), stage 4's Euler terms and the update 29: 156; per step 42 (gamma, 2 gamma, gamma^2
# and gamma' at four stages, the theta and gamma updates).
TORQUE_MODE_FLOPS = 156
TORQUE_STEP_FLOPS = 42
# Monitored outputs (tip_v, tip_w, root_mv, root_mw): each a dot product over N entries.
N_MONITORED = 4

PEAK_SNIPPET = """
import time, numpy as np
n, reps = {order}, {repeats}
a = np.random.default_rng(0).random((n, n)); b = np.random.default_rng(1).random((n, n))
a @ b
best = min((lambda t0: (a @ b, time.perf_counter() - t0)[1])(time.perf_counter())
           for _ in range(reps))
print(2.0 * n**3 / best / 1e9)
"""


def flops_per_step(scene: str, n: int) -> dict:
    """Floating-point operations of one RK4 step of the scene's kernel, by part.

    prescribed (``rk4.prescribed.prescribed_step``, modal coordinates), per mode: stage 1 15 (its
    omega^2 - gamma^2 and two accelerations of 7), stages 2-4 8 for the stage state plus
    14 (+1 where gamma changes), the update 6 per entry (24), delta phi_a 1: 108; per step
    6 for 2 gamma and gamma^2 at three times.
    torque (``rk4.torque.torque_step``, modal coordinates): TORQUE_MODE_FLOPS per mode,
    TORQUE_STEP_FLOPS per step (see the constants).
    Both: monitoring 4 dot products over N entries (2 per entry), two profile evaluations.
    """
    prescribed = scene == "prescribed"
    per_mode, per_step = (
        (MODE_FLOPS, STEP_FLOPS) if prescribed else (TORQUE_MODE_FLOPS, TORQUE_STEP_FLOPS)
    )
    parts = {
        "modes (4 stages and update)": per_mode * n + per_step,
        "monitoring": N_MONITORED * 2 * n,
        "profile (2, besides sin/cos)": 2 * PROFILE_FLOPS,
    }
    return {
        "parts": parts,
        "total": sum(parts.values()),
        "transcendentals": 4 if prescribed else 2,
        "state_size": 4 * n if prescribed else 4 * n + 2,
    }


def machine_peak(order: int) -> float:
    """GFLOP/s of a numpy matmul on one thread, in a fresh interpreter."""
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    }
    code = PEAK_SNIPPET.format(order=order, repeats=MATMUL_REPEATS)
    out = subprocess.check_output([sys.executable, "-c", code], env=env, text=True)
    return float(out.strip())


# Micro-benchmarks: each piece of a step, run MICRO_STEPS times in a dependent chain (each
# iteration reads what the previous one wrote, as the stages of a step do).


@numba.njit(error_model="numpy")
def _forcing_loop(scene, steps, t0, h, prm):
    s = 0.0
    for i in range(steps):
        f_mid = forcing(scene, t0 + i * h + 0.5 * h, prm)
        f_end = forcing(scene, t0 + (i + 1) * h, prm)
        s += f_mid[0] + f_end[1]
    return s


@numba.njit(error_model="numpy")
def _observe_loop(steps, probe, n_peak, lo, hi, y, peaks):
    s = 0
    for i in range(steps):
        y[0] = 1e-12 * i
        s += observe_support(probe, n_peak, lo, hi, y, 1e6, peaks)
    return s


def best_of(fn, repeats: int) -> float:
    """Smallest wall time of ``fn()`` over ``repeats`` calls after a warm-up call."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def breakdown(case: pc.Case, dt: float, repeats: int) -> dict:
    """ns per step of the whole kernel and of each of its parts timed alone."""
    model = scenes.build_model(case.inputs)
    n = model.n
    prescribed = case.scene == "prescribed"
    sid = layout.PRESCRIBED if prescribed else layout.TORQUE
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP] = case.inputs["gamma0"] if prescribed else case.inputs["E0"]
    prm[layout.P_T], prm[layout.P_DELTA] = case.inputs["T"], case.inputs["delta"]
    if not prescribed:
        prm[layout.P_JEFF] = torque_scene.j_eff(
            model, case.inputs["eta_h"], case.inputs["eta_1"], case.inputs["delta"]
        )
    nq = 2 * n if prescribed else 2 * n + 1
    ny = 2 * nq
    rng = np.random.default_rng(0)
    z = 1e-3 * rng.random(ny)
    probe = scenes.probes(model, 0 if prescribed else 1, nq, False)
    lo, hi = row_support(probe)
    peaks = np.zeros(N_MONITORED)
    steps = MICRO_STEPS
    parts = {
        "profile (2)": best_of(lambda: _forcing_loop(sid, steps, SPIN_UP_TIME, dt, prm), repeats),
        "monitoring": best_of(
            lambda: _observe_loop(steps, probe, N_MONITORED, lo, hi, z.copy(), peaks), repeats
        ),
    }
    parts_ns = {key: 1e9 * sec / steps for key, sec in parts.items()}
    whole = best_of(pc.kernel_call(case, dt), repeats)
    n_steps = pc.engine_steps(case, dt)
    out = {
        "measured_step_ns": 1e9 * whole / n_steps,
        "parts_alone_ns": parts_ns,
        "sum_of_parts_ns": sum(parts_ns.values()),
        "steps": n_steps,
        "kernel_seconds": whole,
    }
    # the mode loops are one block of code: their time is what the rest leaves
    out["modes_by_difference_ns"] = out["measured_step_ns"] - out["sum_of_parts_ns"]
    return out


def target_dt(name: str, case: pc.Case, out_dir: pathlib.Path) -> tuple[float, str]:
    """The rk4 step that reaches the target error (from the work-precision summary).

    Of the runs the summary's rk4 time at the target rests on, the one that reaches it;
    without a (full) summary, the largest stable step.
    """
    path = out_dir / "work_precision_summary.json"
    if path.exists():
        summary = json.loads(path.read_text())
        at = summary["times_at_target_seconds"].get(name, {}).get("rk4", {})
        ok = [r for r in at.get("runs", []) if r["error"] <= summary["target_error"]]
        if ok and not summary["quick"]:
            run = max(ok, key=lambda r: r["dt"])
            return float(run["dt"]), f"rk4 run at relative error {run['error']:.2e}"
    m = 1
    while not pc.rk4_stable(case, case.inputs["save_dt"] / m):
        m += 1
    return case.inputs["save_dt"] / m, "largest stable step"


def main(argv=None) -> int:
    """Count, measure, write ``rk4_roofline.json``; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small matmul, one N")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--wait-idle", type=float, default=0.0, help="max wait for idle CPU [s]")
    args = parser.parse_args(argv)
    repeats = QUICK_REPEATS if args.quick else REPEATS
    idle = pc.wait_for_idle(args.wait_idle)
    peak = machine_peak(QUICK_MATMUL_ORDER if args.quick else MATMUL_ORDER)
    print(f"one-thread numpy matmul: {peak:.1f} GFLOP/s (the peak used below)")
    result = {
        "peak_gflops_one_core": peak,
        "idle_fraction_before": idle,
        "cases": {},
        "scaling": [],
    }
    all_cases = pc.cases(1.0 if args.quick else None)
    for name, case in all_cases.items():
        dt, why = target_dt(name, case, args.out)
        work = flops_per_step(case.scene, case.n)
        timing = breakdown(case, dt, repeats)
        gflops = work["total"] / timing["measured_step_ns"]
        entry = {
            "dt": dt,
            "dt_from": why,
            "flops_per_step": work,
            "flops_per_case": work["total"] * timing["steps"],
            "gflops": gflops,
            "fraction_of_peak": gflops / peak,
            **timing,
        }
        result["cases"][name] = entry
        print(
            f"{name}: {work['total']} flops/step (+{work['transcendentals']} sin/cos), "
            f"{timing['steps']} steps, {entry['flops_per_case']:.3g} flops/case; "
            f"{timing['measured_step_ns']:.0f} ns/step = {gflops:.2f} GFLOP/s "
            f"= {100 * gflops / peak:.1f}% of peak"
        )
        for part, ns in timing["parts_alone_ns"].items():
            print(f"    {part:22s} {ns:8.1f} ns alone")
    short = pc.cases(SCALING_T_END)
    for scene, base in (("prescribed", short["fig05_N4"]), ("torque", short["fig08_N4"])):
        for n in QUICK_N_VALUES if args.quick else N_VALUES:
            case = pc.with_n(base, n)
            m = 1
            while not pc.rk4_stable(case, case.inputs["save_dt"] / m):
                m += 1
            dt = case.inputs["save_dt"] / m
            sec = best_of(pc.kernel_call(case, dt), repeats)
            ns = 1e9 * sec / pc.engine_steps(case, dt)
            work = flops_per_step(scene, n)["total"]
            result["scaling"].append(
                {
                    "scene": scene,
                    "N": n,
                    "step_ns": ns,
                    "flops_per_step": work,
                    "gflops": work / ns,
                    "fraction_of_peak": work / ns / peak,
                }
            )
            print(f"  {scene:10s} N = {n:2d}: {ns:8.1f} ns/step, {work / ns:5.2f} GFLOP/s")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "rk4_roofline.json"
    path.write_text(json.dumps(result, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
