"""Cooperative plans of tasks that must hold forever: lassos on TS_i (Definition 3.15
individual:ts) when every agent i depends on moves ultimately periodically.

If the cells of every other member of i's m-neighbour set are lassos (:class:`~symabs.
synthesis.lasso.Lasso`: an exogenous agent at rest, or a plan that is itself a lasso), they
depend on time through the phase of one :class:`~symabs.synthesis.lasso.Clock` (the longest
prefix, then the least common multiple of the periods), so agent i's TS_i with those cells as
its actions is a *finite* graph on (phase, own cell): from cell c at phase p the successors
are Post_i(c; the members' cells at p) at phase next(p).  Its product with the task automaton
(and, for a reach task, an "accomplished" flag) is finite too, and a run of it satisfies the
task iff a lasso does (:func:`symabs.synthesis.lasso.find_lasso`, exact and exhaustive):

* safe: a reachable cycle, every node of the run accepting and allowed;
* reach and stay (co-Buchi): the run allowed, the cycle inside the accepting nodes;
* patrol (Buchi): the run allowed, the cycle through an accepting node;
* reach: the run allowed, the goal accomplished before the cycle (obstacles and kept
  predicates at every step, for ever).

A found lasso is agent i's plan for every step (no horizon): proved on the abstraction,
resting on the plans it was made with.  ``infeasible`` is proved only when the product is
exhausted (every reachable node built); a product above the budget is refused with its
estimate (unknown).  The automaton reads the label of every configuration, the initial one
included (:mod:`symabs.synthesis.objectives`): node (p, c, q) is accepting when
delta[q, label(p, c)] is.

Examples
--------
>>> from fractions import Fraction as F
>>> exogenous_lasso([F(0), F(0)], [3, 4], [F(1), F(1)], F(1, 2), [F(0)] * 2, [F(10)] * 2)
Lasso(prefix=(), cycle=((3, 4),))
>>> exogenous_lasso([F(-1), F(-4)], [3, 4], [F(4), F(4)], F(3, 14), [F(-10)] * 2, [F(10)] * 2)
'its prescribed motion (-1, -4) is not periodic: it leaves the workspace at t = 17 dt = 51/14'
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.exact import fraction_str
from ..engine.transys import AgentAbstraction
from .cooperative import Labeler
from .lasso import Clock, Lasso, find_lasso
from .objectives import Acceptance, TaskAutomaton

__all__ = ["LassoPlan", "plan_lasso", "free_lasso", "exogenous_lasso", "LASSO_BUDGET"]

#: Product states (phase, cell, automaton state, flag) above which a lasso plan is refused.
LASSO_BUDGET = 20_000_000
#: Product edges above which it is refused (about 40 bytes each while the product is built).
LASSO_EDGES = 50_000_000
#: Steps a free agent's deterministic run is followed before it is declared not periodic.
FREE_STEPS = 100_000


@dataclass
class LassoPlan:
    """A lasso plan of one agent: ``status`` "found" | "infeasible" (the product exhausted) |
    "budget"; ``lasso`` its cells for every step, ``automaton_states`` the automaton's state
    before each cell of prefix + cycle; ``value`` the least accepting step (reach), the entry
    step into the stay (co-Buchi), the accepting visits per cycle (patrol), 0 (safe)."""

    agent: str
    status: str
    lasso: Lasso | None
    automaton_states: list[int]
    value: int | None
    nodes: int
    edges: int
    clock: Clock
    reason: str = ""
    pairs: int = 0
    depends_on: list[str] = field(default_factory=list)

    def cells(self, K: int) -> list[list[int]]:
        """The planned cells at t = 0..K (empty when none is found)."""
        return self.lasso.unrolled(K) if self.lasso is not None else []

    def to_json(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "value": self.value,
            "reason": self.reason,
            "lasso": None if self.lasso is None else self.lasso.to_json(),
            "automaton_states": self.automaton_states,
            "product_states": self.nodes,
            "edges": self.edges,
            "phases": {"offset": self.clock.offset, "period": self.clock.period},
            "depends_on": self.depends_on,
        }


def exogenous_lasso(
    velocity: Sequence[Fraction],
    cell: Sequence[int],
    initial: Sequence[Fraction],
    dt: Fraction,
    lo: Sequence[Fraction],
    hi: Sequence[Fraction],
) -> Lasso | str:
    """The cells of an exogenous agent with constant ``velocity`` as a lasso (at rest: its
    initial cell for ever), or why they are not periodic (a constant non-zero velocity leaves
    the bounded workspace: the first step k with x(0) + v k dt outside, exactly)."""
    if all(v == 0 for v in velocity):
        return Lasso.constant(cell)
    steps = []
    for x, v, a, b in zip(initial, velocity, lo, hi, strict=True):
        if v > 0:
            steps.append(math.floor((b - x) / (v * dt)) + 1)
        elif v < 0:
            steps.append(math.floor((a - x) / (v * dt)) + 1)
    k = min(steps)
    motion = "(" + ", ".join(fraction_str(v) for v in velocity) + ")"
    return (
        f"its prescribed motion {motion} is not periodic: it leaves the workspace at "
        f"t = {k} dt = {fraction_str(k * dt)}"
    )


def _cell_graph(
    ab: AgentAbstraction, s0: int, known: Mapping[str, Lasso], clock: Clock, cap, edge_cap
):
    """The reachable (phase, own cell) pairs from (0, s0) and their successors: ``((keys
    sorted (phase * n_cells + cell), CSR indptr, idx), pairs)``, or ``(None, pairs)`` above
    ``cap`` pairs or ``edge_cap`` edges.  Breadth first by phase, a whole frontier per step in
    arrays: the seen cells of each phase a sorted array, the new ones by ``np.unique``."""
    n = ab.grid.n_cells
    none = np.zeros(0, np.int64)
    seen: dict[int, np.ndarray] = {0: np.array([s0], np.int64)}
    pending: dict[int, np.ndarray] = {0: np.array([s0], np.int64)}
    keys, degs, targets = [], [], []
    total, edges = 1, 0
    while pending:
        p = min(pending)
        cells = pending.pop(p)
        deg, flat = _frontier_posts(ab, known, p, cells)
        q = clock.next(p)
        order = np.lexsort((flat, np.repeat(np.arange(len(cells)), deg)))  # sorted per cell
        keys.append(p * n + cells)
        degs.append(deg)
        targets.append(flat[order] + q * n)
        edges += len(flat)
        have = seen.get(q, none)
        cand = np.unique(flat)
        at = np.minimum(np.searchsorted(have, cand), len(have) - 1)
        new = cand[have[at] != cand] if len(have) else cand
        if len(new):
            seen[q] = np.insert(have, np.searchsorted(have, new), new)
            pending[q] = np.concatenate([pending[q], new]) if q in pending else new
            total += len(new)
        if total > cap or edges > edge_cap:
            return None, total
    key, deg, flat = (np.concatenate(a) for a in (keys, degs, targets))
    perm = np.argsort(key, kind="stable")
    indptr = np.concatenate([[0], np.cumsum(deg[perm])]).astype(np.int64)
    start = np.concatenate([[0], np.cumsum(deg)[:-1]]).astype(np.int64)
    gather = np.repeat(start[perm] - indptr[:-1], deg[perm]) + np.arange(indptr[-1])
    key = key[perm]
    return (key, indptr, np.searchsorted(key, flat[gather]).astype(np.int64)), total


def _frontier_posts(
    ab: AgentAbstraction, known: Mapping[str, Lasso], p: int, cells: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Post_i of the own ``cells`` at phase ``p`` (the members' cells of their lassos there):
    the number of successors per cell and the flat successor indices, cell after cell."""
    grid = ab.grid
    cfg = np.empty((len(cells), ab.n_members, grid.dimension), dtype=np.int64)
    cfg[:, 0, :] = grid.unravel(cells)
    for m, a in enumerate(ab.order[1:], start=1):
        cfg[:, m, :] = known[a][p]
    posts, _ = ab.posts(cfg)
    deg = np.fromiter(map(len, posts), dtype=np.int64, count=len(posts))
    succ = np.fromiter(
        itertools.chain.from_iterable(itertools.chain.from_iterable(posts)),
        dtype=np.int64,
        count=int(deg.sum()) * grid.dimension,
    )
    flat = grid.ravel(succ.reshape(-1, grid.dimension)) if len(succ) else np.zeros(0, np.int64)
    return deg, np.asarray(flat, dtype=np.int64)


