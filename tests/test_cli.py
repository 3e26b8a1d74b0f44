"""The command line: exit codes, one-line errors, dry run, output rule, help, dispatch."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

from hubrod_sweep import api, cli

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
[study]
name = "clitest"
scene = "prescribed"
{output}
[system]
N = 2
[time]
t_end = 2.0
[sweep]
alpha = [0.0, 0.1, 0.2]
beta = {{ start = 0.5, stop = 1.0, num = 2 }}
"""


def write_study(directory: Path, output: str | None = None, body: str = STUDY) -> Path:
    path = directory / "s.toml"
    line = f'output = "{output}"' if output else ""
    path.write_text(body.format(output=line))
    return path


def run_cli(*argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_run_writes_the_default_output_and_prints_a_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    study = write_study(tmp_path)
    code, out, err = run_cli(study, "--workers", 2, "--quiet", capsys=capsys)
    assert code == cli.EXIT_OK, err
    path = tmp_path / "results" / "clitest.nc"
    with xr.open_dataset(path) as ds:
        assert ds.tip_v.dims == ("alpha", "beta", "tau")
    assert out.count("\n") == 1 and "6 cases" in out and "all ok" in out and str(path.name) in out
    assert err == ""


def test_output_option_beats_the_study_output(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    study = write_study(tmp_path, output="from_study/x.nc")
    code, _, err = run_cli(study, "--output", "opt/y.nc", "--quiet", capsys=capsys)
    assert code == 0, err
    assert (tmp_path / "opt" / "y.nc").is_file() and not (tmp_path / "from_study").exists()
    code, _, _ = run_cli(study, "--quiet", capsys=capsys)
    assert code == 0 and (tmp_path / "from_study" / "x.nc").is_file()


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        (STUDY.replace("N = 2", "N = 0"), "system.N = 0"),
        (STUDY.replace("t_end = 2.0", "t_end = -1.0"), "time.t_end = -1.0"),
        (STUDY + "\nbogus = 1\n", "sweep.bogus"),
        (STUDY.replace("N = 2", "N = 12\ndt_typo = 1"), "system.dt_typo"),
        (
            STUDY.replace("N = 2", "N = 12").replace("[time]", "[time]\ndt = 0.05\nsave_dt = 0.05"),
            "time.dt = 0.05: beyond RK4's stability limit",
        ),
        ("not toml [", "malformed TOML"),
    ],
)
def test_invalid_input_exits_2_with_one_line(tmp_path, monkeypatch, capsys, body, fragment):
    monkeypatch.chdir(tmp_path)
    study = write_study(tmp_path, body=body)
    code, out, err = run_cli(study, "--output", "res/out.nc", capsys=capsys)
    assert code == cli.EXIT_INVALID
    # one line, after at most the start line (a study that loads, refused by the grid's checks)
    started, _, err = err.rpartition("error: ")
    assert started in ("", "clitest: 6 cases (prescribed scene); starting the engine ...\n")
    assert err.count("\n") == 1 and fragment in err
    assert str(study) in err and "Traceback" not in err and out == ""
    assert not (tmp_path / "res").exists()


def test_bad_options_and_missing_file_exit_2(tmp_path, capsys):
    study = write_study(tmp_path)
    for argv in (
        [study, "--workers", "0"],
        [study, "--workers", "two"],
        [study, "--no-such-option"],
        [study, "--threads", "--processes"],
        [],
        [tmp_path / "missing.toml"],
    ):
        code, _, err = run_cli(*argv, capsys=capsys)
        assert code == cli.EXIT_INVALID, argv
        assert err.startswith("error: ") and err.count("\n") == 1, err


def test_output_path_that_is_a_directory_exits_2(tmp_path, capsys):
    study = write_study(tmp_path)
    code, _, err = run_cli(study, "--output", tmp_path, capsys=capsys)
    assert code == cli.EXIT_INVALID and "is a directory" in err


def test_dry_run_prints_count_and_grid_and_runs_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    study = write_study(tmp_path)
    monkeypatch.setattr(api, "execute", lambda *a, **k: pytest.fail("dry run ran"))
    code, out, _ = run_cli(study, "--dry-run", capsys=capsys)
    assert code == 0
    assert "6 cases" in out and "alpha (3): 0, 0.1, 0.2" in out and "beta (2): 0.5, 1" in out
    assert "results/clitest.nc" in out
    assert list(tmp_path.iterdir()) == [study]


def test_run_failure_exits_1_with_one_line(tmp_path, monkeypatch, capsys):
    study = write_study(tmp_path)

    def broken(*args, **kwargs):
        raise RuntimeError("worker lost\nbadly")

    monkeypatch.setattr(api, "execute", broken)
    code, _, err = run_cli(study, "--output", tmp_path / "o.nc", capsys=capsys)
    assert code == cli.EXIT_FAILED
    assert err.endswith("...\nerror: run failed: RuntimeError: worker lost badly\n")
    assert err.count("\n") == 2  # (the start line, the error)
    assert not (tmp_path / "o.nc").exists()


