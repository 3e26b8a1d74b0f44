"""Tolerance mode's runs: the (N, dt) runs one case's choice makes, kept and reused.

``RunLadder`` holds a case's inputs and every run made for it (``Run``): a run on the
study's sample grid (*final*: its outputs can be returned) or on the ladder's coarser grid
(the modal method's first rungs, every ``stride``-th sample, run side by side in one batch
call by ``run_probes``); the rod models of the stepped methods, truncated from one built
model (``TruncatedModels``: the modes of N are the first N of any larger set, bit for bit);
and each (N, spacing)'s smallest stable RK4 sub-step count. ``tolerance._Chooser`` adds the
error estimates and the choice on top.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.methods import exponential as torque_exponential
from hubrod_sweep.methods import modal as fixed_axes
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes

# Methods whose first rungs run on a coarser grid of samples (every stride-th one).
COARSE_PROBES = ("modal", "exponential")
# Steps per sample spacing are capped here (a guard against absurd time estimates).
MAX_SUBSTEPS = 1 << 16
# Outputs kept of the first rungs run together (``RunLadder.run_probes``).
PROBE_FIELDS = ("tip_v", "tip_w", "status")
# Inputs of a probe run besides N, dt and save_dt (a Galerkin rod, the speed profile).
PROBE_INPUTS = ("alpha", "beta", "delta", "gamma0", "T", "t_end")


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


def n_samples(t_end: float, save_dt: float) -> int:
    """Number of stored samples k save_dt in [0, t_end] (as ``scenes.time_grid``)."""
    return int(np.floor(t_end / save_dt + 1e-9)) + 1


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
    method : str
        The method every run uses.
    model_size : int
        N of the one rod model built for the stepped methods (the others are truncated).
    probe_samples : int
        About how many samples the modal method's first rungs store.
    """

    def __init__(
        self, scene: str, inputs: Mapping, method: str, model_size: int, probe_samples: int
    ) -> None:
        self.scene = scene
        self.inputs = dict(inputs)
        self.method = method
        self.models = TruncatedModels(self.inputs, model_size)
        self.save_dt = float(inputs["save_dt"])
        t_end = float(inputs["t_end"])
        self.n_save = n_samples(t_end, self.save_dt)  # the study's samples
        # the modal and exponential methods' cost is in their samples (steps of any size
        # are stable): their first rungs store every k-th one, a step per sample or so
        coarse = method in COARSE_PROBES
        self.stride = max(1, self.n_save // probe_samples) if coarse else 1
        # the ladder's samples as rows of the study's samples
        self.rows = np.arange(n_samples(t_end, self.stride * self.save_dt)) * self.stride
        self.runs: list[Run] = []
        self.stable: dict[tuple[int, float], int] = {}  # (N, spacing) -> stable substeps
        self.prepared: dict[int, torque_exponential.Prepared] = {}  # exponential, by N
        self.grids: dict[tuple[float, float], scenes.TimeGrid] = {}  # (spacing, dt) -> grid
        self.any_n: dict[float, bool] = {}  # dt -> whether every N's step check passes
        self._coupling: float | None = None  # (``coupling_bound``, once computed)

    def case(self, n: int, dt: float, spacing: float) -> dict:
        """The inputs of one run: the case's, with N, dt, save_dt and the method set."""
        return {
            **self.inputs,
            "N": n,
            "dt": dt,
            "save_dt": spacing,
            "method": self.method,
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
        if not final and self.method == "modal":  # a rung on the ladder's grid: tips only
            return self.run_probes([(n, dt)])[0]
        if not final and self.method == "exponential":
            return self._exponential_probe(n, dt, spacing)
        if self.method == "modal" and self.models.kind == "galerkin":
            # straight to the kernel, as the first rungs (bit for bit what a study with
            # this N and dt computes: the same kernels on the same inputs)
            out = self._solve_galerkin([(n, dt, spacing)], scenes.CASE_FIELDS, np.array([True]))
            run = self._final_run((n, dt), out, 0)
            self.runs.append(run)
            return run
        if self.method == "exponential" and self.models.kind == "galerkin":
            # straight to the kernel with the rod prepared for the rungs (bit for bit what
            # a study with this N and dt computes: the same preparation and kernel)
            prep, grid = self._exponential_grid(n, spacing, dt)
            out = torque_exponential.run_outputs(prep, grid, dt)
            return self._keep(n, dt, spacing, out, final)
        case = self.case(n, dt, spacing)
        if self.scene == "prescribed":
            # the modal method builds its own bases (no model: bit for bit what a study
            # with this N and dt computes); the stepped methods share the truncated models
            model = None if self.method == "modal" else self.models.get(n)
            out = scenes.simulate_prescribed(case, model=model)
        else:
            out = scenes.simulate_torque(case, model=self.models.get(n))
        return self._keep(n, dt, spacing, out, final)

    def _keep(self, n: int, dt: float, spacing: float, out: dict, final: bool) -> Run:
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
        """Runs of the prescribed scene at several (N, dt) on the ladder's grid, in one call.

        The modal method's batch kernel (``fixed_axes.run_batch``) takes cases of any N and
        sample grid side by side, so the first rungs cost one call, not one each. Only their
        tips and statuses are kept (not returnable). ``final`` (N, dt), if given, is run in
        the same call on the study's grid, watched, with every output (returnable, last in
        the list): bit for bit what ``scenes.simulate`` gives for it alone.
        """
        spacing = self.stride * self.save_dt
        runs_of = [(n, dt, spacing) for n, dt in probes]
        if final is not None:
            runs_of.append((*final, self.save_dt))
        watch = np.arange(len(runs_of)) == len(probes)  # only the final is watched
        fields = scenes.CASE_FIELDS if final is not None else PROBE_FIELDS
        if self.models.kind == "galerkin":
            out = self._solve_galerkin(runs_of, fields, watch)
        else:  # (Liu's model: one mode, run through the general batch entry)
            k = len(runs_of)
            cases = {name: np.full(k, self.inputs[name]) for name in PROBE_INPUTS}
            cases["model"] = np.full(k, self.models.kind)
            for j, name in enumerate(("N", "dt", "save_dt")):
                cases[name] = np.array([r[j] for r in runs_of])
            out = fixed_axes.run_batch(cases, fields, monitor=watch)
        own = self.rows.size  # the ladder's samples
        k = len(probes)
        tips = out["tip_v"][:k, :own] + 1j * out["tip_w"][:k, :own]
        status = out["status"].tolist()
        runs = [
            Run(
                n=n,
                dt=dt,
                save_dt=spacing,
                out={"status": status[i]},
                tip=tips[i],
                final=False,
                returnable=False,
            )
            for i, (n, dt) in enumerate(probes)
        ]
        if final is not None:
            runs.append(self._final_run(final, out, len(probes)))
        self.runs.extend(runs)
        return runs

    def _solve_galerkin(self, runs_of: list[tuple[int, float, float]], fields, watch) -> dict:
        """Runs (N, dt, spacing) of the case's Galerkin rod in one batch call.

        The distinct N and the distinct (dt, spacing) are known here, so the runs go
        straight to ``fixed_axes.solve_galerkin`` (one kernel call), without the general
        entry's grouping of the cases.
        """
        ns = sorted({r[0] for r in runs_of})
        grids = sorted({r[1:] for r in runs_of})
        inputs = self.inputs
        profile = (float(inputs["gamma0"]), float(inputs["T"]), float(inputs["t_end"]))
        return fixed_axes.solve_galerkin(
            float(inputs["alpha"]),
            float(inputs["beta"]),
            np.array(ns),
            np.array([ns.index(r[0]) for r in runs_of]),
            np.array([(*profile, spacing, dt) for dt, spacing in grids]),
            np.array([grids.index(r[1:]) for r in runs_of]),
            float(inputs["delta"]),
            fields,
            monitor=watch,
        )

    def _exponential_probe(self, n: int, dt: float, spacing: float) -> Run:
        """A rung of the exponential method on the ladder's grid, straight to the kernel.

        Its tips and status only (not returnable); the rod's kernel inputs are prepared
        once per N (``torque_exponential.prepare``), and the step is checked as a study's.
        """
        prep, grid = self._exponential_grid(n, spacing, dt)
        samples, _, status = torque_exponential.solve(prep, grid, dt)
        tip = samples[:, 0] + 1j * samples[:, 1]
        run = Run(
            n=n, dt=dt, save_dt=spacing, out={"status": status}, tip=tip, final=False,
            returnable=False,
        )  # fmt: skip
        self.runs.append(run)
        return run

    def _exponential_grid(self, n: int, spacing: float, dt: float):
        """The exponential method's prepared rod of N = n and checked time grid of a run
        (raises ``scenes.StabilityError``); both are made once and reused."""
        if n not in self.prepared:
            self.prepared[n] = torque_exponential.prepare(self.inputs, self.models.get(n))
        t_end = float(self.inputs["t_end"])
        if (spacing, dt) not in self.grids:
            self.grids[spacing, dt] = scenes.time_grid(
                t_end, spacing, dt, (float(self.inputs["T"]),)
            )
        prep = self.prepared[n]
        grid = self.grids[spacing, dt]
        if not self._stable_at_any_n(dt):
            torque_exponential.checked_grid(prep, t_end, spacing, dt, grid)
        return prep, grid

    def _stable_at_any_n(self, dt: float) -> bool:
        """``torque_exponential.stable_at_any_n`` for a run of this case with step dt."""
        if dt not in self.any_n:
            self.any_n[dt] = self._bound_clears(dt)
        return self.any_n[dt]

    def _bound_clears(self, dt: float) -> bool:
        bound = self.coupling_bound()
        if not math.isfinite(bound):
            return False
        inputs = self.inputs
        eta = float(inputs["eta_h"]) + float(inputs["eta_1"])
        n_steps = math.ceil(float(inputs["t_end"]) / dt) + 2  # (at least the grid's)
        e0, t_pulse = float(inputs["E0"]), float(inputs["T"])
        return torque_exponential.stable_at_any_n(dt, n_steps, e0, t_pulse, eta, bound)

    def coupling_bound(self) -> float:
        """``torque_exponential.coupling_bound`` of the case (inf where it does not hold:
        not a Galerkin rod, or no hub inertia)."""
        if self._coupling is None:
            inputs = self.inputs
            eta = float(inputs["eta_h"]) + float(inputs["eta_1"])
            if self.models.kind != "galerkin" or not eta > 0.0:
                self._coupling = math.inf
            else:
                m_t = self.models.get(2).m_t
                self._coupling = torque_exponential.coupling_bound(float(inputs["delta"]), eta, m_t)
        return self._coupling

    def _final_run(self, final: tuple[int, float], out: dict, i: int) -> Run:
        """Case ``i`` of a batch as the Run of a final run (its own samples, plain scalars)."""
        one = fixed_axes.case_outputs(out, i, self.n_save)
        tip = one["tip_v"][self.rows] + 1j * one["tip_w"][self.rows]
        return Run(n=final[0], dt=final[1], save_dt=self.save_dt, out=one, tip=tip, final=True)

    def stable_substeps(self, n: int, spacing: float) -> int:
        """Smallest m for which dt = spacing / m is within the method's stability limit."""
        if self.method not in STEP_LIMITED:
            return 1
        if (n, spacing) not in self.stable:
            find = STEP_LIMITED[self.method]
            self.stable[n, spacing] = find(self, n, spacing)
        return self.stable[n, spacing]

    def _exponential_substeps(self, n: int, spacing: float) -> int:
        # the coupling's limit is rarely met (a light hub): the first m is nearly always it
        if self._stable_at_any_n(spacing):  # (the usual case: no modes needed)
            return 1
        m = 1
        while m < MAX_SUBSTEPS:
            try:
                self._exponential_grid(n, spacing, spacing / m)
                return m
            except scenes.StabilityError:
                m *= 2
        return MAX_SUBSTEPS

    def _stable_substeps(self, n: int, spacing: float) -> int:
        model = self.models.get(n)
        case = {**self.inputs, "N": n, "method": "rk4", "substep": False}
        rate = scenes.fastest_rate(self.scene, case, model)
        m = max(1, math.ceil(spacing * rate / scenes.RK4_STABILITY))
        while m < MAX_SUBSTEPS:
            try:
                scenes.step_size(self.scene, {**case, "dt": spacing / m}, model)
                return m
            except scenes.StabilityError:
                m += 1
        return m


# Methods whose step has a stability limit, and how the smallest stable m is found.
STEP_LIMITED = {
    "rk4": RunLadder._stable_substeps,
    "exponential": RunLadder._exponential_substeps,
}
