"""Propositions of an ``ltl`` task evaluated with their polarity (docs/synthesis.md
"Objectives"; Definition 3.15 individual:ts labels cells, not points): a positive region
means "the cell lies inside R", a negated one "the cell meets R" (``R.meets``), a positive
distance predicate "every pair of points satisfies it", a negated one "some pair does".
Soundness is tested against an independent LTLf evaluator written here, on points drawn in
the cells of random runs: a run of cells the task automaton accepts satisfies the formula at
those points.  The 1-D example with a region narrower than a cell: ``G !bad`` excludes the
cell that meets it (before the fix, ``!bad`` was "not entirely inside": proved)."""

from __future__ import annotations

from fractions import Fraction as F
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.model.cells import Grid
from symabs.spec.tasks import Distance, Objective, ObjectiveKind, Region, parse_tasks
from symabs.synthesis.objectives import compile_objective
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


# -- an independent LTLf evaluator (finite-trace semantics) --------------------------------
def _holds(f, trace, i):
    """f a tuple tree: ("p", name) | ("!", f) | ("&", f, g) | ("|", f, g) | ("X", f) |
    ("F", f) | ("G", f) | ("U", f, g) | ("->", f, g) | ("<->", f, g); trace: sets."""
    op = f[0]
    if op == "p":
        return f[1] in trace[i]
    if op == "!":
        return not _holds(f[1], trace, i)
    if op == "&":
        return _holds(f[1], trace, i) and _holds(f[2], trace, i)
    if op == "|":
        return _holds(f[1], trace, i) or _holds(f[2], trace, i)
    if op == "->":
        return not _holds(f[1], trace, i) or _holds(f[2], trace, i)
    if op == "<->":
        return _holds(f[1], trace, i) == _holds(f[2], trace, i)
    if op == "X":
        return i + 1 < len(trace) and _holds(f[1], trace, i + 1)
    if op == "F":
        return any(_holds(f[1], trace, j) for j in range(i, len(trace)))
    if op == "G":
        return all(_holds(f[1], trace, j) for j in range(i, len(trace)))
    # until
    return any(
        _holds(f[2], trace, j) and all(_holds(f[1], trace, k) for k in range(i, j))
        for j in range(i, len(trace))
    )


def _text(f):
    op = f[0]
    if op == "p":
        return f[1]
    if len(f) == 2:
        return f"{op}({_text(f[1])})" if op == "!" else f"{op} ({_text(f[1])})"
    return f"({_text(f[1])} {op} {_text(f[2])})"


def formulas(names):
    leaf = st.sampled_from(names).map(lambda n: ("p", n))
    return st.recursive(
        leaf,
        lambda sub: st.one_of(
            st.tuples(st.sampled_from(["!", "X", "F", "G"]), sub),
            st.tuples(st.sampled_from(["&", "|", "U", "->", "<->"]), sub, sub),
        ),
        max_leaves=5,
    )


GRID = Grid((F(0),), (F(8),), (8,))  # cells [k, k + 1]
REGIONS = {
    "a": Region("a", "box", box=((F(1, 2), F(3)),)),  # meets cells 0..2, inside 1, 2
    "b": Region("b", "box", box=((F(5), F(5, 2) * 3),)),  # meets 5..7 (7.5), inside 5, 6
}


@settings(max_examples=300, deadline=None)
@given(
    formulas(["a", "b"]),
    st.lists(st.integers(0, 7), min_size=1, max_size=6),
    st.lists(st.integers(0, 4), min_size=6, max_size=6),
)
def test_an_accepted_run_of_cells_satisfies_the_formula_at_its_points(f, cells, where):
    aut = compile_objective(Objective(ObjectiveKind.LTL, "tasks.1.ltl", ltl=_text(f)), REGIONS)
    masks = {(p.name): p.source.mask(GRID, "meets" if p.meets else "inside") for p in aut.sources}
    q = aut.initial
    for c in cells:
        q = aut.step(q, {n for n, m in masks.items() if m[c]})
    if q not in aut.accepting:
        return
    points = [c + F(x, 4) for c, x in zip(cells, where, strict=False)]  # in the closed cell
    trace = [{n for n, r in REGIONS.items() if r.box[0][0] <= x <= r.box[0][1]} for x in points]
    assert _holds(f, trace, 0), (_text(f), cells, points)


def test_negated_regions_and_predicates_get_the_meets_reading():
    d = Distance("tasks.predicates.near", "1", "2", False, F(1))
    aut = compile_objective(
        Objective(ObjectiveKind.LTL, "t", ltl="F a & G !b & G !near"), {**REGIONS, "near": d}
    )
    by = {p.name: p for p in aut.sources}
    assert not by["a"].meets and by["b.meets"].meets and by["near.meets"].meets
    assert "b" not in by and "near" not in by
    # some pair of points of cells 3 apart (h = 1/2) is within 1: the least distance is 1
    h = (F(1, 2),)
    assert d.holds([3], h, some=True) and not d.holds([3], h)
    assert not d.holds([4], h, some=True)  # least distance 3/2 > 1


def test_a_region_narrower_than_a_cell_is_avoided(tmp_path):
    text = (EX / "synthesis_1d_unreachable.toml").read_text()
    path = tmp_path / "narrow.toml"
    path.write_text(text.replace("workspace = [[0, 20]]", "workspace = [[0, 40]]"))
    spec, _ = load_plan_spec(path)
    cert = verify(spec, falsify=False)
    regions = {"goal": {"box": [[12, 13]]}, "bad": {"box": [[11, "11.1"]]}}

    def run(raw):
        t = parse_tasks(
            {"regions": regions, "1": {**raw, "mode": "robust"}},
            list(spec.agents),
            1,
            spec.system.workspace,
        )
        return synthesize(cert, t).agents["1"]

    ra = run({"reach_avoid": {"reach": "goal", "avoid": ["bad"]}})
    assert ra.status is Status.REFUTED  # the drift crosses the cell meeting bad
    ltl = run({"ltl": "!bad U goal"})  # co-safe: the reach-avoid task
    assert ltl.acceptance == "reach" and ltl.status is Status.REFUTED, ltl.reason
    assert run({"ltl": "F goal & G !bad"}).status is Status.REFUTED


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
@settings(max_examples=200, deadline=None)
@given(
    st.booleans(),
    st.fractions(F(0), F(4)).map(lambda x: x.limit_denominator(8)),
    st.integers(-4, 4),
    st.integers(-4, 4),
)
def test_distance_readings_against_points(at_least, bound, k0, k1):
    """Cells [k h, (k + 1) h] (h = 1/2) at offsets (k0, k1) in 2-D: the positive reading
    holds only when every pair of points (a grid of 1/8) satisfies the predicate, and the
    negated one (``not some``) only when no pair does."""
    h = (F(1, 2), F(1, 2))
    d = Distance("p", "1", "2", at_least, bound)
    pts = [F(j, 8) for j in range(5)]  # the closed cell [0, 1/2] on a grid

    def sat(p, q):
        d2 = sum((b - a) ** 2 for a, b in zip(p, q, strict=True))
        return d2 >= bound**2 if at_least else d2 <= bound**2

    a_pts = [(x, y) for x in pts for y in pts]
    b_pts = [(x + k0 * h[0], y + k1 * h[1]) for x, y in a_pts]
    pairs = [sat(p, q) for p in a_pts for q in b_pts]
    if d.holds([k0, k1], h):
        assert all(pairs)
    if not d.holds([k0, k1], h, some=True):
        assert not any(pairs)
    assert d.holds([k0, k1], h) <= d.holds([k0, k1], h, some=True)  # every pair => some pair
