"""The style limits of the brief: every module of ``symabs/`` has at most 700 lines and every
function (methods and nested functions included, measured on the AST from its ``def`` line to
its last line) at most 80 (the guide is "modules under about 700 lines, functions under about
60"; 80 is the hard ceiling a review enforces).

What is over a limit today is listed below with its reason and the size it has now: an
allow-listed module or function may shrink (its owner is splitting it) but never grow past
that size, so that the list can only get shorter (an entry whose module or function is gone
allows nothing and may be deleted; a mistyped entry allows nothing either, so the place it
meant fails below).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "symabs"
MODULE_LINES = 700
FUNCTION_LINES = 80

#: Modules over MODULE_LINES: path -> (the most lines allowed, why it is over the limit).
MODULE_ALLOWED: dict[str, tuple[int, str]] = {
    # split right now by the engineer who owns the compiled kernels
    # grown 771 -> 831 by the event location of issue 27 item 1 (_rk4_node, _branches,
    # _locate, _event_end in the driver): numba's cache invalidates a compiled function
    # only when its own file changes, and the driver's inlined helpers must be compiled with
    # the driver (the straight-line tapes compile this file's source text again), so they
    # cannot move to another module; the numpy side went to rigorous/hermite.py and
    # rigorous/events.py (integrate.py: 743 -> 600 lines, off this list)
    # grown 832 -> 873 by issue 27 item 1 (the trial step's reference counts, libm calls and
    # NaN tests: _borrow, _keep, _merged, _work, _hull4): _borrow is an intrinsic whose code
    # numba writes into each caller, and _keep, _merged, _work (called by _chunk) and _hull4
    # (by _imul and _idiv) change with the driver, so they must be in its file (numba
    # invalidates a cached function only when its own file changes); 875: _borrow's rule
    # in its docstring (review rasm)
    "symabs/rigorous/compiled/kernels.py": (875, "the numba driver must stay in one file"),
}

#: Functions over FUNCTION_LINES: "path:qualified name" -> (the most lines allowed, why).
FUNCTION_ALLOWED: dict[str, tuple[int, str]] = {
    # in rigorous/integrate.py, which its owner is splitting now (MODULE_ALLOWED)
    "symabs/rigorous/integrate.py:validated_rk4": (89, "its docstring documents every argument"),
}


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def function_lengths(source: str) -> dict[str, int]:
    """Lines of every function of ``source`` by qualified name (``Class.method``,
    ``outer.inner``), from its ``def`` line to its last line."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                assert child.end_lineno is not None
                out[name] = max(out.get(name, 0), child.end_lineno - child.lineno + 1)
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return out


MODULES = sorted(PKG.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_module_lines(path: Path) -> None:
    lines = len(path.read_text(encoding="utf-8").splitlines())
    limit, why = MODULE_ALLOWED.get(_rel(path), (MODULE_LINES, ""))
    assert lines <= limit, f"{_rel(path)} has {lines} lines, over {limit}" + (
        f" (allow-listed: {why}; it may only shrink)" if why else ": split it by object"
    )


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_function_lines(path: Path) -> None:
    bad = []
    for name, n in function_lengths(path.read_text(encoding="utf-8")).items():
        limit, why = FUNCTION_ALLOWED.get(f"{_rel(path)}:{name}", (FUNCTION_LINES, ""))
        if n > limit:
            bad.append(f"{name}: {n} lines, over {limit}" + (f" ({why})" if why else ""))
    assert not bad, f"{_rel(path)}: {bad}"


def test_the_measure_sees_long_functions() -> None:
    """The checker itself: a method, a nested function and a long function are measured
    from their ``def`` line to their last line."""
    body = "\n".join(f"    x{k} = {k}" for k in range(FUNCTION_LINES))
    source = (
        f"def long():\n{body}\n\n"
        "class A:\n    def m(self):\n        def inner():\n            return 1\n"
        "        return inner\n"
    )
    got = function_lengths(source)
    assert got == {"long": FUNCTION_LINES + 1, "A.m": 4, "A.m.inner": 2}
    assert got["long"] > FUNCTION_LINES
