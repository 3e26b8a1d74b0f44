"""The closed forms of tolerance mode's spatial error: how the tip error depends on N.

The error of the N-mode tip series is, to a good approximation, E_N(t) = w(N) G(t) + s(N)
H(t) (``controller``'s module docstring): w(N), the relative error of the first natural
frequency, and s(N), the static tip-compliance tail, are closed forms of the model
(``error_shapes``); G and H are fitted to the differences of a few runs (``fit_errors``,
``fit_model``), which then give the error of any N (``space_errors``, ``space_bounds``).
Pure functions of the rod's mode shapes and the runs' tips, no time stepping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hubrod_sweep.kernels.error_fit import (
    difference_and_scale,
    fit_series,
    fit_with_misfit,
    model_errors,
)
from hubrod_sweep.kernels.error_shapes import error_shape_series, free_hub_tail
from hubrod_sweep.model import rod

# Modes of the "converged" model behind the error shapes w(N), s(N).
N_SHAPES = 400
# Relative cut-off of the least-squares fit of G, H (nearly parallel shapes).
FIT_RCOND = 1e-6
# Modes of the eigen-solve that gives the free-hub tangential mode (its projections on
# phi(beta) and a converge fast; the tail beyond comes from the closed forms).
N_HUB_EIGEN = 32


@dataclass(frozen=True)
class ErrorShapes:
    """How the spatial error depends on N (index N = 0 .. n_max; see the module doc).

    Attributes
    ----------
    w : ndarray
        Relative error of the first natural frequency of the N-mode model.
    s : ndarray
        Signed static tip-compliance tail of the N-mode model, relative to the whole.
    s_env : ndarray
        max_{j >= N} |s(j)|, a non-increasing envelope of |s|.
    k4, a, u : ndarray, shape (N_SHAPES,)
        lambda_i^4, a_i and phi_i(beta) of the modes behind them.
    """

    w: np.ndarray
    s: np.ndarray
    s_env: np.ndarray
    k4: np.ndarray
    a: np.ndarray
    u: np.ndarray


def relative_difference(tip: np.ndarray, ref: np.ndarray) -> float:
    """max |tip - ref| / max |ref| (0 when both vanish, inf when only ref does)."""
    tip, ref = np.asarray(tip), np.asarray(ref)
    if tip.shape != ref.shape:
        tip, ref = np.broadcast_arrays(tip, ref)
    diff, scale = difference_and_scale(tip.ravel(), ref.ravel())
    if diff == 0.0:
        return 0.0
    return diff / scale if scale > 0.0 else math.inf


def error_shapes(alpha: float, beta: float, n_max: int, hub: float = 0.0) -> ErrorShapes:
    """The shapes w(N), s(N) of the spatial error of the Galerkin model (module doc).

    Closed forms over ``N_SHAPES`` clamped-free modes (docs/model.md, "Mode shapes"): phi_i(1) = 2
    (-1)^i, a_i = -2 sigma_i / lambda_i + alpha phi_i(beta); the first eigenvalue mu of (K0, M)
    solves 1 = mu alpha sum_i phi_i(beta)^2 / (lambda_i^4 - mu), and that of the N-mode model
    differs from it, to first order in the small tail of the sum, by tail_N / f'(mu).

    ``hub`` = delta^2 / J0 (torque scene, J0 = eta_h + eta_1 + delta^2 (1 + alpha)): with
    a free hub the tangential modes have the mass M - hub a a^T (the hub's rotation
    eliminated), whose first frequency converges in N differently (even with alpha = 0,
    where M = I and the radial modes are exact); w is then the sum of the two relative
    frequency errors (``free_hub_error``).
    """
    lam, sigma, growth = rod.mode_constants(N_SHAPES)
    k4, a, u = np.empty(N_SHAPES), np.empty(N_SHAPES), np.empty(N_SHAPES)
    w, s, env = np.empty(n_max + 1), np.empty(n_max + 1), np.empty(n_max + 1)
    error_shape_series(float(alpha), float(beta), lam, sigma, growth, n_max, k4, a, u, w, s, env)
    if hub > 0.0:
        w = w + free_hub_error(alpha, hub, k4, a, u, n_max)
    return ErrorShapes(w=w, s=s, s_env=env, k4=k4, a=a, u=u)


def free_hub_error(
    alpha: float, hub: float, k4: np.ndarray, a: np.ndarray, u: np.ndarray, n_max: int
) -> np.ndarray:
    """Relative error of the first tangential frequency with a free hub, for N = 0..n_max.

    The mode x of K0 x = mu (I + L) x, L = alpha u u^T - hub a a^T, has components
    x_i = mu (L x)_i / (k_i - mu); Rayleigh-Ritz on the first N modes misses, to first
    order, mu^2 sum_{i > N} (L x)_i^2 / (k_i - mu) of the Rayleigh quotient's numerator
    (``kernels.error_shapes.free_hub_tail``; x from the first N_HUB_EIGEN modes).
    """
    out = np.empty(n_max + 1)
    free_hub_tail(float(alpha), float(hub), k4, a, u, N_HUB_EIGEN, n_max, out)
    return out


def fit_errors(shapes: ErrorShapes, ns, tips, leave_out: bool = False):
    """The time series G, H of E_N = w(N) G + s(N) H from runs at several N.

    The last entry of ``ns``/``tips`` is the anchor (the largest N); each other run gives
    y_i - y_anchor = (w_i - w_a) G + (s_i - s_a) H at every sample, solved by least
    squares with each run's equation scaled to unit size (normal equations, the shapes
    scaled to unit columns, a small ridge: a shape that vanishes, as w does for alpha = 0,
    or repeats the other gets the minimum-norm share).

    Returns
    -------
    GH : ndarray, shape (2, n_samples)
        G and H (complex).
    others : list of ndarray
        With ``leave_out`` and at least three equations: GH of the fit without each one of
        them in turn (what the misfit of ``fit_model`` is measured with); else [].
    """
    ns = np.asarray(ns, dtype=np.int64)
    tips = np.array(tips, dtype=complex)
    out = np.empty((len(ns), 2, tips.shape[1]), dtype=complex)
    _, n_others = fit_series(shapes.w[ns], shapes.s[ns], tips, FIT_RCOND, leave_out, out)
    return out[0], list(out[1 : 1 + n_others])


def fit_model(shapes: ErrorShapes, ns, tips, dt_p, k_time) -> tuple[np.ndarray, float, float]:
    """G, H fitted to runs less their time errors, the fit's misfit and the tips' scale.

    Parameters
    ----------
    shapes : ErrorShapes
    ns : sequence of int, shape (k,)
        N of each run, increasing (the last is the anchor of ``fit_errors``).
    tips : sequence of complex ndarray, each of shape (n_samples,)
    dt_p : sequence of float, shape (k,)
        dt^p of each run: its time error dt^p K is taken off its tip.
    k_time : complex ndarray, shape (n_samples,)
        The time error's series K.

    Returns
    -------
    GH : ndarray, shape (2, n_samples)
    misfit : float
        How far the anchor's estimate moves, relatively, when any one run below it is left
        out of the fit (0 with fewer than three equations).
    scale : float
        max |tip| of the anchor run.
    """
    tips = np.array(tips, dtype=complex)
    out = np.empty((tips.shape[0], 2, tips.shape[1]), dtype=complex)
    misfit, scale = fit_with_misfit(
        shapes.w, shapes.s, shapes.s_env, np.asarray(ns, dtype=np.int64), tips,
        np.asarray(dt_p, dtype=float), np.ascontiguousarray(k_time), FIT_RCOND, out,
    )  # fmt: skip
    return out[0], float(misfit), float(scale)


def space_errors(shapes: ErrorShapes, gh: np.ndarray, scale: float, ns=None) -> np.ndarray:
    """The model's error max_t |w(N) G + s(N) H| / scale of the N in ``ns`` (default all).

    |s(N)| is replaced by its envelope s_env(N) (with the sign of s(N)), so that an N
    where the static tail happens to cross zero is not counted as lucky.
    """
    ns = np.arange(shapes.w.size) if ns is None else np.asarray(ns, dtype=np.int64)
    if scale <= 0.0:
        return np.zeros(ns.size)
    out = np.empty(ns.size)
    model_errors(shapes.w, shapes.s, shapes.s_env, ns, gh[None], 0, out)
    return out / scale


def space_bounds(shapes: ErrorShapes, gh: np.ndarray, scale: float) -> np.ndarray:
    """w(N) max|G| + s_env(N) max|H|, over scale: a cheap non-increasing bound of every N."""
    if scale <= 0.0:
        return np.zeros(shapes.w.size)
    top = np.abs(gh).max(axis=1)
    return (shapes.w * top[0] + shapes.s_env * top[1]) / scale
