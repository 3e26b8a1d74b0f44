"""Tests of hubrod_sweep.study.load: reading, validating and sweeping study files."""

import dataclasses
import math
import pickle

import numpy as np
import pytest

from hubrod_sweep.methods import registry
from hubrod_sweep.study.load import (
    INPUT_UNITS_AND_NAMES,
    MODELS,
    SCENE_INPUTS,
    SCENES,
    STORES,
    SWEEPABLE,
    ConfigError,
    Modes,
    Motion,
    Study,
    SweptInputOverridden,
    System,
    Time,
    Torque,
    input_value,
    load_study,
    with_inputs,
)

HEAD = '[study]\nname = "s1"\nscene = "{scene}"\n'


def write(tmp_path, body, scene="prescribed", head=True):
    path = tmp_path / "study.toml"
    path.write_text((HEAD.format(scene=scene) if head else "") + body)
    return path


def error(tmp_path, body, scene="prescribed", head=True, **overrides):
    """Load a study expected to fail; check the message is one line naming file and key."""
    path = write(tmp_path, body, scene, head)
    with pytest.raises(ConfigError) as info:
        load_study(path, **overrides)
    err = info.value
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{path}: ")
    assert err.source == str(path)
    if err.key:
        assert err.key in text
    if err.value is not None:
        assert repr(err.value) in text
    return err


# --- ConfigError -----------------------------------------------------------------------------


def test_error_format():
    err = ConfigError("a.toml", "system.beta", 1.5, "must be in [0, 1]")
    assert str(err) == "a.toml: system.beta = 1.5: must be in [0, 1]"
    assert (err.source, err.key, err.value, err.problem) == (
        "a.toml",
        "system.beta",
        1.5,
        err.problem,
    )
    assert (
        str(ConfigError("a.toml", "study.name", None, "missing")) == "a.toml: study.name: missing"
    )
    assert str(ConfigError("a.toml", "", None, "bad\nfile")) == "a.toml: bad file"
    assert isinstance(err, ValueError)
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and again.key == "system.beta"


# --- defaults and basics ---------------------------------------------------------------------


def test_defaults_match_contract(tmp_path):
    s = load_study(write(tmp_path, ""))
    assert isinstance(s, Study)
    assert s.info.name == "s1" and s.info.scene == "prescribed"
    assert (s.info.output, s.info.model, s.info.store) == (None, "galerkin", "full")
    assert s.system == System(0.0, 1.0, 0.0, 1.0, 0.0, 4, None, None)
    assert s.motion == Motion(0.2, 15.0)
    assert s.torque == Torque(1.0, 40.0)
    assert s.modes == Modes(0.0, 4)
    assert s.time == Time(60.0, 0.01, "rk4", 0.05)
    assert s.sweep == () and s.n_cases == 1
    assert s.source == str(write(tmp_path, "")) and s.text.startswith("[study]")
    assert SCENES == ("prescribed", "torque", "modes")
    assert registry.names() == ("rk4", "newmark", "modal", "exponential") and MODELS == (
        "galerkin",
        "liu",
        "exact",
    )
    assert STORES == ("full", "summary")


def test_full_file(tmp_path):
    body = """output = "out/x.nc"
model = "liu"
store = "summary"
[system]
alpha = 1
beta = 0.5
delta = 0.25
eta_h = 2.0
d_over_l = 0.02
N = 6
[motion]
gamma0 = -0.1
T = 10
[time]
t_end = 30
dt = 0.005
integrator = "newmark"
save_dt = 0.1
"""
    s = load_study(write(tmp_path, body))
    assert s.info.output == "out/x.nc" and s.info.model == "liu" and s.info.store == "summary"
    assert s.system.alpha == 1.0 and isinstance(s.system.alpha, float)
    assert s.system.eta_1 == pytest.approx(0.02**2 / 8)
    assert s.system.N == 6 and isinstance(s.system.N, int)
    assert s.motion == Motion(-0.1, 10.0)
    assert s.time == Time(30.0, 0.005, "newmark", 0.1)


