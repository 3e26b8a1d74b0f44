"""[time] tolerance: the engine chooses N and dt per case and meets the target it is given.

The cases here were not used to tune ``hubrod_sweep.tolerance.controller`` (that was done on the
paper's Fig. 5 and Fig. 8 cases and on random validation sets). Errors are measured as the
module defines them: the largest |tip - tip_ref| over the stored samples over the largest
|tip_ref|, with tip = tip_v + i tip_w, against references converged in N and dt that the
module never sees: the modal method at N = 128 and a quarter of the sample spacing
(prescribed; its time stepping is checked here against scipy's DOP853 on the fixed-axes
form), RK4 at N = 40 at its stability limit (torque; checked against N = 32).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import cli
from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import error_shapes as error_shapes_kernels
from hubrod_sweep.kernels.bases import shape_values
from hubrod_sweep.methods import modal as fixed_axes
from hubrod_sweep.methods import registry, step_limits
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.tolerance import controller as tolerance
from hubrod_sweep.tolerance import error_model
from hubrod_sweep.tolerance import first_runs as tolerance_first
from tests.test_prescribed import fixed_axes_reference

# Untuned cases: a prescribed spin-up with the mass at 0.7 L, a torque-driven light hub.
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
# An estimate is an estimate, not a loose bound: within 3x of the error reached, or 4x in
# the torque scene, whose choice returns the run estimated the most accurate among those
# made (at 1e-3 a first rung at N 5, estimated 2.0e-4 and 5.6e-5 off; the cheapest, N 2,
# was estimated 7.1e-4 and 6.1e-4 off).
ESTIMATE_OVER_TRUTH = 4.0


def tip(out) -> np.ndarray:
    return np.asarray(out["tip_v"]) + 1j * np.asarray(out["tip_w"])


def rk4_at_limit(inputs: dict, n: int) -> dict:
    """The torque case at N = n by RK4 at its largest stable step."""
    case = {**inputs, "N": n, "method": "rk4"}
    rate = step_limits.fastest_rate("torque", case, scenes.build_model(case))
    m = int(np.ceil(case["save_dt"] * rate / step_limits.RK4_STABILITY)) + 1
    return simulate("torque", {**case, "dt": case["save_dt"] / m})


@pytest.fixture(scope="module")
def prescribed_reference() -> np.ndarray:
    ref = tip(simulate("prescribed", {**PRESCRIBED, "N": 128, "dt": 0.0125, "method": "modal"}))
    # converged in N ...
    coarser = tip(simulate("prescribed", {**PRESCRIBED, "N": 96, "dt": 0.025, "method": "modal"}))
    assert error_model.relative_difference(coarser, ref) < 0.02 * min(TOLERANCES)
    # ... and the modal method's steps against an independent integrator (DOP853), at N = 4
    short = {**PRESCRIBED, "N": 4, "t_end": 6.0}
    tau = np.arange(121) * 0.05
    dop_v, dop_w = fixed_axes_reference(short, tau)
    modal4 = tip(simulate("prescribed", {**short, "dt": 0.0125, "method": "modal"}))
    assert error_model.relative_difference(modal4, dop_v + 1j * dop_w) < 1e-8
    return ref


@pytest.fixture(scope="module")
def torque_reference() -> np.ndarray:
    ref = tip(rk4_at_limit(TORQUE, 40))
    assert error_model.relative_difference(tip(rk4_at_limit(TORQUE, 32)), ref) < 0.2 * min(
        TOLERANCES
    )
    return ref


@pytest.mark.parametrize("tol", TOLERANCES)
def test_prescribed_case_meets_its_tolerance(tol, prescribed_reference):
    out = simulate("prescribed", {**PRESCRIBED, "tolerance": tol})
    achieved = error_model.relative_difference(tip(out), prescribed_reference)
    assert out["status"] == 0 and out["method_chosen"] == "modal"
    assert achieved <= tol, (achieved, out["N_chosen"], out["error_estimate"])
    assert out["error_estimate"] <= tol
    # the estimate is an estimate, not a loose bound
    assert achieved / 3 <= out["error_estimate"] <= 3 * achieved
    assert out["dt_chosen"] <= PRESCRIBED["save_dt"]


@pytest.mark.parametrize("tol", TOLERANCES)
def test_torque_case_meets_its_tolerance_by_rk4(tol, torque_reference):
    out = simulate("torque", {**TORQUE, "tolerance": tol, "method": "rk4"})
    achieved = error_model.relative_difference(tip(out), torque_reference)
    assert out["status"] == 0 and out["method_chosen"] == "rk4"
    assert achieved <= tol, (achieved, out["N_chosen"], out["error_estimate"])
    assert out["error_estimate"] <= tol
    assert achieved / 3 <= out["error_estimate"] <= ESTIMATE_OVER_TRUTH * achieved


@pytest.mark.parametrize("tol", TOLERANCES)
def test_torque_case_meets_its_tolerance_by_the_exponential_method(tol, torque_reference):
    out = simulate("torque", {**TORQUE, "tolerance": tol})  # (the default method)
    achieved = error_model.relative_difference(tip(out), torque_reference)
    assert out["status"] == 0 and out["method_chosen"] == "exponential"
    assert achieved <= tol, (achieved, out["N_chosen"], out["error_estimate"])
    assert out["error_estimate"] <= tol
    assert achieved / 3 <= out["error_estimate"] <= ESTIMATE_OVER_TRUTH * achieved
    # no step limit from the modes: one step per sample (RK4's step at such N is far
    # less), or the time probe's half step where a first rung there already met the target
    assert TORQUE["save_dt"] / out["dt_chosen"] in (1.0, 2.0)


def validation_case(alpha, beta, delta, eta_h, e0, t_pulse, t_end) -> dict:
    """A torque case as ``benchmarks/tolerance_validation.py`` draws them."""
    return {
        "alpha": alpha, "beta": beta, "delta": delta, "eta_h": eta_h, "eta_1": 1e-05,
        "E0": e0, "T": t_pulse, "t_end": t_end, "save_dt": 0.05, "model": "galerkin",
    }  # fmt: skip


def test_exponential_method_measures_its_order_where_the_coupling_lowers_it():
    """A random validation case (seed 0, case 11: a fast hub, delta = 0.28) where the
    exponential method's order drops below 4 as N grows: assuming 4 from N = 2 missed 1e-4
    by 1.3x and 1e-5 by 4.2x; measured over three steps, the order is lower and met."""
    case = validation_case(0.0612818, 0.7561136, 0.2796787, 1.0450046, 2.6318282, 9.7434095, 15.0)
    ref = tip(rk4_at_limit(case, 48))
    chooser = tolerance._Chooser("torque", {**case, "tolerance": 1e-4, "method": "exponential"})
    choice = chooser.choose()
    assert 2.0 <= chooser.p < 4.0
    achieved = error_model.relative_difference(choice.run.tip, ref[chooser.rows])
    full = tip(choice.run.out)
    assert error_model.relative_difference(full, ref) <= 1e-4 and achieved <= 1e-4
    assert choice.error_estimate <= 1e-4


def test_time_error_is_measured_again_at_a_high_n_where_the_coupling_is_strong():
    """A random validation case (seed 9, case 21: the mass near the clamp, delta = 0.27,
    a light hub) needing some 80 modes at 1e-5, whose time error there is far larger
    than at the first rungs' N = 5 (estimated 3e-7, 8e-6 at N 89, which missed 1e-5 by
    1.07x): measured again on the accepted run, a finer step is taken and the target met."""
    case = validation_case(
        3.0331206, 0.2007252, 0.2737210, 1.5350311, 1.0163110, 4.8355815, 11.2226989
    )
    ref = tip(rk4_at_limit(case, 48))
    chooser = tolerance._Chooser("torque", {**case, "tolerance": 1e-5})
    choice = chooser.choose()
    assert chooser._rechecked and not chooser._weak_coupling()
    steps = {(r.n, r.dt) for r in choice.runs}
    halved = [(n, dt) for n, dt in steps if n >= 15 and (n, dt / 2) in steps]
    assert halved, "no step halving at the final N"
    assert error_model.relative_difference(tip(choice.run.out), ref) <= 1e-5
    assert choice.error_estimate <= 1e-5


def test_weak_coupling_takes_the_time_error_of_order_four_from_two_steps():
    """With the hub heavy against the rod (delta^2 m_t / eta <= WEAK_COUPLING) two time
    probes give the time error at order 4, and their estimate of the study's step holds at
    a much larger N (the truth: that run against one at a quarter of its step; at N 2 the
    time error is less than half of that at N 5 and beyond)."""
    chooser = tolerance._Chooser("torque", {**TORQUE, "tolerance": 1e-5})
    assert chooser._weak_coupling()
    assert chooser.first_runs() is None
    n_time = registry.get("exponential").probing.n_time
    probes = [r for r in chooser.runs if r.n == n_time]
    assert len(probes) == 2 and chooser.p == 4
    h = TORQUE["save_dt"]
    coarse, fine = (chooser.run(16, dt, final=True) for dt in (h, h / 4))
    truth = error_model.relative_difference(coarse.tip, fine.tip)
    assert truth <= chooser.time_error(h) <= 20 * truth
    # the strongly coupled case of the test above is not weak
    strong = {**TORQUE, "delta": 0.28, "eta_h": 1.05, "tolerance": 1e-5}
    assert not tolerance._Chooser("torque", strong)._weak_coupling()


def test_low_rungs_at_the_probes_step_fit_as_finer_ones(monkeypatch):
    """The exponential method's rungs below the highest take the time probe's step when
    their time error is within RUNG_SHARE of their difference to it (SHARED_RUNGS); the
    model fitted to them gives the estimates of rungs at the time share's step."""
    case = {**TORQUE, "t_end": 30.0, "tolerance": 1e-6}  # (a ladder grid coarser than the study's)
    shared = tolerance._Chooser("torque", case)
    shared.first_runs()
    plain = tolerance._Chooser("torque", case)
    plain.info = dataclasses.replace(
        plain.info, probing=dataclasses.replace(plain.info.probing, shared_rungs=False)
    )
    plain.first_runs()
    steps = {c: {r.n: r.dt for r in c.ladder()} for c in (shared, plain)}
    assert any(steps[shared][n] > steps[plain][n] for n in tolerance_first.N_FIRST)
    ns = np.arange(6, 40)
    e_shared = shared.space_errors()[0](ns)
    e_plain = plain.space_errors()[0](ns)
    assert np.allclose(e_shared, e_plain, rtol=0.05)


