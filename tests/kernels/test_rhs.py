"""Lockstep: the kernels' accelerations equal a plain numpy transcription of docs/model.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.profiles import speed_profile, torque_profile
from hubrod_sweep.kernels.rhs import accel, accel_jacobian
from hubrod_sweep.model import rod as modal


def gamma_profile(t, gamma0, T):
    """Eq. (27) with its rate, written again from the paper's formula."""
    if t <= 0:
        return 0.0, 0.0
    if t <= T:
        return gamma0 * t / T - gamma0 / (2 * math.pi) * math.sin(2 * math.pi * t / T), (
            gamma0 / T * (1 - math.cos(2 * math.pi * t / T))
        )
    if t <= 2 * T:
        return gamma0, 0.0
    if t <= 3 * T:
        g = -gamma0 * (t - 3 * T) / T + gamma0 / (2 * math.pi) * math.sin(2 * math.pi * t / T)
        return g, -gamma0 / T + gamma0 / T * math.cos(2 * math.pi * t / T)
    return 0.0, 0.0


def numpy_prescribed(t, c, e, cd, ed, m, delta, gamma0, T):
    """Eq. (26) solved for (c'', e'') with the full mass matrix."""
    g, gd = gamma_profile(t, gamma0, T)
    K = m.K0 - g**2 * m.M
    cdd = np.linalg.solve(m.M, g**2 * delta * m.a + 2 * g * m.M @ ed - K @ c + gd * m.M @ e)
    edd = np.linalg.solve(m.M, -gd * delta * m.a - 2 * g * m.M @ cd - K @ e - gd * m.M @ c)
    return np.r_[cdd, edd]


def numpy_torque(t, c, e, g, cd, ed, m, delta, eta, E0, T):
    """Eq. (23): the state-dependent mass matrix and right-hand side, solved densely."""
    n = m.n
    M, a = m.M, m.a
    J = eta + delta**2 * m.m_t + 2 * delta * a @ c + c @ M @ c + e @ M @ e
    big = np.zeros((2 * n + 1, 2 * n + 1))
    big[0, 0] = J
    big[0, 1 : n + 1] = -(M @ e)
    big[0, n + 1 :] = M @ c + delta * a
    big[1 : n + 1, 0] = -(M @ e)
    big[n + 1 :, 0] = M @ c + delta * a
    big[1 : n + 1, 1 : n + 1] = M
    big[n + 1 :, n + 1 :] = M
    torque = E0 * math.sin(2 * math.pi * t / T) if 0 < t < T else 0.0
    rhs = np.r_[
        torque - 2 * g * (delta * a @ cd + c @ M @ cd + e @ M @ ed),
        2 * g * M @ ed + g**2 * (delta * a + M @ c) - m.K0 @ c,
        -2 * g * M @ cd + g**2 * M @ e - m.K0 @ e,
    ]
    return np.linalg.solve(big, rhs)


def prm_vector(amp, T, delta, j_eff=0.0):
    p = np.zeros(layout.N_PARAMS)
    p[layout.P_AMP], p[layout.P_T], p[layout.P_DELTA], p[layout.P_JEFF] = amp, T, delta, j_eff
    return p