def test_frozen(tmp_path):
    s = load_study(write(tmp_path, ""))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.system.alpha = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sweep = ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.info.name = "x"


def test_dict_input():
    data = {"study": {"name": "d", "scene": "modes"}, "modes": {"gamma": 0.5, "count": 3}}
    s = load_study(data)
    assert s.source == "<dict>" and s.text == repr(data)
    assert s.modes == Modes(0.5, 3)
    with pytest.raises(ConfigError, match=r"^<dict>: modes\.count = 0: "):
        load_study({"study": {"name": "d", "scene": "modes"}, "modes": {"count": 0}})
    with pytest.raises(ConfigError, match="finite"):
        load_study({"study": {"name": "d", "scene": "modes"}, "modes": {"gamma": 10**400}})
    s = load_study({"study": {"name": "d", "scene": "modes"}, "system": {"N": np.int64(3)}})
    assert s.system.N == 3 and type(s.system.N) is int
    with pytest.raises(TypeError):
        load_study(3)


# --- file-level problems ---------------------------------------------------------------------


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError) as info:
        load_study(path)
    assert str(info.value) == f"{path}: study file does not exist"
    assert info.value.key == "" and info.value.value is None
    with pytest.raises(ConfigError, match="directory"):
        load_study(tmp_path)


def test_malformed_toml(tmp_path):
    err = error(tmp_path, "[system]\nalpha = = 1\n")
    assert err.key == "" and err.value is None
    assert "malformed TOML" in err.problem and "line 5" in err.problem and "column" in err.problem


def test_not_utf8(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"\xff\xfe[study]")
    with pytest.raises(ConfigError, match="UTF-8"):
        load_study(path)


# --- unknown names ---------------------------------------------------------------------------


def test_misspelt_key_suggestion(tmp_path):
    err = error(tmp_path, "[system]\nbata = 0.5\n")
    assert err.key == "system.bata"
    assert "unknown key; did you mean 'beta'?" in str(err)


def test_unknown_section(tmp_path):
    err = error(tmp_path, "[sytem]\nalpha = 0.5\n")
    assert err.key == "sytem" and "did you mean 'system'?" in err.problem


def test_unknown_key_without_close_match(tmp_path):
    err = error(tmp_path, "[motion]\nzzzzzz = 1\n")
    assert err.key == "motion.zzzzzz" and "valid: gamma0, T" in err.problem


def test_section_not_a_table(tmp_path):
    err = error(tmp_path, "system = 3\n" + HEAD.format(scene="modes"), head=False)
    assert err.key == "system" and err.value == 3 and "table" in err.problem


def test_unknown_physical_key(tmp_path):
    err = error(tmp_path, "[system.physical]\nrh = 1.0\n")
    assert err.key == "system.physical.rh" and "did you mean 'rho'?" in err.problem


# --- [study] ---------------------------------------------------------------------------------


@pytest.mark.parametrize("missing", ["name", "scene"])
def test_study_required(tmp_path, missing):
    lines = {"name": 'name = "x"\n', "scene": 'scene = "modes"\n'}
    body = "[study]\n" + "".join(v for k, v in lines.items() if k != missing)
    err = error(tmp_path, body, head=False)
    assert err.key == f"study.{missing}" and "required" in err.problem


@pytest.mark.parametrize("name", ["", "a b", "a/b", "x:y", "é"])
def test_study_name_characters(tmp_path, name):
    err = error(tmp_path, f'[study]\nname = "{name}"\nscene = "modes"\n', head=False)
    assert err.key == "study.name" and err.value == name


def test_study_name_ok(tmp_path):
    s = load_study(write(tmp_path, '[study]\nname = "A-z_0.9"\nscene = "modes"\n', head=False))
    assert s.info.name == "A-z_0.9"


