"""Tolerance mode's run cache: the (N, dt) runs of one case, each made once and reused.

A run is *final* (on the study's sample grid: its outputs can be returned) or a rung on the
ladder's coarser grid (every ``stride``-th stored sample, where the method's record says
``coarse_probes``: its cost is in its samples). Runs go through the method's interface
(``methods.simulate``), or through its fast runs where the record names a ``ladder`` module
(the same kernels on the same inputs, bit for bit, without a study case's set-up). The rod
models are truncated from one built model: the modes of N are the first N of any larger set.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.methods import case as methods
from hubrod_sweep.methods import registry
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import common

# Steps per sample spacing at most (a guard against absurd time estimates).
MAX_SUBSTEPS = 1 << 16
# Samples the ladder's coarser grid has, about (where the record says ``coarse_probes``).
PROBE_SAMPLES = 150
# Statuses after which a run's numbers cannot be compared (non-finite, diverged, Newton).
FAILED = (status_codes.NONFINITE, status_codes.DIVERGED, status_codes.NEWTON_FAILED)


@dataclass(frozen=True)
class Run:
    """One run of a case: its N, dt, sample spacing and outputs.

    ``tip`` is tip_v + i tip_w on the ladder's samples; ``final`` marks a run on the
    study's grid; ``returnable`` is False for a rung that kept its tips and status only.
    """

    n: int
    dt: float
    save_dt: float
    out: dict
    tip: np.ndarray
    final: bool
    returnable: bool = True

    @property
    def failed(self) -> bool:
        """Whether the run ended in a status whose numbers cannot be compared."""
        return self.out["status"] in FAILED


class TruncatedModels:
    """Rod models of one case by N, truncated from one built model (bit-identical)."""

    def __init__(self, inputs: Mapping, size: int) -> None:
        self.inputs = inputs
        self.size = size  # N of the model built (one build costs about what N = 4 does)
        self.kind = inputs.get("model", "galerkin")
        self.big: rod.RodModel | None = None
        self.cache: dict[int, rod.RodModel] = {}

    def get(self, n: int) -> rod.RodModel:
        """The case's rod model with N = n modes."""
        if n not in self.cache:
            if self.kind != "galerkin":
                self.cache[n] = common.build_model({**self.inputs, "N": n})
            else:
                if self.big is None or self.big.n < n:
                    self.big = common.build_model({**self.inputs, "N": max(n, self.size)})
                b = self.big
                self.cache[n] = rod.RodModel(
                    M=b.M[:n, :n].copy(),
                    K0=b.K0[:n, :n].copy(),
                    a=b.a[:n].copy(),
                    m_t=b.m_t,
                    tip=b.tip[:n].copy(),
                    root_moment=b.root_moment[:n].copy(),
                )
        return self.cache[n]


