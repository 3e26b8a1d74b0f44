"""The "modal" method: exact modal propagation of the prescribed scene in fixed axes.

Checked piece by piece (hub angle, Filon moments, Hermite data) and as a whole against the
DOP853 fixed-axes reference of ``tests.test_prescribed`` and against RK4.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss
from scipy.integrate import quad

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels.modal.fixed_axes import (
    N_MOMENTS,
    SERIES_BELOW,
    forcing_data,
    kernel_moments,
    phase_of,
    profile_phase,
    theta_profile,
)
from hubrod_sweep.kernels.profiles import speed_profile
from hubrod_sweep.kernels.status import NONFINITE, OK
from hubrod_sweep.methods import rk4 as rk4_method
from hubrod_sweep.methods.modal import modal_basis
from hubrod_sweep.methods.modal import simulate as simulate_modal
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from tests.conftest import FIG05
from tests.test_prescribed import fixed_axes_reference, rel_linf

# Sample times of the Fig. 5 case (save_dt 0.05 on [0, 60]).
TAU = np.arange(0, 1201) * 0.05
# Gauss-Legendre points per smooth piece of the profile (exact to round-off for its sines).
GAUSS_POINTS = 60
# Tolerances of the reference quadrature of the Filon moments.
QUAD = {"epsabs": 0.0, "epsrel": 1e-13, "limit": 400}
# Statuses of a run that finished (large deflections are flagged, not stopped).
FINISHED = (OK, 4)
# Sixth-order method: local error O(h^7) of the quintic Hermite forcing.
ORDER = 6.0


def both_tips_error(out, ref):
    return max(rel_linf(out["tip_v"], ref[0]), rel_linf(out["tip_w"], ref[1]))


@pytest.fixture(scope="module")
def references():
    """DOP853 fixed-axes references, computed once per case on demand."""
    cache = {}

    def get(name, inputs):
        if name not in cache:
            cache[name] = fixed_axes_reference(inputs, TAU)
        return cache[name]

    return get


# --- hub angle and forcing data ------------------------------------------------------------


@pytest.mark.parametrize("gamma0, T", [(0.2, 15.0), (4.45, 15.0), (1.0, 0.7)])
def test_theta_is_the_integral_of_the_speed_profile(gamma0, T):
    times = np.concatenate([np.linspace(-1.0, 3.5 * T, 157), [T, 2 * T, 3 * T, 1e-3 * T]])
    x, w = leggauss(GAUSS_POINTS)
    for t in times:
        # Gauss-Legendre piecewise between the breakpoints (gamma'' jumps there)
        edges = [0.0] + [b for b in (T, 2 * T, 3 * T) if b < t] + [t]
        want = 0.0
        for lo, hi in itertools.pairwise(edges):
            if hi > lo:
                s = lo + 0.5 * (hi - lo) * (x + 1.0)
                gam = np.array([speed_profile(si, gamma0, T)[0] for si in s])
                want += 0.5 * (hi - lo) * (w @ gam)
        assert abs(theta_profile(t, gamma0, T) - want) <= 1e-12 * max(1.0, abs(want)), t


def test_theta_is_continuous_at_the_breakpoints():
    g0, T = 0.2, 15.0
    for k, want in ((1, 0.5 * g0 * T), (2, 1.5 * g0 * T), (3, 2.0 * g0 * T)):
        left = profile_phase(k * T, g0, T, k)
        right = profile_phase(k * T, g0, T, k + 1)
        assert left[0] == pytest.approx(want, rel=1e-15)
        assert right[0] == pytest.approx(want, rel=1e-15)
        # gamma and gamma' are continuous too; gamma'' jumps (0 on both sides here)
        assert left[1] == pytest.approx(right[1], abs=1e-15)
        assert left[2] == pytest.approx(right[2], abs=1e-15)


def test_profile_phase_matches_speed_profile_and_its_derivative():
    g0, T, eps = 0.3, 15.0, 1e-5
    for t in np.linspace(0.01, 3 * T - 0.01, 97):
        ph = phase_of(t, T)
        _, g, gd, gdd = profile_phase(t, g0, T, ph)
        want_g, want_gd = speed_profile(t, g0, T)
        assert g == pytest.approx(want_g, abs=1e-15)
        assert gd == pytest.approx(want_gd, abs=1e-15)
        fd = (profile_phase(t + eps, g0, T, ph)[2] - profile_phase(t - eps, g0, T, ph)[2]) / (
            2 * eps
        )
        assert gdd == pytest.approx(fd, abs=1e-9)


def test_forcing_data_derivatives():
    """F = H' and F' = H'' for H = -i gamma e^{i theta}, by central differences."""
    g0, T, eps = 0.7, 15.0, 1e-4

    def cplx(t, ph, k):
        d = forcing_data(t, g0, T, ph)
        return d[2 * k] + 1j * d[2 * k + 1]

    for t in (1.3, 7.5, 14.2, 22.0, 33.3, 44.1):
        ph = phase_of(t, T)
        H = [cplx(t + s * eps, ph, 0) for s in (-1, 1)]
        F = [cplx(t + s * eps, ph, 1) for s in (-1, 1)]
        assert cplx(t, ph, 1) == pytest.approx((H[1] - H[0]) / (2 * eps), abs=1e-8)
        assert cplx(t, ph, 2) == pytest.approx((F[1] - F[0]) / (2 * eps), abs=1e-8)
        th = theta_profile(t, g0, T)
        g, gd = speed_profile(t, g0, T)
        assert cplx(t, ph, 1) == pytest.approx((g * g - 1j * gd) * np.exp(1j * th), abs=1e-15)


@pytest.mark.parametrize(
    "x", [0.0, 1e-7, 0.3, SERIES_BELOW * (1 - 1e-9), SERIES_BELOW, 2.7, 11.0, 157.3, 2.2e4]
)
def test_filon_moments_against_quadrature(x):
    A = np.empty(N_MOMENTS)
    B = np.empty(N_MOMENTS)
    kernel_moments(x, A, B)
    # reference: adaptive quadrature (QAWO, the Fourier-weight rule, once oscillatory)
    want_a, want_b = [], []
    for m in range(N_MOMENTS):
        if x == 0.0:
            want_a.append(1.0 / (m + 1))
            want_b.append(1.0 / (m + 2))
        elif x < SERIES_BELOW:
            want_a.append(quad(lambda v, m=m: math.cos(x * v) * v**m, 0.0, 1.0, **QUAD)[0])
            want_b.append(quad(lambda v, m=m: math.sin(x * v) / x * v**m, 0.0, 1.0, **QUAD)[0])
        else:
            want_a.append(quad(lambda v, m=m: v**m, 0.0, 1.0, weight="cos", wvar=x, **QUAD)[0])
            want_b.append(quad(lambda v, m=m: v**m, 0.0, 1.0, weight="sin", wvar=x, **QUAD)[0] / x)
    # relative to the size of the moments, ~ min(1, 1/x) and min(1, 1/x^2)
    scale = min(1.0, 1.0 / x) if x > 0 else 1.0
    for m in range(N_MOMENTS):
        assert abs(A[m] - want_a[m]) <= 2e-14 * scale, (m, A[m], want_a[m])
        assert abs(B[m] - want_b[m]) <= 2e-14 * scale / max(x, 1.0), (m, B[m], want_b[m])


def test_modal_basis_diagonalises_the_model():
    m = modal.galerkin(0.1, 1.0, 12)
    b = modal_basis(m)
    assert np.abs(b.phi.T @ m.M @ b.phi - np.eye(12)).max() < 1e-12
    K = b.phi.T @ m.K0 @ b.phi
    assert np.abs(K - np.diag(b.omega**2)).max() < 1e-12 * b.omega[-1] ** 2
    np.testing.assert_allclose(b.omega, m.frequencies(), rtol=1e-12)


# --- the method against the references ------------------------------------------------------


@pytest.mark.parametrize("n", [4, 12])
def test_matches_dop853_at_the_sample_step(references, n):
    inputs = {**FIG05, "N": n, "dt": 0.05}
    out = simulate_modal("prescribed", inputs)
    assert out["status"] == OK
    # measured: 3.2e-12 (N = 4) and 4.3e-13 (N = 12), the reference's own accuracy
    assert both_tips_error(out, references(f"fig05-{n}", inputs)) <= 1e-8


def test_output_keys_and_shapes_match_the_rk4_path():
    inputs = {**FIG05, "dt": 0.01}
    rk4 = simulate("prescribed", inputs, with_modal=True, full_state=True)
    out = simulate(
        "prescribed", {**inputs, "integrator": "modal"}, with_modal=True, full_state=True
    )
    assert set(out) == set(rk4)
    assert set(simulate_modal("prescribed", inputs)) == set(rk4) - {"c", "e", "state"}
    for key, value in rk4.items():
        assert np.shape(out[key]) == np.shape(value), key
    np.testing.assert_array_equal(out["tau"], rk4["tau"])
    np.testing.assert_array_equal(out["gamma"], rk4["gamma"])


def test_rk4_is_unstable_where_modal_is_accurate(references, monkeypatch):
    """N = 12, dt = 0.05: omega_12 dt ~ 64, far past RK4's limit 2.8."""
    inputs = {**FIG05, "N": 12, "dt": 0.05}
    with pytest.raises(StabilityError):
        simulate("prescribed", inputs)
    # with the engine's pre-check bypassed RK4 blows up
    monkeypatch.setattr(
        rk4_method, "rk4_step", lambda scene, case, model, omega_max=None: float(case["dt"])
    )
    rk4 = simulate("prescribed", inputs)
    assert rk4["status"] != OK
    out = simulate_modal("prescribed", inputs)
    assert out["status"] == OK
    assert both_tips_error(out, references("fig05-12", inputs)) <= 1e-6


