"""Objectives as task automata: what a synthesised controller of one agent guarantees.

Every objective of ``[tasks]`` (:class:`symabs.spec.tasks.Objective`) is compiled to a
deterministic :class:`TaskAutomaton` over propositions on the agent's m-cell configuration
(Definition 3.15 individual:ts: the configuration is the action of TS_i), with an
:class:`Acceptance` condition on its states:

* ``reach``: eventually inside the region (waypoints first, in order): REACH;
* ``reach_and_stay`` (and a legacy ``goal``): eventually always inside: CO_BUCHI;
* ``safe``: always inside: SAFE;
* ``reach_avoid``: inside the target before any cell meeting an avoided region: REACH;
* ``patrol``: each region visited infinitely often, a round counter: BUCHI;
* ``ltl``: the DFA of an LTLf formula (:mod:`symabs.spec.temporal_logic`), read on the
  finite prefixes of the infinite run, by the class of its language
  (:attr:`symabs.spec.temporal_logic.DFA.language`): co-safe (extension closed) -> REACH
  (some prefix satisfies it); safety (prefix closed, a rejecting trap) -> SAFE (every
  prefix does); neither -> CO_BUCHI (every prefix from some step on does: ``F goal & G
  !wall`` is "reach goal and never meet wall", ``X G a`` is "a from the second
  configuration on").  The co-Buchi reading is the one of all three classes (on the other
  two it coincides with theirs), so no formula is scored by a weaker condition than it
  states: ``G band`` is never "won" by an initial cell in band.

The automaton reads the label of every configuration of the run, the initial one included:
in the product state ``(l, q)`` the automaton has read the labels *before* ``l``; its state
after reading ``l`` is ``p = delta[q, label(l)]`` and the acceptance is decided on ``p``.
Regions are propositions on the agent's own cell (targets: the cell lies *inside*; avoided
regions: the cell *meets* it, exact, :meth:`symabs.spec.tasks.Region.mask`), predicates on
the cells of two members (:class:`symabs.spec.tasks.Distance`); in an ``ltl`` formula each
occurrence is read by its polarity (:func:`polarised`: a negated region is ``R.meets``).

Examples
--------
>>> from symabs.spec.tasks import Objective, ObjectiveKind, Region
>>> a, b = Region("a", "cells", cells=((0,),)), Region("b", "cells", cells=((3,),))
>>> aut = compile_objective(Objective(ObjectiveKind.PATROL, "t", (a, b)), {})
>>> aut.acceptance.value, aut.n_states, aut.propositions
('buchi', 3, ('patrol[0]', 'patrol[1]'))
>>> [aut.step(0, {"patrol[0]"}), aut.step(1, {"patrol[1]"}), aut.step(2, set())]
[1, 2, 0]
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..core.errors import SpecError
from ..spec.tasks import Distance, Objective, ObjectiveKind, Region
from ..spec.temporal_logic import Language

__all__ = [
    "Acceptance",
    "Proposition",
    "TaskAutomaton",
    "compile_objective",
    "polarised",
    "MEETS",
    "ltl_acceptance",
]

#: The name of the proposition "the own cell meets R" (a negated occurrence of R).
MEETS = "{}.meets"


class Acceptance(StrEnum):
    """The acceptance condition on the automaton states after each configuration."""

    REACH = "reach"  # some step's state is accepting (least fixed point)
    SAFE = "safe"  # every step's state is accepting (greatest fixed point)
    CO_BUCHI = "co-buchi"  # from some step on, every state is accepting (nested)
    BUCHI = "buchi"  # infinitely many steps with an accepting state (nested)


@dataclass(frozen=True)
class Proposition:
    """A named proposition: the own cell inside (``meets`` False) or meeting a region, or
    a relative predicate on two members' cells."""

    name: str
    source: Region | Distance
    meets: bool = False


