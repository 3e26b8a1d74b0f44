"""How far tolerance mode's torque case can go: the floor of its cost ratio, measured.

Run on demand from the repository root:

    python benchmarks/tolerance_floor.py            (about a minute)
    python benchmarks/tolerance_floor.py --quick --out DIR   (seconds: a short run)

``benchmarks/tolerance_cost.py`` compares a tolerance-mode case with the best hand-picked
(N, dt) of the same method. For its torque case (exponential method) the ratio misses the
target of 2. This benchmark splits that case's cost, to show what any reworking of the
choice's Python could reach. For each tolerance, interleaved (``tolerance_cost
.interleaved``, so that a slow spell of the machine hits every item alike):

- ``tolerance``: the whole tolerance-mode case (``execute.worker.simulate`` with ``tolerance``);
- ``chosen``: the chosen (N, dt) run alone, and ``best``: the best hand-picked one, both
  as ordinary cases (``execute.worker.simulate``);
- ``other_kernels``: the kernel calls alone (``torque_exponential.solve`` on inputs
  prepared beforehand) of every run the choice made besides the chosen one (the time
  probes and the first rungs), and ``chosen_kernel``, ``best_kernel`` the same for those.

and from them the ratios to ``best``:

- ``measured``: tolerance / best, the ratio of ``tolerance_cost.py``;
- ``floor_python``: (other_kernels + chosen) / best, if the other runs cost only their
  kernel time and the choice itself no time at all: no rework of the Python can go lower;
- ``floor_compiled``: (other_kernels + chosen_kernel + best - best_kernel) / best, if every
  run and the choice were made in one compiled call, with the Python of one ordinary case;
- ``python_budget``: 2 best - other_kernels - chosen, the time the other runs' and the
  choice's Python may take for the ratio to be 2, next to ``python_measured``,
  tolerance - other_kernels - chosen.

The best (N, dt) of each tolerance is read from ``tolerance_cost.json`` (``--cost``; its
rows of ``torque_mid_mass`` with the exponential method), or given (``--best N DT``, as
the quick mode does: it makes no claim). Writes ``tolerance_floor.json`` and
``tolerance_floor.md`` to ``results/benchmarks`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import tolerance_cost as tc

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.methods import exponential as te
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.tolerance import controller as tolerance

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
CASE = "torque_mid_mass"
METHOD = "exponential"
# Rounds of the interleaved timing (each item takes tolerance_cost.ROUND_SECONDS a round).
ROUNDS = 31
QUICK_ROUNDS = 2
QUICK_BEST = (4, 0.05)
ITEMS = ("tolerance", "chosen", "best", "other_kernels", "chosen_kernel", "best_kernel")


def best_pairs(cost: pathlib.Path) -> dict[float, tuple[int, float]]:
    """The best hand-picked (N, dt) of each tolerance, from tolerance_cost.json."""
    rows = json.loads(cost.read_text())["rows"]
    found = {
        float(r["tolerance"]): (int(r["best_N"]), float(r["best_dt"]))
        for r in rows
        if r["case"] == CASE and r["method"] == METHOD
    }
    if not found:
        raise SystemExit(f"{cost} has no row of {CASE} by the {METHOD} method")
    return found


def kernel_call(inputs: dict, n: int, dt: float, spacing: float):
    """The exponential kernel's call of one run, its inputs prepared beforehand."""
    case = {**inputs, "N": n, "dt": dt, "save_dt": spacing, "integrator": METHOD}
    prep = te.prepare(case, scenes.build_model(case))
    grid = te.checked_grid(prep, float(case["t_end"]), spacing, dt)
    return lambda: te.solve(prep, grid, dt)


