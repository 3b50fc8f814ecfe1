"""The package's layers: the folder tree is the layer table, imports flow one way, down.

Every subpackage of ``symabs`` has a layer (``PACKAGES``); two rules hold for every import (at
module level or inside a function) of every module:

1. a module imports from its own package or from a package of a lower layer;
2. a private name (``_x``) is imported only inside its own package.

Module imports inside one package are acyclic, subpackage ``__init__`` files are empty (a
docstring), and ``import symabs.engine.transys`` (what ``symabs post`` loads) loads neither z3
nor sympy.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "symabs"

#: The layer of each subpackage (a top-level module is its own package).
PACKAGES: dict[str, int] = {
    "core": 0,  # errors, verdicts, exact numbers, scheduling
    "spec": 1,  # the spec file: dataclasses, parser, expressions, templates, networks, tasks
    "rigorous": 2,  # interval arithmetic, enclosures, the calculus, the integrator; compiled/
    "model": 3,  # Sections 2-3: neighbour sets, classes, dynamics, cells, trajectories
    "theory": 4,  # Sections 4-5, Appendix: t*, t_bar, H_m, dt/d_max, zeta, the design
    "certify": 5,  # obligations, premises, z3, falsifier, workspace, verify
    "engine": 6,  # pattern tables, transition systems, stores
    "synthesis": 7,  # objectives, robust games, fixed points, cooperative plans, controllers
    "apps": 8,  # closed loop, reach, main job, planner, study, export
    "plot": 9,  # drawing only here: a module per figure kind (plot/__init__ re-exports them)
    "cli": 10,  # the command line
    "__init__": 11,  # the lazy re-export table
    "__main__": 11,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _package(module: str) -> str:
    """symabs.engine.transys -> engine; symabs.plot -> plot; symabs -> __init__."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_pkg:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(path: Path) -> list[tuple[str, str]]:
    """(target module, imported name or '') of every symabs import of a module."""
    module, is_pkg = _module_name(path), path.name == "__init__.py"
    out: list[tuple[str, str]] = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(module, is_pkg, node)
            if target == "symabs" or target.startswith("symabs."):
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    # `from . import x` imports a module when x is one
                    is_mod = (PKG.parent / (sub.replace(".", "/") + ".py")).exists() or (
                        PKG.parent / sub.replace(".", "/")
                    ).is_dir()
                    out.append((sub, "") if is_mod else (target, a.name))
        elif isinstance(node, ast.Import):
            out.extend((a.name, "") for a in node.names if a.name.startswith("symabs"))
    return out


FILES = sorted(PKG.rglob("*.py"))
MODULES = {_module_name(p): p for p in FILES}


def test_the_folder_tree_is_the_layer_table():
    tops = {p.name.removesuffix(".py") for p in PKG.iterdir() if p.suffix == ".py" or p.is_dir()}
    tops.discard("__pycache__")
    assert tops <= set(PACKAGES), f"packages without a layer: {sorted(tops - set(PACKAGES))}"
    assert len(set(PACKAGES.values())) == len(PACKAGES) - 1  # one layer each (__main__ = __init__)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_flow_down(module):
    if module == "symabs":
        return  # the lazy re-export table names everything on purpose
    mine = _package(module)
    bad = []
    for target, _ in _imports(MODULES[module]):
        theirs = _package(target)
        if theirs != mine and PACKAGES[theirs] >= PACKAGES[mine]:
            bad.append(target)
    assert not bad, f"{module} ({mine}, layer {PACKAGES[mine]}) imports upward: {bad}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_private_names_stay_inside_their_package(module):
    mine = _package(module)
    bad = [
        f"{target}.{name}"
        for target, name in _imports(MODULES[module])
        if name.startswith("_") and _package(target) != mine
    ]
    bad += [
        t
        for t, name in _imports(MODULES[module])
        if not name and t.rsplit(".", 1)[-1].startswith("_") and _package(t) != mine
    ]
    assert not bad, f"{module} imports private names of another package: {bad}"


#: Subpackages whose ``__init__`` is their public face: ``symabs.plot`` (drawing only there,
#: one import path: ``from symabs.plot import plan_figure``) re-exports its figure modules; it
#: is the top of the library (only the CLI and ``symabs`` import it) and loads nothing the
#: single ``plot.py`` it replaced did not.
REEXPORTING_INITS = {PKG / "plot" / "__init__.py"}


def test_subpackage_inits_are_empty():
    for p in PKG.rglob("__init__.py"):
        if p.parent == PKG or p in REEXPORTING_INITS:
            continue
        body = ast.parse(p.read_text()).body
        assert len(body) <= 1 and all(
            isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body
        ), f"{p} must hold only a docstring (imports there would load what a command does not use)"


def test_no_import_cycles_within_a_package():
    graph = {
        m: {t for t, _ in _imports(p) if t in MODULES and _package(t) == _package(m)}
        for m, p in MODULES.items()
        if m != "symabs"
    }
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for x in graph.get(m, ()):
            if state.get(x) == 1:
                raise AssertionError(f"import cycle: {' -> '.join([*stack, m, x])}")
            if x not in state:
                visit(x, [*stack, m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])


def test_the_rule_sees_a_violation(tmp_path):
    """The checker itself: an upward import and a crossing private name are found."""
    fake = tmp_path / "symabs" / "core"
    fake.mkdir(parents=True)
    f = fake / "x.py"
    f.write_text("from ..engine.transys import _private\nfrom ..apps import reach\n")
    global PKG
    saved = PKG
    PKG = tmp_path / "symabs"
    try:
        found = _imports(f)
    finally:
        PKG = saved
    assert ("symabs.engine.transys", "_private") in found
    assert any(t.startswith("symabs.apps") for t, _ in found)


def test_the_engine_does_not_load_z3_or_sympy():
    code = "import symabs.engine.transys, sys; print('z3' in sys.modules, 'sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr
