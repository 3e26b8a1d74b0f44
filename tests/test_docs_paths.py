"""Every file the documentation names exists, so that a reader who follows a reference
finds the code or the record it means."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([*ROOT.glob("docs/*.md"), ROOT / "README.md", *ROOT.glob("results/**/README.md")])
# A file named in backticks with a folder in it (outputs a run writes, *.nc, are left out;
# "a.csv/.png" names two files of one stem).
REFERENCE = re.compile(r"`([A-Za-z0-9_./-]+/[A-Za-z0-9_.-]+\.(?:py|toml|md|json|csv|png))`")


def _exists(doc: Path, name: str) -> bool:
    """Whether ``name`` is a file from the repository root, the package, the document's own
    folder or the benchmark record (the places the documents write paths from)."""
    bases = (ROOT, ROOT / "hubrod_sweep", doc.parent, ROOT / "results" / "benchmarks")
    return any((base / name).is_file() for base in bases)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_file_a_document_names_exists(doc):
    names = [m.group(1) for m in REFERENCE.finditer(doc.read_text(encoding="utf-8"))]
    missing = [name for name in names if "/." not in name and not _exists(doc, name)]
    assert not missing, f"{doc.relative_to(ROOT)} names files that do not exist: {missing}"
