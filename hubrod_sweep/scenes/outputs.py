"""Every output variable declared once: its dimensions, units, names and traits.

A scene lists the outputs its cases give (``prescribed.SCENE``, ``torque.SCENE``,
``modes.SCENE``); the Dataset takes their dimensions and metadata from here
(``output/dataset.py``), the worker its delta scaling, the kernels' probe rows the order
of the monitored ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

STATUS_DTYPE = np.dtype(np.int32)  # of the status codes and every other integer output
# Data type of every other output variable.
FLOAT_DTYPE = np.dtype(np.float64)

FULL, SUMMARY = "full", "summary"
BOTH = (FULL, SUMMARY)

# How the *_max summaries are taken (the modal method also looks between its long steps).
PEAK_DESCRIPTION = (
    "checked at every time step; method modal: the maximum of the cubic Hermite "
    "interpolant between steps (continuous peak)"
)


@dataclass(frozen=True)
class Output:
    """One output variable of a case.

    ``dims``: its dimensions after the sweep's (``tau``, ``mode_index``, ``mode`` ...);
    ``units``, ``long_name``, ``description``: its metadata in the Dataset; ``stores``: the
    ``[study] store`` modes that keep it (empty: never written to the file); ``monitored``:
    watched at every step for divergence, with a ``*_max`` summary (probe-row order);
    ``delta_scaled``: proportional to delta in the prescribed scene (every other output does
    not depend on delta there); ``integer``: stored as an integer (padding -1) rather than a
    float (padding NaN).
    """

    name: str
    dims: tuple[str, ...]
    units: str
    long_name: str
    description: str
    stores: tuple[str, ...] = BOTH
    monitored: bool = False
    delta_scaled: bool = False
    integer: bool = False

    @property
    def dtype(self) -> np.dtype:
        return STATUS_DTYPE if self.integer else FLOAT_DTYPE

    @property
    def fill(self) -> Any:
        """Value of unfilled (padding) entries: NaN, or -1 for integers."""
        return -1 if self.integer else np.nan


@dataclass(frozen=True)
class Scene:
    """A scene: its outputs and, for a time-stepped one, the forcing's breakpoints."""

    name: str
    outputs: tuple[Output, ...]
    time_stepped: bool = True
    breakpoints: Callable[[Mapping], tuple[float, ...]] = field(default=lambda inputs: ())

    def output(self, name: str) -> Output:
        return next(o for o in self.outputs if o.name == name)

    def stored(self, store: str) -> tuple[str, ...]:
        """Names of the outputs a study with ``[study] store = store`` keeps, in order."""
        return tuple(o.name for o in self.outputs if store in o.stores)

    @property
    def monitored(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs if o.monitored)

    @property
    def delta_scaled(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs if o.delta_scaled)


def _sample(name: str, long_name: str, description: str) -> Output:
    return Output(name, ("tau",), "1", long_name, description, (FULL,), True, True)


