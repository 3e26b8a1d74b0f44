"""The modal method's sweep throughput, two versions of the code side by side (a benchmark).

    python benchmarks/modal_throughput.py --baseline PATH [--repeats 3] [--cases 100000]

``--baseline`` is the root of another checkout of the package (e.g. ``git worktree add
/tmp/main-ref main``); this checkout is the other version. Each repeat runs, for each
version in turn (interleaved, so that both see the same load), in a fresh process with its
own warm numba cache (a warm-up call first: compile time excluded):

- the summaries of ``--kernel-cases`` cases of the 100,000-case sweep (``sweep_100k``'s
  study: N 4, Fig. 5 profile over tau in [0, 60], steps of 0.125) through
  ``methods.modal.run_batch``: its time and that of the kernel calls in it (the batch
  kernels wrapped with a timer), per case; in this checkout's process also a plain
  reference loop of the same arithmetic across cases (``reference_loop``), per case, and
  both lane layouts of the kernel by N (``layouts_by_n``);
- the 1,000-case sweep of the same study with ``store = "full"``: ``run_batch`` per case;
- the whole ``--cases`` summaries sweep and the 1,000-case full sweep through the command
  line (``--workers``, NetCDF file written): wall time.

Times are CPU seconds of the process for the in-process figures (``time.process_time``:
less disturbed by other load than wall time on a shared machine) and wall seconds for
the command line. The summaries of both versions are compared (largest relative
difference), and this checkout's error on random cases of the sweep (``accuracy``). The
figures go to ``results/benchmarks/modal_throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
import sweep_100k  # noqa: E402

from hubrod_sweep.kernels.jit import kernel  # noqa: E402
from hubrod_sweep.kernels.modal.fixed_axes import (  # noqa: E402
    N_DATA,
    N_MOMENTS,
    step_coefficients,
)
from hubrod_sweep.kernels.modal.lane_peaks import hermite_peak  # noqa: E402

RESULT_FILE = ROOT / "results" / "benchmarks" / "modal_throughput.json"
SUMMARIES = ("tip_v_max", "tip_w_max", "root_mv_max", "root_mw_max")
# Cases of the full-history sweep and the kernels timed inside run_batch.
FULL_CASES = 1000
KERNELS = ("modal_batch_solve", "case_lanes_solve")
# Random cases of the sweep whose summaries' error is measured.
ACCURACY_CASES = 200
# N at which both layouts are timed, and the cases timed at each.
LAYOUT_NS = (2, 4, 8, 12, 14, 16, 20, 24, 32)
LAYOUT_CASES = 1500
# max |u (1 - u)^2| on [0, 1]: a bound of a cubic Hermite's slope terms (batch.py's).
SLOPE = 4.0 / 27.0
# Lanes of the reference loop (a block of cases per loop, as the case-lane kernel).
REFERENCE_LANES = 32


def sweep_cases(n: int, store_full: bool = False) -> dict:
    """The first ``n`` cases of the benchmark sweep (alpha x beta, N 4), as columns."""

    alphas = np.linspace(0.0, 1.0, max(1, n // sweep_100k.BETAS))
    betas = np.linspace(0.0, 1.0, sweep_100k.BETAS)
    a, b = (x.reshape(-1)[:n] for x in np.meshgrid(alphas, betas, indexing="ij"))
    full = np.full_like(a, 1.0)
    return {
        "alpha": a, "beta": b, "N": np.full(a.size, 4), "delta": 0.1 * full,
        "gamma0": 0.2 * full, "T": 15.0 * full, "t_end": 60.0 * full,
        "save_dt": 0.125 * full, "dt": 0.125 * full,
    }  # fmt: skip


def reference_loop(cases: dict) -> tuple:
    """The summaries by a plain loop across cases: same arithmetic, no bookkeeping.

    Blocks of REFERENCE_LANES cases, every loop a flat one over the block's lanes (modes
    outside), a lane's peak sought where its bound passes it (as the kernels do); no
    status, no failure handling, no sorting. Returns (peaks, seconds of the loop and its
    coefficients).
    """

    from hubrod_sweep.methods import modal

    bases, basis_of = modal._bases(cases, None)
    tables = modal.forcing_tables([(0.2, 15.0, 60.0, 0.125, 0.125)], with_theta=False)
    t0 = time.process_time()
    peaks = _reference(
        bases.omega, bases.phi_a, bases.out_rows, basis_of, np.asarray(cases["delta"]),
        tables.n_steps[0], tables.h_unique[0, : tables.n_h[0]], tables.hid[0], tables.data[0],
        tables.rot[0], tables.gam[0], REFERENCE_LANES,
    )  # fmt: skip
    return peaks, time.process_time() - t0


@kernel
def _reference(omega, phi_a, out_rows, basis_of, delta, n_steps, h_unique, hid, data, rot, gam, L):
    """The reference loop's kernel (see ``reference_loop``)."""
    m = basis_of.shape[0]
    n = omega.shape[1]
    n_rows = out_rows.shape[1]
    n_h = h_unique.shape[0]
    peaks = np.zeros((m, 2 * n_rows))
    prop = np.empty((3, n))
    we = np.empty((N_DATA, n))
    wd = np.empty((N_DATA, n))
    A = np.empty(N_MOMENTS)
    B = np.empty(N_MOMENTS)
    cf = np.zeros((n_h, 3 + 2 * N_DATA, n * L))
    rows = np.zeros((n_rows, n * L))
    st = np.zeros((4, n * L))
    z = np.zeros((n_rows, 4, L))
    pv = np.zeros((n_rows, 4, L))
    pk = np.zeros((2 * n_rows, L))
    for c0 in range(0, m, L):
        for ln in range(min(L, m - c0)):
            b = basis_of[c0 + ln]
            for j in range(n_h):
                step_coefficients(
                    omega[b], phi_a[b], delta[c0 + ln], h_unique[j], prop, we, wd, A, B
                )
                for k in range(n):
                    for i in range(3):
                        cf[j, i, k * L + ln] = prop[i, k]
                    for i in range(N_DATA):
                        cf[j, 3 + i, k * L + ln] = we[i, k]
                        cf[j, 3 + N_DATA + i, k * L + ln] = wd[i, k]
            for r in range(n_rows):
                for k in range(n):
                    rows[r, k * L + ln] = out_rows[b, r, k]
        st[:] = 0.0
        pv[:] = 0.0
        pk[:] = 0.0
        for s in range(n_steps):
            c = cf[hid[s]]
            h = h_unique[hid[s]]
            a = data[s]
            for q in range(n * L):
                er, ei, dr, di = st[0, q], st[1, q], st[2, q], st[3, q]
                fr = c[3, q] * a[0, 0] + c[4, q] * a[0, 1] + c[5, q] * a[0, 2]
                fr += c[6, q] * a[0, 3] + c[7, q] * a[0, 4]
                fi = c[3, q] * a[1, 0] + c[4, q] * a[1, 1] + c[5, q] * a[1, 2]
                fi += c[6, q] * a[1, 3] + c[7, q] * a[1, 4]
                gr = c[8, q] * a[0, 0] + c[9, q] * a[0, 1] + c[10, q] * a[0, 2]
                gr += c[11, q] * a[0, 3] + c[12, q] * a[0, 4]
                gi = c[8, q] * a[1, 0] + c[9, q] * a[1, 1] + c[10, q] * a[1, 2]
                gi += c[11, q] * a[1, 3] + c[12, q] * a[1, 4]
                st[0, q] = c[0, q] * er + c[1, q] * dr + fr
                st[1, q] = c[0, q] * ei + c[1, q] * di + fi
                st[2, q] = c[2, q] * er + c[0, q] * dr + gr
                st[3, q] = c[2, q] * ei + c[0, q] * di + gi
            ct, sn, g = rot[s + 1, 0], rot[s + 1, 1], gam[s + 1]
            for r in range(n_rows):
                z[r] = 0.0
                for i in range(4):
                    for k in range(n):
                        for ln in range(L):
                            z[r, i, ln] += rows[r, k * L + ln] * st[i, k * L + ln]
                for ln in range(L):
                    zr, zi = z[r, 0, ln], z[r, 1, ln]
                    zdr, zdi = z[r, 2, ln] + g * zi, z[r, 3, ln] - g * zr
                    v, w = zr * ct + zi * sn, zi * ct - zr * sn
                    vd, wdt = zdr * ct + zdi * sn, zdi * ct - zdr * sn
                    m0v, m1v, m0w, m1w = h * pv[r, 2, ln], h * vd, h * pv[r, 3, ln], h * wdt
                    if (
                        max(abs(pv[r, 0, ln]), abs(v)) + SLOPE * (abs(m0v) + abs(m1v))
                        > pk[2 * r, ln]
                    ):
                        pk[2 * r, ln] = hermite_peak(pk[2 * r, ln], pv[r, 0, ln], v, m0v, m1v)
                    if (
                        max(abs(pv[r, 1, ln]), abs(w)) + SLOPE * (abs(m0w) + abs(m1w))
                        > pk[2 * r + 1, ln]
                    ):
                        pk[2 * r + 1, ln] = hermite_peak(
                            pk[2 * r + 1, ln], pv[r, 1, ln], w, m0w, m1w
                        )
                    pv[r, 0, ln], pv[r, 1, ln], pv[r, 2, ln], pv[r, 3, ln] = v, w, vd, wdt
        for ln in range(min(L, m - c0)):
            for i in range(2 * n_rows):
                peaks[c0 + ln, i] = pk[i, ln]
    return peaks


