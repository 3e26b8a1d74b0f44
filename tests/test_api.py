"""The Python API: run(study, **overrides), output rules, resume of an interrupted run."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
import xarray as xr

import hubrod_sweep
from hubrod_sweep import api
from hubrod_sweep.execute import casestore, worker
from hubrod_sweep.kernels import status
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.plan.chunks import plan_chunks
from hubrod_sweep.study.load import ConfigError, SweptInputOverridden, load_study
from tests.sweep_studies import PRESCRIBED, assert_same_arrays, study

SWEEP = study(PRESCRIBED, {"alpha": [0.0, 0.1, 0.2, 0.3], "beta": [0.5, 1.0]})


def test_run_writes_nothing_without_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ds = hubrod_sweep.run(SWEEP, workers=2)
    assert isinstance(ds, xr.Dataset) and ds.tip_v.dims == ("alpha", "beta", "tau")
    assert list(tmp_path.iterdir()) == []


def test_overrides_replace_inputs_and_drop_their_axis(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        '[study]\nname = "s"\nscene = "prescribed"\n[time]\nt_end = 2.0\n'
        "[sweep]\nalpha = [0.0, 0.1]\nN = [2, 3]\n"
    )
    with pytest.warns(SweptInputOverridden, match="N = 2 replaces the axis sweep.N") as said:
        ds = hubrod_sweep.run(path, workers=1, N=2, gamma0=0.3)
    assert len(said) == 1 and said[0].filename == __file__  # (the user's line, one warning)
    assert ds.tip_v.dims == ("alpha", "tau") and ds.attrs["N"] == 2
    assert ds.attrs["gamma0"] == 0.3 and ds.attrs["study_file"] == str(path)
    with pytest.raises(ConfigError, match=r"overrides\.beta"):
        hubrod_sweep.run(path, beta=2.0)


def test_output_path_rule():
    s = load_study(PRESCRIBED)
    assert api.output_path(s) == Path("results/small.nc")
    assert api.output_path(s, "x/y.nc") == Path("x/y.nc")
    with_output = load_study(study(PRESCRIBED, study={"output": "out/here.nc"}))
    assert api.output_path(with_output) == Path("out/here.nc")
    assert api.output_path(with_output, "else.nc") == Path("else.nc")


def test_output_creates_the_directory_and_removes_the_sidecar(tmp_path):
    path = tmp_path / "deep" / "er" / "out.nc"
    with hubrod_sweep.run(SWEEP, output=path, workers=2) as ds:
        assert ds.sizes["alpha"] == 4
    assert [p.name for p in path.parent.iterdir()] == ["out.nc"]


def test_output_that_is_a_directory_is_an_input_error(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        hubrod_sweep.run(PRESCRIBED, output=tmp_path)


class _Interrupt(casestore.DiskStore):
    """A disk store whose run is interrupted after ``limit`` chunks."""

    limit = 3

    def write(self, chunk_id, results, errors=()):
        if len(self.done) >= self.limit:
            raise KeyboardInterrupt
        super().write(chunk_id, results, errors)


class _Counting(casestore.DiskStore):
    """A disk store that records the chunks written into it."""

    ran: ClassVar[list] = []

    def write(self, chunk_id, results, errors=()):
        self.ran.append(chunk_id)
        super().write(chunk_id, results, errors)


def test_resume_reuses_finished_chunks_and_gives_the_same_file(tmp_path, monkeypatch):
    path = tmp_path / "out.nc"
    reference = hubrod_sweep.run(SWEEP, workers=1)
    monkeypatch.setattr(casestore, "DiskStore", _Interrupt)
    with pytest.raises(KeyboardInterrupt):
        hubrod_sweep.run(SWEEP, output=path, workers=2, chunk_size=1)
    assert not path.exists() and api.sidecar(path).is_dir()
    monkeypatch.undo()

    monkeypatch.setattr(casestore, "DiskStore", _Counting)
    prepared = api.prepare(SWEEP)
    ds, summary = api.execute(prepared, output=path, workers=2, resume=True)
    assert summary.reused == _Interrupt.limit and len(_Counting.ran) == 8 - _Interrupt.limit
    assert "reused" in summary.line() and not api.sidecar(path).exists()
    assert_same_arrays(reference, ds)
    ds.close()


def test_resume_of_a_changed_study_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "out.nc"
    monkeypatch.setattr(casestore, "DiskStore", _Interrupt)
    with pytest.raises(KeyboardInterrupt):
        hubrod_sweep.run(SWEEP, output=path, workers=1, chunk_size=1)
    monkeypatch.undo()
    other = study(SWEEP, system={"delta": 0.2})
    with pytest.raises(ConfigError, match=r"cannot resume .*out\.nc: the study changed") as info:
        api.execute(api.prepare(other), output=path, workers=1, resume=True)
    assert "out.ckpt" in str(info.value) and "without --resume" in str(info.value)
    assert api.sidecar(path).is_dir() and not path.exists()  # the record is kept
    # an override changes the grid, not the text: refused as well
    with pytest.raises(ConfigError, match="the study changed"):
        api.execute(api.prepare(SWEEP, gamma0=0.3), output=path, workers=1, resume=True)
    # without --resume the changed study starts over
    ds, summary = api.execute(api.prepare(other), output=path, workers=1)
    assert summary.reused == 0 and not api.sidecar(path).exists()
    assert_same_arrays(hubrod_sweep.run(other, workers=1), ds)
    ds.close()


def test_resume_without_a_sidecar_runs_everything(tmp_path):
    path = tmp_path / "out.nc"
    ds, summary = api.execute(api.prepare(SWEEP), output=path, workers=1, resume=True)
    assert summary.reused == 0 and ds.sizes["alpha"] == 4 and not api.sidecar(path).exists()
    ds.close()


def _rows(layout, chunk, value: float = 1.0) -> dict:
    return {
        name: np.full((len(chunk), *layout.tail_shape(name)), value, layout.dtype(name))
        for name in layout.variables
    }


def test_a_partial_last_log_line_is_not_a_finished_chunk(tmp_path):
    prepared = api.prepare(SWEEP)
    chunks = plan_chunks(prepared.grid, chunk_size=1)
    directory = tmp_path / "x.ckpt"
    store = casestore.DiskStore(prepared.layout, directory, chunks)
    for c in (0, 3, 1):
        store.write(c, _rows(prepared.layout, chunks[c]))
    store.close()
    log = directory / casestore.DONE_LOG
    lines = log.read_text().split("\n")
    log.write_text("\n".join(lines[:2]) + "\n" + lines[2][:5])  # killed writing chunk 1's
    store = casestore.DiskStore(prepared.layout, directory, chunks, resume=True)
    assert store.done == {0, 3} and store.damaged == 0
    store.close()
    assert log.read_text() == "\n".join(lines[:2]) + "\n"


def test_summary_line_counts_failures_by_status():
    summary = api.RunSummary("s", 10, 0, 2.0, {0: 7, 2: 3}, Path("o.nc"))
    line = summary.line()
    assert "10 cases" in line and "3 failed" in line and "status 2" in line and "o.nc" in line
    assert "all ok" in api.RunSummary("s", 1, 0, 0.5, {0: 1}).line()


def test_summary_line_flags_cases_beyond_the_linear_range_without_failing_them():
    """Status 4 keeps the numbers: the summary counts it as flagged, not failed, and
    lists each group's statuses with their messages."""
    from hubrod_sweep.kernels import status

    summary = api.RunSummary("s", 12, 0, 1.0, {0: 5, 4: 6, 2: 1}, Path("o.nc"))
    line = summary.line()
    assert summary.failed == 1 and summary.flagged == 6
    assert "1 failed: 1 " + status.describe(2) + " (status 2)" in line
    assert "6 flagged: 6 " + status.describe(4) + " (status 4)" in line
    assert line.index("failed") < line.index("flagged") and "all ok" not in line
    only = api.RunSummary("s", 3, 0, 1.0, {0: 1, 4: 2}).line()
    assert "failed" not in only and "2 flagged" in only


def test_a_step_refused_inside_a_case_is_that_cases_failure(monkeypatch):
    """Input errors are refused before the run; a step refused within a case (one the
    engine chose) is that case's failure, with its message recorded."""

    def unstable(scene, inputs, **options):
        raise StabilityError("time.dt", 0.5, "beyond the limit")

    monkeypatch.setattr(worker, "simulate", unstable)
    ds = hubrod_sweep.run(PRESCRIBED, workers=1)
    assert int(ds.status) == status.CASE_ERROR and np.isnan(ds.tip_v_max)
    assert "time.dt = 0.5: beyond the limit" in ds.attrs["case_errors"]


def test_workers_must_be_positive():
    with pytest.raises(ValueError, match="workers"):
        hubrod_sweep.run(PRESCRIBED, workers=0)
