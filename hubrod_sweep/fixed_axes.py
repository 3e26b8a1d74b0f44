"""The prescribed scene by the "modal" method: exact modal propagation in fixed axes.

Numpy side of ``kernels.fixed_axes``: the eigen-decomposition of (K0, M), the output rows
in modal coordinates, and the packing of the kernel's arrays into the outputs of
``scenes.simulate_prescribed`` (same keys and shapes), so that the method can sit next to
rk4 and newmark in the scene's method table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

# scenes is imported as a module (names looked up at call time) so that scenes itself may
# import this module at its top for its method table without a circular-import failure
from hubrod_sweep import modal, scenes
from hubrod_sweep.kernels.fixed_axes import modal_solve, profile_samples


@dataclass(frozen=True)
class ModalBasis:
    """M-orthonormal modes of (K0, M) and the outputs expressed in them.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Natural frequencies at rest, ascending.
    phi : ndarray, shape (N, N)
        Eigenvectors as columns, phi^T M phi = I, phi^T K0 phi = diag(omega^2).
    phi_a : ndarray, shape (N,)
        phi^T a.
    out_rows : ndarray, shape (2, N)
        (tip, root_moment) @ phi: row r gives tip / root moment of (c + i e) from
        eta e^{-i theta}.
    """

    omega: np.ndarray
    phi: np.ndarray
    phi_a: np.ndarray
    out_rows: np.ndarray


def modal_basis(model: modal.RodModel) -> ModalBasis:
    """Eigen-decomposition of the rod model for ``kernels.fixed_axes.modal_solve``."""
    w2, phi = eigh(model.K0, model.M)
    return ModalBasis(
        omega=np.sqrt(np.clip(w2, 0.0, None)),
        phi=phi,
        phi_a=phi.T @ model.a,
        out_rows=np.vstack([model.tip, model.root_moment]) @ phi,
    )


def simulate_prescribed_modal(
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: modal.RodModel | None = None,
) -> dict:
    """One case of the prescribed scene by exact modal propagation in fixed axes.

    Same inputs and outputs as ``scenes.simulate_prescribed``; ``inputs['dt']`` is the
    largest step (any size is stable; steps also land on every sample time and on T, 2T,
    3T), so ``scenes.step_size``'s RK4 limit does not apply. ``inputs['method']`` is not
    read.

    Returns
    -------
    dict of name -> ndarray: tau (n_save,), tip_v, tip_w, root_mv, root_mw, gamma
    (n_save,), their ``*_max`` summaries (scalars), ``status``; with ``with_modal`` also
    c, e (n_save, N); with ``full_state`` the state y = (c, e, c', e') as ``state``
    (n_save, 4N).
    """
    model = model or scenes.build_model(inputs)
    basis = modal_basis(model)
    n = model.n
    gamma0, T = float(inputs["gamma0"]), float(inputs["T"])
    dt = float(inputs["dt"])
    grid = scenes.time_grid(
        float(inputs["t_end"]), float(inputs["save_dt"]), dt, breakpoints=(T, 2.0 * T, 3.0 * T)
    )
    n_rows = basis.out_rows.shape[0]
    samples = np.full((grid.tau.size, 2 * n_rows), np.nan)
    peaks = np.zeros(2 * n_rows)
    keep_states = with_modal or full_state
    states = np.full((grid.tau.size if keep_states else 0, 4, n), np.nan)
    status = modal_solve(
        basis.omega,
        basis.phi_a,
        basis.out_rows,
        gamma0,
        T,
        float(inputs["delta"]),
        grid.nodes,
        grid.save_rows,
        dt,
        n_rows,
        scenes.DIVERGENCE_BOUND,
        samples,
        peaks,
        states,
    )
    # samples' columns are (Re, Im) of (tip, root moment): the order of MONITORED
    out = {name: samples[:, i] for i, name in enumerate(scenes.MONITORED)}
    out.update({f"{name}_max": peaks[i] for i, name in enumerate(scenes.MONITORED)})
    gamma = np.empty(grid.tau.size)
    theta = np.empty(grid.tau.size)
    profile_samples(grid.tau, gamma0, T, gamma, theta)
    if keep_states:
        rot = np.exp(-1j * theta)[:, None]
        eta = states[:, 0] + 1j * states[:, 1]
        deta = states[:, 2] + 1j * states[:, 3]
        # c + i e = phi eta e^{-i theta}; c' + i e' = phi (eta' - i gamma eta) e^{-i theta}
        pos = (eta @ basis.phi.T) * rot
        vel = ((deta - 1j * gamma[:, None] * eta) @ basis.phi.T) * rot
        if with_modal:
            out["c"], out["e"] = pos.real, pos.imag
        if full_state:
            out["state"] = np.hstack([pos.real, pos.imag, vel.real, vel.imag])
    out["status"] = int(status)
    out["gamma"] = gamma
    out["tau"] = grid.tau
    # the same linear-range flag as the other methods (idempotent if the caller applies it)
    return scenes.flag_linear_limit(out)