@pytest.mark.parametrize(
    ("key", "value", "valid"),
    [
        ("scene", '"spin"', "'prescribed', 'torque', 'modes'"),
        ("model", '"fem"', "'galerkin', 'liu'"),
        ("store", '"some"', "'full', 'summary'"),
    ],
)
def test_study_choices(tmp_path, key, value, valid):
    body = '[study]\nname = "x"\n' + ('scene = "modes"\n' if key != "scene" else "")
    err = error(tmp_path, body + f"{key} = {value}\n", head=False)
    assert err.key == f"study.{key}" and valid in err.problem


def test_unknown_method(tmp_path):
    err = error(tmp_path, '[time]\nintegrator = "euler"\n')
    assert (
        err.key == "time.integrator" and err.value == "euler" and "'rk4', 'newmark'" in err.problem
    )


# --- types and ranges ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("system", "alpha", "true"),
        ("system", "alpha", '"1.0"'),
        ("system", "N", "4.0"),
        ("system", "N", "true"),
        ("modes", "count", "2.5"),
        ("modes", "count", "false"),
        ("motion", "T", "[1.0]"),
        ("time", "integrator", "1"),
        ("study", "output", "3"),
    ],
)
def test_wrong_types(tmp_path, section, key, value):
    if section == "study":
        err = error(tmp_path, f"{key} = {value}\n")
    else:
        err = error(tmp_path, f"[{section}]\n{key} = {value}\n")
    assert err.key == f"{section}.{key}" and "must be" in err.problem


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("system", "alpha", -0.1),
        ("system", "beta", -0.01),
        ("system", "beta", 1.5),
        ("system", "delta", -1.0),
        ("system", "eta_h", 0.0),
        ("system", "eta_1", -1e-3),
        ("system", "d_over_l", -0.1),
        ("system", "N", 0),
        ("system", "N", 201),
        ("motion", "T", 0.0),
        ("torque", "T", -1.0),
        ("modes", "gamma", -0.5),
        ("modes", "count", 0),
        ("time", "t_end", 0.0),
        ("time", "dt", -0.01),
        ("time", "save_dt", 0.0),
    ],
)
def test_ranges(tmp_path, section, key, value):
    err = error(tmp_path, f"[{section}]\n{key} = {value}\n")
    assert err.key == f"{section}.{key}" and err.value == value


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize(("section", "key"), [("motion", "gamma0"), ("torque", "E0")])
def test_non_finite(tmp_path, section, key, value):
    err = error(tmp_path, f"[{section}]\n{key} = {value}\n")
    assert err.key == f"{section}.{key}" and "finite" in err.problem


def test_range_edges_ok(tmp_path):
    body = "[system]\nbeta = 0\nN = 200\n[motion]\ngamma0 = -3.0\n[torque]\nE0 = -2\n"
    s = load_study(write(tmp_path, body))
    assert s.system.beta == 0.0 and s.system.N == 200 and s.torque.E0 == -2.0


def test_save_dt_multiple_of_dt(tmp_path):
    err = error(tmp_path, "[time]\ndt = 0.01\nsave_dt = 0.025\n")
    assert err.key == "time.save_dt" and err.value == 0.025 and "multiple" in err.problem
    err = error(tmp_path, "[time]\ndt = 0.03\n")
    assert err.key == "time.dt" and "multiple" in err.problem
    err = error(tmp_path, "[time]\ndt = 0.1\nsave_dt = 0.05\n")
    assert "multiple" in err.problem
    s = load_study(write(tmp_path, "[time]\ndt = 0.001\nsave_dt = 0.1\n"))
    assert s.time.save_dt == 0.1


def test_save_dt_not_above_t_end(tmp_path):
    err = error(tmp_path, "[time]\nt_end = 1.0\nsave_dt = 2.0\n")
    assert err.key == "time.save_dt" and "t_end" in err.problem


def test_eta_1_and_d_over_l_both(tmp_path):
    err = error(tmp_path, "[system]\neta_1 = 0.1\nd_over_l = 0.1\n")
    assert err.key == "system.d_over_l" and "not both" in err.problem


# --- physical inputs -------------------------------------------------------------------------

