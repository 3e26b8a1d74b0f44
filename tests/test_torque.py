"""Torque scene: an independent solver, invariants, orders and the rigid limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import rod as modal
from tests.conftest import FIG08
from tests.kernels.test_rhs import numpy_torque


def unpack(state, n):
    th, c, e = state[:, 0], state[:, 1 : n + 1], state[:, n + 1 : 2 * n + 1]
    g, cd, ed = state[:, 2 * n + 1], state[:, 2 * n + 2 : 3 * n + 2], state[:, 3 * n + 2 :]
    return th, c, e, g, cd, ed


def momentum_and_energy(state, m, inputs):
    """Angular momentum p and energy T + U (docs/model.md) along a stored state history."""
    n = m.n
    _, c, e, g, cd, ed = unpack(state, n)
    M, a, d = m.M, m.a, inputs["delta"]
    eta = inputs["eta_h"] + inputs["eta_1"]
    Mc, Me, Mcd, Med = c @ M, e @ M, cd @ M, ed @ M
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    J = eta + d**2 * m.m_t + 2 * d * c @ a + dot(c, Mc) + dot(e, Me)
    p = J * g - dot(cd, Me) + dot(ed, Mc + d * a)
    kinetic = (
        0.5 * eta * g**2
        + 0.5 * dot(cd, Mcd)
        - g * dot(cd, Me)
        + 0.5 * g**2 * dot(e, Me)
        + 0.5 * dot(ed, Med)
        + g * dot(ed, d * a + Mc)
        + 0.5 * g**2 * (d**2 * m.m_t + 2 * d * c @ a + dot(c, Mc))
    )
    lam4 = np.diag(m.K0)
    potential = 0.5 * (c**2 @ lam4 + e**2 @ lam4)
    return p, kinetic + potential


def fig08_dop853():
    """Fig. 8 case by DOP853 on the dense numpy transcription of eq. (23)."""
    inp = dict(FIG08)
    n = inp["N"]
    m = modal.galerkin(inp["alpha"], inp["beta"], n)
    eta = inp["eta_h"] + inp["eta_1"]

    def rhs(t, y):
        q, qd = y[: 2 * n + 1], y[2 * n + 1 :]
        acc = numpy_torque(
            t,
            q[1 : n + 1],
            q[n + 1 :],
            qd[0],
            qd[1 : n + 1],
            qd[n + 1 :],
            m,
            inp["delta"],
            eta,
            inp["E0"],
            inp["T"],
        )
        return np.r_[qd, acc]

    tau = np.arange(0, 1001) * 0.05
    first, later = tau <= inp["T"], tau > inp["T"]
    kw = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-15}
    grid = np.unique(np.r_[tau[first], inp["T"]])  # (and the state at T, to go on from)
    s1 = solve_ivp(rhs, (0, inp["T"]), np.zeros(4 * n + 2), t_eval=grid, **kw)
    s2 = solve_ivp(rhs, (inp["T"], inp["t_end"]), s1.y[:, -1], t_eval=tau[later], **kw)
    return np.hstack([s1.y[:, np.isin(grid, tau[first])], s2.y]).T


def rel_errors(out, ref, n):
    m = modal.galerkin(FIG08["alpha"], FIG08["beta"], n)
    th, c, e, g, _, _ = unpack(ref, n)
    pairs = [
        (out["tip_v"], c @ m.tip),
        (out["tip_w"], e @ m.tip),
        (out["theta"], th),
        (out["gamma"], g),
    ]
    return [np.abs(x - r).max() / np.abs(r).max() for x, r in pairs]


def test_rk4_matches_independent_solver(fig08, reference):
    fig08["dt"] = 0.0025
    out = simulate("torque", fig08)
    assert out["status"] == 0
    assert max(rel_errors(out, reference, fig08["N"])) < 1e-7


def test_newmark_matches_independent_solver(fig08, reference):
    fig08["integrator"], fig08["dt"] = "newmark", 0.0025
    out = simulate("torque", fig08)
    assert out["status"] == 0
    assert max(rel_errors(out, reference, fig08["N"])) < 1e-4


def measured_order(inputs, method, dts, reference_tip):
    errs = []
    for dt in dts:
        out = simulate("torque", {**inputs, "integrator": method, "dt": dt})
        assert out["status"] == 0
        errs.append(np.abs(out["tip_v"] - reference_tip).max() / np.abs(reference_tip).max())
    return np.polyfit(np.log(dts), np.log(errs), 1)[0], errs


def test_measured_orders(fig08):
    # self-convergence against RK4 at 1/8 of the smallest step (its error is 8^-4 smaller);
    # RK4 reaches its asymptotic order once omega_max dt < ~0.3 (omega_4 ~ 110 here)
    ref = simulate("torque", {**fig08, "dt": 0.000625 / 8})["tip_v"]
    rk4, errs = measured_order(fig08, "rk4", [0.0025, 0.00125, 0.000625], ref)
    assert rk4 == pytest.approx(4.0, abs=0.3), errs
    nm, errs = measured_order(fig08, "newmark", [0.01, 0.005, 0.0025], ref)
    assert nm == pytest.approx(2.0, abs=0.2), errs


# Energy drift over the last 10 time units relative to the residual (vibration) energy left
# once the torque is off. The hub ends near rest, so that energy is ~1e-9 of the energy the
# torque put in; RK4 dissipates it at (omega h)^6 / 72 per step (measured 5.9e-9 at dt 0.005),
# Newmark's trapezoidal rule conserves it far better.
RESIDUAL_DRIFT = {"rk4": 1e-7, "newmark": 1e-9}


@pytest.mark.parametrize("method, dt, tol", [("rk4", 0.005, 1e-9), ("newmark", 0.005, 1e-9)])
def test_momentum_balance_and_energy_conservation(fig08, method, dt, tol):
    fig08.update(integrator=method, dt=dt, t_end=50.0)
    out = simulate("torque", fig08, full_state=True)
    m = modal.galerkin(fig08["alpha"], fig08["beta"], fig08["N"])
    p, energy = momentum_and_energy(out["state"], m, fig08)
    tau, T, E0 = out["tau"], fig08["T"], fig08["E0"]
    # dp/dtau = E: p = E0 T / (2 pi) (1 - cos(2 pi tau / T)) while the torque acts, 0 after
    impulse = np.where(tau < T, E0 * T / (2 * math.pi) * (1 - np.cos(2 * math.pi * tau / T)), 0.0)
    scale = np.abs(impulse).max()
    assert np.abs(p - impulse).max() / scale < 1e-6
    # torque off: p and T + U stay constant over the last 10 time units
    off = tau >= fig08["t_end"] - 10.0
    assert np.ptp(p[off]) / scale < tol
    assert np.ptp(energy[off]) / energy.max() < tol
    assert np.ptp(energy[off]) / energy[off].mean() < RESIDUAL_DRIFT[method]
    # the energy fed in is the work of the torque: E(T) = int E gamma dtau
    if method == "rk4":
        gamma = out["gamma"]
        power = E0 * np.sin(2 * math.pi * tau / T) * gamma * (tau <= T)
        work = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(tau))
        assert energy[off].mean() == pytest.approx(work, rel=1e-3)


def test_rigid_limit(fig08):
    """A very stiff rod turns with the hub: theta'' = E / (eta_H + eta_1 + delta^2 m_t)."""
    fig08.update(N=2, delta=0.5, eta_h=1.0, t_end=40.0, save_dt=0.5)
    errors = []
    for stiffness in (1e2, 1e4):
        base = modal.galerkin(fig08["alpha"], fig08["beta"], fig08["N"])
        stiff = modal.RodModel(
            M=base.M,
            K0=stiffness * base.K0,
            a=base.a,
            m_t=base.m_t,
            tip=base.tip,
            root_moment=base.root_moment,
        )
        omega_max = math.sqrt(stiffness) * base.frequencies()[-1]
        fig08["dt"] = 0.5 / math.ceil(0.5 * omega_max / 0.5)  # omega_max dt <= 0.5
        out = simulate("torque", fig08, model=stiff)
        tau, T, E0 = out["tau"], fig08["T"], fig08["E0"]
        J = fig08["eta_h"] + fig08["eta_1"] + fig08["delta"] ** 2 * base.m_t
        w = 2 * math.pi / T
        theta_rigid = E0 / J * (tau / w - np.sin(w * tau) / w**2)
        errors.append(np.abs(out["theta"] - theta_rigid).max() / theta_rigid.max())
    assert errors[1] < 1e-3
    # the gap closes like 1/stiffness
    assert errors[0] / errors[1] == pytest.approx(100.0, rel=0.3)
