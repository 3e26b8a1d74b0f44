"""Two versions of the engine side by side: their Datasets, tolerance choices and speed.

    python benchmarks/compare_versions.py write DIR          # every study of studies/ and
                                                             # studies/hard/ -> DIR/<name>.nc
    python benchmarks/compare_versions.py compare DIR_A DIR_B [--rtol 1e-12] [--data-only]
    python benchmarks/compare_versions.py choices FILE.json  # tolerance mode's choices on
                                                             # the validation's random cases
    python benchmarks/compare_versions.py compare-choices A.json B.json
    python benchmarks/compare_versions.py times FILE.json    # per-case times of the
                                                             # work-precision ladders
    python benchmarks/compare_versions.py compare-times A1.json B1.json A2.json B2.json ...

Run ``write`` once with the old code on ``PYTHONPATH`` and once with the new; ``compare``
prints, per study, "identical" (bit for bit), the largest relative difference of any
variable, or what differs in structure (names, dims, coordinates), and exits 1 if any
study differs by more than ``--rtol``. A study the engine refuses is recorded as its
refusal message, which must then be the same. ``choices`` records, for the random cases
of ``tolerance_validation.py`` (its seeds, both scenes), what tolerance mode chose (N, dt,
the estimate and the number of runs); ``compare-choices`` lists every case whose choice
differs. ``times`` records the per-case time (minimum of repeats, warm) of the
work-precision ladders of Fig. 5 and Fig. 8 at N 4 and N 12, every method at a few steps;
run it alternately on the two versions (A, B, A, B ...) and ``compare-times`` gives, per
ladder point, the median over rounds of the ratio B / A, and its spread.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
STUDY_DIRS = (ROOT / "studies", ROOT / "studies" / "hard")


def studies() -> list[Path]:
    return sorted(p for d in STUDY_DIRS for p in d.glob("*.toml"))


def write(out: Path) -> None:
    import hubrod_sweep

    out.mkdir(parents=True, exist_ok=True)
    refusals = {}
    for path in studies():
        key = f"{path.parent.name}__{path.stem}"
        try:
            ds = hubrod_sweep.run(str(path), workers=1)
        except Exception as exc:  # a refusal is an outcome to compare too
            refusals[key] = f"{type(exc).__name__}: {exc}"
            print(f"{key}: refused: {exc}", flush=True)
            continue
        ds.load().to_netcdf(out / f"{key}.nc")
        print(f"{key}: {dict(ds.sizes)}", flush=True)
    (out / "refusals.json").write_text(json.dumps(refusals, indent=1, sort_keys=True))


# The work-precision cases (``precision_common``) and, per method, steps save_dt / m.
SAVE_DT = 0.05
FIG05 = {"alpha": 0.1, "beta": 1.0, "delta": 0.1, "gamma0": 0.2, "T": 15.0, "t_end": 60.0}
FIG08 = {
    "alpha": 0.5, "beta": 1.0, "delta": 0.05, "E0": 1.0, "T": 40.0, "eta_h": 20.0,
    "eta_1": 0.01**2 / 8.0, "t_end": 50.0,
}  # fmt: skip
LADDER_CASES = {
    "fig05_N4": ("prescribed", FIG05, 4), "fig05_N12": ("prescribed", FIG05, 12),
    "fig08_N4": ("torque", FIG08, 4), "fig08_N12": ("torque", FIG08, 12),
}  # fmt: skip
LADDER_M = {"newmark": (1, 4, 16), "modal": (1, 2, 4), "exponential": (1, 2, 4)}
RK4_FACTORS = (1, 2, 4)  # times the smallest stable m
EXTRA = {"prescribed": "modal", "torque": "exponential"}
TIME_REPEATS = 5

# Seeds and tolerances of the choices' cases (those of the validation's records).
CHOICE_SEEDS = (0, 3, 5, 9, 11)
CHOICE_COUNT = 40
CHOICE_TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6)


def _one_case():
    """The engine's one-case entry on the path (``execute.worker.simulate``; versions of
    the engine without an ``execute`` package had it as ``scenes.simulate``)."""
    try:
        from hubrod_sweep.execute.worker import simulate
    except ImportError:
        from hubrod_sweep.scenes import simulate
    return simulate


def choices(out: Path) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from random_cases import draw

    simulate = _one_case()
    rows = []
    for seed in CHOICE_SEEDS:
        rng = np.random.default_rng(seed)
        for scene in ("prescribed", "torque"):
            for i in range(CHOICE_COUNT):
                inputs = draw(scene, rng)
                for tol in CHOICE_TOLERANCES:
                    r = simulate(scene, {**inputs, "target_error": tol})
                    rows.append({
                        "seed": seed, "scene": scene, "case": i, "tolerance": tol,
                        "N": int(r["N_chosen"]), "dt": float(r["dt_chosen"]),
                        "estimate": float(r["error_estimate"]),
                        "runs": int(r["tolerance_runs"]), "status": int(r["status"]),
                    })  # fmt: skip
        print(f"seed {seed}: {len(rows)} choices", flush=True)
    out.write_text(json.dumps(rows, indent=0))


def compare_choices(a: Path, b: Path) -> int:
    rows_a, rows_b = json.loads(a.read_text()), json.loads(b.read_text())
    key = ("seed", "scene", "case", "tolerance")
    by_key = {tuple(r[k] for k in key): r for r in rows_b}
    differ = 0
    for r in rows_a:
        other = by_key.get(tuple(r[k] for k in key))
        if other != r:
            differ += 1
            print(f"differs: {r} / {other}")
    print(f"{differ} of {len(rows_a)} choices differ")
    return 1 if differ else 0


def _rk4_m_min(simulate, scene: str, inputs: dict) -> int:
    """The smallest m with save_dt / m within RK4's stability limit."""
    m = 1
    while True:
        try:
            simulate(scene, {**inputs, "integrator": "rk4", "dt": SAVE_DT / m, "t_end": 1.0})
            return m
        except ValueError:  # (the engine's StabilityError)
            m += 1


