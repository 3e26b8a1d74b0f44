"""Work-precision diagrams: time per case against relative tip error, every method side by side.

Run on demand from the repository root:

    python benchmarks/work_precision.py [--wait-idle 600]   (about 25 minutes)
    python benchmarks/work_precision.py --confirm-only      (re-measure the ratios only)
    python benchmarks/work_precision.py --quick --out DIR   (seconds: tiny ladders)
    python benchmarks/work_precision.py --cases fig05_N4 fig08_N4 --near --retries 0
                                            (minutes: rtol ladders near the target only)

Writes, per case (fig05_N4, fig05_N12, fig08_N4 and, with ``--cases``, fig08_N12; see
``precision_common``): ``work_precision_<case>.csv`` (one row per run) and
``work_precision_<case>.png`` (log-log, error on x, time per case on y, one curve per method); and
``work_precision_summary.json`` (``work_precision_summary_<case>.json`` with ``--cases``) with the
time each method needs at a relative error of 1e-6 (log-log interpolation on its Pareto front, or
the cheapest run when every run is more accurate) and the ratios of the methods' times there. The
runs those ratios rest on are timed again in interleaved rounds (``confirm``) so that a slow spell
of the shared machine hits both sides of a ratio; both figures are in the summary. The results
directory is ``results/benchmarks`` unless ``--out`` says otherwise.

Methods: this engine's rk4 (a ladder of dt, only the stable ones), newmark and, for the
prescribed scene, modal, for the torque scene, exponential (ladders of dt; the latter only
the steps its check accepts), all through ``execute.worker.simulate``; scipy's RK45,
DOP853 and LSODA on a plain numpy right-hand side at a ladder of rtol (atol = rtol times
the case's largest |tip|); and, when installed (``pip install -e .[bench]``), the compiled
peers of ``peers.py`` on the same equations as numba callbacks: CyRK's DOP853 and
numbalsoda's dop853 and lsoda, at the same rtol ladder (skipped with a note otherwise). The
engine's steps land on every sample, so its dt is save_dt / m for whole m.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import pathlib
import statistics
import sys

import numpy as np
import peers
import precision_common as pc

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# The error at which times are compared.
TARGET_ERROR = 1e-6
# Targets of issue 7 (ratios of times at TARGET_ERROR).
TARGET_RK4_VS_DOP853 = {"fig05_N4": 300.0, "fig08_N4": 100.0}
TARGET_MODAL_VS_RK4 = {"fig05_N12": 10.0}
# Ladders. Engine: dt = save_dt / m. RK4 starts at the smallest stable m and multiplies it
# by these factors; Newmark and modal use the m listed.
RK4_FACTORS = (1.0, 1.25, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0)
NEWMARK_M = (1, 2, 4, 8, 16, 32, 64, 128)
MODAL_M = (1, 2, 4, 8)
EXPONENTIAL_M = (1, 2, 4, 8)
# scipy: rtol ladders (half decades around the target error).
RTOLS = (1e-3, 1e-4, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 1e-9, 1e-10)
# RK45 (fifth order) gets slow at tight tolerances; its ladder stops here.
RK45_TIGHTEST = 1e-9
SCIPY_METHODS = ("RK45", "DOP853", "LSODA")
# Rounds of the interleaved re-measurement of the runs the ratios rest on.
CONFIRM_ROUNDS = 5
QUICK_CONFIRM_ROUNDS = 1
# Quick mode: tiny ladders on a short interval.
QUICK_T_END = 1.0
QUICK_RK4_FACTORS = (1.0, 2.0)
QUICK_NEWMARK_M = (4, 8)
QUICK_MODAL_M = (1, 2)
QUICK_EXPONENTIAL_M = (1, 2)
QUICK_RTOLS = (1e-5, 1e-7)
# --near: the rtol ladder around the target error only (the tight end costs most).
NEAR_RTOLS = (1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8)
QUICK_REPEATS = 1
# Marker and colour per method in the diagrams.
STYLE = {
    "rk4": ("o", "C0"),
    "newmark": ("s", "C1"),
    "modal": ("D", "C2"),
    "exponential": ("P", "C6"),
    "RK45": ("v", "C3"),
    "DOP853": ("^", "C4"),
    "LSODA": ("x", "C5"),
    "CyRK DOP853": ("<", "C7"),
    "numbalsoda dop853": (">", "C8"),
    "numbalsoda lsoda": ("+", "C9"),
}
CSV_FIELDS = (
    "case",
    "method",
    "knob",
    "value",
    "steps_or_nfev",
    "error",
    "seconds",
    "repeats",
    "other_load",
)


def engine_ladder(case: pc.Case, method: str, quick: bool) -> list[int]:
    """The m (dt = save_dt / m) of one engine method for ``case``."""
    save_dt = case.inputs["save_dt"]
    if method == "rk4":
        m_min = 1
        while not pc.rk4_stable(case, save_dt / m_min):
            m_min += 1
        factors = QUICK_RK4_FACTORS if quick else RK4_FACTORS
        return sorted({math.ceil(m_min * f) for f in factors})
    if method == "newmark":
        return list(QUICK_NEWMARK_M if quick else NEWMARK_M)
    if method == "exponential":
        return list(QUICK_EXPONENTIAL_M if quick else EXPONENTIAL_M)
    return list(QUICK_MODAL_M if quick else MODAL_M)


# Methods beyond rk4 and newmark, by scene.
SCENE_EXTRA = {"prescribed": "modal", "torque": "exponential"}


def rtol_ladder(quick: bool, near: bool) -> tuple[float, ...]:
    """The rtol of the scipy and peer runs."""
    return QUICK_RTOLS if quick else NEAR_RTOLS if near else RTOLS


def load_retries(quick: bool, retries: int | None) -> int:
    """Re-timings of a batch that other processes slowed (none in quick runs)."""
    return 0 if quick else pc.LOAD_RETRIES if retries is None else retries


def run_case(
    case: pc.Case,
    quick: bool,
    wait: float,
    near: bool = False,
    retries: int | None = None,
    peer_methods: tuple[str, ...] = (),
) -> tuple[list[dict], dict]:
    """Every run of one case: the table rows and the reference's description."""
    ref = pc.reference(case)
    scale = pc.tip_scale(ref)
    repeats = QUICK_REPEATS if quick else pc.REPEATS
    # quick runs only check that everything runs: no long batches, no load checks
    batch = 0.0 if quick else pc.MIN_BATCH_SECONDS
    retries = load_retries(quick, retries)
    rows = []
    idle = pc.wait_for_idle(wait)

    def add(method, knob, value, steps, out, seconds, n, load):
        err = pc.tip_error(out["tip_v"], out["tip_w"], ref["tip_v"], ref["tip_w"])
        rows.append(
            {
                "case": case.name,
                "method": method,
                "knob": knob,
                "value": value,
                "steps_or_nfev": steps,
                "error": err,
                "seconds": seconds,
                "repeats": n,
                "other_load": load,
            }
        )
        print(
            f"  {case.name:10s} {method:8s} {knob}={value:<10.4g} error {err:9.3e}  "
            f"{1e3 * seconds:10.3f} ms  ({steps} {'steps' if knob == 'dt' else 'evals'}, "
            f"{n} repeats, other load {load:.2f} cores)",
            flush=True,
        )

    methods = ["rk4", "newmark", SCENE_EXTRA[case.scene]]
    for method in methods:
        for m in engine_ladder(case, method, quick):
            dt = case.inputs["save_dt"] / m
            seconds, n, out, load = pc.timed(
                lambda dt=dt, method=method: pc.run_engine(case, method, dt),
                repeats,
                min_batch=batch,
                retries=retries,
            )
            add(method, "dt", dt, pc.engine_steps(case, dt), out, seconds, n, load)
    for method in (*SCIPY_METHODS, *peer_methods):
        for rtol in rtol_ladder(quick, near):
            if method == "RK45" and rtol < RK45_TIGHTEST:
                continue
            seconds, n, out, load = pc.timed(
                tolerance_run(case, method, rtol, scale),
                repeats,
                min_batch=batch,
                retries=retries,
            )
            add(method, "rtol", rtol, out["nfev"], out, seconds, n, load)
    info = {
        "reference": ref["how"],
        "reference_check": ref["check"],
        "reference_check_difference": ref["check_difference"],
        "atol_scale": scale,
        "idle_fraction_before": idle,
        "peers_skipped": peers.missing_note(),
    }
    return rows, info