@dataclass(frozen=True)
class TaskAutomaton:
    """A deterministic automaton over the bitmasks of ``propositions`` (bit k: proposition k
    holds): ``delta[q, mask]``, the initial state and the accepting states."""

    propositions: tuple[str, ...]
    sources: tuple[Proposition, ...]
    delta: np.ndarray
    initial: int
    accepting: frozenset[int]
    acceptance: Acceptance

    @property
    def n_states(self) -> int:
        return int(self.delta.shape[0])

    def mask(self, true_props: Collection[str]) -> int:
        return sum(1 << k for k, p in enumerate(self.propositions) if p in true_props)

    def step(self, q: int, true_props: Collection[str]) -> int:
        """The state after reading one label (the names of the true propositions)."""
        return int(self.delta[q, self.mask(true_props)])

    @property
    def forever(self) -> bool:
        """The task must hold forever (safe, co-Buchi, Buchi): no finite run proves it, so a
        bounded (cooperative) plan of it is at most unknown (docs/synthesis.md "Modes")."""
        return self.acceptance is not Acceptance.REACH

    def accepting_mask(self) -> np.ndarray:
        """Boolean (n_states,): accepting states."""
        out = np.zeros(self.n_states, dtype=bool)
        out[list(self.accepting)] = True
        return out


def _table(n_q: int, n_p: int, step) -> np.ndarray:
    """delta[q, mask] = step(q, bits) for every state and bitmask."""
    out = np.empty((n_q, 1 << n_p), dtype=np.int64)
    for q in range(n_q):
        for m in range(1 << n_p):
            out[q, m] = step(q, [(m >> k) & 1 == 1 for k in range(n_p)])
    return out


def compile_objective(obj: Objective, names: Mapping[str, Region | Distance]) -> TaskAutomaton:
    """The task automaton of an objective; ``names`` are ``[tasks.regions]`` and
    ``[tasks.predicates]`` (the propositions of an ``ltl`` formula)."""
    k = obj.kind
    if k is ObjectiveKind.LTL:
        return _ltl(obj, names)
    if k is ObjectiveKind.PATROL:
        props = tuple(Proposition(f"patrol[{j}]", r) for j, r in enumerate(obj.targets))
        n = len(props)

        def patrol(q: int, bits: list[bool]) -> int:
            q = 0 if q == n else q
            return q + 1 if bits[q] else q

        return _automaton(props, _table(n + 1, n, patrol), {n}, Acceptance.BUCHI)
    if k is ObjectiveKind.SAFE:
        props = (Proposition("safe", obj.targets[0]),)
        delta = _table(2, 1, lambda q, b: 0 if q == 0 and b[0] else 1)
        return _automaton(props, delta, {0}, Acceptance.SAFE)
    if k is ObjectiveKind.REACH_AVOID:
        props = (
            Proposition("target", obj.targets[0]),
            *(Proposition(f"avoid[{j}]", r, meets=True) for j, r in enumerate(obj.avoid)),
        )

        def reach_avoid(q: int, b: list[bool]) -> int:
            if q != 0:
                return q
            return 2 if any(b[1:]) else (1 if b[0] else 0)

        return _automaton(props, _table(3, len(props), reach_avoid), {1}, Acceptance.REACH)
    # reach, reach_and_stay: the waypoints in order, then the target
    way = obj.waypoints
    props = (
        *(Proposition(f"waypoint[{j}]", r) for j, r in enumerate(way)),
        Proposition("target", obj.targets[0]),
    )
    W, stay = len(way), k is ObjectiveKind.REACH_AND_STAY

    def sequence(q: int, b: list[bool]) -> int:
        if q == W + 1 and not stay:
            return q
        q = min(q, W)
        while q < W and b[q]:
            q += 1
        return W + 1 if q == W and b[W] else q

    acc = Acceptance.CO_BUCHI if stay else Acceptance.REACH
    return _automaton(props, _table(W + 2, len(props), sequence), {W + 1}, acc)


def _automaton(props, delta, accepting, acceptance) -> TaskAutomaton:
    return TaskAutomaton(
        tuple(p.name for p in props), tuple(props), delta, 0, frozenset(accepting), acceptance
    )


