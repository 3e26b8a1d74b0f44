"""The "newmark" method: the implicit trapezoidal rule (beta 1/4, gamma 1/2) with Newton.

Second order and unconditionally stable on the coupled (q, q') form of either scene. Its
Newton iteration stops on a test of its last correction's size, so its prescribed-scene
response is linear in delta only to that test, not to round-off (no delta shortcut).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels.newmark.step import (
    NEWMARK_BETA,
    NEWMARK_GAMMA,
    NEWTON_MAX_ITER,
    NEWTON_TOL,
    newmark_solve,
)
from hubrod_sweep.methods import stepped
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes.outputs import PEAK_NAMES


def integrate(scene: str, inputs: Mapping, model: rod.RodModel, prm, grid, probe):
    """Newmark on the coupled form from rest: (status, samples, peaks, end state) of one
    run (``stepped.Integrate``)."""
    A, b = model.derived()
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(len(PEAK_NAMES))
    y = np.zeros(probe.shape[1])  # from rest; the kernel leaves the end state in it
    status = newmark_solve(
        stepped.SCENE_IDS[scene], prm, model.M, A, model.a, b, y,
        grid.nodes, grid.save_rows, float(inputs["dt"]), probe, len(common.MONITORED),
        common.DIVERGENCE_BOUND, NEWMARK_BETA, NEWMARK_GAMMA, NEWTON_TOL, NEWTON_MAX_ITER,
        samples, peaks,
    )  # fmt: skip
    return int(status), samples, peaks, y


def simulate(scene: str, inputs: Mapping, **options) -> dict:
    """One case of ``scene`` (``stepped.simulate_prescribed``, ``simulate_torque``)."""
    return stepped.simulate(integrate, scene, inputs, **options)


def check_step(scene: str, inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Any step is stable."""