@pytest.mark.parametrize(
    ("case", "n3_coarse"),
    [({**TORQUE, "t_end": 30.0, "tolerance": 1e-6}, False), ({**TORQUE, "tolerance": 1e-5}, True)],
)
def test_lower_rungs_try_the_coarse_probes_step_when_predicted_to_do(case, n3_coarse):
    """The lowest rung is made at the coarse time probe's step; the next one there only if
    the lowest's difference, scaled by the error shapes, says that it will pass. On a long
    run (a coarse ladder grid, large time errors) N 3 is made at the fine step only, and
    at the coarse step it would indeed have failed; on a short one it passes there."""
    c = tolerance._Chooser("torque", case)
    c.first_runs()
    coarse, fine = (r for r in c.runs[:2])
    assert coarse.n == fine.n == max(tolerance_first.N_FIRST) and coarse.dt == 2 * fine.dt
    made = {(r.n, r.dt) for r in c.runs}
    assert (2, coarse.dt) in made and (2, fine.dt) not in made
    assert ((3, coarse.dt) in made) == n3_coarse and ((3, fine.dt) in made) != n3_coarse
    for n in (2, 3):  # the check each rung at the coarse step passes or would fail
        gap = error_model.relative_difference(c.run(n, coarse.dt, final=False).tip, fine.tip)
        passes = c.time_error(coarse.dt) <= tolerance_first.RUNG_SHARE * gap
        assert passes == (n == 2 or n3_coarse)