TABLE1 = "[system.physical]\nm = 0.3\nL = 0.3\nd = 0.003\nE = 100e9\nrho = 7.2e3\nr0 = 0.1\n"


def test_physical_table1(tmp_path):
    s = load_study(write(tmp_path, "[system]\nbeta = 0.5\nN = 5\n" + TABLE1 + "J_H = 0.02\n"))
    sy = s.system
    assert sy.alpha == pytest.approx(19.65, abs=0.01)
    assert sy.delta == pytest.approx(1 / 3, abs=1e-12)
    assert sy.time_scale == pytest.approx(31.06, abs=0.01)
    area = math.pi * 0.003**2 / 4
    assert sy.eta_h == pytest.approx(0.02 / (7.2e3 * area * 0.3**3))
    assert sy.eta_1 == pytest.approx((0.003 / 0.3) ** 2 / 8)
    assert sy.beta == 0.5 and sy.N == 5
    assert dict(sy.physical) == {
        "m": 0.3,
        "L": 0.3,
        "d": 0.003,
        "E": 100e9,
        "rho": 7.2e3,
        "r0": 0.1,
        "J_H": 0.02,
    }


def test_physical_b_gives_beta(tmp_path):
    s = load_study(write(tmp_path, TABLE1 + "J_H = 0.02\nb = 0.15\n"))
    assert s.system.beta == pytest.approx(0.5)
    err = error(tmp_path, TABLE1 + "J_H = 0.02\nb = 0.4\n")
    assert err.key == "system.physical.b" and err.value == 0.4
    err = error(tmp_path, "[system]\nbeta = 0.3\n" + TABLE1 + "J_H = 0.02\nb = 0.1\n")
    assert err.key == "system.beta"


def test_physical_missing_key(tmp_path):
    err = error(tmp_path, TABLE1)
    assert err.key == "system.physical.J_H" and "required" in err.problem


@pytest.mark.parametrize("key", ["alpha", "delta", "eta_h", "eta_1", "d_over_l"])
def test_physical_and_dimensionless(tmp_path, key):
    err = error(tmp_path, f"[system]\n{key} = 0.1\n" + TABLE1 + "J_H = 0.02\n")
    assert err.key == f"system.{key}" and "physical" in err.problem


@pytest.mark.parametrize(("key", "value"), [("m", "0.0"), ("r0", "-0.1"), ("E", "nan")])
def test_physical_ranges(tmp_path, key, value):
    body = "[system.physical]\n" + "\n".join(
        line for line in TABLE1.splitlines()[1:] if not line.startswith(f"{key} ")
    )
    err = error(tmp_path, body + f"\n{key} = {value}\nJ_H = 0.02\n")
    assert err.key == f"system.physical.{key}"


def test_physical_r0_zero_ok(tmp_path):
    s = load_study(write(tmp_path, TABLE1.replace("r0 = 0.1", "r0 = 0") + "J_H = 0.02\n"))
    assert s.system.delta == 0.0


# --- sweep -----------------------------------------------------------------------------------


def test_sweep_list_and_range_in_order(tmp_path):
    body = "[sweep]\nbeta = { start = 0.0, stop = 1.0, num = 11 }\nalpha = [0.0, 0.1, 0.5]\n"
    body += "N = [4, 8]\nintegrator = ['rk4', 'newmark']\n"
    s = load_study(write(tmp_path, body))
    assert [n for n, _ in s.sweep] == ["beta", "alpha", "N", "integrator"]
    sweep = dict(s.sweep)
    assert sweep["beta"] == tuple(float(x) for x in np.linspace(0, 1, 11))
    assert sweep["beta"][0] == 0.0 and sweep["beta"][-1] == 1.0
    assert all(type(x) is float for x in sweep["beta"])
    assert sweep["alpha"] == (0.0, 0.1, 0.5) and type(sweep["alpha"][0]) is float
    assert sweep["N"] == (4, 8) and all(type(x) is int for x in sweep["N"])
    assert sweep["integrator"] == ("rk4", "newmark")
    assert s.n_cases == 11 * 3 * 2 * 2


