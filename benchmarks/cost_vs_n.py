"""Time per case against the number of modes N, every method, with the error beside it.

    python benchmarks/cost_vs_n.py [--rounds 3]           (a few minutes)
    python benchmarks/cost_vs_n.py --quick --out DIR      (seconds: N 2 and 4, short cases)

One fixed case per scene (``precision_common``: the paper's Fig. 5 prescribed case, tau in
[0, 60], and its Fig. 8 torque case, tau in [0, 50], stored every 0.05) at N = 2, 4, 8, 16,
32, 60, run through ``execute.worker.simulate`` (one whole case: model, solve, outputs;
compile excluded) by each method of the scene at a fixed step: rk4 at dt = 0.0125 with
``substep`` on (its step is cut to its stability limit where that is shorter, so its cost
grows with the fastest mode), newmark at dt = 0.05 / 8, modal and exponential at one step per
sample (dt = 0.05). Times: the median of repeated calls, in interleaved rounds (every run once
per round), median and spread (min .. max) over the rounds. Error: the relative tip error
(``precision_common.tip_error``) against the same N converged in time: the modal method at
save_dt / 8 (prescribed) and the exponential method at save_dt / 8 (torque; checked at N 4
against RK4 at save_dt / 64).

Writes ``cost_vs_n.md``, ``cost_vs_n.json`` and ``cost_vs_n.png`` (log-log, time per case
against N, one line per method and scene) to the results directory (``results/benchmarks``
unless ``--out``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys

import precision_common as pc

from hubrod_sweep.execute.worker import simulate

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
NS = (2, 4, 8, 16, 32, 60)
QUICK_NS = (2, 4)
QUICK_T_END = 2.0
# Methods per scene and their fixed steps; rk4 substeps where its limit is shorter.
METHODS = {
    "prescribed": {"rk4": 0.0125, "newmark": pc.SAVE_DT / 8, "modal": pc.SAVE_DT},
    "torque": {"rk4": 0.0125, "newmark": pc.SAVE_DT / 8, "exponential": pc.SAVE_DT},
}
# References: the scene's exact-propagation method at save_dt / REFERENCE_SUBSTEPS.
REFERENCE_METHOD = {"prescribed": "modal", "torque": "exponential"}
REFERENCE_SUBSTEPS = 8
# The torque reference's check: RK4 at save_dt / CHECK_SUBSTEPS at N = CHECK_N.
CHECK_SUBSTEPS, CHECK_N = 64, 4
# Repeats per timing (at least; a run shorter than MIN_BATCH is repeated to fill it).
REPEATS, MIN_BATCH, BUDGET = 3, 0.2, 3.0
STYLE = {"prescribed": "-", "torque": "--"}
COLOUR = {"rk4": "C0", "newmark": "C1", "modal": "C2", "exponential": "C6"}


def base_cases(t_end: float | None) -> dict[str, pc.Case]:
    """The fixed case of each scene (N set per run)."""
    all_cases = pc.cases(t_end)
    return {"prescribed": all_cases["fig05_N4"], "torque": all_cases["fig08_N4"]}


def run(case: pc.Case, method: str, dt: float) -> dict:
    """One case through ``simulate`` (rk4 with substep on)."""
    inputs = {**pc.engine_inputs(case, method, dt), "substep": method == "rk4"}
    return simulate(case.scene, inputs)


def references(cases: dict[str, pc.Case], ns) -> tuple[dict, dict]:
    """The converged tip series per (scene, N), and the torque reference's check."""
    refs = {}
    for scene, base in cases.items():
        for n in ns:
            case = pc.with_n(base, n)
            dt = pc.SAVE_DT / REFERENCE_SUBSTEPS
            refs[scene, n] = run(case, REFERENCE_METHOD[scene], dt)
    case = pc.with_n(cases["torque"], CHECK_N)
    check = run(case, "rk4", pc.SAVE_DT / CHECK_SUBSTEPS)
    ref = refs["torque", CHECK_N]
    diff = pc.tip_error(check["tip_v"], check["tip_w"], ref["tip_v"], ref["tip_w"])
    note = {
        "prescribed": f"modal, dt = save_dt / {REFERENCE_SUBSTEPS}",
        "torque": f"exponential, dt = save_dt / {REFERENCE_SUBSTEPS}",
        "torque_check": f"RK4 at save_dt / {CHECK_SUBSTEPS}, N {CHECK_N}",
        "torque_check_difference": diff,
    }
    return refs, note


