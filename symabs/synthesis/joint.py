"""Cooperative synthesis of a dependency cycle: the agents of a strongly connected component
of the dependency graph planned jointly on the product of their TS_i (Definition 3.15
individual:ts), within the horizon.

The joint state is the cells of the component's agents, the automaton states of their tasks
and, per reach task, whether it is accomplished.  From a joint state at step t every agent a
of the component moves to a cell of Post_a(l_a; its members' cells: the component's from
the joint state, the others known at t), so the joint successors are the products of the
Post sets.  A breadth-first search over the layers t = 0..K keeps the states whose
configurations are allowed (obstacles, kept predicates) and whose safe tasks accept; a plan is
found when a state at K has every reach task accomplished.  Exhausting the layers proves
that no joint plan exists (on the abstraction, with the known cells); a layer over the budget
is refused (unknown).  Reach and safe tasks only (reach, reach_avoid, safe, ltl); the
others are refused (the component then falls back to robust games under AUTO).

**Lassos** (:func:`plan_joint_lasso`): when a task of the component must hold forever and the
agents outside it that its members see move ultimately periodically
(:mod:`symabs.synthesis.lasso`), the joint states carry the phase of their clock instead of
the step, the product is finite, and a lasso of it decides every task at once, exactly and
with no horizon: the run allowed and its safe tasks accepting at every node, the cycle
inside the accepting nodes of every reach-and-stay task and after every reach task is
accomplished, and through an accepting node of every patrol task (a generalised Buchi
condition, :func:`symabs.synthesis.lasso.find_lasso`).  Exhausting the product proves that
no joint plan exists; above the budget (:data:`JOINT_BUDGET` joint states in all) it is
refused.

Examples
--------
>>> JOINT_ACCEPTANCE
(<Acceptance.REACH: 'reach'>, <Acceptance.SAFE: 'safe'>)
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..engine.transys import AgentAbstraction
from ..model.cells import Grid
from .cooperative import Known, Labeler
from .lasso import Clock, Lasso, find_lasso
from .objectives import Acceptance, TaskAutomaton

__all__ = ["JointPlan", "plan_joint", "plan_joint_lasso", "JOINT_ACCEPTANCE", "JOINT_BUDGET"]

JOINT_ACCEPTANCE = (Acceptance.REACH, Acceptance.SAFE)
#: Joint states of one layer above which the search is refused.
JOINT_BUDGET = 200_000

#: A joint state: the members' flat cells, the task agents' automaton states and whether
#: each task is accomplished.
JointState = tuple[tuple[int, ...], tuple[int, ...], tuple[bool, ...]]
#: A checked joint state's (post automaton states, accomplished flags).
_Post = tuple[tuple[int, ...], tuple[bool, ...]]


@dataclass
class JointPlan:
    """``status`` "found" | "infeasible" | "budget" | "unsupported"; per agent its cells and
    (task agents) automaton states at t = 0..K when found."""

    status: str
    cells: dict[str, list[list[int]]]
    automaton_states: dict[str, list[int]]
    layers: list[int]
    reason: str = ""
    #: a lasso plan (:func:`plan_joint_lasso`): every member's cells for ever
    lassos: dict[str, Lasso] | None = None
    #: a lasso plan's joint product states and edges
    product: tuple[int, int] = (0, 0)


class Current:
    """``known[m][t]`` for the labels of a joint state: the component's agents read the
    joint state's cells, the others their known cells at t."""

    def __init__(self, member: str, inside: dict[str, list[int]], known: Known) -> None:
        self.member, self.inside, self.known = member, inside, known

    def __getitem__(self, t: int) -> Sequence[int]:
        if self.member in self.inside:
            return self.inside[self.member]
        return self.known[self.member][t]


