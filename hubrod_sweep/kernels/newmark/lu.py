"""Small dense LU factorisation with partial pivoting, for Newmark's Newton iteration.

Written out so a factorisation can be reused across Newton iterations (chord method).
"""

from __future__ import annotations

from hubrod_sweep.kernels.jit import kernel


@kernel
def lu_factor(Amat, piv):
    """Factorise ``Amat`` (shape (n, n)) in place, pivots into ``piv``; False if singular."""
    n = Amat.shape[0]
    for k in range(n):
        p = k
        big = abs(Amat[k, k])
        for i in range(k + 1, n):
            if abs(Amat[i, k]) > big:
                big = abs(Amat[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = Amat[k, j]
                Amat[k, j] = Amat[p, j]
                Amat[p, j] = tmp
        inv = 1.0 / Amat[k, k]
        for i in range(k + 1, n):
            Amat[i, k] *= inv
            f = Amat[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    Amat[i, j] -= f * Amat[k, j]
    return True


@kernel
def lu_solve(LU, piv, x):
    """Solve LU x = rhs in place (``x`` holds the right-hand side on entry)."""
    n = LU.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= LU[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= LU[i, j] * x[j]
        x[i] = s / LU[i, i]
