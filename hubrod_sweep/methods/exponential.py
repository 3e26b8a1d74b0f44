"""The torque scene by the "exponential" method: Krogstad's ETDRK4 in fixed axes.

Numpy side of ``kernels.exponential``: the rod's M-orthonormal modes, the stability
check of the step, and the packing of the kernel's samples into the other methods' outputs.
A whole chunk runs in one call of ``exponential_batch.run_batch``.

The step has no limit from the highest mode (the oscillators are propagated exactly). It
has one from the hub-rod coupling, which the stages treat explicitly: the map of one step
linearised at rest (``kernels.exponential.krogstad.linear_step_map``) must not grow over the
run, checked before the run (``check_growth``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hubrod_sweep import columns
from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.bases import rank_one_basis
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.exponential.krogstad import linear_step_map
from hubrod_sweep.kernels.exponential.solve import (
    ANCHOR_EVERY,
    N_SAMPLE_HEAD,
    torque_exponential_solve,
)
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod
from hubrod_sweep.model.recent import RecentValues
from hubrod_sweep.scenes import common, residual, torque
from hubrod_sweep.scenes.outputs import PEAK_NAMES

# Growth the linearised step may have over a run (|largest eigenvalue|^n_steps): a stable
# step's coupled modes are neutral to about 1e-12 per step, an unstable one's grow by >= 1e-3.
GROWTH_MAX = 2.0
# Largest turn of the hub per step (rad) at the largest speed the torque can give it. The
# check at rest does not see the coupling at speed: a light hub driven past the rod's
# first frequency (``studies/hard/light_hub.toml``, eta_h = 0.01, speed up to 17) diverged
# at dt = 0.01 (a bound of 0.58 rad per step, 0.17 turned) and ran at 0.005 (0.29).
MAX_TURN = 0.5
# Perturbation that linearises the step: its O(eps^2) terms vanish against it to round-off
# (and stay far above the smallest normal float).
LINEARISE_EPS = 1e-100
# Relative margin by which a chunk's bounds (``steps_clear``) must clear the limits: nearer,
# the case's own check decides.
BOUND_SLACK = 1e-9
MODEL_KEYS = ("model", "alpha", "beta", "N")  # fix a rod and its modes


# The eigenvalues need not be computed when the coupling is weak. With
# G = sum_k delta^2 phi_a,k^2 / J_eff min(1, (omega_k h / 2)^2) (the rod's inertia that
# follows the hub within a step, against the hub's), the growth per step rho - 1 was at
# most 0.037 G^2 for G <= 3e-3 and 0.13 G^2 for G <= 1e-2, on 1000 random cases (alpha
# 0-20, beta 0.05-1, delta 0-0.5, eta_h 0.1-30, N 2-32, h 0.003-1), and up to 0.008 (a step
# that blows up) just above; so up to COUPLING_SKIP the growth is taken as RATE_FACTOR G^2
# (4x the worst seen). Heavy hubs are far below it (Fig. 8: G = 3e-5 at h = 0.05).
COUPLING_SKIP = 1e-2
RATE_FACTOR = 0.5


def coupling_strength(h: float, omega, pa, delta: float, j_eff: float) -> float:
    """G of COUPLING_SKIP: how much of the rod's inertia a step couples to the hub's."""
    share = np.minimum(1.0, (np.asarray(omega) * (0.5 * h)) ** 2)
    return float(delta**2 * np.sum(np.asarray(pa) ** 2 * share) / j_eff)


def spectral_radius(h: float, omega, pa, prm, j0: float) -> float:
    """Largest |eigenvalue| of one step's map linearised at rest (tangential part)."""

    def radius() -> float:
        step_map = linear_step_map(float(h), omega, pa, prm, float(j0), LINEARISE_EPS)
        return float(np.abs(np.linalg.eigvals(step_map)).max())

    key = (float(h), omega.tobytes(), pa.tobytes(), prm.tobytes(), float(j0))
    return _RADII.get(key, radius)


