"""The residual vibration: the tip amplitude of the free vibration once the motion has ended.

After the motion ends (the prescribed hub at rest from 3T, the torque off from T) the rod
vibrates freely. In the linear model that vibration is a sum of modes of constant amplitude,
so the largest tip deflection it ever reaches (the supremum over time, the modes' phases
being independent) is the sum over modes of each mode's largest tip deflection. It follows
from the state at any time after the end (``docs/model.md``, "Residual vibration"):

- prescribed scene: the hub is at rest, so the rotating frame is fixed; in the modes of
  (K0, M) each mode whirls forward and backward at omega_k, and its tip traces an ellipse
  of semi-major axis |tip_k| (|A_k| + |B_k|) (``kernels.modal.batch.free_tip_amplitude``,
  which the modal method evaluates in its kernels);
- torque scene: the angular momentum is zero from T on, so linearised about rest the hub's
  speed is gamma = -delta a.e' / J0 and the tangential motion is free in the modes of
  (K0, M - delta^2 a a^T / J0) (the hub recoils), the radial one in those of (K0, M). The two
  directions then have different frequencies, and the supremum of |v + i w| is the hypot of
  the radial and tangential sums.

These functions take a run's end state: physical (the time-stepped methods'), or, for many
runs at once, in the rod's modes (the exponential method's batch).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.status import LINEAR_LIMIT, OK
from hubrod_sweep.model import rod
from hubrod_sweep.scenes.outputs import Scene

# Relative slack on "the run reaches the end of the motion" (t_end = 3T given in decimals).
END_SLACK = 1e-12


def reached(t_last, end):
    """Whether runs that stop at ``t_last`` reach the end of their motion ``end`` (within
    END_SLACK; scalars or arrays)."""
    return t_last >= end * (1.0 - END_SLACK)


def motion_ended(scene: Scene, inputs: Mapping, t_last: float) -> bool:
    """Whether time ``t_last`` is at or after the end of the case's motion (its last
    breakpoint: 3T prescribed, T torque)."""
    ends = scene.breakpoints(inputs)
    return not ends or bool(reached(t_last, max(ends)))


def _in_modes(model: rod.RodModel, blocks) -> tuple[np.ndarray, ...]:
    """omega, Phi^T a, the tip row (tip @ Phi) and ``blocks`` (physical vectors) in the rod's
    M-orthonormal modes (K0 Phi = M Phi omega^2, Phi^T M Phi = I): x = Phi^T M x_physical."""
    w2, phi, pa = modal_decoupling(model.M, model.K0, model.a)
    to_modes = phi.T @ model.M
    omega = np.sqrt(np.maximum(w2, 0.0))
    return omega, pa, model.tip @ phi, *(to_modes @ b for b in blocks)


def prescribed_residual(model: rod.RodModel, state: np.ndarray) -> float:
    """Residual tip amplitude from a state (c, e, c', e') with the hub at rest: the sum over
    modes of |tip_k| (|A_k| + |B_k|) (``kernels.modal.batch.free_tip_amplitude``)."""
    n = model.n
    z = state[:n] + 1j * state[n : 2 * n]
    z_dot = state[2 * n : 3 * n] + 1j * state[3 * n :]
    omega, _, tip_row, q, q_dot = _in_modes(model, (z, z_dot))
    forward = np.abs(q - 1j * q_dot / omega)
    backward = np.abs(q + 1j * q_dot / omega)
    return float(0.5 * np.sum(np.abs(tip_row) * (forward + backward)))


def rigid_inertia(model: rod.RodModel, inputs: Mapping) -> float:
    """J0 = eta_h + eta_1 + delta^2 m_t: the hub's and rigid rod's inertia."""
    return float(inputs["eta_h"]) + float(inputs["eta_1"]) + float(inputs["delta"]) ** 2 * model.m_t


def torque_residual(model: rod.RodModel, delta: float, j0: float, state: np.ndarray) -> float:
    """Residual tip amplitude from a state (theta, c, e, gamma, c', e') after the pulse;
    ``j0``: ``rigid_inertia`` (``torque_modal_residuals`` of the state in the rod's modes)."""
    n = model.n
    c, e = state[1 : 1 + n], state[1 + n : 1 + 2 * n]
    c_dot, e_dot = state[2 + 2 * n : 2 + 3 * n], state[2 + 3 * n :]
    omega, pa, tip_row, *modal = _in_modes(model, (c, e, c_dot, e_dot))
    one = np.stack(modal)[None]
    recoil = np.array([delta**2 / j0])
    return float(torque_modal_residuals(one, omega[None], pa[None], tip_row[None], recoil)[0])


def torque_modal_residuals(modal_state, omega, pa, tip_row, recoil) -> np.ndarray:
    """``torque_residual`` of m runs at once, from their states in the rod's M-orthonormal
    modes (K0 phi = M phi omega^2, phi^T M phi = I: c = phi x, e = phi s).

    ``modal_state`` (m, 4, N): x, s, x', s' after the pulse; ``omega``, ``pa`` (phi^T a),
    ``tip_row`` (tip @ phi) (m, N); ``recoil`` (m,): delta^2 / J0. The radial modes are the
    rod's own; the tangential ones, of (K0, M - delta^2 a a^T / J0), are those of (diag
    omega^2, I - recoil pa pa^T) in these coordinates, solved as scipy's generalised solver
    does (Cholesky of the mass, then the ordinary symmetric problem), for all runs in one
    batched call.
    """
    x, s, x_dot, s_dot = (modal_state[:, j] for j in range(4))
    radial = np.sum(np.abs(tip_row) * np.hypot(x, x_dot / omega), axis=1)
    n = omega.shape[1]
    mass = np.eye(n) - recoil[:, None, None] * pa[:, :, None] * pa[:, None, :]
    lower = np.linalg.cholesky(mass)
    inverse = np.linalg.inv(lower)
    stiffness = (inverse * (omega**2)[:, None, :]) @ np.swapaxes(inverse, 1, 2)
    w2, z = np.linalg.eigh(stiffness)
    shapes = np.swapaxes(inverse, 1, 2) @ z  # (the tangential modes in the rod's)
    # q = shapes^T mass s = z^T lower^T s
    back = np.swapaxes(lower, 1, 2)
    q = np.einsum("mjk,mj->mk", z, np.einsum("mij,mj->mi", back, s))
    q_dot = np.einsum("mjk,mj->mk", z, np.einsum("mij,mj->mi", back, s_dot))
    tip = np.abs(np.einsum("mj,mjk->mk", tip_row, shapes))
    tangential = np.sum(tip * np.hypot(q, q_dot / np.sqrt(np.maximum(w2, 0.0))), axis=1)
    return np.hypot(radial, tangential)


def residual_of_run(
    scene: Scene, inputs: Mapping, tau: np.ndarray, status: int, last_state, amplitude
) -> float:
    """``amplitude(last_state)`` (``prescribed_residual`` or ``torque_residual`` bound to the
    case), or NaN if the run failed, stopped before the motion ended or is not finite."""
    if status not in (OK, LINEAR_LIMIT) or not motion_ended(scene, inputs, float(tau[-1])):
        return float("nan")
    if not np.all(np.isfinite(last_state)):
        return float("nan")
    return amplitude(last_state)
