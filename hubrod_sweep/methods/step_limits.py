"""RK4's stability limit and the error a step beyond a method's limit raises.

The rotating-frame system's fastest rate is omega_max + max|gamma| (``docs/model.md``,
"Steady rotation"); RK4 is stable while dt times it stays within RK4_STABILITY. The rk4
method checks a case's step with ``rk4_step`` before it runs, and so do the plan's check
of a grid (``plan.checks.preflight``) and tolerance mode's step choice.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.model import rod
from hubrod_sweep.scenes.torque import j_eff as torque_j_eff

# RK4's stability interval on the imaginary axis is |h lambda| <= 2 sqrt(2); keep a margin.
RK4_STABILITY = 2.8
# With time.substep = true, steps are shortened to this fraction of the stability limit.
SUBSTEP_SAFETY = 0.9


class StabilityError(ValueError):
    """A case whose time step is beyond the method's stability limit (an input error).

    Attributes ``key``, ``value``, ``problem`` name the offending input, as ConfigError does.
    """

    def __init__(self, key: str, value: float, problem: str) -> None:
        super().__init__(f"{key} = {value!r}: {problem}")
        self.key, self.value, self.problem = key, value, problem


def largest_frequency(model: rod.RodModel) -> float:
    """omega_max, the largest rest frequency of (K0, M) (negative omega^2 counts as zero).

    From ``dense_modes.modal_decoupling``, the kernel whose basis RK4 runs in: on N = 4
    scipy's eigh spends more time checking its arguments than solving.
    """
    return omega_max_of(modal_decoupling(model.M, model.K0, model.a)[0])


def omega_max_of(w2: np.ndarray) -> float:
    """sqrt of the largest of the eigenvalues omega_k^2 (a negative one counts as zero)."""
    return float(np.sqrt(max(float(w2.max()), 0.0)))


def fastest_rate(
    scene: str, inputs: Mapping, model: rod.RodModel, omega_max: float | None = None
) -> float:
    """Largest |eigenvalue| of the linearised rotating-frame system over the run.

    The rotating-frame frequencies are omega_k +- gamma (``docs/model.md``), so the fastest is
    omega_max + max|gamma|; for the torque scene max|gamma| is bounded by the torque's largest
    impulse |E0| T / pi over the constant part J_eff of the hub's inertia. ``omega_max`` is
    the model's largest rest frequency if the caller has it (else it is solved for).
    """
    if omega_max is None:
        omega_max = largest_frequency(model)
    if scene == "prescribed":
        return omega_max + abs(float(inputs["gamma0"]))
    j_eff = torque_j_eff(
        model, float(inputs["eta_h"]), float(inputs["eta_1"]), float(inputs["delta"])
    )
    return omega_max + abs(float(inputs["E0"])) * float(inputs["T"]) / (np.pi * j_eff)


def rk4_step(
    scene: str, inputs: Mapping, model: rod.RodModel, omega_max: float | None = None
) -> float:
    """The largest step RK4 may take: dt, checked against its stability limit (``omega_max``
    as in ``fastest_rate``). Raises StabilityError if dt is beyond it and ``substep`` is not set.
    """
    dt = float(inputs["dt"])
    rate = fastest_rate(scene, inputs, model, omega_max)
    stable = RK4_STABILITY / rate
    if dt <= stable:
        return dt
    if inputs.get("substep", False):
        return SUBSTEP_SAFETY * stable
    problem = (
        f"beyond RK4's stability limit for N = {model.n} (fastest rate {rate:.6g}, "
        f"dt * rate = {dt * rate:.3g} > {RK4_STABILITY}); the largest stable dt is "
        f"{stable:.6g}. Use a smaller dt, method = 'newmark', or time.substep = true"
    )
    raise StabilityError("time.dt", dt, problem)
