"""Tolerance mode's runs: the (N, dt) runs one case's choice makes, kept and reused.

``RunLadder`` holds a case's inputs and every run made for it (``Run``): a run on the
study's sample grid (*final*: its outputs can be returned) or on the ladder's coarser grid
(every ``stride``-th sample, for a method whose record says ``coarse_probes``); the rod
models, truncated from one built model (``TruncatedModels``: the modes of N are the first
N of any larger set, bit for bit); and each (N, spacing)'s smallest stable sub-step count.

A run goes through the method's interface (``methods.simulate``), or through its fast
runs where its record names a ``ladder`` module (``methods/modal_ladder.py``,
``methods/exponential_ladder.py``): the same kernels on the same inputs, bit for bit,
without the per-case set-up a study's case pays. ``controller`` adds the error estimates
and the choice on top.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.methods import case as methods
from hubrod_sweep.methods import registry
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes

# Steps per sample spacing are capped here (a guard against absurd time estimates).
MAX_SUBSTEPS = 1 << 16


@dataclass(frozen=True)
class Run:
    """One run made while choosing: its N, dt, sample spacing and outputs.

    ``tip`` is tip_v + i tip_w on the ladder's samples (every ``stride``-th stored sample
    of a run on the study's grid); ``final`` marks a run on the study's grid.
    """

    n: int
    dt: float
    save_dt: float
    out: dict
    tip: np.ndarray
    final: bool
    returnable: bool = True  # False for a probe run (``run_probes``: tips and status only)


class TruncatedModels:
    """Rod models of one case by N, truncated from one built model (bit-identical)."""

    def __init__(self, inputs: Mapping, size: int) -> None:
        self.inputs = inputs
        self.size = size  # N of the one model built (the others are truncated from it)
        self.kind = inputs.get("model", "galerkin")
        self.big: modal.RodModel | None = None
        self.cache: dict[int, modal.RodModel] = {}

    def get(self, n: int) -> modal.RodModel:
        if n not in self.cache:
            if self.kind != "galerkin":
                self.cache[n] = scenes.build_model({**self.inputs, "N": n})
            else:
                if self.big is None or self.big.n < n:
                    # one build at the largest N costs about what one at N = 4 does
                    self.big = scenes.build_model({**self.inputs, "N": max(n, self.size)})
                b = self.big
                self.cache[n] = modal.RodModel(
                    M=b.M[:n, :n].copy(),
                    K0=b.K0[:n, :n].copy(),
                    a=b.a[:n].copy(),
                    m_t=b.m_t,
                    tip=b.tip[:n].copy(),
                    root_moment=b.root_moment[:n].copy(),
                )
        return self.cache[n]


class RunLadder:
    """A case's runs: its inputs, the runs made so far, their models and stable steps.

    Parameters
    ----------
    scene : str
        ``prescribed`` or ``torque``.
    inputs : Mapping
        The case's inputs.
    method : registry.Method
        The method every run uses.
    model_size : int
        N of the one rod model built (the others are truncated from it).
    probe_samples : int
        About how many samples the first rungs store where the record says
        ``coarse_probes``.
    """

    def __init__(
        self,
        scene: str,
        inputs: Mapping,
        method: registry.Method,
        model_size: int,
        probe_samples: int,
    ) -> None:
        self.scene = scene
        self.inputs = dict(inputs)
        self.info = method
        self.code = method.code()
        self.models = TruncatedModels(self.inputs, model_size)
        self.save_dt = float(inputs["save_dt"])
        t_end = float(inputs["t_end"])
        self.n_save = scenes.n_samples(t_end, self.save_dt)  # the study's samples
        # where a run's cost is in its samples (steps of any size are stable) the first
        # rungs store every k-th one, a step per sample or so
        coarse = method.probing.coarse_probes
        self.stride = max(1, self.n_save // probe_samples) if coarse else 1
        # the ladder's samples as rows of the study's samples
        self.rows = np.arange(scenes.n_samples(t_end, self.stride * self.save_dt)) * self.stride
        self.runs: list[Run] = []
        self.stable: dict[tuple[int, float], int] = {}  # (N, spacing) -> stable substeps
        self.fast = method.ladder_code().Ladder(self) if method.ladder else None

    def case(self, n: int, dt: float, spacing: float) -> dict:
        """The inputs of one run: the case's, with N, dt, save_dt and the method set."""
        return {
            **self.inputs,
            "N": n,
            "dt": dt,
            "save_dt": spacing,
            "method": self.info.name,
            "substep": False,
            "tolerance": None,
        }

    def run(self, n: int, dt: float, final: bool) -> Run:
        """Run the case at N = n, step dt, on the study's (final) or the ladder's grid."""
        final = final or self.stride == 1
        spacing = self.save_dt if final else self.stride * self.save_dt
        for r in self.runs:  # a run already made is reused (tips only will do for a rung)
            if r.n == n and r.dt == dt and r.save_dt == spacing and (r.returnable or not final):
                return r
        if self.fast is not None:
            run = self.fast.run(n, dt, spacing, final)
            if run is not None:
                return run
        case = self.case(n, dt, spacing)
        out = methods.simulate(self.scene, case, model=self.models.get(n))
        return self.keep(n, dt, spacing, out, final)

    @staticmethod
    def new_run(n, dt, spacing, out, tip, final, returnable=True) -> Run:
        """A Run (not yet added to the runs): for the methods' fast runs."""
        return Run(
            n=n, dt=dt, save_dt=spacing, out=out, tip=tip, final=final, returnable=returnable
        )

    def keep(self, n: int, dt: float, spacing: float, out: dict, final: bool) -> Run:
        """A run's outputs as a Run (tips on the ladder's samples), added to the runs."""
        tip = np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])
        if final and self.stride > 1:
            tip = tip[self.rows]
        run = Run(n=n, dt=dt, save_dt=spacing, out=out, tip=tip, final=final)
        self.runs.append(run)
        return run

    def run_probes(
        self, probes: list[tuple[int, float]], final: tuple[int, float] | None = None
    ) -> list[Run]:
        """Runs at several (N, dt) on the ladder's grid, and ``final`` on the study's.

        In one call where the method's fast runs take them side by side (the record's
        ``batched_first_runs``); else one by one.
        """
        if self.fast is not None and hasattr(self.fast, "run_probes"):
            return self.fast.run_probes(probes, final)
        runs = [self.run(n, dt, final=False) for n, dt in probes]
        if final is not None:
            runs.append(self.run(*final, final=True))
        return runs

    def coupling_bound(self) -> float:
        """The hub-rod coupling's bound on the rod's inertia against the hub's, where the
        method's step depends on it (inf elsewhere)."""
        if self.fast is not None and hasattr(self.fast, "coupling_bound"):
            return self.fast.coupling_bound()
        return math.inf

    def stable_substeps(self, n: int, spacing: float) -> int:
        """Smallest m for which dt = spacing / m is within the method's step limit."""
        if not self.info.step_limit:
            return 1
        if (n, spacing) not in self.stable:
            if self.fast is not None and hasattr(self.fast, "stable_substeps"):
                m = self.fast.stable_substeps(n, spacing, MAX_SUBSTEPS)
            else:
                case = {**self.inputs, "N": n, "substep": False}
                model = self.models.get(n)
                m = self.code.stable_substeps(self.scene, case, model, spacing, MAX_SUBSTEPS)
            self.stable[n, spacing] = m
        return self.stable[n, spacing]
