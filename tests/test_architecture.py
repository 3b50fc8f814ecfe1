"""The package's layers: imports flow one way, down (docs/architecture.md).

Every module of ``symabs`` is assigned a layer; an import (module level or inside a
function) of a module in a higher layer fails this test, as does a module that is not in the
table.  ``import symabs.transys`` (what ``symabs post`` loads) must not load z3 or sympy.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "symabs"

LAYERS: dict[str, int] = {
    # 0 numbers, verdicts, errors
    "errors": 0,
    "status": 0,
    "exact": 0,
    "upper_bounds": 0,
    "scheduling": 0,
    # 1 input
    "expressions": 1,
    "symmetry": 1,
    "rational_intervals": 1,
    "calculus": 1,
    "tasks": 1,
    "spec": 1,
    "templates": 1,
    "network_section": 1,
    # 2 objects of Sections 2-3: graphs, cells, dynamics, the integrator, reference IVPs
    "neighbors": 2,
    "agent_classes": 2,
    "cells": 2,
    "dynamics": 2,
    "interval_arithmetic": 2,
    "interval_eval": 2,
    "integrate": 2,
    "compiled_rk4": 2,
    "compiled_kernels": 2,
    "compiled_tapes": 2,
    "compiled_orbits": 2,
    "compiled_cells": 2,
    "lattice": 2,
    "intervals": 2,
    "trajectories": 2,
    # 3 constants of Sections 4-5
    "roots": 3,
    "bounds": 3,
    "formulas": 3,
    "derivations": 3,
    "planning": 3,
    "control_bound": 3,
    # 4 the derived design
    "design": 4,
    # 5 certification
    "obligations": 5,
    "premises": 5,
    "consistency": 5,
    "proofs_support": 5,
    "falsify": 5,
    "workspace": 5,
    "certificates": 5,
    # 6 the engine
    "pattern_table": 6,
    "transys": 6,
    "store": 6,
    # 7 use
    "control": 7,
    "report": 7,
    "reach": 7,
    "plan": 7,
    "export": 7,
    "study": 7,
    "generate": 7,
    # 8 faces
    "plot": 8,
    "_output": 8,
    "commands": 8,
    "run_commands": 8,
    "plan_commands": 8,
    "network_commands": 8,
    "cli": 8,
    "__init__": 8,
    "__main__": 8,
}


def _imports(path: Path) -> set[str]:
    """symabs modules imported by a module, at any depth of its code."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                if node.module:
                    out.add(node.module.split(".")[0])
                else:
                    out.update(a.name for a in node.names)
            elif node.module and node.module.startswith("symabs."):
                out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("symabs."):
                    out.add(a.name.split(".")[1])
    return out


MODULES = sorted(p.stem for p in PKG.glob("*.py"))


def test_every_module_has_a_layer():
    missing = [m for m in MODULES if m not in LAYERS]
    assert not missing, f"modules without a layer in tests/test_architecture.py: {missing}"


@pytest.mark.parametrize("module", MODULES)
def test_imports_flow_down(module):
    if module == "__init__":
        return  # the lazy re-export table names everything on purpose
    mine = LAYERS[module]
    up = {m: LAYERS.get(m) for m in _imports(PKG / f"{module}.py")}
    bad = {m: lay for m, lay in up.items() if lay is None or lay > mine}
    assert not bad, f"symabs/{module}.py (layer {mine}) imports higher layers: {bad}"


def test_no_import_cycles_within_a_layer():
    graph = {m: {x for x in _imports(PKG / f"{m}.py") if x in LAYERS} for m in MODULES}
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for x in graph.get(m, ()):
            if state.get(x) == 1:
                raise AssertionError(f"import cycle: {' -> '.join([*stack, m, x])}")
            if x not in state:
                visit(x, [*stack, m])
        state[m] = 2

    for m in MODULES:
        if m not in state and m != "__init__":
            visit(m, [])


def test_the_engine_does_not_load_z3_or_sympy():
    code = "import symabs.transys, sys; print('z3' in sys.modules, 'sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"], out.stdout + out.stderr
