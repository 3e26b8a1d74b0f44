"""A chunk of torque-scene cases by the exponential method in one kernel call.

:func:`run_batch` gives what ``exponential.simulate`` gives case by case, with the same
numbers, for a whole chunk: cases with the same rod (model, alpha, beta, N) share its modes,
cases with the same time grid (T, t_end, save_dt, dt) share it, the kernel inputs are built as
arrays, the step check of the chunk is one pass of bounds (``exponential.steps_clear``; a case
near a limit gets its own ``check_growth``), and one kernel call (``kernels.exponential.batch``)
runs every case. A case whose step is refused gets CASE_ERROR and its message; the others run.
Without time histories among the fields the kernel keeps each case's last sample only (its
state gives the residual amplitude, ``exponential.modal_residuals``) and the summaries are
packed in numpy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hubrod_sweep import columns
from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.exponential.batch import torque_exponential_batch
from hubrod_sweep.kernels.exponential.solve import (
    ANCHOR_EVERY,
    N_SAMPLE_HEAD,
)
from hubrod_sweep.kernels.status import CASE_ERROR, LINEAR_LIMIT, OK
from hubrod_sweep.methods.exponential import (
    MODEL_KEYS,
    Prepared,
    case_outputs,
    check_growth,
    rod_modes,
    steps_clear,
)
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model.recent import RecentValues
from hubrod_sweep.scenes import common, residual, torque
from hubrod_sweep.scenes.outputs import PEAK_NAMES, STATUS_DTYPE

GRID_KEYS = ("T", "t_end", "save_dt", "dt")  # fix a time grid
# Outputs that need no time history (the kernel then keeps each case's last sample only).
SUMMARY_FIELDS = (
    *PEAK_NAMES,
    "residual_amplitude",
    "status",
)
# Most bytes of samples a batch with time histories holds at once (it runs in blocks).
HISTORY_BYTES = 32 << 20
# Key of ``run_batch``'s result that lists the cases' errors (``execute.worker.CASE_ERRORS``).
CASE_ERRORS = "case_errors"


def _floats(cases: columns.Columns, name: str) -> list[float]:
    """A column as Python floats (the per-case arithmetic is that of ``prepare``)."""
    return [float(v) for v in np.asarray(cases[name]).tolist()]


def _rod(key: tuple):
    """(model, ``rod_modes`` of it) of a rod (model name, alpha, beta, N), reused for a recent
    one (the chunks of a sweep share their rods)."""

    def build():
        model = common.build_model(dict(zip(MODEL_KEYS, key, strict=True)))
        return model, rod_modes(model)

    return _RODS.get(key, build)


# Recent rods of the chunks (``_rod``; at N 96 a rod holds about 0.2 MB).
_RODS = RecentValues(256)


@dataclass(frozen=True)
class Chunk:
    """``prepare`` of a chunk's cases as arrays: each distinct rod's (model, modes) and
    their stacks (n_rods, N), each case's rod, parameter vector (m, N_PARAMS) and J0 (m,)."""

    rods: list
    rod_of: np.ndarray
    omega: np.ndarray
    pa: np.ndarray
    tip_row: np.ndarray
    root_row: np.ndarray
    prm: np.ndarray
    j0: np.ndarray

    @classmethod
    def of(cls, cases: columns.Columns) -> Chunk:
        m = columns.length(cases)
        rods_of = {**cases, "model": np.asarray(cases.get("model", np.full(m, "galerkin")))}
        first, rod_of = columns.distinct(rods_of, MODEL_KEYS)
        keys = zip(*(np.asarray(rods_of[k])[first].tolist() for k in MODEL_KEYS), strict=True)
        rods = [_rod(key) for key in keys]
        if len({modes[0].shape[0] for _, modes in rods}) != 1:
            raise ValueError("a batch of the exponential method takes rods of one N")
        papa = [float(modes[2] @ modes[2]) for _, modes in rods]
        m_t = [model.m_t for model, _ in rods]
        e0, T, delta, eta_h, eta_1 = (
            _floats(cases, k) for k in ("E0", "T", "delta", "eta_h", "eta_1")
        )
        eta = [h + e for h, e in zip(eta_h, eta_1, strict=True)]
        which = rod_of.tolist()
        prm = np.zeros((m, layout.N_PARAMS))
        prm[:, layout.P_AMP], prm[:, layout.P_T], prm[:, layout.P_DELTA] = e0, T, delta
        prm[:, layout.P_JEFF] = [
            e + d**2 * (m_t[r] - papa[r]) for e, d, r in zip(eta, delta, which, strict=True)
        ]
        j0 = np.array([e + d**2 * m_t[r] for e, d, r in zip(eta, delta, which, strict=True)])
        rows = np.stack([modes[3] for _, modes in rods])
        return cls(
            rods, rod_of, np.stack([modes[0] for _, modes in rods]),
            np.stack([modes[2] for _, modes in rods]), np.ascontiguousarray(rows[:, 0]),
            np.ascontiguousarray(rows[:, 1]), prm, j0,
        )  # fmt: skip

    def take(self, rows: np.ndarray) -> Chunk:
        """The cases ``rows`` (their rods' stacks kept whole)."""
        return dataclasses.replace(
            self, rod_of=self.rod_of[rows], prm=self.prm[rows], j0=self.j0[rows]
        )

    def prep(self, i: int) -> Prepared:
        """Case i's ``Prepared``, as ``prepare`` makes it."""
        model, (omega, phi, pa, rows) = self.rods[self.rod_of[i]]
        return Prepared(
            omega, phi, pa, rows[0], rows[1], self.prm[i].copy(), float(self.j0[i]), model
        )

    def residuals(self, rows: np.ndarray, modal_state: np.ndarray) -> np.ndarray:
        """``modal_residuals`` of the cases ``rows`` from their last states (m, 4, N)."""
        delta = self.prm[rows, layout.P_DELTA].tolist()
        recoil = np.array([d**2 / j for d, j in zip(delta, self.j0[rows].tolist(), strict=True)])
        rod = self.rod_of[rows]
        return residual.torque_modal_residuals(
            modal_state, self.omega[rod], self.pa[rod], self.tip_row[rod], recoil
        )