def plan_lasso(
    ab: AgentAbstraction,
    automaton: TaskAutomaton,
    start: Sequence[int],
    known: Mapping[str, Lasso],
    labels_at: Labeler,
    budget: int = LASSO_BUDGET,
) -> LassoPlan:
    """Agent i's lasso plan (module docstring); ``known[a]`` the lassos of the other members,
    ``labels_at(t, flat own cells)`` (labels, allowed) with the members' cells at t."""
    clock = Clock.of([known[a] for a in ab.order[1:]])
    nq, nd = automaton.n_states, (2 if automaton.acceptance is Acceptance.REACH else 1)
    grid = ab.grid
    deps = list(ab.order[1:])
    s0 = int(grid.ravel(np.asarray(start)))
    graph, pairs = _cell_graph(
        ab, s0, known, clock, max(1, budget // (nq * nd)), LASSO_EDGES // (nq * nd)
    )
    if graph is None:
        bound = grid.n_cells * clock.n_phases * nq * nd
        why = (
            f"the product has more than {pairs * nq * nd:,} states (at most {grid.n_cells:,} "
            f"cells x {clock.n_phases} phases x {nq * nd} automaton states = {bound:,}), "
            f"above the budget of {budget:,} states or {LASSO_EDGES:,} edges"
        )
        return LassoPlan(ab.agent, "budget", None, [], None, pairs * nq * nd, 0, clock, why)
    keys, cindptr, cidx = graph
    phase, cell = keys // grid.n_cells, keys % grid.n_cells
    lab = np.zeros(len(keys), np.int64)
    ok = np.zeros(len(keys), bool)
    for p in np.unique(phase).tolist():
        sel = np.flatnonzero(phase == p)
        lab[sel], ok[sel] = labels_at(p, cell[sel])
    indptr, idx, base, core, buchi, accp = _product(automaton, nd, cindptr, cidx, lab, ok)
    init = (int(np.searchsorted(keys, s0)) * nq + automaton.initial) * nd
    found = find_lasso(indptr, idx, base, core, buchi, init)
    size = len(base)
    if found is None:
        why = (
            "the initial configuration is not allowed (an obstacle or a kept predicate)"
            if not base[init]
            else f"no lasso satisfies the {automaton.acceptance.value} task on the product of "
            f"{size:,} reachable states (exhaustive)"
        )
        return LassoPlan(
            ab.agent, "infeasible", None, [], None, size, len(idx), clock, why, len(keys), deps
        )
    prefix, cycle = found
    run = prefix + cycle
    u = [r // (nq * nd) for r in run]
    assert all(int(phase[x]) == clock.phase(t) for t, x in enumerate(u))  # time-consistent
    cells = [tuple(int(v) for v in grid.unravel(cell[x])) for x in u]
    lasso = Lasso(tuple(cells[: len(prefix)]), tuple(cells[len(prefix) :]))
    qs = [(r // nd) % nq for r in run]
    value = _value(automaton.acceptance, [bool(accp[r]) for r in run], len(prefix))
    return LassoPlan(
        ab.agent, "found", lasso, qs, value, size, len(idx), clock, "", len(keys), deps
    )


def _product(aut: TaskAutomaton, nd: int, cindptr, cidx, lab, ok):
    """The product of the (phase, cell) graph with the automaton (node (u * nq + q) * nd + d,
    d the accomplished flag of a reach task): CSR, the masks of
    :func:`~symabs.synthesis.lasso.find_lasso` and whether each node's post state accepts."""
    nq, n_pairs = aut.n_states, len(lab)
    acc = aut.accepting_mask()
    post = aut.delta[:, lab]  # (nq, n_pairs): the state after reading pair u's label
    node = np.arange(n_pairs * nq * nd, dtype=np.int64)
    u, q, d = node // (nq * nd), (node // nd) % nq, node % nd
    p = post[q, u]
    accp = acc[p]
    deg = np.diff(cindptr)[u]
    indptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    e_node = np.repeat(node, deg)
    k = np.arange(len(e_node), dtype=np.int64) - indptr[e_node]
    w = cidx[cindptr[u[e_node]] + k]
    d2 = (d[e_node] | accp[e_node]) if nd == 2 else np.zeros(len(e_node), np.int64)
    idx = (w * nq + p[e_node]) * nd + d2
    base = ok[u].copy()
    a = aut.acceptance
    if a is Acceptance.SAFE:
        base &= accp
    core = accp if a is Acceptance.CO_BUCHI else (d.astype(bool) | accp) if nd == 2 else base
    buchi = [accp] if a is Acceptance.BUCHI else []
    return indptr, idx.astype(np.int64), base, core & base, buchi, accp


def _value(acceptance: Acceptance, acc: list[bool], n_prefix: int) -> int:
    """The plan's value from the accepting flags of prefix + cycle (class docstring)."""
    if acceptance is Acceptance.REACH:
        return acc.index(True)
    if acceptance is Acceptance.CO_BUCHI:
        bad = [t for t, a in enumerate(acc) if not a]
        return bad[-1] + 1 if bad else 0
    if acceptance is Acceptance.BUCHI:
        return sum(acc[n_prefix:])
    return 0


def free_lasso(
    ab: AgentAbstraction, start: Sequence[int], known: Mapping[str, Lasso]
) -> Lasso | str:
    """The cells of a controlled agent without a task (the successor nearest to chi_i(dt),
    as :func:`symabs.synthesis.cooperative.free_plan`) as a lasso: a deterministic run on
    the finite (phase, cell) graph repeats a pair, from which it is periodic; or why not."""
    grid = ab.grid
    clock = Clock.of([known[a] for a in ab.order[1:]])
    cur = np.asarray(start, dtype=np.int64)
    seen: dict[tuple[int, tuple[int, ...]], int] = {}
    cells: list[tuple[int, ...]] = []
    for t in range(FREE_STEPS):
        key = (clock.phase(t), tuple(int(v) for v in cur))
        if key in seen:
            i = seen[key]
            return Lasso(tuple(cells[:i]), tuple(cells[i:]))
        seen[key] = t
        cells.append(key[1])
        cfg = np.empty((1, ab.n_members, grid.dimension), dtype=np.int64)
        cfg[0, 0] = cur
        for m, a in enumerate(ab.order[1:], start=1):
            cfg[0, m] = known[a][t]
        succ = np.asarray(ab.posts(cfg)[0][0], dtype=np.int64).reshape(-1, grid.dimension)
        if not len(succ):
            return f"agent {ab.agent} has an empty Post_i at step {t} (planning:condition)"
        ctr = ab.endpoints(cfg)[0][0]
        cur = succ[int(np.argmin(np.linalg.norm(grid.centers(succ) - ctr, axis=1)))]
    return f"agent {ab.agent}'s run did not repeat within {FREE_STEPS:,} steps"
