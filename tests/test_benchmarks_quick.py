"""The benchmarks' quick modes run to the end and write their tables (not their figures' values).

Each script runs in a fresh interpreter, as it is meant to be run, with its output sent to a
temporary directory.
"""

from __future__ import annotations

import csv
import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
# Generous: a quick run takes seconds, plus the numba compile of a cold cache.
TIMEOUT_SECONDS = 600
WP_CASES = ("fig05_N4", "fig05_N12", "fig08_N4")


def run_quick(script: str, out: pathlib.Path, *extra: str) -> str:
    res = subprocess.run(
        [sys.executable, str(BENCH / script), "--quick", "--out", str(out), *extra],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_SECONDS,
        check=False,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout


def read_csv(path: pathlib.Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_work_precision_quick_writes_tables_figures_and_summary(tmp_path):
    # the compiled peers (their numba compile alone takes ~20 s) are checked below
    run_quick("work_precision.py", tmp_path, "--no-peers")
    for case in WP_CASES:
        rows = read_csv(tmp_path / f"work_precision_{case}.csv")
        methods = {r["method"] for r in rows}
        assert {"rk4", "newmark", "RK45", "DOP853", "LSODA"} <= methods
        assert ("modal" in methods) == case.startswith("fig05")
        assert ("exponential" in methods) == case.startswith("fig08")
        assert all(float(r["seconds"]) > 0 for r in rows)
        assert (tmp_path / f"work_precision_{case}.png").stat().st_size > 0
    summary = json.loads((tmp_path / "work_precision_summary.json").read_text())
    assert summary["quick"] is True
    assert set(summary["times_at_target_seconds"]) == set(WP_CASES)
    assert "fig05_N12: rk4 / modal" in summary["ratios"]
    assert "fig08_N4: rk4 / exponential" in summary["ratios"]


def test_spatial_error_quick_writes_tables(tmp_path):
    run_quick("spatial_error.py", tmp_path)
    spatial = read_csv(tmp_path / "spatial_error.csv")
    assert {r["case"] for r in spatial} == {"fig05", "fig08"}
    cheapest = read_csv(tmp_path / "spatial_error_cheapest.csv")
    assert len(cheapest) == 6  # 2 cases x 3 targets
    assert (tmp_path / "spatial_error.png").stat().st_size > 0


def test_tolerance_cost_quick_writes_tables(tmp_path):
    run_quick("tolerance_cost.py", tmp_path)
    rows = read_csv(tmp_path / "tolerance_cost.csv")
    assert {r["case"] for r in rows} == {"prescribed_mid", "prescribed_heavy", "torque_mid_mass"}
    assert len(rows) == 6  # 3 cases x 2 tolerances
    for r in rows:
        assert float(r["error_achieved"]) <= float(r["tolerance"])  # met, also in quick mode
        assert float(r["tolerance_seconds"]) > 0 and float(r["best_seconds"]) > 0
        assert int(r["N_chosen"]) >= 1 and r["best_N"]
    summary = json.loads((tmp_path / "tolerance_cost.json").read_text())
    assert summary["quick"] is True and summary["all_tolerances_met"] is True
    assert (tmp_path / "tolerance_cost.md").read_text().startswith("| case |")


def test_tolerance_validation_quick_meets_every_tolerance(tmp_path):
    run_quick("tolerance_validation.py", tmp_path)
    summary = json.loads(
        (tmp_path / "tolerance_validation_prescribed_exponential_seed0.json").read_text()
    )
    assert summary["quick"] is True and summary["pairs"] == 4  # 2 cases x 2 scenes x 1 tol
    assert summary["failures"] == 0 and summary["worst_error_over_tolerance"] <= 1.0
    assert {r["scene"] for r in summary["rows"]} == {"prescribed", "torque"}


def test_tolerance_floor_quick_splits_the_torque_case(tmp_path):
    run_quick("tolerance_floor.py", tmp_path)
    summary = json.loads((tmp_path / "tolerance_floor.json").read_text())
    assert summary["quick"] is True and len(summary["rows"]) == 2  # 2 quick tolerances
    for r in summary["rows"]:
        assert sum(run["chosen"] for run in r["runs"]) == 1  # one chosen among its runs
        assert all(t > 0 for t in r["seconds"].values())
        # the split adds up: a floor leaves out time that the measured case spends
        parts = r["seconds"]["other_kernels"] + r["seconds"]["chosen"]
        assert r["python_measured_seconds"] == pytest.approx(r["seconds"]["tolerance"] - parts)
        assert r["ratio_floor_python"] == pytest.approx(parts / r["seconds"]["best"])
    assert (tmp_path / "tolerance_floor.md").read_text().startswith("| tol |")


@pytest.mark.parametrize("script", ["rk4_roofline.py", "kernel_speed.py", "exponential_step.py"])
def test_other_benchmarks_quick_write_json(tmp_path, script):
    run_quick(script, tmp_path)
    outputs = list(tmp_path.glob("*.json"))
    assert len(outputs) == 1
    assert json.loads(outputs[0].read_text())


def test_tolerance_sweep_quick_finds_a_uniform_choice(tmp_path):
    run_quick("tolerance_sweep.py", tmp_path)
    summary = json.loads((tmp_path / "tolerance_sweep.json").read_text())
    assert summary["quick"] is True and {r["scene"] for r in summary["rows"]} == {
        "prescribed",
        "torque",
    }
    for r in summary["rows"]:
        assert r["uniform"]["worst"] <= r["tolerance"] and r["ratio"] > 0
        assert r["tolerance_mode"]["reported_met"] <= r["cases"]
    assert (tmp_path / "tolerance_sweep.md").read_text().startswith("| scene |")


def test_cost_vs_n_quick_writes_table_and_figure(tmp_path):
    run_quick("cost_vs_n.py", tmp_path)
    summary = json.loads((tmp_path / "cost_vs_n.json").read_text())
    methods = {(r["scene"], r["method"]) for r in summary["rows"]}
    assert methods == {
        ("prescribed", "rk4"), ("prescribed", "newmark"), ("prescribed", "modal"),
        ("torque", "rk4"), ("torque", "newmark"), ("torque", "exponential"),
    }  # fmt: skip
    assert len(summary["rows"]) == 6 * 2  # N 2 and 4
    for r in summary["rows"]:
        assert 0 < r["min_s"] <= r["median_s"] <= r["max_s"]
        assert 0 <= r["error"] < 1e-2  # each method near its converged reference
    assert (tmp_path / "cost_vs_n.md").read_text().startswith("# Time per case against N")
    assert (tmp_path / "cost_vs_n.png").stat().st_size > 0


def test_sweep_scaling_quick_measures_time_memory_and_error(tmp_path):
    run_quick("sweep_scaling.py", tmp_path)
    summary = json.loads((tmp_path / "sweep_scaling.json").read_text())
    (size,) = summary["sizes"]
    assert size == "100"
    row = summary["sizes"][size]
    assert row["wall_s"]["median"] > 0 and row["maxrss_bytes"]["median"] > 10 * 2**20
    assert summary["accuracy"]["max_relative_error_of_summaries"] <= 1e-5
    assert "| 100 |" in (tmp_path / "sweep_scaling.md").read_text()


@pytest.mark.slow
def test_peers_agree_with_scipy_and_full_history_quick_runs(tmp_path, monkeypatch):
    """CyRK's and numbalsoda's callbacks solve the same equations as the numpy right-hand
    sides (both scenes, tight tolerances); the full-history comparison's quick mode runs."""
    pytest.importorskip("CyRK")
    pytest.importorskip("numbalsoda")
    monkeypatch.syspath_prepend(str(BENCH))
    import full_history_peers
    import peers
    import precision_common as pc

    for name, case in pc.cases(t_end=2.0).items():
        if name == "fig05_N12":
            continue
        ref = pc.run_scipy(case, "DOP853", 1e-11, 1e-14)
        for method in peers.methods():
            out = peers.run(method, case.scene, case.inputs, case.tau, 1e-11, 1e-14)
            assert out["success"]
            err = pc.tip_error(out["tip_v"], out["tip_w"], ref["tip_v"], ref["tip_w"])
            assert err < 1e-7, (name, method, err)
    assert full_history_peers.main(["--quick", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "full_history_peers.json").read_text())
    assert summary["cases"] == 20 and summary["errors"]["engine_1"] < 1e-10
    assert summary["cyrk_chosen"]["1e-6"]["worst_error"] <= 1e-6
    assert (tmp_path / "full_history_peers.md").stat().st_size > 0