TIP_V = _sample(
    "tip_v",
    "radial tip deflection / L",
    "deflection of the rod tip away from the rotation axis (radial), rotating frame, over L",
)
TIP_W = _sample(
    "tip_w",
    "tangential tip deflection / L",
    "deflection of the rod tip normal to the rod axis in the plane of rotation, over L",
)
ROOT_MV = _sample(
    "root_mv",
    "bending moment at the clamp, radial direction, in units of EI/L",
    "sum_i c_i phi_i''(0)",
)
ROOT_MW = _sample(
    "root_mw",
    "bending moment at the clamp, tangential direction, in units of EI/L",
    "sum_i e_i phi_i''(0)",
)
SAMPLES = (TIP_V, TIP_W, ROOT_MV, ROOT_MW)
#: Monitored outputs, in the kernels' probe-row order; each has a ``*_max`` summary.
MONITORED = tuple(o.name for o in SAMPLES)
ROOT_MOMENT_MAX = Output(
    "root_moment_max", (), "1",
    "largest bending moment at the clamp over the run, both directions, in units of EI/L",
    "max |root_mv + i root_mw| = max sqrt(root_mv^2 + root_mw^2) (what the stress of the "
    "circular section follows); checked at every time step; method modal: the maximum of "
    "|p|^2 of the complex cubic Hermite interpolant between steps (continuous peak)",
    delta_scaled=True,
)  # fmt: skip
#: The ``*_max`` summaries, in the kernels' peak order: one per monitored output, then the
#: combined root moment.
PEAKS = (
    *(
        Output(f"{o.name}_max", (), "1", f"largest |{o.name}| over the run", PEAK_DESCRIPTION,
               delta_scaled=True)
        for o in SAMPLES
    ),
    ROOT_MOMENT_MAX,
)  # fmt: skip
PEAK_NAMES = tuple(p.name for p in PEAKS)
RESIDUAL = Output(
    "residual_amplitude", (), "1", "tip amplitude of the residual vibration / L",
    "largest |tip_v + i tip_w| the rod's free vibration reaches once the motion has ended "
    "(prescribed: hub at rest from 3T; torque: no torque from T; linear free vibration of the "
    "rod at rest, the hub's recoil included in the torque scene), from the state at t_end: the "
    "sum over modes of each mode's largest tip deflection (the supremum over time); NaN if "
    "t_end is before the end of the motion or the case failed (docs/model.md, \"Residual "
    "vibration\")",
    delta_scaled=True,
)  # fmt: skip
GAMMA = Output(
    "gamma", ("tau",), "1", "hub speed ratio", "hub angular speed in units of the time scale",
    (FULL,),
)  # fmt: skip
GAMMA_DOT = Output(
    "gamma_dot", ("tau",), "1", "hub angular acceleration ratio",
    "d gamma / d tau of the speed profile", (FULL,),
)  # fmt: skip
THETA = Output(
    "theta", ("tau",), "rad", "hub angle", "hub rotation angle from the start of the run", (FULL,)
)
C = Output(
    "c", ("tau", "mode_index"), "1", "radial modal coordinates",
    "c_i: v(xi) / L = sum_i c_i phi_i(xi)", (FULL,), delta_scaled=True,
)  # fmt: skip
E = Output(
    "e", ("tau", "mode_index"), "1", "tangential modal coordinates",
    "e_i: w(xi) / L = sum_i e_i phi_i(xi)", (FULL,), delta_scaled=True,
)  # fmt: skip
STATE = Output(
    "state", ("tau", "state_index"), "1", "the whole state y", "not written to the file",
    (), delta_scaled=True,
)  # fmt: skip
STATUS = Output(
    "status", (), "1", "outcome of the case",
    "0 = ran to t_end; other codes name what went wrong (flag_meanings)", integer=True,
)  # fmt: skip
#: Outputs tolerance mode adds to a case (its choice and its error estimate).
TOLERANCE_OUTPUTS = (
    Output(
        "N_chosen", (), "1", "number of modes per direction chosen by time.target_error",
        "the N this case ran with, chosen to meet the study's target_error at least cost",
        integer=True,
    ),
    Output(
        "dt_chosen", (), "1", "time step chosen by time.target_error (dimensionless time)",
        "the largest step this case ran with (save_dt over a whole number)",
    ),
    Output(
        "error_estimate", (), "1", "estimated relative tip error",
        "the engine's estimate of max |tip - tip_converged| / max |tip_converged| over the "
        "stored samples, tip = tip_v + i tip_w (space and time errors); NaN if the case "
        "failed",
    ),
    Output(
        "target_met", (), "1", "whether the case's estimated error meets time.target_error",
        "1: error_estimate <= target_error; 0: not (a case at its method's N cap, or one that "
        "failed); ds.where(ds.target_met == 1) keeps the cases whose estimate meets the "
        "target", integer=True,
    ),
)  # fmt: skip
