"""LTLf formulas in negation normal form to minimal DFAs: progression, exploration, minimization.

The engine behind :func:`symabs.spec.temporal_logic.to_dfa` (the paper's Introduction: "the
automatic synthesis of discrete plans that guarantee satisfaction of the high level
specifications"; the DFA is the task automaton of the product with the transition systems of
Definition ``individual:ts``).  It knows nothing of the text syntax: it receives a formula as an
interned table (:class:`NNF`) whose nodes are in negation normal form.

**States are formulas.**  A state is a positive Boolean combination, kept in disjunctive normal
form, of *obligations on the rest of the trace*: a leaf ``X phi`` ("there is a next position and
from it phi holds") or ``N phi`` ("if there is a next position, phi holds from it").  Reading a
letter ``s`` replaces each leaf by the *progression* of ``phi`` through ``s`` (Bacchus and
Kabanza's progression, the derivative construction of LTLf automata of De Giacomo and Vardi
2013), by the one-step unfoldings::

    F phi   = phi | X F phi              G phi   = phi & N G phi
    phi U psi = psi | (phi & X(phi U psi))   phi R psi = psi & (phi | N(phi R psi))

A state accepts iff the trace may end there: some cube has only ``N`` leaves.  Every leaf is an
``X`` or ``N`` of a subformula of the input, so there are finitely many states; the explicit
automaton is then minimized (Moore's partition refinement) and renumbered canonically (breadth
first from the initial state, letters in increasing order), so two formulas with the same
language over the same letters give identical arrays.

Examples
--------
>>> t = NNF()
>>> a = t.literal(0, True)
>>> delta, accepting, initial = build(t, t.unary(Kind.EVENTUALLY, a), 1)   # F a
>>> delta.tolist(), sorted(accepting), initial
([[0, 1], [1, 1]], [1], 0)
>>> g = t.unary(Kind.ALWAYS, a)                                             # G a
>>> delta, accepting, initial = build(t, t.junction(Kind.OR, [g, g]), 1)
>>> delta.tolist(), sorted(accepting)
([[1, 2], [1, 1], [1, 2]], [2])
>>> minimize(delta, accepting, initial)[0].tolist()   # already minimal, renumbered
[[1, 2], [1, 1], [1, 2]]
"""

from __future__ import annotations

import time
from collections.abc import Callable
from enum import IntEnum

import numpy as np

from ..core.errors import ResourceRefusal

__all__ = ["Kind", "NNF", "MAX_STATES", "build", "minimize"]

#: The default bound on the number of states explored before minimization.
MAX_STATES = 50_000

Cube = frozenset[int]  # a conjunction of leaves; leaf = 2 * node + (1 if X else 0 for N)
DNF = frozenset[Cube]  # a disjunction of cubes
TOP: DNF = frozenset({frozenset()})
BOTTOM: DNF = frozenset()


class Kind(IntEnum):
    """The node kinds of a formula in negation normal form."""

    TRUE = 0
    FALSE = 1
    LITERAL = 2  # (proposition index, 1 positive / 0 negated)
    AND = 3
    OR = 4
    NEXT = 5  # strong next X
    WEAK_NEXT = 6  # weak next N
    EVENTUALLY = 7
    ALWAYS = 8
    UNTIL = 9
    RELEASE = 10


