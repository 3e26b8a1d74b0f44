"""The "modal" method: the prescribed scene by exact modal propagation in fixed axes.

Numpy side of ``kernels.modal.fixed_axes`` and ``kernels.modal.batch``: the rods' modal bases
(``model.bases``), the forcing tables of the speed profiles, and the packing of the
kernel's arrays into the same outputs as the other methods give (same keys and shapes).

:func:`run_batch` runs a whole chunk of cases in one kernel call: cases with the same rod
(alpha, beta, N) share one eigen-decomposition, cases with the same profile (gamma0, T and
time grid) share one forcing table and one set of gamma samples.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hubrod_sweep import columns
from hubrod_sweep.kernels.modal.batch import modal_batch_solve
from hubrod_sweep.kernels.modal.case_lanes import (
    CASE_LANE_BLOCKS,
    OWN_TABLE_LANES,
    case_lanes_solve,
    layout_of,
)
from hubrod_sweep.kernels.modal.forcing_tables import profile_tables
from hubrod_sweep.kernels.modal.galerkin_runs import N_ROWS, galerkin_runs
from hubrod_sweep.kernels.modal.own_table_lanes import own_table_lanes_solve
from hubrod_sweep.kernels.status import LINEAR_LIMIT, OK
from hubrod_sweep.model import rod
from hubrod_sweep.model.bases import Bases, bare_rows, galerkin_bases, modal_basis
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes.outputs import PEAK_NAMES
from hubrod_sweep.scenes.prescribed import CASE_FIELDS
from hubrod_sweep.scenes.residual import reached

PROFILE_KEYS = ("gamma0", "T", "t_end", "save_dt", "dt")  # fix a speed profile's forcing table
MODEL_KEYS = ("model", "alpha", "beta", "N")  # fix a rod model
COORDINATE_FIELDS = ("c", "e")  # outputs of the output rows Phi (the modal coordinates)
STATE_FIELDS = ("state",)  # outputs built from the stored modal states
# Outputs taken from a case's speed profile.
PROFILE_FIELDS = ("gamma", "gamma_dot", "tau")
# Distinct profiles per kernel call at most: a sampled design gives every case a profile of
# its own, and one call's tables for thousands of them outgrow the caches (the tables of a
# few dozen stay in them).
PROFILE_BLOCK = 32


def _bases(cases: columns.Columns, models: Sequence | None) -> tuple[Bases, np.ndarray]:
    """One basis per distinct rod of ``cases`` and each case's basis number."""
    if models is not None:  # explicit models (tests): one basis per object
        ids = {"id": np.array([id(m) for m in models])}
        first, which = columns.distinct(ids, ["id"])
        return Bases.stack([modal_basis(models[i]) for i in first]), which
    n_cases = columns.length(cases)
    names = np.asarray(cases.get("model", np.full(n_cases, "galerkin")))
    rods = {**cases, "model": names}
    first, which = columns.distinct(rods, MODEL_KEYS)
    parts: list = []
    order = []  # basis numbers in the order of parts
    galerkin = first[names[first] == "galerkin"]
    if galerkin.size:  # every Galerkin rod in one call, whatever its N
        alpha = np.asarray(cases["alpha"], dtype=float)[galerkin]
        beta = np.asarray(cases["beta"], dtype=float)[galerkin]
        parts.append(galerkin_bases(alpha, beta, np.asarray(cases["N"])[galerkin]))
        order.extend(np.searchsorted(first, galerkin))
    for j, case in enumerate(first):
        if names[case] != "galerkin":
            inputs = {k: np.asarray(rods[k])[case].item() for k in MODEL_KEYS}
            parts.append(modal_basis(common.build_model(inputs)))
            order.append(j)
    stacked = Bases.stack(parts)
    position = np.empty(len(order), dtype=np.int64)
    position[np.asarray(order, dtype=np.int64)] = np.arange(len(order))
    return stacked, position[which]


