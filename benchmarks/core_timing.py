"""Time per RK4 / Newmark step (whole case, compile excluded) and the compile time of the
kernels with a cold and a warm numba cache. Run on demand:

    python benchmarks/core_timing.py        ->  results/benchmarks/core_timing.json

Each time is the median of repeats after a warm-up call, quoted with the relative tip error
of the same run against a converged solution (RK4 at dt / 8), so speed is never read
without accuracy.
"""

from __future__ import annotations

import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from hubrod_sweep.execute.worker import simulate

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks" / "core_timing.json"
# Repeats per timing (the median is quoted).
REPEATS = 7
# The paper's Fig. 5 case.
FIG05 = {
    "alpha": 0.1,
    "beta": 1.0,
    "delta": 0.1,
    "gamma0": 0.2,
    "T": 15.0,
    "t_end": 60.0,
    "save_dt": 0.05,
    "model": "galerkin",
}
FIG08 = {
    "alpha": 0.5,
    "beta": 1.0,
    "delta": 0.05,
    "E0": 1.0,
    "T": 40.0,
    "eta_h": 20.0,
    "eta_1": 1.25e-5,
    "t_end": 50.0,
    "save_dt": 0.05,
    "model": "galerkin",
}

COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
from hubrod_sweep.execute.worker import simulate
inp = dict(alpha=0.1, beta=1.0, delta=0.1, gamma0=0.2, T=15.0, t_end=1.0, save_dt=0.05,
           dt=0.01, N=4, model="galerkin")
for m in ("rk4", "newmark"):
    simulate("prescribed", dict(inp, integrator=m))
    simulate("torque", dict(inp, integrator=m, E0=1.0, eta_h=1.0, eta_1=0.0))
print(time.perf_counter() - t0)
"""


def timed(fn) -> float:
    fn()
    samples = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def step_figures(scene: str, base: dict, n: int, method: str, dt: float) -> dict:
    inputs = {**base, "N": n, "integrator": method, "dt": dt}
    ref = simulate(scene, {**inputs, "integrator": "rk4", "dt": dt / 8, "substep": True})
    out = simulate(scene, inputs)
    err = max(np.abs(out[k] - ref[k]).max() / np.abs(ref[k]).max() for k in ("tip_v", "tip_w"))
    seconds = timed(lambda: simulate(scene, inputs))
    steps = round(inputs["t_end"] / dt)
    return {
        "scene": scene,
        "N": n,
        "method": method,
        "dt": dt,
        "steps": steps,
        "case_seconds": seconds,
        "step_microseconds": 1e6 * seconds / steps,
        "relative_tip_error": float(err),
    }


def compile_seconds() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        run = [sys.executable, "-c", COMPILE_SNIPPET]
        cold = float(subprocess.check_output(run, env=env, text=True))
        warm = float(subprocess.check_output(run, env=env, text=True))
    return {"cold_cache_seconds": cold, "warm_cache_seconds": warm}


def main() -> None:
    rows = []
    for n, dt in ((4, 0.01), (16, 0.0005)):
        rows.append(step_figures("prescribed", FIG05, n, "rk4", dt))
        rows.append(step_figures("prescribed", FIG05, n, "newmark", dt))
    rows.append(step_figures("torque", FIG08, 4, "rk4", 0.005))
    rows.append(step_figures("torque", FIG08, 4, "newmark", 0.005))
    figures = {"steps": rows, "compile": compile_seconds()}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(figures, indent=2))
    for r in rows:
        print(
            f"{r['scene']:10s} N={r['N']:2d} {r['method']:8s} dt={r['dt']:<7g} "
            f"{r['step_microseconds']:7.3f} us/step  case {1e3 * r['case_seconds']:8.2f} ms"
            f"  rel. tip error {r['relative_tip_error']:.2e}"
        )
    print(figures["compile"])


if __name__ == "__main__":
    main()