def test_measured_order_is_six():
    """Self-convergence on coarse samples (at save_dt 0.05 the error is already ~1e-12)."""
    inputs = {**FIG05, "save_dt": 1.5}
    fine = simulate_modal("prescribed", {**inputs, "dt": 0.01})
    dts = [0.375, 0.1875, 0.09375]
    errs = [
        rel_linf(simulate_modal("prescribed", {**inputs, "dt": dt})["tip_v"], fine["tip_v"])
        for dt in dts
    ]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    # measured: 6.1 (errors 2.9e-9, 3.6e-11, 5.5e-13)
    assert slope == pytest.approx(ORDER, abs=0.5), errs


def test_agrees_with_rk4_at_small_step():
    """RK4 converges onto the modal solution at fourth order (errors / 16 per halving)."""
    inputs = {**FIG05, "dt": 0.0025}
    rk4 = simulate("prescribed", inputs)
    out = simulate_modal("prescribed", {**inputs, "dt": 0.05}, with_modal=True, full_state=True)
    # measured: 1.5e-10 and 4.5e-10 at dt = 0.0025 (the root moments, 6.7e-9 and 1.8e-8,
    # weigh the faster modes that RK4 resolves less well)
    assert rel_linf(out["tip_v"], rk4["tip_v"]) <= 1e-9
    assert rel_linf(out["tip_w"], rk4["tip_w"]) <= 1e-9
    fine = simulate("prescribed", {**inputs, "dt": 0.000625}, with_modal=True, full_state=True)
    for name in scenes.MONITORED:
        # measured: <= 7.1e-11
        assert rel_linf(out[name], fine[name]) <= 1e-9, name
        assert out[f"{name}_max"] == pytest.approx(fine[f"{name}_max"], rel=1e-4)
    n = FIG05["N"]
    for name in ("c", "e"):
        assert rel_linf(out[name], fine[name]) <= 1e-9, name
    # positions and velocities, each relative to its own size
    for block in (slice(0, 2 * n), slice(2 * n, 4 * n)):
        assert rel_linf(out["state"][:, block], fine["state"][:, block]) <= 1e-9


