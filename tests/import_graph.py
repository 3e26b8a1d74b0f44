"""The package's import graph, its layers, and what breaks them.

    python tests/import_graph.py        # every module's imports of the package, by layer,
                                        # then any cycle and any import that points up

Layers, lowest first: a module may import only from its own layer or lower ones.
``kernels`` (numba, numpy and math only), ``version``, ``numba_cache`` and ``columns`` (case
inputs as arrays, numpy only) lie below all;
``methods/registry.py`` holds data only (it imports nothing of the package), so it sits
there too and the study vocabulary may name the methods from it.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = "hubrod_sweep"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

# Layers from the bottom up, by module prefix (the most specific prefix wins).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("kernels", "version", "numba_cache", "columns", "methods.registry", "methods"),
    ("study",),
    ("model",),
    ("scenes",),
    ("methods.",),
    ("plan",),
    ("tolerance",),
    ("execute",),
    ("output",),
    ("analysis",),
    ("api", "cli", "__init__", "__main__"),
)
# What the kernels may import besides themselves.
KERNEL_IMPORTS = {"numba", "numpy", "math"}


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> int:
    """Index in LAYERS of ``module`` (dotted, without the package prefix)."""
    best, best_len = -1, -1
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            hit = module == p or module.startswith(p if p.endswith(".") else p + ".")
            if p == "methods" and module != "methods":
                hit = False  # (only the package's __init__: its modules are "methods.")
            if hit and len(p) > best_len:
                best, best_len = i, len(p)
    if best < 0:
        raise ValueError(f"{module} is in no layer")
    return best


def imports_of(path: Path) -> tuple[set[str], set[str]]:
    """(modules of the package, other top-level modules) that ``path`` imports."""
    tree = ast.parse(path.read_text())
    typing_only = {
        id(n)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        for stmt in block.body
        for n in ast.walk(stmt)
    }
    own, other = set(), set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue  # (annotations only: not run)
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
            if node.module == PACKAGE:
                names = [f"{PACKAGE}.{a.name}" for a in node.names]
            elif node.module.startswith(PACKAGE + "."):
                # "from hubrod_sweep.x import y" names module x.y where y is a module
                names = []
                for a in node.names:
                    sub = ROOT.joinpath(*node.module.split(".")[1:], a.name)
                    if sub.with_suffix(".py").exists() or (sub / "__init__.py").exists():
                        names.append(f"{node.module}.{a.name}")
                    elif node.module not in names:
                        names.append(node.module)
        else:
            continue
        for name in names:
            if name == PACKAGE:
                own.add("__init__")
            elif name.startswith(PACKAGE + "."):
                own.add(name[len(PACKAGE) + 1 :])
            else:
                other.add(name.split(".")[0])
    return own, other


def graph() -> dict[str, tuple[set[str], set[str]]]:
    """Module -> (its imports of the package, its other imports)."""
    return {module_name(p): imports_of(p) for p in sorted(ROOT.rglob("*.py"))}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle's modules (strongly connected components of more than one module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def violations() -> list[str]:
    """Every import that points up a layer, and every kernel import outside its list."""
    g = graph()
    known = set(g)
    bad = []
    for mod, (own, other) in g.items():
        for target in own:
            if target not in known:
                continue
            if layer_of(target) > layer_of(mod):
                bad.append(
                    f"{mod} (layer {layer_of(mod)}) imports {target} (layer {layer_of(target)})"
                )
        if mod.startswith("kernels"):
            stray = other - KERNEL_IMPORTS - {"__future__"}
            if stray:
                bad.append(
                    f"{mod} imports {sorted(stray)} (kernels import only numba, numpy, math)"
                )
            if any(not t.startswith("kernels") for t in own):
                bad.append(f"{mod} imports {sorted(own)} (kernels import only kernels)")
        if mod == "methods.registry" and own:
            bad.append(f"methods.registry imports {sorted(own)} (records only)")
    return bad


def main() -> int:
    g = graph()
    for mod in sorted(g, key=lambda m: (layer_of(m), m)):
        own = sorted(t for t in g[mod][0] if t in g)
        print(f"[{layer_of(mod)}] {mod}: {', '.join(own) or '-'}")
    found = cycles({m: {t for t in own if t in g} for m, (own, _) in g.items()})
    bad = violations()
    print(f"{len(found)} cycles" + "".join(f"\n  {' <-> '.join(c)}" for c in found))
    print(f"{len(bad)} imports against the layers" + "".join(f"\n  {b}" for b in bad))
    return 1 if found or bad else 0


if __name__ == "__main__":
    sys.exit(main())
