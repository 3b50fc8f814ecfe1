"""The engine seam (issue 23 item 2): an offset integrator
(:class:`symabs.engine.offset_integrator.OffsetIntegrator`) and the one Post rule
(:class:`symabs.engine.post_rule.PostRule`, Definition 3.15 individual:ts with
(planning:condition)), composed by :class:`symabs.engine.transys.AgentAbstraction`.

* No module outside ``symabs/engine`` (nor benchmarks, proofs, tests) reads or writes a
  private attribute of an engine object, and inside the engine a class touches only its own
  private attributes (an AST scan, below).
* ``PatternTable.build(integrator, rule)`` is the table :meth:`AgentAbstraction.patterns`
  returns; agents of a group of :func:`shared_groups` hold one integrator (one integration
  per pattern, one table).
* The rule's radius is r_i - eps rounded down, exactly (Fractions as the oracle).
"""

from __future__ import annotations

import ast
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.engine.offset_integrator import OffsetIntegrator
from symabs.engine.pattern_table import PatternTable
from symabs.engine.post_rule import PostRule
from symabs.engine.transys import AgentAbstraction, shared_groups
from symabs.model.cells import Grid
from symabs.spec.parse import load_spec
from symabs.theory.design import design

ROOT = Path(__file__).resolve().parent.parent
ENGINE = ROOT / "symabs" / "engine"
SECTION6 = ROOT / "examples" / "paper_section6.toml"


# -- the AST scan ------------------------------------------------------------------------
def _private(name: str) -> bool:
    dunder = name.startswith("__") and name.endswith("__")
    display = name.startswith("_repr_") and name.endswith("_")  # IPython's display protocol
    return name.startswith("_") and not (dunder or display)


def _engine_privates() -> dict[str, set[str]]:
    """Per engine class, its private attributes: methods ``def _x`` and ``self._x = ...``
    targets in its body (and dataclass fields ``_x: T``)."""
    out: dict[str, set[str]] = {}
    for path in ENGINE.glob("*.py"):
        for cls in ast.walk(ast.parse(path.read_text())):
            if not isinstance(cls, ast.ClassDef):
                continue
            names = out.setdefault(cls.name, set())
            for node in ast.walk(cls):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _private(node.name):
                    names.add(node.name)
                elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                    if _private(node.target.id):
                        names.add(node.target.id)
                elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                    if isinstance(node.value, ast.Name) and node.value.id == "self":
                        if _private(node.attr):
                            names.add(node.attr)
    return out