def test_breakpoints_off_the_sample_grid_agree_with_rk4():
    """T not a multiple of save_dt: steps must still land on T, 2T, 3T."""
    inputs = {**FIG05, "T": 14.97, "dt": 0.0025}
    rk4 = simulate("prescribed", inputs)
    out = simulate_modal("prescribed", {**inputs, "dt": 0.05})
    assert rel_linf(out["tip_v"], rk4["tip_v"]) <= 2e-9
    assert rel_linf(out["tip_w"], rk4["tip_w"]) <= 2e-9


def test_zero_eccentricity_gives_exactly_zero():
    out = simulate_modal("prescribed", {**FIG05, "delta": 0.0, "dt": 0.05})
    assert out["status"] == OK
    for name in scenes.MONITORED:
        assert np.all(out[name] == 0.0) and out[f"{name}_max"] == 0.0


def test_response_is_linear_in_delta():
    a = simulate_modal("prescribed", {**FIG05, "dt": 0.05})
    b = simulate_modal("prescribed", {**FIG05, "delta": 3 * FIG05["delta"], "dt": 0.05})
    scale = np.abs(b["tip_v"]).max()
    np.testing.assert_allclose(b["tip_v"], 3.0 * a["tip_v"], rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize(
    "name, changes",
    [
        ("heavy", {"alpha": 19.65, "delta": 0.333}),
        # 1.5 omega_1: the steady speed passes the buckling speed ratio
        ("supercritical", {"gamma0": 1.5 * modal.galerkin(0.1, 1.0, 4).frequencies()[0]}),
    ],
)
def test_hard_cases_finite_and_match_dop853(references, name, changes):
    inputs = {**FIG05, **changes, "dt": 0.05}
    out = simulate_modal("prescribed", inputs)
    assert out["status"] in FINISHED
    assert all(np.all(np.isfinite(out[k])) for k in scenes.MONITORED)
    # measured: 4e-14 (heavy) and 3.9e-10 (supercritical, gamma0 = 4.45)
    assert both_tips_error(out, references(name, inputs)) <= 1e-8


def test_any_step_is_stable():
    """Huge steps on many modes (omega_40 h up to 7.6e4) stay bounded and near the answer."""
    inputs = {**FIG05, "N": 40, "save_dt": 5.0}
    fine = simulate_modal("prescribed", {**inputs, "dt": 0.05})
    for dt in (5.0, 1.0):
        out = simulate_modal("prescribed", {**inputs, "dt": dt})
        assert out["status"] == OK
        # measured: 7.1e-3 at dt = 5 (omega_40 h = 7.6e4), 6.8e-7 at dt = 1
        assert rel_linf(out["tip_v"], fine["tip_v"]) < (2e-2 if dt == 5.0 else 2e-6)


def test_nonfinite_input_is_reported():
    out = simulate_modal("prescribed", {**FIG05, "delta": math.inf, "dt": 0.05})
    assert out["status"] == NONFINITE