def tolerance_run(case: pc.Case, method: str, rtol: float, scale: float):
    """A closure running scipy's or a peer's ``method`` at ``rtol`` (atol = rtol * scale)."""
    if method in SCIPY_METHODS:
        return lambda: pc.run_scipy(case, method, rtol, rtol * scale)
    return lambda: peers.run(method, case.scene, case.inputs, case.tau, rtol, rtol * scale)


def pareto(rows: list[dict]) -> list[dict]:
    """The runs no other run beats on both error and time, by increasing error."""
    front = []
    for r in sorted((r for r in rows if np.isfinite(r["error"])), key=lambda r: r["error"]):
        if not front or r["seconds"] < front[-1]["seconds"]:
            front.append(r)
    return front


def time_at(rows: list[dict], target: float = TARGET_ERROR) -> dict:
    """Seconds a method needs for relative error ``target``, from its Pareto front.

    Interpolated log-log between the two front points around the target; if every run is
    more accurate than the target, the cheapest run's time (an upper bound: the method
    cannot be run cheaper, e.g. RK4 at its stability limit or the modal method at one step
    per sample); NaN if no run reaches the target. ``used`` lists the runs the figure
    comes from with their log-log weights (log t = sum of w log t_run).
    """
    front = pareto(rows)
    if not front or front[0]["error"] > target:
        return {"seconds": math.nan, "kind": "not reached", "used": []}
    if front[-1]["error"] <= target:
        last = front[-1]
        return {"seconds": last["seconds"], "kind": "bound", "used": [(last, 1.0)]}
    for r0, r1 in itertools.pairwise(front):
        if r0["error"] <= target <= r1["error"]:
            le0, le1 = math.log(r0["error"]), math.log(r1["error"])
            w = (math.log(target) - le0) / (le1 - le0)
            used = [(r0, 1.0 - w), (r1, w)]
            return {"seconds": combine(used), "kind": "interpolated", "used": used}
    return {"seconds": math.nan, "kind": "not reached", "used": []}


