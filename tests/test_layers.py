"""The package's import graph: no import circles, and no module importing a higher layer.

Every import of a tethersim module counts, also those inside functions (a lazy import is still a
dependency). Layers, lowest first, each a subpackage: tethersim.cores (physics and autopilot, no FMI) ->
tethersim.fmus (slave plumbing, builds, shim) -> tethersim.master -> tethersim.interop and
tethersim.analysis -> tethersim.studies (with the project's models folder) -> tethersim.cli.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fmu_src" / "tethersim"

LAYERS = [
    {"cores"},
    {"fmus"},
    {"master"},
    {"interop", "analysis"},
    {"studies"},
    {"cli"},
]


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """The tethersim modules `path` imports, anywhere in it."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "tethersim"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "tethersim":
                continue
            if node.module is None or target == package:   # from . import x, y: the submodules
                found |= {f"{target}.{a.name}" for a in node.names}
            else:
                found.add(target)
    return {m for m in found if m != name}


def graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    def resolve(m):   # a name imported from a package resolves to the package when it is no module
        while m not in modules and "." in m:
            m = m.rpartition(".")[0]
        return m
    return {m: {resolve(d) for d in imports_of(p)} - {m} for m, p in modules.items()}


def top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def layer_of(module: str) -> int | None:
    t = top(module)
    return next((i for i, names in enumerate(LAYERS) if t in names), None)


def test_the_import_graph_has_no_cycle():
    g = graph()
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for d in sorted(g.get(m, ())):
            if state.get(d) == "open":
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = "done"

    for m in sorted(g):
        if m not in state:
            visit(m)
    # a package's __init__ re-exporting its own submodules is not a circle between layers
    cycles = [c for c in cycles if len({top(m) for m in c}) > 1 or len({m for m in c}) > 2]
    assert not cycles, cycles


def test_no_module_imports_a_higher_layer():
    g = graph()
    upward = set()
    for m, deps in g.items():
        lm = layer_of(m)
        if lm is None:
            continue
        for d in deps:
            ld = layer_of(d)
            if ld is not None and ld > lm:
                upward.add((m, d))
    assert not upward, sorted(upward)


@pytest.mark.parametrize("module", sorted({module_name(p) for p in PACKAGE.rglob("*.py")}))
def test_every_module_has_a_layer(module):
    if module == "tethersim":
        return
    assert layer_of(module) is not None, f"{module}: add it to a layer of tests/test_layers.py"


def _absolute_imports(path: Path) -> set[str]:
    """The top-level names of every package `path` imports (relative imports excluded)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("path", sorted((PACKAGE / "cores").glob("*.py")), ids=lambda p: p.name)
def test_the_cores_import_no_fmi_and_nothing_of_the_package_outside_them(path):
    """The FMUs carry each core as one file, loaded under a name of its own: a core can lean on numpy and
    scipy, never on FMI, the master or another tethersim module (relative imports included)."""
    assert not _absolute_imports(path) & {"fmpy", "pythonfmu", "tethersim", "lxml"}, path.name
    assert not any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(ast.parse(path.read_text())))


def test_the_wheel_carries_every_subpackage():
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((PACKAGE.parents[1] / "pyproject.toml").read_text())
    listed = set(config["tool"]["setuptools"]["packages"])
    subpackages = {module_name(p.parent) for p in PACKAGE.rglob("__init__.py")}
    assert subpackages <= listed, sorted(subpackages - listed)


def test_each_module_imports_alone():
    """Each module imported first in a fresh interpreter: an import order that only works because some
    other module was imported before fails here."""
    modules = sorted({module_name(p) for p in PACKAGE.rglob("*.py")})
    failed, procs = [], []
    for m in modules:
        procs.append((m, subprocess.Popen([sys.executable, "-c", f"import {m}"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.PIPE, text=True)))
        if len(procs) >= 4:
            m0, p0 = procs.pop(0)
            if p0.wait(timeout=120):
                failed.append((m0, p0.stderr.read().strip().splitlines()[-1:]))
    for m0, p0 in procs:
        if p0.wait(timeout=120):
            failed.append((m0, p0.stderr.read().strip().splitlines()[-1:]))
    assert not failed, failed
