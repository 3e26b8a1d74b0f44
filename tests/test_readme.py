"""Every code block of README.md runs, and its tables say what the code says.

- ``sh`` blocks: each command line runs with bash in a scratch directory that holds a copy
  of ``studies/``, so that outputs land there and the repository stays clean. The two
  set-up commands are the exception: their ``python -m pip install ...`` parts are not
  run here. CI runs the test command itself (``.ci/run`` is exactly it, checked below), so
  this test already runs inside that install, which holds everything the main job's
  ``pip install -e .`` does; its ``python -m pytest`` is this very suite. The main job's
  study run (after its ``&&``) runs here like any other command.
- ``python`` blocks: in order, in one namespace, in the scratch directory.
- ``toml`` blocks: studies, each written to ``<name>.toml``, checked with ``--dry-run`` and
  run.
- The method table names exactly the registered methods with their scenes, orders and
  summaries (``methods/registry.py``); the output table exactly the variables the scenes
  write, with their dimensions.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import hubrod_sweep
from hubrod_sweep import cli
from hubrod_sweep.methods import registry
from hubrod_sweep.scenes import SCENES
from hubrod_sweep.scenes.outputs import TOLERANCE_OUTPUTS
from hubrod_sweep.study.vocabulary import SCENES as SCENE_NAMES
from hubrod_sweep.study.vocabulary import TIME_STEPPED

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TEXT = README.read_text(encoding="utf-8")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.S | re.M)
BLOCKS = [(m.group(1), m.group(2), TEXT[: m.start()].count("\n") + 1) for m in FENCE.finditer(TEXT)]
LANGUAGES = ("sh", "python", "toml")
INSTALL = "pip install"


def blocks(language: str) -> list[tuple[str, int]]:
    return [(code, line) for lang, code, line in BLOCKS if lang == language]


def params(language: str) -> list:
    return [pytest.param(code, line, id=f"line{line}") for code, line in blocks(language)]


def commands(code: str) -> list[str]:
    """The command lines of a shell block (continuation lines joined, comments dropped)."""
    joined = code.replace("\\\n", " ")
    return [c.strip() for c in joined.splitlines() if c.strip() and not c.startswith("#")]


def set_up_commands() -> list[str]:
    return [c for code, _ in blocks("sh") for c in commands(code) if INSTALL in c]


def section(title: str) -> str:
    """The text of the README's section ``## title``, up to the next one."""
    start = TEXT.index(f"\n## {title}\n")
    end = TEXT.find("\n## ", start + 1)
    return TEXT[start : end if end > 0 else None]


def table_rows(text: str) -> list[list[str]]:
    """The body rows of the Markdown tables in ``text``, as cells (``\\|`` unescaped)."""
    rows = []
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith("| ---"):
            cells = re.split(r"(?<!\\)\|", line.strip()[1:-1])
            rows.append([c.strip().replace("\\|", "|") for c in cells])
    return rows[1:] if rows else rows


def names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> pathlib.Path:
    """A scratch directory with a copy of the bundled studies."""
    work = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "studies", work / "studies")
    return work


def run_line(command: str, cwd: pathlib.Path) -> None:
    env = dict(os.environ, MPLBACKEND="Agg")
    # `python` is the interpreter running the tests
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    res = subprocess.run(
        command, shell=True, executable="/bin/bash", cwd=cwd, env=env,
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, f"{command}\n{res.stdout}\n{res.stderr}"


def test_every_code_block_is_of_a_language_this_test_runs():
    assert [lang for lang, _, _ in BLOCKS if lang not in LANGUAGES] == []
    outside = FENCE.sub("", TEXT)
    assert not re.search(r"\n\n(    |\t)\S", outside), "indented code block: use a fence"


def test_the_readme_is_a_short_user_guide():
    assert len(TEXT.encode("utf-8")) <= 10 * 1024


def test_two_set_up_commands_and_ci_runs_the_test_command():
    setup = set_up_commands()
    assert len(setup) == 2, setup
    assert "python -m hubrod_sweep studies/" in setup[0]
    assert setup[1] == 'python -m pip install -e ".[test]" && python -m pytest'
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if INSTALL in line]
    assert ci == [setup[1]]


