"""The residual vibration: exact from the end state, checked by independent means.

- prescribed scene: each mode's free amplitude is a Fourier integral of its forcing
  (``docs/model.md``, "Residual vibration"), evaluated here by composite Gauss-Legendre
  quadrature of the fixed-axes forcing with the hub angle in closed form;
- every method gives the same amplitude (modal in its kernels, rk4 and newmark from their
  last state), and a long free run reaches it from below;
- the torque scene's hub recoil: a long run's largest tip deflection after the pulse.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import eigh

from hubrod_sweep.methods import modal
from hubrod_sweep.methods.case import simulate
from hubrod_sweep.scenes import common

TWO_PI = 2.0 * math.pi


def _speed(t: np.ndarray, g0: float, T: float) -> tuple[np.ndarray, ...]:
    """gamma, gamma' and the hub angle theta of eq. (27) at times t (within one phase of
    [0, 3T]), in closed form."""
    s = TWO_PI * t / T
    up, steady = t <= T, (t > T) & (t <= 2 * T)
    u = t - 3 * T
    gamma = np.where(
        up, g0 * t / T - g0 / TWO_PI * np.sin(s), -g0 * u / T + g0 / TWO_PI * np.sin(s)
    )
    rate = np.where(up, 1.0, -1.0) * g0 / T * (1 - np.cos(s))
    theta = np.where(
        up,
        g0 * (t * t / (2 * T) + T / TWO_PI**2 * (np.cos(s) - 1.0)),
        1.5 * g0 * T - g0 / (2 * T) * (u * u - T * T) - g0 * T / TWO_PI**2 * (np.cos(s) - 1),
    )
    gamma = np.where(steady, g0, gamma)
    rate = np.where(steady, 0.0, rate)
    theta = np.where(steady, g0 * T / 2 + g0 * (t - T), theta)
    return gamma, rate, theta


def _nodes(T: float, panel: float = 0.25, order: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on each phase of [0, 3T] (the forcing is
    smooth within a phase, so the rule converges faster than any power of the panel)."""
    x, w = np.polynomial.legendre.leggauss(order)
    nodes, weights = [], []
    for a in (0.0, T, 2 * T):
        n = math.ceil(T / panel)
        edges = np.linspace(a, a + T, n + 1)
        half = 0.5 * np.diff(edges)[:, None]
        nodes.append((0.5 * (edges[:-1] + edges[1:])[:, None] + half * x).ravel())
        weights.append((half * w).ravel())
    return np.concatenate(nodes), np.concatenate(weights)


def quadrature_residual(inputs: dict) -> float:
    """sum_k |tip_k| (|A_k| + |B_k|) from a quadrature of the forcing over [0, 3T].

    q_k'' + omega_k^2 q_k = g_k f, f = (gamma^2 - i gamma') e^{i theta}, g_k = delta
    (Phi^T a)_k, from rest: after 3T, q_k = A e^{i omega s} + B e^{-i omega s} with
    A = g F(-omega) / (2 i omega), B = -g F(omega) / (2 i omega), F(nu) = int f e^{i nu s}.
    """
    g0, T, delta = inputs["gamma0"], inputs["T"], inputs["delta"]
    model = common.build_model(inputs)
    w2, phi = eigh(model.K0, model.M)
    omega = np.sqrt(w2)
    gain = np.abs(delta * (phi.T @ model.a))
    tip = np.abs(model.tip @ phi)
    t, w = _nodes(T)
    gamma, rate, theta = _speed(t, g0, T)
    f = w * (gamma**2 - 1j * rate) * np.exp(1j * theta)
    forward = np.abs(np.exp(-1j * np.outer(omega, t)) @ f)
    backward = np.abs(np.exp(1j * np.outer(omega, t)) @ f)
    return float(np.sum(tip * gain * (forward + backward) / (2 * omega)))


