"""The torque scene: a torque pulse of eq. (28) drives the hub, hub and rod from rest.

The hub's speed is an unknown: the rod drags on it through the coupling of the hub
equation, whose coefficient of gamma' is the constant J_eff (``docs/model.md``, "Torque
scene").
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels import layout
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import outputs as o


def breakpoints(inputs: Mapping) -> tuple[float, ...]:
    """Where the torque pulse ends."""
    return (float(inputs["T"]),)


SCENE = o.Scene(
    name="torque",
    outputs=(
        *o.SAMPLES,
        o.GAMMA,
        o.THETA,
        o.C,
        o.E,
        o.STATE,
        *o.PEAKS,
        o.RESIDUAL,
        o.STATUS,
    ),
    breakpoints=breakpoints,
)


def j_eff(model: rod.RodModel, eta_h: float, eta_1: float, delta: float) -> float:
    """eta_H + eta_1 + delta^2 (m_t - a^T M^-1 a): the constant coefficient of gamma'."""
    _, b = model.derived()
    return eta_h + eta_1 + delta**2 * (model.m_t - model.a @ b)


def hub_inertia(inputs: Mapping, model: rod.RodModel) -> float:
    """J_eff of the case's hub and rod (``j_eff``)."""
    delta = float(inputs["delta"])
    return j_eff(model, float(inputs["eta_h"]), float(inputs["eta_1"]), delta)


def forcing_params(inputs: Mapping, model: rod.RodModel) -> np.ndarray:
    """The kernels' parameter vector (``kernels.layout``): E0, T, delta, J_eff."""
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T] = float(inputs["E0"]), float(inputs["T"])
    prm[layout.P_DELTA] = float(inputs["delta"])
    prm[layout.P_JEFF] = hub_inertia(inputs, model)
    return prm
