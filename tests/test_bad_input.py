"""Every bad input of issue 5 is refused: exit status 2, one line on stderr naming the file,
the key, the value and what is wrong, no traceback, nothing left at the output path."""

from __future__ import annotations

from pathlib import Path

import pytest

from hubrod_sweep import cli

GOOD = """\
[study]
name = "bad"
scene = "prescribed"

[system]
alpha = 0.1
beta = 1.0
delta = 0.1
N = 2

[modes]
count = 2

[time]
t_end = 2.0
dt = 0.01
save_dt = 0.05
integrator = "rk4"
"""

# (what, replacement of a line of GOOD or text to append, fragments the message must hold)
CASES = [
    ("malformed TOML", ("[system]", "[system"), ["malformed TOML", "line", "col"]),
    ("unknown key", ("beta = 1.0", "bata = 1.0"), ["system.bata", "did you mean 'beta'"]),
    ("unknown section", ("[modes]", "[mode]"), ["mode", "did you mean 'modes'"]),
    ("wrong type", ("alpha = 0.1", 'alpha = "heavy"'), ["system.alpha = 'heavy'", "number"]),
    ("beta above 1", ("beta = 1.0", "beta = 1.5"), ["system.beta = 1.5", "[0, 1]"]),
    ("beta below 0", ("beta = 1.0", "beta = -0.1"), ["system.beta = -0.1", "[0, 1]"]),
    ("alpha negative", ("alpha = 0.1", "alpha = -1.0"), ["system.alpha = -1.0", ">= 0"]),
    ("N below 1", ("N = 2", "N = 0"), ["system.N = 0", "[1, 200]"]),
    ("N not an integer", ("N = 2", "N = 2.5"), ["system.N = 2.5", "integer"]),
    ("dt zero", ("dt = 0.01", "dt = 0.0"), ["time.dt = 0.0", "> 0"]),
    ("t_end negative", ("t_end = 2.0", "t_end = -2.0"), ["time.t_end = -2.0", "> 0"]),
    (
        "save_dt not a multiple",
        ("save_dt = 0.05", "save_dt = 0.055"),
        ["time.save_dt = 0.055", "whole multiple"],
    ),
    ("count below 1", ("count = 2", "count = 0"), ["modes.count = 0", "[1, 1000]"]),
    (
        "unknown scene",
        ('scene = "prescribed"', 'scene = "spin"'),
        ["study.scene = 'spin'", "prescribed"],
    ),
    (
        "unknown method",
        ('integrator = "rk4"', 'integrator = "euler"'),
        ["time.integrator = 'euler'", "rk4"],
    ),
    ("empty sweep axis", None, ["sweep.alpha", "empty"], "[sweep]\nalpha = []\n"),
    ("non-numeric sweep axis", None, ["sweep.beta", "number"], '[sweep]\nbeta = ["a", "b"]\n'),
    (
        "sweep of an unused key",
        None,
        ["sweep.E0", "not used by scene 'prescribed'"],
        "[sweep]\nE0 = [1.0, 2.0]\n",
    ),
    ("RK4 beyond stability", ("N = 2", "N = 40"), ["time.dt = 0.01", "largest stable dt"]),
    # keywords of xarray's sel are not keys: the message names the key to use
    (
        "old name method",
        ('integrator = "rk4"', 'method = "rk4"'),
        ["time.method", "time.integrator"],
    ),
    ("old name tolerance", None, ["time.tolerance", "time.target_error"], "tolerance = 1e-4\n"),
    (
        "old sweep name method",
        None,
        ["sweep.method", "use sweep.integrator"],
        '[sweep]\nmethod = ["rk4", "newmark"]\n',
    ),
]


def study_text(case) -> str:
    _, swap, _, *extra = case
    text = GOOD if swap is None else GOOD.replace(*swap)
    return text + (extra[0] if extra else "")


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_study_is_refused_with_one_clear_line(case, tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(study_text(case))
    output = tmp_path / "out" / "bad.nc"
    code = cli.main([str(study), "--output", str(output), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and out == ""
    assert str(study) in err
    for fragment in case[2]:
        assert fragment in err, (fragment, err)
    assert not output.exists() and not output.parent.exists()


def test_missing_study_file(tmp_path, capsys):
    code = cli.main([str(tmp_path / "nowhere.toml"), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2 and "nowhere.toml" in err and "does not exist" in err
    assert err.count("\n") == 1


def test_output_directory_that_cannot_be_created(tmp_path, capsys):
    # a regular file where the output's directory should be: cannot be written, even by root
    blocker = tmp_path / "file"
    blocker.write_text("")
    study = tmp_path / "ok.toml"
    study.write_text(GOOD)
    target = Path(blocker) / "sub" / "x.nc"
    code = cli.main([str(study), "--output", str(target), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert str(blocker) in err


@pytest.mark.parametrize(
    ("old", "new", "value"), [("method", "integrator", "rk4"), ("tolerance", "target_error", 1e-4)]
)
def test_old_input_names_are_refused_in_the_api(old, new, value):
    import hubrod_sweep

    with pytest.raises(hubrod_sweep.ConfigError, match=f"use {new} ") as err:
        hubrod_sweep.run("studies/fig05_prescribed.toml", **{old: value})
    assert err.value.key == f"overrides.{old}"