@pytest.mark.parametrize("n, alpha, beta", [(1, 0.0, 1.0), (4, 0.1, 1.0), (7, 2.5, 0.4)])
def test_prescribed_accel_lockstep(n, alpha, beta):
    rng = np.random.default_rng(n)
    m = modal.galerkin(alpha, beta, n)
    A, b = m.derived()
    delta, gamma0, T = 0.3, 0.7, 15.0
    prm = prm_vector(gamma0, T, delta)
    for t in rng.uniform(-1.0, 50.0, size=20):
        q, qd = rng.normal(size=2 * n), rng.normal(size=2 * n)
        out = np.empty(2 * n)
        accel(layout.PRESCRIBED, t, q, qd, prm, m.M, A, m.a, b, out)
        ref = numpy_prescribed(t, q[:n], q[n:], qd[:n], qd[n:], m, delta, gamma0, T)
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize(
    "n, alpha, beta, eta", [(1, 0.5, 1.0, 2.0), (4, 0.5, 1.0, 20.0), (6, 3.0, 0.6, 0.01)]
)
def test_torque_accel_lockstep(n, alpha, beta, eta):
    rng = np.random.default_rng(10 + n)
    m = modal.galerkin(alpha, beta, n)
    A, b = m.derived()
    delta, E0, T = 0.2, 1.3, 40.0
    j_eff = eta + delta**2 * (m.m_t - m.a @ b)
    prm = prm_vector(E0, T, delta, j_eff)
    for t in rng.uniform(-1.0, 60.0, size=20):
        q = np.r_[rng.normal(), 0.1 * rng.normal(size=2 * n)]
        qd = rng.normal(size=2 * n + 1)
        out = np.empty(2 * n + 1)
        accel(layout.TORQUE, t, q, qd, prm, m.M, A, m.a, b, out)
        ref = numpy_torque(
            t, q[1 : n + 1], q[n + 1 :], qd[0], qd[1 : n + 1], qd[n + 1 :], m, delta, eta, E0, T
        )
        np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("scene", [layout.PRESCRIBED, layout.TORQUE])
def test_jacobian_against_central_differences(scene):
    n = 3
    rng = np.random.default_rng(3)
    m = modal.galerkin(0.7, 0.8, n)
    A, b = m.derived()
    prm = prm_vector(0.9, 10.0, 0.2, 1.5)
    nq = 2 * n + (scene == layout.TORQUE)
    q, qd = 0.1 * rng.normal(size=nq), rng.normal(size=nq)
    t = 4.0
    g0 = np.empty(nq)
    accel(scene, t, q, qd, prm, m.M, A, m.a, b, g0)
    Jq, Jqd = np.empty((nq, nq)), np.empty((nq, nq))
    accel_jacobian(scene, t, q, qd, prm, m.M, A, m.a, b, g0, Jq, Jqd)
    h = 1e-6
    for j in range(nq):
        gp, gm = np.empty(nq), np.empty(nq)
        dq = np.zeros(nq)
        dq[j] = h
        accel(scene, t, q + dq, qd, prm, m.M, A, m.a, b, gp)
        accel(scene, t, q - dq, qd, prm, m.M, A, m.a, b, gm)
        np.testing.assert_allclose(Jq[:, j], (gp - gm) / (2 * h), rtol=1e-5, atol=1e-5)
        accel(scene, t, q, qd + dq, prm, m.M, A, m.a, b, gp)
        accel(scene, t, q, qd - dq, prm, m.M, A, m.a, b, gm)
        np.testing.assert_allclose(Jqd[:, j], (gp - gm) / (2 * h), rtol=1e-5, atol=1e-5)


def test_speed_profile_matches_formula_and_is_smooth():
    gamma0, T = 0.2, 15.0
    ts = np.linspace(-1.0, 50.0, 2001)
    for t in ts:
        assert speed_profile(t, gamma0, T) == pytest.approx(gamma_profile(t, gamma0, T), abs=1e-15)
    # gamma' is the derivative of gamma, and both are continuous at T, 2T, 3T
    h = 1e-6
    for t in np.r_[ts[(ts > 0) & (ts < 45)], [T, 2 * T, 3 * T]]:
        fd = (speed_profile(t + h, gamma0, T)[0] - speed_profile(t - h, gamma0, T)[0]) / (2 * h)
        assert speed_profile(t, gamma0, T)[1] == pytest.approx(fd, abs=1e-8)
    for tb in (T, 2 * T, 3 * T):
        lo, hi = speed_profile(tb - 1e-12, gamma0, T), speed_profile(tb + 1e-12, gamma0, T)
        assert lo == pytest.approx(hi, abs=1e-12)


def test_torque_profile():
    assert torque_profile(10.0, 1.0, 40.0) == pytest.approx(1.0)
    assert torque_profile(30.0, 2.0, 40.0) == pytest.approx(-2.0)
    assert torque_profile(45.0, 1.0, 40.0) == 0.0
    assert torque_profile(-1.0, 1.0, 40.0) == 0.0