def test_sweep_ints_from_range_and_int_list_for_floats(tmp_path):
    s = load_study(write(tmp_path, "[sweep]\nN = {start = 2, stop = 10, num = 5}\nT = [5, 10]\n"))
    assert dict(s.sweep)["N"] == (2, 4, 6, 8, 10)
    assert dict(s.sweep)["T"] == (5.0, 10.0) and type(dict(s.sweep)["T"][0]) is float
    err = error(tmp_path, "[sweep]\nN = {start = 2, stop = 10, num = 4}\n")
    assert err.key == "sweep.N" and "whole" in err.problem


def test_sweep_single_point_range(tmp_path):
    s = load_study(write(tmp_path, "[sweep]\nalpha = {start = 0.3, stop = 0.3, num = 1}\n"))
    assert s.sweep == (("alpha", (0.3,)),)


def test_sweep_T_maps_by_scene(tmp_path):
    s = load_study(write(tmp_path, "[sweep]\nT = [1.0, 2.0]\n"))
    assert input_value(with_inputs(s, T=2.0), "T") == 2.0
    assert with_inputs(s, T=2.0).motion.T == 2.0
    assert with_inputs(s, T=2.0).torque.T == 40.0
    s = load_study(write(tmp_path, "[sweep]\nT = [1.0, 2.0]\n", scene="torque"))
    case = with_inputs(s, T=2.0)
    assert case.torque.T == 2.0 and case.motion.T == 15.0
    err = error(tmp_path, "[sweep]\nT = [1.0, 2.0]\n", scene="modes")
    assert err.key == "sweep.T" and "not used by scene 'modes'" in err.problem


@pytest.mark.parametrize(
    ("scene", "name"),
    [
        ("modes", "delta"),
        ("modes", "eta_h"),
        ("modes", "dt"),
        ("modes", "gamma0"),
        ("prescribed", "eta_h"),
        ("prescribed", "E0"),
        ("prescribed", "gamma"),
        ("torque", "gamma0"),
        ("torque", "count"),
        ("torque", "model"),
    ],
)
def test_sweep_key_unused_by_scene(tmp_path, scene, name):
    value = "['liu']" if name == "model" else "[1.0]"
    err = error(tmp_path, f"[sweep]\n{name} = {value}\n", scene=scene)
    assert err.key == f"sweep.{name}" and "not used by scene" in err.problem


def test_scene_inputs_cover_sweepable():
    assert set().union(*SCENE_INPUTS.values()) == set(SWEEPABLE)
    assert set(INPUT_UNITS_AND_NAMES) == set(SWEEPABLE)
    assert INPUT_UNITS_AND_NAMES["alpha"] == ("1", "mass ratio m/(rho A L)")
    assert INPUT_UNITS_AND_NAMES["gamma0"] == ("1", "steady speed ratio of the profile")
    assert INPUT_UNITS_AND_NAMES["T"] == ("1", "duration of one phase (dimensionless time)")
    assert INPUT_UNITS_AND_NAMES["N"] == ("1", "number of modes per direction")
    assert all(
        len(v) == 2 and all(isinstance(x, str) for x in v) for v in INPUT_UNITS_AND_NAMES.values()
    )


