"""Time per step of the exponential method's kernel (torque scene).

Run on demand from the repository root:

    python benchmarks/exponential_step.py            ->  results/benchmarks/exponential_step.json
    python benchmarks/exponential_step.py --label L --out DIR  ->  DIR/exponential_step_L.json

To compare two versions of the code, run them alternately, a few rounds each, with a label
each, and compare the minima: this machine has slow spells.

"kernel" times ``torque_exponential.solve`` on a rod prepared once (the integrator's
cost); "case" times ``execute.worker.simulate`` (model, set-up and outputs included). The case
is the torque case of ``tolerance_cost.py`` at dt = save_dt = 0.05 (800 steps) for
several N; the stored tip samples' checksums show that a change left the results unchanged
beyond round-off.
"""

from __future__ import annotations

import sys

import kernel_speed
import tolerance_cost as tc
from kernel_speed import timing_row, timings

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.methods import exponential as torque_exponential
from hubrod_sweep.scenes import common as scenes

# Repeats per timing (each one run of the case).
REPEATS = 51
QUICK_REPEATS = 2
QUICK_T_END = 1.0
# Numbers of modes timed (the per-step cost is a fixed part plus a part per mode).
NS = (2, 4, 7, 25)
QUICK_NS = (2, 4)
DT = 0.05


def measure(quick: bool) -> list[dict]:
    scene, inputs = tc.CASES["torque_mid_mass"]
    inputs = {**inputs, **tc.COMMON, "integrator": "exponential", "dt": DT}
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
        case_s, case_min = timings(lambda case=case: simulate(scene, case), repeats)
        kernel, case = (kernel_s, kernel_min), (case_s, case_min)
        rows.append({"N": n, "dt": DT, **timing_row(steps, kernel, case, samples)})
    return rows


def main(argv=None) -> int:
    """Measure and write ``exponential_step.json``; returns the exit status."""
    doc = __doc__.split("\n\n")[0]
    return kernel_speed.run(argv, doc, "exponential_step", measure, lambda r: f"N {r['N']:3d}")


if __name__ == "__main__":
    sys.exit(main())