def _best_seconds(run, repeats: int) -> float:
    run()  # (warm: compiled or loaded from the cache)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def times(out: Path, repeats: int = TIME_REPEATS) -> None:
    simulate = _one_case()
    rows = {}
    for name, (scene, base, n) in LADDER_CASES.items():
        inputs = {**base, "N": n, "save_dt": SAVE_DT, "model": "galerkin", "substep": False}
        m_min = _rk4_m_min(simulate, scene, inputs)
        ladders = {"rk4": [m_min * f for f in RK4_FACTORS], "newmark": LADDER_M["newmark"]}
        ladders[EXTRA[scene]] = LADDER_M[EXTRA[scene]]
        for method, ms in ladders.items():
            for m in ms:
                case = {**inputs, "integrator": method, "dt": SAVE_DT / m}
                seconds = _best_seconds(
                    lambda case=case, scene=scene: simulate(scene, case), repeats
                )
                rows[f"{name} {method} m={m}"] = seconds
        print(f"{name}: done", flush=True)
    out.write_text(json.dumps(rows, indent=1))


def compare_times(files: list[Path]) -> int:
    """Median over rounds of B / A per ladder point; files alternate A, B, A, B, ..."""
    runs = [json.loads(f.read_text()) for f in files]
    pairs = list(zip(runs[0::2], runs[1::2], strict=True))
    worst = 0.0
    per_case: dict[str, list[float]] = {}
    for key in runs[0]:
        ratios = sorted(b[key] / a[key] for a, b in pairs)
        med = float(np.median(ratios))
        per_case.setdefault(key.split()[0], []).append(med)
        worst = max(worst, med)
        print(f"{key:32s} A {1e3 * min(a[key] for a, _ in pairs):9.3f} ms  "
              f"B/A {med:.3f} (rounds {ratios[0]:.3f}-{ratios[-1]:.3f})")  # fmt: skip
    for case, meds in per_case.items():
        print(f"{case}: geometric mean of B/A {float(np.exp(np.mean(np.log(meds)))):.3f}")
    return 0


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    if a.dtype.kind not in "fc":
        return 0.0 if np.array_equal(a, b) else np.inf
    same_nan = np.isnan(a) == np.isnan(b) if a.dtype.kind == "f" else True
    if not np.all(same_nan):
        return np.inf
    finite = np.isfinite(a) & np.isfinite(b)
    scale = np.nanmax(np.abs(a[finite])) if finite.any() else 0.0
    diff = np.abs(a[finite] - b[finite])
    if diff.size == 0 or diff.max() == 0:
        return 0.0
    return float(diff.max() / scale) if scale > 0 else np.inf


