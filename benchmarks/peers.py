"""Compiled peers of the benchmarks: CyRK's DOP853 and numbalsoda's dop853 and lsoda.

Both packages call a C callback for the right-hand side; here it is a numba ``cfunc`` of the
same equations as ``precision_common``'s numpy right-hand sides (eq. (26), the rotating frame
with A = M^-1 K0 and b = M^-1 a, for the prescribed scene; eq. (23) with its dense mass matrix
solved at every call for the torque scene). The model's numbers travel in one float array
(``pack_prescribed``, ``pack_torque``), so each callback compiles once per process, whatever
the case. Optional: ``pip install -e .[bench]`` (numbalsoda builds from source and needs a
Fortran compiler); ``available()`` says which are installed and the benchmarks skip the others
with a note.

- CyRK: ``nbsolve2_ivp`` (its numba entry point to the C++ solvers) with ``method="DOP853"``.
- numbalsoda: ``dop853`` and ``lsoda`` (Hairer's DOP853 and ODEPACK's LSODA in C/Fortran).

Each run returns the tip series at the case's stored times, as ``precision_common.run_scipy``.
"""

from __future__ import annotations

import importlib.util
import math

import numba as nb
import numpy as np
from numba import carray

from hubrod_sweep.model import rod as modal

TWO_PI = 2.0 * math.pi
# Peer methods by package, as the benchmarks name them.
PEER_METHODS = {
    "CyRK": ("CyRK DOP853",),
    "numbalsoda": ("numbalsoda dop853", "numbalsoda lsoda"),
}
# Step budget of numbalsoda's solvers (their default, 10,000, stops long tight runs).
MXSTEP = 100_000_000
# Header of a packed parameter array: N, then the scene's scalars.
P_N = 0


def available() -> dict[str, bool]:
    """Which peer packages are installed."""
    return {name: importlib.util.find_spec(name) is not None for name in PEER_METHODS}


def methods() -> list[str]:
    """The peer methods that can run here."""
    have = available()
    return [m for pkg, ms in PEER_METHODS.items() if have[pkg] for m in ms]


def missing_note() -> str:
    """One line naming the peers that are not installed (empty if none)."""
    gone = [pkg for pkg, ok in available().items() if not ok]
    if not gone:
        return ""
    return f"not installed, skipped: {', '.join(gone)} (pip install -e .[bench])"


# --------------------------------------------------------------------------- right-hand sides


@nb.njit(cache=True)
def speed_profile(t: float, g0: float, T: float) -> tuple[float, float]:
    """gamma, gamma' of eq. (27) (as ``precision_common.speed_profile``)."""
    s = TWO_PI * t / T
    if t <= 0.0:
        return 0.0, 0.0
    if t <= T:
        return g0 * t / T - g0 / TWO_PI * math.sin(s), g0 / T * (1.0 - math.cos(s))
    if t <= 2.0 * T:
        return g0, 0.0
    if t <= 3.0 * T:
        g = -g0 * (t - 3.0 * T) / T + g0 / TWO_PI * math.sin(s)
        return g, -g0 / T * (1.0 - math.cos(s))
    return 0.0, 0.0


# prescribed: N, gamma0, T, delta, then A (N x N, row-major), b (N)
PRESCRIBED_HEADER = 4


def pack_prescribed(inputs: dict, model: modal.RodModel) -> np.ndarray:
    """The float array the prescribed callback reads: N, gamma0, T, delta, A, b."""
    minv = np.linalg.inv(model.M)
    head = [model.n, inputs["gamma0"], inputs["T"], inputs["delta"]]
    return np.concatenate((head, (minv @ model.K0).ravel(), minv @ model.a))


