"""The kernels never import the API layer, xarray, dask, netCDF4 or matplotlib."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import hubrod_sweep

KERNELS = pathlib.Path(hubrod_sweep.__file__).parent / "kernels"
ALLOWED_TOP = {"__future__", "math", "numba", "numpy"}


def imported_modules(path: pathlib.Path) -> set[str]:
    tree = ast.parse(path.read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module)
    return mods


def test_kernel_modules_import_only_numba_numpy_and_kernels():
    files = sorted(KERNELS.glob("*.py"))
    assert len(files) >= 5
    for f in files:
        for mod in imported_modules(f):
            top = mod.split(".")[0]
            ok = top in ALLOWED_TOP or mod.startswith("hubrod_sweep.kernels")
            assert ok, f"{f.name} imports {mod}"


def test_importing_kernels_loads_no_api_layer():
    code = (
        "import sys, hubrod_sweep.kernels.rk4, hubrod_sweep.kernels.newmark;"
        "bad = [m for m in ('xarray', 'dask', 'netCDF4', 'matplotlib', 'hubrod_sweep.study.load',"
        " 'hubrod_sweep.scenes.common') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