def measure(cases, ns, rounds: int, quick: bool) -> tuple[list[dict], dict]:
    """Every (scene, method, N): time per case over interleaved rounds and the error."""
    refs, note = references(cases, ns)
    jobs = []
    for scene, base in cases.items():
        for method, dt in METHODS[scene].items():
            for n in ns:
                case = pc.with_n(base, n)
                jobs.append((scene, method, n, dt, lambda c=case, m=method, d=dt: run(c, m, d)))
    rows = {(s, m, n): {"times": []} for s, m, n, _, _ in jobs}
    for r in range(rounds):
        for scene, method, n, dt, fn in jobs:
            batch = 0.0 if quick else MIN_BATCH
            sec, reps, out, _ = pc.timed(fn, REPEATS, BUDGET, min_batch=batch, retries=0)
            row = rows[scene, method, n]
            row["times"].append(sec)
            if r == 0:
                ref = refs[scene, n]
                row["error"] = pc.tip_error(out["tip_v"], out["tip_w"], ref["tip_v"], ref["tip_w"])
                row |= {"scene": scene, "method": method, "N": n, "dt": dt, "repeats": reps}
            print(
                f"  round {r + 1} {scene:10s} {method:11s} N {n:2d}  {1e3 * sec:10.3f} ms"
                f"  error {row['error']:.2e}",
                flush=True,
            )
    out = []
    for row in rows.values():
        t = row.pop("times")
        out.append(row | {"median_s": statistics.median(t), "min_s": min(t), "max_s": max(t)})
    return out, note


def write_markdown(path: pathlib.Path, rows: list[dict], ns, rounds: int, note: dict) -> None:
    """Two tables, a row per (scene, method) and a column per N: time per case, and error."""

    def row_of(scene, method, n):
        return next(x for x in rows if (x["scene"], x["method"], x["N"]) == (scene, method, n))

    def table(cell) -> list[str]:
        out = [
            "| scene | method | dt | " + " | ".join(f"N {n}" for n in ns) + " |",
            "| --- | --- | --- | " + " | ".join("---" for _ in ns) + " |",
        ]
        for scene, methods in METHODS.items():
            for method, dt in methods.items():
                cells = [cell(row_of(scene, method, n)) for n in ns]
                out.append(f"| {scene} | {method} | {dt:g} | " + " | ".join(cells) + " |")
        return out

    lines = [
        "# Time per case against N",
        "",
        f"Time per case [ms], median (min .. max) over {rounds} interleaved rounds (one whole "
        "case through `simulate`, compile excluded); rk4 substeps where its stability limit is "
        "below its dt.",
        "",
        *table(lambda r: f"{1e3 * r['median_s']:.3g} ({1e3 * r['min_s']:.3g} .. "
               f"{1e3 * r['max_s']:.3g})"),
        "",
        "Relative tip error of the same runs against the same N converged in time "
        f"(prescribed: {note['prescribed']}; torque: {note['torque']}, within "
        f"{note['torque_check_difference']:.1e} of {note['torque_check']}):",
        "",
        *table(lambda r: f"{r['error']:.1e}"),
    ]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")


def plot(path: pathlib.Path, rows: list[dict]) -> None:
    """Log-log time per case against N, a line per (scene, method)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    for scene, methods in METHODS.items():
        for method in methods:
            pts = sorted(
                (r["N"], r["median_s"])
                for r in rows
                if (r["scene"], r["method"]) == (scene, method)
            )
            n, t = zip(*pts, strict=True)
            ax.loglog(
                n, t, STYLE[scene], marker="o", color=COLOUR[method], label=f"{scene} {method}"
            )
    ns = sorted({r["N"] for r in rows})
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("N (modes per direction)")
    ax.set_ylabel("time per case [s] (median, compile excluded)")
    ax.set_title("Fig. 5 (prescribed) and Fig. 8 (torque) cases: cost against N")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="N 2 and 4, short cases, 1 round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    args = parser.parse_args(argv)
    ns = QUICK_NS if args.quick else NS
    rounds = 1 if args.quick else args.rounds
    cases = base_cases(QUICK_T_END if args.quick else None)
    rows, note = measure(cases, ns, rounds, args.quick)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"quick": args.quick, "rounds": rounds, "references": note, "rows": rows}
    (args.out / "cost_vs_n.json").write_text(json.dumps(summary, indent=2))
    write_markdown(args.out / "cost_vs_n.md", rows, ns, rounds, note)
    plot(args.out / "cost_vs_n.png", rows)
    print((args.out / "cost_vs_n.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