def measure(inputs: dict, tol: float, best: tuple[int, float], rounds: int) -> dict:
    """The items of the module docstring for one tolerance, and the ratios."""
    case = {**inputs, "target_error": tol, "integrator": METHOD}
    choice = tolerance.choose("torque", case)
    chosen = choice.run
    others = [kernel_call(inputs, r.n, r.dt, r.save_dt) for r in choice.runs if r is not chosen]

    def other_kernels():
        for call in others:
            call()

    def ordinary(n: int, dt: float):
        one = {**inputs, "N": n, "dt": dt, "integrator": METHOD}
        return lambda: simulate("torque", one)

    fns = {
        "tolerance": lambda: simulate("torque", case),
        "chosen": ordinary(chosen.n, chosen.dt),
        "best": ordinary(*best),
        "other_kernels": other_kernels,
        "chosen_kernel": kernel_call(inputs, chosen.n, chosen.dt, chosen.save_dt),
        "best_kernel": kernel_call(inputs, best[0], best[1], float(inputs["save_dt"])),
    }
    t = tc.interleaved(fns, rounds)
    b = t["best"]
    return {
        "tolerance": tol,
        "runs": [
            {"N": r.n, "dt": r.dt, "save_dt": r.save_dt, "chosen": r is chosen} for r in choice.runs
        ],
        "best_N": best[0],
        "best_dt": best[1],
        "seconds": t,
        "ratio_measured": t["tolerance"] / b,
        "ratio_floor_python": (t["other_kernels"] + t["chosen"]) / b,
        "ratio_floor_compiled": (t["other_kernels"] + t["chosen_kernel"] + b - t["best_kernel"])
        / b,
        "python_budget_seconds": tc.TARGET_RATIO * b - t["other_kernels"] - t["chosen"],
        "python_measured_seconds": t["tolerance"] - t["other_kernels"] - t["chosen"],
    }


def write_outputs(out: pathlib.Path, rows: list[dict], quick: bool) -> None:
    (out / "tolerance_floor.json").write_text(
        json.dumps({"quick": quick, "case": CASE, "method": METHOD, "rows": rows}, indent=1)
    )
    ms = 1e3
    lines = [
        "| tol | runs (N, dt) | tolerance mode | chosen run | best | other runs' kernels "
        "| ratio measured | floor, Python free | floor, compiled | Python budget "
        "| Python measured |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        s = r["seconds"]
        runs = ", ".join(f"{x['N']}/{x['dt']:g}{'*' if x['chosen'] else ''}" for x in r["runs"])
        lines.append(
            f"| {r['tolerance']:g} | {runs} | {s['tolerance'] * ms:.3f} ms "
            f"| {s['chosen'] * ms:.3f} ms | N {r['best_N']}: {s['best'] * ms:.3f} ms "
            f"| {s['other_kernels'] * ms:.3f} ms | {r['ratio_measured']:.2f} "
            f"| {r['ratio_floor_python']:.2f} | {r['ratio_floor_compiled']:.2f} "
            f"| {r['python_budget_seconds'] * ms:.3f} ms "
            f"| {r['python_measured_seconds'] * ms:.3f} ms |"
        )
    lines.append("")
    lines.append("(* the chosen run; times are medians of interleaved rounds)")
    (out / "tolerance_floor.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a short run, a given best")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument(
        "--cost",
        type=pathlib.Path,
        default=OUT_DIR / "tolerance_cost.json",
        help="tolerance_cost.json to read the best (N, dt) of each tolerance from",
    )
    parser.add_argument(
        "--best", nargs=2, metavar=("N", "DT"), help="the best (N, dt), for every tolerance"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    _scene, inputs = tc.case_inputs(CASE, args.quick)
    if args.best or args.quick:
        n, dt = (int(args.best[0]), float(args.best[1])) if args.best else QUICK_BEST
        tols = tc.QUICK_TOLERANCES if args.quick else tc.TOLERANCES
        bests = {tol: (n, dt) for tol in tols}
    else:
        bests = best_pairs(args.cost)
    rounds = QUICK_ROUNDS if args.quick else ROUNDS
    rows = [measure(inputs, tol, best, rounds) for tol, best in sorted(bests.items())]
    write_outputs(args.out, rows, args.quick)
    print((args.out / "tolerance_floor.md").read_text())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