def test_next_n_is_aimed_where_the_guard_accepts_within_the_span(monkeypatch):
    """``_target``: the first N the model accepts, or a later one the guard will accept
    too, if within PREDICT_SPAN times it (the exponential method only)."""
    chooser = tolerance._Chooser("torque", {**TORQUE, "tolerance": 1e-4})
    monkeypatch.setattr(chooser, "time_error", lambda dt: 0.0)
    monkeypatch.setattr(chooser, "step", lambda n, final: 0.05)
    guard = {5: 9e-5, 6: 7e-5, 7: 5e-5, 11: 1e-5}
    monkeypatch.setattr(chooser, "predicted_free", lambda n: guard.get(n, 8e-5))
    ns = [5, 6, 7, 8, 11]
    e_ns = [5e-5] * len(ns)
    assert chooser.info.name == "exponential" and chooser._target(ns, e_ns) == 7
    guard[7] = 8e-5  # the guard then accepts only N 11, beyond 2 x 5: the model's N
    assert chooser._target(ns, e_ns) == 5
    chooser.info = dataclasses.replace(  # (a run's cost like N^4: the model's N)
        chooser.info, probing=dataclasses.replace(chooser.info.probing, predict_span=1.0)
    )
    guard[7] = 5e-5
    assert chooser._target(ns, e_ns) == 5


