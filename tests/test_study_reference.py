"""docs/study-file.md is the study-file reference the vocabulary generates, unedited.

Regenerate it with ``python docs/study_reference.py > docs/study-file.md``.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import subprocess
import sys
import typing

from hubrod_sweep.study import sample, types, vocabulary

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
import study_reference as reference  # noqa: E402

REFERENCE = ROOT / "docs" / "study-file.md"
COMMAND = "python docs/study_reference.py > docs/study-file.md"


def key_rows() -> dict[tuple[str, str], list[str]]:
    """(section, key) -> the cells of its row in the reference's per-section tables."""
    rows: dict[tuple[str, str], list[str]] = {}
    section = None
    for line in REFERENCE.read_text(encoding="utf-8").splitlines():
        heading = re.fullmatch(r"## \[(\w+)\]", line)
        if heading:
            section = heading.group(1)
        elif line.startswith("## "):
            section = None
        elif section and line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            rows[(section, cells[0].strip("`"))] = cells
    return rows


def test_the_committed_reference_is_the_generators_output():
    assert REFERENCE.read_text(encoding="utf-8") == reference.document(), (
        f"docs/study-file.md is out of date: run {COMMAND}"
    )


def test_the_command_line_prints_the_same_text():
    res = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "study_reference.py")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert res.stdout == REFERENCE.read_text(encoding="utf-8")
    assert COMMAND in res.stdout


def test_every_key_has_its_kind_and_default():
    rows = key_rows()
    hints = typing.get_type_hints(types.Study)
    expected = set()
    for section, keys in vocabulary.SECTIONS.items():
        if section in ("sweep", "sample"):
            continue
        defaults = {
            f.name: f.default for f in dataclasses.fields(hints.get(section) or hints["info"])
        }
        for key in keys:
            if key == "physical":
                continue
            expected.add((section, key))
            cells = rows[(section, key)]
            assert cells[1] == vocabulary.SPECS[key][0], (section, key)
            value = defaults.get(key)
            if isinstance(value, bool):
                assert cells[3] == f"`{str(value).lower()}`", (section, key)
            elif isinstance(value, int | float | str):
                assert cells[3] == f"`{value!r}`".replace("'", '"'), (section, key)
            elif value is dataclasses.MISSING:
                assert cells[3] == "required", (section, key)
    assert {k for k in rows if k[0] != "sample"} == expected


def test_the_sample_table_names_its_keys_designs_and_sampleable_inputs():
    rows = key_rows()
    assert {k for s, k in rows if s == "sample"} == set(sample.SAMPLE_KEYS)
    assert all(f"`{d}`" in rows[("sample", "design")][1] for d in sample.DESIGNS)
    text = REFERENCE.read_text(encoding="utf-8")
    assert all(f"`{name}`" in text.split("Sampleable:")[1] for name in sample.SAMPLEABLE)