@dataclass(frozen=True)
class ForcingTables:
    """Forcing tables of several profiles, padded to the longest (``forcing_table``)."""

    n_steps: np.ndarray
    n_h: np.ndarray
    h_unique: np.ndarray
    hid: np.ndarray
    save: np.ndarray
    data: np.ndarray
    rot: np.ndarray
    gam: np.ndarray
    tau: np.ndarray  # (n_prof, n_save) sample times
    gamma: np.ndarray  # (n_prof, n_save) gamma at the samples
    gamma_dot: np.ndarray  # (n_prof, n_save)
    theta: np.ndarray  # (n_prof, n_save) hub angle at the samples


def forcing_tables(
    profiles: Sequence[tuple] | np.ndarray, with_theta: bool = True
) -> ForcingTables:
    """Build the forcing tables of ``profiles``, each a row of PROFILE_KEYS values.

    One kernel call for the whole list (``kernels.modal.forcing_tables``). ``theta`` at the
    samples (only the modal coordinates and the state need it) is left zero unless
    ``with_theta``.
    """
    columns_of = np.array(profiles, dtype=float).reshape(-1, len(PROFILE_KEYS)).T
    gamma0, T, t_end, save_dt, dt = (np.ascontiguousarray(c) for c in columns_of)
    return ForcingTables(
        *profile_tables(gamma0, T, t_end, save_dt, dt, common.NODE_MERGE, with_theta)
    )


def run_batch(
    cases: Sequence[Mapping],
    fields: Sequence[str],
    models: Sequence[rod.RodModel] | None = None,
    monitor: bool | np.ndarray = True,
    layout: int | None = None,
) -> dict[str, np.ndarray]:
    """Run prescribed-scene cases in one call; each of ``fields`` stacked over the cases.

    ``cases``: the inputs of each case (as ``methods.case.simulate`` takes them), or the same
    as columns (``columns``); ``method`` is not read. ``fields``: any of tip_v, tip_w, root_mv,
    root_mw, gamma, gamma_dot, c, e, state, tau, the ``*_max`` summaries and status; each comes
    back (n_cases, *case_shape), status int64. Cases may differ in t_end and save_dt: the
    sample axis is then that of the case with the most samples, the others' rows after their
    own last are NaN. ``models`` replace the rods the inputs describe (for tests).
    ``monitor`` (for every case, or per case) watches the outputs at every step (peaks,
    divergence, the linear-range flag); without it (tolerance mode's probe runs, which only
    compare samples) a case's ``*_max`` are 0 and its status only tells a non-finite state
    from OK. ``layout``: the kernel's lane layout (``kernels.modal.case_lanes.layout_of``
    chooses it unless given; the case lanes take summaries only, every case monitored).
    """
    if np.ndim(monitor) == 0 and not monitor and any(f.endswith("_max") for f in fields):
        raise ValueError("the *_max summaries need monitor=True")
    if not isinstance(cases, Mapping):
        cases = columns.from_inputs(cases)
    first, profile_of = columns.distinct(cases, PROFILE_KEYS)
    bases, basis_of = _bases(cases, models)
    summaries_only = _summaries_only(fields, monitor)
    if layout is None:
        n = bases.omega.shape[1]
        groups = np.unique(profile_of * (n + 1) + bases.n_modes[basis_of]).size
        layout = layout_of(n, summaries_only, basis_of.size / groups)
    if layout == OWN_TABLE_LANES and summaries_only and not set(fields) & set(PROFILE_FIELDS):
        return _run_own_tables(cases, fields, bases, basis_of)
    if first.size > PROFILE_BLOCK:
        return _run_blocks(cases, fields, monitor, first, profile_of, bases, basis_of, layout)
    return _run_block(cases, fields, monitor, first, profile_of, bases, basis_of, layout=layout)


def _summaries_only(fields: Sequence[str], monitor: bool | np.ndarray) -> bool:
    """Do ``fields`` ask for summaries only (no samples or states), of cases all watched at
    every step? Only then may the case lanes run them."""
    stored = (*COORDINATE_FIELDS, *STATE_FIELDS, *common.MONITORED)
    return not any(f in stored for f in fields) and bool(np.all(monitor))


