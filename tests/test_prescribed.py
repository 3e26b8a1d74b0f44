"""Prescribed scene against an independent solution of the fixed-axes form (docs/model.md).

With Z = (c + i e) e^{i theta}: M Z'' + K0 Z = delta a (gamma^2 - i gamma') e^{i theta},
constant coefficients, integrated here by scipy's DOP853 at rtol 1e-12, piecewise between
the profile's breakpoints so the adaptive steps never straddle a jump of gamma''.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import rod as modal

TWO_PI = 2.0 * math.pi


def profile(t, g0, T):
    s = TWO_PI * t / T
    if t <= T:
        return g0 * t / T - g0 / TWO_PI * math.sin(s), g0 / T * (1 - math.cos(s))
    if t <= 2 * T:
        return g0, 0.0
    if t <= 3 * T:
        return -g0 * (t - 3 * T) / T + g0 / TWO_PI * math.sin(s), -g0 / T * (1 - math.cos(s))
    return 0.0, 0.0


def fixed_axes_reference(inputs, tau):
    """tip_v, tip_w at the times ``tau`` from the fixed-axes form, by DOP853."""
    m = modal.galerkin(inputs["alpha"], inputs["beta"], inputs["N"])
    n = m.n
    Minv = np.linalg.inv(m.M)
    g0, T, delta = inputs["gamma0"], inputs["T"], inputs["delta"]

    def rhs(t, y):
        X, Y, Xd, Yd, theta = y[:n], y[n : 2 * n], y[2 * n : 3 * n], y[3 * n : 4 * n], y[-1]
        g, gd = profile(t, g0, T)
        force = delta * (g * g - 1j * gd) * np.exp(1j * theta) * m.a
        Zdd = Minv @ (force - m.K0 @ (X + 1j * Y))
        return np.r_[Xd, Yd, Zdd.real, Zdd.imag, g]

    breaks = [0.0] + [b for b in (T, 2 * T, 3 * T) if b < tau[-1]] + [tau[-1]]
    y = np.zeros(4 * n + 1)
    states = np.empty((tau.size, 4 * n + 1))
    for lo, hi in itertools.pairwise(breaks):
        sel = (tau >= lo) & (tau <= hi)
        grid = np.unique(np.r_[tau[sel], hi])  # (and the state at hi, to go on from)
        sol = solve_ivp(rhs, (lo, hi), y, method="DOP853", rtol=1e-12, atol=1e-16, t_eval=grid)
        assert sol.success
        states[sel] = sol.y[:, np.isin(grid, tau[sel])].T
        y = sol.y[:, -1]
    Z = states[:, :n] + 1j * states[:, n : 2 * n]
    rot = Z * np.exp(-1j * states[:, -1])[:, None]  # back to the rotating frame: c + i e
    return rot.real @ m.tip, rot.imag @ m.tip


def rel_linf(x, ref):
    return np.abs(x - ref).max() / np.abs(ref).max()


@pytest.fixture(scope="module")
def fig05_reference():
    from tests.conftest import FIG05

    tau = np.arange(0, 1201) * 0.05
    return fixed_axes_reference(FIG05, tau)


def test_rk4_matches_fixed_axes_solution(fig05, fig05_reference):
    fig05["dt"] = 0.0025
    out = simulate("prescribed", fig05)
    assert out["status"] == 0
    ref_v, ref_w = fig05_reference
    assert rel_linf(out["tip_v"], ref_v) < 1e-7
    assert rel_linf(out["tip_w"], ref_w) < 1e-7


def test_newmark_matches_fixed_axes_solution_at_second_order(fig05, fig05_reference):
    fig05["integrator"], fig05["dt"] = "newmark", 0.0025
    out = simulate("prescribed", fig05)
    ref_v, ref_w = fig05_reference
    # trapezoidal rule: phase error ~ (omega h)^2 / 12 of the fastest excited motion
    assert rel_linf(out["tip_v"], ref_v) < 1e-3
    assert rel_linf(out["tip_w"], ref_w) < 1e-3


def test_zero_eccentricity_gives_zero_response(fig05):
    fig05["delta"] = 0.0
    out = simulate("prescribed", fig05)
    assert np.all(out["tip_v"] == 0.0) and np.all(out["tip_w"] == 0.0)


def test_response_is_linear_in_delta(fig05):
    a = simulate("prescribed", fig05)
    fig05["delta"] *= 3.0
    b = simulate("prescribed", fig05)
    scale = np.abs(b["tip_v"]).max()
    np.testing.assert_allclose(b["tip_v"], 3.0 * a["tip_v"], rtol=0, atol=1e-12 * scale)


def test_summaries_and_root_moment(fig05):
    out = simulate("prescribed", fig05, with_modal=True)
    m = modal.galerkin(0.1, 1.0, 4)
    # the max over every step is at least the max over the stored samples, and close to it
    for name in ("tip_v", "tip_w", "root_mv", "root_mw"):
        stored = np.abs(out[name]).max()
        assert stored <= out[f"{name}_max"] <= stored * 1.01
    np.testing.assert_allclose(out["tip_v"], out["c"] @ m.tip, rtol=1e-13)
    np.testing.assert_allclose(out["root_mw"], out["e"] @ m.root_moment, rtol=1e-13)
    np.testing.assert_allclose(m.root_moment, -2 * modal.roots(4) ** 2, rtol=1e-13)


@pytest.mark.parametrize(
    "method, dts, order",
    [
        # RK4 is asymptotic once omega_max dt < ~0.3 (omega_4 ~ 112 for this case)
        ("rk4", [0.005, 0.0025, 0.00125], 4.0),
        ("newmark", [0.01, 0.005, 0.0025], 2.0),
    ],
)
def test_measured_order(fig05, fig05_reference, method, dts, order):
    ref_v, _ = fig05_reference
    errs = []
    for dt in dts:
        out = simulate("prescribed", {**fig05, "integrator": method, "dt": dt})
        errs.append(rel_linf(out["tip_v"], ref_v))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=0.3 if order == 4.0 else 0.2), errs
