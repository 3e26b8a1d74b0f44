"""The case table: axes in study order, C-order Cartesian product, groups and chunks."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hubrod_sweep.plan import checks, chunks
from hubrod_sweep.plan.chunks import auto_chunk_size, plan_chunks
from hubrod_sweep.plan.grid import base_inputs, case_inputs, describe, make_grid
from hubrod_sweep.study.load import ConfigError, load_study
from tests.sweep_studies import MODES, PRESCRIBED, TORQUE, study


def test_axes_in_study_order_and_c_order_product():
    s = load_study(study(PRESCRIBED, {"beta": [1.0, 0.5], "alpha": [0.0, 0.2, 0.4], "N": [2, 3]}))
    g = make_grid(s)
    assert g.names == ("beta", "alpha", "N") and g.shape == (2, 3, 2) and g.n_cases == 12
    expected = list(itertools.product([1.0, 0.5], [0.0, 0.2, 0.4], [2, 3]))
    for i, (beta, alpha, n) in enumerate(expected):
        inputs = case_inputs(s, i)
        assert (inputs["beta"], inputs["alpha"], inputs["N"]) == (beta, alpha, n)
        assert g.case_values(i) == {"beta": beta, "alpha": alpha, "N": n}
        assert g.position(i) == np.unravel_index(i, (2, 3, 2))
        # the unswept inputs come from the study
        assert inputs["gamma0"] == 0.2 and inputs["T"] == 2.0 and inputs["delta"] == 0.1
    with pytest.raises(IndexError):
        g.position(12)


def test_no_sweep_is_one_case_of_the_base_inputs():
    s = load_study(PRESCRIBED)
    g = make_grid(s)
    assert g.shape == () and g.n_cases == 1 and g.names == ()
    assert case_inputs(s, 0) == base_inputs(s)
    assert base_inputs(s)["model"] == "galerkin" and base_inputs(s)["integrator"] == "rk4"


def test_d_over_l_sweep_sets_eta_1_and_T_follows_the_scene():
    s = load_study(study(TORQUE, {"d_over_l": [0.01, 0.02], "T": [2.0, 3.0]}))
    g = make_grid(s)
    assert g.names == ("d_over_l", "T")
    inputs = g.case_inputs(3)
    assert inputs["d_over_l"] == 0.02 and inputs["eta_1"] == pytest.approx(0.02**2 / 8)
    assert inputs["T"] == 3.0 and inputs["E0"] == 1.0


def test_groups_and_chunks_never_mix_shapes_and_cover_every_case_once():
    s = load_study(study(PRESCRIBED, {"N": [2, 4], "alpha": [0.0, 0.1, 0.2, 0.3, 0.4]}))
    g = make_grid(s)
    groups = g.groups()
    assert len(groups) == 2
    assert [g.case_inputs(int(m[0]))["N"] for m in groups] == [2, 4]
    for chunk_size in (None, 1, 3, 100):
        chunks = plan_chunks(g, workers=2, chunk_size=chunk_size)
        seen = np.sort(np.concatenate(chunks))
        assert np.array_equal(seen, np.arange(g.n_cases))
        for c in chunks:
            assert len({g.case_inputs(int(i))["N"] for i in c}) == 1
            assert np.all(np.diff(c) > 0)
            assert chunk_size is None or c.size <= chunk_size
    with pytest.raises(ValueError, match="chunk_size"):
        plan_chunks(g, chunk_size=0)


def test_an_axis_outside_the_group_keys_keeps_one_group():
    g = make_grid(load_study(study(PRESCRIBED, {"alpha": [0.0, 0.1], "beta": [0.5, 1.0]})))
    assert len(g.groups()) == 1 and np.all(g.group_codes() == 0)


def test_modes_count_sweep_groups_by_count():
    g = make_grid(load_study(study(MODES, {"count": [2, 3], "gamma": [0.0, 1.0]})))
    assert len(g.groups()) == 2


def test_auto_chunk_size_balances_and_bounds():
    inputs = base_inputs(load_study(PRESCRIBED))
    # few cases: split so that every worker gets several chunks
    assert auto_chunk_size("prescribed", inputs, 16, workers=2) == 2
    # many cases: about TASK_SECONDS of work each
    big = auto_chunk_size("prescribed", {**inputs, "t_end": 60.0}, 10**6, workers=2)
    per_case = chunks.estimate_case_seconds("prescribed", {**inputs, "t_end": 60.0})
    assert big == int(chunks.TASK_SECONDS / per_case)
    assert 1 <= auto_chunk_size("modes", {"N": 8, "count": 4}, 10**7, 1)
    assert auto_chunk_size("modes", {"N": 8}, 10**7, 1) <= chunks.MAX_CHUNK_CASES


def test_liu_needs_a_mass():
    s = study(PRESCRIBED, {"alpha": [0.0, 0.1]}, study={"model": "liu"})
    with pytest.raises(ConfigError, match="alpha > 0") as err:
        make_grid(load_study(s))
    assert err.value.key == "sweep.alpha"


def test_unstable_step_is_an_input_error_naming_the_case():
    s = study(PRESCRIBED, {"N": [2, 12]}, time={"dt": 0.02, "save_dt": 0.04})
    with pytest.raises(ConfigError) as err:
        make_grid(load_study(s))
    assert err.value.key == "time.dt" and "N = 12" in str(err.value)
    # sub-stepping or Newmark make it valid
    make_grid(load_study(study(s, time={"integrator": "newmark"})))
    make_grid(load_study(study(s, time={"substep": True})))


def test_stable_grid_passes_with_one_worst_case_check(monkeypatch):
    calls = []
    monkeypatch.setattr(checks.methods, "check_step", lambda scene, inputs: calls.append(inputs))
    s = study(PRESCRIBED, {"alpha": list(np.linspace(0, 1, 30)), "beta": [0.5, 1.0]})
    make_grid(load_study(s))
    assert len(calls) == 1 and calls[0]["alpha"] == 0.0


def test_describe_lists_count_and_axes():
    g = make_grid(load_study(study(PRESCRIBED, {"alpha": [0.0, 0.5], "integrator": ["rk4"]})))
    lines = describe(g)
    assert lines[0].startswith("2 cases")
    assert lines[1].strip() == "alpha (2): 0, 0.5"
    assert lines[2].strip() == "integrator (1): 'rk4'"
    long = make_grid(load_study(study(PRESCRIBED, {"gamma0": list(np.arange(50.0) / 100)})))
    text = describe(long)[1]
    assert "..." in text and text.count(",") < 12 and "0.49" in text
    assert "single case" in describe(make_grid(load_study(PRESCRIBED)))[1]


def test_case_count_matches_the_study():
    s = load_study(study(MODES, {"gamma": {"start": 0.0, "stop": 3.0, "num": 31}}))
    assert make_grid(s).n_cases == s.n_cases == 31 == math.prod(make_grid(s).shape)