def test_aim_reaches_past_the_bound_to_where_the_guard_accepts():
    """A random torque case (validation seed 11, case 21) whose model is met at N 9 but
    whose guard (the difference to N 5) only lets N 13 or more through: the aim looks past
    the bound's N (within PREDICT_SPAN) and makes one final run, not N 9, 10, ..., 13."""
    case = {
        "alpha": 0.13933024911123093, "beta": 0.9814434278458745, "delta": 0.04689551392845636,
        "save_dt": 0.05, "model": "galerkin", "eta_h": 5.174233072031227, "eta_1": 1e-05,
        "E0": 0.377491275110019, "T": 4.599389408932426, "t_end": 5.838694097668632,
        "tolerance": 1e-5,
    }  # fmt: skip
    c = tolerance._Chooser("torque", case)
    choice = c.choose()
    above = [r.n for r in choice.runs if r.n > max(tolerance_first.N_FIRST)]
    assert above == [choice.run.n] and choice.run.n >= 13
    errors, _ = c.space_errors()
    assert float(errors([9])[0]) <= tolerance_first.AIM * case["tolerance"]  # (the model's N)
    assert c.free_estimate(choice.run) + c.time_error(choice.run.dt) <= 0.75e-5
    assert choice.error_estimate <= tolerance_first.ACCEPT * case["tolerance"]


def test_aim_allows_for_a_guard_that_fell_short_of_its_prediction():
    """A strongly coupled random torque case (validation seed 0, case 11, 1e-5): the guard
    of the first aimed runs comes out above the fit's prediction of it, and the aim scales
    the prediction by that (``_free_scale``): three aimed runs, not N 39, 40, ..., 46."""
    case = {
        "alpha": 0.06128180988781214, "beta": 0.7561136053686784, "delta": 0.27967870001487677,
        "save_dt": 0.05, "model": "galerkin", "eta_h": 1.0450045862490012, "eta_1": 1e-05,
        "E0": 2.6318282436630547, "T": 9.743409519397172, "t_end": 15.0, "tolerance": 1e-5,
    }  # fmt: skip
    c = tolerance._Chooser("torque", case)
    choice = c.choose()
    aimed = sorted({r.n for r in choice.runs if r.n > max(tolerance_first.N_FIRST)})
    assert len(aimed) <= 3 and aimed[-1] == choice.run.n
    assert c.free_scale > 1.2  # (the shortfall the aim allowed for)
    assert c.free_estimate(choice.run) + c.time_error(choice.run.dt) <= 0.75e-5


def test_tighter_tolerance_takes_more_modes():
    loose = simulate("prescribed", {**PRESCRIBED, "tolerance": 1e-3})
    tight = simulate("prescribed", {**PRESCRIBED, "tolerance": 1e-6})
    assert (
        loose["N_chosen"]
        < tight["N_chosen"]
        <= max(registry.get(m).n_cap for m in registry.names())
    )
    assert tight["error_estimate"] < loose["error_estimate"]


@pytest.mark.parametrize(
    ("scene", "inputs"),
    [("prescribed", PRESCRIBED), ("torque", TORQUE)],
    ids=["prescribed", "torque"],
)
def test_recorded_choice_is_what_ran(scene, inputs):
    out = simulate(scene, {**inputs, "tolerance": 1e-4})
    again = simulate(
        scene,
        {**inputs, "N": out["N_chosen"], "dt": out["dt_chosen"], "method": out["method_chosen"]},
    )
    for name in ("tip_v", "tip_w", "root_mv", "root_mw", "gamma", "tip_v_max", "status"):
        assert np.array_equal(out[name], again[name]), name
    # the chosen step is the sample spacing over a whole number (a valid ordinary study)
    ratio = inputs["save_dt"] / out["dt_chosen"]
    assert abs(ratio - round(ratio)) < 1e-9