def _ltl(obj: Objective, names: Mapping[str, Region | Distance]) -> TaskAutomaton:
    """The DFA of the formula (LTL over finite traces, :mod:`symabs.spec.temporal_logic`)."""
    try:
        from ..spec import temporal_logic
    except ImportError:  # pragma: no cover - the module lands from another branch
        raise SpecError(
            obj.field, obj.ltl, "ltl needs symabs.spec.temporal_logic, which this build lacks"
        ) from None
    import re

    text = obj.ltl or ""
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text))
    used = [n for n in names if n in words]  # the DFA's letters: only the names it mentions
    unknown = sorted(words - set(names) - temporal_logic.RESERVED)
    if unknown:
        raise SpecError(
            obj.field,
            obj.ltl,
            f"unknown proposition {unknown[0]!r}; the propositions are the names of "
            f"[tasks.regions] and [tasks.predicates]: {sorted(names)[:20]}",
        )
    try:
        formula, meets = polarised(temporal_logic.parse_ltl(text, used))
        dfa = temporal_logic.to_dfa(formula)
    except SpecError as exc:
        if exc.field == obj.field:
            raise
        raise SpecError(obj.field, obj.ltl, f"{exc.problem} (names: {sorted(names)[:20]})") from exc
    props = tuple(
        Proposition(p, names[meets[p]], meets=True) if p in meets else Proposition(p, names[p])
        for p in dfa.propositions
    )
    delta = np.asarray(dfa.delta, dtype=np.int64)
    return TaskAutomaton(
        tuple(dfa.propositions),
        props,
        delta,
        int(dfa.initial),
        frozenset(int(q) for q in dfa.accepting),
        ltl_acceptance(dfa.language),
    )


def ltl_acceptance(language: Language) -> Acceptance:
    """The acceptance of an ``ltl`` task by the class of its DFA's language (module docstring).

    Examples
    --------
    >>> from symabs.spec.temporal_logic import Language
    >>> [ltl_acceptance(c).value for c in Language]
    ['reach', 'safe', 'reach', 'co-buchi']
    """
    return {
        Language.CO_SAFE: Acceptance.REACH,
        Language.BOTH: Acceptance.REACH,
        Language.SAFETY: Acceptance.SAFE,
        Language.NEITHER: Acceptance.CO_BUCHI,
    }[language]


def polarised(formula):
    """The formula with every negated occurrence of a proposition ``R`` (its polarity in the
    negation normal form) renamed ``R.meets`` (:data:`MEETS`), and ``{R.meets: R}``.

    A proposition is evaluated on cells, not points: a positive occurrence of a region means
    "the cell lies inside R" and a negated one "the cell meets R" (so ``!R.meets``: the cell
    misses R), a distance predicate positively "every pair of points satisfies it" and
    negated "some pair does".  Each is then an under-approximation of the pointwise truth
    at its polarity, so a run of cells accepted by the result satisfies the formula at every
    point of its cells (docs/synthesis.md "Objectives").  ``->`` and ``<->`` are expanded
    (``a <-> b`` is ``(a & b) | (!a & !b)``: both polarities).

    Examples
    --------
    >>> from symabs.spec.temporal_logic import parse_ltl
    >>> f, meets = polarised(parse_ltl("F goal & G !bad", ["goal", "bad"]))
    >>> str(f), meets
    ('F goal & G !bad.meets', {'bad.meets': 'bad'})
    >>> f, meets = polarised(parse_ltl("a -> !(b U !a)", ["a", "b"]))
    >>> str(f), sorted(f.propositions)
    ('!a.meets | !(b.meets U !a)', ['a', 'a.meets', 'b.meets'])
    """
    from ..spec.temporal_logic import Formula, Node, Op

    meets: dict[str, str] = {}

    def join(op, parts):  # & and | flat (an operand with the same operator is spliced)
        return Node(op, tuple(x for a in parts for x in (a.args if a.op is op else (a,))))

    def walk(n, pos: bool):
        if n.op is Op.PROP:
            if pos:
                return n
            name = MEETS.format(n.name)
            meets[name] = n.name
            return Node(Op.PROP, (), name)
        if n.op is Op.NOT:
            return Node(Op.NOT, (walk(n.args[0], not pos),))
        if n.op is Op.IMPLIES:
            a, b = n.args
            return join(Op.OR, [Node(Op.NOT, (walk(a, not pos),)), walk(b, pos)])
        if n.op is Op.IFF:
            a, b = n.args
            both = join(Op.AND, [walk(a, pos), walk(b, pos)])
            neither = join(
                Op.AND, [Node(Op.NOT, (walk(a, not pos),)), Node(Op.NOT, (walk(b, not pos),))]
            )
            return join(Op.OR, [both, neither])
        if n.op in (Op.AND, Op.OR):
            return join(n.op, [walk(a, pos) for a in n.args])
        return Node(n.op, tuple(walk(a, pos) for a in n.args), n.name)

    node = walk(formula.node, True)
    used, stack = set(), [node]
    while stack:
        m = stack.pop()
        if m.op is Op.PROP:
            used.add(m.name)
        stack.extend(m.args)
    props = tuple(q for p in formula.propositions for q in (p, MEETS.format(p)) if q in used)
    return Formula(node, props, formula.text), meets