def combine(used, key: str = "seconds") -> float:
    """exp(sum of w log t) over the (run, w) of ``time_at``."""
    return math.exp(sum(w * math.log(r[key]) for r, w in used))


def describe(t: dict) -> dict:
    """``time_at``'s result without the run dictionaries (for the JSON summary)."""
    runs = [
        {"method": r["method"], r["knob"]: r["value"], "error": r["error"], "weight": w}
        for r, w in t["used"]
    ]
    return {k: v for k, v in t.items() if k != "used"} | {"runs": runs}


def write_table(path: pathlib.Path, rows: list[dict]) -> None:
    """One CSV row per run."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: r[k] for k in CSV_FIELDS})


def plot(path: pathlib.Path, case: pc.Case, rows: list[dict]) -> None:
    """Log-log work-precision diagram of one case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    for method, (marker, colour) in STYLE.items():
        pts = [(r["error"], r["seconds"]) for r in rows if r["method"] == method]
        pts = [(e, s) for e, s in pts if np.isfinite(e) and e > 0]
        if not pts:
            continue
        # ordered by the knob (dt or rtol), as the runs were made
        err, sec = zip(*pts, strict=True)
        ax.loglog(err, sec, marker=marker, color=colour, label=method)
    ax.axvline(TARGET_ERROR, color="0.6", linestyle="--", linewidth=1)
    ax.set_xlabel("relative tip error (max over samples of |error| / max |tip|)")
    ax.set_ylabel("time per case [s] (median, compile excluded)")
    tau_end = case.inputs["t_end"]
    ax.set_title(f"{case.name}: {case.scene} scene, N = {case.n}, tau in [0, {tau_end:g}]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def rerun(case: pc.Case, row: dict, scale: float):
    """A closure repeating the run of a table row."""
    if row["knob"] == "dt":
        return lambda: pc.run_engine(case, row["method"], row["value"])
    return tolerance_run(case, row["method"], row["value"], scale)


def confirm(
    case: pc.Case, rows: list[dict], scale: float, quick: bool, retries: int | None = None
) -> dict:
    """Times at the target of the methods compared, re-measured in interleaved rounds.

    The runs each ratio rests on (``time_at``'s ``used``) are timed again, all of them
    once per round, CONFIRM_ROUNDS rounds: a slow spell of the machine (this VM's vCPU
    can be slowed by load the guest cannot see) then hits both sides of a ratio. A run's
    confirmed time is the median over the rounds; the rk4 runs are also timed in the
    kernel alone (``precision_common.kernel_call``: the scene's RK4 kernel on arguments
    built once). The peers that ran are re-measured beside them.
    """
    ran = {r["method"] for r in rows}
    peer_methods = [m for m in peers.methods() if m in ran]
    methods = ["rk4", "DOP853", SCENE_EXTRA[case.scene], *peer_methods]
    at = {m: time_at([r for r in rows if r["method"] == m]) for m in methods}
    jobs = []  # (row, key, closure)
    rerun_of = {}  # id of a row -> id of the job re-running it
    for m in methods:
        for row, _ in at[m]["used"]:
            jobs.append((row, "confirmed_seconds", rerun(case, row, scale)))
            rerun_of[id(row)] = id(jobs[-1])
            if m == "rk4":
                jobs.append((row, "kernel_seconds", pc.kernel_call(case, row["value"])))
    rounds = QUICK_CONFIRM_ROUNDS if quick else CONFIRM_ROUNDS
    batch = 0.0 if quick else pc.MIN_BATCH_SECONDS
    retries = load_retries(quick, retries)
    samples = {id(job): [] for job in jobs}
    for _ in range(rounds):
        for job in jobs:
            seconds, *_ = pc.timed(job[2], min_batch=batch, retries=retries)
            samples[id(job)].append(seconds)
    for job in jobs:
        job[0][job[1]] = statistics.median(samples[id(job)])
    out, per_round = {}, {}
    for m in methods:
        used = at[m]["used"]
        out[m] = combine(used, "confirmed_seconds") if used else math.nan
        if used:
            # the same log-log combination, round by round (the spread of the figure)
            per_round[m] = [
                math.exp(sum(w * math.log(samples[rerun_of[id(r)]][k]) for r, w in used))
                for k in range(rounds)
            ]
        if m == "rk4" and used:
            out["rk4 kernel alone"] = combine(used, "kernel_seconds")
    return out, per_round


def summarise(
    all_rows: dict, infos: dict, confirmed: dict, quick: bool, per_round: dict | None = None
) -> dict:
    """Times at TARGET_ERROR per case and method, and the ratios of issue 7.

    ``ratios`` come from the interleaved re-measurement (``confirm``), ``ladder_ratios``
    from the ladder runs themselves; ``ratio_spread`` is the range of each ratio over the
    interleaved rounds (``per_round``: the confirmed times round by round).
    """
    per_round = per_round or {}
    times = {}
    for name, rows in all_rows.items():
        methods = sorted({r["method"] for r in rows})
        times[name] = {m: describe(time_at([r for r in rows if r["method"] == m])) for m in methods}

    def ladder(name, slow, fast):
        return times[name][slow]["seconds"] / times[name][fast]["seconds"]

    def conf(name, slow, fast):
        return confirmed[name][slow] / confirmed[name][fast]

    ratios, ladder_ratios, spreads = {}, {}, {}
    for name in all_rows:
        pairs = [("DOP853", "rk4"), ("DOP853", "rk4 kernel alone")]
        for extra in ("modal", "exponential"):
            if extra in confirmed[name]:
                pairs.append(("rk4", extra))
                peer_pairs = [(p, f) for p in peers.methods() for f in ("rk4", extra)]
                pairs += [(p, f) for p, f in peer_pairs if p in confirmed[name]]
        rounds = per_round.get(name, {})
        for slow, fast in pairs:
            ratios[f"{name}: {slow} / {fast}"] = conf(name, slow, fast)
            if slow in rounds and fast in rounds:
                each = [a / b for a, b in zip(rounds[slow], rounds[fast], strict=True)]
                spreads[f"{name}: {slow} / {fast}"] = [min(each), max(each)]
            if fast in times[name]:
                ladder_ratios[f"{name}: {slow} / {fast}"] = ladder(name, slow, fast)
    targets = {}
    for name, goal in TARGET_RK4_VS_DOP853.items():
        if name in confirmed:
            targets[f"{name}: DOP853 / rk4 >= {goal:g}"] = conf(name, "DOP853", "rk4") >= goal
    for name, goal in TARGET_MODAL_VS_RK4.items():
        if name in confirmed:
            targets[f"{name}: rk4 / modal >= {goal:g}"] = conf(name, "rk4", "modal") >= goal
    return {
        "quick": quick,
        "target_error": TARGET_ERROR,
        "times_at_target_seconds": times,
        "confirmed_times_at_target_seconds": confirmed,
        "ratios": ratios,
        "ladder_ratios": ladder_ratios,
        "ratio_spread": spreads,
        "confirmed_per_round_seconds": per_round,
        "targets_met": targets,
        "cases": infos,
    }


def read_tables(out: pathlib.Path, names: list[str], suffix: str = "") -> tuple[dict, dict]:
    """The rows of earlier ``work_precision_<case>.csv`` and the case notes of the summary
    (``work_precision_summary<suffix>.json``, as ``main`` writes it)."""
    notes = json.loads((out / f"work_precision_summary{suffix}.json").read_text())["cases"]
    all_rows = {}
    for name in names:
        with (out / f"work_precision_{name}.csv").open() as f:
            rows = list(csv.DictReader(f))
        for r in rows:
            for key in ("value", "error", "seconds", "other_load"):
                r[key] = float(r[key])
            r["steps_or_nfev"], r["repeats"] = int(r["steps_or_nfev"]), int(r["repeats"])
        all_rows[name] = rows
    return all_rows, {name: notes[name] for name in names}


def summary_suffix(cases: list[str] | None) -> str:
    """The summary file's suffix: the cases named with ``--cases``."""
    return "".join(f"_{c}" for c in cases or ())


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny ladders, short interval")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    parser.add_argument("--cases", nargs="*", help="only these cases")
    parser.add_argument("--near", action="store_true", help="rtol ladders near 1e-6 only")
    parser.add_argument("--no-peers", action="store_true", help="leave out CyRK and numbalsoda")
    parser.add_argument(
        "--retries",
        type=int,
        default=None,
        help=f"re-timings of a batch slowed by other processes (default {pc.LOAD_RETRIES})",
    )
    parser.add_argument(
        "--confirm-only",
        action="store_true",
        help="no ladders: re-measure the ratios from the tables and summary in --out",
    )
    parser.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        help="before each case, wait up to this many seconds for an idle CPU",
    )
    args = parser.parse_args(argv)
    all_cases = pc.cases(QUICK_T_END if args.quick else None)
    names = args.cases or list(all_cases)
    # on request only: the torque case where RK4's step limit (omega_12) sets its cost
    all_cases["fig08_N12"] = pc.with_n(all_cases["fig08_N4"], 12)
    args.out.mkdir(parents=True, exist_ok=True)
    all_rows, infos = {}, {}
    if args.confirm_only:
        all_rows, infos = read_tables(args.out, names, summary_suffix(args.cases))
        names = []
    for name in names:
        case = all_cases[name]
        print(f"{name}: {case.scene}, N = {case.n}", flush=True)
        peer_methods = () if args.no_peers else tuple(peers.methods())
        rows, info = run_case(
            case, args.quick, args.wait_idle, args.near, args.retries, peer_methods
        )
        if case.scene == "prescribed":
            # the modal method at a step RK4 refuses (one step per sample)
            info["modal_at_save_dt"] = next(
                (r["error"] for r in rows if r["method"] == "modal" and r["value"] == pc.SAVE_DT),
                math.nan,
            )
            info["rk4_stable_at_save_dt"] = pc.rk4_stable(case, pc.SAVE_DT)
        all_rows[name], infos[name] = rows, info
        write_table(args.out / f"work_precision_{name}.csv", rows)
        plot(args.out / f"work_precision_{name}.png", case, rows)
    confirmed, per_round = {}, {}
    for name in all_rows:
        print(f"{name}: interleaved re-measurement of the runs the ratios rest on", flush=True)
        case = all_cases[name]
        scale = infos[name]["atol_scale"]
        confirmed[name], per_round[name] = confirm(
            case, all_rows[name], scale, args.quick, args.retries
        )
    summary = summarise(all_rows, infos, confirmed, args.quick, per_round)
    if peers.missing_note():
        print(f"peers {peers.missing_note()}")
    (args.out / f"work_precision_summary{summary_suffix(args.cases)}.json").write_text(
        json.dumps(summary, indent=2)
    )
    print(f"\ntime at relative error {TARGET_ERROR:g}:")
    for name, per in summary["times_at_target_seconds"].items():
        for method, t in per.items():
            print(f"  {name:10s} {method:8s} {1e3 * t['seconds']:10.3f} ms  ({t['kind']})")
    print("re-measured (interleaved rounds):")
    for name, per in summary["confirmed_times_at_target_seconds"].items():
        for method, sec in per.items():
            print(f"  {name:10s} {method:17s} {1e3 * sec:10.3f} ms")
    print("ratios (interleaved re-measurement [range over rounds]; from the ladders in brackets):")
    for key, value in summary["ratios"].items():
        lad = summary["ladder_ratios"].get(key)
        lo_hi = summary["ratio_spread"].get(key)
        rng = f" [{lo_hi[0]:.1f} .. {lo_hi[1]:.1f}]" if lo_hi else ""
        print(f"  {key:40s} {value:9.1f}{rng}" + (f"  ({lad:.1f})" if lad else ""))
    for key, ok in summary["targets_met"].items():
        print(f"  target {key}: {'met' if ok else 'MISSED'}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