class NNF:
    """An interned table of formula nodes in negation normal form (hash consing).

    Each node is ``(kind, args)``; equal nodes get one index.  Conjunctions and disjunctions
    are flattened, sorted, deduplicated and simplified with ``true``/``false``.

    Examples
    --------
    >>> t = NNF()
    >>> a, b = t.literal(0, True), t.literal(1, True)
    >>> t.junction(Kind.AND, [b, a, t.true, a]) == t.junction(Kind.AND, [a, b])
    True
    >>> t.junction(Kind.OR, [a, t.true]) == t.true
    True
    """

    def __init__(self) -> None:
        self.nodes: list[tuple[Kind, tuple[int, ...]]] = []
        self._index: dict[tuple[Kind, tuple[int, ...]], int] = {}
        self.true = self._intern(Kind.TRUE, ())
        self.false = self._intern(Kind.FALSE, ())

    def _intern(self, kind: Kind, args: tuple[int, ...]) -> int:
        key = (kind, args)
        found = self._index.get(key)
        if found is None:
            found = self._index[key] = len(self.nodes)
            self.nodes.append(key)
        return found

    def literal(self, prop: int, positive: bool) -> int:
        """The node of ``p_prop`` (``positive``) or ``!p_prop``."""
        return self._intern(Kind.LITERAL, (prop, int(positive)))

    def unary(self, kind: Kind, child: int) -> int:
        """``X``, ``N``, ``F`` or ``G`` of a node."""
        return self._intern(kind, (child,))

    def binary(self, kind: Kind, left: int, right: int) -> int:
        """``left U right`` or ``left R right``."""
        return self._intern(kind, (left, right))

    def junction(self, kind: Kind, children: list[int]) -> int:
        """The conjunction (``Kind.AND``) or disjunction (``Kind.OR``) of nodes."""
        unit, zero = (self.true, self.false) if kind is Kind.AND else (self.false, self.true)
        flat: set[int] = set()
        for c in children:
            ck, cargs = self.nodes[c]
            if ck is kind:
                flat.update(cargs)
            elif c != unit:
                flat.add(c)
        if zero in flat:
            return zero
        if not flat:
            return unit
        if len(flat) == 1:
            return next(iter(flat))
        return self._intern(kind, tuple(sorted(flat)))


def _cube(leaves: set[int] | frozenset[int]) -> Cube:
    """A cube without the ``N phi`` implied by an ``X phi`` beside it."""
    return frozenset(leaf for leaf in leaves if leaf & 1 or (leaf | 1) not in leaves)


def _implies(b: Cube, a: Cube) -> bool:
    """Whether cube ``b`` implies cube ``a`` (each leaf of ``a`` follows from one of ``b``)."""
    return all(leaf in b or (not leaf & 1 and (leaf | 1) in b) for leaf in a)


def _reduce(cubes: set[Cube]) -> DNF:
    """A DNF without the cubes absorbed by a weaker one.

    A cube implies only cubes with at most as many leaves, and among those of its size only
    ones with fewer ``X`` leaves (or itself), so visiting cubes by (size, number of ``X``
    leaves) meets every weaker cube before the cubes it absorbs."""
    ordered = sorted(cubes, key=lambda c: (len(c), sum(leaf & 1 for leaf in c)))
    kept: list[Cube] = []
    for c in ordered:
        if not any(_implies(c, k) for k in kept):
            kept.append(c)
    return frozenset(kept)


def _or(x: DNF, y: DNF) -> DNF:
    if not x or x == y:  # both reduced: nothing to absorb
        return y
    if not y:
        return x
    return _reduce(set(x) | set(y))


def _and(x: DNF, y: DNF) -> DNF:
    if not x or not y:
        return BOTTOM
    if x == TOP:
        return y
    if y == TOP:
        return x
    return _reduce({_cube(cx | cy) for cx in x for cy in y})


