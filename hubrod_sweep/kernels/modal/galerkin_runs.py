"""Runs of Galerkin rods by the modal method in one call: bases, tables and the solve.

``methods.modal.run_batch`` groups a chunk's cases (distinct rods, distinct profiles) and
then makes three kernel calls (``bases.galerkin_bases``, ``forcing_tables.profile_tables``,
``batch.modal_batch_solve``) with their arrays allocated in numpy; for a chunk of a sweep
that Python is shared by many cases. Tolerance mode's runs of one case (a few N, three time
grids, several calls a case) know their rods and grids already, and for them the Python
around the three kernels cost as much as the kernels themselves. Here the three are one
call: the same kernels, in the same order, on the same inputs, so every number is the
one ``run_batch`` computes.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.bases import galerkin_bases, shape_values
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.batch import modal_batch_solve
from hubrod_sweep.kernels.modal.forcing_tables import profile_tables

# Output rows of a basis: tip and root moment (both monitored), in ``scenes.MONITORED``
# order; their samples and peaks have a (Re, Im) column each.
N_ROWS = 2


@kernel
def galerkin_runs(
    alpha, beta, n_modes, lam, sigma, growth, k0, integrals, rows,
    gamma0, T, t_end, save_dt, dt, node_merge,
    basis_of, profile_of, delta, monitor, bound, want_samples,
):  # fmt: skip
    """Run cases of one Galerkin rod (at several N) from rest by the modal method.

    Parameters
    ----------
    alpha, beta : float
        The rod's mass ratio and mass position.
    n_modes : ndarray of int, shape (n_basis,)
        The distinct numbers of modes, at most N.
    lam, sigma, growth : ndarray, shape (N,)
        ``modal.mode_constants(N)``.
    k0, integrals : ndarray, shape (N,)
        lambda_i^4 and int phi_i (``modal.bare_rod(N)``).
    rows : ndarray, shape (N_ROWS, N)
        The bare rod's output rows (tip, root moment).
    gamma0, T, t_end, save_dt, dt : ndarray, shape (n_prof,)
        The distinct profiles and time grids (``methods.modal.PROFILE_KEYS``).
    node_merge : float
        ``scenes.NODE_MERGE``.
    basis_of, profile_of : ndarray of int, shape (n_cases,)
        Rod and profile of each case.
    delta : float
        Eccentricity.
    monitor : ndarray of bool, shape (n_cases,)
        Cases whose outputs are watched at every step (``modal_batch_solve``'s n_peak).
    bound : float
        Divergence bound.
    want_samples : bool
        Store the outputs at the samples.

    Returns
    -------
    samples : ndarray, shape (n_cases, n_save or 0, 2 N_ROWS)
        (Re, Im) of tip and root moment at the samples (NaN after a case's own).
    peaks : ndarray, shape (n_cases, 2 N_ROWS + 1)
        As ``modal_batch_solve`` fills them, the root moment's modulus last.
    status : ndarray of int, shape (n_cases,)
    tau, gamma, gamma_dot : ndarray, shape (n_prof, n_save)
        Each profile's sample times and speed there.
    residual : ndarray, shape (n_cases,)
        The free vibration's tip amplitude from each case's end state
        (``modal_batch_solve``).
    """
    n = lam.shape[0]
    n_basis = n_modes.shape[0]
    u = np.empty((n_basis, n))
    shape_values(np.full(n_basis, beta), lam, sigma, growth, u)
    omega = np.zeros((n_basis, n))
    phi = np.zeros((n_basis, n, n))
    phi_a = np.zeros((n_basis, n))
    out_rows = np.zeros((n_basis, N_ROWS, n))
    galerkin_bases(
        np.full(n_basis, alpha), n_modes, u, k0, integrals, rows, omega, phi, phi_a, out_rows
    )
    tables = profile_tables(gamma0, T, t_end, save_dt, dt, node_merge, False)
    n_steps, n_h, h_unique, hid, save, data, rot, gam, tau, gamma, gamma_dot, _ = tables
    m = basis_of.shape[0]
    samples = np.full((m, tau.shape[1] if want_samples else 0, 2 * N_ROWS), np.nan)
    peaks = np.zeros((m, 2 * N_ROWS + 1))  # (and the root moment's modulus)
    status = np.zeros(m, dtype=np.int64)
    states = np.empty((m, 0, 4, n))
    n_peak = np.zeros(m, dtype=np.int64)
    residual = np.empty(m)
    for c in range(m):
        n_peak[c] = N_ROWS if monitor[c] else 0
    modal_batch_solve(
        n_modes, omega, phi_a, out_rows, basis_of, profile_of, np.full(m, delta),
        n_steps, n_h, h_unique, hid, save, data, rot, gam,
        n_peak, bound, samples, peaks, status, states, residual,
    )  # fmt: skip
    return samples, peaks, status, tau, gamma, gamma_dot, residual