@nb.njit(cache=True)
def prescribed_rhs(t: float, y: np.ndarray, dy: np.ndarray, p: np.ndarray) -> None:
    """y' of eq. (26) for y = (c, e, c', e') into ``dy``."""
    n = int(p[P_N])
    g, gd = speed_profile(t, p[1], p[2])
    delta = p[3]
    a0 = PRESCRIBED_HEADER
    b0 = a0 + n * n
    for i in range(n):
        ac = 0.0
        ae = 0.0
        for j in range(n):
            aij = p[a0 + i * n + j]
            ac += aij * y[j]
            ae += aij * y[n + j]
        b = p[b0 + i]
        c, e, cd, ed = y[i], y[n + i], y[2 * n + i], y[3 * n + i]
        dy[i] = cd
        dy[n + i] = ed
        dy[2 * n + i] = 2.0 * g * ed - ac + g * g * c + gd * e + g * g * delta * b
        dy[3 * n + i] = -2.0 * g * cd - ae + g * g * e - gd * c - gd * delta * b


# torque: N, delta, E0, T, eta, m_t, then M (N x N), K0 (N x N), a (N)
TORQUE_HEADER = 6


def pack_torque(inputs: dict, model: modal.RodModel) -> np.ndarray:
    """The float array the torque callback reads: N, delta, E0, T, eta, m_t, M, K0, a."""
    eta = inputs["eta_h"] + inputs["eta_1"]
    head = [model.n, inputs["delta"], inputs["E0"], inputs["T"], eta, model.m_t]
    return np.concatenate((head, model.M.ravel(), model.K0.ravel(), model.a))


@nb.njit(cache=True)
def torque_rhs(t: float, y: np.ndarray, dy: np.ndarray, p: np.ndarray) -> None:
    """y' of eq. (23) for y = (theta, c, e, gamma, c', e') into ``dy`` (dense solve)."""
    n = int(p[P_N])
    delta, e0, period, eta, m_t = p[1], p[2], p[3], p[4], p[5]
    h = TORQUE_HEADER
    M = p[h : h + n * n].reshape((n, n))
    K0 = p[h + n * n : h + 2 * n * n].reshape((n, n))
    a = p[h + 2 * n * n : h + 2 * n * n + n]
    nq = 2 * n + 1
    c, e = y[1 : n + 1], y[n + 1 : nq]
    g, cd, ed = y[nq], y[nq + 1 : nq + 1 + n], y[nq + 1 + n :]
    Mc, Me, Mcd, Med = M @ c, M @ e, M @ cd, M @ ed
    big = np.zeros((nq, nq))
    big[1 : n + 1, 1 : n + 1] = M
    big[n + 1 :, n + 1 :] = M
    big[0, 0] = eta + delta**2 * m_t + 2.0 * delta * (a @ c) + c @ Mc + e @ Me
    big[0, 1 : n + 1] = -Me
    big[1 : n + 1, 0] = -Me
    big[0, n + 1 :] = Mc + delta * a
    big[n + 1 :, 0] = Mc + delta * a
    torque = e0 * math.sin(TWO_PI * t / period) if 0.0 < t < period else 0.0
    force = np.empty(nq)
    force[0] = torque - 2.0 * g * (delta * (a @ cd) + c @ Mcd + e @ Med)
    force[1 : n + 1] = 2.0 * g * Med + g * g * (delta * a + Mc) - K0 @ c
    force[n + 1 :] = -2.0 * g * Mcd + g * g * Me - K0 @ e
    acc = np.linalg.solve(big, force)
    dy[0] = g
    dy[1 : n + 1] = cd
    dy[n + 1 : nq] = ed
    dy[nq:] = acc


_RHS = {"prescribed": prescribed_rhs, "torque": torque_rhs}
_PACK = {"prescribed": pack_prescribed, "torque": pack_torque}


@nb.njit(cache=True)
def _prescribed_sizes(n: int) -> tuple[int, int]:
    """Length of the prescribed state and of its packed parameters for N = n."""
    return 4 * n, PRESCRIBED_HEADER + n * n + n


@nb.njit(cache=True)
def _torque_sizes(n: int) -> tuple[int, int]:
    """Length of the torque state and of its packed parameters for N = n."""
    return 4 * n + 2, TORQUE_HEADER + 2 * n * n + n