@pytest.mark.parametrize(("code", "line"), params("sh"))
def test_shell_block_runs(code, line, workspace):
    ran = 0
    for command in commands(code):
        if INSTALL in command:  # a set-up command: its install is CI's (module docstring)
            parts = [p.strip() for p in command.split("&&")]
            command = " && ".join(p for p in parts if INSTALL not in p and "pytest" not in p)
        if command:
            run_line(command, workspace)
            ran += 1
    if not ran:
        pytest.skip("the test set-up command: CI runs it (.ci/run), and this test is part of it")


def test_python_blocks_run_in_order(workspace, monkeypatch):
    import matplotlib
    import matplotlib.pyplot

    matplotlib.use("Agg")
    monkeypatch.chdir(workspace)
    namespace: dict = {"__name__": "__readme__"}
    assert blocks("python")
    for code, line in blocks("python"):
        exec(compile(code, f"README.md, block at line {line}", "exec"), namespace)
    matplotlib.pyplot.close("all")


@pytest.mark.parametrize(("code", "line"), params("toml"))
def test_toml_block_is_a_study_that_runs(code, line, workspace, capsys):
    name = tomllib.loads(code)["study"]["name"]
    path = workspace / f"{name}.toml"
    path.write_text(code, encoding="utf-8")
    assert cli.main([str(path), "--dry-run"]) == 0
    assert f"output: results/{name}.nc" in capsys.readouterr().out
    ds = hubrod_sweep.run(path)
    assert np.all(ds.status.values == 0), f"README.md line {line}: {ds.status.values}"


def test_one_example_study_per_scene():
    scenes = [tomllib.loads(code)["study"]["scene"] for code, _ in blocks("toml")]
    assert sorted(scenes) == sorted(SCENE_NAMES)


def test_method_table_is_the_registry():
    rows = [r for r in table_rows(section("Methods")) if r[0].startswith("`")]
    packaged = [n for n in registry.names() if "." not in registry.get(n).module]
    assert [names(r[0])[0] for r in rows] == packaged
    for cells in rows:
        method = registry.get(names(cells[0])[0])
        assert cells[1] == ", ".join(method.scenes), method.name
        assert float(cells[2]) == method.order, method.name
        assert cells[3] == (method.step_limit or "none"), method.name
        assert cells[4] == method.summary, method.name


def test_output_table_is_what_the_scenes_write():
    written: dict[str, tuple[set, tuple]] = {}
    for scene in SCENES.values():
        for out in scene.outputs:
            if out.stores:
                written.setdefault(out.name, (set(), out.dims))[0].add(scene.name)
    for out in TOLERANCE_OUTPUTS:
        written[out.name] = (set(TIME_STEPPED), out.dims)
    listed = {}
    for cells in table_rows(section("Outputs")):
        scenes = {"all": set(SCENE_NAMES), "with `target_error`": set(TIME_STEPPED)}.get(
            cells[2], set(cells[2].split(", "))
        )
        for name in names(cells[0]):
            listed[name] = (scenes, tuple(names(cells[1])))
    assert listed == written


DOCS = ["README.md", "docs/methods.md", "results/README.md", "results/benchmarks/README.md"]


@pytest.mark.parametrize("doc", [*DOCS, "docs/study-file.md", "docs/model.md"])
def test_every_table_row_has_the_columns_of_its_header(doc):
    columns = None
    for number, line in enumerate((ROOT / doc).read_text(encoding="utf-8").splitlines(), 1):
        if not line.startswith("|"):
            columns = None
            continue
        count = len(re.findall(r"(?<!\\)\|", line))  # a | inside a cell is written \|
        columns = columns or count
        assert count == columns, f"{doc}:{number}: {line}"


@pytest.mark.parametrize("readme", DOCS)
def test_readmes_link_to_files_that_exist(readme):
    path = ROOT / readme
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"\bsessions?\b", text, re.I), "development history belongs in git"
    for link in re.findall(r"\]\(([^)#]+)\)", text):
        if "://" not in link:
            assert (path.parent / link).exists(), link
    if readme == "results/README.md":
        for cited in re.findall(r"`([\w./-]+\.(?:json|csv|md|png|toml))`", text):
            found = [p / cited for p in (ROOT, ROOT / "results" / "benchmarks", ROOT / "studies")]
            assert any(p.exists() for p in found), cited