def _run_own_tables(
    cases: columns.Columns, fields: Sequence[str], bases: Bases, basis_of: np.ndarray
) -> dict[str, np.ndarray]:
    """``run_batch``'s summaries of cases that share no forcing table: each case builds its
    own in the kernel (``kernels.modal.own_table_lanes``), its tables never built here."""
    m = basis_of.shape[0]
    gamma0, T, t_end, save_dt, dt = (
        np.ascontiguousarray(np.broadcast_to(np.asarray(cases[k], dtype=float), m))
        for k in PROFILE_KEYS
    )
    delta = np.ascontiguousarray(np.broadcast_to(np.asarray(cases["delta"], dtype=float), m))
    order = np.lexsort((T, save_dt, dt, bases.n_modes[basis_of]))
    peaks = np.zeros((m, len(PEAK_NAMES)))
    status = np.zeros(m, dtype=np.int64)
    residual = np.empty(m)
    own_table_lanes_solve(
        bases.n_modes, bases.omega, bases.phi_a, bases.out_rows, basis_of, delta,
        gamma0, T, t_end, save_dt, dt, common.NODE_MERGE, order, common.DIVERGENCE_BOUND,
        peaks, status, residual,
    )  # fmt: skip
    residual = np.where(reached(t_end, 3.0 * T), residual, np.nan)
    no_samples = np.empty((m, 0, 2 * N_ROWS))
    out = _batch_outputs(no_samples, peaks, status, residual, {}, None, fields)
    return {f: out[f] for f in fields}


def _run_blocks(
    cases: columns.Columns,
    fields: Sequence[str],
    monitor: bool | np.ndarray,
    first: np.ndarray,
    profile_of: np.ndarray,
    bases: Bases,
    basis_of: np.ndarray,
    layout: int | None = None,
) -> dict[str, np.ndarray]:
    """``run_batch`` PROFILE_BLOCK profiles at a time (profiles numbered by first
    appearance, ``columns.distinct``), the outputs put back in case order (tails padded to
    the longest block's with NaN)."""
    parts = []
    block_of = profile_of // PROFILE_BLOCK
    for b in range(int(block_of.max()) + 1):
        rows = np.flatnonzero(block_of == b)
        own = (
            columns.take(cases, rows),
            fields,
            monitor if np.ndim(monitor) == 0 else np.asarray(monitor)[rows],
            first[b * PROFILE_BLOCK : (b + 1) * PROFILE_BLOCK],
            profile_of[rows] - b * PROFILE_BLOCK,
        )
        block = _run_block(*own, bases, basis_of[rows], first_of=cases, layout=layout)
        parts.append((rows, block))
    out = {}
    for f in fields:
        tail = tuple(np.max([part[f].shape[1:] for _, part in parts], axis=0).tolist())
        dtype = parts[0][1][f].dtype
        fill = np.nan if dtype.kind == "f" else 0
        out[f] = np.full((block_of.size, *tail), fill, dtype=dtype)
        for rows, part in parts:
            out[f][(rows, *(slice(0, k) for k in part[f].shape[1:]))] = part[f]
    return out


