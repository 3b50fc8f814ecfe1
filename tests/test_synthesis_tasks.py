"""The synthesis objectives of ``[tasks]`` (symabs.spec.tasks) and their task automata
(symabs.synthesis.objectives): parsing, errors naming the field, the legacy goal meaning
reach-and-stay, round trips, and each automaton against the objective's definition on
random label sequences (hypothesis)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from symabs.core.errors import SpecError
from symabs.spec.tasks import ObjectiveKind, Region, SynthesisMode, parse_tasks
from symabs.synthesis.objectives import Acceptance, compile_objective

WS = ((Fraction(-10), Fraction(10)), (Fraction(-10), Fraction(10)))
IDS = ["1", "2", "3"]


def _parse(raw):
    return parse_tasks(raw, IDS, 2, WS)


def test_objectives_parse_with_named_regions_and_predicates():
    t = _parse(
        {
            "regions": {"home": {"box": [[0, 1], [0, 1]]}, "far": [[0, 0], [1, 1]]},
            "predicates": {"apart": "distance(1, 2) >= 1/10"},
            "1": {
                "reach_avoid": {"reach": "home", "avoid": ["far"]},
                "keep": ["apart"],
                "mode": "robust",
            },
            "2": {"patrol": ["home", {"center": [5, 5], "radius": 1}]},
            "3": {"ltl": "F home & G !far"},
        }
    )
    a1 = t.agents["1"]
    assert a1.objective.kind is ObjectiveKind.REACH_AVOID and a1.mode is SynthesisMode.ROBUST
    assert a1.keep[0].bound == Fraction(1, 10) and a1.keep[0].at_least
    assert a1.goal is None and a1.regions == (t.regions["home"],)
    assert t.agents["2"].objective.kind is ObjectiveKind.PATROL
    assert len(t.agents["2"].objective.targets) == 2
    assert t.agents["3"].objective.ltl == "F home & G !far"
    again = _parse(
        {
            **{k: v for k, v in t.to_json().items() if k in ("regions",)},
            **{i: a.to_json() for i, a in t.agents.items()},
            "predicates": t.to_json()["predicates"],
        }
    )
    for i in t.agents:  # the same objectives (regions given inline now)
        assert again.agents[i].objective.to_json() == t.agents[i].objective.to_json()


def test_goal_means_reach_and_stay_unless_reach_only():
    t = _parse(
        {
            "1": {
                "goal": {"center": [1, 1], "radius": 1},
                "waypoints": [{"box": [[0, 1], [0, 1]]}],
            },
            "2": {"goal": {"center": [1, 1], "radius": 1}, "reach_only": True},
        }
    )
    assert t.agents["1"].objective.kind is ObjectiveKind.REACH_AND_STAY
    assert len(t.agents["1"].objective.waypoints) == 1
    assert t.agents["2"].objective.kind is ObjectiveKind.REACH
    assert (
        _parse(t.agents["2"].to_json() and {"2": t.agents["2"].to_json()})
        .agents["2"]
        .objective.kind
        is ObjectiveKind.REACH
    )


@pytest.mark.parametrize(
    "raw, field",
    [
        ({"1": {"reach": "nowhere"}}, "tasks.1.reach"),
        ({"1": {"reach": {"box": [[0, 1], [0, 1]]}, "safe": {"box": [[0, 1], [0, 1]]}}}, "tasks.1"),
        ({"1": {"patrol": []}}, "tasks.1.patrol"),
        ({"1": {"reach_avoid": {"reach": {"box": [[0, 1], [0, 1]]}}}}, "tasks.1.reach_avoid"),
        ({"1": {"ltl": ""}}, "tasks.1.ltl"),
        ({"1": {"reach": [[0, 0]], "mode": "fast"}}, "tasks.1.mode"),
        ({"1": {"reach": [[0, 0]], "keep": ["distance(2, 3) >= 1"]}}, "tasks.1.keep[0]"),
        ({"1": {"reach": [[0, 0]], "keep": ["__import__('os') >= 1"]}}, "tasks.1.keep[0]"),
        (
            {"predicates": {"p": "distance(1, 9) >= 1"}, "1": {"reach": [[0, 0]]}},
            "tasks.predicates.p",
        ),
        ({"regions": {"1": [[0, 0]]}, "1": {"reach": [[0, 0]]}}, "tasks.regions.1"),
        ({"1": {"reach": [[0, 0]], "waypoints": [[[0, 0]]]}}, "tasks.1.waypoints"),
    ],
)
def test_bad_objectives_name_the_field(raw, field):
    with pytest.raises(SpecError) as exc:
        _parse(raw)
    assert exc.value.field == field


# -- the automata against the definitions -----------------------------------------------------
CELL = Region("r", "cells", cells=((0,),))


def _run(aut, trace):
    """The post-states after each label (bit k: proposition k)."""
    q, out = aut.initial, []
    for bits in trace:
        q = int(aut.delta[q, bits])
        out.append(q in aut.accepting)
    return out


@given(st.lists(st.integers(0, 7), min_size=1, max_size=12))
def test_patrol_automaton_counts_rounds(trace):
    from symabs.spec.tasks import Objective

    aut = compile_objective(Objective(ObjectiveKind.PATROL, "t", (CELL, CELL, CELL)), {})
    assert aut.acceptance is Acceptance.BUCHI
    # a round completes when regions 0, 1, 2 have been visited in this order since the last
    want, nxt = [], 0
    for bits in trace:
        done = False
        if bits >> nxt & 1:
            nxt += 1
            if nxt == 3:
                nxt, done = 0, True
        want.append(done)
    assert _run(aut, [b & 7 for b in trace]) == want


@given(st.lists(st.integers(0, 3), min_size=1, max_size=12))
def test_reach_avoid_and_stay_automata(trace):
    from symabs.spec.tasks import Objective

    ra = compile_objective(Objective(ObjectiveKind.REACH_AVOID, "t", (CELL,), (CELL,)), {})
    got = _run(ra, trace)
    first_t = next((k for k, b in enumerate(trace) if b & 1), None)
    first_a = next((k for k, b in enumerate(trace) if b & 2), None)
    ok = first_t is not None and (first_a is None or first_a > first_t)
    assert any(got) == ok
    stay = compile_objective(Objective(ObjectiveKind.REACH_AND_STAY, "t", (CELL,)), {})
    assert stay.acceptance is Acceptance.CO_BUCHI
    assert _run(stay, [b & 1 for b in trace]) == [bool(b & 1) for b in trace]
    safe = compile_objective(Objective(ObjectiveKind.SAFE, "t", (CELL,)), {})
    s = _run(safe, [b & 1 for b in trace])
    assert s == list(np.cumprod([bool(b & 1) for b in trace]).astype(bool))


def test_an_unknown_ltl_proposition_lists_the_names():
    band = Region("band", "box", box=((Fraction(0), Fraction(1)),))
    from symabs.spec.tasks import Objective

    with pytest.raises(SpecError) as e:
        compile_objective(
            Objective(ObjectiveKind.LTL, "tasks.1.ltl", ltl="F nowhere"), {"band": band}
        )
    assert e.value.field == "tasks.1.ltl"
    assert "'nowhere'" in e.value.problem and "['band']" in e.value.problem


def test_obstacles_may_name_regions_like_avoid():
    """Review of issue 25, finding 7: ``obstacles = ["wall"]`` names a region of
    [tasks.regions] (shared and per agent), the same region as inline; a named list of
    cells is refused as inline cells are (obstacles are boxes or balls), naming the field."""
    box = {"box": [[-1, 1], [-3, 3]]}
    regions = {"wall": box, "spots": {"cells": [[0, 0]]}, "home": {"box": [[5, 6], [5, 6]]}}
    named = _parse(
        {"regions": regions, "obstacles": ["wall"], "1": {"reach": "home", "obstacles": ["wall"]}}
    )
    inline = _parse(
        {"obstacles": [box], "1": {"reach": {"box": [[5, 6], [5, 6]]}, "obstacles": [box]}}
    )
    got = [r.box for r in named.obstacles_for("1")]
    assert got == [r.box for r in inline.obstacles_for("1")] and len(got) == 2
    with pytest.raises(SpecError) as e:
        _parse({"regions": regions, "1": {"reach": "home", "obstacles": ["nowhere"]}})
    assert e.value.field == "tasks.1.obstacles[0]" and "unknown region" in str(e.value)
    with pytest.raises(SpecError) as e:
        _parse({"regions": regions, "obstacles": ["spots"], "1": {"reach": "home"}})
    assert e.value.field == "tasks.obstacles[0]" and "list of cells" in str(e.value)
