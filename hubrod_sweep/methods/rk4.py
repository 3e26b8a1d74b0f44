"""The "rk4" method: classical Runge-Kutta in the rod's M-orthonormal modal coordinates.

Fourth order; stable while dt (omega_max + max |gamma|) stays within RK4_STABILITY
(``step_limits``), checked before a run (``check_step``) or met by sub-steps with
``[time] substep``. The rod (and hub) start from rest, which is zero in either
coordinates. One eigen-solve serves the stability check and the change of variables; the
output rows on the physical state are carried over to the modal one, so every output,
the full state included, is the physical one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.rk4.prescribed import modal_probe
from hubrod_sweep.kernels.rk4.solve import rk4_modal_solve
from hubrod_sweep.kernels.rk4.torque import torque_modal_probe
from hubrod_sweep.methods import stepped
from hubrod_sweep.methods.step_limits import (
    RK4_STABILITY,
    StabilityError,
    fastest_rate,
    omega_max_of,
    rk4_step,
)
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes.outputs import PEAK_NAMES

# By scene: the map of output rows on the physical state to rows on the modal one.
MODAL_PROBES = {"prescribed": modal_probe, "torque": torque_modal_probe}


def integrate(scene: str, inputs: Mapping, model: rod.RodModel, prm, grid, probe):
    """RK4 in modal coordinates: (status, samples, peaks, end state) of one run, the end
    state physical (``stepped.Integrate``)."""
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    dt = rk4_step(scene, inputs, model, omega_max_of(w2))
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(len(PEAK_NAMES))
    y = np.zeros(probe.shape[1])  # from rest; the kernel leaves the end state in it
    status = rk4_modal_solve(
        stepped.SCENE_IDS[scene], prm, w2, phi_a, y, grid.nodes,
        grid.save_rows, dt, MODAL_PROBES[scene](probe, phi), len(common.MONITORED),
        common.DIVERGENCE_BOUND, samples, peaks,
    )  # fmt: skip
    return int(status), samples, peaks, _physical(y, phi)


def _physical(y: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """The physical state of a modal one: each block of N modal coordinates times phi (the
    torque state's theta and gamma, the odd entries before the blocks, as they are)."""
    n = phi.shape[0]
    hub = (y.size - 4 * n) // 2  # 0 prescribed, 1 torque (theta before c, gamma before c')
    out = y.copy()
    for start in (hub, hub + n, 2 * hub + 2 * n, 2 * hub + 3 * n):
        out[start : start + n] = phi @ y[start : start + n]
    return out


def simulate(scene: str, inputs: Mapping, **options) -> dict:
    """One case of ``scene`` (``stepped.simulate_prescribed``, ``simulate_torque``)."""
    return stepped.simulate(integrate, scene, inputs, **options)


def check_step(scene: str, inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Raise StabilityError if the case's dt is beyond RK4's stability limit."""
    rk4_step(scene, inputs, model or common.build_model(inputs))


def stable_substeps(
    scene: str, inputs: Mapping, model: rod.RodModel, spacing: float, most: int
) -> int:
    """Smallest m (at most ``most``) for which dt = spacing / m is within the limit."""
    case = {**inputs, "integrator": "rk4", "substep": False}
    rate = fastest_rate(scene, case, model)
    m = max(1, math.ceil(spacing * rate / RK4_STABILITY))
    while m < most:
        try:
            rk4_step(scene, {**case, "dt": spacing / m}, model)
            return m
        except StabilityError:
            m += 1
    return m