def test_a_confirmed_first_guess_costs_one_call(monkeypatch):
    """The modal method's first rungs and its guess of the final N share one batch call."""
    calls = []
    solve_galerkin = fixed_axes.solve_galerkin

    def counted(alpha, beta, n_modes, basis_of, *args, **kwargs):
        calls.append(len(basis_of))
        return solve_galerkin(alpha, beta, n_modes, basis_of, *args, **kwargs)

    monkeypatch.setattr(fixed_axes, "solve_galerkin", counted)
    case = {**PRESCRIBED, "tolerance": 1e-4}
    chooser = tolerance._Chooser("prescribed", case)
    guess = chooser.first_guess()
    out = simulate("prescribed", case)
    assert guess is not None and out["N_chosen"] == guess
    assert calls == [5]  # four rungs and the final, in one call
    # a tolerance no guess within GUESS_N_MAX serves: the rungs alone, then the final
    assert tolerance._Chooser("prescribed", {**PRESCRIBED, "tolerance": 1e-9}).first_guess() is None


def test_explicit_method_is_used():
    out = simulate("prescribed", {**PRESCRIBED, "t_end": 4.0, "tolerance": 1e-3, "method": "rk4"})
    assert out["method_chosen"] == "rk4" and out["error_estimate"] <= 1e-3
    case = {**PRESCRIBED, "N": out["N_chosen"]}
    rate = step_limits.fastest_rate("prescribed", case, scenes.build_model(case))
    assert out["dt_chosen"] * rate <= step_limits.RK4_STABILITY  # within RK4's stability limit


def test_liu_model_only_chooses_dt():
    out = simulate("prescribed", {**PRESCRIBED, "model": "liu", "tolerance": 1e-4})
    assert out["N_chosen"] == 1 and out["error_estimate"] <= 1e-4


@pytest.mark.parametrize("model", ["liu", "galerkin"])
def test_probe_runs_are_the_cases_own_model(model):
    """The modal method's probe runs (the ladder's grid, one batch call) are the runs of the
    case's own rod model at that N, dt and sample spacing (Liu's model's once ran the
    Galerkin rod)."""
    case = {**PRESCRIBED, "model": model, "tolerance": 1e-4}
    chooser = tolerance._Chooser("prescribed", case)
    spacing = chooser.stride * chooser.save_dt
    probe = chooser.run_probes([(1, spacing / 2)])[0]
    ordinary = {"tolerance": None, "N": 1, "dt": spacing / 2, "save_dt": spacing}
    alone = simulate("prescribed", {**case, **ordinary, "method": "modal"})
    assert np.array_equal(probe.tip, alone["tip_v"] + 1j * alone["tip_w"])


def test_modal_coordinates_are_refused():
    with pytest.raises(ValueError, match="modal coordinates"):
        simulate("prescribed", {**PRESCRIBED, "tolerance": 1e-3}, with_modal=True)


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
    # the chooser's fit: the same from tips that also carry time errors dt^p K, which it
    # takes off; exact data leave a misfit of the ridge's bias only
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


def test_error_shapes_mode_values_are_the_direct_ones():
    """The shapes' phi_i(beta) over 400 modes (cos, sin by rotation from RECUR_FROM on, the
    vanishing exponentials left out) are the direct formula's, to round-off."""
    lam, sigma, growth = modal.mode_constants(error_model.N_SHAPES)
    for beta in np.linspace(0.0, 1.0, 41):
        fast = np.empty(lam.size)
        error_shapes_kernels._mode_values(beta, lam, sigma, growth, fast)
        direct = np.empty((1, lam.size))
        shape_values(np.array([beta]), lam, sigma, growth, direct)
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
    """The free hub's frequency error by inverse iteration (``free_hub_tail``) is what the
    dense generalised eigen-solve of the same 32-mode problem gives, on random rods."""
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
        fast = error_model._free_hub_error(alpha, hub, k4, a, u, 96)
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


def write(tmp_path, scene="prescribed", system="", time="tolerance = 1e-4", sweep=""):
    path = tmp_path / "tol.toml"
    path.write_text(STUDY.format(scene=scene, system=system, time=time, sweep=sweep))
    return path


