"""A 1,000-case full-history sweep: the engine against CyRK's DOP853 on the same cases.

    python benchmarks/full_history_peers.py [--rounds 3]     (a few minutes)
    python benchmarks/full_history_peers.py --quick --out DIR (seconds: 20 short cases)

The sweep: the prescribed scene of the paper's Fig. 5 (delta 0.1, gamma0 0.2, T 15, tau in
[0, 60], N 4) over alpha x beta (10 x 100 values), ``store = "full"``, the modal method at
one step per sample (dt = save_dt = 0.05). The engine runs it as a user would,
``hubrod_sweep.run`` on a study dict (in memory, warm numba cache, 1 worker; 2 workers
beside it); its time per case is the run's wall time over the cases, and the marginal cost
per case (the 1,000-case run less a 1-case run, over 999) is given beside it.

CyRK (``peers.py``: ``nbsolve2_ivp`` with DOP853 on a numba callback of eq. (26)) solves the
same cases in a Python loop, each from the model's matrices to the same stored series
(tip_v, tip_w, root_mv, root_mw, gamma, gamma_dot at every sample) and the four peaks.

Equal error: on a few check cases both are compared with a converged reference (the modal
method at save_dt / 8, cross-checked on one case against ``precision_common``'s fixed-axes
DOP853 reference); CyRK's rtol is the loosest of a ladder (atol = rtol * 1e-3 * max |tip|)
whose worst error on the check cases is at most the engine's ("matched"), and the loosest
reaching 1e-6 is timed too ("1e-6": CyRK then is less accurate than the engine). Times
come from interleaved rounds (engine, CyRK matched, CyRK 1e-6, ...), medians and spread.
Targets (issue 23): the engine <= 0.6 ms a case and >= 5x faster than CyRK at equal error.
Writes ``full_history_peers.md`` and ``.json`` to the results directory
(``results/benchmarks`` unless ``--out``).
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
import peers
import precision_common as pc

from hubrod_sweep import run as run_study
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import rod as modal

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "results" / "benchmarks"
# Goals of issue 23.
TARGET_MS_PER_CASE = 0.6
TARGET_RATIO = 5.0
# The sweep: alpha x beta values; quick: fewer cases on a short interval.
ALPHAS, BETAS = 10, 100
QUICK_ALPHAS, QUICK_BETAS, QUICK_T_END = 2, 10, 5.0
BASE = {**pc.FIG05, "N": 4, "integrator": "modal", "dt": pc.SAVE_DT}
# CyRK's rtol ladder (atol = rtol * ATOL_SCALE * the case's max |tip|) and the loose target.
RTOLS = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14)
QUICK_RTOLS = (1e-6, 1e-9, 1e-12)
ATOL_SCALE = 1e-3
LOOSE_ERROR = 1e-6
# Check cases (flat indices into the alpha x beta grid) and the reference's step.
CHECK_FRACTIONS = (0.0, 0.37, 0.71, 1.0)
REFERENCE_SUBSTEPS = 8
# Tolerance of the fixed-axes cross-check of the reference (one case).
CROSS_CHECK_RTOL = 1e-12


def study(alphas: int, betas: int, t_end: float) -> dict:
    """The benchmark's study: alpha x beta, store full, modal at one step per sample."""
    return {
        "study": {"name": "full_history_peers", "scene": "prescribed", "store": "full"},
        "system": {"delta": BASE["delta"], "N": BASE["N"]},
        "motion": {"gamma0": BASE["gamma0"], "T": BASE["T"]},
        "time": {
            "t_end": t_end,
            "dt": BASE["dt"],
            "save_dt": BASE["save_dt"],
            "integrator": "modal",
        },
        "sweep": {
            "alpha": {"start": 0.05, "stop": 1.0, "num": alphas},
            "beta": {"start": 0.1, "stop": 1.0, "num": betas},
        },
    }