def test_interrupt_exits_130_and_mentions_resume(tmp_path, monkeypatch, capsys):
    study = write_study(tmp_path)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(api, "execute", interrupted)
    code, _, err = run_cli(study, capsys=capsys)
    assert code == cli.EXIT_INTERRUPTED and "--resume" in err


def test_help_describes_options_output_rule_and_exit_codes(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--output", "--workers", "--scheduler", "--resume", "--dry-run", "--quiet"):
        assert option in text
    assert "results/<study name>.nc" in text and "exit status" in text
    assert "temporary name" in text


def test_first_word_dispatches_to_a_subcommand(monkeypatch):
    seen = []
    monkeypatch.setitem(cli.SUBCOMMANDS, "plot", lambda argv: seen.append(argv) or 7)
    assert cli.main(["plot", "f.nc", "--x"]) == 7 and seen == [["f.nc", "--x"]]


def _module(*argv, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "hubrod_sweep", *map(str, argv)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_python_m_end_to_end(tmp_path):
    study = write_study(tmp_path)
    ok = _module(study, "--workers", "2", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "results" / "clitest.nc").is_file()
    assert "6 cases" in ok.stdout  # stderr is not a terminal: no bar, only the start line
    assert ok.stderr == "clitest: 6 cases (prescribed scene); starting the engine ...\n"
    study.write_text(STUDY.format(output="").replace("N = 2", "N = -3"))
    bad = _module(study, "--output", "x.nc", cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.nc").exists()


def test_a_run_says_so_on_stderr_at_once_even_to_a_pipe(tmp_path):
    """The first line comes before the engine (numba, dask, xarray) is even imported, and
    within a second of the start, with stderr a pipe (not a terminal)."""
    study = write_study(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-X", "importtime", "-m", "hubrod_sweep", str(study)]
    for importtime in (True, False):
        args = command if importtime else [c for c in command if c not in ("-X", "importtime")]
        start = time.perf_counter()
        proc = subprocess.Popen(
            [*args, "--output", "x.nc", "--workers", "1"], cwd=tmp_path, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        imported = []
        line = proc.stderr.readline()
        while line.startswith("import time:"):
            imported.append(line.split("|")[-1].strip())
            line = proc.stderr.readline()
        seconds = time.perf_counter() - start
        proc.kill()  # (the run itself is tested elsewhere)
        proc.communicate(timeout=60)
        assert line == "clitest: 6 cases (prescribed scene); starting the engine ...\n"
        if importtime:
            assert "numpy" in imported
            assert not {"numba", "dask", "distributed", "xarray"} & set(imported), imported
        else:
            assert seconds < 1.0


def test_the_summary_rate_leaves_out_the_compile_time():
    summary = api.RunSummary("s", n_cases=12, reused=0, seconds=10.0, compile_seconds=8.0)
    assert (
        summary.line()
        == "s: 12 cases in 10.0 s (8.0 s of it compiling kernels), 6.0 cases/s; all ok"
    )
    assert "compiling" not in api.RunSummary("s", 12, 0, 10.0).line()
    assert "1.2 cases/s" in api.RunSummary("s", 12, 0, 10.0).line()


@pytest.mark.parametrize("quiet", [False, True])
def test_a_run_that_compiles_kernels_says_so_unless_quiet(tmp_path, monkeypatch, capsys, quiet):
    """A run during which numba compiles (a kernel's first use on a machine) prints the
    note on stderr, once, so that the silent first chunk is explained; --quiet drops it."""
    import numba

    from hubrod_sweep import numba_cache

    real = api.execute

    def compiling(*args, **kwargs):
        numba.njit(lambda x: x * 2)(3)  # (a kernel never compiled before)
        return real(*args, **kwargs)

    monkeypatch.setattr(api, "execute", compiling)
    monkeypatch.chdir(tmp_path)
    study = write_study(tmp_path)
    flags = ["--quiet"] if quiet else []
    code, out, err = run_cli(study, "--workers", 1, *flags, capsys=capsys)
    assert code == cli.EXIT_OK, err
    assert err.count(numba_cache.COMPILE_NOTICE) == (0 if quiet else 1)
    assert "all ok" in out and "of it compiling kernels)" in out  # (quiet or not)


def test_dry_run_shows_what_an_si_study_converts_to(capsys):
    assert cli.main(["studies/fig02_table1_spinup.toml", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "from SI: alpha = 19.6488" in out and "delta = 0.333333" in out
    assert "time scale 31.0565 1/s" in out


def test_the_version_is_the_installed_one(capsys):
    """``version.py`` is the one place the version is written; the installed metadata
    (pyproject.toml reads it from there) and ``--version`` agree with it."""
    from importlib.metadata import version

    from hubrod_sweep.version import __version__

    assert version("hubrod_sweep") == __version__
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert capsys.readouterr().out == f"hubrod_sweep {__version__}\n"
