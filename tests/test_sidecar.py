"""Files that are not ours are never touched, and a sidecar is data from disk, not truth.

Every test works in its own temporary directory: a user's directory where the sidecar
goes, non-regular outputs, links planted at temporary names, stale temporaries of killed
runs, damaged and forged sidecar files, a full disk. Runs go through ``cli.main`` in this
process (one thread worker), interrupted by an injected KeyboardInterrupt.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hubrod_sweep import api, cli
from hubrod_sweep.execute import casestore
from hubrod_sweep.output import netcdf

STUDY = """\
[study]
name = "side"
scene = "prescribed"
store = "summary"
[system]
N = 2
delta = 0.1
[time]
t_end = 2.0
dt = 0.01
save_dt = 0.05
[sweep]
alpha = [0.0, 0.1, 0.2, 0.3]
beta = { start = 0.5, stop = 1.0, num = 5 }
"""
CHUNK = 2  # cases per chunk: 10 chunks
N_CHUNKS = 10
SUMMARY = re.compile(r"\((\d+) reused from an interrupted run(?:, (\d+) damaged chunks)?")


def _run(tmp_path: Path, capsys, *options: str, output: str = "x.nc") -> tuple[int, str, str]:
    study = tmp_path / "s.toml"
    if not study.exists():
        study.write_text(STUDY)
    argv = ["s.toml", "--output", output, "--workers", "1", "--threads"]
    with contextlib.chdir(tmp_path):  # (the file records the study's path as given)
        code = cli.main([*argv, "--quiet", "--chunk-size", str(CHUNK), *options])
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_refusal(code: int, out: str, err: str) -> None:
    assert code == 2, err
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> xr.Dataset:
    directory = tmp_path_factory.mktemp("reference")
    (directory / "s.toml").write_text(STUDY)
    with contextlib.chdir(directory):
        assert cli.main(["s.toml", "--output", "r.nc", "--workers", "1", "--threads"]) == 0
    with xr.open_dataset(directory / "r.nc", engine="netcdf4") as ds:
        return ds.load()


def _same_as_reference(path: Path, reference: xr.Dataset) -> None:
    with xr.open_dataset(path, engine="netcdf4") as ds:
        xr.testing.assert_identical(ds.load(), reference)


def _interrupt_after(monkeypatch, chunks: int) -> None:
    """The next run stops (as by Ctrl-C) once ``chunks`` chunks are stored."""
    write = casestore.DiskStore.write
    count = [0]

    def stopping(self, *args, **kwargs):
        write(self, *args, **kwargs)
        count[0] += 1
        if count[0] == chunks:
            raise KeyboardInterrupt

    monkeypatch.setattr(casestore.DiskStore, "write", stopping)


# ---- files that are not ours ----------------------------------------------------------


@pytest.mark.parametrize("resume", [False, True], ids=["run", "resume"])
def test_a_directory_where_the_sidecar_goes_is_never_touched(tmp_path, capsys, resume):
    mine = tmp_path / "x.ckpt"
    mine.mkdir()
    (mine / "weights.bin").write_bytes(b"precious")
    (mine / casestore.MANIFEST).write_text("{}")  # even one that looks like a store
    code, out, err = _run(tmp_path, capsys, *(["--resume"] if resume else []))
    _one_line_refusal(code, out, err)
    assert "x.ckpt" in err and "not made by hubrod_sweep" in err
    assert (mine / "weights.bin").read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "x.ckpt"]


def test_a_sidecar_that_is_a_link_is_never_followed(tmp_path, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep").write_text("k")
    (tmp_path / "x.ckpt").symlink_to(elsewhere)
    _one_line_refusal(*_run(tmp_path, capsys))
    assert (elsewhere / "keep").read_text() == "k"


def test_outputs_that_are_not_regular_files_are_refused(tmp_path, capsys):
    victim = tmp_path / "victim.nc"
    victim.write_text("not to be overwritten")
    (tmp_path / "link.nc").symlink_to(victim)
    os.mkfifo(tmp_path / "fifo.nc")
    for name in ("link.nc", "fifo.nc"):
        code, out, err = _run(tmp_path, capsys, output=name)
        _one_line_refusal(code, out, err)
        assert "not a regular file" in err and name in err
    assert victim.read_text() == "not to be overwritten"
    assert (tmp_path / "link.nc").is_symlink() and not (tmp_path / "link.ckpt").exists()


def test_a_link_planted_at_the_temporary_name_is_not_followed(tmp_path, capsys):
    victim = tmp_path / "victim"
    victim.write_text("not to be overwritten")
    # the name this process would have used with a predictable temporary
    (tmp_path / f".x.{os.getpid()}.tmp.nc").symlink_to(victim)
    code, _, err = _run(tmp_path, capsys)
    assert code == 0, err
    assert victim.read_text() == "not to be overwritten"
    assert (tmp_path / "x.nc").is_file() and not (tmp_path / "x.nc").is_symlink()


def test_stale_temporaries_of_this_output_are_removed_and_nothing_else(tmp_path, capsys):
    dead = 2**22 + 12345  # beyond Linux's largest pid: no such process
    stale = [f".x.{dead}.k3j9f2.tmp.nc", f".x.{dead}.tmp.nc"]
    kept = [f".y.{dead}.k3j9f2.tmp.nc", f".x.{os.getppid()}.k3j9f2.tmp.nc", ".x.notes.tmp.nc"]
    for name in stale + kept:
        (tmp_path / name).write_bytes(b"\0" * 100)
    code, _, err = _run(tmp_path, capsys)
    assert code == 0, err
    names = {p.name for p in tmp_path.iterdir()}
    assert not names & set(stale) and set(kept) <= names
    assert names == {"s.toml", "x.nc", *kept}  # the run left no temporary of its own


def test_the_written_file_has_the_usual_permissions(tmp_path, capsys):
    mask = os.umask(0o027)
    try:
        code, _, err = _run(tmp_path, capsys)
    finally:
        os.umask(mask)
    assert code == 0, err
    assert (tmp_path / "x.nc").stat().st_mode & 0o777 == 0o640


# ---- a sidecar is data from disk ------------------------------------------------------


def _done(sidecar: Path) -> list[int]:
    lines = (sidecar / casestore.DONE_LOG).read_text().split("\n")[:-1]
    return [int(line.split(" ")[0]) for line in lines]


def _plan(sidecar: Path) -> list[np.ndarray]:
    with np.load(sidecar / casestore.PLAN) as plan:
        return np.split(plan["cases"], plan["bounds"][1:-1])


def test_damaged_and_forged_chunks_are_recomputed_on_resume(
    tmp_path, capsys, monkeypatch, reference
):
    _interrupt_after(monkeypatch, 6)
    code, _, err = _run(tmp_path, capsys)
    assert code == cli.EXIT_INTERRUPTED, err
    monkeypatch.undo()
    sidecar = tmp_path / "x.ckpt"
    done, plan = _done(sidecar), _plan(sidecar)
    assert len(done) == 6
    # one chunk's bytes changed, one file truncated, two forged entries for chunks not done
    flipped = done[0]
    with open(sidecar / "tip_v_max.bin", "r+b") as f:
        f.seek(int(plan[flipped][0]) * 8)
        f.write(b"\x7f" * 8)
    os.truncate(sidecar / "root_mv_max.bin", 10 * 8)  # the first 10 cases remain
    truncated = {c for c in done if plan[c].max() >= 10}
    not_done = [c for c in range(N_CHUNKS) if c not in done]
    with open(sidecar / casestore.DONE_LOG, "a") as log:
        log.write(f"{not_done[0]} 40 {'0' * 64}\n{not_done[1]}\n")
    damaged = {flipped} | truncated | set(not_done[:2])

    code, out, err = _run(tmp_path, capsys, "--resume")
    assert code == 0, err
    match = SUMMARY.search(out)
    good = set(done) - damaged
    assert match and int(match.group(1)) == CHUNK * len(good), out
    assert int(match.group(2)) == len(damaged), out
    assert "damaged chunks of its case store recomputed" in out and out.count("\n") == 1
    _same_as_reference(tmp_path / "x.nc", reference)
    assert not sidecar.exists()


def test_a_missing_chunk_file_or_plan_restarts_cleanly(tmp_path, capsys, monkeypatch, reference):
    _interrupt_after(monkeypatch, 4)
    assert _run(tmp_path, capsys)[0] == cli.EXIT_INTERRUPTED
    monkeypatch.undo()
    sidecar = tmp_path / "x.ckpt"
    (sidecar / "root_mw_max.bin").unlink()  # every logged chunk fails its checksum
    code, out, err = _run(tmp_path, capsys, "--resume")
    assert code == 0, err
    assert "reused" not in out and "(4 damaged chunks of its case store recomputed)" in out
    _same_as_reference(tmp_path / "x.nc", reference)

    _interrupt_after(monkeypatch, 4)
    (tmp_path / "x.nc").unlink()
    assert _run(tmp_path, capsys)[0] == cli.EXIT_INTERRUPTED
    monkeypatch.undo()
    (sidecar / casestore.PLAN).write_bytes(b"garbage")  # the store starts over
    code, out, err = _run(tmp_path, capsys, "--resume")
    assert code == 0 and "reused" not in out, (out, err)
    _same_as_reference(tmp_path / "x.nc", reference)


# ---- a full disk ----------------------------------------------------------------------


def test_a_full_disk_while_storing_chunks_is_reported_and_resumable(
    tmp_path, capsys, monkeypatch, reference
):
    real = os.pwrite
    calls = [0]

    def filling(fd, data, offset):
        calls[0] += 1
        if calls[0] == 20:  # half a write, then the disk is full
            return real(fd, bytes(data)[: len(data) // 2], offset)
        if calls[0] > 20:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data, offset)

    monkeypatch.setattr(casestore.os, "pwrite", filling)
    code, out, err = _run(tmp_path, capsys)
    monkeypatch.undo()
    assert code == cli.EXIT_FAILED and out == "" and err.count("\n") == 1, err
    assert "no space left on device writing" in err and "x.ckpt" in err and "--resume" in err
    code, out, err = _run(tmp_path, capsys, "--resume")
    assert code == 0 and "reused" in out, err
    _same_as_reference(tmp_path / "x.nc", reference)


def test_a_full_disk_while_writing_the_file_is_reported_and_leaves_no_temporary(
    tmp_path, capsys, monkeypatch, reference
):
    def failing(*args):
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(netcdf, "_variable", failing)
    monkeypatch.setattr(netcdf, "_full_disk", lambda directory: True)
    code, out, err = _run(tmp_path, capsys)
    monkeypatch.undo()
    assert code == cli.EXIT_FAILED and err.count("\n") == 1, err
    assert "no space left on device writing" in err and "x.nc" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "x.ckpt"]
    code, out, err = _run(tmp_path, capsys, "--resume")
    assert code == 0 and f"({CHUNK * N_CHUNKS} reused" in out, err
    _same_as_reference(tmp_path / "x.nc", reference)


def test_api_refuses_a_foreign_sidecar_as_a_config_error(tmp_path):
    (tmp_path / "x.ckpt").mkdir()
    (tmp_path / "s.toml").write_text(STUDY)
    with pytest.raises(api.ConfigError, match="not made by hubrod_sweep"):
        api.execute(api.prepare(tmp_path / "s.toml"), output=tmp_path / "x.nc", workers=1)
