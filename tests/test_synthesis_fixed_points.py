"""The fixed points of symabs.synthesis.fixed_points on robust games against an independent
oracle written here: the explicit game graph (player node (q, s) -> own successor -> every
envelope move of the members) solved by the classic algorithms -- attractors with
predecessor counting (reach into the safe region of the allowed states), the opponent's
attractor (safety), the iterated
attractor-removal algorithm for Buchi, and co-Buchi as the complement of the opponent's
Buchi (determinacy).  Tiny random games (hypothesis) over 1-D and 2-D grids with 2 members
and random automata."""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.certify.obligations import exact_obligation
from symabs.model.cells import Grid
from symabs.spec.tasks import Region
from symabs.synthesis.envelopes import Envelope, EnvelopeKind
from symabs.synthesis.fixed_points import solve
from symabs.synthesis.game import RobustGame, erode
from symabs.synthesis.objectives import Acceptance, Proposition, TaskAutomaton

LOSE = "lose"
#: an exogenous member left the workspace: the scenario ends (losing, except in the safe set
#: after a reach goal, where nothing is left to keep)
END = "end"


# -- the oracle: an explicit two-player game ------------------------------------------------
def _explicit(counts, succ, stencils, leaves, labels, allowed, delta):
    """Nodes: ('p', q, s) player, ('e', q, s, t) opponent after own successor t, LOSE.
    Landings computed from the flat layout directly (not by the library)."""
    A = len(stencils) + 1
    shape = tuple(counts) * A
    n = len(counts)
    S = int(np.prod(shape))
    nq = delta.shape[0]
    edges = {}
    for q in range(nq):
        for s in range(S):
            node = ("p", q, s)
            if not allowed[s]:
                edges[node] = [LOSE]
                continue
            p = int(delta[q, labels[s]])
            outs = []
            for t in succ[s]:
                if t >= S:
                    continue
                e = ("e", q, s, int(t))
                outs.append(e)
                own = np.unravel_index(int(t), shape)[:n]
                cur = np.unravel_index(s, shape)
                per = []
                for m in range(1, A):
                    cell = np.array(cur[m * n : (m + 1) * n])
                    opts = []
                    for o in stencils[m - 1]:
                        c = cell + o
                        if np.all((c >= 0) & (c < counts)):
                            opts.append(tuple(c))
                        elif leaves[m - 1]:
                            opts.append(None)
                    per.append(opts)
                lands = []
                for combo in itertools.product(*per):
                    if any(c is None for c in combo):
                        lands.append(END)
                    else:
                        full = tuple(own) + tuple(x for c in combo for x in c)
                        lands.append(("p", p, int(np.ravel_multi_index(full, shape))))
                edges[e] = lands or [LOSE]
            edges[node] = outs or [LOSE]
    edges[LOSE] = [LOSE]
    edges[END] = [END]
    return edges


def _attractor(edges, nodes, target, player):
    """Nodes of ``nodes`` from which ``player`` ('p' or 'e') forces reaching ``target``
    within the subarena (predecessor counting)."""
    preds = {v: [] for v in nodes}
    count = {}
    for v in nodes:
        outs = [w for w in edges[v] if w in nodes]
        count[v] = len(outs)
        for w in outs:
            preds[w].append(v)
    attr = set(target & nodes)
    work = list(attr)
    while work:
        w = work.pop()
        for v in preds[w]:
            if v in attr:
                continue
            owner = "e" if v == LOSE else v[0]
            if owner == player:
                attr.add(v)
                work.append(v)
            else:
                count[v] -= 1
                if count[v] == 0:
                    attr.add(v)
                    work.append(v)
    return attr


def _buchi(edges, F, player):
    """``player``'s Buchi region (visit F infinitely often), iterated removal."""
    other = "e" if player == "p" else "p"
    arena = set(edges)
    while True:
        reach = _attractor(edges, arena, F & arena, player)
        rest = arena - reach
        if not rest:
            return arena
        arena -= _attractor(edges, arena, rest, other)


def _game_edges(game: RobustGame, delta):
    """The explicit product edges of a game (:func:`_explicit` on its arrays)."""
    return _explicit(
        np.array(game.grid.counts),
        game.successors,
        [e.offsets for e in game.envelopes],
        [e.leaves_loses for e in game.envelopes],
        game.labels,
        game.allowed,
        delta,
    )


