"""The source paper's claims, each checked on the output of its study in ``studies/``."""

from __future__ import annotations

import pathlib
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

import hubrod_sweep
from hubrod_sweep.model import rod as modal
from hubrod_sweep.study.load import SweptInputOverridden

STUDIES = pathlib.Path(__file__).resolve().parents[1] / "studies"


def run(name: str, **overrides):
    """A bundled study; an override of a swept input picks one case (so it says nothing)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SweptInputOverridden)
        return hubrod_sweep.run(STUDIES / f"{name}.toml", workers=1, **overrides)


@pytest.fixture(scope="module")
def fig05():
    return run("fig05_prescribed")


def phase(ds, lo, hi):
    return ds.sel(tau=slice(lo, hi))


def test_spin_up_tip_moves_outwards_and_backwards(fig05):
    T = fig05.attrs["T"]
    up = phase(fig05, 0.2 * T, T)  # (the first instants lag by ~1e-9 while gamma is ~0)
    assert np.all(up.tip_v > 0)
    assert np.all(phase(fig05, 0.05 * T, 0.9 * T).tip_w < 0)


def test_spin_down_tip_moves_forwards_and_radial_deflection_falls(fig05):
    T = fig05.attrs["T"]
    assert np.all(phase(fig05, 2.1 * T, 2.9 * T).tip_w > 0)
    v = fig05.tip_v.interp(tau=[2.0 * T, 2.25 * T, 2.5 * T, 2.75 * T, 3.0 * T]).values
    assert np.all(np.diff(v) < 0)


def test_steady_rotation_radial_deflection_dominates(fig05):
    T = fig05.attrs["T"]
    steady = phase(fig05, T, 2 * T)
    swing = 0.5 * float(np.ptp(steady.tip_w.values))
    ratio = float(steady.tip_v.mean()) / swing
    # the paper says "about two orders"; this engine finds ratio ~ 60-100
    assert ratio >= 30


def test_free_vibration_after_the_stop_is_a_closed_ellipse(fig05):
    T = fig05.attrs["T"]
    free = phase(fig05, 3 * T, 4 * T)
    z = free.tip_v.values + 1j * free.tip_w.values
    tau = free.tau.values
    # at rest the rod's free vibration is dominated by its first mode: one period later the
    # tip is back where it was (a closed curve), around the undeflected position
    w1 = modal.galerkin(0.1, 1.0, 4).frequencies()[0]
    later = np.interp(tau + 2 * np.pi / w1, tau, z.real) + 1j * np.interp(
        tau + 2 * np.pi / w1, tau, z.imag
    )
    inside = tau + 2 * np.pi / w1 <= tau[-1]
    assert np.abs(later[inside] - z[inside]).max() < 0.1 * np.abs(z).max()
    assert abs(z.mean()) < 0.2 * np.abs(z).max()
    # ellipse-like: a conic a v^2 + b v w + c w^2 = 1 fits the points
    A = np.c_[z.real**2, z.real * z.imag, z.imag**2]
    coef, *_ = np.linalg.lstsq(A, np.ones(z.size), rcond=None)
    assert coef[1] ** 2 - 4 * coef[0] * coef[2] < 0  # an ellipse, not a hyperbola
    assert np.abs(A @ coef - 1).max() < 0.2


@pytest.mark.parametrize(
    "name, axis", [("fig07_alpha", "alpha"), ("fig07_beta", "beta"), ("fig07_delta", "delta")]
)
def test_both_deflections_grow_with_the_swept_input(name, axis):
    ds = run(name)
    for var in ("tip_v_max", "tip_w_max"):
        values = ds[var].sortby(axis).values
        assert np.all(np.diff(values) > 0), (var, values)


def model_difference(ds):
    g, liu = ds.sel(model="galerkin"), ds.sel(model="liu")
    return float(np.abs(g.tip_v - liu.tip_v).max() / np.abs(g.tip_v).max())


def test_fig02_models_nearly_agree_for_table1():
    diff = model_difference(run("fig02_table1_spinup"))
    assert diff < 0.03  # measured 1.8 %


def test_fig03_models_differ_for_the_long_light_rod():
    diff = model_difference(run("fig03_long_rod_spinup"))
    assert diff > 0.1  # measured 13.6 %: Liu's massless rod misses the rod's own inertia


def test_fig08_torque_scene_hub_motion():
    ds = run("fig08_torque")
    T = ds.attrs["T"]
    on, off = phase(ds, 0, T), phase(ds, T, ds.tau.values[-1])
    assert np.all(np.diff(on.theta.values) >= -1e-12)  # theta rises while the torque acts
    assert float(np.ptp(off.theta.values)) < 1e-3 * float(on.theta.max())  # then only fluctuates
    assert float(on.gamma.idxmax()) == pytest.approx(T / 2, abs=1.0)  # peak near tau = 20
    g = off.gamma.values
    assert np.count_nonzero(np.diff(np.sign(g))) >= 4  # oscillates about zero...
    assert abs(g.mean()) < 0.2 * np.abs(g).max()
    assert np.abs(g).max() < 1e-3 * float(on.gamma.max())  # ...with a small amplitude


def galerkin_only(ds):
    return ds.sel(model="galerkin") if "model" in ds.dims else ds


def test_fig10_campbell_diagram():
    ds = galerkin_only(run("fig10_modes"))
    below = ds.sel(gamma=slice(0, 2.9))
    mu = below.frequency
    for k, sign in ((1, -1), (2, 1), (3, -1), (4, 1)):
        assert np.all(sign * np.diff(mu.sel(mode=k).values) > 0), k
    np.testing.assert_allclose(mu.sel(mode=2) - mu.sel(mode=1), 2 * below.gamma, atol=1e-9)


def test_buckling_speed_ratio():
    """mu_1 = |omega_1 - gamma| vanishes at the paper's buckling speed ratio 2.9678."""

    def mu1(gamma: float) -> float:
        out = run("fig10_modes", gamma=gamma, model="galerkin")
        return float(out.frequency.sel(mode=1))

    omega1 = float(run("fig10_modes", gamma=0.0, model="galerkin").omega.sel(mode=1))
    # signed mu_1 (positive below omega_1) changes sign at the critical speed
    crit = brentq(lambda g: mu1(g) if g < omega1 else -mu1(g), 2.9, 3.05, xtol=1e-8)
    assert crit == pytest.approx(2.9678, abs=1e-4)
    assert mu1(crit) < 1e-6


def test_fig11_fundamental_falls_with_beta_and_alpha():
    ds = run("fig11_fundamental_vs_beta")
    f = ds.frequency.sel(mode=1)
    heavy = f.sel(alpha=slice(0.1, None))
    assert np.all(heavy.diff("beta").values <= 1e-12)
    inner = f.sel(beta=slice(0.1, None))
    assert np.all(inner.diff("alpha").values < 0)