# Recent spectral radii and modal bases (tolerance mode checks a step, then runs it; a
# model's modes serve all its runs). A basis is kept with its model, so its id stays unique.
_RADII = RecentValues(64)
# A mass matrix within this of I + v v^T (relative) is taken as rank-one (the Galerkin
# rod's M = I + alpha phi(beta) phi(beta)^T, formed to round-off).
RANK_ONE_TOL = 1e-14
_MODES = RecentValues(16)


def rod_modes(model: rod.RodModel):
    """(omega, phi, phi_a, rows (2, N): the tip and root-moment rows) of the model's
    M-orthonormal modes, reused for a recent model.

    A Galerkin rod (K0 = diag(k), M = I + v v^T) by the secular equation of its rank-one mass,
    with its projections in the same kernel call (``bases.rank_one_basis``, O(N^2)); any other
    model by Cholesky and eigh.
    """

    def basis():
        m = model
        out = np.empty((m.n + 4, m.n))
        if rank_one_basis(m.M, m.K0, m.a, m.tip, m.root_moment, RANK_ONE_TOL, out):
            return m, (out[0], out[4:], out[1], out[2:4])
        w2, phi, pa = modal_decoupling(m.M, m.K0, m.a)
        return m, (np.sqrt(np.maximum(w2, 0.0)), phi, pa, np.stack([m.tip, m.root_moment]) @ phi)

    return _MODES.get(id(model), basis)[1]


def coupling_bound(delta: float, eta: float, m_t: float) -> float:
    """delta^2 m_t / eta, a bound of G of COUPLING_SKIP at every N of a Galerkin rod.

    sum_k phi_a,k^2 = a^T M^-1 a, the M-norm of the uniform translation's projection on the
    N modes, is at most its whole norm m_t (Bessel), and J_eff >= eta = eta_H + eta_1.
    """
    return delta**2 * m_t / eta


def stable_at_any_n(
    h: float, n_steps: int, e0: float, t_pulse: float, eta: float, coupling: float
) -> bool:
    """Whether ``check_growth`` passes the step h at every N, without building any modes: the
    turn limit does not depend on N (the speed bound is at most |E0| T / (pi eta)), and within
    the weak-coupling skip by ``coupling_bound`` no N needs the eigenvalues.
    """
    if h * abs(e0) * t_pulse / (math.pi * eta) > MAX_TURN:
        return False
    return _weak_enough(coupling, n_steps)


def _weak_enough(g: float, n_steps: int) -> bool:
    """Whether a coupling G lets the eigenvalues be skipped: G <= COUPLING_SKIP and its
    growth bound RATE_FACTOR G^2 per step within GROWTH_MAX over the run."""
    return g <= COUPLING_SKIP and n_steps * RATE_FACTOR * g**2 <= math.log(GROWTH_MAX)


def check_growth(h: float, n_steps: int, omega, pa, prm, j0: float) -> None:
    """Raise ``StabilityError`` if the step h would grow over n_steps steps, or if
    it would turn the hub by more than MAX_TURN per step at the largest speed the torque
    can give it (|E0| T / pi over J_eff, as ``step_limits.fastest_rate``)."""
    speed = abs(prm[layout.P_AMP]) * prm[layout.P_T] / (math.pi * prm[layout.P_JEFF])
    if h * speed > MAX_TURN:
        problem = (
            f"the hub may turn by up to {h * speed:.3g} rad per step (speed ratio up to "
            f"{speed:.4g}), more than the exponential method's {MAX_TURN} rad; the largest "
            f"dt is {MAX_TURN / speed:.6g}"
        )
        raise StabilityError("time.dt", h, problem)
    weak = coupling_strength(h, omega, pa, prm[layout.P_DELTA], prm[layout.P_JEFF])
    if _weak_enough(weak, n_steps):
        return
    rho = spectral_radius(h, omega, pa, prm, j0)
    if n_steps * math.log(max(rho, 1.0)) <= math.log(GROWTH_MAX):
        return
    problem = (
        f"the exponential method's step grows by {rho:.6g} per step here (a light hub "
        f"against the rod's inertia: eta_h + eta_1 + delta^2 m_t = {j0:.4g}, J_eff = "
        f"{prm[layout.P_JEFF]:.4g}); use a smaller dt or method = 'rk4'"
    )
    raise StabilityError("time.dt", h, problem)