def oracle(game: RobustGame, delta, accepting, acceptance):
    edges = _game_edges(game, delta)
    good = {
        v
        for v in edges
        if v not in (LOSE, END)
        and v[0] == "p"
        and game.allowed[v[2]]
        and accepting[delta[v[1], game.labels[v[2]]]]
    }
    everything = set(edges)
    if acceptance is Acceptance.REACH:
        # obstacles hold after the goal too, and the run must go on: the goal counts inside
        # the player's safety region of the allowed states, also when every state is
        # allowed (a state without a successor is not in it; docs/synthesis.md); a member
        # leaving the workspace ends the scenario (END: not a loss there)
        good &= everything - _attractor(edges, everything, {LOSE}, "e")
        win = _attractor(edges, everything, good, "p")
    elif acceptance is Acceptance.SAFE:
        bad = {v for v in everything if v in (LOSE, END) or (v[0] == "p" and v not in good)}
        win = everything - _attractor(edges, everything, bad, "e")
    elif acceptance is Acceptance.BUCHI:
        win = _buchi(edges, good, "p")
    else:
        bad = {v for v in everything if v in (LOSE, END) or (v[0] == "p" and v not in good)}
        win = everything - _buchi(edges, bad, "e")
    nq, S = delta.shape[0], game.n_states
    out = np.zeros((nq, S), dtype=bool)
    for v in win:
        if v not in (LOSE, END) and v[0] == "p":
            out[v[1], v[2]] = True
    return out


# -- random tiny games ------------------------------------------------------------------------
def _envelope(offsets, leaves):
    ob = exact_obligation("test.envelope", "individual:ts", "test", True)
    kind = EnvelopeKind.PRESCRIBED if leaves else EnvelopeKind.ABSTRACTION
    return Envelope("2", kind, np.array(offsets, dtype=np.int64), leaves, ob)


@st.composite
def games(draw):
    n = draw(st.sampled_from([1, 1, 2]))
    counts = tuple(draw(st.integers(2, 4 if n == 1 else 2)) for _ in range(n))
    S = int(np.prod(counts)) ** 2
    N = int(np.prod(counts))
    Q = draw(st.integers(1, 3))
    succ = np.full((S, Q), S, dtype=np.int64)
    for s in range(S):
        rest = s % N
        for q in range(draw(st.integers(0, Q))):
            succ[s, q] = draw(st.integers(0, N - 1)) * N + rest
    grid_off = list(itertools.product(*[range(-1, 2)] * n))
    offs = draw(st.lists(st.sampled_from(grid_off), min_size=1, max_size=4, unique=True))
    leaves = draw(st.booleans())
    if not leaves and (0,) * n not in offs:
        offs.append((0,) * n)  # a controlled member can always stay (envelopes.Envelope)
    nprops = draw(st.integers(1, 2))
    labels = np.array([draw(st.integers(0, 2**nprops - 1)) for _ in range(S)], dtype=np.uint8)
    allowed = np.array([draw(st.booleans()) or draw(st.booleans()) for _ in range(S)])
    nq = draw(st.integers(1, 3))
    delta = np.array(
        [[draw(st.integers(0, nq - 1)) for _ in range(2**nprops)] for _ in range(nq)],
        dtype=np.int64,
    )
    accepting = np.array([draw(st.booleans()) for _ in range(nq)])
    acceptance = draw(st.sampled_from(list(Acceptance)))
    grid = Grid(tuple(Fraction(0) for _ in counts), tuple(Fraction(c) for c in counts), counts)
    region = Region("r", "cells", cells=((0,) * n,))
    aut = TaskAutomaton(
        tuple(f"p{k}" for k in range(nprops)),
        tuple(Proposition(f"p{k}", region) for k in range(nprops)),
        delta,
        0,
        frozenset(np.flatnonzero(accepting).tolist()),
        acceptance,
    )
    game = RobustGame("1", ("1", "2"), grid, succ, (_envelope(offs, leaves),), aut, labels, allowed)
    return game, delta, accepting, acceptance


