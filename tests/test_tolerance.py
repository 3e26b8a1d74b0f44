"""[time] tolerance: the engine chooses N and dt per case, meets its target and says so.

Tested through what a user gets (``execute.worker.simulate``, ``tolerance.choose`` and
studies), not through the controller's insides: the target met against references
converged in N and dt that tolerance mode never sees, the estimate honest, the recorded
choice reproducible as an ordinary study. The cases here were not used to tune tolerance
mode. Errors are measured as it defines them: the largest |tip - tip_ref| over the stored
samples over the largest |tip_ref|, with tip = tip_v + i tip_w. The references: the modal
method at N = 128 and a quarter of the sample spacing (prescribed; its steps checked
against scipy's DOP853 on the fixed-axes form), RK4 at its stability limit at an N checked
against a smaller one (torque).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import cli, tolerance
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import status
from hubrod_sweep.kernels.bases import shape_values
from hubrod_sweep.methods import registry, step_limits
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.tolerance import error_model, space_model
from hubrod_sweep.tolerance.error_model import relative_difference
from tests.test_prescribed import fixed_axes_reference

# Untuned cases: a prescribed spin-up with the mass at 0.7 L, a torque-driven heavy hub.
PRESCRIBED = {
    "alpha": 0.3,
    "beta": 0.7,
    "delta": 0.1,
    "gamma0": 0.8,
    "T": 4.0,
    "t_end": 15.0,
    "save_dt": 0.05,
    "model": "galerkin",
}
TORQUE = {
    "alpha": 0.25,
    "beta": 0.65,
    "delta": 0.12,
    "eta_h": 3.0,
    "eta_1": 1e-5,
    "E0": 1.5,
    "T": 5.0,
    "t_end": 6.0,
    "save_dt": 0.05,
    "model": "galerkin",
}
TOLERANCES = (1e-3, 1e-5)
# The estimate is honest: true error / estimate within this band. At least 1/4: an
# estimate, not a loose bound; at most 4/3 (1 / tolerance mode's acceptance share 0.75):
# a run accepted on its estimate meets its tolerance.
HONEST = (0.25, 4.0 / 3.0)
# ... in the torque scene the guard holds every accepted run to a run at half its N with a
# rate q = 2.5 below the error's (about 3), and takes the difference of unresolved N as the
# error itself: estimates up to ten times the truth, never below 3/4 of it.
HONEST_TORQUE = (0.1, 4.0 / 3.0)
# ... except for RK4 and Newmark runs accepted at the first rungs' largest N, whose
# estimate is extrapolated from three rungs with no misfit to widen it: at most this.
EXTRAPOLATED = (0.25, 2.5)
# Outputs that a rerun of the recorded choice reproduces bit for bit.
REPRODUCED = ("tip_v", "tip_w", "root_mv", "root_mw", "gamma", "tip_v_max", "status")


def tip(out: dict) -> np.ndarray:
    return np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])


def rk4_at_limit(inputs: dict, n: int) -> dict:
    """The torque case at N = n by RK4 at its largest stable step."""
    case = {**inputs, "N": n, "integrator": "rk4"}
    rate = step_limits.fastest_rate("torque", case, scenes.build_model(case))
    m = int(np.ceil(case["save_dt"] * rate / step_limits.RK4_STABILITY)) + 1
    return simulate("torque", {**case, "dt": case["save_dt"] / m})


def torque_reference(inputs: dict, n: int, n_check: int, tol: float) -> np.ndarray:
    """RK4 at N = n, converged in N to within 0.2 tol (against N = n_check)."""
    ref = tip(rk4_at_limit(inputs, n))
    assert relative_difference(tip(rk4_at_limit(inputs, n_check)), ref) < 0.2 * tol
    return ref


def meets(out: dict, ref: np.ndarray, tol: float, honest: tuple = HONEST) -> None:
    """The case met ``tol`` against ``ref``, said so, and its estimate is honest."""
    achieved = relative_difference(tip(out), ref)
    estimate = out["error_estimate"]
    assert out["status"] == status.OK or out["status"] in status.FLAGS  # (not a failure)
    assert achieved <= tol, (achieved, out["N_chosen"], out["dt_chosen"], estimate)
    assert estimate <= tol, (estimate, out["N_chosen"])
    assert honest[0] <= achieved / estimate <= honest[1], (achieved, estimate)


def reproducible(scene: str, inputs: dict, out: dict) -> None:
    """The recorded choice, rerun as an ordinary study, gives the same outputs bit for bit;
    its step is the sample spacing over a whole number (a valid ordinary study)."""
    ordinary = {k: v for k, v in inputs.items() if k != "target_error"}
    chosen = {"N": out["N_chosen"], "dt": out["dt_chosen"], "integrator": out["method_chosen"]}
    again = simulate(scene, {**ordinary, **chosen})
    for name in REPRODUCED:
        assert np.array_equal(out[name], again[name]), name
    ratio = inputs["save_dt"] / out["dt_chosen"]
    assert abs(ratio - round(ratio)) < 1e-9


@pytest.fixture(scope="module")
def prescribed_reference() -> np.ndarray:
    ref = tip(simulate("prescribed", {**PRESCRIBED, "N": 128, "dt": 0.0125, "integrator": "modal"}))
    # converged in N ...
    coarser = tip(
        simulate("prescribed", {**PRESCRIBED, "N": 96, "dt": 0.025, "integrator": "modal"})
    )
    assert relative_difference(coarser, ref) < 0.02 * min(TOLERANCES)
    # ... and the modal method's steps against an independent integrator (DOP853), at N = 4
    short = {**PRESCRIBED, "N": 4, "t_end": 6.0}
    tau = np.arange(121) * 0.05
    dop_v, dop_w = fixed_axes_reference(short, tau)
    modal4 = tip(simulate("prescribed", {**short, "dt": 0.0125, "integrator": "modal"}))
    assert relative_difference(modal4, dop_v + 1j * dop_w) < 1e-8
    return ref


@pytest.fixture(scope="module")
def torque_ref() -> np.ndarray:
    return torque_reference(TORQUE, 40, 32, min(TOLERANCES))


# --------------------------------------------------------------------------- target met


@pytest.mark.parametrize("tol", TOLERANCES)
def test_prescribed_case_meets_its_tolerance(tol, prescribed_reference):
    out = simulate("prescribed", {**PRESCRIBED, "target_error": tol})
    assert out["method_chosen"] == registry.default_for("prescribed")
    meets(out, prescribed_reference, tol)
    assert out["dt_chosen"] <= PRESCRIBED["save_dt"]


@pytest.mark.parametrize("method", [None, "rk4"], ids=["default method", "rk4"])
@pytest.mark.parametrize("tol", TOLERANCES)
def test_torque_case_meets_its_tolerance(tol, method, torque_ref):
    case = {**TORQUE, "target_error": tol, **({"integrator": method} if method else {})}
    out = simulate("torque", case)
    assert out["method_chosen"] == (method or registry.default_for("torque"))
    meets(out, torque_ref, tol, honest=HONEST_TORQUE)


# Torque cases that exercise the default method's harder paths, each with its reference
# (RK4 at N, checked against N_check) and a tolerance.
HARD_TORQUE = {
    # a light, fast hub strongly coupled to the rod: the exponential method's order falls
    # below 4 as N grows, and is measured (taken as 4, this case misses 1e-4)
    "order falls": (
        {"alpha": 0.0612818, "beta": 0.7561136, "delta": 0.2796787, "eta_h": 1.0450046,
         "E0": 2.6318282, "T": 9.7434095, "t_end": 15.0},
        1e-4, 64, 48,
    ),
    # the mass near the clamp and a light hub, some 70 modes at 1e-5: the time error there
    # is far larger than at the first rungs' N and is measured again on the accepted run
    # (unmeasured, the estimate is some 3x low)
    "time error grows with N": (
        {"alpha": 3.0331206, "beta": 0.2007252, "delta": 0.2737210, "eta_h": 1.5350311,
         "E0": 1.0163110, "T": 4.8355815, "t_end": 11.2226989},
        1e-5, 96, 64,
    ),
    # a long run, so a coarse ladder grid with large time errors: the first rungs take a
    # time probe's step where it is fine enough against their differences
    "shared rungs": ({**TORQUE, "t_end": 30.0}, 1e-6, 96, 64),
}  # fmt: skip


# (the references at N = 96 make these two the file's slowest)
SLOW = ("time error grows with N", "shared rungs")


@pytest.mark.parametrize(
    "name", [pytest.param(k, marks=[pytest.mark.slow] if k in SLOW else []) for k in HARD_TORQUE]
)
def test_hard_torque_case_meets_its_tolerance(name):
    inputs, tol, n_ref, n_check = HARD_TORQUE[name]
    case = {"eta_1": 1e-5, "save_dt": 0.05, "model": "galerkin", **inputs}
    out = simulate("torque", {**case, "target_error": tol})
    meets(out, torque_reference(case, n_ref, n_check, tol), tol, honest=HONEST_TORQUE)
    reproducible("torque", {**case, "target_error": tol}, out)


# A heavy mass near the clamp (lambda_N beta reaches pi only from N = 16): the first rungs
# do not resolve its local mode, and a fit on them alone understates the error of N = 28
# fifteenfold; the guard against a run at half the N (``space_model.FREE_GUARD``) holds it.
NEAR_CLAMP = {"alpha": 6.89, "beta": 0.068, "delta": 0.45, "eta_h": 4.18, "eta_1": 1e-5,
              "E0": 1.5, "T": 6.0, "t_end": 12.0, "save_dt": 0.05, "model": "galerkin"}  # fmt: skip


EXP = {"integrator": "exponential"}


def exponential_reference(inputs: dict, n: int, n_check: int, tol: float) -> np.ndarray:
    """The exponential method at N = n and save_dt / 16, converged in N to 0.05 tol."""
    runs = [
        tip(simulate("torque", {**inputs, "N": k, "dt": inputs["save_dt"] / 16, **EXP}))
        for k in (n, n_check)
    ]
    assert relative_difference(runs[1], runs[0]) < 0.05 * tol
    return runs[0]


@pytest.mark.parametrize("tol", [1e-4, 1e-5])
def test_mass_near_the_clamp_meets_its_tolerance(tol):
    ref = exponential_reference(NEAR_CLAMP, 320, 224, tol)
    out = simulate("torque", {**NEAR_CLAMP, "target_error": tol})
    assert out["target_met"] == 1 and out["N_chosen"] >= 2 * space_model.resolved_n(NEAR_CLAMP)
    meets(out, ref, tol, honest=HONEST_TORQUE)


# --------------------------------------------------------------------------- the choice


@pytest.mark.parametrize(
    ("scene", "inputs"),
    [("prescribed", PRESCRIBED), ("torque", TORQUE)],
    ids=["prescribed", "torque"],
)
def test_recorded_choice_is_what_ran(scene, inputs):
    case = {**inputs, "target_error": 1e-4}
    reproducible(scene, case, simulate(scene, case))


@pytest.mark.parametrize(
    ("scene", "inputs", "loose", "tight"),
    [("prescribed", PRESCRIBED, 1e-3, 1e-6), ("torque", TORQUE, 1e-3, 1e-5)],
    ids=["prescribed", "torque"],
)
def test_tighter_tolerance_takes_more_modes(scene, inputs, loose, tight):
    a = simulate(scene, {**inputs, "target_error": loose})
    b = simulate(scene, {**inputs, "target_error": tight})
    assert a["N_chosen"] < b["N_chosen"] <= registry.get(b["method_chosen"]).n_cap
    assert b["error_estimate"] < a["error_estimate"]


@pytest.mark.parametrize("method", ["rk4", "newmark"])
def test_explicit_method_is_used(method):
    short = {**PRESCRIBED, "t_end": 4.0}
    ref = tip(simulate("prescribed", {**short, "N": 128, "dt": 0.0125, "integrator": "modal"}))
    case = {**short, "target_error": 1e-4, "integrator": method}
    out = simulate("prescribed", case)
    assert out["method_chosen"] == method
    meets(out, ref, 1e-4, honest=EXTRAPOLATED)
    reproducible("prescribed", case, out)
    if registry.get(method).step_limit:  # within RK4's stability limit (Newmark has none)
        chosen = {**short, "N": out["N_chosen"], "integrator": method}
        rate = step_limits.fastest_rate("prescribed", chosen, scenes.build_model(chosen))
        assert out["dt_chosen"] * rate <= step_limits.RK4_STABILITY


def test_liu_model_only_chooses_dt():
    liu = {**PRESCRIBED, "model": "liu"}
    fine = {**liu, "N": 1, "dt": PRESCRIBED["save_dt"] / 64}
    ref = tip(simulate("prescribed", {**fine, "integrator": "rk4"}))
    assert (
        relative_difference(tip(simulate("prescribed", {**fine, "integrator": "modal"})), ref)
        < 1e-9
    )
    for tol in (1e-3, 1e-6):
        out = simulate("prescribed", {**liu, "target_error": tol})
        assert out["N_chosen"] == 1
        meets(out, ref, tol)
        reproducible("prescribed", {**liu, "target_error": tol}, out)


def test_choice_records_its_runs():
    """``tolerance.choose``: the returned run is one of the runs it made, on the study's
    grid, and its estimate is the sum of the space and time parts."""
    choice = tolerance.choose("torque", {**TORQUE, "target_error": 1e-4})
    assert any(r is choice.run for r in choice.runs) and choice.run.final
    assert choice.run.save_dt == TORQUE["save_dt"]
    assert choice.error_estimate == choice.space_estimate + choice.time_estimate


def test_modal_coordinates_are_refused():
    for option in ("with_modal", "full_state"):
        with pytest.raises(ValueError, match="modal coordinates"):
            simulate("prescribed", {**PRESCRIBED, "target_error": 1e-3}, **{option: True})


@pytest.mark.parametrize(
    ("scene", "tol", "match"),
    [("modes", 1e-3, "time-stepped scenes"), ("prescribed", 0.5, r"\(0, 0.1\]"),
     ("prescribed", None, r"\(0, 0.1\]")],
    ids=["modes scene", "too large", "none"],
)  # fmt: skip
def test_choose_refuses_what_it_cannot_choose_for(scene, tol, match):
    with pytest.raises(ValueError, match=match):
        tolerance.choose(scene, {**PRESCRIBED, "target_error": tol})


# --------------------------------------------------------------------------- error model


def test_static_tail_is_the_compliance_beyond_n():
    """s(N): the tip compliance sum_i phi_i(1) a_i / lambda_i^4 beyond mode N, relative."""
    alpha, beta, n_all = 0.8, 0.35, 400
    k0, ints, tip_rows, _ = modal.bare_rod(n_all)
    terms = tip_rows * (ints + alpha * modal.shapes(beta, n_all)) / k0
    shapes = error_model.error_shapes(alpha, beta, 60)
    for n in (0, 1, 4, 17, 60):
        assert shapes.s[n] == pytest.approx(terms[n:].sum() / terms.sum(), rel=1e-9, abs=1e-15)
    assert shapes.s_env[17] == pytest.approx(np.abs(shapes.s[17:]).max())


def test_fit_recovers_the_series_of_exact_model_data():
    """Tips made exactly of y + w(N) G + s(N) H give back G and H, also leaving one out
    (to the bias of the fit's small ridge, FIT_RCOND = 1e-6 on unit columns)."""
    shapes = error_model.error_shapes(0.6, 0.45, 40)
    rng = np.random.default_rng(5)
    y, g, h = (rng.normal(size=(3, 80)) + 1j * rng.normal(size=(3, 80))) * [[1.0], [1e-2], [1e-3]]
    ns = [2, 3, 5, 9, 17]
    tips = [y + shapes.w[n] * g + shapes.s[n] * h for n in ns]
    gh, others = error_model.fit_errors(shapes, ns, tips, leave_out=True)
    assert len(others) == len(ns) - 1
    for fit in [gh, *others]:
        assert np.max(np.abs(fit[0] - g)) < 1e-4 * np.max(np.abs(g))
        assert np.max(np.abs(fit[1] - h)) < 1e-4 * np.max(np.abs(h))
    # ``fit_model``: the same from tips that also carry time errors dt^p K, which it takes
    # off; exact data leave a misfit of the ridge's bias only
    k_time = rng.normal(size=80) + 1j * rng.normal(size=80)
    dt_p = [1e-3, 2e-3, 5e-4, 1e-4, 3e-4]
    timed = [tip + d * k_time for tip, d in zip(tips, dt_p, strict=True)]
    fit, exact_misfit, scale = error_model.fit_model(shapes, ns, timed, dt_p, k_time)
    assert np.max(np.abs(fit - gh)) < 1e-9 * np.max(np.abs(gh))
    assert exact_misfit < 1e-5 and scale == pytest.approx(np.max(np.abs(timed[-1])), rel=1e-15)
    # on data the two shapes do not fit (noise on one run), the misfit is as defined: the
    # largest relative move of the anchor's estimate when one run is left out of the fit
    timed[2] = timed[2] + 0.5 * np.max(np.abs(timed[2] - timed[-1])) * rng.normal(size=80)
    fit, misfit, scale = error_model.fit_model(shapes, ns, timed, dt_p, k_time)
    plain = [tip - d * k_time for tip, d in zip(timed, dt_p, strict=True)]
    gh, others = error_model.fit_errors(shapes, ns, plain, leave_out=True)
    est = error_model.space_errors(shapes, gh, scale, [ns[-1]])[0]
    moves = [abs(error_model.space_errors(shapes, o, scale, [ns[-1]])[0] - est) for o in others]
    assert misfit == pytest.approx(max(moves) / est, rel=1e-9) and misfit > 10 * exact_misfit


def test_space_bounds_bound_the_errors():
    """``space_bounds`` is non-increasing and at least ``space_errors`` at every N."""
    shapes = error_model.error_shapes(0.6, 0.45, 40)
    rng = np.random.default_rng(3)
    gh = rng.normal(size=(2, 50)) + 1j * rng.normal(size=(2, 50))
    errors = error_model.space_errors(shapes, gh, 2.0)
    bounds = error_model.space_bounds(shapes, gh, 2.0)
    assert np.all(bounds >= errors * (1.0 - 1e-12)) and np.all(np.diff(bounds) <= 0.0)


def test_error_shapes_mode_values_are_the_direct_ones():
    """The shapes' phi_i(beta) over N_SHAPES modes (the high modes cheaply) are the direct
    formula's, to round-off."""
    lam, sigma, growth = modal.mode_constants(error_model.N_SHAPES)
    for beta in np.linspace(0.0, 1.0, 41):
        direct = np.empty((1, lam.size))
        shape_values(np.array([beta]), lam, sigma, growth, direct)
        fast = error_model.error_shapes(0.5, beta, 4).u
        assert np.max(np.abs(fast - direct[0])) < 1e-11


def test_error_shapes_are_the_models_own():
    shapes = error_model.error_shapes(0.5, 0.7, 24)
    exact = modal.galerkin(0.5, 0.7, 200).frequencies()[0]
    for n in (2, 5, 12, 24):
        w = modal.galerkin(0.5, 0.7, n).frequencies()[0] / exact - 1.0
        assert shapes.w[n] == pytest.approx(w, rel=2e-2)
    assert np.all(np.diff(shapes.w[1:]) <= 0) and np.all(np.diff(shapes.s_env) <= 0)
    assert not error_model.error_shapes(0.0, 0.7, 24).w.any()  # no mass: modes are exact


def test_free_hub_error_is_that_of_the_dense_eigen_solve():
    """The free hub's frequency error by inverse iteration is what the dense generalised
    eigen-solve of the same N_HUB_EIGEN-mode problem gives, on random rods."""
    from scipy.linalg import eigh

    rng = np.random.default_rng(11)
    n = error_model.N_HUB_EIGEN
    for _ in range(40):
        alpha, beta = rng.uniform(0.0, 20.0), rng.uniform(0.05, 1.0)
        delta, eta_h = rng.uniform(0.0, 0.5), rng.uniform(0.05, 30.0)
        hub = delta**2 / (eta_h + delta**2 * (1.0 + alpha))
        sh = error_model.error_shapes(alpha, beta, 96)
        k4, a, u = sh.k4, sh.a, sh.u
        mass = np.eye(n) + alpha * np.outer(u[:n], u[:n]) - hub * np.outer(a[:n], a[:n])
        w2, vec = eigh(np.diag(k4[:n]), mass, subset_by_index=[0, 0])
        mu, x = float(w2[0]), vec[:, 0]
        lx = alpha * u * (u[:n] @ x) - hub * a * (a[:n] @ x)
        terms = mu * mu * lx * lx / (k4 - mu)
        tail = np.cumsum(terms[::-1])[::-1][:97] / (x @ mass @ x * mu) / 2.0
        fast = error_model.free_hub_error(alpha, hub, k4, a, u, 96)
        assert np.allclose(fast[1:], tail[1:], rtol=1e-6, atol=0.0)


# --------------------------------------------------------------------------- studies

STUDY = """\
[study]
name = "tol"
scene = "{scene}"
[system]
alpha = 0.3
beta = 0.7
delta = 0.1
{system}
[motion]
gamma0 = 0.8
T = 2.0
[time]
t_end = 4.0
save_dt = 0.05
{time}
{sweep}
"""


def write(tmp_path, scene="prescribed", system="", time="target_error = 1e-4", sweep=""):
    path = tmp_path / "tol.toml"
    path.write_text(STUDY.format(scene=scene, system=system, time=time, sweep=sweep))
    return path


def test_study_with_a_tolerance_sweep_records_the_choice(tmp_path, capsys):
    study = write(
        tmp_path, time="", sweep="[sweep]\ntarget_error = [1e-3, 1e-5]\nbeta = [1.0, 0.7]"
    )
    output = tmp_path / "tol.nc"
    code = cli.main([str(study), "--output", str(output), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    with xr.open_dataset(output) as ds:
        assert ds.N_chosen.dims == ("target_error", "beta") and ds.N_chosen.dtype.kind == "i"
        assert ds.dt_chosen.dims == ds.error_estimate.dims == ("target_error", "beta")
        for name in ("N_chosen", "dt_chosen", "error_estimate"):
            assert ds[name].attrs["long_name"] and "units" in ds[name].attrs
        assert "c" not in ds and "e" not in ds and "mode_index" not in ds.dims
        assert ds.tip_v.dims == ("target_error", "beta", "tau")
        assert (ds.error_estimate.values <= ds.target_error.values[:, None]).all()
        met = ds.error_estimate.values <= ds.target_error.values[:, None]
        assert ds.target_met.dtype.kind == "i" and (ds.target_met.values == met).all()
        assert ds.where(ds.target_met == 1).tip_v_max.notnull().all()
        chosen = ds.N_chosen.values  # (target_error, beta)
        assert (chosen[1] > chosen[0]).all() and (chosen >= 2).all()
        assert ds.attrs["integrator"] == "modal" and "N" not in ds.attrs  # (N_chosen)
        assert "dt" not in ds.attrs and (ds.status == 0).all()
        # each case is the run its recorded choice describes
        case = {"target_error": 1e-5, "beta": 0.7}
        one = simulate(
            "prescribed",
            {
                "alpha": 0.3, "beta": 0.7, "delta": 0.1, "gamma0": 0.8, "T": 2.0,
                "t_end": 4.0, "save_dt": 0.05, "integrator": "modal", "model": "galerkin",
                "N": int(ds.N_chosen.sel(**case)),
                "dt": float(ds.dt_chosen.sel(**case)),
            },
        )  # fmt: skip
        assert np.array_equal(ds.tip_w.sel(**case).values, one["tip_w"])


def test_torque_study_with_a_tolerance(tmp_path, capsys):
    body = STUDY.replace("[motion]\ngamma0 = 0.8\nT = 2.0", "[torque]\nE0 = 1.0\nT = 2.0")
    path = tmp_path / "torque.toml"
    path.write_text(
        body.format(scene="torque", system="eta_h = 5.0", time="target_error = 1e-3", sweep="")
    )
    output = tmp_path / "torque.nc"
    code = cli.main([str(path), "--output", str(output), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    with xr.open_dataset(output) as ds:
        assert ds.N_chosen.dims == () and int(ds.N_chosen) >= 2
        assert float(ds.error_estimate) <= 1e-3 and ds.attrs["integrator"] == "exponential"


@pytest.mark.parametrize(
    ("body", "fragments"),
    [
        ({"system": "N = 8"}, ["system.N = 8", "time.target_error chooses N and dt", "remove"]),
        ({"time": "target_error = 1e-4\ndt = 0.01"}, ["time.dt = 0.01", "remove time.dt"]),
        ({"sweep": "[sweep]\nN = [4, 8]"}, ["sweep.N", "remove sweep.N"]),
        ({"sweep": "[sweep]\ndt = [0.01, 0.005]"}, ["sweep.dt", "remove sweep.dt"]),
        (
            {"time": "", "system": "N = 8", "sweep": "[sweep]\ntarget_error = [1e-3, 1e-4]"},
            ["system.N = 8", "sweep.target_error chooses N and dt"],
        ),
        ({"scene": "modes"}, ["time.target_error = 0.0001", "not to scene 'modes'"]),
        ({"time": "target_error = 0.5"}, ["time.target_error = 0.5", "(0, 0.1]"]),
        ({"time": "target_error = 0.0"}, ["time.target_error = 0.0", "(0, 0.1]"]),
        ({"time": "target_error = -1e-3"}, ["time.target_error = -0.001", "(0, 0.1]"]),
        ({"time": "target_error = 'tight'"}, ["time.target_error = 'tight'", "number"]),
        ({"time": "target_eror = 1e-4"}, ["time.target_eror", "did you mean 'target_error'"]),
    ],
    ids=[
        "N given", "dt given", "N swept", "dt swept", "N with a swept tolerance", "modes scene",
        "above 0.1", "zero", "negative", "not a number", "misspelt",
    ],
)  # fmt: skip
def test_bad_tolerance_input_is_refused_in_one_line(tmp_path, capsys, body, fragments):
    study = write(tmp_path, **body)
    output = tmp_path / "out.nc"
    code = cli.main([str(study), "--output", str(output), "--quiet"])
    out, err = capsys.readouterr()
    assert code == cli.EXIT_INVALID and err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and out == "" and str(study) in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)
    assert not output.exists()


def test_overrides_follow_the_same_rules(tmp_path):
    from hubrod_sweep import api
    from hubrod_sweep.study.load import ConfigError

    with pytest.raises(ConfigError, match=r"overrides\.N"):
        api.prepare(write(tmp_path), N=8)
    with pytest.raises(ConfigError, match=r"system\.N"):
        api.prepare(write(tmp_path, system="N = 8", time=""), target_error=1e-4)
    prepared = api.prepare(write(tmp_path, time=""), target_error=1e-4)
    assert prepared.study.time.target_error == 1e-4 and prepared.study.time.integrator == "modal"
    # a save_dt that is no multiple of the (unused) nominal dt is fine with a tolerance
    assert api.prepare(write(tmp_path), save_dt=0.035).study.time.save_dt == 0.035
    with pytest.raises(ConfigError, match="whole multiple"):
        api.prepare(write(tmp_path, time=""), save_dt=0.035)


LIGHT_HUB = """[study]
name = "tq_tol"
scene = "torque"
[system]
alpha = 9.3115
beta = 0.7894
delta = 0.4855
eta_h = 0.2006
eta_1 = 0.0
[torque]
E0 = 0.018044
T = 22.197
[time]
t_end = 28.95
save_dt = 0.05
target_error = 1e-5
"""


@pytest.mark.slow
def test_a_light_hub_whose_check_refuses_a_finer_step_meets_its_target(tmp_path, capsys):
    """The exponential method's coupling check refuses a step half as long as one it lets
    through (the light hub, eta_h = 0.2, against a heavy rod): the choice takes only steps
    the check allows, the case runs (exit 0, status 0), and its estimate holds against an
    independent RK4 reference at N 72."""
    study = tmp_path / "tq_tol.toml"
    study.write_text(LIGHT_HUB)
    output = tmp_path / "tq_tol.nc"
    code = cli.main([str(study), "--output", str(output), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    with xr.open_dataset(output) as ds:
        assert int(ds.status) == 0 and int(ds.target_met) == 1
        got = ds.tip_v.values + 1j * ds.tip_w.values
        estimate = float(ds.error_estimate)
    inputs = {
        "alpha": 9.3115, "beta": 0.7894, "delta": 0.4855, "eta_h": 0.2006, "eta_1": 0.0,
        "E0": 0.018044, "T": 22.197, "t_end": 28.95, "save_dt": 0.05, "model": "galerkin",
        "substep": True, "integrator": "rk4", "dt": 0.05,
    }  # fmt: skip
    ref = simulate("torque", {**inputs, "N": 72})
    true = error_model.relative_difference(got, ref["tip_v"] + 1j * ref["tip_w"])
    assert true <= 1e-5 and true <= 4.0 / 3.0 * estimate