def layouts_by_n(cases: int = LAYOUT_CASES) -> dict:
    """run_batch's time per case [us] in each lane layout, by N (the sweep's cases, N
    changed; summaries only): what ``case_lanes.layout_of`` is set from."""
    from hubrod_sweep.kernels.modal.case_lanes import CASE_LANE_BLOCKS, MODE_LANES
    from hubrod_sweep.methods import modal

    fields = [*SUMMARIES, "status"]
    out = {}
    for n in LAYOUT_NS:
        table = {**sweep_cases(cases), "N": np.full(cases, n)}
        times = {}
        for name, layout in (("mode_lanes", MODE_LANES), ("case_lanes", CASE_LANE_BLOCKS)):
            modal.run_batch({k: v[:40] for k, v in table.items()}, fields, layout=layout)
            t0 = time.process_time()
            modal.run_batch(table, fields, layout=layout)
            times[name] = 1e6 * (time.process_time() - t0) / cases
        out[str(n)] = times
    return out


def in_process(kernel_cases: int, with_reference: bool) -> dict:
    """The in-process figures of the checkout on sys.path (run in a fresh process)."""

    from hubrod_sweep.methods import modal

    spent = {"kernel": 0.0}
    for name in KERNELS:  # time the batch kernels wherever run_batch calls them
        if hasattr(modal, name):
            inner = getattr(modal, name)

            def timed(*args, _inner=inner):
                t0 = time.process_time()
                _inner(*args)
                spent["kernel"] += time.process_time() - t0

            setattr(modal, name, timed)
    fields = [*SUMMARIES, "status"]
    cases = sweep_cases(kernel_cases)
    modal.run_batch(sweep_cases(200), fields)  # warm-up (compiled or loaded from the cache)
    spent["kernel"] = 0.0
    t0 = time.process_time()
    out = modal.run_batch(cases, fields)
    batch = time.process_time() - t0
    kernel = spent["kernel"]
    full = sweep_cases(FULL_CASES)
    from hubrod_sweep.scenes import prescribed

    full_fields = list(prescribed.SCENE.stored("full"))
    modal.run_batch(sweep_cases(100), full_fields)
    t0 = time.process_time()
    modal.run_batch(full, full_fields)
    full_seconds = time.process_time() - t0
    import hubrod_sweep

    record = {
        "code": str(Path(hubrod_sweep.__file__).parents[1]),
        "kernel_us_per_case": 1e6 * kernel / kernel_cases,
        "run_batch_us_per_case": 1e6 * batch / kernel_cases,
        "full_ms_per_case": 1e3 * full_seconds / FULL_CASES,
        "summaries": {k: out[k].tolist() for k in SUMMARIES},
        "statuses": sorted(set(out["status"].tolist())),
    }
    if with_reference:
        reference_loop(sweep_cases(200))  # compile
        peaks, seconds = reference_loop(cases)
        record["reference_us_per_case"] = 1e6 * seconds / kernel_cases
        gap = max(
            float(np.max(np.abs(peaks[:, i] - out[k]) / np.abs(out[k])))
            for i, k in enumerate(SUMMARIES)
        )
        record["reference_max_relative_gap"] = gap
        record["layout_us_per_case_by_n"] = layouts_by_n()
    return record