@settings(max_examples=150, deadline=None)
@given(games())
def test_winning_domain_matches_the_explicit_oracle(case):
    game, delta, accepting, acceptance = case
    sol = solve(game, game.labels, game.allowed, delta, accepting, acceptance)
    assert sol.complete
    expect = oracle(game, delta, accepting, acceptance)
    assert np.array_equal(sol.win, expect), (acceptance, sol.win.astype(int), expect.astype(int))
    assert np.array_equal(sol.rank >= 0, sol.win)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 2),
    st.lists(st.booleans(), min_size=36, max_size=36),
    st.lists(
        st.tuples(st.integers(-2, 2), st.integers(-2, 2)), min_size=1, max_size=6, unique=True
    ),
    st.booleans(),
)
def test_erode_is_the_and_over_the_stencil(n, bits, offs, outside):
    """The erosion (runs, prefix sums) against a loop over cells and offsets."""
    shape = (6, 6) if n == 2 else (36,)
    W = np.array(bits).reshape(shape)
    off = np.array([o[:n] for o in offs], dtype=np.int64)
    off = np.unique(off, axis=0)
    got = erode(W, 0, off, outside)
    for idx in itertools.product(*(range(c) for c in shape)):
        want = True
        for o in off:
            c = np.array(idx) + o
            inside = np.all((c >= 0) & (c < shape))
            want &= bool(W[tuple(c)]) if inside else outside
        assert got[idx] == want


def test_erode_large_stencil_uses_runs():
    """A ball stencil of 21 cells (the run path) against the loop."""
    rng = np.random.default_rng(0)
    W = rng.random((9, 9, 7, 7)) < 0.9
    off = np.array([(a, b) for a in range(-2, 3) for b in range(-2, 3) if a * a + b * b <= 5])
    got = erode(W, 2, off, False)
    for idx in itertools.product(range(9), range(9), range(7), range(7)):
        want = all(
            0 <= idx[2] + a < 7
            and 0 <= idx[3] + b < 7
            and W[idx[0], idx[1], idx[2] + a, idx[3] + b]
            for a, b in off
        )
        assert got[idx] == want


@settings(max_examples=120, deadline=None)
@given(games())
def test_the_permissive_controller_never_gets_stuck(case):
    """At every winning product state the controller (symabs.synthesis.controller) allows a
    successor, every landing of an allowed successor wins (the task not yet accomplished),
    and the rank drops where the rule says (reach, Buchi r > 0); landings computed here."""
    from symabs.synthesis.controller import allowed_successors

    game, delta, accepting, acceptance = case
    sol = solve(game, game.labels, game.allowed, delta, accepting, acceptance)
    edges = _game_edges(game, delta)
    for q, s in zip(*np.nonzero(sol.win), strict=True):
        p = int(delta[q, game.labels[s]])
        moves = []
        for e in edges[("p", int(q), int(s))]:
            if e in (LOSE, END):
                continue
            lands = [-1 if v in (LOSE, END) else v[2] for v in edges[e]]
            moves.append((e[3], lands))
        r = int(sol.rank[q, s])
        ok = allowed_successors(acceptance, sol.rank, p, r, moves, bool(accepting[p]))
        done = acceptance is Acceptance.REACH and r == 0
        assert ok or done, (q, s, acceptance)
        for t, worst in ok:
            lands = dict(moves)[t]
            if not done:
                assert all(x >= 0 and sol.rank[p, x] >= 0 for x in lands)
            if acceptance is Acceptance.REACH and r > 0 or acceptance is Acceptance.BUCHI and r > 0:
                assert worst < r


def test_a_dead_goal_state_is_not_winning_when_everything_is_allowed():
    """Review finding 2 (fixed case): every configuration allowed, the goal cell 1 has no
    successor; reaching it is not winning (Safe excludes a configuration without a
    successor, docs/synthesis.md "Objectives"), so nothing wins."""
    counts, N = (2,), 2
    S = N * N
    succ = np.full((S, 1), S, dtype=np.int64)
    for s in range(S):
        own, rest = divmod(s, N)
        if own == 0:
            succ[s, 0] = 1 * N + rest  # cell 0 -> cell 1; cell 1: no successor
    labels = np.array([1 if s // N == 1 else 0 for s in range(S)], dtype=np.uint8)
    delta = np.array([[0, 1], [1, 1]], dtype=np.int64)
    accepting = np.array([False, True])
    grid = Grid((Fraction(0),), (Fraction(2),), counts)
    region = Region("r", "cells", cells=((1,),))
    aut = TaskAutomaton(
        ("p0",), (Proposition("p0", region),), delta, 0, frozenset({1}), Acceptance.REACH
    )
    allowed = np.ones(S, dtype=bool)
    game = RobustGame(
        "1", ("1", "2"), grid, succ, (_envelope([(0,)], False),), aut, labels, allowed
    )
    sol = solve(game, labels, allowed, delta, accepting, Acceptance.REACH)
    assert sol.complete and not sol.win.any()
    assert np.array_equal(oracle(game, delta, accepting, Acceptance.REACH), sol.win)