def _run_block(
    cases: columns.Columns,
    fields: Sequence[str],
    monitor: bool | np.ndarray,
    first: np.ndarray,
    profile_of: np.ndarray,
    bases: Bases,
    basis_of: np.ndarray,
    first_of: columns.Columns | None = None,
    layout: int | None = None,
) -> dict[str, np.ndarray]:
    """``run_batch`` of cases with few distinct profiles in one kernel call: ``profile_of``
    each case's profile, ``first`` the first case of each (rows of ``first_of``, by default
    ``cases``); ``basis_of`` each case's rod in ``bases``; ``layout`` as ``run_batch``."""
    source = cases if first_of is None else first_of
    profiles = np.column_stack([np.asarray(source[k], dtype=float)[first] for k in PROFILE_KEYS])
    delta = np.asarray(cases["delta"], dtype=float)
    want_coordinates = any(f in fields for f in COORDINATE_FIELDS)
    want_samples = want_coordinates or any(f in fields for f in common.MONITORED)
    want_states = any(f in fields for f in STATE_FIELDS)
    tables = forcing_tables(profiles, with_theta=want_states)
    m = basis_of.shape[0]
    n = bases.omega.shape[1]
    n_save = tables.tau.shape[1]
    # c + i e = Phi eta e^{-i theta}: the rows of Phi are output rows like the tip's
    out_rows = np.concatenate([bases.out_rows, bases.phi], 1) if want_coordinates else None
    n_rows = N_ROWS + (n if want_coordinates else 0)
    samples = np.full((m, n_save if want_samples else 0, 2 * n_rows), np.nan)
    states = np.full((m, n_save if want_states else 0, 4, n), np.nan)
    peaks = np.zeros((m, len(PEAK_NAMES)))  # (2 N_ROWS components, the root's modulus)
    status = np.zeros(m, dtype=np.int64)
    residual = np.empty(m)
    if np.ndim(monitor) == 0:  # (np.full: broadcast_to costs several microseconds)
        n_peak = np.full(m, N_ROWS if monitor else 0, dtype=np.int64)
    else:
        n_peak = np.where(np.asarray(monitor, dtype=bool), N_ROWS, 0).astype(np.int64)
    if layout == CASE_LANE_BLOCKS and _summaries_only(fields, monitor):
        order = np.lexsort((bases.n_modes[basis_of], profile_of))
        case_lanes_solve(
            bases.n_modes, bases.omega, bases.phi_a, bases.out_rows, basis_of, profile_of,
            delta, order, tables.n_steps, tables.n_h, tables.h_unique, tables.hid,
            tables.data, tables.rot, tables.gam, common.DIVERGENCE_BOUND, peaks, status, residual,
        )  # fmt: skip
    else:
        modal_batch_solve(
            bases.n_modes,
            bases.omega,
            bases.phi_a,
            bases.out_rows if out_rows is None else out_rows,
            basis_of,
            profile_of,
            delta,
            tables.n_steps, tables.n_h, tables.h_unique, tables.hid, tables.save,
            tables.data, tables.rot, tables.gam,
            n_peak, common.DIVERGENCE_BOUND, samples, peaks, status, states, residual,
        )  # fmt: skip
    speeds = {"tau": tables.tau, "gamma": tables.gamma, "gamma_dot": tables.gamma_dot}
    ended = _motion_ended(profiles)[profile_of]
    out = _batch_outputs(samples, peaks, status, np.where(ended, residual, np.nan), speeds,
                         profile_of, fields)  # fmt: skip
    if want_coordinates:
        out["c"] = samples[:, :, 2 * N_ROWS :: 2]
        out["e"] = samples[:, :, 2 * N_ROWS + 1 :: 2]
    if want_states:
        out["state"] = _state(states, bases, basis_of, tables, profile_of)
    return {f: out[f] for f in fields}


def solve_galerkin(
    alpha: float,
    beta: float,
    n_modes: np.ndarray,
    basis_of: np.ndarray,
    profiles: np.ndarray,
    profile_of: np.ndarray,
    delta: float,
    fields: Sequence[str],
    monitor: np.ndarray,
) -> dict[str, np.ndarray]:
    """Runs of one Galerkin rod at several N and time grids, in one kernel call.

    What ``run_batch`` computes for such cases, bit for bit (``kernels.modal.galerkin_runs``: the
    same kernels in one call), without its grouping of the cases and its allocations in
    numpy: tolerance mode makes several such calls per case, where that glue cost as much
    as the kernels. Run i uses N = ``n_modes[basis_of[i]]`` (the distinct N) and the profile
    ``profiles[profile_of[i]]`` (rows of PROFILE_KEYS values); ``monitor`` per run and the
    result as ``run_batch``; ``fields`` not the modal coordinates or the state.
    """
    n_max = int(max(n_modes))
    gamma0, T, t_end, save_dt, dt = np.ascontiguousarray(np.asarray(profiles, dtype=float).T)
    samples, peaks, status, tau, gamma, gamma_dot, residual = galerkin_runs(
        alpha, beta, np.asarray(n_modes, dtype=np.int64),
        *rod.mode_constants(n_max), *rod.bare_rod(n_max)[:2], bare_rows(n_max),
        gamma0, T, t_end, save_dt, dt, common.NODE_MERGE,
        basis_of, profile_of, delta, np.asarray(monitor, dtype=np.bool_),
        common.DIVERGENCE_BOUND, any(f in fields for f in common.MONITORED),
    )  # fmt: skip
    speeds = {"tau": tau, "gamma": gamma, "gamma_dot": gamma_dot}
    residual = np.where(_motion_ended(profiles)[profile_of], residual, np.nan)
    out = _batch_outputs(samples, peaks, status, residual, speeds, profile_of, fields)
    return {f: out[f] for f in fields}