def plan_joint(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, list[int]],
    start: Mapping[str, Sequence[int]],
    known: Known,
    K: int,
    budget: int = JOINT_BUDGET,
) -> JointPlan:
    """The joint plan of the component ``members`` (module docstring).  ``labelers[a](t,
    flat own cell)`` gives (labels, allowed) of task agent a with its members' cells read
    from ``current`` (which this function fills for each joint state)."""
    bad = [a for a, aut in automata.items() if aut.acceptance not in JOINT_ACCEPTANCE]
    if bad:
        return JointPlan(
            "unsupported", {}, {}, [], f"joint plans take reach and safe tasks only: {bad}"
        )
    grid = abs_[members[0]].grid
    tasks = list(automata)
    s0 = (
        tuple(int(grid.ravel(np.asarray(start[a]))) for a in members),
        tuple(automata[a].initial for a in tasks),
        tuple(False for _ in tasks),
    )
    frontier: dict[JointState, JointState | None] = {s0: None}  # state -> its parent
    layers: list[dict[JointState, tuple[JointState | None, _Post]]] = []
    for t in range(K + 1):
        alive: dict[JointState, tuple[JointState | None, _Post]] = {}
        for state, parent in frontier.items():
            nxt = _check(state, t, members, tasks, automata, labelers, current, grid)
            if nxt is not None:
                alive[state] = (parent, nxt)
        layers.append(alive)
        if t == K:
            break
        succ = _successors(abs_, members, alive, known, t, grid)
        layer = _next_layer(alive, succ, t, budget, [len(x) for x in layers])
        if isinstance(layer, JointPlan):
            return layer  # refused on the budget
        frontier = layer
    return _extract(layers, K, members, automata, grid)


def _next_layer(
    alive: Mapping[JointState, tuple[JointState | None, _Post]],
    succ: Mapping[JointState, Sequence[Sequence[int]]],
    t: int,
    budget: int,
    sizes: list[int],
) -> dict[JointState, JointState | None] | JointPlan:
    """The joint states of step t + 1 (each with its first parent), or the refusal when
    the layer would exceed ``budget`` (its size estimated before the products are listed)."""
    count = sum(int(np.prod([len(p) for p in per], dtype=np.float64)) for per in succ.values())
    if count > budget:
        why = f"about {count:,} joint successors at step {t + 1}, above {budget:,}"
        return JointPlan("budget", {}, {}, sizes, why)
    new: dict[JointState, JointState | None] = {}
    for state, (_parent, (qs, done)) in alive.items():
        for cells in itertools.product(*succ[state]):
            new.setdefault((cells, qs, done), state)
        if len(new) > budget:
            why = f"a layer of more than {budget:,} joint states at step {t + 1}"
            return JointPlan("budget", {}, {}, sizes, why)
    return new


def _extract(
    layers: Sequence[Mapping[JointState, tuple[JointState | None, _Post]]],
    K: int,
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    grid: Grid,
) -> JointPlan:
    """The least accepting joint state of step K and its path back (found), or infeasible
    when no joint state of step K accomplishes every reach task (exhaustive)."""
    tasks = list(automata)
    sizes = [len(x) for x in layers]
    final = [
        s
        for s, (_, (_, done)) in layers[K].items()
        if all(
            d or automata[a].acceptance is Acceptance.SAFE for a, d in zip(tasks, done, strict=True)
        )
    ]
    if len(layers) < K + 1 or not final:
        return JointPlan(
            "infeasible", {}, {}, sizes, "no joint path within the horizon (exhaustive)"
        )
    path = [min(final)]
    for t in range(K, 0, -1):
        parent = layers[t][path[-1]][0]
        assert parent is not None  # only the initial state (t = 0) has none
        path.append(parent)
    path.reverse()
    planned = {
        a: [grid.unravel(np.array(s[0][k])).tolist() for s in path] for k, a in enumerate(members)
    }
    states = {a: [s[1][k] for s in path] for k, a in enumerate(tasks)}
    return JointPlan("found", planned, states, sizes)


def _check(state, t, members, tasks, automata, labelers, current, grid):
    """(post automaton states, accomplished flags) of a joint state, or None when a
    configuration is not allowed or a safe task fails."""
    cells, qs, done = state
    for k, a in enumerate(members):
        current[a] = grid.unravel(np.array(cells[k])).tolist()
    out_q, out_d = [], []
    for k, a in enumerate(tasks):
        own = cells[members.index(a)]
        lab, ok = labelers[a](t, np.array([own]))
        if not ok[0]:
            return None
        aut = automata[a]
        p = int(aut.delta[qs[k], int(lab[0])])
        acc = p in aut.accepting
        if aut.acceptance is Acceptance.SAFE and not acc:
            return None
        out_q.append(p)
        out_d.append(done[k] or acc)
    return tuple(out_q), tuple(out_d)


def _successors(abs_, members, alive, known, t, grid):
    """Per joint state, each agent's next cells (the joint successors are their product)."""
    states = list(alive)
    per_agent = []
    for a in members:
        ab = abs_[a]
        cfg = np.empty((len(states), ab.n_members, grid.dimension), dtype=np.int64)
        for r, (cells, _, _) in enumerate(states):
            for m, b in enumerate(ab.order):
                flat = cells[members.index(b)] if b in members else None
                cfg[r, m] = grid.unravel(np.array(flat)) if flat is not None else known[b][t]
        posts = ab.posts(cfg)[0] if len(states) else []
        per_agent.append([[int(grid.ravel(np.asarray(c))) for c in p] for p in posts])
    return {s: [per_agent[k][r] for k in range(len(members))] for r, s in enumerate(states)}


