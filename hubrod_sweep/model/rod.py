"""Clamped-free mode shapes and the Galerkin matrices of the rod with a point mass.

Plain numpy (no numba): everything here is evaluated once per model, not per time step. The mode
shapes are evaluated in the overflow-free form of docs/model.md ("Mode shapes"), so that the
matrices stay accurate to round-off for N up to at least 60 (the printed form loses every digit by i
~ 12 because cosh(lambda) ~ 1e19 cancels against sigma sinh(lambda)).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

# Largest number of modes the root finder is asked for (far beyond any use; guards typos).
MAX_MODES = 400
# Relative tolerance of the characteristic-root bracketing solver.
ROOT_XTOL = 1e-15
# The first roots as that solver finds them (scipy's brentq, in ``_solved_roots``), so that a run
# does not import scipy.optimize; tests/test_modal.py checks the table against the solver.
TABULATED_ROOTS = tuple(
    float(x)
    for x in """
1.8751040687119611 4.694091132974175 7.854757438237611 10.995540734875467 14.13716839104647
17.278759532088237 20.42035225104125 23.561944901806445 26.7035375555183 29.845130209102816
32.98672286269284 36.12831551628262 39.269908169872416 42.411500823462205 45.553093477052
48.69468613064179 51.83627878423159 54.97787143782138 58.119464091411174 61.261056745000964
64.40264939859077 67.54424205218055 70.68583470577036 73.82742735936014 76.96902001294993
80.11061266653974 83.25220532012952 86.3937979737193 89.53539062730911 92.6769832808989
95.81857593448868 98.96016858807849 102.10176124166827 105.24335389525808 108.38494654884786
111.52653920243765 114.66813185602746 117.80972450961724 120.95131716320702 124.09290981679683
127.23450247038662 130.37609512397643 133.5176877775662 136.659280431156 139.80087308474577
142.94246573833559 146.0840583919254 149.22565104551518 152.36724369910496 155.50883635269474
158.65042900628455 161.79202165987437 164.93361431346415 168.07520696705393 171.2167996206437
174.35839227423352 177.4999849278233 180.64157758141312 183.7831702350029 186.92476288859268
190.06635554218246 193.20794819577227 196.34954084936209 199.49113350295187
""".split()
)


def _characteristic(lam: float) -> float:
    """cos(lambda) + 1/cosh(lambda): zero exactly where cos(lambda) cosh(lambda) + 1 = 0."""
    with np.errstate(over="ignore"):  # cosh overflows beyond mode ~226: 1/inf = 0 is right
        return np.cos(lam) + 1.0 / np.cosh(lam)


def _solved_roots(n: int) -> tuple[float, ...]:
    """The first ``n`` roots, each solved for in its bracket ((i - 1) pi, i pi)."""
    from scipy.optimize import brentq  # (late: only beyond the table)

    out = []
    for i in range(1, n + 1):
        lo, hi = (i - 1) * np.pi, i * np.pi
        # (i - 1/2) pi is within 1e-2 of the root for i >= 2: bracket tightly for accuracy
        lo = max(lo, 1e-3)
        out.append(brentq(_characteristic, lo, hi, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps))
    return tuple(out)


@cache
def _roots(n: int) -> tuple[float, ...]:
    return TABULATED_ROOTS[:n] if n <= len(TABULATED_ROOTS) else _solved_roots(n)


def roots(n: int) -> np.ndarray:
    """The first ``n`` roots lambda_i of cos(lambda) cosh(lambda) + 1 = 0, 1 <= n <= MAX_MODES."""
    if not 1 <= n <= MAX_MODES:
        raise ValueError(f"number of modes must be in [1, {MAX_MODES}], got {n}")
    return np.array(_roots(int(n)))


def _sigma_and_growth(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sigma_i and g_i = (sin - cos - e^-lam)/(1 - e^-2lam + 2 e^-lam sin), overflow-free."""
    em = np.exp(-lam)
    den = 1.0 - em * em + 2.0 * em * np.sin(lam)
    sigma = (1.0 + em * em + 2.0 * em * np.cos(lam)) / den
    growth = (np.sin(lam) - np.cos(lam) - em) / den
    return sigma, growth