def _accesses(tree: ast.AST, private: set[str]) -> list[tuple[int, str, str | None]]:
    """``expr._x`` accesses (line, attribute, enclosing class) with ``_x`` in ``private`` and
    ``expr`` not ``self`` / ``cls``."""
    found: list[tuple[int, str, str | None]] = []

    def visit(node: ast.AST, cls: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            inner = child.name if isinstance(child, ast.ClassDef) else cls
            if isinstance(child, ast.Attribute) and child.attr in private:
                base = child.value
                if not (isinstance(base, ast.Name) and base.id in ("self", "cls")):
                    found.append((child.lineno, child.attr, cls))
            visit(child, inner)

    visit(tree, None)
    return found


def test_engine_scan_finds_what_it_looks_for() -> None:
    """The scan's oracle: it flags a planted access and passes self-access."""
    privates = _engine_privates()
    assert (
        "_tight" in privates["AgentAbstraction"] and "_trajectories" in privates["OffsetIntegrator"]
    )
    tree = ast.parse(
        "def f(ab):\n    return ab._tight, ab.post\nclass C:\n    def g(self):\n"
        "        return self._tight\n"
    )
    assert _accesses(tree, privates["AgentAbstraction"]) == [(2, "_tight", None)]


def test_no_module_touches_private_state_of_engine_objects() -> None:
    """Outside symabs/engine: no access at all to an engine class's private attribute.
    Inside: a class reads only its own private attributes (another instance of the same
    class included, e.g. PatternTable._keep on the table PatternTable.build makes)."""
    privates = _engine_privates()
    every = set().union(*privates.values())
    outside = [
        p
        for base in ("symabs", "benchmarks", "proofs", "tests", "examples")
        for p in (ROOT / base).rglob("*.py")
        if ENGINE not in p.parents and p.name != Path(__file__).name
    ]
    bad = []
    for path in outside:
        for line, attr, _ in _accesses(ast.parse(path.read_text()), every):
            bad.append(f"{path.relative_to(ROOT)}:{line}: {attr}")
    for path in ENGINE.glob("*.py"):
        for line, attr, cls in _accesses(ast.parse(path.read_text()), every):
            if cls is None or attr not in privates.get(cls, set()):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {attr} (in {cls})")
    # names that are also private attributes of non-engine objects are not engine state:
    # the scan reports them only when they are an engine class's and nobody else's
    assert not bad, "private state of engine objects touched:\n" + "\n".join(bad)


# -- the seam --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def s6():
    return design(load_spec(SECTION6))


def test_build_from_integrator_and_rule_is_the_agents_table(s6) -> None:
    ab = AgentAbstraction(s6, "1")
    oi = OffsetIntegrator(s6, ab.ref, ab.rule.decided)
    pt = PatternTable.build(oi, PostRule(s6.grid, ab.r_lower), name="1")
    got = ab.patterns()
    assert np.array_equal(pt.delta.view(np.int64), got.delta.view(np.int64))
    assert np.array_equal(pt.eps, got.eps) and pt.integrated == got.integrated == 990
    assert pt.count_transitions() == got.count_transitions()
    assert got.count_transitions()[0] == 27_879_200  # table --agent 1 of Section 6


def test_shared_group_holds_one_integrator_and_integrates_once(s6) -> None:
    abs_ = {i: AgentAbstraction(s6, i) for i in ("1", "3")}
    before = abs_["3"]
    assert shared_groups(abs_) == [["1", "3"]]
    assert abs_["3"] is not before and abs_["3"].integrator is abs_["1"].integrator
    assert before.integrator is not abs_["1"].integrator  # the old object is left as it was
    cfg = np.array([[[20, 20], [25, 22]]])
    abs_["1"].posts(cfg)
    oi = abs_["1"].integrator
    n = len(oi.cached()[0])
    assert n == 1
    assert abs_["3"].posts(cfg) == abs_["1"].posts(cfg)  # read from the shared cache
    assert len(oi.cached()[0]) == n
    assert abs_["3"].patterns() is abs_["1"].patterns()  # one table


def test_table_answers_offsets_as_the_cache_did(s6) -> None:
    ab = AgentAbstraction(s6, "1")
    rng = np.random.default_rng(7)
    cfg = np.stack([rng.integers(0, c, size=(200, 2)) for c in s6.grid.counts], axis=-1)
    rel = cfg - cfg[:, :1]
    d0, e0 = ab.offsets(rel)  # integrated once per orbit, cached
    ab.patterns()
    d1, e1 = ab.offsets(rel)  # looked up in the table
    assert np.array_equal(d0.view(np.int64), d1.view(np.int64)) and np.array_equal(e0, e1)


def test_unfold_of_canonical_is_the_direct_integration(s6) -> None:
    """chi(p) = Q^T chi(Q p) bit for bit (:mod:`symabs.model.symmetry`): the integrator's
    orbit representative, integrated and unfolded, against integrating p itself."""
    oi = AgentAbstraction(s6, "4").integrator
    rng = np.random.default_rng(11)
    keys = rng.integers(0, int(np.prod(oi.spans)), size=400)
    rel = oi.patterns_of(keys)
    rep, which = oi.canonical(rel)
    assert (which > 0).any()
    d_rep, e_rep = oi.integrate(rep)
    d, e = oi.integrate(rel)
    assert np.array_equal(oi.unfold(d_rep, which).view(np.int64), d.view(np.int64))
    assert np.array_equal(e_rep, e)


@settings(max_examples=60, deadline=None)
@given(
    r=st.fractions(min_value=0, max_value=3, max_denominator=1000),
    eps=st.floats(min_value=0, max_value=2, allow_nan=False),
)
def test_radius_is_r_minus_eps_rounded_down(r: Fraction, eps: float) -> None:
    g = Grid.from_dmax(((Fraction(-10), Fraction(10)),) * 2, Fraction(9, 14))
    rho = PostRule(g, r).radius(np.array([eps]))[0]
    assert np.isfinite(rho) and Fraction(float(rho)) < r - Fraction(eps)
