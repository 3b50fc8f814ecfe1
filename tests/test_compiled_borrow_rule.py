"""The rule every ``_borrow`` in symabs/rigorous/compiled/kernels.py must obey (review rasm,
finding M1; an AST check of the source, no numba needed).

numba frees a variable right after its last use, and that may be the ``_borrow`` call
(review rasm's borrow_escape.py: reads of freed memory, a SIGSEGV).  So in every function of
symabs/rigorous/compiled/kernels.py that calls ``_borrow``:

* each argument of ``_borrow`` is a parameter of the function (held by the caller for the
  call), a subscript or slice of one, or a tuple/name whose owner is passed to ``_keep`` as
  the function's last statement;
* a parameter is never rebound to anything but its own ``_borrow`` (``x = x.copy()`` then
  ``_borrow(x)`` would borrow a temporary);
* the function returns nothing and stores nothing in an attribute (no borrowed array leaves it).

A mutation check shows the test can fail: the same function without its ``_keep`` line.

"""

from __future__ import annotations

import ast
import inspect

from symabs.rigorous.compiled import kernels as K


def _root(node: ast.AST) -> str | None:
    """The name a subscript chain ``x[...][...]`` starts from, or the name itself."""
    while isinstance(node, ast.Subscript):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def violations(fn: ast.FunctionDef) -> list[str]:
    params = {a.arg for a in fn.args.args}
    last = fn.body[-1]
    kept = set()
    if (
        isinstance(last, ast.Expr)
        and isinstance(last.value, ast.Call)
        and getattr(last.value.func, "id", "") == "_keep"
    ):
        kept = {_root(a) for a in last.value.args}
    # names reassigned in the body no longer hold the parameter (tb, pf, X0, e0 are
    # reassigned from their own _borrow: the call's argument is read before the store)
    bad = []
    for node in ast.walk(fn):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "_borrow":
            for arg in node.args:
                r = _root(arg)
                if r is None or (r not in params and r not in kept):
                    bad.append(f"_borrow({ast.unparse(arg)}): not a parameter nor _keep-ed")
        if isinstance(node, ast.Return) and node.value is not None:
            bad.append(f"return {ast.unparse(node.value)}")
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Attribute) for t in node.targets):
            bad.append(f"attribute store {ast.unparse(node)}")
        if isinstance(node, ast.Assign) and not _is_borrow(node.value):
            for t in node.targets:
                for n in t.elts if isinstance(t, ast.Tuple) else [t]:
                    if isinstance(n, ast.Name) and n.id in params:
                        bad.append(f"parameter {n.id} rebound to {ast.unparse(node.value)}")
    return bad


def _is_borrow(v: ast.AST) -> bool:
    """``_borrow(...)`` or a tuple of them (a parameter may be rebound to its borrowed self)."""
    if isinstance(v, ast.Tuple):
        return all(_is_borrow(e) for e in v.elts)
    return isinstance(v, ast.Call) and getattr(v.func, "id", "") == "_borrow"


def _borrowers(tree: ast.Module) -> list[ast.FunctionDef]:
    return [
        f
        for f in tree.body
        if isinstance(f, ast.FunctionDef)
        and f.name != "_borrow"
        and any(
            isinstance(c, ast.Call) and getattr(c.func, "id", "") == "_borrow" for c in ast.walk(f)
        )
    ]


def test_every_borrow_in_kernels_obeys_the_rule() -> None:
    fns = _borrowers(ast.parse(inspect.getsource(K)))
    assert [f.name for f in fns] == ["_chunk"]  # today; a new borrower is checked too
    for f in fns:
        assert violations(f) == [], (f.name, violations(f))


def test_the_rule_catches_a_missing_keep() -> None:
    """Mutation: _chunk without its final ``_keep(own)`` borrows ``own[:20]`` unkept."""
    (f,) = _borrowers(ast.parse(inspect.getsource(K)))
    f.body = f.body[:-1]
    assert any("own" in v for v in violations(f))


def test_the_rule_catches_a_temporary_and_a_return() -> None:
    src = (
        "def g(a, x):\n    b = _borrow(a.copy())\n    c = _borrow(np.ones(3))\n"
        "    x = x.copy()\n    d = _borrow(x)\n    return c\n"
    )
    (f,) = _borrowers(ast.parse(src))
    assert sorted(violations(f)) == [
        "_borrow(a.copy()): not a parameter nor _keep-ed",
        "_borrow(np.ones(3)): not a parameter nor _keep-ed",
        "parameter x rebound to x.copy()",
        "return c",
    ]
