"""What RK4 and Newmark share: a time-stepped case of either scene from rest.

The scene sets the forcing (``scenes.prescribed.forcing_params``,
``scenes.torque.forcing_params``) and the output rows (``scenes.common.probes``); the
method's ``integrate`` (RK4 in modal coordinates, ``rk4.integrate``; Newmark on the
coupled form, ``newmark.integrate``) fills the samples and peaks; ``_pack`` names them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from hubrod_sweep.kernels import layout
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import common, prescribed, residual, torque
from hubrod_sweep.scenes.common import MONITORED
from hubrod_sweep.scenes.outputs import PEAK_NAMES

# The kernels' id of each scene.
SCENE_IDS = {"prescribed": layout.PRESCRIBED, "torque": layout.TORQUE}
# integrate(scene, inputs, model, prm, grid, probe) -> (status, samples, peaks, end state):
# the end state is the physical state y at the run's end (the residual vibration's source)
Integrate = Callable[..., tuple[int, np.ndarray, np.ndarray, np.ndarray]]


def _pack(samples, peaks, status, n, with_modal, extra_rows=(), full_state=False):
    out = {name: samples[:, i] for i, name in enumerate(MONITORED)}
    out.update(zip(PEAK_NAMES, peaks, strict=True))
    k = len(MONITORED)
    if with_modal:
        out["c"] = samples[:, k : k + n]
        out["e"] = samples[:, k + n : k + 2 * n]
        k += 2 * n
    for i, name in enumerate(extra_rows):
        out[name] = samples[:, k + i]
    if full_state:
        out["state"] = samples[:, k + len(extra_rows) :]
    out["status"] = status
    return out


def profile_grid(scene, inputs: Mapping) -> common.TimeGrid:
    return common.time_grid(
        float(inputs["t_end"]),
        float(inputs["save_dt"]),
        float(inputs["dt"]),
        breakpoints=scene.breakpoints(inputs),
    )


def simulate_prescribed(
    integrate: Integrate,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """One case of the prescribed scene: hub speed from eq. (27), rod from rest.

    Outputs (every method's): tau, tip_v, tip_w, root_mv, root_mw, gamma, gamma_dot, each
    (n_save,), the ``*_max`` summaries (scalars, ``outputs.PEAKS``), ``status``; with
    ``with_modal`` also c, e (n_save, N); with ``full_state`` y = (c, e, c', e') as ``state``
    (n_save, 4N). ``model`` replaces the one ``inputs`` describe.
    """
    model = model or common.build_model(inputs)
    n = model.n
    grid = profile_grid(prescribed.SCENE, inputs)
    probe = common.probes(model, 0, 2 * n, with_modal)
    if full_state:
        probe = np.vstack([probe, np.eye(4 * n)])
    prm = prescribed.forcing_params(inputs)
    status, samples, peaks, end = integrate("prescribed", inputs, model, prm, grid, probe)
    out = _pack(samples, peaks, status, n, with_modal, full_state=full_state)
    out["tau"] = grid.tau
    out["residual_amplitude"] = residual.residual_of_run(
        prescribed.SCENE, inputs, grid.tau, status, end,
        lambda y: residual.prescribed_residual(model, y),
    )  # fmt: skip
    return prescribed.add_speed_samples(common.flag_linear_limit(out), inputs)


def simulate_torque(
    integrate: Integrate,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """One case of the torque scene: hub and rod from rest, torque of eq. (28).

    Returns the outputs of ``simulate_prescribed`` plus theta (n_save,); gamma is computed;
    ``state`` is y = (theta, c, e, gamma, c', e'), shape (n_save, 4N + 2).
    """
    model = model or common.build_model(inputs)
    n = model.n
    grid = profile_grid(torque.SCENE, inputs)
    prm = torque.forcing_params(inputs, model)
    nq = 2 * n + 1
    probe = common.probes(model, 1, nq, with_modal)
    hub = np.zeros((2, 2 * nq))
    hub[0, 0] = 1.0  # theta
    hub[1, nq] = 1.0  # gamma
    probe = np.vstack([probe, hub] + ([np.eye(2 * nq)] if full_state else []))
    status, samples, peaks, end = integrate("torque", inputs, model, prm, grid, probe)
    out = _pack(samples, peaks, status, n, with_modal, ("theta", "gamma"), full_state)
    out["tau"] = grid.tau
    j0 = residual.rigid_inertia(model, inputs)
    out["residual_amplitude"] = residual.residual_of_run(
        torque.SCENE, inputs, grid.tau, status, end,
        lambda y: residual.torque_residual(model, float(prm[layout.P_DELTA]), j0, y),
    )  # fmt: skip
    return common.flag_linear_limit(out)


SIMULATE = {"prescribed": simulate_prescribed, "torque": simulate_torque}


def simulate(integrate: Integrate, scene: str, inputs: Mapping, **options) -> dict:
    """One case of ``scene`` integrated by ``integrate``."""
    return SIMULATE[scene](integrate, inputs, **options)
