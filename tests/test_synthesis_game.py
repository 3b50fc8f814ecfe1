"""Agent i's robust game (symabs.synthesis.game): the envelope obligations checked
exhaustively against the engine's Post (every successor offset of every offset pattern of a
controlled agent lies in its stencil), the exact stencils against brute force over a fine
sample of the cell, and the monotonicity of the winning domain in the envelope."""

from __future__ import annotations

import itertools
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.apps.planner import load_plan_spec
from symabs.engine.transys import AgentAbstraction
from symabs.synthesis.envelopes import (
    abstraction_envelope,
    ball_stencil,
    prescribed_stencil,
    speed_stencil,
)
from symabs.synthesis.fixed_points import solve
from symabs.synthesis.game import own_successor_offsets
from symabs.synthesis.problem import robust_game
from symabs.theory.design import design

EX = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize(
    "name, agent",
    [("section6_synthesis", "1"), ("section6_synthesis", "3"), ("synthesis_1d_safe", "1")],
)
def test_every_post_lies_in_the_envelope(name, agent):
    """synthesis.envelope.i.j: Post_j(l_j; .) is inside l_j + E_j for every pattern."""
    spec, _ = load_plan_spec(EX / f"{name}.toml")
    D = design(spec)
    ab = AgentAbstraction(D, agent)
    off, cnt = own_successor_offsets(ab)
    env = {tuple(o) for o in abstraction_envelope(D, agent, "owner").offsets.tolist()}
    assert (0,) * D.grid.dimension in env
    live = np.arange(off.shape[1])[None, :] < cnt[:, None]
    used = {tuple(o) for o in off[live].tolist()}
    assert used and used <= env, sorted(used - env)[:5]


def _brute(h, keep, reach=6, n=1):
    return sorted(o for o in itertools.product(range(-reach, reach + 1), repeat=n) if keep(o))


@settings(max_examples=60, deadline=None)
@given(st.fractions(F(1, 4), F(2)), st.fractions(F(0), F(5)), st.fractions(F(-3), F(3)))
def test_stencils_against_definitions(h, R, s):
    """1-D: ball (cell [o h - h/2, o h + h/2] meets [-R, R]), prescribed (a point of
    [0, h) moved by s lies in [o h, (o + 1) h) -- tested on the exact grid of points k h / 16,
    plus the upper face h when s < 0 and s / h is an integer), speed (cells meeting
    [-s, h + s] for |s|)."""
    ball = _brute(h, lambda o: max(abs(o[0]) * h - h / 2, 0) <= R, reach=14)
    assert [tuple(o) for o in ball_stencil((h,), R).tolist()] == ball
    pts = [k * h / 16 for k in range(16)] + ([h] if s < 0 and (s / h).denominator == 1 else [])
    want = sorted({(int((x + s) // h),) for x in pts})
    got = [tuple(o) for o in prescribed_stencil((h,), (s,)).tolist()]
    assert set(want) <= set(got)  # sound; and no cell no point of the cell reaches
    for (o,) in got:
        assert s / h - 1 < o < s / h + 1 or (s < 0 and (s / h).denominator == 1 and o == s / h + 1)
    sp = _brute(h, lambda o: max(abs(o[0]) * h - h, 0) <= abs(s), reach=20)
    assert [tuple(o) for o in speed_stencil((h,), s * s).tolist()] == sp


def test_a_larger_envelope_wins_less():
    """Adversarial exogenous motion (any speed <= |v|) contains the prescribed one: the
    winning domain can only shrink (1-D safe example: here it is lost)."""
    spec, tasks = load_plan_spec(EX / "synthesis_1d_safe.toml")
    D = design(spec)
    wins = []
    for adversarial in (False, True):
        game = robust_game(D, tasks, "1", adversarial=adversarial)
        aut = game.automaton
        sol = solve(
            game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance
        )
        wins.append(sol.win)
    assert not (wins[1] & ~wins[0]).any()
    assert wins[0].any() and wins[1].sum() < wins[0].sum()


@pytest.mark.parametrize("target, avoid", [([[30]], [[20]]), ([[60], [61]], [[45], [46], [47]])])
def test_ltl_reach_avoid_equals_the_hand_automaton(target, avoid):
    """``ltl = "!a U t"`` (the LTLf translator of symabs.spec.temporal_logic, a co-safe
    formula: reach) and ``reach_avoid`` (the hand-built automaton) give the same winning
    configurations from the initial automaton state (cell lists: inside and meeting are the
    same cells); ``F t & G !a`` (neither co-safe nor safety: co-Buchi, a never met, also
    after t) wins from a subset of them.
    """
    from symabs.spec.tasks import parse_tasks

    spec, _ = load_plan_spec(EX / "synthesis_1d_safe.toml")
    D = design(spec)
    wins = []
    objectives = ({"ltl": "!a U t"}, {"reach_avoid": {"reach": "t", "avoid": ["a"]}})
    for obj in (*objectives, {"ltl": "F t & G !a"}):
        raw = {"regions": {"t": target, "a": avoid}, "1": obj}
        tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
        game = robust_game(D, tasks, "1")
        aut = game.automaton
        sol = solve(
            game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance
        )
        wins.append(sol.win[aut.initial])
    assert wins[0].any() and np.array_equal(wins[0], wins[1])
    assert wins[2].any() and not (wins[2] & ~wins[1]).any()
