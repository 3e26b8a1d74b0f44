"""Every time integration method's facts, one record each: the only table of methods.

A record says what a method is for (its scenes), what it costs and where it stops (order,
step limit, the largest N tolerance mode gives it), which shortcuts it allows (batch
runs, the response linear in delta) and how tolerance mode probes it. Its code is the
module ``hubrod_sweep.methods.<module>``, which implements the interface of
``methods/__init__.py`` (``simulate``, ``check_step`` and, for a ``batch`` method,
``run_batch``; ``ladder`` for tolerance mode).

This module holds records only and imports nothing of the package, so that the study
vocabulary (the lowest layer) may name the methods from here. Every other module asks a
record for a trait (``registry.get(name).order``) instead of testing a method's name.
Adding a method is one module plus one ``register`` call.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class Cost:
    """Rough wall time of one case on one core [s], for chunk sizes and progress.

    case + steps * (step + mode_step * N) * max(1, (N / n_ref)^power)

    ``python``: of that, the seconds per case a ``batch`` method's chunk spends in Python
    (holding the GIL: set-up and packing around its one kernel call), which decides whether
    worker threads scale (``plan.chunks.python_share``); a method run case by case is
    taken as Python-bound throughout.
    """

    case: float
    step: float
    mode_step: float = 0.0
    n_ref: float = 4.0
    power: float = 0.0
    python: float = 0.0

    def seconds(self, steps: float, n: int) -> float:
        scale = max(1.0, (n / self.n_ref) ** self.power) if self.power else 1.0
        return self.case + steps * (self.step + self.mode_step * n) * scale


@dataclass(frozen=True)
class Probing:
    """How tolerance mode runs a method's probes (``tolerance/``).

    - ``n_time``: N at which the step is halved to measure the time error (the exponential
      method's time error grows with N where the hub is light: it halves at the highest first
      rung).
    - ``measured_order``: the order is measured from three halved steps where the hub-rod
      coupling is not weak (the exponential method's falls from 4 towards 2.5 there), not
      assumed.
    - ``coarse_probes``: the first rungs run on a coarser grid of samples (a run's cost is in
      its samples).
    - ``shared_rungs``: the first rungs may take a time probe's step (its runs cost about the
      same at any N).
    - ``batched_first_runs``: the time probes and the first rungs run side by side in one call,
      with a guess of the final N (the modal method's batch kernel takes runs of any N).
    - ``predict_span``: the next N may be aimed up to this factor beyond the N the error model
      alone asks for, where the guard will accept it too (a run's cost barely grows with N).
    - ``model_size``: N of the one rod model the runs are truncated from (0: ``n_cap``). The
      modal method builds only its first rungs' (up to N 5); its final runs build their own.
    """

    n_time: int = 2
    measured_order: bool = False
    coarse_probes: bool = False
    shared_rungs: bool = False
    batched_first_runs: bool = False
    predict_span: float = 1.0
    model_size: int = 0


@dataclass(frozen=True)
class Method:
    """One time integration method.

    - ``name``: the value of ``[time] method``; ``module``: its module under
      ``hubrod_sweep.methods`` (or a full dotted path); ``scenes``: the time-stepped scenes it
      integrates; ``summary``: what it is for, in one line (the README's method table).
    - ``order``: order p of its time error D dt^p; ``n_cap``: largest N tolerance mode runs it
      at (a case needing more is returned there).
    - ``step_limit``: "" if any step is stable; else what limits the step (checked before a
      run). ``worst_case_checkable``: that limit is monotone in the inputs, so one check of a
      grid's worst case covers every case.
    - ``delta_linear``: its prescribed-scene response is a linear map of the forcing, so
      exactly (to round-off) proportional to delta: a delta axis shares one solve.
    - ``batch``: a chunk of cases runs in one call of its ``run_batch``, in ``batch_module``
      (a module under ``hubrod_sweep.methods``; "" for ``module`` itself).
    - ``default_for``: the scenes whose tolerance mode uses it unless a study names a method.
    - ``ladder``: module under ``hubrod_sweep.methods`` of its fast runs for tolerance mode (a
      ``Ladder`` class), or "" (runs through ``simulate``).
    """

    name: str
    module: str
    scenes: tuple[str, ...]
    order: float
    n_cap: int
    summary: str
    cost: Cost
    step_limit: str = ""
    worst_case_checkable: bool = False
    delta_linear: bool = False
    batch: bool = False
    batch_module: str = ""
    default_for: tuple[str, ...] = ()
    probing: Probing = Probing()
    ladder: str = ""

    def code(self) -> ModuleType:
        """The module that implements the method (imported on first use)."""
        path = self.module if "." in self.module else f"hubrod_sweep.methods.{self.module}"
        return importlib.import_module(path)

    def batch_code(self) -> ModuleType:
        """The module of the method's ``run_batch`` (``batch_module``, else ``code()``)."""
        if not self.batch_module:
            return self.code()
        return importlib.import_module(f"hubrod_sweep.methods.{self.batch_module}")

    def ladder_code(self) -> ModuleType:
        """The module of the method's fast runs for tolerance mode (``ladder``)."""
        return importlib.import_module(f"hubrod_sweep.methods.{self.ladder}")

    def cost_seconds(self, t_end: float, dt: float, save_dt: float, n: int) -> float:
        """Rough wall time of one case on one core [s] (steps land on every sample)."""
        return self.cost.seconds(t_end / min(dt, save_dt), n)


_METHODS: dict[str, Method] = {}
#: The method of a case whose inputs name none (the study file's default, ``[time] method``).
DEFAULT = "rk4"


def register(method: Method) -> Method:
    """Add (or replace) a method's record; returns it."""
    _METHODS[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a method's record (tests that register one of their own)."""
    _METHODS.pop(name, None)


def get(name: str) -> Method:
    """The record of method ``name``; KeyError if there is none."""
    return _METHODS[name]


def names() -> tuple[str, ...]:
    """Every method's name, in registration order."""
    return tuple(_METHODS)


def for_scene(scene: str) -> tuple[str, ...]:
    """The methods that integrate ``scene``."""
    return tuple(m.name for m in _METHODS.values() if scene in m.scenes)


def default_for(scene: str) -> str | None:
    """The method tolerance mode uses in ``scene`` unless a study names one."""
    return next((m.name for m in _METHODS.values() if scene in m.default_for), None)


register(
    Method(
        name="rk4",
        module="rk4",
        scenes=("prescribed", "torque"),
        order=4,
        n_cap=64,
        summary="classical Runge-Kutta in the rod's modal coordinates; general reference",
        step_limit="RK4's stability limit: dt (omega_max + max |gamma|) <= 2.8",
        worst_case_checkable=True,
        delta_linear=True,
        cost=Cost(case=5e-4, step=2.5e-7, power=2.0),
    )
)
register(
    Method(
        name="newmark",
        module="newmark",
        scenes=("prescribed", "torque"),
        order=2,
        n_cap=64,
        summary="implicit trapezoidal Newmark with Newton iterations; any step is stable",
        cost=Cost(case=5e-4, step=1.5 * 2.5e-7, power=2.0),
    )
)
register(
    Method(
        name="modal",
        module="modal",
        scenes=("prescribed",),
        order=6,
        n_cap=128,
        summary="exact propagation of the fixed-axes oscillators, forcing by a sixth-order "
        "rule; whole chunks per kernel call",
        delta_linear=True,
        batch=True,
        default_for=("prescribed",),
        cost=Cost(case=1e-5, step=3e-8, mode_step=8e-9, python=4e-6),
        probing=Probing(coarse_probes=True, batched_first_runs=True, model_size=5),
        ladder="modal_ladder",
    )
)
register(
    Method(
        name="exponential",
        module="exponential",
        scenes=("torque",),
        order=4,
        n_cap=96,
        summary="Krogstad's exponential RK4 in fixed axes; no step limit from the rod's modes",
        step_limit="the hub-rod coupling: the step's map linearised at rest must not grow",
        batch=True,
        batch_module="exponential_batch",
        default_for=("torque",),
        cost=Cost(case=3e-5, step=2.5e-7, mode_step=1.5e-8, python=3e-5),
        probing=Probing(
            n_time=5,
            measured_order=True,
            coarse_probes=True,
            shared_rungs=True,
            predict_span=2.0,
            model_size=32,
        ),
        ladder="exponential_ladder",
    )
)
