"""Tolerance mode's fast runs of the modal method (for ``tolerance.runs.RunCache``).

The batch kernel takes runs of any N and sample grid side by side, so the first rungs of
a case cost one call, not one each; its runs go straight to ``modal.solve_galerkin`` (one
kernel call: bases, tables and runs) without the grouping of a study's chunk: bit for bit
what a study with the same N and dt computes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hubrod_sweep.methods import case as methods
from hubrod_sweep.methods import modal
from hubrod_sweep.scenes.prescribed import CASE_FIELDS

# Outputs kept of the first rungs run together (``run_probes``).
PROBE_FIELDS = ("tip_v", "tip_w", "status")
# Inputs of a probe run besides N, dt and save_dt (a rod, the speed profile).
PROBE_INPUTS = ("alpha", "beta", "delta", "gamma0", "T", "t_end")


class Ladder:
    """The modal method's runs of one case; ``ladder`` is the case's ``RunCache``.

    Its runs are returned, not kept: the cache keeps them.
    """

    def __init__(self, ladder: Any) -> None:
        self.ladder = ladder

    def run(self, n: int, dt: float, spacing: float, final: bool):
        """A run of the case: a rung (tips only) or a final run with every output."""
        lad = self.ladder
        if not final:  # a rung on the ladder's grid: tips only
            return self.run_probes([(n, dt)])[0]
        if lad.models.kind == "galerkin":
            out = self._solve_galerkin([(n, dt, spacing)], CASE_FIELDS, np.array([True]))
            return self._final_run((n, dt), out, 0)
        # (Liu's model: its own basis, as a study's case builds it)
        out = methods.simulate(lad.scene, lad.case(n, dt, spacing))
        return lad.as_run(n, dt, spacing, out, final)

    def run_probes(self, probes: list[tuple[int, float]], final: tuple[int, float] | None = None):
        """Runs at several (N, dt) on the ladder's grid, in one call.

        Only their tips and statuses are kept (not returnable). ``final`` (N, dt), if
        given, is run in the same call on the study's grid, watched, with every output
        (returnable, last in the list): bit for bit what the method gives for it alone.
        """
        lad = self.ladder
        spacing = lad.stride * lad.save_dt
        runs_of = [(n, dt, spacing) for n, dt in probes]
        if final is not None:
            runs_of.append((*final, lad.save_dt))
        watch = np.arange(len(runs_of)) == len(probes)  # only the final is watched
        fields = CASE_FIELDS if final is not None else PROBE_FIELDS
        if lad.models.kind == "galerkin":
            out = self._solve_galerkin(runs_of, fields, watch)
        else:  # (Liu's model: one mode, run through the general batch entry)
            k = len(runs_of)
            cases = {name: np.full(k, lad.inputs[name]) for name in PROBE_INPUTS}
            cases["model"] = np.full(k, lad.models.kind)
            for j, name in enumerate(("N", "dt", "save_dt")):
                cases[name] = np.array([r[j] for r in runs_of])
            out = modal.run_batch(cases, fields, monitor=watch)
        own = lad.rows.size  # the ladder's samples
        k = len(probes)
        tips = out["tip_v"][:k, :own] + 1j * out["tip_w"][:k, :own]
        status = out["status"].tolist()
        runs = [
            lad.new_run(n, dt, spacing, {"status": s}, tip, final=False, returnable=False)
            for (n, dt), s, tip in zip(probes, status, tips, strict=False)
        ]
        if final is not None:
            runs.append(self._final_run(final, out, len(probes)))
        return runs

    def _solve_galerkin(self, runs_of: list[tuple[int, float, float]], fields, watch) -> dict:
        """Runs (N, dt, spacing) of the case's Galerkin rod in one batch call."""
        ns = sorted({r[0] for r in runs_of})
        grids = sorted({r[1:] for r in runs_of})
        inputs = self.ladder.inputs
        profile = (float(inputs["gamma0"]), float(inputs["T"]), float(inputs["t_end"]))
        return modal.solve_galerkin(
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

    def _final_run(self, final: tuple[int, float], out: dict, i: int):
        """Case ``i`` of a batch as the Run of a final run (its own samples, plain scalars)."""
        lad = self.ladder
        one = modal.case_outputs(out, i, lad.n_save)
        tip = one["tip_v"][lad.rows] + 1j * one["tip_w"][lad.rows]
        return lad.new_run(final[0], final[1], lad.save_dt, one, tip, final=True)