def accuracy(count: int = ACCURACY_CASES) -> dict:
    """Relative error of this checkout's summaries on ``count`` random cases of the sweep,
    against the modal method at steps of ``sweep_100k.REFERENCE_DT`` (as ``sweep_100k``)."""
    from hubrod_sweep.methods import modal

    picks = np.random.default_rng(0).choice(100_000, size=count, replace=False)
    cases = {k: v[picks] for k, v in sweep_cases(100_000).items()}
    fine = {**cases, "dt": 0 * cases["dt"] + sweep_100k.REFERENCE_DT}
    fine["save_dt"] = fine["dt"]
    got = modal.run_batch(cases, list(SUMMARIES))
    ref = modal.run_batch(fine, list(SUMMARIES))
    errors = np.max([np.abs(got[k] - ref[k]) / ref[k] for k in SUMMARIES], axis=0)
    return {
        "checked_cases": count,
        "max_relative_error_of_summaries": float(errors.max()),
        "median_relative_error_of_summaries": float(np.median(errors)),
        "reference": f"modal method, dt = save_dt = {sweep_100k.REFERENCE_DT}",
    }


def run_version(root: Path, kernel_cases: int, with_reference: bool) -> dict:
    """``in_process`` in a fresh interpreter on the checkout at ``root`` (also its working
    directory: the first entry of the interpreter's path)."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import modal_throughput as m; "
        "print(json.dumps(m.in_process(int(sys.argv[2]), sys.argv[3] == '1')))"
    )
    env = {**os.environ, "PYTHONPATH": str(root)}
    argv = [sys.executable, "-c", code, str(ROOT / "benchmarks"), str(kernel_cases)]
    done = subprocess.run([*argv, "1" if with_reference else "0"], env=env, text=True, cwd=root,
                          capture_output=True, check=True)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def sweep_wall(root: Path, cases: int, workers: int, store: str = "summary") -> float:
    """Wall time of the sweep through the command line, code from ``root``."""
    with tempfile.TemporaryDirectory() as tmp:
        study = Path(tmp) / "study.toml"
        text = sweep_100k.study_text(cases, "modal", 0.125)
        study.write_text(text.replace('store = "summary"', f'store = "{store}"'))
        argv = [sys.executable, "-m", "hubrod_sweep", str(study), "--output", f"{tmp}/s.nc"]
        env = {**os.environ, "PYTHONPATH": str(root)}
        t0 = time.perf_counter()
        subprocess.run([*argv, "--workers", str(workers)], env=env, check=True, cwd=root,
                       capture_output=True)  # fmt: skip
        return time.perf_counter() - t0


def main() -> None:
    """Command line of the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="root of the other code")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", type=int, default=100_000, help="cases of the CLI sweep")
    parser.add_argument("--kernel-cases", type=int, default=20_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--output", type=Path, default=RESULT_FILE)
    args = parser.parse_args()
    versions = {"baseline": args.baseline.resolve(), "this": ROOT}
    for root in versions.values():  # warm each checkout's numba cache
        run_version(root, 200, False)
        sweep_wall(root, 1000, args.workers)
    rows: dict[str, list] = {name: [] for name in versions}
    walls: dict[str, list] = {name: [] for name in versions}
    full_walls: dict[str, list] = {name: [] for name in versions}
    for _ in range(args.repeats):
        for name, root in versions.items():
            rows[name].append(run_version(root, args.kernel_cases, name == "this"))
            walls[name].append(sweep_wall(root, args.cases, args.workers))
            full_walls[name].append(sweep_wall(root, FULL_CASES, args.workers, "full"))

    a, b = rows["baseline"][0]["summaries"], rows["this"][0]["summaries"]
    gap = max(float(np.max(np.abs(np.subtract(a[k], b[k])) / np.abs(a[k]))) for k in a)
    figures = {}
    for name in versions:
        keys = [k for k in rows[name][0] if k.endswith(("per_case", "gap"))]
        figures[name] = {k: [r[k] for r in rows[name]] for k in keys}
        figures[name]["sweep_wall_seconds"] = walls[name]
        figures[name]["full_sweep_wall_seconds"] = full_walls[name]
        figures[name]["statuses"] = rows[name][0]["statuses"]
        figures[name]["code"] = rows[name][0]["code"]
    figures["this"]["layout_us_per_case_by_n"] = [
        r["layout_us_per_case_by_n"] for r in rows["this"]
    ]
    med = {
        n: {k: statistics.median(v) for k, v in f.items() if k.endswith(("case", "gap", "seconds"))}
        for n, f in figures.items()
    }
    ratios = {
        "kernel_baseline_over_this": med["baseline"]["kernel_us_per_case"]
        / med["this"]["kernel_us_per_case"],
        "kernel_this_over_reference": med["this"]["kernel_us_per_case"]
        / med["this"]["reference_us_per_case"],
        "full_baseline_over_this": med["baseline"]["full_ms_per_case"]
        / med["this"]["full_ms_per_case"],
        "sweep_wall_baseline_over_this": med["baseline"]["sweep_wall_seconds"]
        / med["this"]["sweep_wall_seconds"],
        "full_sweep_wall_baseline_over_this": med["baseline"]["full_sweep_wall_seconds"]
        / med["this"]["full_sweep_wall_seconds"],
    }
    record = {
        "study": sweep_100k.study_text(args.cases, "modal", 0.125),
        "summaries_error": accuracy(),
        "kernel_cases": args.kernel_cases,
        "full_cases": FULL_CASES,
        "repeats": args.repeats,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "baseline": str(versions["baseline"]),
        "max_relative_difference_of_summaries": gap,
        "medians": med,
        "ratios": ratios,
        "runs": figures,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps({"medians": med, "ratios": ratios, "summaries_gap": gap}, indent=1))


if __name__ == "__main__":
    main()