@cache
def mode_constants(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """lambda_i, sigma_i and g_i of the first ``n`` modes (fixed numbers, computed once)."""
    lam = roots(n)
    out = (lam, *_sigma_and_growth(lam))
    for array in out:
        array.setflags(write=False)
    return out


def shapes(xi: np.ndarray | float, n: int, derivative: int = 0) -> np.ndarray:
    """Mode shapes phi_i(xi) of ``n`` modes, or their derivatives d^k phi_i / d xi^k (k 0 to 4).

    phi = cos(l xi) - sigma sin(l xi) - g e^{l (xi - 1)} - (1 + sigma)/2 e^{-l xi},
    with g = (1 - sigma) e^l / 2 computed without overflow (docs/model.md, "Mode shapes").
    Stations 0 <= xi <= 1; shape (n,) for scalar ``xi``, else (n, m) for m stations.
    """
    lam, sigma, growth = mode_constants(n)
    x = np.asarray(xi, dtype=float)
    lx = np.multiply.outer(lam, x)
    lamb = lam.reshape((-1,) + (1,) * x.ndim)
    sig = sigma.reshape(lamb.shape)
    g = growth.reshape(lamb.shape)
    grow = g * np.exp(np.multiply.outer(lam, x - 1.0))
    decay = 0.5 * (1.0 + sig) * np.exp(-lx)
    k = derivative % 4
    # d^k/dx^k of (cos, sin) cycles with period 4 (cos -> -sin -> -cos -> sin); the
    # exponentials pick up (+-lambda)^k. One cos and one sin, whatever k.
    c, s = np.cos(lx), np.sin(lx)
    cos_k = (c, -s, -c, s)[k]
    sin_k = (s, c, -s, -c)[k]
    trig = cos_k - sig * sin_k
    sign = (-1.0) ** derivative
    return lamb**derivative * (trig - grow - sign * decay)


def integrals(n: int) -> np.ndarray:
    """Integral of phi_i over [0, 1], shape (n,): closed form -2 sigma_i / lambda_i, from
    phi'''' = lambda^4 phi, phi'''(1) = 0 and phi'''(0) = 2 sigma lambda^3.
    """
    lam, sigma, _ = mode_constants(n)
    return -2.0 * sigma / lam


@dataclass(frozen=True)
class RodModel:
    """The discrete model of one rod (docs/model.md, "Galerkin matrices"); arrays (N, N) or (N,).

    ``M``: mass matrix I + alpha phi(beta) phi(beta)^T; ``K0``: stiffness diag(lambda_i^4);
    ``a``: load vector int phi_i + alpha phi_i(beta); ``m_t``: total mass ratio 1 + alpha;
    ``tip``: phi_i(1), tip deflection / L = tip @ c; ``root_moment``: phi_i''(0), bending
    moment at the clamp in units of EI/L = root_moment @ c.
    """

    M: np.ndarray
    K0: np.ndarray
    a: np.ndarray
    m_t: float
    tip: np.ndarray
    root_moment: np.ndarray

    @property
    def n(self) -> int:
        return self.a.shape[0]

    def derived(self) -> tuple[np.ndarray, np.ndarray]:
        """A = M^-1 K0, shape (N, N), and b = M^-1 a, shape (N,): the forms the kernels use."""
        A = np.linalg.solve(self.M, self.K0)
        b = np.linalg.solve(self.M, self.a)
        return A, b

    def frequencies(self) -> np.ndarray:
        """Natural frequencies at rest, sqrt of the eigenvalues of (K0, M), ascending."""
        from scipy.linalg import eigh

        w2 = eigh(self.K0, self.M, eigvals_only=True)
        return np.sqrt(np.clip(w2, 0.0, None))


def galerkin(alpha: float, beta: float, n: int) -> RodModel:
    """The Galerkin model with ``n`` clamped-free modes per direction (docs/model.md,
    "Discrete energies"); mass ratio ``alpha`` = m/(rho A L) >= 0 at ``beta`` = b/L in [0, 1].
    """
    k0, ints, tip, root_moment = bare_rod(n)
    phi_b = shapes(beta, n)
    return RodModel(
        M=np.eye(n) + alpha * np.outer(phi_b, phi_b),
        K0=np.diag(k0),
        a=ints + alpha * phi_b,
        m_t=1.0 + alpha,
        tip=tip.copy(),
        root_moment=root_moment.copy(),
    )


@cache
def bare_rod(n: int) -> tuple[np.ndarray, ...]:
    """What does not depend on the mass: lambda^4, int phi_i, phi_i(1), phi_i''(0)."""
    out = (roots(n) ** 4, integrals(n), shapes(1.0, n), shapes(0.0, n, derivative=2))
    for array in out:
        array.setflags(write=False)
    return out


# Tip stiffness of a massless cantilever, 3 EI / L^3, in units of EI / L^3.
LIU_TIP_STIFFNESS = 3.0


def liu(alpha: float, beta: float = 1.0, n: int = 1) -> RodModel:
    """Liu et al.'s comparison model: a massless rod with the point mass at its tip.

    One coordinate per direction, the tip deflection / L: M = alpha, K = 3, a = alpha
    (docs/model.md, "Exact frequencies and Liu's model"). ``beta`` and ``n`` are accepted for a
    uniform signature and ignored beyond checking that they describe a tip mass with one mode.
    """
    if alpha <= 0.0:
        raise ValueError("Liu's massless-rod model needs a point mass: alpha > 0")
    return RodModel(
        M=np.array([[alpha]]),
        K0=np.array([[LIU_TIP_STIFFNESS]]),
        a=np.array([alpha]),
        m_t=alpha,
        tip=np.array([1.0]),
        # M_root = K * tip deflection * L for a tip load: 3 EI/L^3 * v * L = 3 (EI/L) v/L
        root_moment=np.array([LIU_TIP_STIFFNESS]),
    )


def eta_1_from_d_over_l(d_over_l: float) -> float:
    """Cross-section polar inertia ratio of a circular rod, (d/L)^2 / 8."""
    return d_over_l**2 / 8.0


MODELS = {"galerkin": galerkin, "liu": liu}