def test_study_with_a_tolerance_sweep_records_the_choice(tmp_path, capsys):
    study = write(tmp_path, time="", sweep="[sweep]\ntolerance = [1e-3, 1e-5]\nbeta = [1.0, 0.7]")
    output = tmp_path / "tol.nc"
    code = cli.main([str(study), "--output", str(output), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    with xr.open_dataset(output) as ds:
        assert ds.N_chosen.dims == ("tolerance", "beta") and ds.N_chosen.dtype.kind == "i"
        assert ds.dt_chosen.dims == ds.error_estimate.dims == ("tolerance", "beta")
        for name in ("N_chosen", "dt_chosen", "error_estimate"):
            assert ds[name].attrs["long_name"] and "units" in ds[name].attrs
        assert "c" not in ds and "e" not in ds and "mode_index" not in ds.dims
        assert ds.tip_v.dims == ("tolerance", "beta", "tau")
        assert (ds.error_estimate.values <= ds.tolerance.values[:, None]).all()
        chosen = ds.N_chosen.values  # (tolerance, beta)
        assert (chosen[1] > chosen[0]).all() and (chosen >= 2).all()
        assert ds.attrs["method"] == "modal" and "chosen per case" in ds.attrs["N"]
        assert "chosen per case" in ds.attrs["dt"] and (ds.status == 0).all()
        # each case is the run its recorded choice describes (a dict: sel's own keyword
        # argument "tolerance" would shadow the dimension)
        case = {"tolerance": 1e-5, "beta": 0.7}
        one = simulate(
            "prescribed",
            {
                "alpha": 0.3, "beta": 0.7, "delta": 0.1, "gamma0": 0.8, "T": 2.0,
                "t_end": 4.0, "save_dt": 0.05, "method": "modal", "model": "galerkin",
                "N": int(ds.N_chosen.sel(case)),
                "dt": float(ds.dt_chosen.sel(case)),
            },
        )  # fmt: skip
        assert np.array_equal(ds.tip_w.sel(case).values, one["tip_w"])


def test_torque_study_with_a_tolerance(tmp_path, capsys):
    body = STUDY.replace("[motion]\ngamma0 = 0.8\nT = 2.0", "[torque]\nE0 = 1.0\nT = 2.0")
    path = tmp_path / "torque.toml"
    path.write_text(
        body.format(scene="torque", system="eta_h = 5.0", time="tolerance = 1e-3", sweep="")
    )
    output = tmp_path / "torque.nc"
    code = cli.main([str(path), "--output", str(output), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    with xr.open_dataset(output) as ds:
        assert ds.N_chosen.dims == () and int(ds.N_chosen) >= 2
        assert float(ds.error_estimate) <= 1e-3 and ds.attrs["method"] == "exponential"


@pytest.mark.parametrize(
    ("body", "fragments"),
    [
        ({"system": "N = 8"}, ["system.N = 8", "time.tolerance chooses N and dt", "remove"]),
        ({"time": "tolerance = 1e-4\ndt = 0.01"}, ["time.dt = 0.01", "remove time.dt"]),
        ({"sweep": "[sweep]\nN = [4, 8]"}, ["sweep.N", "remove sweep.N"]),
        ({"sweep": "[sweep]\ndt = [0.01, 0.005]"}, ["sweep.dt", "remove sweep.dt"]),
        (
            {"time": "", "system": "N = 8", "sweep": "[sweep]\ntolerance = [1e-3, 1e-4]"},
            ["system.N = 8", "sweep.tolerance chooses N and dt"],
        ),
        ({"scene": "modes"}, ["time.tolerance = 0.0001", "not to scene 'modes'"]),
        ({"time": "tolerance = 0.5"}, ["time.tolerance = 0.5", "(0, 0.1]"]),
        ({"time": "tolerance = 0.0"}, ["time.tolerance = 0.0", "(0, 0.1]"]),
        ({"time": "tolerance = -1e-3"}, ["time.tolerance = -0.001", "(0, 0.1]"]),
        ({"time": "tolerance = 'tight'"}, ["time.tolerance = 'tight'", "number"]),
        ({"time": "tolerence = 1e-4"}, ["time.tolerence", "did you mean 'tolerance'"]),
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
        api.prepare(write(tmp_path, system="N = 8", time=""), tolerance=1e-4)
    prepared = api.prepare(write(tmp_path, time=""), tolerance=1e-4)
    assert prepared.study.time.tolerance == 1e-4 and prepared.study.time.method == "modal"
    # a save_dt that is no multiple of the (unused) nominal dt is fine with a tolerance
    assert api.prepare(write(tmp_path), save_dt=0.035).study.time.save_dt == 0.035
    with pytest.raises(ConfigError, match="whole multiple"):
        api.prepare(write(tmp_path, time=""), save_dt=0.035)