def _motion_ended(profiles: np.ndarray) -> np.ndarray:
    """For each profile (rows of PROFILE_KEYS values): does its run reach the end of the
    motion, 3T (``scenes.residual.motion_ended``)? The residual amplitude needs it."""
    profiles = np.asarray(profiles, dtype=float).reshape(-1, len(PROFILE_KEYS))
    T, t_end = profiles[:, PROFILE_KEYS.index("T")], profiles[:, PROFILE_KEYS.index("t_end")]
    return reached(t_end, 3.0 * T)


def _batch_outputs(samples, peaks, status, residual, speeds, profile_of, fields) -> dict:
    """The kernels' arrays as outputs: samples and peaks by name, the status with the
    linear-range flag, the residual amplitude, the profile samples asked for (``speeds``:
    tau, gamma, gamma_dot by profile)."""
    out: dict[str, np.ndarray] = {"residual_amplitude": residual}
    for i, name in enumerate(PEAK_NAMES):
        out[name] = peaks[:, i]
    for i, name in enumerate(common.MONITORED):
        if samples.shape[1]:
            out[name] = samples[:, :, i]
    # the linear-range flag of the other methods (common.flag_linear_limit), vectorised
    beyond = np.maximum(peaks[:, 0], peaks[:, 1]) > common.LINEAR_BOUND
    out["status"] = np.where((status == OK) & beyond, LINEAR_LIMIT, status)
    for name in PROFILE_FIELDS:
        if name in fields:
            out[name] = speeds[name][profile_of]
    return out


def _state(states, bases, basis_of, tables, profile_of) -> np.ndarray:
    """The state (c, e, c', e') from the fixed-axes modal states."""
    phi = bases.phi[basis_of]  # (m, N, N)
    rot = np.exp(-1j * tables.theta[profile_of])[:, :, None]
    gamma = tables.gamma[profile_of][:, :, None]
    # the kernel leaves the padding of a basis of fewer modes NaN: those modes are zero
    real = np.arange(phi.shape[-1]) < bases.n_modes[basis_of][:, None, None]
    states = np.where(real[:, :, None], states, 0.0)
    eta = states[:, :, 0] + 1j * states[:, :, 1]
    deta = states[:, :, 2] + 1j * states[:, :, 3]
    # c + i e = phi eta e^{-i theta}; c' + i e' = phi (eta' - i gamma eta) e^{-i theta}
    pos = np.einsum("msk,mjk->msj", eta, phi) * rot
    vel = np.einsum("msk,mjk->msj", deta - 1j * gamma * eta, phi) * rot
    return np.concatenate([pos.real, pos.imag, vel.real, vel.imag], axis=-1)


def simulate(
    scene: str,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """One case of the prescribed scene by exact modal propagation in fixed axes.

    Same inputs and outputs as ``stepped.simulate_prescribed``; ``inputs['dt']`` is the largest
    step (any size is stable; steps also land on every sample time and on T, 2T, 3T);
    ``inputs['integrator']`` is not read. The ``*_max`` peaks are those of the continuous solution
    (cubic Hermite between steps, ``kernels.modal.batch``).
    """
    fields = (
        *CASE_FIELDS,
        *(("c", "e") if with_modal else ()),
        *(("state",) if full_state else ()),
    )
    out = run_batch([inputs], fields, None if model is None else [model])
    return case_outputs(out, 0)


def case_outputs(out: Mapping[str, np.ndarray], i: int, n_save: int | None = None) -> dict:
    """Case ``i`` of a ``run_batch`` result as ``simulate`` gives it.

    Plain scalars for the status and the summaries; ``n_save`` cuts the sample
    axis to the case's own samples (in a batch of different grids it is the longest).
    """
    case = {}
    for name, value in out.items():
        if name == "status":
            case[name] = int(value[i])
        elif np.ndim(value) == 1:  # the summaries
            case[name] = float(value[i])
        else:
            case[name] = value[i] if n_save is None else value[i][:n_save]
    return case


def check_step(scene: str, inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Any step is stable."""
