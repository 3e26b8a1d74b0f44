"""The CF checker's verdict on one output file per scene (and on a sampled design).

    python benchmarks/cf_check.py [--out DIR]

Needs ``pip install -e ".[cf]"`` and the UDUNITS-2 C library (``tests/test_cf.py`` says
more). Writes each scene's study of ``tests/test_cf.py`` (and ``studies/sample_prescribed
.toml``) to a temporary file, runs ``cfchecks -v 1.8`` on it with the local tables of
``tests/cf/``, and writes ``cf_check.md`` to ``results/benchmarks`` (or ``--out``): per
file the checker's version line and its error and warning counts.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys
import tempfile
from importlib import metadata

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import hubrod_sweep  # noqa: E402
from tests.test_cf import SCENE_STUDIES, cfchecks  # noqa: E402

OUT_DIR = ROOT / "results" / "benchmarks"
COUNTS = re.compile(r"(ERRORS detected|WARNINGS given|INFORMATION messages): (\d+)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=pathlib.Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    rows, worst = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        studies = {name: make(pathlib.Path(tmp)) for name, make in SCENE_STUDIES.items()}
        studies["sample (saltelli)"] = ROOT / "studies" / "sample_prescribed.toml"
        for name, study in studies.items():
            output = pathlib.Path(tmp) / f"{len(rows)}.nc"
            hubrod_sweep.run(study, output=output, workers=1, progress=False)
            report = cfchecks(output)
            text = report.stdout + report.stderr
            counts = dict(COUNTS.findall(text))
            worst = max(worst, int(counts.get("ERRORS detected", 1)))
            worst = max(worst, int(counts.get("WARNINGS given", 1)))
            rows.append(f"| {name} | {counts.get('ERRORS detected', '?')} | "
                        f"{counts.get('WARNINGS given', '?')} |")  # fmt: skip
    checker = f"cfchecker {metadata.version('cfchecker')}, `cfchecks -v 1.8`, tables of tests/cf/"
    head = [checker, "", "| file | errors | warnings |", "| --- | --- | --- |"]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "cf_check.md").write_text("\n".join(head + rows) + "\n")
    print("\n".join(head + rows))
    return 1 if worst else 0


if __name__ == "__main__":
    sys.exit(main())
