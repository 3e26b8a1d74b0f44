"""A few hundred generated bad studies (``tests/bad_studies.py``) through the command line:
each exits 2 with one line naming the file, no traceback, nothing at the output path, in
bounded memory (one child process with a capped address space) and time."""

from __future__ import annotations

import pytest

from tests.bad_studies import bad_studies
from tests.test_limits import run_limited

STUDIES = bad_studies()


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fuzz")
    argvs = []
    for k, (_, data) in enumerate(STUDIES):
        (directory / f"b{k}.toml").write_bytes(data)
        argvs.append([f"b{k}.toml", "--output", str(directory / f"out{k}" / "x.nc"), "--quiet"])
    return directory, run_limited(argvs, directory)


def test_there_are_a_few_hundred():
    assert len(STUDIES) >= 250
    assert len({name for name, _ in STUDIES}) == len(STUDIES)


@pytest.mark.parametrize("k", range(len(STUDIES)), ids=[name for name, _ in STUDIES])
def test_a_bad_study_is_refused_in_one_line(outcomes, k):
    directory, results = outcomes
    code, out, err = results[k]
    assert code == 2, (code, err[-300:])
    assert out == "" and err.startswith(f"error: b{k}.toml: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and len(err) < 500, err
    assert not (directory / f"out{k}").exists()
