"""Modal bases of rod models for the modal method: one, or a stack of many.

A basis is what the batch kernel needs of a rod (``kernels.modal.batch``): its natural
frequencies at rest, Phi^T a and the output rows R Phi. ``modal_basis`` solves any model
(Cholesky + eigh, ``kernels.dense_modes.modal_decoupling``); ``galerkin_bases`` solves a
whole stack of Galerkin rods at once from the secular equation of their rank-one mass
(``kernels.bases.galerkin_bases``), each with its own N.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from hubrod_sweep.kernels.bases import galerkin_bases as bases_kernel
from hubrod_sweep.kernels.bases import shape_values
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.model import rod


@dataclass(frozen=True)
class ModalBasis:
    """M-orthonormal modes of (K0, M) and the outputs expressed in them.

    ``omega`` (N,): natural frequencies at rest, ascending; ``phi`` (N, N): eigenvectors as
    columns, phi^T M phi = I, phi^T K0 phi = diag(omega^2); ``phi_a`` (N,): phi^T a;
    ``out_rows`` (2, N): (tip, root_moment) @ phi, row r gives tip / root moment of (c + i e)
    from eta e^{-i theta}.
    """

    omega: np.ndarray
    phi: np.ndarray
    phi_a: np.ndarray
    out_rows: np.ndarray


@dataclass(frozen=True)
class Bases:
    """Several ModalBasis stacked along a first axis of length m (what the batch kernel takes).

    Bases of fewer modes than the largest N are padded with zeros; ``n_modes`` (m,) says how
    many of the N entries of each are real (the kernel computes no others).
    """

    omega: np.ndarray
    phi: np.ndarray
    phi_a: np.ndarray
    out_rows: np.ndarray
    n_modes: np.ndarray

    def __len__(self) -> int:
        return self.omega.shape[0]

    def __getitem__(self, i: int) -> ModalBasis:
        n = int(self.n_modes[i])
        return ModalBasis(
            self.omega[i, :n], self.phi[i, :n, :n], self.phi_a[i, :n], self.out_rows[i, :, :n]
        )

    @classmethod
    def stack(cls, parts: Sequence[ModalBasis | Bases]) -> Bases:
        """Concatenate single bases and stacks, in order (padded to the largest N)."""
        stacks = [p if isinstance(p, Bases) else _single(p) for p in parts]
        if len(stacks) == 1:
            return stacks[0]
        n = max(b.omega.shape[1] for b in stacks)
        return cls(
            omega=np.concatenate([_pad(b.omega, n) for b in stacks]),
            phi=np.concatenate([_pad(_pad(b.phi, n), n, axis=1) for b in stacks]),
            phi_a=np.concatenate([_pad(b.phi_a, n) for b in stacks]),
            out_rows=np.concatenate([_pad(b.out_rows, n) for b in stacks]),
            n_modes=np.concatenate([b.n_modes for b in stacks]),
        )


def _single(basis: ModalBasis) -> Bases:
    """One basis as a stack of one."""
    return Bases(
        omega=np.atleast_1d(basis.omega)[None],
        phi=basis.phi[None],
        phi_a=basis.phi_a[None],
        out_rows=basis.out_rows[None],
        n_modes=np.array([basis.omega.size], dtype=np.int64),
    )


def _pad(x: np.ndarray, n: int, axis: int = -1) -> np.ndarray:
    """``x`` padded with zeros to length n along ``axis``."""
    size = x.shape[axis]
    if size == n:
        return x
    shape = list(x.shape)
    shape[axis] = n
    out = np.zeros(shape)
    index = [slice(None)] * x.ndim
    index[axis] = slice(0, size)
    out[tuple(index)] = x
    return out


def modal_basis(model: rod.RodModel) -> ModalBasis:
    """Eigen-decomposition of one rod model (``dense_modes.modal_decoupling``)."""
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    return ModalBasis(
        omega=np.sqrt(np.clip(w2, 0.0, None)),
        phi=phi,
        phi_a=phi_a,
        out_rows=np.vstack([model.tip, model.root_moment]) @ phi,
    )


def galerkin_bases(alpha: np.ndarray, beta: np.ndarray, n: int | np.ndarray) -> Bases:
    """Bases of m Galerkin models at once (``kernels.bases``), ``n`` modes each or per model.

    As scipy's generalised solver does for one model: M = L L^T (Cholesky), the ordinary
    symmetric problem of C = L^-1 K0 L^-T, eigenvectors phi = L^-T y. This keeps the
    smallest frequencies accurate to ~1e-11 at N = 40 and alpha = 100, where the symmetric
    form M^-1/2 K0 M^-1/2 loses 3e-7 of omega_1. Each model's result is independent of the
    others in the stack (no matrix products across it; models of fewer modes are padded
    with zeros), so chunking changes no bit.
    """
    alpha = np.ascontiguousarray(alpha, dtype=float).reshape(-1)
    beta = np.ascontiguousarray(beta, dtype=float).reshape(-1)
    m = alpha.size
    n_modes = np.full(m, n, dtype=np.int64) if np.ndim(n) == 0 else np.asarray(n, np.int64)
    n_max = int(n_modes.max())
    u = np.empty((m, n_max))
    shape_values(beta, *rod.mode_constants(n_max), u)
    k0, integrals, _, _ = rod.bare_rod(n_max)
    rows = bare_rows(n_max)
    padded = bool((n_modes < n_max).any())
    empty = np.zeros if padded else np.empty
    out = Bases(
        omega=empty((m, n_max)),
        phi=empty((m, n_max, n_max)),
        phi_a=empty((m, n_max)),
        out_rows=empty((m, rows.shape[0], n_max)),
        n_modes=n_modes,
    )
    bases_kernel(
        alpha, n_modes, u, k0, integrals, rows, out.omega, out.phi, out.phi_a, out.out_rows
    )
    return out


@cache
def bare_rows(n: int) -> np.ndarray:
    """The output rows (tip, root moment) of the bare rod's N modes, shape (2, N)."""
    _, _, tip, root_moment = rod.bare_rod(n)
    rows = np.vstack([tip, root_moment])
    rows.setflags(write=False)
    return rows
