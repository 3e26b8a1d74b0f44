"""What the time-stepped scenes share: the time grid, the rod model, output rows, bounds.

A case is a plain mapping of input names to scalars (``plan.grid``). The scenes
(``prescribed``, ``torque``, ``modes``) declare their outputs (``outputs``); the methods
(``methods/``) integrate them and return plain arrays keyed by output name.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.kernels import status
from hubrod_sweep.kernels.time_nodes import time_nodes
from hubrod_sweep.model import rod
from hubrod_sweep.scenes.outputs import MONITORED  # noqa: F401 (the probe-row order)

# |tip deflection| / L (or |root moment| L / EI) beyond which a run counts as diverged.
DIVERGENCE_BOUND = 1e6
# Nodes closer than this fraction of dt are merged (a breakpoint on a sample time).
NODE_MERGE = 1e-9

# |tip deflection| / L beyond which the linear (small-deflection) model is not trusted: the
# case keeps its numbers but gets status LINEAR_LIMIT instead of OK.
LINEAR_BOUND = 0.1


@dataclass(frozen=True)
class TimeGrid:
    """Nodes the integrator lands on (n_nodes,), their rows in the sample array or -1
    (``save_rows``), and the stored sample times ``tau`` (n_save,).
    """

    nodes: np.ndarray
    save_rows: np.ndarray
    tau: np.ndarray


def time_grid(t_end: float, save_dt: float, dt: float, breakpoints=()) -> TimeGrid:
    """Sample times k save_dt in [0, t_end] merged with the forcing's breakpoints and t_end.

    Nodes closer than NODE_MERGE dt to the one before are merged into it (keeping its time
    and the sample row of either); the merge runs in one kernel (``kernels.time_nodes``),
    being on every case's path.
    """
    n_save = n_samples(t_end, save_dt)
    extra = np.array(sorted(t for t in (*breakpoints, t_end) if 0.0 < t <= t_end), dtype=float)
    nodes, rows = time_nodes(n_save, float(save_dt), extra, NODE_MERGE * dt)
    return TimeGrid(nodes=nodes, save_rows=rows, tau=np.arange(n_save) * save_dt)


def n_samples(t_end: float, save_dt: float) -> int:
    """Number of stored samples k save_dt in [0, t_end]."""
    return int(np.floor(t_end / save_dt + 1e-9)) + 1


def model_size(inputs: Mapping) -> int:
    """N of the rod model ``inputs`` describe (Liu's model has one mode per direction),
    without building it."""
    return 1 if inputs.get("model", "galerkin") == "liu" else int(inputs["N"])


def build_model(inputs: Mapping) -> rod.RodModel:
    """The rod model named by ``inputs['model']`` (galerkin or liu)."""
    factory = rod.MODELS[inputs.get("model", "galerkin")]
    return factory(float(inputs["alpha"]), float(inputs["beta"]), int(inputs["N"]))


def probes(model: rod.RodModel, offset_q: int, nq: int, with_modal: bool) -> np.ndarray:
    """Rows, shape (4 [+ 2N], 2 nq), giving tip_v, tip_w, root_mv, root_mw (and c, e) from the
    state y = (q, q'); ``offset_q`` is where c starts in q (1 when q begins with theta).
    """
    n = model.n
    rows = []
    for vec, block in (
        (model.tip, 0),
        (model.tip, 1),
        (model.root_moment, 0),
        (model.root_moment, 1),
    ):
        r = np.zeros(2 * nq)
        r[offset_q + block * n : offset_q + (block + 1) * n] = vec
        rows.append(r)
    if with_modal:
        eye = np.eye(2 * nq)
        rows.extend(eye[offset_q : offset_q + 2 * n])
    return np.array(rows)


def flag_linear_limit(out: dict) -> dict:
    """Give an OK case whose tip left the linear range (> LINEAR_BOUND) status LINEAR_LIMIT."""
    if out["status"] == status.OK and max(out["tip_v_max"], out["tip_w_max"]) > LINEAR_BOUND:
        out["status"] = status.LINEAR_LIMIT
    return out
