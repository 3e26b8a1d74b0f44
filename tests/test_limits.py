"""Studies too large to run are refused up front (``study.limits``): exit 2, one line,
nothing written, nothing large allocated.

The refusals run through ``cli.main`` in one child process whose address space is capped
(``RLIMIT_AS``), so a regression that allocates the grid or the output fails with a
MemoryError instead of swapping the machine.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hubrod_sweep.study import limits

ROOT = Path(__file__).resolve().parents[1]
# Address space of the child [bytes]: the engine's imports and a dry run take about 1.2 GiB.
MEMORY_LIMIT = 2 << 30
TIMEOUT = 120  # [s] for the whole child

BASE = """\
[study]
name = "big"
scene = "prescribed"
store = "{store}"
[time]
t_end = {t_end}
dt = {dt}
save_dt = 0.05
integrator = "rk4"
"""

# (id, study text, fragments its one-line refusal must hold)
REFUSED = [
    (
        "1e9 values on one axis",
        BASE.format(store="summary", t_end=2.0, dt=0.01)
        + "[sweep]\nalpha = { start = 0.0, stop = 1.0, num = 1000000000 }\n",
        ["sweep.alpha", "1000000000 values", "limit"],
    ),
    (
        "three axes of 1000",
        BASE.format(store="summary", t_end=2.0, dt=0.01)
        + "[sweep]\n"
        + "".join(
            f"{k} = {{ start = 0.0, stop = 1.0, num = 1000 }}\n" for k in "alpha beta delta".split()
        ),
        ["1e+09 cases", "limit", "fewer"],
    ),
    (
        "modes count 1e9",
        '[study]\nname = "big"\nscene = "modes"\n[modes]\ncount = 1000000000\n',
        ["modes.count = 1000000000", "[1, 1000]"],
    ),
    (
        "dt 1e-9",
        BASE.format(store="summary", t_end=2.0, dt=1e-9),
        ["time.dt", "2e+09 time steps", "larger dt"],
    ),
    (
        "t_end 1e300",
        BASE.format(store="summary", t_end=1e300, dt=0.01),
        ["t_end / dt = 1e+302 time steps", "shorter t_end"],
    ),
    (
        "t_end 1e9 full",
        BASE.format(store="full", t_end=1e9, dt=0.01),
        ["t_end / dt = 1e+11 time steps per case"],
    ),
    (
        "samples per case",
        BASE.format(store="full", t_end=1e7, dt=0.05).replace('"rk4"', '"newmark"'),
        ["time.save_dt", "2e+08 stored samples", "larger save_dt"],
    ),
    (
        "one case over 1 GiB",
        BASE.format(store="full", t_end=1e5, dt=0.05).replace('"rk4"', '"newmark"')
        + "[system]\nN = 200\n",
        ["one case's output would take", "GiB", "store = 'summary'"],
    ),
    (
        "output over 1 TiB",
        BASE.format(store="full", t_end=1e4, dt=0.05).replace('"rk4"', '"newmark"')
        + "[sweep]\nalpha = { start = 0.0, stop = 1.0, num = 1000 }\n"
        + "beta = { start = 0.2, stop = 1.0, num = 100 }\n",
        ["the output would take", "TiB", "100000 cases", "limit of 1.0 TiB"],
    ),
    ("nested 100000 deep", "a = " + "[" * 100_000 + "]" * 100_000 + "\n", ["nested too deeply"]),
    (
        "name of 10000 characters",
        BASE.format(store="summary", t_end=2.0, dt=0.01).replace('"big"', '"' + "x" * 10_000 + '"'),
        ["study.name", "...", "1 to 200 characters"],
    ),
    ("over 1 MiB", "#" * (limits.MAX_STUDY_BYTES + 1) + "\n", ["1.0 MiB", "limit"]),
]


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


CHILD = """\
import contextlib, io, json, sys
from hubrod_sweep import cli
results = []
for argv in json.loads(sys.argv[1]):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    results.append([code, out.getvalue(), err.getvalue()])
print(json.dumps(results))
"""


def run_limited(argvs: list[list[str]], cwd: Path) -> list[tuple[int, str, str]]:
    """``cli.main(argv)`` of each of ``argvs`` in one child capped at MEMORY_LIMIT."""
    done = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(argvs)],
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        preexec_fn=_limit_memory,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return [tuple(r) for r in json.loads(done.stdout)]


# Full histories of a 100 x 100 grid, N = 4, t_end = 6000: 1e4 cases of 120001 samples x
# (4 probes, the speed and its rate, c and e of 4 modes each) and 4 peaks: 12.8 MiB a case,
# 128 GiB in all (and as much again for the file).
BIG_CASES, BIG_SAMPLES = 10_000, 120_001
ALLOWED_BIG = BASE.format(store="full", t_end=6000.0, dt=0.05).replace('"rk4"', '"newmark"') + (
    "[sweep]\nalpha = { start = 0.0, stop = 1.0, num = 100 }\n"
    "beta = { start = 0.2, stop = 1.0, num = 100 }\n"
)
BIG_CASE_BYTES = (6 + 4 + 4) * BIG_SAMPLES * 8 + 4 * 8 + 4


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Each refused study run, then dry-run, in the memory-capped child; then the large
    allowed study's dry run and real run."""
    directory = tmp_path_factory.mktemp("limits")
    argvs = []
    for k, (_, text, _) in enumerate(REFUSED):
        (directory / f"s{k}.toml").write_text(text)
        out = str(directory / f"out{k}" / "x.nc")
        argvs += [[f"s{k}.toml", "--output", out, "--quiet"], [f"s{k}.toml", "--dry-run"]]
    argvs.append(["/dev/zero", "--output", str(directory / "z" / "x.nc"), "--quiet"])
    (directory / "big.toml").write_text(ALLOWED_BIG)
    big_out = directory / "bigout" / "x.nc"
    argvs += [["big.toml", "--dry-run"], ["big.toml", "--output", str(big_out), "--quiet"]]
    long_name = directory / ("y" * 300 + ".nc")
    argvs.append(["big.toml", "--output", str(long_name), "--quiet"])
    return directory, run_limited(argvs, directory)


