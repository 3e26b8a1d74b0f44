"""The RK4 step of the prescribed scene in M-orthonormal modal coordinates.

With c = phi z, e = phi s (phi^T M phi = I, phi^T K0 phi = diag(omega^2), from
``dense_modes.modal_decoupling``), after M^-1 every gyroscopic, centrifugal and Euler term
of eq. (26) is a scalar times the identity, so the 4N equations fall apart into N
independent ones:
    z_k'' =  2 gamma s_k' - (omega_k^2 - gamma^2) z_k + gamma' s_k + gamma^2 delta (phi^T a)_k
    s_k'' = -2 gamma z_k' - (omega_k^2 - gamma^2) s_k - gamma' z_k - gamma' delta (phi^T a)_k
RK4 commutes with a constant linear change of variables, so this is RK4 on the coupled
form to round-off, with the same stability limit; a stage costs O(N), not O(N^2), and
each mode's four numbers stay in registers through the whole step.
"""

from __future__ import annotations

import numpy as np

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.rk4.stages import flushed, rk4_update

# Blocks (z, s, z', s') of the modal state, N entries each.
N_BLOCKS = 4


@kernel(inline=True)
def prescribed_step(h, h6, forcing_1, forcing_2, forcing_4, w2, dp, yq, yv):
    """One RK4 step of every mode, in place: yq = (z, s), yv = (z', s') as rows (shape (2, N)).

    ``forcing_1``, ``forcing_2``, ``forcing_4``: (gamma, gamma') at t (stage 1), t + h/2
    (stages 2, 3) and t + h (stage 4); ``dp``: delta phi^T a; ``h6`` = h / 6.
    """
    hh = 0.5 * h
    g1, gd1 = forcing_1
    g2, gd2 = forcing_2
    g4, gd4 = forcing_4
    # per stage: 2 gamma (Coriolis), gamma^2 (centrifugal), gamma' (Euler)
    cor1, cen1 = 2.0 * g1, g1 * g1
    cor2, cen2 = 2.0 * g2, g2 * g2
    cor4, cen4 = 2.0 * g4, g4 * g4
    # one mode at a time, the whole step in scalars (nothing is stored between stages)
    for k in range(w2.shape[0]):
        x = yq[0, k]
        s = yq[1, k]
        u = yv[0, k]
        v = yv[1, k]
        f = dp[k]
        # stage 1 at (t, y)
        w = w2[k] - cen1
        du1 = cor1 * v - w * x + gd1 * s + cen1 * f
        dv1 = -cor1 * u - w * s - gd1 * x - gd1 * f
        # stage 2 at (t + h/2, y + h/2 k1)
        x2 = x + hh * u
        s2 = s + hh * v
        u2 = u + hh * du1
        v2 = v + hh * dv1
        w = w2[k] - cen2
        du2 = cor2 * v2 - w * x2 + gd2 * s2 + cen2 * f
        dv2 = -cor2 * u2 - w * s2 - gd2 * x2 - gd2 * f
        # stage 3 at (t + h/2, y + h/2 k2)
        x3 = x + hh * u2
        s3 = s + hh * v2
        u3 = u + hh * du2
        v3 = v + hh * dv2
        du3 = cor2 * v3 - w * x3 + gd2 * s3 + cen2 * f
        dv3 = -cor2 * u3 - w * s3 - gd2 * x3 - gd2 * f
        # stage 4 at (t + h, y + h k3)
        x4 = x + h * u3
        s4 = s + h * v3
        u4 = u + h * du3
        v4 = v + h * dv3
        w = w2[k] - cen4
        du4 = cor4 * v4 - w * x4 + gd4 * s4 + cen4 * f
        dv4 = -cor4 * u4 - w * s4 - gd4 * x4 - gd4 * f
        yq[0, k], yq[1, k], yv[0, k], yv[1, k] = flushed(
            rk4_update(x, u, u2, u3, u4, h6),
            rk4_update(s, v, v2, v3, v4, h6),
            rk4_update(u, du1, du2, du3, du4, h6),
            rk4_update(v, dv1, dv2, dv3, dv4, h6),
        )


@kernel
def modal_probe(probe, phi):
    """Output rows on the modal state (z, s, z', s'): probe @ blockdiag(phi, phi, phi, phi).

    Parameters
    ----------
    probe : ndarray, shape (n_out, 4N)
        Rows on y = (c, e, c', e'), with c = phi z, e = phi s.
    phi : ndarray, shape (N, N)

    Returns
    -------
    ndarray, shape (n_out, 4N)
        A block of zeros stays exactly zero, so each row keeps its support
        (``output.row_support``).
    """
    n = phi.shape[0]
    n_out = probe.shape[0]
    out = np.zeros((n_out, N_BLOCKS * n))
    for r in range(n_out):
        for block in range(N_BLOCKS):
            o = block * n
            for j in range(n):
                acc = 0.0
                for i in range(n):
                    acc += probe[r, o + i] * phi[i, j]
                out[r, o + j] = acc
    return out