class RunCache:
    """The runs of one case with one method: made on request, kept, reused.

    Also what the method's fast runs (``methods/*_ladder.py``, class ``Ladder``) read of
    the case: ``scene``, ``inputs``, ``models``, ``case()``, the grids (``save_dt``,
    ``n_save``, ``stride``, ``rows``) and the factories ``new_run``, ``as_run``.
    """

    def __init__(self, scene: str, inputs: Mapping, method: registry.Method) -> None:
        self.scene = scene
        self.inputs = dict(inputs)
        self.method = method
        self.models = TruncatedModels(self.inputs, method.probing.model_size or method.n_cap)
        self.save_dt = float(inputs["save_dt"])
        t_end = float(inputs["t_end"])
        self.n_save = common.n_samples(t_end, self.save_dt)  # the study's samples
        coarse = method.probing.coarse_probes
        self.stride = max(1, self.n_save // PROBE_SAMPLES) if coarse else 1
        # the ladder's samples, as rows of the study's
        self.rows = np.arange(common.n_samples(t_end, self.stride * self.save_dt)) * self.stride
        self.runs: list[Run] = []  # in the order made (only ever added to)
        self._stable: dict[tuple[int, float], int] = {}  # (N, spacing) -> stable substeps
        self._ladder: tuple[int, list[Run]] = (-1, [])  # (runs made, ladder) when last built
        self._fast = method.ladder_code().Ladder(self) if method.ladder else None

    def case(self, n: int, dt: float, spacing: float) -> dict:
        """The inputs of one run: the case's, with N, dt, save_dt and the method set."""
        return {
            **self.inputs,
            "N": n,
            "dt": dt,
            "save_dt": spacing,
            "integrator": self.method.name,
            "substep": False,
            "target_error": None,
        }

    def run(self, n: int, dt: float, final: bool) -> Run:
        """The run at N = n, step dt, on the study's (final) or the ladder's grid."""
        final = final or self.stride == 1
        spacing = self.save_dt if final else self.stride * self.save_dt
        for r in self.runs:  # (a rung may reuse a final run, not the other way round)
            if r.n == n and r.dt == dt and r.save_dt == spacing and (r.returnable or not final):
                return r
        run = self._fast.run(n, dt, spacing, final) if self._fast is not None else None
        if run is None:
            out = methods.simulate(self.scene, self.case(n, dt, spacing), model=self.models.get(n))
            run = self.as_run(n, dt, spacing, out, final)
        self.runs.append(run)
        return run

    def run_probes(
        self, probes: list[tuple[int, float]], final: tuple[int, float] | None = None
    ) -> list[Run]:
        """Rungs at several (N, dt) on the ladder's grid, and ``final`` on the study's.

        In one call where the method's fast runs take them side by side (the record's
        ``batched_first_runs``), else one by one; ``final``'s run comes last.
        """
        if self._fast is not None and hasattr(self._fast, "run_probes"):
            runs = self._fast.run_probes(probes, final)
            self.runs.extend(runs)
            return runs
        runs = [self.run(n, dt, final=False) for n, dt in probes]
        if final is not None:
            runs.append(self.run(*final, final=True))
        return runs

    def ladder(self) -> list[Run]:
        """One run per N, by increasing N: the final one if any, else the finest step."""
        if self._ladder[0] != len(self.runs):
            best: dict[int, Run] = {}
            for r in self.runs:
                old = best.get(r.n)
                if old is None or (r.final, -r.dt) > (old.final, -old.dt):
                    best[r.n] = r
            self._ladder = (len(self.runs), [best[n] for n in sorted(best)])
        return self._ladder[1]

    def finals(self) -> list[Run]:
        """The runs that can be returned as the case's answer, in the order made."""
        return [r for r in self.runs if r.final and r.returnable]

    def coupling_bound(self) -> float:
        """The bound on the rod's inertia against the hub's where the method's step and
        order depend on it (inf elsewhere)."""
        if self._fast is not None and hasattr(self._fast, "coupling_bound"):
            return self._fast.coupling_bound()
        return math.inf

    def allows(self, n: int, dt: float, final: bool) -> bool:
        """Whether the method's step check lets a run at N = n, step dt through: a run
        the choice proposes must be one the method accepts."""
        if not self.method.step_limit:
            return True
        spacing = self.save_dt if final or self.stride == 1 else self.stride * self.save_dt
        if self._fast is not None and hasattr(self._fast, "allows"):
            return self._fast.allows(n, spacing, dt)
        case = {**self.case(n, dt, spacing), "integrator": self.method.name}
        try:
            self.method.code().check_step(self.scene, case, self.models.get(n))
        except StabilityError:
            return False
        return True

    def stable_substeps(self, n: int, spacing: float) -> int:
        """Smallest m for which dt = spacing / m is within the method's step limit."""
        if not self.method.step_limit:
            return 1
        if (n, spacing) not in self._stable:
            if self._fast is not None and hasattr(self._fast, "stable_substeps"):
                m = self._fast.stable_substeps(n, spacing, MAX_SUBSTEPS)
            else:
                case = {**self.inputs, "N": n, "substep": False}
                code = self.method.code()
                m = code.stable_substeps(
                    self.scene, case, self.models.get(n), spacing, MAX_SUBSTEPS
                )
            self._stable[n, spacing] = m
        return self._stable[n, spacing]

    @staticmethod
    def new_run(n, dt, spacing, out, tip, final, returnable=True) -> Run:
        """A Run, not yet kept (the factory of the methods' fast runs)."""
        return Run(
            n=n, dt=dt, save_dt=spacing, out=out, tip=tip, final=final, returnable=returnable
        )

    def as_run(self, n: int, dt: float, spacing: float, out: dict, final: bool) -> Run:
        """A run's outputs as a Run with its tips on the ladder's samples, not yet kept."""
        tip = np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])
        if final and self.stride > 1:
            tip = tip[self.rows]
        return Run(n=n, dt=dt, save_dt=spacing, out=out, tip=tip, final=final)