class _Progression:
    """Progression of nodes and states through letters (bitmasks over the propositions)."""

    def __init__(self, table: NNF) -> None:
        self.table = table
        self._memo: dict[tuple[int, int], DNF] = {}
        self._mentions: dict[int, int] = {}
        self._state_mentions: dict[DNF, int] = {}

    def mentions(self, n: int) -> int:
        """The bitmask of the propositions that occur in node ``n`` (memoized)."""
        found = self._mentions.get(n)
        if found is None:
            kind, args = self.table.nodes[n]
            if kind is Kind.LITERAL:
                found = 1 << args[0]
            else:
                found = 0
                for c in args:
                    found |= self.mentions(c)
            self._mentions[n] = found
        return found

    def state_mentions(self, s: DNF) -> int:
        """The propositions a state's obligations mention: the only bits its successor reads."""
        found = self._state_mentions.get(s)
        if found is None:
            found = 0
            for cube in s:
                for leaf in cube:
                    found |= self.mentions(leaf >> 1)
            self._state_mentions[s] = found
        return found

    def node(self, n: int, letter: int) -> DNF:
        """The obligations on the rest of the trace for node ``n`` to hold here, at ``letter``."""
        key = (n, letter & self.mentions(n))  # the other bits do not matter
        found = self._memo.get(key)
        if found is None:
            found = self._memo[key] = self._step(n, letter)
        return found

    def _step(self, n: int, letter: int) -> DNF:
        kind, args = self.table.nodes[n]
        if kind is Kind.TRUE:
            return TOP
        if kind is Kind.FALSE:
            return BOTTOM
        if kind is Kind.LITERAL:
            return TOP if bool(letter >> args[0] & 1) == bool(args[1]) else BOTTOM
        if kind is Kind.AND or kind is Kind.OR:
            combine: Callable[[DNF, DNF], DNF] = _and if kind is Kind.AND else _or
            acc = TOP if kind is Kind.AND else BOTTOM
            for c in args:
                acc = combine(acc, self.node(c, letter))
            return acc
        if kind is Kind.NEXT:
            return frozenset({frozenset({2 * args[0] + 1})})
        if kind is Kind.WEAK_NEXT:
            return frozenset({frozenset({2 * args[0]})})
        again_x = frozenset({frozenset({2 * n + 1})})  # X(this node)
        again_n = frozenset({frozenset({2 * n})})  # N(this node)
        if kind is Kind.EVENTUALLY:
            return _or(self.node(args[0], letter), again_x)
        if kind is Kind.ALWAYS:
            return _and(self.node(args[0], letter), again_n)
        left, right = self.node(args[0], letter), self.node(args[1], letter)
        if kind is Kind.UNTIL:
            return _or(right, _and(left, again_x))
        assert kind is Kind.RELEASE, kind
        return _and(right, _or(left, again_n))

    def state(self, s: DNF, letter: int) -> DNF:
        """The successor of a state: each leaf ``X phi``/``N phi`` progressed as ``phi``."""
        out: DNF = BOTTOM
        for cube in s:
            acc = TOP
            for leaf in cube:
                acc = _and(acc, self.node(leaf >> 1, letter))
                if not acc:
                    break
            out = _or(out, acc)
        return out


def _accepting(s: DNF) -> bool:
    """The trace may end in state ``s``: some cube has only weak (``N``) leaves."""
    return any(not any(leaf & 1 for leaf in cube) for cube in s)


def build(
    table: NNF,
    root: int,
    n_props: int,
    *,
    max_states: int = MAX_STATES,
    max_seconds: float | None = None,
) -> tuple[np.ndarray, frozenset[int], int]:
    """The reachable DFA of node ``root`` over letters ``0 .. 2**n_props - 1``.

    The initial state is ``X root`` (LTLf is evaluated on non-empty traces, so the empty trace
    is rejected).  A state's successors are computed once per letter of the propositions its
    obligations mention (the other bits cannot change them) and spread over the row.  Returns
    ``(delta, accepting, initial)`` with ``delta[q, letter]``; raises
    :class:`~symabs.core.errors.ResourceRefusal` past ``max_states`` states or, with the
    estimate of the whole exploration, past ``max_seconds``.
    """
    prog = _Progression(table)
    n_letters = 1 << n_props
    letters = np.arange(n_letters)
    start: DNF = frozenset({frozenset({2 * root + 1})})
    index: dict[DNF, int] = {start: 0}
    states: list[DNF] = [start]
    rows: list[np.ndarray] = []
    t0 = time.perf_counter()
    while len(rows) < len(states):
        s = states[len(rows)]
        used = prog.state_mentions(s)
        values = np.zeros(n_letters, dtype=np.int32)
        sub = 0
        while True:  # every submask of ``used``, in increasing order from 0
            t = prog.state(s, sub)
            q = index.get(t)
            if q is None:
                if len(states) >= max_states:
                    raise ResourceRefusal(
                        "the automaton of this formula",
                        0,
                        0,
                        f"refusing the automaton of this formula: it has more than "
                        f"{max_states:,} states before minimization (the limit)",
                    )
                q = index[t] = len(states)
                states.append(t)
            values[sub] = q
            sub = (sub - used) & used
            if sub == 0:
                break
        rows.append(values[letters & used])
        if max_seconds is not None and len(rows) % 64 == 0:
            _check_time(t0, max_seconds, len(rows), len(states))
    delta = np.array(rows, dtype=np.int32).reshape(len(states), n_letters)
    accepting = frozenset(q for q, s in enumerate(states) if _accepting(s))
    return delta, accepting, 0


