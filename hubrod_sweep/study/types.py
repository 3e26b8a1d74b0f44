"""A validated study as frozen dataclasses, one per table of the study file.

``load.load_study`` builds them from a TOML file (or a dict) and checks every value;
this module only holds them (the keys and their meaning are in ``docs/study-file.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hubrod_sweep.methods import registry
from hubrod_sweep.study.sample import Sample


@dataclass(frozen=True)
class StudyInfo:
    """The ``[study]`` table: name, scene, output path, model, storage mode and shortcuts."""

    name: str
    scene: str
    output: str | None = None
    model: str = "galerkin"
    store: str = "full"
    # use the grid's exact structure (response linear in delta, modes from one eigen-solve,
    # shared speed profile); false computes every case directly (for checking)
    shortcuts: bool = True


@dataclass(frozen=True)
class System:
    """Dimensionless system inputs; ``physical`` and ``time_scale`` [1/s] if given in SI."""

    alpha: float = 0.0
    beta: float = 1.0
    delta: float = 0.0
    eta_h: float = 1.0
    eta_1: float = 0.0
    N: int = 4
    physical: tuple[tuple[str, float], ...] | None = None
    time_scale: float | None = None


@dataclass(frozen=True)
class Motion:
    """Prescribed speed profile of eq. (27): steady speed ratio and phase duration."""

    gamma0: float = 0.2
    T: float = 15.0


@dataclass(frozen=True)
class Torque:
    """Applied hub torque of eq. (28): amplitude and phase duration."""

    E0: float = 1.0
    T: float = 40.0


@dataclass(frozen=True)
class Modes:
    """Modes scene: steady speed ratio and how many frequencies to report."""

    gamma: float = 0.0
    count: int = 4


@dataclass(frozen=True)
class Time:
    """Time integration: end time, step, method and spacing of stored samples."""

    t_end: float = 60.0
    dt: float = 0.01
    integrator: str = registry.DEFAULT
    save_dt: float = 0.05
    substep: bool = False  # take smaller steps when dt is beyond RK4's stability limit
    # target relative tip error: N and dt are then chosen per case (hubrod_sweep/tolerance)
    target_error: float | None = None


@dataclass(frozen=True)
class Study:
    """A validated study: the inputs, the sweep axes ``(name, values)``, the text and source."""

    info: StudyInfo
    system: System
    motion: Motion
    torque: Torque
    modes: Modes
    time: Time
    sweep: tuple[tuple[str, tuple], ...]
    text: str
    source: str
    # (bare name, dotted key) of every input given explicitly: in the file, swept or
    # overridden (time.target_error refuses an explicit N or dt)
    given: tuple[tuple[str, str], ...] = ()
    # the [sample] table: one axis "case" of sampled points, before the sweep axes
    sample: Sample | None = None

    @property
    def n_cases(self) -> int:
        """Number of cases: the sample's points times the sweep grid's (1 without either)."""
        points = self.sample.n_cases if self.sample is not None else 1
        return points * math.prod(len(values) for _, values in self.sweep)
