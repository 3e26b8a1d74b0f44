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
    files = sorted(KERNELS.rglob("*.py"))
    assert len(files) >= 5
    for f in files:
        for mod in imported_modules(f):
            top = mod.split(".")[0]
            ok = top in ALLOWED_TOP or mod.startswith("hubrod_sweep.kernels")
            assert ok, f"{f.name} imports {mod}"


def test_importing_kernels_loads_no_api_layer():
    code = (
        "import sys, hubrod_sweep.kernels.rk4.solve, hubrod_sweep.kernels.newmark.step;"
        "bad = [m for m in ('xarray', 'dask', 'netCDF4', 'matplotlib', 'hubrod_sweep.study.load',"
        " 'hubrod_sweep.scenes.common') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_no_import_cycles_and_every_import_points_down():
    """The layers of ``tests/import_graph.py``: study, model, scenes, methods, plan,
    tolerance, execute, output, api/cli, with kernels (and the data-only method registry)
    below all."""
    from tests import import_graph

    g = import_graph.graph()
    edges = {m: {t for t in own if t in g} for m, (own, _) in g.items()}
    assert import_graph.cycles(edges) == []
    assert import_graph.violations() == []
    # the layers are real: each of them holds modules
    layers = {import_graph.layer_of(m) for m in g}
    assert layers == set(range(len(import_graph.LAYERS)))


def _method_name_branches(path: pathlib.Path, names: set[str]) -> list[str]:
    """Places where code compares with, looks up by or keys on a method's name."""
    tree = ast.parse(path.read_text())
    hits = []

    def is_name(node) -> bool:
        if isinstance(node, ast.Constant) and node.value in names:
            return True
        elts = getattr(node, "elts", None)
        return bool(elts) and any(isinstance(e, ast.Constant) and e.value in names for e in elts)

    for node in ast.walk(tree):
        if isinstance(node, ast.Compare) and any(map(is_name, [node.left, *node.comparators])):
            hits.append(f"{path.name}:{node.lineno} compares with a method's name")
        elif isinstance(node, ast.Subscript) and is_name(node.slice):
            hits.append(f"{path.name}:{node.lineno} looks up by a method's name")
        elif isinstance(node, ast.Dict) and any(k is not None and is_name(k) for k in node.keys):
            hits.append(f"{path.name}:{node.lineno} keys a table on a method's name")
        elif isinstance(node, ast.Call) and any(map(is_name, node.args)):
            func = ast.unparse(node.func)
            if func.endswith(("get", "registry.get")):
                hits.append(f"{path.name}:{node.lineno} picks a method by name ({func})")
    return hits


def test_no_branching_on_method_names_outside_the_registry():
    from hubrod_sweep.methods import registry

    names = set(registry.names())
    root = pathlib.Path(hubrod_sweep.__file__).parent
    allowed = {root / "methods" / "registry.py", root / "study" / "vocabulary.py"}
    hits = [
        hit
        for path in sorted(root.rglob("*.py"))
        if path not in allowed
        for hit in _method_name_branches(path, names)
    ]
    assert hits == []