def _refused_in_one_line(code: int, out: str, err: str) -> None:
    assert code == 2, (code, err[-500:])
    assert out == "" and err.startswith("error: ") and err.count("\n") == 1, err[:500]
    assert "Traceback" not in err and len(err) < 400, err[:500]


@pytest.mark.parametrize("k", range(len(REFUSED)), ids=[c[0] for c in REFUSED])
def test_too_large_a_study_is_refused_up_front(outcomes, k):
    directory, results = outcomes
    for code, out, err in results[2 * k : 2 * k + 2]:  # a run, then a dry run
        _refused_in_one_line(code, out, err)
        for fragment in REFUSED[k][2]:
            assert fragment in err, (fragment, err)
    assert not (directory / f"out{k}").exists()


def test_a_device_is_not_read_as_a_study(outcomes):
    directory, results = outcomes
    code, out, err = results[2 * len(REFUSED)]
    _refused_in_one_line(code, out, err)
    assert "/dev/zero" in err and "not a regular file" in err
    assert not (directory / "z").exists()


def test_dry_run_prints_the_output_size_without_allocating_it(outcomes):
    _, results = outcomes
    code, out, err = results[2 * len(REFUSED) + 1]
    assert code == 0, err
    size, case = limits.format_bytes(BIG_CASES * BIG_CASE_BYTES), BIG_CASE_BYTES
    assert f"output size: {size} uncompressed ({limits.format_bytes(case)} a case)" in out


def test_a_run_larger_than_the_free_space_is_refused_with_both_figures(outcomes):
    directory, results = outcomes
    free = shutil.disk_usage(directory).free
    total = BIG_CASES * BIG_CASE_BYTES
    if free > 2 * total:
        pytest.skip(f"{limits.format_bytes(free)} free: the study fits")
    code, out, err = results[2 * len(REFUSED) + 2]
    _refused_in_one_line(code, out, err)
    assert f"needs up to {limits.format_bytes(2 * total)}" in err
    total = limits.format_bytes(total)
    assert f"case store {total} + file {total}" in err and "is free" in err
    assert not (directory / "bigout").exists()


def test_an_output_name_longer_than_a_file_name_is_refused(outcomes):
    _, results = outcomes
    code, out, err = results[2 * len(REFUSED) + 3]
    _refused_in_one_line(code, out, err)
    assert "file name is too long" in err