_SIZES = {"prescribed": _prescribed_sizes, "torque": _torque_sizes}
# The compiled callbacks: (package, scene) -> callback address (compiled on first use).
_CALLBACKS: dict[tuple[str, str], int] = {}


def _callback(package: str, scene: str) -> int:
    """Address of the C callback of ``scene``'s right-hand side in ``package``'s signature.

    CyRK calls ``f(dy, t, y, args)``, numbalsoda ``f(t, y, dy, args)``; the state length and
    the parameter array's length are read from its first entry (N).
    """
    key = (package, scene)
    if key in _CALLBACKS:
        return _CALLBACKS[key]
    rhs, sizes = _RHS[scene], _SIZES[scene]
    dbl = nb.types.CPointer(nb.types.float64)
    if package == "CyRK":

        @nb.cfunc(nb.types.void(dbl, nb.types.float64, dbl, dbl))
        def cb(dy_, t, y_, p_):
            m, k = sizes(int(p_[0]))
            rhs(t, carray(y_, (m,)), carray(dy_, (m,)), carray(p_, (k,)))

    else:

        @nb.cfunc(nb.types.void(nb.types.float64, dbl, dbl, dbl))
        def cb(t, y_, dy_, p_):
            m, k = sizes(int(p_[0]))
            rhs(t, carray(y_, (m,)), carray(dy_, (m,)), carray(p_, (k,)))

    _CALLBACKS[key] = cb.address
    return cb.address


# --------------------------------------------------------------------------- solves


def _cyrk_solve(address: int, y0, t_eval, p, rtol: float, atol: float):
    """States (len(y0), n_eval) of CyRK's DOP853 and its success flag."""
    from CyRK import nbsolve2_ivp

    res = nbsolve2_ivp(
        address, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, args=p,
        rtol=rtol, atol=atol,
    )  # fmt: skip
    ok = bool(res.success)
    y = np.array(res.y) if ok else np.full((y0.size, t_eval.size), np.nan)
    res.free()
    return y, ok


def _numbalsoda_solve(method: str, address: int, y0, t_eval, p, rtol: float, atol: float):
    """States (len(y0), n_eval) of numbalsoda's dop853 or lsoda and its success flag."""
    import numbalsoda

    solver = numbalsoda.dop853 if method == "numbalsoda dop853" else numbalsoda.lsoda
    usol, ok = solver(address, y0, t_eval, data=p, rtol=rtol, atol=atol, mxstep=MXSTEP)
    return (usol.T if ok else np.full((y0.size, t_eval.size), np.nan)), bool(ok)


def solve_states(method: str, scene: str, p: np.ndarray, t_eval: np.ndarray, rtol, atol):
    """The state at ``t_eval`` (columns) of one peer run from rest, and its success flag."""
    n = int(p[P_N])
    y0 = np.zeros(_SIZES[scene](n)[0])
    if method == "CyRK DOP853":
        return _cyrk_solve(_callback("CyRK", scene), y0, t_eval, p, rtol, atol)
    return _numbalsoda_solve(method, _callback("numbalsoda", scene), y0, t_eval, p, rtol, atol)


def run(method: str, scene: str, inputs: dict, tau: np.ndarray, rtol: float, atol: float) -> dict:
    """One peer run of a case: model, solve, tip series at ``tau`` (``run_scipy``'s output).

    Returns
    -------
    dict: tip_v, tip_w (n_save,), nfev (-1: the peers do not report it), success.
    """
    model = modal.galerkin(inputs["alpha"], inputs["beta"], int(inputs["N"]))
    p = _PACK[scene](inputs, model)
    y, ok = solve_states(method, scene, p, np.ascontiguousarray(tau, dtype=float), rtol, atol)
    n, c0 = model.n, (0 if scene == "prescribed" else 1)
    return {
        "tip_v": model.tip @ y[c0 : c0 + n],
        "tip_w": model.tip @ y[c0 + n : c0 + 2 * n],
        "nfev": -1,
        "success": ok,
    }