def _random_cases(count: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(count):
        T = float(rng.uniform(2.0, 30.0))
        cases.append({
            "alpha": float(rng.uniform(0.0, 2.0)), "beta": float(rng.uniform(0.1, 1.0)),
            "delta": float(rng.uniform(0.05, 1.0)), "gamma0": float(rng.uniform(0.05, 1.5)),
            "T": T, "t_end": round(3 * T + 1.0, 1), "save_dt": 0.1, "dt": 0.05, "N": 4,
            "model": "galerkin", "integrator": "modal",
        })  # fmt: skip
    return cases


def test_modal_residual_equals_the_quadrature_of_its_forcing():
    """20 random prescribed cases: within 1e-6 relative of the independent quadrature."""
    cases = _random_cases(20, seed=21)
    out = modal.run_batch(cases, ["residual_amplitude", "status"])
    for i, case in enumerate(cases):
        assert out["status"][i] in (0, 4)
        expected = quadrature_residual(case)
        assert out["residual_amplitude"][i] == pytest.approx(expected, rel=1e-6)


def test_residual_is_the_same_in_both_kernel_layouts_and_in_tolerance_runs():
    """The case-lane and mode-lane kernels, and the single-case path, agree to round-off."""
    cases = _random_cases(40, seed=5)
    fields = ["residual_amplitude", "tip_v_max", "status"]
    lanes = modal.run_batch(cases, fields, layout=1)
    modes = modal.run_batch(cases, fields, layout=0)
    scale = np.max(modes["residual_amplitude"])
    np.testing.assert_allclose(
        lanes["residual_amplitude"], modes["residual_amplitude"], rtol=1e-12, atol=1e-14 * scale
    )
    single = simulate("prescribed", cases[3])
    assert single["residual_amplitude"] == pytest.approx(modes["residual_amplitude"][3], 1e-12)


PRESCRIBED = {
    "alpha": 0.3, "beta": 0.7, "delta": 0.1, "gamma0": 0.8, "T": 4.0, "t_end": 15.0,
    "save_dt": 0.05, "N": 4, "model": "galerkin",
}  # fmt: skip


@pytest.mark.parametrize(
    ("integrator", "dt", "rel"), [("rk4", 0.004, 1e-8), ("newmark", 0.002, 1e-5)]
)
def test_every_method_gives_the_modal_residual(integrator, dt, rel):
    exact = simulate("prescribed", {**PRESCRIBED, "integrator": "modal", "dt": 0.05})
    other = simulate("prescribed", {**PRESCRIBED, "integrator": integrator, "dt": dt})
    assert other["residual_amplitude"] == pytest.approx(exact["residual_amplitude"], rel=rel)


def test_a_long_free_run_reaches_the_residual_from_below():
    out = simulate(
        "prescribed",
        {**PRESCRIBED, "integrator": "modal", "dt": 0.05, "t_end": 1500.0, "save_dt": 0.01},
    )
    after = out["tau"] > 3 * PRESCRIBED["T"]
    reached = np.hypot(out["tip_v"], out["tip_w"])[after].max()
    assert reached <= out["residual_amplitude"] * (1 + 1e-9)
    assert reached == pytest.approx(out["residual_amplitude"], rel=1e-4)


def test_residual_is_nan_before_the_motion_ends():
    out = simulate("prescribed", {**PRESCRIBED, "integrator": "modal", "dt": 0.05, "t_end": 11.0})
    assert math.isnan(out["residual_amplitude"])
    assert not math.isnan(out["tip_v_max"])


TORQUE = {
    "alpha": 0.25, "beta": 0.65, "delta": 0.12, "eta_h": 3.0, "eta_1": 1e-5, "E0": 1.5,
    "T": 5.0, "t_end": 6.0, "save_dt": 0.05, "N": 4, "model": "galerkin",
}  # fmt: skip


@pytest.mark.parametrize(("eta_h", "E0", "delta"), [(3.0, 1.5, 0.12), (0.05, 0.02, 0.3)])
def test_torque_residual_is_reached_by_a_long_free_run(eta_h, E0, delta):
    """Heavy and light hubs: the recoiling hub's modes give the amplitude a long run
    reaches (to the linearisation's 1e-4, the light hub's speed swinging by 0.016); for
    the light hub the modes of a clamp that does not recoil would not."""
    case = {**TORQUE, "eta_h": eta_h, "E0": E0, "delta": delta}
    short = simulate("torque", {**case, "integrator": "exponential", "dt": 0.01})
    long = simulate(
        "torque", {**case, "integrator": "rk4", "dt": 0.004, "t_end": 800.0, "save_dt": 0.01}
    )
    after = long["tau"] > case["T"]
    reached = np.hypot(long["tip_v"], long["tip_w"])[after].max()
    assert reached == pytest.approx(short["residual_amplitude"], rel=3e-4)
    if eta_h < 1.0:
        fixed_clamp = _without_recoil(case)
        assert abs(fixed_clamp - reached) > 10 * abs(short["residual_amplitude"] - reached)


def _without_recoil(case: dict) -> float:
    """The amplitude the end state would give in the modes of a clamp that does not recoil."""
    from hubrod_sweep.scenes import residual

    out = simulate("torque", {**case, "integrator": "exponential", "dt": 0.01}, full_state=True)
    model = common.build_model(case)
    return residual.torque_residual(model, case["delta"], 1e300, out["state"][-1])


VALLEY_ROD = {
    "alpha": 0.5, "beta": 1.0, "delta": 0.1, "N": 4, "model": "galerkin",
    "integrator": "modal", "dt": 0.05, "save_dt": 0.5, "t_end": 61.0,
}  # fmt: skip


def _valley(m: int, gamma0: float, omega_1: float) -> tuple[float, float]:
    """(T at the least residual within 0.1 of m pi / omega_1 on a 0.001 grid, m pi / omega_1)."""
    predicted = m * math.pi / omega_1
    T = np.linspace(predicted - 0.1, predicted + 0.1, 201)
    cases = [{**VALLEY_ROD, "gamma0": gamma0, "T": t} for t in T]
    residual = modal.run_batch(cases, ["residual_amplitude"])["residual_amplitude"]
    return float(T[np.argmin(residual)]), predicted


def test_residual_valleys_sit_at_multiples_of_half_the_first_period():
    """At a slow speed the valleys are at T = m pi / omega_1, and they move off it in
    about in proportion to gamma0; where the spin-up alone also cancels (m = 4, a double zero)
    the valley moves off as sqrt(gamma0) (``docs/model.md``, "Residual vibration")."""
    model = common.build_model(VALLEY_ROD)
    omega_1 = float(np.sqrt(eigh(model.K0, model.M, eigvals_only=True)[0]))
    for m in (1, 2, 3, 5):
        slow, predicted = _valley(m, 0.0005, omega_1)
        assert abs(slow - predicted) <= 0.0015, m
        faster, _ = _valley(m, 0.005, omega_1)
        assert 3 * abs(slow - predicted) <= faster - predicted <= 0.02, m
    slow, predicted = _valley(4, 0.0005, omega_1)
    faster, _ = _valley(4, 0.005, omega_1)
    assert 2.5 <= (faster - predicted) / (slow - predicted) <= 3.8  # sqrt(10) = 3.16