def plan_joint_lasso(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, list[int]],
    start: Mapping[str, Sequence[int]],
    outside: Mapping[str, Lasso],
    K: int,
    budget: int = JOINT_BUDGET,
) -> JointPlan:
    """A joint lasso of the component ``members`` (module docstring); ``outside`` the lassos
    of the agents outside it that its members see, ``labelers`` read them at the phase."""
    clock = Clock.of(list(outside.values()))
    grid = abs_[members[0]].grid
    tasks = list(automata)
    s0 = (
        tuple(int(grid.ravel(np.asarray(start[a]))) for a in members),
        tuple(automata[a].initial for a in tasks),
        tuple(False for _ in tasks),
    )
    index: dict[tuple[int, JointState], int] = {(0, s0): 0}
    posts: dict[int, _Post | None] = {}
    succ: dict[int, list[int]] = {}
    pending: dict[int, list[JointState]] = {0: [s0]}
    while pending:
        p = min(pending)
        batch = pending.pop(p)
        alive = {}
        for state in batch:
            got = _check(state, p, members, tasks, automata, labelers, current, grid)
            posts[index[(p, state)]] = got
            if got is not None:
                alive[state] = (None, got)
        nxt = _successors(abs_, members, alive, outside, p, grid)
        q = clock.next(p)
        for state, (_, (qs, done)) in alive.items():
            out = []
            for cells in itertools.product(*nxt[state]):
                key = (q, (cells, qs, done))
                if key not in index:
                    index[key] = len(index)
                    pending.setdefault(q, []).append(key[1])
                    if len(index) > budget:
                        bound = grid.n_cells ** len(members) * clock.n_phases
                        why = (
                            f"more than {budget:,} joint states (at most {bound:,} joint cells "
                            f"x phases, times the automaton states)"
                        )
                        return JointPlan("budget", {}, {}, [len(index)], why)
                out.append(index[key])
            succ[index[(p, state)]] = out
    return _joint_lasso(index, posts, succ, members, automata, grid, clock, K)


def _joint_lasso(index, posts, succ, members, automata, grid, clock, K) -> JointPlan:
    """The lasso search on the built joint product, and the members' cells from it."""
    tasks = list(automata)
    n = len(index)
    nodes: list[tuple[int, JointState]] = list(index)  # in insertion order: node k at k
    deg = np.array([len(succ.get(k, ())) for k in range(n)], dtype=np.int64)
    indptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    idx = np.array([w for k in range(n) for w in succ.get(k, ())], dtype=np.int64)
    base = np.array([posts.get(k) is not None for k in range(n)], dtype=bool)
    core = base.copy()
    buchi = []
    for j, a in enumerate(tasks):
        aut = automata[a]
        acc = np.zeros(n, dtype=bool)
        for k in range(n):
            got = posts.get(k)
            if got is not None:
                acc[k] = got[0][j] in aut.accepting
        if aut.acceptance is Acceptance.CO_BUCHI:
            core &= acc
        elif aut.acceptance is Acceptance.REACH:
            core &= np.array([bool(posts.get(k) and posts[k][1][j]) for k in range(n)])
        elif aut.acceptance is Acceptance.BUCHI:
            buchi.append(acc)
    found = find_lasso(indptr, idx, base, core, buchi, 0)
    if found is None:
        why = f"no joint lasso satisfies every task on the product of {n:,} states (exhaustive)"
        return JointPlan("infeasible", {}, {}, [n], why, None, (n, len(idx)))
    prefix, cycle = found
    run = [nodes[k] for k in prefix + cycle]
    assert all(p == clock.phase(t) for t, (p, _) in enumerate(run))  # time-consistent
    lassos = {}
    for m, a in enumerate(members):
        cells = [tuple(int(v) for v in grid.unravel(np.array(s[0][m]))) for _, s in run]
        lassos[a] = Lasso(tuple(cells[: len(prefix)]), tuple(cells[len(prefix) :]))
    planned = {a: x.unrolled(K) for a, x in lassos.items()}
    states = {a: [s[1][j] for _, s in run] for j, a in enumerate(tasks)}
    return JointPlan("found", planned, states, [n], "", lassos, (n, len(idx)))
