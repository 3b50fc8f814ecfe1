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

**Vectorised** (issue 25): the joint states are int64 arrays (the members' flat cells, the
task agents' automaton states, the accomplished flags, the phase), handled a batch at a time
(a layer of the bounded search, a phase's wave of the lasso's): one ``posts`` call per member
and batch, the joint successors the product of the members' successor lists built with
``np.repeat`` (itertools.product's order: the last member fastest), the labels of a batch at
once and the new states found with ``np.unique`` on a packed key, in first-occurrence order --
so the states, their numbering and the plans are those of the per-state search this replaced
(kept as the oracle of tests/test_synthesis_joint_vectorized.py).  A search above the budget
is refused as soon as its enumerated states (all reachable, so the refusal is certain)
exceed it, with the estimate :func:`joint_estimate` (an upper bound) in the reason.

Examples
--------
>>> JOINT_ACCEPTANCE
(<Acceptance.REACH: 'reach'>, <Acceptance.SAFE: 'safe'>)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..engine.transys import AgentAbstraction
from ..model.cells import Grid
from .cooperative import Known, Labeler
from .lasso import Clock, Lasso, find_lasso
from .objectives import Acceptance, TaskAutomaton

__all__ = [
    "JointPlan",
    "plan_joint",
    "plan_joint_lasso",
    "joint_estimate",
    "JOINT_ACCEPTANCE",
    "JOINT_BUDGET",
]

JOINT_ACCEPTANCE = (Acceptance.REACH, Acceptance.SAFE)
#: Joint states of one layer (bounded plans) or in all (lassos) above which it is refused.
JOINT_BUDGET = 200_000
#: Joint state spaces up to this size get packed int64 keys (else exact byte keys).
PACKED = 2**62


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
    """``known[m][t]`` for the labels of a batch of joint states: the component's agents
    read the batch's cells (an array (R, n), one row per joint state, set by the search),
    the others their known cells at t (broadcast over the rows)."""

    def __init__(self, member: str, inside: dict[str, np.ndarray], known: Known) -> None:
        self.member, self.inside, self.known = member, inside, known

    def __getitem__(self, t: int) -> Sequence[int]:
        if self.member in self.inside:  # rows (R, n): the labelers broadcast them per row
            return cast("Sequence[int]", self.inside[self.member])
        return self.known[self.member][t]


def joint_estimate(
    grid: Grid, members: Sequence[str], automata: Mapping[str, TaskAutomaton], phases: int = 1
) -> int:
    """An upper bound on the joint states: cells^members x phases x the task automata's
    states x 2 per reach task (its accomplished flag).

    Examples
    --------
    >>> from symabs.model.cells import Grid
    >>> joint_estimate(Grid([0], [1], [10]), ["1", "2"], {}, phases=3)
    300
    """
    reach = sum(a.acceptance is Acceptance.REACH for a in automata.values())
    q = math.prod(a.n_states for a in automata.values())
    return grid.n_cells ** len(members) * phases * q * 2**reach


@dataclass
class _Space:
    """What a batch of joint states is read with: the component, its tasks, their
    labelers and the ``current`` cells the labelers read."""

    abs_: Mapping[str, AgentAbstraction]
    members: list[str]
    automata: Mapping[str, TaskAutomaton]
    labelers: Mapping[str, Labeler]
    current: dict[str, np.ndarray]

    def __post_init__(self) -> None:
        self.grid = self.abs_[self.members[0]].grid
        self.tasks = list(self.automata)
        self.pos = {a: k for k, a in enumerate(self.members)}
        self.acc = [
            np.array(sorted(self.automata[a].accepting), dtype=np.int64) for a in self.tasks
        ]

    def start(self, start: Mapping[str, Sequence[int]]) -> tuple[np.ndarray, ...]:
        """The initial joint state as rows (1, .): cells, automaton states, flags."""
        cells = np.array(
            [[int(self.grid.ravel(np.asarray(start[a]))) for a in self.members]], np.int64
        )
        qs = np.array([[self.automata[a].initial for a in self.tasks]], np.int64)
        return cells, qs.reshape(1, len(self.tasks)), np.zeros((1, len(self.tasks)), bool)

    def unravel(self, flat: np.ndarray) -> np.ndarray:
        return self.grid.unravel(flat).reshape(len(flat), self.grid.dimension)

    def check(self, t: int, cells: np.ndarray, qs: np.ndarray, done: np.ndarray):
        """(allowed, post automaton states, accomplished flags) of a batch: not allowed when
        a configuration is not (obstacles, kept predicates) or a safe task fails."""
        R = len(cells)
        ok = np.ones(R, dtype=bool)
        pq, pd = np.empty_like(qs), done.copy()
        if not R:
            return ok, pq, pd
        for m, a in enumerate(self.members):
            self.current[a] = self.unravel(cells[:, m])
        for j, a in enumerate(self.tasks):
            lab, allowed = self.labelers[a](t, cells[:, self.pos[a]])
            aut = self.automata[a]
            p = np.asarray(aut.delta)[qs[:, j], np.asarray(lab, dtype=np.int64)]
            acc = np.isin(p, self.acc[j])
            ok &= np.asarray(allowed, dtype=bool)
            if aut.acceptance is Acceptance.SAFE:
                ok &= acc
            pq[:, j], pd[:, j] = p, pd[:, j] | acc
        return ok, pq, pd

    def posts(self, cells: np.ndarray, known: Known, t: int):
        """Per member, (counts (R,), starts (R,), flat successor cells) of a batch."""
        R, n = len(cells), self.grid.dimension
        out = []
        for a in self.members:
            ab = self.abs_[a]
            cfg = np.empty((R, ab.n_members, n), dtype=np.int64)
            for m, b in enumerate(ab.order):
                k = self.pos.get(b)
                cfg[:, m] = self.unravel(cells[:, k]) if k is not None else np.asarray(known[b][t])
            counts, rows = ab.posts_flat(cfg)
            flat = np.asarray(self.grid.ravel(rows), dtype=np.int64).reshape(-1)
            out.append((counts, np.cumsum(counts) - counts, flat))
        return out

    @staticmethod
    def count(per) -> float:
        """The number of joint successors of a batch (floats: no overflow)."""
        return float(np.prod([c.astype(np.float64) for c, _, _ in per], axis=0).sum())

    @staticmethod
    def widest(per) -> float:
        """The most joint successors of one row of a batch (floats: no overflow)."""
        if not per or not len(per[0][0]):
            return 0.0
        return float(np.prod([c.astype(np.float64) for c, _, _ in per], axis=0).max())

    @staticmethod
    def chunks(per, size: int = 1 << 18) -> list[tuple[int, int]]:
        """Consecutive row ranges of a batch with about ``size`` joint successors each."""
        tot = np.cumsum(np.prod([c for c, _, _ in per], axis=0))
        out, r0 = [], 0
        while r0 < len(tot):
            base = tot[r0 - 1] if r0 else 0
            r1 = max(int(np.searchsorted(tot, base + size, side="right")), r0 + 1)
            out.append((r0, r1))
            r0 = r1
        return out

    @staticmethod
    def product(per, rows: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(source row, successor cells (S, members)): each row's product of the members'
        successor lists, in itertools.product's order (the last member fastest); the rows
        ``rows`` = (r0, r1) of the batch only when given (source rows counted from r0)."""
        if rows is not None:
            per = [(c[rows[0] : rows[1]], s[rows[0] : rows[1]], f) for c, s, f in per]
        R = len(per[0][0]) if per else 0
        src = np.arange(R, dtype=np.int64)
        pos = np.zeros((R, 0), dtype=np.int64)  # the successor list positions so far
        for c, s, _ in per:  # the first member slowest: expand each row by the next list
            cnt = c[src]
            at = np.repeat(np.cumsum(cnt) - cnt, cnt)
            src, pos = np.repeat(src, cnt), np.repeat(pos, cnt, axis=0)
            pos = np.concatenate([pos, (np.arange(len(src)) - at + s[src])[:, None]], axis=1)
        out = np.empty((len(src), len(per)), dtype=np.int64)
        for a, (_, _, flat) in enumerate(per):
            out[:, a] = flat[pos[:, a]]
        return src, out


class _Keys:
    """Joint states as packed int64 keys (mixed radix; an exact byte key when the radix
    does not fit), with their ids in first-seen order."""

    def __init__(self, radix: Sequence[int]) -> None:
        self.packed = math.prod(radix) < PACKED
        w = [math.prod(radix[k + 1 :]) for k in range(len(radix))]
        self.weights = np.array(w, dtype=np.int64) if self.packed else None
        self.radix = np.array(radix, dtype=np.int64) if self.packed else None
        self.sorted = np.zeros(0, dtype=np.int64)
        self.ids = np.zeros(0, dtype=np.int64)
        self.table: dict[bytes, int] = {}
        self.n = 0

    def key(self, rows: np.ndarray) -> np.ndarray:
        if self.weights is not None:
            return rows @ self.weights
        return np.array([r.tobytes() for r in np.ascontiguousarray(rows)], dtype=object)

    def successors(
        self, per, rng: tuple[int, int] | None, lead: np.ndarray, trail: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """The joint successors of a batch's rows (``rng`` of them; lead and trail the
        columns before and after the cells, per source row) without building every row:
        (source row of each successor, the keys of the distinct ones, their first
        occurrences in order, every successor's rank among them, the distinct rows).
        Packed keys are summed member by member as the product expands (the order of
        :meth:`_Space.product`) and the distinct rows decoded from them."""
        if rng is not None:
            lead, trail = lead[rng[0] : rng[1]], trail[rng[0] : rng[1]]
        k = len(per)
        if self.weights is None:
            src, nc = _Space.product(per, rng)
            key = self.key(np.concatenate([lead[src], nc, trail[src]], axis=1))
        else:
            w, a = self.weights, lead.shape[1]
            rest = np.concatenate([lead, trail], axis=1) @ np.concatenate([w[:a], w[a + k :]])
            src = np.arange(len(lead), dtype=np.int64)
            key = rest
            for m, (c, s, flat) in enumerate(per):
                if rng is not None:
                    c, s = c[rng[0] : rng[1]], s[rng[0] : rng[1]]
                cnt = c[src]
                at = np.arange(int(cnt.sum()), dtype=np.int64) - np.repeat(
                    np.cumsum(cnt) - cnt, cnt
                )
                src = np.repeat(src, cnt)
                key = np.repeat(key, cnt) + flat[at + s[src]] * w[a + m]
        first, inv = self.first(key)
        return src, key[first], first, inv, self.rows(key[first], lead, trail, src[first], k)

    def rows(self, key, lead, trail, src, k: int) -> np.ndarray:
        """The rows of distinct keys: decoded (packed), else their bytes read back."""
        if self.weights is None:
            width = lead.shape[1] + k + trail.shape[1]
            flat = b"".join(key.tolist())
            return np.frombuffer(flat, dtype=np.int64).reshape(-1, width).copy()
        return (key[:, None] // self.weights) % self.radix

    def first(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(index of the first occurrence of each distinct key, in order; its inverse)."""
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        return first[order], rank[inv.reshape(-1)]

    def lookup(self, key: np.ndarray) -> np.ndarray:
        """The ids of keys already known, -1 for the new ones."""
        if self.weights is None:
            return np.array([self.table.get(k, -1) for k in key], dtype=np.int64)
        pos = np.searchsorted(self.sorted, key)
        pos = np.minimum(pos, max(len(self.sorted) - 1, 0))
        hit = (self.sorted[pos] == key) if len(self.sorted) else np.zeros(len(key), bool)
        return np.where(hit, self.ids[pos] if len(self.ids) else -1, -1)

    def add(self, key: np.ndarray) -> np.ndarray:
        """Give new distinct keys the next ids (in order)."""
        new = np.arange(self.n, self.n + len(key), dtype=np.int64)
        if self.weights is None:
            self.table.update(zip(key.tolist(), new.tolist(), strict=True))
        else:
            keys, ids = np.concatenate([self.sorted, key]), np.concatenate([self.ids, new])
            o = np.argsort(keys, kind="stable")
            self.sorted, self.ids = keys[o], ids[o]
        self.n += len(key)
        return new


def plan_joint(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, np.ndarray],
    start: Mapping[str, Sequence[int]],
    known: Known,
    K: int,
    budget: int = JOINT_BUDGET,
) -> JointPlan:
    """The joint plan of the component ``members`` (module docstring).  ``labelers[a](t,
    flat own cells)`` gives (labels, allowed) of task agent a with its members' cells read
    from ``current`` (which this function fills with each batch's cells)."""
    bad = [a for a, aut in automata.items() if aut.acceptance not in JOINT_ACCEPTANCE]
    if bad:
        return JointPlan(
            "unsupported", {}, {}, [], f"joint plans take reach and safe tasks only: {bad}"
        )
    sp = _Space(abs_, list(members), automata, labelers, current)
    k, T = len(members), len(sp.tasks)
    cells, qs, done = sp.start(start)
    parent = np.full(1, -1, dtype=np.int64)
    keys = _Keys([sp.grid.n_cells] * len(members) + _task_radix(sp))
    layers: list[tuple[np.ndarray, ...]] = []  # per step: the allowed states and their posts
    for t in range(K + 1):
        ok, pq, pd = sp.check(t, cells, qs, done)
        layers.append((cells[ok], qs[ok], done[ok], pq[ok], pd[ok], parent[ok]))
        if t == K:
            break
        per = sp.posts(cells[ok], known, t)
        count = sp.count(per)
        if count > budget:
            why = (
                f"about {int(count):,} joint successors at step {t + 1}, above {budget:,} "
                f"(at most {joint_estimate(sp.grid, members, automata):,} joint states)"
            )
            return JointPlan("budget", {}, {}, [len(x[0]) for x in layers], why)
        trail = np.concatenate([layers[-1][3], layers[-1][4]], axis=1).astype(np.int64)
        lead = np.zeros((len(trail), 0), np.int64)
        src, _, first, _, rows = keys.successors(per, None, lead, trail)
        cells, qs, done = rows[:, :k], rows[:, k : k + T], rows[:, k + T :].astype(bool)
        parent = src[first]
    return _extract(layers, K, sp)


def _task_radix(sp: _Space) -> list[int]:
    return [sp.automata[a].n_states for a in sp.tasks] + [2] * len(sp.tasks)


def _extract(layers: Sequence[tuple[np.ndarray, ...]], K: int, sp: _Space) -> JointPlan:
    """The least accepting joint state of step K (lexicographic in (cells, automaton
    states, flags)) and its path back (found), or infeasible when no joint state of step K
    accomplishes every reach task (exhaustive)."""
    sizes = [len(x[0]) for x in layers]
    cells, qs, done, _pq, pd, _ = layers[K]
    safe = np.array([sp.automata[a].acceptance is Acceptance.SAFE for a in sp.tasks], bool)
    final = np.flatnonzero(np.all(pd | safe, axis=1)) if len(cells) else np.zeros(0, np.int64)
    if not len(final):
        return JointPlan(
            "infeasible", {}, {}, sizes, "no joint path within the horizon (exhaustive)"
        )
    cols = np.concatenate([cells, qs, done.astype(np.int64)], axis=1)
    best = int(final[np.lexsort(cols[final].T[::-1])[0]])
    path = [best]
    for t in range(K, 0, -1):
        path.append(int(layers[t][5][path[-1]]))
    path.reverse()
    planned = {
        a: [sp.unravel(layers[t][0][[r], m])[0].tolist() for t, r in enumerate(path)]
        for m, a in enumerate(sp.members)
    }
    states = {
        a: [int(layers[t][1][r, j]) for t, r in enumerate(path)] for j, a in enumerate(sp.tasks)
    }
    return JointPlan("found", planned, states, sizes)


def plan_joint_lasso(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, np.ndarray],
    start: Mapping[str, Sequence[int]],
    outside: Mapping[str, Lasso],
    K: int,
    budget: int = JOINT_BUDGET,
) -> JointPlan:
    """A joint lasso of the component ``members`` (module docstring); ``outside`` the lassos
    of the agents outside it that its members see, ``labelers`` read them at the phase.
    Nodes are numbered in the order they are first met, a phase's wave at a time."""
    clock = Clock.of(list(outside.values()))
    sp = _Space(abs_, list(members), automata, labelers, current)
    c0, q0, d0 = sp.start(start)
    keys = _Keys([clock.n_phases] + [sp.grid.n_cells] * len(members) + _task_radix(sp))
    nodes = [np.concatenate([[[0]], c0, q0, d0], axis=1).astype(np.int64)]
    keys.add(keys.key(nodes[0]))
    k, T = len(members), len(sp.tasks)
    posts: list[tuple[np.ndarray, ...]] = []  # (ids, allowed, post q, post flags)
    edges: list[tuple[np.ndarray, np.ndarray]] = []
    pending: dict[int, list[np.ndarray]] = {0: [np.zeros(1, dtype=np.int64)]}
    while pending:
        p = min(pending)
        ids = np.concatenate(pending.pop(p))
        nodes = [np.concatenate(nodes)]
        rows = nodes[0][ids]
        cells, qs, done = rows[:, 1 : 1 + k], rows[:, 1 + k : 1 + k + T], rows[:, 1 + k + T :]
        ok, pq, pd = sp.check(p, cells, qs, done.astype(bool))
        posts.append((ids, ok, pq, pd))
        per = sp.posts(cells[ok], outside, p)
        # one state's successors are distinct joint states (distinct member cells, the same
        # phase and automaton part), so a state with more of them than the budget leaves is
        # a certain refusal -- decided in floats before any product array is built
        widest = sp.widest(per)
        if keys.n + widest > budget:
            seen = int(min(keys.n + widest, 2**62))
            return _refused(sp, clock, seen, budget, "reachable: one state's successors alone")
        q, live = clock.next(p), ids[ok]
        lead = np.full((len(live), 1), q, dtype=np.int64)
        trail = np.concatenate([pq[ok], pd[ok]], axis=1).astype(np.int64)
        for r0, r1 in sp.chunks(per):  # in order: the numbering of a whole wave
            src, key, _, inv, rows = keys.successors(per, (r0, r1), lead, trail)
            src += r0
            known = keys.lookup(key)
            fresh = known < 0
            if keys.n + int(fresh.sum()) > budget:
                return _refused(sp, clock, keys.n + int(fresh.sum()), budget)
            known[fresh] = keys.add(key[fresh])
            nodes.append(rows[fresh])
            if fresh.any():
                pending.setdefault(q, []).append(known[fresh])
            edges.append((live[src], known[inv]))
    return _joint_lasso(np.concatenate(nodes), posts, edges, sp, clock, K)


def _refused(
    sp: _Space, clock: Clock, seen: int, budget: int, how: str = "reachable ones enumerated"
) -> JointPlan:
    """The refusal of a joint lasso above the budget: certain (``seen`` reachable joint
    states enumerated), with the upper bound :func:`joint_estimate`."""
    bound = joint_estimate(sp.grid, sp.members, sp.automata, clock.n_phases)
    why = (
        f"more than {budget:,} joint states ({seen:,} {how}; at most "
        f"{bound:,} = {sp.grid.n_cells:,}^{len(sp.members)} joint cells x {clock.n_phases} "
        f"phases x the automaton states and flags)"
    )
    return JointPlan("budget", {}, {}, [seen], why)


def _joint_lasso(nodes, posts, edges, sp: _Space, clock: Clock, K: int) -> JointPlan:
    """The lasso search on the built joint product, and the members' cells from it."""
    n, k, T = len(nodes), len(sp.members), len(sp.tasks)
    base = np.zeros(n, dtype=bool)
    pq = np.zeros((n, T), dtype=np.int64)
    pd = np.zeros((n, T), dtype=bool)
    for ids, ok, q, d in posts:
        base[ids], pq[ids], pd[ids] = ok, q, d
    src = np.concatenate([e[0] for e in edges]) if edges else np.zeros(0, np.int64)
    dst = np.concatenate([e[1] for e in edges]) if edges else np.zeros(0, np.int64)
    order = np.argsort(src, kind="stable")
    idx = dst[order].astype(np.int64)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n))]).astype(np.int64)
    core = base.copy()
    buchi = []
    for j, a in enumerate(sp.tasks):
        acc = base & np.isin(pq[:, j], sp.acc[j])
        kind = sp.automata[a].acceptance
        if kind is Acceptance.CO_BUCHI:
            core &= acc
        elif kind is Acceptance.REACH:
            core &= base & pd[:, j]
        elif kind is Acceptance.BUCHI:
            buchi.append(acc)
    found = find_lasso(indptr, idx, base, core, buchi, 0)
    if found is None:
        why = f"no joint lasso satisfies every task on the product of {n:,} states (exhaustive)"
        return JointPlan("infeasible", {}, {}, [n], why, None, (n, len(idx)))
    prefix, cycle = found
    run = nodes[np.array(prefix + cycle, dtype=np.int64)]
    assert all(int(r[0]) == clock.phase(t) for t, r in enumerate(run))  # time-consistent
    lassos = {}
    for m, a in enumerate(sp.members):
        cells = [tuple(int(v) for v in c) for c in sp.unravel(run[:, 1 + m])]
        lassos[a] = Lasso(tuple(cells[: len(prefix)]), tuple(cells[len(prefix) :]))
    planned = {a: x.unrolled(K) for a, x in lassos.items()}
    states = {a: [int(v) for v in run[:, 1 + k + j]] for j, a in enumerate(sp.tasks)}
    return JointPlan("found", planned, states, [n], "", lassos, (n, len(idx)))