@dataclass(frozen=True)
class Prepared:
    """What the kernel needs of one case's rod and drive, whatever the step and samples.

    omega, pa: rest frequencies and phi^T a, (N,); phi: the modes, (N, N); tip_row, root_row:
    the tip and root-moment rows on the modes, (N,); prm: E0, T, delta, J_eff (``layout``);
    j0: eta_H + eta_1 + delta^2 m_t; model: the rod.
    """

    omega: np.ndarray
    phi: np.ndarray
    pa: np.ndarray
    tip_row: np.ndarray
    root_row: np.ndarray
    prm: np.ndarray
    j0: float
    model: rod.RodModel


def prepare(inputs: Mapping, model: rod.RodModel) -> Prepared:
    """The kernel's inputs of a case that do not depend on its step or samples."""
    T, delta = float(inputs["T"]), float(inputs["delta"])
    omega, phi, pa, rows = rod_modes(model)
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_AMP], prm[layout.P_T], prm[layout.P_DELTA] = float(inputs["E0"]), T, delta
    eta = float(inputs["eta_h"]) + float(inputs["eta_1"])
    # J_eff = eta + delta^2 (m_t - a^T M^-1 a), and a^T M^-1 a = phi_a . phi_a (phi^T M phi
    # = I): no solve (``scenes.torque_j_eff`` is the same to round-off)
    prm[layout.P_JEFF] = eta + delta**2 * (model.m_t - float(pa @ pa))
    j0 = eta + delta**2 * model.m_t
    return Prepared(omega, phi, pa, rows[0], rows[1], prm, j0, model)


def checked_grid(prep: Prepared, t_end: float, save_dt: float, dt: float, grid=None):
    """The time grid of a run with step dt (``grid`` if given), after its step check
    (``check_growth``; raises ``StabilityError``)."""
    if grid is None:
        grid = common.time_grid(t_end, save_dt, dt, (float(prep.prm[layout.P_T]),))
    spans = np.diff(grid.nodes)
    n_steps = int(np.ceil(spans / dt - 1e-9).clip(min=1).sum())
    check_growth(min(dt, float(spans.max())), n_steps, prep.omega, prep.pa, prep.prm, prep.j0)
    return grid


def solve(
    prep: Prepared, grid, dt: float, width: int = N_SAMPLE_HEAD, anchor_every: int = ANCHOR_EVERY
):
    """Run the kernel on a checked grid (``checked_grid``): (samples, peaks, status).

    ``samples`` (n_save, width) are the rows of ``kernels.exponential.solve
    .torque_exponential_solve``. ``anchor_every``: how often the kernel makes cos and sin of
    theta and of the pulse's phase anew by libm (``ANCHOR_EVERY`` there; 1: at every step).
    """
    samples = np.full((grid.tau.size, width), np.nan)
    peaks = np.zeros(len(PEAK_NAMES))
    status = torque_exponential_solve(
        prep.prm, prep.j0, prep.omega, prep.pa, prep.tip_row, prep.root_row, grid.nodes,
        grid.save_rows, dt, common.DIVERGENCE_BOUND, samples, peaks, anchor_every,
    )  # fmt: skip
    return samples, peaks, int(status)


