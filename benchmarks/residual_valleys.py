"""The valleys of the residual vibration over the phase duration T, against m pi / omega_1.

Reads the output of ``studies/design_residual_vibration.toml`` (runs it if missing), finds
the local minima of ``residual_amplitude`` along T at each of the smallest speeds, and
compares them with T_m = m pi / omega_1 (``docs/model.md``, "Residual vibration"), omega_1
the first natural frequency of the study's rod at its N. Writes
``results/benchmarks/residual_valleys.md``.

    python benchmarks/residual_valleys.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr

import hubrod_sweep
from hubrod_sweep.scenes import common

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "design_residual_vibration.toml"
OUTPUT = ROOT / "results" / "design_residual_vibration.nc"
RECORD = ROOT / "results" / "benchmarks" / "residual_valleys.md"
SPEEDS = 3  # the smallest gamma0 rows compared


def valleys(T: np.ndarray, values: np.ndarray) -> np.ndarray:
    """T at the interior local minima of ``values`` along T."""
    inner = (values[1:-1] < values[:-2]) & (values[1:-1] < values[2:])
    return T[1:-1][inner]


def first_frequency(ds: xr.Dataset) -> float:
    inputs = {k: ds.attrs[k] for k in ("alpha", "beta", "N")} | {"model": "galerkin"}
    model = common.build_model(inputs)
    return float(np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(model.M, model.K0)).real)))


def main() -> None:
    if not OUTPUT.exists():
        hubrod_sweep.run(STUDY, output=OUTPUT)
    ds = xr.load_dataset(OUTPUT)
    omega_1 = first_frequency(ds)
    T = ds["T"].values
    spacing = float(np.diff(T).max())
    lines = [
        "# Residual vibration valleys against T_m = m pi / omega_1",
        "",
        f"`python benchmarks/residual_valleys.py` on `{OUTPUT.relative_to(ROOT)}` "
        f"(`{STUDY.relative_to(ROOT)}`): omega_1 = {omega_1:.6f} (alpha {ds.attrs['alpha']}, "
        f"beta {ds.attrs['beta']}, N {ds.attrs['N']}), T grid spacing {spacing:.3g}.",
        "",
        "| gamma0 | m | predicted T_m | valley T | difference | within the spacing |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for g0 in np.sort(ds["gamma0"].values)[:SPEEDS]:
        found = valleys(T, ds["residual_amplitude"].sel(gamma0=g0).values)
        for t in found:
            m = round(t * omega_1 / math.pi)
            predicted = m * math.pi / omega_1
            near = "yes" if abs(t - predicted) <= spacing else "no"
            lines.append(
                f"| {g0:g} | {m} | {predicted:.3f} | {t:.2f} | {t - predicted:+.3f} | {near} |"
            )
    RECORD.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(RECORD.read_text(encoding="utf-8"))


if __name__ == "__main__":
    main()