@pytest.mark.parametrize(
    ("body", "key", "fragment"),
    [
        ("bata = [0.1]", "sweep.bata", "did you mean 'beta'?"),
        ("name = ['a']", "sweep.name", "unknown sweep key"),
        ("alpha = []", "sweep.alpha", "empty"),
        ("alpha = 0.5", "sweep.alpha", "list"),
        ("alpha = 'abc'", "sweep.alpha", "list"),
        ("alpha = [0.1, true]", "sweep.alpha", "number"),
        ("alpha = [0.1, 'x']", "sweep.alpha", "number"),
        ("N = [4, 8.0]", "sweep.N", "integer"),
        ("N = [4, 300]", "sweep.N", "[1, 200]"),
        ("integrator = ['rk4', 'euler']", "sweep.integrator", "valid"),
        ("integrator = { start = 0, stop = 1, num = 2 }", "sweep.integrator", "list"),
        ("alpha = [0.1, 0.2, 0.1]", "sweep.alpha", "duplicate"),
        ("alpha = { start = 0.1, stop = 0.1, num = 3 }", "sweep.alpha", "duplicate"),
        ("alpha = { start = 0.0, stop = 1.0 }", "sweep.alpha.num", "required"),
        ("alpha = { start = 0.0, stop = 1.0, num = 0 }", "sweep.alpha.num", ">= 1"),
        ("alpha = { start = 0.0, stop = 1.0, num = 2.0 }", "sweep.alpha.num", "integer"),
        ("alpha = { start = 0.0, stop = 1.0, num = true }", "sweep.alpha.num", "integer"),
        ("alpha = { start = 0.0, stop = 1.0, nun = 3 }", "sweep.alpha.nun", "did you mean 'num'?"),
        ("alpha = { start = 'a', stop = 1.0, num = 3 }", "sweep.alpha.start", "number"),
        ("alpha = { start = 0.0, stop = nan, num = 3 }", "sweep.alpha.stop", "finite"),
        ("alpha = [0.0, -1.0]", "sweep.alpha", "must be >= 0"),
        ("alpha = [0.0, inf]", "sweep.alpha", "finite"),
        ("T = [5.0, 0.0]", "sweep.T", "> 0"),
        ("eta_1 = [0.1]\nd_over_l = [0.1]", "sweep.d_over_l", "either"),
    ],
)
def test_sweep_errors(tmp_path, body, key, fragment):
    scene = "torque" if "eta_1" in body else "prescribed"
    err = error(tmp_path, f"[sweep]\n{body}\n", scene=scene)
    assert err.key == key and fragment in err.problem


def test_sweep_value_validated_like_scalar(tmp_path):
    err = error(tmp_path, "[sweep]\nbeta = [0.5, 1.5]\n")
    assert err.key == "sweep.beta" and err.value == 1.5
    assert "sweep.beta = 1.5" in str(err)
    err = error(tmp_path, "[sweep]\nbeta = { start = 0.5, stop = 1.5, num = 3 }\n")
    assert err.key == "sweep.beta" and err.value == 1.5


def test_sweep_time_cross_checks(tmp_path):
    err = error(tmp_path, "[sweep]\ndt = [0.01, 0.02]\n")
    assert err.key == "sweep.dt" and err.value == 0.02 and "multiple" in err.problem
    err = error(tmp_path, "[time]\nt_end = 1.0\n[sweep]\nsave_dt = [0.5, 2.0]\n")
    assert err.key == "sweep.save_dt" and err.value == 2.0 and "t_end" in err.problem
    body = "[time]\nsave_dt = 0.1\n[sweep]\ndt = [0.01, 0.04]\nsave_dt = [0.04, 0.08]\n"
    err = error(tmp_path, body)  # dt = 0.04 does not fit the base save_dt = 0.1
    assert err.key == "sweep.dt"
    s = load_study(write(tmp_path, "[sweep]\ndt = [0.01, 0.025]\nsave_dt = [0.05, 0.1]\n"))
    assert dict(s.sweep)["dt"] == (0.01, 0.025)


def test_sweep_time_combination(tmp_path):
    # each value fits the base alone, but dt = 0.02 with save_dt = 0.05 does not
    body = "[time]\nsave_dt = 0.06\n[sweep]\ndt = [0.01, 0.02]\nsave_dt = [0.06, 0.05]\n"
    err = error(tmp_path, body)
    assert err.key == "sweep.save_dt" and "multiple" in err.problem


def test_sweep_with_physical(tmp_path):
    body = TABLE1 + "J_H = 0.02\n[sweep]\nN = [2, 4]\nbeta = [0.5, 1.0]\n"
    assert load_study(write(tmp_path, body)).sweep == (("N", (2, 4)), ("beta", (0.5, 1.0)))
    err = error(tmp_path, TABLE1 + "J_H = 0.02\n[sweep]\nalpha = [0.5, 1.0]\n")
    assert err.key == "sweep.alpha" and "physical" in err.problem
    err = error(tmp_path, TABLE1 + "J_H = 0.02\nb = 0.1\n[sweep]\nbeta = [0.5, 1.0]\n")
    assert err.key == "sweep.beta" and "physical" in err.problem


