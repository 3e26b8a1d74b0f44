"""Sampled designs ([sample]): the points, the refusals, and the run of a sample as of a grid
(case axis with its inputs as coordinates, crossed with [sweep], resume, dry run)."""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
import xarray as xr

import hubrod_sweep
from hubrod_sweep import api, cli
from hubrod_sweep.execute import casestore
from hubrod_sweep.study.load import ConfigError, load_study
from hubrod_sweep.study.sample import Sample, SampledInput, sample_points, unit_points

STUDY = {
    "study": {"name": "sampled", "scene": "prescribed", "store": "summary"},
    "system": {"N": 2, "alpha": 0.2},
    "time": {"integrator": "modal", "t_end": 20.0},
    "sample": {
        "design": "sobol",
        "n": 16,
        "seed": 4,
        "delta": {"low": 0.0, "high": 0.5},
        "T": {"low": 2.0, "high": 20.0, "scale": "log"},
    },
    "sweep": {"gamma0": [0.1, 0.3]},
}


def with_sample(**changes) -> dict:
    out = copy.deepcopy(STUDY)
    out["sample"].update(changes)
    return out


@pytest.mark.parametrize("design", ["sobol", "halton", "lhs", "random", "saltelli"])
def test_points_fill_the_box_on_their_scales(design):
    ranges = (SampledInput("delta", 0.0, 0.5), SampledInput("T", 2.0, 20.0, "log"))
    sample = Sample(design, 64, 1, ranges)
    x = sample_points(sample)
    assert x.shape == (sample.n_cases, 2) == ((64 * 4 if design == "saltelli" else 64), 2)
    assert np.all((x[:, 0] >= 0.0) & (x[:, 0] <= 0.5)) and np.all((x[:, 1] >= 2) & (x[:, 1] <= 20))
    # the log scale: log T is spread evenly, so half the points lie below the geometric mean
    below = np.mean(x[:, 1] < math.sqrt(2.0 * 20.0))
    assert abs(below - 0.5) < 0.15
    assert np.array_equal(sample_points(sample), x)  # the seed fixes the points


def test_saltelli_order_is_a_ab_i_b_per_base_point():
    sample = Sample("saltelli", 8, 3, tuple(SampledInput(f"x{i}", 0.0, 1.0) for i in range(3)))
    u = unit_points(sample).reshape(8, 5, 3)
    a, b = u[:, 0], u[:, 4]
    for i in range(3):
        expected = a.copy()
        expected[:, i] = b[:, i]
        assert np.array_equal(u[:, 1 + i], expected)
    assert len(np.unique(np.r_[a[:, 0], b[:, 0]])) == 16  # A and B are distinct columns


BAD = [
    ({"delta": {"low": 0.5, "high": 0.5}}, "sample.delta.high = 0.5: must be > low = 0.5"),
    ({"T": {"low": 0.0, "high": 20.0, "scale": "log"}}, "sample.T.low = 0.0: must be > 0"),
    ({"n": 100}, "sample.n = 100: must be a power of two for design 'sobol' (nearest: 128)"),
    ({"design": "grid"}, "sample.design = 'grid': unknown design"),
    ({"gamma0": {"low": 0.1, "high": 0.2}}, "sample.gamma0: also given as sweep.gamma0"),
    ({"alpha": {"low": 0.1, "high": 0.2}}, "sample.alpha: also given as system.alpha"),
    ({"E0": {"low": 0.1, "high": 0.2}}, "not used by scene 'prescribed'"),
    ({"N": {"low": 2, "high": 4}}, "sample.N: cannot be sampled"),
    ({"T": {"low": 2.0, "high": 20.0, "scale": "ln"}}, "sample.T.scale = 'ln': unknown scale"),
    ({"delta": {"low": -1.0, "high": 0.5}}, "sample.delta.low = -1.0: must be >= 0"),
]


