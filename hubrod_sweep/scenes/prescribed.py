"""The prescribed scene: the hub's speed follows eq. (27), the rod starts from rest.

It has no hub equation: the speed profile (spin-up over T, steady to 2T, spin-down to 3T,
``kernels.profiles``) drives the rod (``docs/model.md``, "Prescribed scene").
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.profiles import speed_samples
from hubrod_sweep.scenes import outputs as o


def breakpoints(inputs: Mapping) -> tuple[float, ...]:
    """Where the profile's third derivative jumps: the ends of its phases."""
    T = float(inputs["T"])
    return (T, 2.0 * T, 3.0 * T)


SCENE = o.Scene(
    name="prescribed",
    outputs=(
        *o.SAMPLES,
        o.GAMMA,
        o.GAMMA_DOT,
        o.C,
        o.E,
        o.STATE,
        *o.PEAKS,
        o.RESIDUAL,
        o.STATUS,
    ),
    breakpoints=breakpoints,
)
#: Outputs of every prescribed-scene case (without c, e and the state).
CASE_FIELDS = (
    *o.MONITORED, *(p.name for p in o.PEAKS), o.RESIDUAL.name, "status", "gamma", "gamma_dot",
    "tau",
)  # fmt: skip


def forcing_params(inputs: Mapping) -> np.ndarray:
    """The kernels' parameter vector (``kernels.layout``): gamma0, T, delta."""
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T] = float(inputs["gamma0"]), float(inputs["T"])
    prm[layout.P_DELTA] = float(inputs["delta"])
    return prm


def add_speed_samples(out: dict, inputs: Mapping) -> dict:
    """The profile's gamma and gamma' at the stored samples ``out['tau']``, added to ``out``."""
    gamma, gamma_dot = np.empty(out["tau"].size), np.empty(out["tau"].size)
    speed_samples(out["tau"], float(inputs["gamma0"]), float(inputs["T"]), gamma, gamma_dot)
    out["gamma"], out["gamma_dot"] = gamma, gamma_dot
    return out