def test_sweep_d_over_l_torque(tmp_path):
    s = load_study(write(tmp_path, "[sweep]\nd_over_l = [0.01, 0.02]\n", scene="torque"))
    case = with_inputs(s, d_over_l=0.02)
    assert case.system.eta_1 == pytest.approx(0.02**2 / 8)
    assert input_value(case, "d_over_l") == pytest.approx(0.02)
    assert case.sweep == ()


def test_sweep_from_dict_numpy():
    s = load_study(
        {"study": {"name": "d", "scene": "modes"}, "sweep": {"gamma": np.linspace(0, 1, 3)}}
    )
    assert s.sweep == (("gamma", (0.0, 0.5, 1.0)),)


# --- overrides, replace_inputs, input_value --------------------------------------------------


def test_overrides(tmp_path):
    path = write(tmp_path, "[sweep]\nN = [2, 4]\nalpha = [0.1, 0.2]\n")
    with pytest.warns(SweptInputOverridden, match="N = 8 replaces the axis sweep.N"):
        s = load_study(path, N=8, gamma0=0.3, name="other", output="x.nc", integrator="newmark")
    assert s.system.N == 8 and s.motion.gamma0 == 0.3 and s.time.integrator == "newmark"
    assert s.info.name == "other" and s.info.output == "x.nc"
    assert s.sweep == (("alpha", (0.1, 0.2)),)
    assert load_study(path, T=3).motion.T == 3.0
    assert load_study(path, output=tmp_path / "y.nc").info.output == str(tmp_path / "y.nc")


def test_override_errors(tmp_path):
    err = error(tmp_path, "", N=0)
    assert err.key == "overrides.N" and err.value == 0
    err = error(tmp_path, "", bata=0.5)
    assert err.key == "overrides.bata" and "did you mean 'beta'?" in err.problem
    err = error(tmp_path, "", eta_h=2.0)
    assert err.key == "overrides.eta_h" and "not used by scene" in err.problem
    err = error(tmp_path, "", name="a b")
    assert err.key == "overrides.name"
    err = error(tmp_path, "", N=4.0)
    assert "integer" in err.problem
    err = error(tmp_path, "", dt=0.03)
    assert err.key == "overrides.dt" and "multiple" in err.problem


def test_override_validates_sweep_against_new_base(tmp_path):
    path = write(tmp_path, "[sweep]\ndt = [0.01, 0.025]\n")
    assert dict(load_study(path).sweep)["dt"] == (0.01, 0.025)
    with pytest.raises(ConfigError, match=r"sweep\.dt = 0\.025"):
        load_study(path, save_dt=0.04)
    with pytest.warns(SweptInputOverridden, match="sweep.dt"):
        assert load_study(path, dt=0.01, save_dt=0.04).sweep == ()


def test_override_d_over_l_drops_eta_1_axis(tmp_path):
    path = write(tmp_path, "[sweep]\neta_1 = [0.0, 0.1]\n", scene="torque")
    with pytest.warns(SweptInputOverridden, match="d_over_l = 0.1 replaces the axis sweep.eta_1"):
        s = load_study(path, d_over_l=0.1)
    assert s.sweep == () and s.system.eta_1 == pytest.approx(0.1**2 / 8)


def test_with_inputs(tmp_path):
    s = load_study(write(tmp_path, "[sweep]\nalpha = [0.1, 0.2]\nbeta = [0.5, 1.0]\n"))
    case = with_inputs(s, alpha=0.2)
    assert case.system.alpha == 0.2 and case.system.beta == 1.0
    assert case.sweep == (("beta", (0.5, 1.0)),)
    assert s.system.alpha == 0.0 and len(s.sweep) == 2
    assert with_inputs(s, alpha=0.2, beta=0.5).sweep == ()
    assert case.text == s.text and case.source == s.source
    with pytest.raises(ConfigError) as info:
        with_inputs(s, beta=2.0)
    assert info.value.key == "system.beta" and info.value.value == 2.0
    with pytest.raises(ConfigError, match="not used by scene"):
        with_inputs(s, count=3)