def preflight(inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Check a case's step before running it (``check_growth``); raises StabilityError."""
    prep = prepare(inputs, model or common.build_model(inputs))
    checked_grid(prep, float(inputs["t_end"]), float(inputs["save_dt"]), float(inputs["dt"]))


def simulate(
    scene: str,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """One case of the torque scene by the exponential method (module docstring).

    Same inputs and outputs as ``stepped.simulate_torque``; ``inputs['dt']`` is the largest
    step (steps also land on every sample time and on T). Raises StabilityError if the step
    would grow (``check_growth``).
    """
    model = model or common.build_model(inputs)
    prep = prepare(inputs, model)
    dt = float(inputs["dt"])
    grid = checked_grid(prep, float(inputs["t_end"]), float(inputs["save_dt"]), dt)
    return run_outputs(prep, grid, dt, with_modal, full_state)


def run_outputs(prep: Prepared, grid, dt: float, with_modal=False, full_state=False) -> dict:
    """The outputs of a torque-scene case run on a checked grid."""
    width = N_SAMPLE_HEAD + 4 * prep.omega.shape[0]  # (the modal state: for the residual)
    samples, peaks, status = solve(prep, grid, dt, width)
    return case_outputs(prep, grid, samples, peaks, status, with_modal, full_state)


def case_outputs(
    prep: Prepared, grid, samples, peaks, status: int, with_modal=False, full_state=False
) -> dict:
    """The outputs of a case from its kernel's ``samples`` (with the state; only the last
    row unless ``with_modal`` or ``full_state``), ``peaks`` and ``status``."""
    n = prep.omega.shape[0]
    out = {name: samples[:, i] for i, name in enumerate(common.MONITORED)}
    out.update({name: float(peak) for name, peak in zip(PEAK_NAMES, peaks, strict=True)})
    out["theta"], out["gamma"] = samples[:, 4], samples[:, 5]
    rows = slice(None) if (with_modal or full_state) else slice(-1, None)
    modal_state = samples[rows, N_SAMPLE_HEAD:].reshape(-1, 4, n)
    c, e, c_dot, e_dot = (modal_state[:, j] @ prep.phi.T for j in range(4))
    # y = (theta, c, e, gamma, c', e')
    state = np.hstack([out["theta"][rows, None], c, e, out["gamma"][rows, None], c_dot, e_dot])
    if with_modal:
        out["c"], out["e"] = c, e
    if full_state:
        out["state"] = state
    out["residual_amplitude"] = residual.residual_of_run(
        torque.SCENE, {"T": float(prep.prm[layout.P_T])}, grid.tau, status, state[-1],
        lambda _: float(modal_residuals([prep], modal_state[-1:])[0]),
    )  # fmt: skip
    out["status"] = status
    out["tau"] = grid.tau
    return common.flag_linear_limit(out)


def modal_residuals(preps: list[Prepared], modal_state: np.ndarray) -> np.ndarray:
    """The residual amplitudes of runs from their last states in their rods' modes
    (``modal_state`` (m, 4, N): x, s, x', s'; ``residual.torque_modal_residuals``)."""
    recoil = np.array([float(p.prm[layout.P_DELTA]) ** 2 / p.j0 for p in preps])
    rods = [np.stack([p.omega, p.pa, p.tip_row]) for p in preps]
    omega, pa, tip_row = np.moveaxis(np.stack(rods), 1, 0)
    return residual.torque_modal_residuals(modal_state, omega, pa, tip_row, recoil)


def check_step(scene: str, inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Raise StabilityError if the case's step would grow (``check_growth``)."""
    preflight(inputs, model)


def steps_clear(scene: str, cases: columns.Columns) -> np.ndarray:
    """For each case (columns of inputs): True where ``check_step`` surely passes, from the
    bounds of ``stable_at_any_n`` over the whole chunk at once (no modes; Galerkin rods).

    The run's steps are at most t_end / dt + t_end / save_dt + 3 (each span between nodes
    takes at most one step more than span / dt; the nodes are the samples, T and t_end).
    A case within BOUND_SLACK of a limit is left to ``check_step``.
    """
    m = columns.length(cases)
    value = {k: np.asarray(cases[k], dtype=float) for k in ("E0", "T", "eta_h", "eta_1")}
    dt, t_end, save_dt, delta, alpha = (
        np.asarray(cases[k], dtype=float) for k in ("dt", "t_end", "save_dt", "delta", "alpha")
    )
    eta = value["eta_h"] + value["eta_1"]
    galerkin = np.asarray(cases.get("model", np.full(m, "galerkin"))) == "galerkin"
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = dt * np.abs(value["E0"]) * value["T"] / (math.pi * eta)
        g = coupling_bound(delta, eta, 1.0 + alpha) * (1.0 + BOUND_SLACK)
    n_steps = t_end / dt + t_end / save_dt + 3.0
    growth = n_steps * RATE_FACTOR * g**2
    lim = 1.0 - BOUND_SLACK
    clear = (turn <= MAX_TURN * lim) & (g <= COUPLING_SKIP) & (growth <= math.log(GROWTH_MAX) * lim)
    return galerkin & (eta > 0.0) & clear
