"""The modes scene's shortcut: |omega_k - gamma|, omega_k + gamma from one eigen-solve per rod.

Checked against the direct 4N x 4N state-space eigenproblem (``shortcuts = false``), case by
case and through a whole study, and by counting the eigen-solves a worker does.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg

import hubrod_sweep
from hubrod_sweep import api
from hubrod_sweep.execute import worker
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import modes
from hubrod_sweep.scenes import modes as modes_scene
from tests.sweep_studies import MODES, study

# |shortcut - direct| <= RTOL * max(|direct|, omega_1): relative to each frequency, floored at
# the fundamental for the frequencies that vanish at gamma = omega_k (at most 5e-11 at N = 40).
RTOL = 1e-9
# Relative distance from an exact crossing of two branches (see test_exact_crossings).
NEAR = 1e-7

ROD_MODELS = [
    ("galerkin", 0.1, 1.0, 4),
    ("galerkin", 0.0, 1.0, 8),
    ("galerkin", 1.0, 0.5, 8),
    ("galerkin", 19.65, 1.0, 12),
    ("galerkin", 0.3, 0.7, 20),
    ("liu", 0.1, 1.0, 1),
    ("liu", 2.0, 1.0, 1),
]


@pytest.fixture(autouse=True)
def _empty_cache():
    modes_scene.MODES_REST_CACHE.clear()
    yield
    modes_scene.MODES_REST_CACHE.clear()


def crossings(omega: np.ndarray) -> list[float]:
    """Speeds where two branches meet: omega_j - g = omega_k + g, |omega_j - g| = |omega_k - g|."""
    pairs = list(itertools.combinations(omega, 2))
    return [(hi - lo) / 2 for lo, hi in pairs] + [(hi + lo) / 2 for lo, hi in pairs]


def gamma_axis(omega: np.ndarray, max_crossings: int = 40) -> np.ndarray:
    """0, below, at, between and beyond the rest frequencies, and next to crossings."""
    w1 = omega[0]
    g = [0.0, 0.3 * w1, w1 * (1 - NEAR), w1, w1 * (1 + NEAR), 1.5 * w1, 2.0 * omega[-1]]
    g += list(np.linspace(0.0, 1.2 * omega[min(2, omega.size - 1)], 15)[1:])
    g += list(omega[1:])
    if omega.size > 1:
        g.append(0.5 * (omega[0] + omega[1]))  # between omega_1 and omega_2
    cross = crossings(omega)
    for c in cross[:: max(1, len(cross) // max_crossings)]:
        g += [c * (1 - NEAR), c * (1 + NEAR)]
    return np.array(sorted(g))


def rod(name, alpha, beta, n):
    return modal.MODELS[name](alpha, beta, n)


def inputs_of(name, alpha, beta, n, gamma, shortcuts):
    return {
        "model": name,
        "alpha": alpha,
        "beta": beta,
        "N": n,
        "gamma": float(gamma),
        "count": 2 * n + 2,  # two beyond what the model has: NaN either way
        "shortcuts": shortcuts,
    }


def relative_error(shortcut: np.ndarray, direct: np.ndarray, floor: float) -> float:
    """max |shortcut - direct| / max(|direct|, floor), NaN where both are NaN (else inf)."""
    same_nan = np.isnan(shortcut) == np.isnan(direct)
    assert same_nan.all(), "NaN in one computation and not in the other"
    ok = ~np.isnan(direct)
    if not ok.any():
        return 0.0
    diff = np.abs(shortcut[ok] - direct[ok]) / np.maximum(np.abs(direct[ok]), floor)
    return float(diff.max())


@pytest.mark.parametrize("spec", ROD_MODELS, ids=lambda s: "-".join(map(str, s)))
def test_shortcut_frequencies_match_labelled_frequencies(spec):
    m = rod(*spec)
    omega = modes.rest_frequencies(m)
    for gamma in gamma_axis(omega):
        mu_d, mode_d, whirl_d = modes.labelled_frequencies(m, gamma)
        mu_s, mode_s, whirl_s = modes.shortcut_frequencies(omega, gamma)
        assert mode_s.dtype == mode_d.dtype and whirl_s.dtype == whirl_d.dtype
        assert relative_error(mu_s, mu_d, omega[0]) < RTOL, gamma
        direct = {(k, w): f for f, k, w in zip(mu_d, mode_d, whirl_d, strict=True)}
        short = {(k, w): f for f, k, w in zip(mu_s, mode_s, whirl_s, strict=True)}
        assert direct.keys() == short.keys() and len(short) == 2 * m.n, gamma
        for key, f in short.items():
            assert abs(f - direct[key]) <= RTOL * max(f, omega[0]), (gamma, key)
        # the same order wherever the frequencies are apart (ties may come either way)
        apart = (
            np.r_[True, np.diff(mu_s) > 1e-6 * omega[0]]
            & np.r_[np.diff(mu_s) > 1e-6 * omega[0], True]
        )
        assert np.array_equal(mode_s[apart], mode_d[apart]), gamma
        assert np.array_equal(whirl_s[apart], whirl_d[apart]), gamma


def test_shortcut_labels_at_and_past_the_rest_frequencies():
    omega = np.array([2.0, 5.0])
    # at gamma = omega_1 the forward branch of mode 1 is 0 and comes first
    mu, mode, whirl = modes.shortcut_frequencies(omega, 2.0)
    np.testing.assert_array_equal(mu, [0.0, 3.0, 4.0, 7.0])
    np.testing.assert_array_equal(mode, [1, 2, 1, 2])
    np.testing.assert_array_equal(whirl, [1, 1, -1, -1])
    # past it |omega_1 - gamma| = gamma - omega_1 stays forward
    mu, mode, whirl = modes.shortcut_frequencies(omega, 3.0)
    np.testing.assert_array_equal(mu, [1.0, 2.0, 5.0, 8.0])
    np.testing.assert_array_equal(mode, [1, 2, 1, 2])
    np.testing.assert_array_equal(whirl, [1, 1, -1, -1])
    # gamma = 0: each pair ties, forward first
    mu, mode, whirl = modes.shortcut_frequencies(omega, 0.0)
    np.testing.assert_array_equal(mu, [2.0, 2.0, 5.0, 5.0])
    np.testing.assert_array_equal(mode, [1, 1, 2, 2])
    np.testing.assert_array_equal(whirl, [1, -1, 1, -1])
    # crossing at gamma = 1.5: mode 2 forward (3.5) meets mode 1 backward (3.5)
    mu, mode, whirl = modes.shortcut_frequencies(omega, 1.5)
    np.testing.assert_array_equal(mu, [0.5, 3.5, 3.5, 6.5])
    np.testing.assert_array_equal(mode, [1, 1, 2, 2])
    np.testing.assert_array_equal(whirl, [1, -1, 1, -1])


@pytest.mark.parametrize("shortcuts", [True, False])
@pytest.mark.parametrize("alpha, beta, n", [(0.1, 1.0, 4), (1.0, 0.5, 8)])
def test_exact_crossings_keep_every_branch(shortcuts, alpha, beta, n):
    # Exactly at a crossing the direct eigenvectors of the double frequency are any mix of
    # the two branches: naming each by its largest share could name one branch twice (one
    # branch_frequency NaN); the direct path assigns the modes one to one.
    m = modal.galerkin(alpha, beta, n)
    omega = modes.rest_frequencies(m)
    for gamma in crossings(omega):
        inputs = inputs_of("galerkin", alpha, beta, n, gamma, shortcuts)
        out = simulate("modes", inputs)
        branch = out["branch_frequency"][:n]
        assert np.isfinite(branch).all(), gamma
        np.testing.assert_allclose(branch[:, 0], np.abs(omega - gamma), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(branch[:, 1], omega + gamma, rtol=1e-9)


@pytest.mark.parametrize("spec", ROD_MODELS, ids=lambda s: "-".join(map(str, s)))
def test_simulate_modes_shortcut_equals_direct(spec):
    m = rod(*spec)
    omega = modes.rest_frequencies(m)
    worst = 0.0
    for gamma in gamma_axis(omega):
        # the worker's way: one model object for every gamma
        short = simulate("modes", inputs_of(*spec, gamma, True), model=m)
        direct = simulate("modes", inputs_of(*spec, gamma, False), model=m)
        # and without a model, as a user calls it
        plain = simulate("modes", inputs_of(*spec, gamma, True))
        for name in ("frequency", "branch_frequency", "omega"):
            assert short[name].shape == direct[name].shape
            err = relative_error(short[name].ravel(), direct[name].ravel(), omega[0])
            assert err < RTOL, (name, gamma, err)
            worst = max(worst, err)
            np.testing.assert_array_equal(plain[name], short[name])
        assert short["status"] == direct["status"] == 0
        # omega is the very same eigen-solve either way
        np.testing.assert_array_equal(short["omega"], direct["omega"])
    assert worst > 0.0  # the two really are different computations


def _assert_datasets_close(a, b):
    assert set(a.variables) == set(b.variables)
    # the attributes record the study as given: only its shortcuts setting may differ
    differ = ("shortcuts", "study_text")
    assert {k: v for k, v in a.attrs.items() if k not in differ} == {
        k: v for k, v in b.attrs.items() if k not in differ
    }
    for name in a.coords:
        np.testing.assert_array_equal(a[name].values, b[name].values)
    floor = float(np.nanmin(b["omega"].values))
    for name in a.data_vars:
        assert a[name].dims == b[name].dims, name
        x, y = a[name].values, b[name].values
        if x.dtype.kind == "f":
            assert relative_error(x.ravel(), y.ravel(), floor) < RTOL, name
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    ("system", "sweep"),
    [
        ({"alpha": 0.1, "beta": 1.0, "N": 6}, {"alpha": [0.0, 0.1, 1.0], "N": [4, 8]}),
        ({"alpha": 0.5, "beta": 0.6, "N": 1}, {"model": ["galerkin", "liu"], "N": [1, 3]}),
    ],
)
def test_study_with_and_without_shortcuts(system, sweep):
    gammas = [*np.linspace(0.0, 40.0, 41).tolist(), 2.9678384, 3.5160153]
    base = study(MODES, {**sweep, "gamma": gammas}, system=system, modes={"count": 8})
    short = hubrod_sweep.run(base, workers=2)
    direct = hubrod_sweep.run(study(base, study={"shortcuts": False}), workers=2)
    override = hubrod_sweep.run(base, workers=1, shortcuts=False)
    assert short.frequency.dims[-1] == "mode" and "gamma" in short.frequency.dims
    _assert_datasets_close(short, direct)
    _assert_datasets_close(short, override)
    assert np.isfinite(short.branch_frequency.values[..., 0, :]).all()


def _counting(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(name)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


@pytest.mark.parametrize("shortcuts", [True, False])
def test_worker_does_one_eigen_solve_per_model(monkeypatch, shortcuts):
    gammas = np.linspace(0.0, 30.0, 100).tolist()
    grid = api.prepare(
        study(MODES, {"alpha": [0.1, 0.5], "gamma": gammas}), shortcuts=shortcuts
    ).grid
    cases = [grid.case_inputs(i) for i in range(grid.n_cases)]
    assert all(c["shortcuts"] is shortcuts for c in cases)
    rest = _counting(monkeypatch, scipy.linalg, "eigh")  # modal.RodModel.frequencies
    state = _counting(monkeypatch, np.linalg, "eig")  # modes.labelled_frequencies
    out = worker.run_chunk("modes", cases, ["frequency", "branch_frequency", "omega", "status"])
    assert out["frequency"].shape == (200, 4)
    if shortcuts:
        assert len(rest) == 2  # one per (alpha, beta, N), for 100 gamma values each
        assert state == []
    else:
        assert len(rest) == len(state) == 200
    # a second chunk of the same rod builds a new model object: one more solve, not 100
    worker.run_chunk("modes", cases[:100], ["frequency"])
    assert len(rest) == (3 if shortcuts else 300)


def test_cache_without_a_model_keys_on_the_inputs(monkeypatch):
    rest = _counting(monkeypatch, modes, "rest_frequencies")
    for gamma in np.linspace(0.0, 5.0, 20):
        for alpha in (0.1, 0.2):
            simulate("modes", inputs_of("galerkin", alpha, 1.0, 5, gamma, True))
    assert len(rest) == 2
    simulate("modes", inputs_of("galerkin", 0.1, 0.9, 5, 1.0, True))
    simulate("modes", inputs_of("liu", 0.1, 1.0, 1, 1.0, True))
    assert len(rest) == 4


def test_cache_is_bounded_and_holds_its_models():
    cache = modes.RestFrequencyCache(size=3)
    built = [modal.galerkin(0.1 * i, 1.0, 3) for i in range(5)]
    for m in built:
        omega = cache.get(("object", id(m)), lambda m=m: m)
        assert not omega.flags.writeable
        np.testing.assert_array_equal(omega, m.frequencies())
    assert len(cache) == 3
    # the oldest were dropped: asking again solves again (a build call), the newest do not
    calls = []
    cache.get(("object", id(built[0])), lambda: calls.append(0) or built[0])
    cache.get(("object", id(built[4])), lambda: calls.append(4) or built[4])
    assert calls == [0]