def test_input_value(tmp_path):
    s = load_study(write(tmp_path, "[motion]\nT = 12.0\n[time]\nintegrator = 'newmark'\n"))
    assert input_value(s, "T") == 12.0
    assert input_value(s, "integrator") == "newmark"
    assert input_value(s, "N") == 4
    assert input_value(s, "model") == "galerkin"
    assert input_value(s, "name") == "s1"
    assert input_value(s, "scene") == "prescribed"
    for name in SCENE_INPUTS["prescribed"]:
        input_value(s, name)
    with pytest.raises(ConfigError, match="did you mean 'alpha'"):
        input_value(s, "alpah")
    m = load_study(write(tmp_path, "", scene="modes"))
    with pytest.raises(ConfigError, match="not an input of scene 'modes'"):
        input_value(m, "T")


@pytest.mark.parametrize(
    "scene, model, ok",
    [
        ("modes", "exact", True),
        ("prescribed", "liu", True),
        ("prescribed", "exact", False),
        ("torque", "liu", False),
        ("torque", "galerkin", True),
    ],
)
def test_model_must_fit_scene(scene, model, ok):
    data = {"study": {"name": "s", "scene": scene, "model": model}}
    if ok:
        assert load_study(data).info.model == model
    else:
        with pytest.raises(ConfigError, match="not a model of scene"):
            load_study(data)
    # the same rule holds for overrides
    if not ok:
        with pytest.raises(ConfigError, match=r"not a model of scene|not used by scene"):
            load_study({"study": {"name": "s", "scene": scene}}, model=model)


def test_substep_is_a_boolean():
    base = {"study": {"name": "s", "scene": "prescribed"}}
    assert load_study({**base, "time": {"substep": True}}).time.substep is True
    with pytest.raises(ConfigError, match="true or false"):
        load_study({**base, "time": {"substep": 1}})


SI_TABLE1 = {"m": 0.3, "L": 0.3, "d": 0.003, "E": 100e9, "rho": 7.2e3, "r0": 0.1, "J_H": 0.01}


def test_motion_and_time_in_si_units_are_converted():
    data = {
        "study": {"name": "fig02", "scene": "prescribed"},
        "system": {"physical": SI_TABLE1},
        "motion": {"physical": {"omega": 2.0, "T": 15.0}},
        "time": {"physical": {"t_end": 15.0, "dt": 0.001, "save_dt": 0.01}},
    }
    s = load_study(data)
    ts = s.system.time_scale
    assert ts == pytest.approx(31.06, abs=0.01)
    assert s.motion.gamma0 == pytest.approx(2.0 / ts)
    assert s.motion.T == pytest.approx(15.0 * ts)
    assert (s.time.t_end, s.time.dt, s.time.save_dt) == pytest.approx(
        (15 * ts, 1e-3 * ts, 1e-2 * ts)
    )


def test_si_motion_needs_physical_system_and_excludes_the_dimensionless_key():
    base = {"study": {"name": "s", "scene": "prescribed"}}
    with pytest.raises(ConfigError, match=r"needs \[system.physical\]"):
        load_study({**base, "motion": {"physical": {"omega": 2.0}}})
    with pytest.raises(ConfigError, match="not both"):
        load_study(
            {
                **base,
                "system": {"physical": SI_TABLE1},
                "motion": {"gamma0": 0.1, "physical": {"omega": 2.0}},
            }
        )
    with pytest.raises(ConfigError, match="did you mean 'omega'"):
        load_study(
            {**base, "system": {"physical": SI_TABLE1}, "motion": {"physical": {"omegaa": 2.0}}}
        )