def _check_time(t0: float, max_seconds: float, done: int, found: int) -> None:
    """Refuse once the exploration has used its budget; the estimate scales the time spent
    by the states found over the states expanded (a lower bound: more may be found)."""
    spent = time.perf_counter() - t0
    if spent > max_seconds:
        raise ResourceRefusal.time(
            f"the automaton of this formula (at least {found:,} states, {done:,} expanded)",
            spent * found / done,
            max_seconds,
        )


def minimize(
    delta: np.ndarray, accepting: frozenset[int], initial: int
) -> tuple[np.ndarray, frozenset[int], int]:
    """The minimal complete DFA of a complete DFA, canonically numbered.

    Unreachable states are dropped; equivalent states merged by Moore's partition refinement
    (blocks split by acceptance, then by the blocks of their successors until stable); states
    are numbered breadth first from the initial one (which becomes 0), letters in increasing
    order.  Returns ``(delta, accepting, initial)``.
    """
    delta = np.asarray(delta)
    reach = _reachable(delta, initial)
    delta, initial = _restrict(delta, reach, initial)
    kept = set(reach.tolist())
    accepting = frozenset(int(np.searchsorted(reach, q)) for q in accepting if q in kept)
    n = delta.shape[0]
    blocks = np.zeros(n, dtype=np.int64)
    blocks[list(accepting)] = 1
    count = len(np.unique(blocks))
    while True:
        signature = np.column_stack([blocks, blocks[delta]])
        _, inverse = np.unique(signature, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        new_count = int(inverse.max()) + 1
        blocks = inverse
        if new_count == count:
            break
        count = new_count
    quotient = np.empty((count, delta.shape[1]), dtype=np.int64)
    quotient[blocks] = blocks[delta]
    acc_blocks = {int(blocks[q]) for q in accepting}
    order = _bfs_order(quotient, int(blocks[initial]))
    rank = np.empty(count, dtype=np.int64)
    rank[order] = np.arange(count)
    canon = rank[quotient[order]].astype(np.int32)
    return canon, frozenset(int(rank[b]) for b in acc_blocks), 0


def _reachable(delta: np.ndarray, initial: int) -> np.ndarray:
    """The sorted states reachable from ``initial``."""
    seen = np.zeros(delta.shape[0], dtype=bool)
    seen[initial] = True
    frontier = np.array([initial])
    while frontier.size:
        nxt = np.unique(delta[frontier].reshape(-1))
        nxt = nxt[~seen[nxt]]
        seen[nxt] = True
        frontier = nxt
    return np.flatnonzero(seen)


def _restrict(delta: np.ndarray, keep: np.ndarray, initial: int) -> tuple[np.ndarray, int]:
    """The transition table on the states ``keep`` (closed under delta), renumbered."""
    new = np.full(delta.shape[0], -1, dtype=np.int64)
    new[keep] = np.arange(keep.size)
    return new[delta[keep]], int(new[initial])


def _bfs_order(delta: np.ndarray, initial: int) -> list[int]:
    """The states in breadth-first order from ``initial``, successors by increasing letter."""
    order, seen = [initial], {initial}
    for q in order:
        for t in delta[q].tolist():
            if t not in seen:
                seen.add(t)
                order.append(t)
    return order
