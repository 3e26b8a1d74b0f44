"""Each scene's output passes the CF checker (cfchecks, CF 1.8): 0 errors, 0 warnings.

cfchecks (``pip install -e ".[cf]"``) needs the UDUNITS-2 C library (Debian:
``libudunits2-dev``); without either this module is skipped. It reads the standard-name,
area-type and region tables from ``tests/cf/`` (the standard names these files use, copied
from the CF table), so it needs no network. Its global-attribute rules are checked in
``test_global_attributes_have_one_type_whatever_the_study`` without it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hubrod_sweep
from tests.sweep_studies import MODES, PRESCRIBED, TORQUE, study
from tests.test_si_output import SI_STUDY

TABLES = Path(__file__).parent / "cf"
CFCHECKS = shutil.which("cfchecks", path=str(Path(sys.executable).parent)) or shutil.which(
    "cfchecks"
)


def _cfchecks_runs() -> bool:
    if CFCHECKS is None:
        return False
    probe = subprocess.run([sys.executable, "-c", "import cfchecker.cfchecks"], capture_output=True)
    return probe.returncode == 0  # (cfunits raises without the UDUNITS-2 library)


needs_cfchecks = pytest.mark.skipif(
    not _cfchecks_runs(), reason="cfchecker or the UDUNITS-2 library is not installed"
)


def cfchecks(path: Path) -> subprocess.CompletedProcess:
    tables = ["-s", "cf-standard-name-table.xml", "-a", "area-type-table.xml"]
    tables += ["-r", "standardized-region-list.xml"]
    args = [CFCHECKS, "-v", "1.8", *(str(TABLES / t) if t.endswith(".xml") else t for t in tables)]
    return subprocess.run([*args, str(path)], capture_output=True, text=True, timeout=120)


def si_study(tmp_path: Path) -> Path:
    path = tmp_path / "si.toml"
    path.write_text(SI_STUDY.replace('model = ["galerkin", "liu"]', "N = [2, 4]"))
    return path


SCENE_STUDIES = {
    "prescribed in SI": si_study,
    "torque": lambda tmp: study(TORQUE, {"E0": [0.5, 1.0]}),
    "torque with target_error": lambda tmp: study(
        {**TORQUE, "system": {k: v for k, v in TORQUE["system"].items() if k != "N"},
         "time": {"t_end": 2.0, "save_dt": 0.05, "target_error": 1e-3}},
    ),
    "modes": lambda tmp: study(MODES, {"gamma": [0.0, 1.0, 2.0]}),
}  # fmt: skip


@needs_cfchecks
@pytest.mark.parametrize("name", SCENE_STUDIES)
def test_output_passes_cfchecks(tmp_path, name):
    output = tmp_path / "out.nc"
    hubrod_sweep.run(SCENE_STUDIES[name](tmp_path), output=output, workers=1)
    result = cfchecks(output)
    report = result.stdout + result.stderr
    assert result.returncode == 0, report
    assert "ERRORS detected: 0" in report and "WARNINGS given: 0" in report, report


def test_global_attributes_have_one_type_whatever_the_study(tmp_path):
    single = hubrod_sweep.run(study(PRESCRIBED), workers=1)
    swept = hubrod_sweep.run(study(PRESCRIBED, {"alpha": [0.1, 0.2]}), workers=1)
    assert single.attrs["Conventions"] == "CF-1.8"
    for name in ("history", "source", "references"):
        assert isinstance(single.attrs[name], str) and single.attrs[name]
    assert "Fang" in single.attrs["references"] and "2020" in single.attrs["references"]
    assert "description" not in single.tip_v.attrs and single.tip_v.attrs["comment"]
    assert "alpha" not in swept.attrs and swept.attrs["swept_inputs"] == "alpha"
    for name in set(swept.attrs) & set(single.attrs):
        assert type(swept.attrs[name]) is type(single.attrs[name]), name