@pytest.mark.parametrize(("changes", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_samples_are_refused(changes, message):
    with pytest.raises(ConfigError) as info:
        load_study(with_sample(**changes))
    assert message in str(info.value)


def test_bad_sample_on_the_command_line_exits_2_with_one_line(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text('[study]\nname = "b"\nscene = "prescribed"\n[sample]\ndesign = "sobol"\n'
                     'n = 7\ndelta = { low = 0.0, high = 1.0 }\n')  # fmt: skip
    assert cli.main([str(study), "--quiet", "--output", str(tmp_path / "b.nc")]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "nearest: 8" in err and "Traceback" not in err


def test_overriding_a_sampled_input_leaves_it_out_of_the_sample():
    study = load_study(STUDY, delta=0.1)
    assert study.sample.names == ("T",) and study.n_cases == 16 * 2


def test_a_sample_runs_as_a_case_axis_crossed_with_the_sweep(tmp_path):
    memory = hubrod_sweep.run(STUDY, workers=1, processes=False)
    path = tmp_path / "sampled.nc"
    ds = hubrod_sweep.run(STUDY, output=path, workers=2, processes=False, chunk_size=3)
    for got in (memory, ds):
        assert got["tip_v_max"].dims == ("case", "gamma0") and got.sizes["case"] == 16
        assert got["delta"].dims == ("case",) and got["T"].dims == ("case",)
        assert got["T"].attrs["long_name"] == "duration of one phase (dimensionless time)"
        assert got.attrs["sample_design"] == "sobol" and got.attrs["sample_seed"] == 4
        assert got.attrs["sampled_inputs"] == "delta T" and (got["status"] == 0).all()
    xr.testing.assert_identical(memory.drop_attrs(), ds.load().drop_attrs())
    # each case is the single case of its inputs
    k = 5
    one = hubrod_sweep.run(STUDY, workers=1, processes=False, delta=float(ds.delta[k]),
                           T=float(ds["T"][k]))  # fmt: skip
    np.testing.assert_allclose(ds.tip_v_max[k].values, one.tip_v_max.values, rtol=1e-12)
    ds.close()


class _Interrupt(casestore.DiskStore):
    """A disk store whose run is interrupted after two chunks."""

    def write(self, chunk_id, results, errors=()):
        if len(self.done) >= 2:
            raise KeyboardInterrupt
        super().write(chunk_id, results, errors)


def test_resume_of_a_sample_and_refusal_of_another_seed(tmp_path, monkeypatch):
    path = tmp_path / "sampled.nc"
    monkeypatch.setattr(casestore, "DiskStore", _Interrupt)
    with pytest.raises(KeyboardInterrupt):
        hubrod_sweep.run(STUDY, output=path, workers=1, processes=False, chunk_size=4)
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="the study changed"):
        api.execute(api.prepare(with_sample(seed=5)), output=path, workers=1, resume=True)
    ds, summary = api.execute(api.prepare(STUDY), output=path, workers=1, resume=True)
    assert summary.reused == 8
    reference = hubrod_sweep.run(STUDY, workers=1, processes=False)
    np.testing.assert_array_equal(ds.tip_v_max.values, reference.tip_v_max.values)
    ds.close()


def test_dry_run_describes_the_sample(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "s"\nscene = "prescribed"\n[sample]\ndesign = "saltelli"\n'
                     'n = 8\nseed = 1\ndelta = { low = 0.0, high = 1.0 }\n'
                     'T = { low = 2.0, high = 30.0, scale = "log" }\n')  # fmt: skip
    assert cli.main([str(study), "--dry-run"]) == 0
    out, _ = capsys.readouterr()
    assert "32 cases" in out and "case (32): saltelli sample of" in out
    assert "T in [2, 30] (log)" in out


SALTELLI = with_sample(design="saltelli", n=8)


def test_saltelli_points_that_differ_in_delta_alone_share_one_solve(monkeypatch):
    from hubrod_sweep.execute import worker
    from hubrod_sweep.plan.chunks import delta_family_size, plan_chunks

    # delta and T sampled: A_j and AB_delta,j = (delta_B, T_A) differ in delta alone, and so
    # do AB_T,j = (delta_A, T_B) and B_j
    grid = api.prepare(SALTELLI).grid
    assert delta_family_size(grid, grid.case_inputs(0)) == 2.0
    for size in (1, 3, 7):
        chunks = plan_chunks(grid, workers=2, chunk_size=size)
        assert sorted(np.concatenate(chunks).tolist()) == list(range(grid.n_cases))
        chunk_of = {int(c): k for k, chunk in enumerate(chunks) for c in chunk}
        for j in range(8):  # the pairs of points j 4 + (0, 1) and (2, 3), at each gamma0
            for g, first in itertools.product(range(2), (0, 2)):
                assert chunk_of[(4 * j + first) * 2 + g] == chunk_of[(4 * j + first + 1) * 2 + g]
    solved = []
    run_cases = worker._run_cases
    monkeypatch.setattr(worker, "_run_cases", lambda s, t, f: solved.append(len(t["delta"]))
                        or run_cases(s, t, f))  # fmt: skip
    shared = hubrod_sweep.run(SALTELLI, workers=1, processes=False, chunk_size=5)
    assert sum(solved) == 8 * 2 * 2  # two solves per base point and gamma0
    monkeypatch.undo()
    direct = hubrod_sweep.run(SALTELLI, workers=1, processes=False, shortcuts=False)
    np.testing.assert_allclose(shared.tip_v_max.values, direct.tip_v_max.values, rtol=1e-9)


def test_modal_batches_in_blocks_of_profiles_give_the_results_of_one_call(monkeypatch):
    from hubrod_sweep.methods import modal

    rng = np.random.default_rng(3)
    k = 70  # every case its own profile and rod; t_end differs, so tails are padded
    cases = {
        "alpha": rng.uniform(0, 1, k), "beta": rng.uniform(0.1, 1, k),
        "delta": rng.uniform(0, 0.5, k), "gamma0": rng.uniform(0.05, 0.5, k),
        "T": rng.uniform(0.5, 2.0, k), "t_end": np.where(np.arange(k) % 3, 4.0, 5.0),
        "save_dt": np.full(k, 0.25), "dt": np.full(k, 0.125), "N": np.full(k, 2),
    }  # fmt: skip
    fields = ["tip_v", "tau", "gamma", "tip_v_max", "root_mw_max", "status"]
    blocks = modal.run_batch(cases, fields)
    monkeypatch.setattr(modal, "PROFILE_BLOCK", 10_000)
    whole = modal.run_batch(cases, fields)
    for f in fields:
        np.testing.assert_array_equal(blocks[f], whole[f], err_msg=f)
    assert np.isnan(blocks["tip_v"][1, -1]) and not np.isnan(blocks["tip_v"][0, -1])