def _grids(cases: columns.Columns) -> tuple[list, np.ndarray, list]:
    """Each distinct time grid, each case's grid, and each grid's (h, n_steps) of its step
    check (as ``checked_grid``)."""
    first, grid_of = columns.distinct(cases, GRID_KEYS)
    grids, checks = [], []
    for i in first.tolist():
        T, t_end, save_dt, dt = (float(np.asarray(cases[k])[i]) for k in GRID_KEYS)
        grid = common.time_grid(t_end, save_dt, dt, (T,))
        spans = np.diff(grid.nodes)
        n_steps = int(np.ceil(spans / dt - 1e-9).clip(min=1).sum())
        grids.append(grid)
        checks.append((min(dt, float(spans.max())), n_steps))
    if len({g.tau.size for g in grids}) != 1:
        raise ValueError("a batch of the exponential method takes runs of one sample count")
    return grids, grid_of, checks


def _checked(cases, chunk: Chunk, grid_of, checks) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Which cases pass their step check, and the (index, message) of those that do not."""
    run = steps_clear(torque.SCENE.name, cases)
    errors = []
    for i in np.flatnonzero(~run).tolist():
        prep = chunk.prep(i)
        h, n_steps = checks[grid_of[i]]
        try:
            check_growth(h, n_steps, prep.omega, prep.pa, prep.prm, prep.j0)
            run[i] = True
        except StabilityError as exc:
            errors.append((i, f"{type(exc).__name__}: {exc}"))
    return run, errors


def run_batch(cases: Sequence[Mapping] | columns.Columns, fields: Sequence[str]) -> dict:
    """Run torque-scene cases of one N and sample count in one kernel call; each of
    ``fields`` stacked over the cases, as ``execute.worker.run_chunk`` stacks ``simulate``'s
    outputs (a refused case: CASE_ERROR, NaN, its message under CASE_ERRORS)."""
    if not isinstance(cases, Mapping):
        cases = columns.from_inputs(cases)
    m = columns.length(cases)
    chunk = Chunk.of(cases)
    grids, grid_of, checks = _grids(cases)
    run, errors = _checked(cases, chunk, grid_of, checks)
    histories = any(f not in SUMMARY_FIELDS for f in fields)
    n_save = grids[0].tau.size
    width = N_SAMPLE_HEAD + 4 * chunk.omega.shape[1]
    if not histories:  # (only the last sample row: its state gives the residual)
        last = [np.where(g.save_rows == n_save - 1, 0, -1) for g in grids]
        samples, peaks, status = _solve(chunk, grids, last, grid_of, cases, run, 1, width)
        out = _summaries(chunk, grids, grid_of, samples, peaks, status, run)
        out = {f: out[f] for f in fields}
    else:  # (blocks of cases whose samples take at most HISTORY_BYTES)
        with_modal = "c" in fields or "e" in fields
        results: list[dict | None] = []
        saves = [g.save_rows for g in grids]
        block = max(1, HISTORY_BYTES // (8 * n_save * width))
        for rows in np.array_split(np.arange(m), -(-m // block)):
            own = (chunk.take(rows), grids, saves, grid_of[rows], columns.take(cases, rows))
            samples, peaks, status = _solve(*own, run[rows], n_save, width)
            for j, i in enumerate(rows.tolist()):
                results.append(
                    case_outputs(
                        chunk.prep(i), grids[grid_of[i]], samples[j], peaks[j], int(status[j]),
                        with_modal, "state" in fields,
                    ) if run[i] else None
                )  # fmt: skip
        out = _stack(results, fields)
    out[CASE_ERRORS] = errors
    return out


def _solve(chunk: Chunk, grids, save_rows, grid_of, cases, run, n_rows: int, width: int):
    """One kernel call for the cases of ``chunk`` (``kernels.exponential.batch``) on their
    grids with the sample rows ``save_rows`` (per grid): (samples, peaks, status)."""
    m = run.size
    samples = np.full((m, n_rows, width), np.nan)
    peaks = np.zeros((m, len(PEAK_NAMES)))
    status = np.zeros(m, dtype=np.int64)
    torque_exponential_batch(
        chunk.prm, chunk.j0, chunk.omega, chunk.pa, chunk.tip_row, chunk.root_row, chunk.rod_of,
        np.concatenate([g.nodes for g in grids]), np.cumsum([0] + [g.nodes.size for g in grids]),
        np.concatenate(save_rows), np.ascontiguousarray(grid_of),
        np.asarray(cases["dt"], dtype=float), np.ascontiguousarray(run), common.DIVERGENCE_BOUND,
        samples, peaks, status, ANCHOR_EVERY,
    )  # fmt: skip
    return samples, peaks, status


def _summaries(chunk: Chunk, grids, grid_of, samples, peaks, status, run) -> dict:
    """The summaries of ``case_outputs`` for the whole chunk in numpy: the peaks, the status
    with the linear-range flag and the residual amplitude from each case's last sample (NaN
    where ``residual_of_run`` gives NaN: a failed run, one that ends before the pulse, a
    state not finite)."""
    out = {name: np.where(run, peaks[:, i], np.nan) for i, name in enumerate(PEAK_NAMES)}
    beyond = np.maximum(peaks[:, 0], peaks[:, 1]) > common.LINEAR_BOUND
    flagged = np.where((status == OK) & beyond, LINEAR_LIMIT, status)
    out["status"] = np.where(run, flagged, CASE_ERROR).astype(STATUS_DTYPE)
    t_last = np.array([g.tau[-1] for g in grids])[grid_of]
    last = samples[:, -1]
    ended = residual.reached(t_last, chunk.prm[:, layout.P_T])
    wanted = run & (status == OK) & ended & np.isfinite(last[:, 4:]).all(axis=1)
    out["residual_amplitude"] = np.full(status.size, np.nan)
    rows = np.flatnonzero(wanted)
    if rows.size:
        modal_state = last[rows, N_SAMPLE_HEAD:].reshape(rows.size, 4, -1)
        out["residual_amplitude"][rows] = chunk.residuals(rows, modal_state)
    return out


def _stack(results: list[dict | None], fields: Sequence[str]) -> dict[str, np.ndarray]:
    """Each field over the cases; a refused case (None) gets CASE_ERROR and its fill."""
    declared = {o.name: o for o in torque.SCENE.outputs}
    done = next((r for r in results if r is not None), None)
    out = {}
    for f in fields:
        decl = declared[f]
        shape = np.shape(done[f]) if done is not None else (0,) * len(decl.dims)
        out[f] = np.full((len(results), *shape), decl.fill, decl.dtype)
        for i, r in enumerate(results):
            if r is not None:
                out[f][i] = r[f]
            elif f == "status":
                out[f][i] = CASE_ERROR
    return out
