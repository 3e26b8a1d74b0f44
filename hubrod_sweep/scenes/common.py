"""Which model and kernel each scene uses, and how one case is run.

A case is a plain mapping of input names to scalars (``grid.case_inputs``). Each scene's
``simulate`` returns plain arrays keyed by output name; ``dataset`` labels them. Each scene
models only what it needs: the prescribed scene has no hub equation, the modes scene no
time stepping.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.kernels import layout, status
from hubrod_sweep.kernels.bases import modal_decoupling
from hubrod_sweep.kernels.newmark import (
    NEWMARK_BETA,
    NEWMARK_GAMMA,
    NEWTON_MAX_ITER,
    NEWTON_TOL,
    newmark_solve,
)
from hubrod_sweep.kernels.profiles import speed_samples
from hubrod_sweep.kernels.rk4 import modal_probe, rk4_solve, rk4_solve_decoupled
from hubrod_sweep.kernels.rk4_torque import rk4_solve_torque_decoupled, torque_modal_probe
from hubrod_sweep.kernels.time_nodes import time_nodes
from hubrod_sweep.methods import exponential as torque_exponential
from hubrod_sweep.methods import modal as fixed_axes
from hubrod_sweep.methods.step_limits import (  # noqa: F401 (part of the scene API: scenes.step_size ...)
    RK4_STABILITY,
    SUBSTEP_SAFETY,
    StabilityError,
    fastest_rate,
    largest_frequency,
    omega_max_of,
    step_size,
    torque_j_eff,
)
from hubrod_sweep.model import exact
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import modes

# |tip deflection| / L (or |root moment| L / EI) beyond which a run counts as diverged.
DIVERGENCE_BOUND = 1e6
# Nodes closer than this fraction of dt are merged (a breakpoint on a sample time).
NODE_MERGE = 1e-9

# |tip deflection| / L beyond which the linear (small-deflection) model is not trusted: the
# case keeps its numbers but gets status LINEAR_LIMIT instead of OK.
LINEAR_BOUND = 0.1
# Monitored outputs, in probe-row order; each has a "_max" summary.
MONITORED = ("tip_v", "tip_w", "root_mv", "root_mw")
# Outputs of every prescribed-scene case (``simulate_prescribed`` without c, e, state).
CASE_FIELDS = (
    *MONITORED,
    *(f"{name}_max" for name in MONITORED),
    "status",
    "gamma",
    "gamma_dot",
    "tau",
)


@dataclass(frozen=True)
class TimeGrid:
    """Nodes the integrator lands on and which of them are stored.

    Attributes
    ----------
    nodes : ndarray, shape (n_nodes,)
    save_rows : ndarray of int64, shape (n_nodes,)
        Row in the sample array, or -1.
    tau : ndarray, shape (n_save,)
        The stored sample times.
    """

    nodes: np.ndarray
    save_rows: np.ndarray
    tau: np.ndarray


def time_grid(t_end: float, save_dt: float, dt: float, breakpoints=()) -> TimeGrid:
    """Sample times k save_dt in [0, t_end] merged with the forcing's breakpoints and t_end.

    Nodes closer than NODE_MERGE dt to the one before are merged into it (keeping its time
    and the sample row of either); the merge runs in one kernel (``kernels.time_nodes``):
    in numpy it cost about 30 us, a tenth of an RK4 case at N = 4.
    """
    n_save = int(np.floor(t_end / save_dt + 1e-9)) + 1
    extra = np.array(sorted(t for t in (*breakpoints, t_end) if 0.0 < t <= t_end), dtype=float)
    nodes, rows = time_nodes(n_save, float(save_dt), extra, NODE_MERGE * dt)
    return TimeGrid(nodes=nodes, save_rows=rows, tau=np.arange(n_save) * save_dt)


def build_model(inputs: Mapping) -> modal.RodModel:
    """The rod model named by ``inputs['model']`` (galerkin or liu)."""
    factory = modal.MODELS[inputs.get("model", "galerkin")]
    return factory(float(inputs["alpha"]), float(inputs["beta"]), int(inputs["N"]))


def probes(model: modal.RodModel, offset_q: int, nq: int, with_modal: bool) -> np.ndarray:
    """Rows giving tip_v, tip_w, root_mv, root_mw (and c, e) from the state y = (q, q').

    ``offset_q`` is where c starts in q (1 when q begins with theta).

    Returns
    -------
    probe : ndarray, shape (4 [+ 2N], 2 nq)
    """
    n = model.n
    rows = []
    for vec, block in (
        (model.tip, 0),
        (model.tip, 1),
        (model.root_moment, 0),
        (model.root_moment, 1),
    ):
        r = np.zeros(2 * nq)
        r[offset_q + block * n : offset_q + (block + 1) * n] = vec
        rows.append(r)
    if with_modal:
        eye = np.eye(2 * nq)
        rows.extend(eye[offset_q : offset_q + 2 * n])
    return np.array(rows)


def preflight(scene: str, inputs: Mapping) -> None:
    """Check a case's time step before running it; raises StabilityError.

    Not in tolerance mode, whose steps are chosen per case (``tolerance_runs``).
    """
    if scene not in ("prescribed", "torque") or inputs.get("tolerance") is not None:
        return
    if inputs.get("method") == "exponential":
        torque_exponential.preflight(inputs)
    else:
        step_size(scene, inputs, build_model(inputs))


def flag_linear_limit(out: dict) -> dict:
    """Give an OK case whose tip left the linear range (> LINEAR_BOUND) status LINEAR_LIMIT."""
    if out["status"] == status.OK and max(out["tip_v_max"], out["tip_w_max"]) > LINEAR_BOUND:
        out["status"] = status.LINEAR_LIMIT
    return out


def _integrate(scene_id, inputs, model, prm, y0, grid, probe):
    A, b = model.derived()
    scene = "prescribed" if scene_id == layout.PRESCRIBED else "torque"
    dt = step_size(scene, inputs, model)
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(len(MONITORED))
    args = (
        scene_id,
        prm,
        model.M,
        A,
        model.a,
        b,
        y0,
        grid.nodes,
        grid.save_rows,
        dt,
        probe,
        len(MONITORED),
        DIVERGENCE_BOUND,
    )
    status = STEPPERS[inputs.get("method", "rk4")](args, samples, peaks)
    return int(status), samples, peaks


# RK4 in the rod's M-orthonormal modal coordinates, by scene: (kernel, the map of output
# rows on the physical state to rows on the modal one).
DECOUPLED_RK4 = {
    "prescribed": (rk4_solve_decoupled, modal_probe),
    "torque": (rk4_solve_torque_decoupled, torque_modal_probe),
}


def _integrate_decoupled(scene, inputs, model, prm, grid, probe):
    """RK4 in modal coordinates (``rk4.rk4_solve_decoupled``, ``rk4_torque``).

    The rod (and hub) start from rest, which is zero in either coordinates. One eigen-solve
    serves the stability check and the change of variables; ``probe`` (rows on the physical
    state) is carried over to the modal one, so every output, the full state included, is
    the physical one.
    """
    solve, to_modal = DECOUPLED_RK4[scene]
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    dt = step_size(scene, inputs, model, omega_max_of(w2))
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(len(MONITORED))
    status = solve(
        prm, w2, phi_a, np.zeros(probe.shape[1]), grid.nodes, grid.save_rows, dt,
        to_modal(probe, phi), len(MONITORED), DIVERGENCE_BOUND, samples, peaks,
    )  # fmt: skip
    return int(status), samples, peaks


# Fixed-step integrators over the (q, q') form, by method name: (common args, out arrays).
STEPPERS = {
    "rk4": lambda args, samples, peaks: rk4_solve(*args, samples, peaks),
    "newmark": lambda args, samples, peaks: newmark_solve(
        *args, NEWMARK_BETA, NEWMARK_GAMMA, NEWTON_TOL, NEWTON_MAX_ITER, samples, peaks
    ),
}


def _pack(samples, peaks, status, n, with_modal, extra_rows=(), full_state=False):
    out = {name: samples[:, i] for i, name in enumerate(MONITORED)}
    out.update({f"{name}_max": peaks[i] for i, name in enumerate(MONITORED)})
    k = len(MONITORED)
    if with_modal:
        out["c"] = samples[:, k : k + n]
        out["e"] = samples[:, k + n : k + 2 * n]
        k += 2 * n
    for i, name in enumerate(extra_rows):
        out[name] = samples[:, k + i]
    if full_state:
        out["state"] = samples[:, k + len(extra_rows) :]
    out["status"] = status
    return out


def simulate_prescribed(
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: modal.RodModel | None = None,
) -> dict:
    """One case of the prescribed scene: hub speed from eq. (27), rod from rest.

    Returns
    -------
    dict of name -> ndarray: tau (n_save,), tip_v, tip_w, root_mv, root_mw, gamma,
    gamma_dot (n_save,), their ``*_max`` summaries (scalars), ``status``; with ``with_modal``
    also c, e (n_save, N); with ``full_state`` the whole state y = (c, e, c', e') as
    ``state`` (n_save, 4N). ``model`` replaces the one ``inputs`` describe (for tests).
    """
    if inputs.get("method", "rk4") == "modal":  # exact propagation in fixed axes
        return fixed_axes.simulate_prescribed_modal(inputs, with_modal, full_state, model)
    out = _prescribed_stepped(inputs, with_modal, full_state, model)
    gamma, gamma_dot = np.empty(out["tau"].size), np.empty(out["tau"].size)
    speed_samples(out["tau"], float(inputs["gamma0"]), float(inputs["T"]), gamma, gamma_dot)
    out["gamma"], out["gamma_dot"] = gamma, gamma_dot
    return out


def _prescribed_stepped(inputs, with_modal, full_state, model):
    model = model or build_model(inputs)
    n = model.n
    gamma0, T = float(inputs["gamma0"]), float(inputs["T"])
    grid = time_grid(
        float(inputs["t_end"]),
        float(inputs["save_dt"]),
        float(inputs["dt"]),
        breakpoints=(T, 2.0 * T, 3.0 * T),
    )
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T], prm[layout.P_DELTA] = gamma0, T, float(inputs["delta"])
    probe = probes(model, 0, 2 * n, with_modal)
    if full_state:
        probe = np.vstack([probe, np.eye(4 * n)])
    if inputs.get("method", "rk4") == "rk4":
        status, samples, peaks = _integrate_decoupled("prescribed", inputs, model, prm, grid, probe)
    else:
        status, samples, peaks = _integrate(
            layout.PRESCRIBED, inputs, model, prm, np.zeros(4 * n), grid, probe
        )
    out = _pack(samples, peaks, status, n, with_modal, full_state=full_state)
    out["tau"] = grid.tau
    return flag_linear_limit(out)


def simulate_torque(
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: modal.RodModel | None = None,
) -> dict:
    """One case of the torque scene: hub and rod from rest, torque of eq. (28).

    Returns the outputs of ``simulate_prescribed`` plus theta (n_save,); gamma is computed;
    ``state`` is y = (theta, c, e, gamma, c', e'), shape (n_save, 4N + 2). RK4 runs in modal
    coordinates (``_integrate_decoupled``), Newmark on the coupled form.
    """
    if inputs.get("method", "rk4") == "exponential":  # fixed axes, no step limit from N
        return torque_exponential.simulate_torque_exponential(inputs, with_modal, full_state, model)
    model = model or build_model(inputs)
    n = model.n
    T = float(inputs["T"])
    grid = time_grid(
        float(inputs["t_end"]), float(inputs["save_dt"]), float(inputs["dt"]), breakpoints=(T,)
    )
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T], prm[layout.P_DELTA] = (
        float(inputs["E0"]),
        T,
        float(inputs["delta"]),
    )
    prm[layout.P_JEFF] = torque_j_eff(
        model, float(inputs["eta_h"]), float(inputs["eta_1"]), float(inputs["delta"])
    )
    nq = 2 * n + 1
    probe = probes(model, 1, nq, with_modal)
    hub = np.zeros((2, 2 * nq))
    hub[0, 0] = 1.0  # theta
    hub[1, nq] = 1.0  # gamma
    probe = np.vstack([probe, hub] + ([np.eye(2 * nq)] if full_state else []))
    if inputs.get("method", "rk4") == "rk4":
        status, samples, peaks = _integrate_decoupled("torque", inputs, model, prm, grid, probe)
    else:
        status, samples, peaks = _integrate(
            layout.TORQUE, inputs, model, prm, np.zeros(2 * nq), grid, probe
        )
    out = _pack(samples, peaks, status, n, with_modal, ("theta", "gamma"), full_state)
    out["tau"] = grid.tau
    return flag_linear_limit(out)


# Rest frequencies of the modes scene's recent rod models (shortcuts on): a worker running a
# gamma axis for one model does one eigen-solve of (K0, M).
MODES_REST_CACHE = modes.RestFrequencyCache(size=32)


def _modes_rest_frequencies(inputs: Mapping, model: modal.RodModel | None) -> np.ndarray:
    """omega_k of the case's rod from ``MODES_REST_CACHE``, by model object or by inputs."""
    if model is not None:  # the worker passes one object per (model, alpha, beta, N)
        return MODES_REST_CACHE.get(("object", id(model)), lambda: model)
    key = (
        "inputs",
        inputs.get("model", "galerkin"),
        float(inputs["alpha"]),
        float(inputs["beta"]),
        int(inputs["N"]),
    )
    return MODES_REST_CACHE.get(key, lambda: build_model(inputs))


def simulate_modes(
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: modal.RodModel | None = None,
) -> dict:
    """Rotating-frame frequencies at steady speed ``gamma`` and the rest frequencies.

    With ``inputs['shortcuts']`` (default true) they come from the closed form
    |omega_k - gamma|, omega_k + gamma of the isotropic rod (``modes.shortcut_frequencies``)
    with omega_k solved once per model; with it false, from the 4N x 4N state-space
    eigenproblem of each case (``modes.labelled_frequencies``).

    Returns
    -------
    dict: frequency (count,), omega (count,) (NaN beyond what the model has),
    branch_frequency (count, 2): the frequency of mode k's forward [k - 1, 0] and backward
    [k - 1, 1] whirl branch, and status.
    """
    count = int(inputs["count"])
    gamma = float(inputs["gamma"])
    if inputs.get("model") == "exact":
        # isotropic rod: mu = |omega_k - gamma|, omega_k + gamma exactly (MODEL.md)
        omega = exact.point_mass_frequencies(float(inputs["alpha"]), float(inputs["beta"]), count)
        mu, mode_k, whirl = modes.shortcut_frequencies(omega, gamma)
    elif inputs.get("shortcuts", True):
        omega = _modes_rest_frequencies(inputs, model)
        mu, mode_k, whirl = modes.shortcut_frequencies(omega, gamma)
    else:
        model = model or build_model(inputs)
        mu, mode_k, whirl = modes.labelled_frequencies(model, gamma)
        omega = modes.rest_frequencies(model)
    order = np.argsort(mu, kind="stable")
    frequency = np.full(count, np.nan)
    rest = np.full(count, np.nan)
    frequency[: min(count, mu.size)] = mu[order][:count]
    rest[: min(count, omega.size)] = omega[:count]
    # branch_frequency[k - 1, 0] forward (whirl +1), [k - 1, 1] backward (whirl -1)
    branch = np.full((count, 2), np.nan)
    for f, k, w in zip(mu, mode_k, whirl, strict=True):
        if k <= count:
            branch[k - 1, 0 if w == modes.FORWARD else 1] = f
    return {"frequency": frequency, "omega": rest, "branch_frequency": branch, "status": 0}


SCENES = {
    "prescribed": simulate_prescribed,
    "torque": simulate_torque,
    "modes": simulate_modes,
}


def simulate(scene: str, inputs: Mapping, **options) -> dict:
    """Run one case of ``scene`` (a key of ``SCENES``); options as the scene's function.

    With ``inputs['tolerance']`` set, N and dt are chosen for the case (``tolerance``).
    """
    if inputs.get("tolerance"):
        from hubrod_sweep.tolerance import (
            controller as tolerance,  # imported here: tolerance imports scenes
        )

        return tolerance.simulate(scene, inputs, **options)
    return SCENES[scene](inputs, **options)