# Attributes that name the engine's version, not the result.
VERSION_ATTRS = ("hubrod_sweep_version",)


def _attrs(attrs) -> dict:
    return {k: np.asarray(v).tolist() for k, v in attrs.items() if k not in VERSION_ATTRS}


def _attr_diff(a, b) -> str:
    a, b = _attrs(a), _attrs(b)
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    return ", ".join(f"{k}: {a.get(k)!r} / {b.get(k)!r}" for k in keys)


def compare_one(a_path: Path, b_path: Path, check_attrs: bool = True) -> tuple[float, str]:
    import xarray as xr

    a, b = xr.open_dataset(a_path).load(), xr.open_dataset(b_path).load()
    names_a, names_b = set(a.variables), set(b.variables)
    if names_a != names_b:
        only_a, only_b = sorted(names_a - names_b), sorted(names_b - names_a)
        return np.inf, f"variables differ: only in A {only_a}, only in B {only_b}"
    worst, where = 0.0, ""
    if check_attrs and _attrs(a.attrs) != _attrs(b.attrs):
        return np.inf, f"global attributes differ: {_attr_diff(a.attrs, b.attrs)}"
    for name in sorted(names_a):
        va, vb = a[name], b[name]
        if check_attrs and _attrs(va.attrs) != _attrs(vb.attrs):
            return np.inf, f"{name}: attributes differ: {_attr_diff(va.attrs, vb.attrs)}"
        if va.dims != vb.dims or va.shape != vb.shape:
            return np.inf, f"{name}: dims {va.dims}{va.shape} against {vb.dims}{vb.shape}"
        r = _relative(np.asarray(va.values), np.asarray(vb.values))
        if r > worst:
            worst, where = r, name
    if worst == 0.0:
        return 0.0, "identical"
    return worst, f"largest relative difference {worst:.2e} ({where})"


def compare(a_dir: Path, b_dir: Path, rtol: float, check_attrs: bool = True) -> int:
    bad = 0
    ref_a = json.loads((a_dir / "refusals.json").read_text())
    ref_b = json.loads((b_dir / "refusals.json").read_text())
    for key in sorted(set(ref_a) | set(ref_b)):
        same = ref_a.get(key) == ref_b.get(key)
        bad += not same
        verdict = "alike" if same else "DIFFERENTLY"
        print(f"{key}: refused {verdict}: {ref_a.get(key)!r} / {ref_b.get(key)!r}")
    for a_path in sorted(a_dir.glob("*.nc")):
        b_path = b_dir / a_path.name
        if not b_path.exists():
            print(f"{a_path.stem}: missing in {b_dir}")
            bad += 1
            continue
        worst, text = compare_one(a_path, b_path, check_attrs)
        bad += worst > rtol
        print(f"{a_path.stem}: {text}")
    print(f"{bad} studies differ by more than {rtol:g}")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    w = sub.add_parser("write")
    w.add_argument("dir", type=Path)
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    c.add_argument("--rtol", type=float, default=1e-12)
    c.add_argument("--data-only", action="store_true", help="compare values, not attributes")
    ch = sub.add_parser("choices")
    ch.add_argument("file", type=Path)
    cc = sub.add_parser("compare-choices")
    cc.add_argument("a", type=Path)
    cc.add_argument("b", type=Path)
    ti = sub.add_parser("times")
    ti.add_argument("file", type=Path)
    ti.add_argument("--repeats", type=int, default=TIME_REPEATS, help="warm calls per point")
    ct = sub.add_parser("compare-times")
    ct.add_argument("files", type=Path, nargs="+")
    args = parser.parse_args(argv)
    if args.verb == "times":
        times(args.file, args.repeats)
        return 0
    if args.verb == "compare-times":
        return compare_times(args.files)
    if args.verb == "write":
        write(args.dir)
        return 0
    if args.verb == "choices":
        choices(args.file)
        return 0
    if args.verb == "compare-choices":
        return compare_choices(args.a, args.b)
    return compare(args.a, args.b, args.rtol, not args.data_only)


if __name__ == "__main__":
    sys.exit(main())