def case_inputs(spec: dict) -> list[dict]:
    """Inputs of every case of the study, in the Dataset's (alpha, beta) order."""
    sweep = spec["sweep"]
    alphas = np.linspace(**{k: sweep["alpha"][k] for k in ("start", "stop", "num")})
    betas = np.linspace(**{k: sweep["beta"][k] for k in ("start", "stop", "num")})
    t_end = spec["time"]["t_end"]
    return [
        {**BASE, "t_end": t_end, "alpha": float(a), "beta": float(b)} for a in alphas for b in betas
    ]


def run_engine(spec: dict, workers: int):
    """The study through ``hubrod_sweep.run`` (in memory); its tip series per case."""
    ds = run_study(spec, workers=workers)
    return ds["tip_v"].values.reshape(-1, ds.sizes["tau"]), ds["tip_w"].values.reshape(
        -1, ds.sizes["tau"]
    )


def speed_profile(t: np.ndarray, g0: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """gamma, gamma' of eq. (27) at the times ``t`` (vectorised ``peers.speed_profile``)."""
    s = 2.0 * np.pi * t / T
    up, down = (t > 0) & (t <= T), (t > 2 * T) & (t <= 3 * T)
    gamma = np.where(up, g0 * t / T - g0 / (2 * np.pi) * np.sin(s), 0.0)
    gamma = np.where((t > T) & (t <= 2 * T), g0, gamma)
    gamma = np.where(down, -g0 * (t - 3 * T) / T + g0 / (2 * np.pi) * np.sin(s), gamma)
    rate = g0 / T * (1.0 - np.cos(s))
    return gamma, np.where(up, rate, np.where(down, -rate, 0.0))


def cyrk_sweep(cases: list[dict], tau: np.ndarray, rtol: float, scale: float) -> dict:
    """Every case by CyRK's DOP853, to the series and peaks the engine stores."""
    n_t = tau.size
    out = {k: np.empty((len(cases), n_t)) for k in ("tip_v", "tip_w", "root_mv", "root_mw")}
    gamma, gamma_dot = np.empty((len(cases), n_t)), np.empty((len(cases), n_t))
    peaks = np.empty((len(cases), 4))
    atol = rtol * ATOL_SCALE * scale
    for k, inp in enumerate(cases):
        model = modal.galerkin(inp["alpha"], inp["beta"], inp["N"])
        p = peers.pack_prescribed(inp, model)
        y, _ = peers.solve_states("CyRK DOP853", "prescribed", p, tau, rtol, atol)
        n = model.n
        c, e = y[:n], y[n : 2 * n]
        out["tip_v"][k], out["tip_w"][k] = model.tip @ c, model.tip @ e
        out["root_mv"][k], out["root_mw"][k] = model.root_moment @ c, model.root_moment @ e
        for i, name in enumerate(("tip_v", "tip_w", "root_mv", "root_mw")):
            peaks[k, i] = np.abs(out[name][k]).max()
        gamma[k], gamma_dot[k] = speed_profile(tau, inp["gamma0"], inp["T"])
    out |= {"gamma": gamma, "gamma_dot": gamma_dot, "peaks": peaks}
    return out


def references(cases: list[dict], idx: list[int], cross: bool) -> tuple[dict, dict]:
    """Converged tip series of the check cases (modal at save_dt / 8) and their cross-check."""
    refs = {}
    for i in idx:
        dt = cases[i]["save_dt"] / REFERENCE_SUBSTEPS
        refs[i] = simulate("prescribed", {**cases[i], "dt": dt})
    note = {"reference": f"modal method, dt = save_dt / {REFERENCE_SUBSTEPS}"}
    if cross:
        i = idx[len(idx) // 2]
        case = pc.Case("check", "prescribed", cases[i])
        scale = pc.tip_scale(refs[i])
        fixed = pc.fixed_axes_reference(case, CROSS_CHECK_RTOL, CROSS_CHECK_RTOL * 1e-3 * scale)
        diff = pc.tip_error(fixed["tip_v"], fixed["tip_w"], refs[i]["tip_v"], refs[i]["tip_w"])
        note |= {
            "cross_check": f"fixed-axes scipy DOP853 at rtol {CROSS_CHECK_RTOL:g}, case {i}",
            "cross_check_difference": diff,
        }
    return refs, note


def worst_error(tips: dict[int, tuple], refs: dict) -> float:
    """The largest relative tip error over the check cases."""
    return max(pc.tip_error(*tips[i], refs[i]["tip_v"], refs[i]["tip_w"]) for i in refs)


def choose_rtols(cases, idx, refs, tau, rtols, engine_error) -> tuple[list[dict], dict]:
    """CyRK's error on the check cases per rtol, and the rtol matching each target."""
    ladder = []
    for rtol in rtols:
        sub = [cases[i] for i in idx]
        scale = float(np.median([pc.tip_scale(refs[i]) for i in idx]))
        res = cyrk_sweep(sub, tau, rtol, scale)
        tips = {i: (res["tip_v"][j], res["tip_w"][j]) for j, i in enumerate(idx)}
        ladder.append({"rtol": rtol, "worst_error": worst_error(tips, refs)})
        print(f"  CyRK rtol {rtol:g}: worst error {ladder[-1]['worst_error']:.3e}", flush=True)

    def loosest(target):
        ok = [r for r in ladder if r["worst_error"] <= target]
        if ok:
            return ok[0] | {"reached": True}
        return min(ladder, key=lambda r: r["worst_error"]) | {"reached": False}

    return ladder, {"matched": loosest(engine_error), "1e-6": loosest(LOOSE_ERROR)}


def spread(xs: list[float]) -> dict:
    """Median, min, max of a list of times."""
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "n": len(xs)}


def write_markdown(path: pathlib.Path, s: dict) -> None:
    """The results as a short Markdown page."""
    n = s["cases"]
    ms = {k: {q: 1e3 * v / n for q, v in t.items() if q != "n"} for k, t in s["seconds"].items()}

    def cell(key):
        t = ms[key]
        return f"{t['median']:.3f} ms ({t['min']:.3f} .. {t['max']:.3f})"

    lines = [
        f"# Full-history sweep against CyRK: {n} cases, store full, N 4, tau in [0, "
        f"{s['t_end']:g}]",
        "",
        "Per case = wall time of the whole run / cases; median (min .. max) over "
        f"{s['rounds']} interleaved rounds. Errors: worst relative tip error over "
        f"{len(s['check_cases'])} check cases against {s['reference']['reference']}.",
        "",
        "| run | per case | error | ratio CyRK / engine (1 worker) |",
        "| --- | --- | --- | --- |",
    ]
    for key, label in s["labels"].items():
        ratio = s["ratios"].get(key)
        rtext = f"{ratio['median']:.2f} ({ratio['min']:.2f} .. {ratio['max']:.2f})" if ratio else ""
        lines.append(f"| {label} | {cell(key)} | {s['errors'][key]:.2e} | {rtext} |")
    lines += [
        "",
        f"Engine marginal cost per case (the {n}-case run less a 1-case run, over {n - 1}): "
        f"{1e3 * s['marginal_seconds_per_case']['median']:.3f} ms (median over rounds).",
    ]
    if "cross_check_difference" in s["reference"]:
        lines.append(
            f"Reference cross-check: {s['reference']['cross_check']}: "
            f"{s['reference']['cross_check_difference']:.2e}."
        )
    lines += ["", "Targets:", ""]
    lines += [f"- {k}: {'met' if v else 'MISSED'}" for k, v in s["targets_met"].items()]
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="20 short cases, 1 round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds")
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR, help="results directory")
    args = parser.parse_args(argv)
    if not peers.available()["CyRK"]:
        print(f"CyRK {peers.missing_note()}: nothing to compare")
        return 0
    alphas, betas, t_end = (
        (QUICK_ALPHAS, QUICK_BETAS, QUICK_T_END) if args.quick else (ALPHAS, BETAS, BASE["t_end"])
    )
    rounds = 1 if args.quick else args.rounds
    spec, one = study(alphas, betas, t_end), study(1, 1, t_end)
    cases = case_inputs(spec)
    tau = pc.Case("x", "prescribed", cases[0]).tau
    idx = sorted({round(f * (len(cases) - 1)) for f in CHECK_FRACTIONS})
    print(f"{len(cases)} cases; warm-up (numba cache, CyRK compile)", flush=True)
    run_engine(spec, 1)
    run_engine(one, 1)
    cyrk_sweep(cases[:1], tau, 1e-6, 1.0)
    refs, ref_note = references(cases, idx, cross=not args.quick)
    tv, tw = run_engine(spec, 1)
    engine_error = worst_error({i: (tv[i], tw[i]) for i in idx}, refs)
    print(f"engine: worst error {engine_error:.3e} on the check cases", flush=True)
    ladder, chosen = choose_rtols(
        cases, idx, refs, tau, QUICK_RTOLS if args.quick else RTOLS, engine_error
    )
    scale = float(np.median([pc.tip_scale(refs[i]) for i in idx]))
    jobs = {
        "engine_1": lambda: run_engine(spec, 1),
        "engine_2": lambda: run_engine(spec, 2),
        "engine_one_case": lambda: run_engine(one, 1),
        "cyrk_matched": lambda: cyrk_sweep(cases, tau, chosen["matched"]["rtol"], scale),
        "cyrk_1e-6": lambda: cyrk_sweep(cases, tau, chosen["1e-6"]["rtol"], scale),
    }
    times = {k: [] for k in jobs}
    for r in range(rounds):
        for key, job in jobs.items():
            t0 = time.perf_counter()
            job()
            times[key].append(time.perf_counter() - t0)
            print(f"  round {r + 1} {key:16s} {times[key][-1]:8.3f} s", flush=True)
    n = len(cases)
    seconds = {k: spread(v) for k, v in times.items() if k != "engine_one_case"}
    marginal = [
        (a - b) / (n - 1) for a, b in zip(times["engine_1"], times["engine_one_case"], strict=True)
    ]
    ratios = {
        k: spread([c / e for c, e in zip(times[k], times["engine_1"], strict=True)])
        for k in ("cyrk_matched", "cyrk_1e-6")
    }
    errors = {
        "engine_1": engine_error,
        "engine_2": engine_error,
        "cyrk_matched": chosen["matched"]["worst_error"],
        "cyrk_1e-6": chosen["1e-6"]["worst_error"],
    }
    matched, loose = chosen["matched"], chosen["1e-6"]
    labels = {
        "engine_1": "engine, modal dt 0.05, 1 worker",
        "engine_2": "engine, modal dt 0.05, 2 workers",
        "cyrk_matched": f"CyRK DOP853 rtol {matched['rtol']:g} (error matched"
        + ("" if matched["reached"] else ": not reached, its most accurate")
        + ")",
        "cyrk_1e-6": f"CyRK DOP853 rtol {loose['rtol']:g} (error <= 1e-6)",
    }
    per_case_ms = 1e3 * seconds["engine_1"]["median"] / n
    summary = {
        "quick": args.quick,
        "cases": n,
        "t_end": t_end,
        "rounds": rounds,
        "check_cases": idx,
        "reference": ref_note,
        "cyrk_ladder": ladder,
        "cyrk_chosen": chosen,
        "atol": f"rtol * {ATOL_SCALE:g} * {scale:.4g} (median max |tip| of the check cases)",
        "seconds": seconds,
        "marginal_seconds_per_case": spread(marginal),
        "ratios": ratios,
        "errors": errors,
        "labels": labels,
        "targets_met": {
            f"engine <= {TARGET_MS_PER_CASE} ms a case (1 worker)": per_case_ms
            <= TARGET_MS_PER_CASE,
            f"CyRK (matched) / engine >= {TARGET_RATIO:g}": ratios["cyrk_matched"]["median"]
            >= TARGET_RATIO,
        },
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "full_history_peers.json").write_text(json.dumps(summary, indent=2))
    write_markdown(args.out / "full_history_peers.md", summary)
    print((args.out / "full_history_peers.md").read_text())
    return 0 if all(math.isfinite(v) for v in errors.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
