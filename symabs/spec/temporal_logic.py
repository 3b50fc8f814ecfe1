"""Temporal-logic tasks: LTL over finite traces (LTLf), parsed and translated to minimal DFAs.

The paper builds its abstractions for "the automatic synthesis of discrete plans that guarantee
satisfaction of the high level specifications" (Introduction); the plans run on the
transition systems of Definition ``individual:ts`` and become feedback laws by Proposition
``discrete:transitions:result``.  A ``ltl = "..."`` task states such a specification over named
propositions (regions, relative predicates); :func:`parse_ltl` reads it with a restricted
parser (never ``eval`` or ``sympify``) and :func:`to_dfa` translates it to the minimal complete
:class:`DFA` whose language is the set of finite traces that satisfy it.  The synthesis plays on
the product of an agent's abstraction with that DFA.

**Semantics** (De Giacomo and Vardi, IJCAI 2013).  A trace is a non-empty finite sequence
``w = w_0 ... w_last`` of sets of true propositions; ``w, i |= phi`` at a position ``i``:

* ``p`` iff ``p in w_i``; ``!``, ``&``, ``|``, ``->``, ``<->`` as usual; ``true``, ``false``;
* ``X phi`` (strong next) iff ``i < last`` and ``w, i+1 |= phi``;
* ``N phi`` = ``WX phi`` (weak next) iff ``i = last`` or ``w, i+1 |= phi``;
* ``F phi`` iff ``phi`` holds at some ``j >= i``; ``G phi`` iff at every ``j >= i``;
* ``phi U psi`` iff ``psi`` holds at some ``j >= i`` and ``phi`` at every ``k`` in ``[i, j)``;
* ``phi R psi`` iff ``!(!phi U !psi)``.

A trace satisfies ``phi`` iff ``w, 0 |= phi``; the empty trace satisfies nothing (it is not
an LTLf trace; every run of an abstraction has at least its initial configuration).

**Precedence**, loosest first: ``<->``, ``->`` (both right associative: ``a -> b -> c`` is
``a -> (b -> c)``), ``|``, ``&``, then ``U`` and ``R`` (right associative), then the prefix
operators ``!``, ``X``, ``N``, ``WX``, ``F``, ``G`` (tightest).  So ``F a U b & c`` is
``((F a) U b) & c`` and ``G a -> F b`` is ``(G a) -> (F b)``; the binary temporal operators
bind tighter than the Boolean ones, as in Spot.  The operator words and ``true``/``false``
are reserved; a proposition is a name ``[A-Za-z_][A-Za-z0-9_]*`` from the list given.

Examples
--------
>>> f = parse_ltl("G(req -> F grant)", ["req", "grant"])
>>> str(f)
'G (req -> F grant)'
>>> d = to_dfa(f)
>>> d.n_states, d.accepts([{"req"}, set(), {"grant"}]), d.accepts([{"req"}, {"req"}])
(3, True, False)
>>> to_dfa(parse_ltl("X a", ["a"])).accepts([{"a"}]), to_dfa(parse_ltl("N a", ["a"])).accepts([{"a"}])
(False, True)
>>> try:
...     parse_ltl("F goal & G !wall", ["goal"])
... except Exception as exc:
...     print(exc.field, "|", exc.problem)
ltl | unknown proposition 'wall' at column 13; the propositions are ['goal']
"""

from __future__ import annotations

import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..core.display import one_line
from ..core.errors import ResourceRefusal, SpecError
from .automata import MAX_STATES, NNF, Kind, build, minimize

__all__ = [
    "Op",
    "Node",
    "Formula",
    "DFA",
    "parse_ltl",
    "to_dfa",
    "MAX_TEXT",
    "MAX_DEPTH",
    "MAX_PROPOSITIONS",
    "MAX_USED_PROPOSITIONS",
]

#: The longest formula text accepted (characters).
MAX_TEXT = 4000
#: The deepest nesting of the grammar accepted (parentheses, prefix operators, right chains).
MAX_DEPTH = 100
#: The most propositions of a DFA (its ``delta`` has ``2**k`` columns).
MAX_PROPOSITIONS = 20
#: The most distinct propositions a formula may use (the translator enumerates their letters).
MAX_USED_PROPOSITIONS = 12


class Op(Enum):
    """The operators of the syntax tree (a :class:`Node`'s ``op``)."""

    TRUE = "true"
    FALSE = "false"
    PROP = "prop"
    NOT = "!"
    AND = "&"
    OR = "|"
    IMPLIES = "->"
    IFF = "<->"
    NEXT = "X"
    WEAK_NEXT = "N"
    EVENTUALLY = "F"
    ALWAYS = "G"
    UNTIL = "U"
    RELEASE = "R"


_UNARY = {"!": Op.NOT, "X": Op.NEXT, "N": Op.WEAK_NEXT, "WX": Op.WEAK_NEXT}
_UNARY.update({"F": Op.EVENTUALLY, "G": Op.ALWAYS})
_BINARY = {"&": Op.AND, "|": Op.OR, "->": Op.IMPLIES, "<->": Op.IFF, "U": Op.UNTIL}
_BINARY["R"] = Op.RELEASE
#: Words that cannot name a proposition.
RESERVED = frozenset({"X", "N", "WX", "F", "G", "U", "R", "true", "false"})
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_TOKEN = re.compile(r"\s*(?:(<->|->|[!&|()])|([A-Za-z_][A-Za-z0-9_]*)|(\S))")


@dataclass(frozen=True)
class Node:
    """A node of a formula's syntax tree: ``op``, its operands ``args``, a proposition's ``name``."""

    op: Op
    args: tuple[Node, ...] = ()
    name: str = ""

    def __str__(self) -> str:
        if self.op is Op.PROP:
            return self.name
        if self.op in (Op.TRUE, Op.FALSE):
            return self.op.value
        if self.op is Op.NOT:
            return f"!{self.args[0]}"
        if len(self.args) == 1:
            return f"{self.op.value} {self.args[0]}"
        return f"({self.args[0]} {self.op.value} {self.args[1]})"


@dataclass(frozen=True)
class Formula:
    """A parsed LTLf formula over an ordered list of propositions.

    ``str(formula)`` is a fully parenthesized text that parses back to the same tree.

    Attributes
    ----------
    node : Node
        The syntax tree.
    propositions : tuple of str
        The propositions allowed, in the order of the DFA's bits (bit ``k`` is
        ``propositions[k]``).
    text : str
        The text as given (not compared).
    """

    node: Node
    propositions: tuple[str, ...]
    text: str = field(default="", compare=False)

    def __repr__(self) -> str:
        return one_line(
            "Formula", [repr(self.text or str(self)), f"over {', '.join(self.propositions)}"]
        )

    def __str__(self) -> str:
        text = str(self.node)
        return text[1:-1] if text.startswith("(") and _outer_pair(text) else text

    @property
    def used(self) -> frozenset[str]:
        """The propositions that occur in the formula."""
        out, stack = set(), [self.node]
        while stack:
            n = stack.pop()
            if n.op is Op.PROP:
                out.add(n.name)
            stack.extend(n.args)
        return frozenset(out)


def _outer_pair(text: str) -> bool:
    """Whether the first '(' of ``text`` closes at its last character."""
    depth = 0
    for i, ch in enumerate(text):
        depth += (ch == "(") - (ch == ")")
        if depth == 0:
            return i == len(text) - 1
    return False


def _propositions(propositions: Collection[str]) -> tuple[str, ...]:
    """The propositions as an ordered tuple (a set or other unordered collection is sorted)."""
    if isinstance(propositions, str) or not isinstance(propositions, Collection):
        raise SpecError(
            "ltl", propositions, "the propositions must be a collection of names, not one string"
        )
    props = tuple(propositions) if isinstance(propositions, Sequence) else None
    if props is None:
        props = tuple(sorted(propositions, key=str))
    for p in props:
        if not isinstance(p, str) or not _NAME.match(p):
            raise SpecError("ltl", p, "a proposition is a name [A-Za-z_][A-Za-z0-9_]*")
        if p in RESERVED:
            raise SpecError("ltl", p, f"a proposition cannot be the reserved word {p!r}")
    if len(set(props)) != len(props):
        dup = next(p for p in props if props.count(p) > 1)
        raise SpecError("ltl", dup, "a proposition is listed twice")
    if len(props) > MAX_PROPOSITIONS:
        raise SpecError(
            "ltl",
            len(props),
            f"at most {MAX_PROPOSITIONS} propositions (the automaton has 2**k letters)",
        )
    return props


class _Parser:
    """Precedence climbing over the tokens of one formula (see the module's docstring)."""

    def __init__(self, text: str, props: tuple[str, ...]) -> None:
        self.text, self.props, self.allowed = text, props, frozenset(props)
        self.tokens: list[tuple[str, str, int]] = []  # (kind, value, column)
        pos = 0
        while True:
            m = _TOKEN.match(text, pos)
            if m is None:  # only blanks remain
                break
            col = m.start(m.lastindex or 0) + 1
            if m.group(3) is not None:
                self.fail(f"unexpected character {m.group(3)!r} at column {col}")
            kind = "sym" if m.group(1) else "word"
            self.tokens.append((kind, m.group(1) or m.group(2), col))
            pos = m.end()
        self.i, self.depth = 0, 0

    def fail(self, problem: str) -> None:
        raise SpecError("ltl", self.text, problem)

    def peek(self) -> str | None:
        return self.tokens[self.i][1] if self.i < len(self.tokens) else None

    def where(self) -> str:
        if self.i < len(self.tokens):
            return f"{self.tokens[self.i][1]!r} at column {self.tokens[self.i][2]}"
        return "the end of the formula"

    def enter(self) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(f"the formula nests too deeply (more than {MAX_DEPTH} levels)")

    def parse(self) -> Node:
        if not self.tokens:
            self.fail("the formula is empty")
        node = self.right_chain(0)
        if self.i < len(self.tokens):
            self.fail(f"expected an operator or the end, found {self.where()}")
        return node

    _LEVELS: tuple[tuple[str, ...], ...] = (("<->",), ("->",), ("|",), ("&",), ("U", "R"))
    _RIGHT = (True, True, False, False, True)

    def right_chain(self, level: int) -> Node:
        """The binary operators of ``_LEVELS[level]`` and tighter."""
        if level == len(self._LEVELS):
            return self.unary()
        self.enter()
        left = self.right_chain(level + 1)
        ops = self._LEVELS[level]
        if self._RIGHT[level]:
            if self.peek() in ops:
                op = _BINARY[self.tokens[self.i][1]]
                self.i += 1
                left = Node(op, (left, self.right_chain(level)))
        else:
            while self.peek() in ops:
                op = _BINARY[self.tokens[self.i][1]]
                self.i += 1
                left = Node(op, (left, self.right_chain(level + 1)))
        self.depth -= 1
        return left

    def unary(self) -> Node:
        token = self.peek()
        if token in _UNARY:
            self.enter()
            self.i += 1
            node = Node(_UNARY[token], (self.unary(),))
            self.depth -= 1
            return node
        return self.atom()

    def atom(self) -> Node:
        if self.i >= len(self.tokens):
            self.fail("the formula ends where an operand is expected")
        kind, value, col = self.tokens[self.i]
        self.i += 1
        if value == "(":
            node = self.right_chain(0)
            if self.peek() != ")":
                self.fail(f"expected ')' to close the '(' at column {col}, found {self.where()}")
            self.i += 1
            return node
        if value in ("true", "false"):
            return Node(Op.TRUE if value == "true" else Op.FALSE)
        if kind == "word" and value not in RESERVED:
            if value not in self.allowed:
                self.fail(
                    f"unknown proposition {value!r} at column {col}; the propositions are "
                    f"{list(self.props)}" + _hint(value)
                )
            return Node(Op.PROP, name=value)
        self.i -= 1
        self.fail(
            f"expected a proposition, true, false, a prefix operator or '(', found {self.where()}"
        )
        raise AssertionError  # pragma: no cover


def _hint(word: str) -> str:
    """A hint for a proposition glued to a prefix operator (``Fgoal``)."""
    for op in ("WX", "X", "N", "F", "G"):
        if word.startswith(op) and len(word) > len(op):
            return f" (for the operator, write '{op} {word[len(op) :]}')"
    return ""


def parse_ltl(text: str, propositions: Collection[str]) -> Formula:
    """Parse an LTLf formula over the given propositions.

    Parameters
    ----------
    text : str
        The formula, in the syntax of the module's docstring.
    propositions : collection of str
        The names allowed; their order (sorted if the collection is unordered) is the bit
        order of the DFA's letters.

    Returns
    -------
    Formula

    Raises
    ------
    SpecError
        With field ``"ltl"``, the text as value and what is wrong (an unknown proposition, an
        unexpected token and its column, a missing parenthesis, too deep or too long).

    Examples
    --------
    >>> str(parse_ltl("a U b U c", ["a", "b", "c"]))
    'a U (b U c)'
    >>> str(parse_ltl("!a & X b | WX c -> a", ("a", "b", "c")))
    '((!a & X b) | N c) -> a'
    """
    if not isinstance(text, str):
        raise SpecError("ltl", text, "a formula is a string")
    props = _propositions(propositions)
    if len(text) > MAX_TEXT:
        raise SpecError("ltl", text[:60] + "...", f"a formula has at most {MAX_TEXT} characters")
    return Formula(_Parser(text, props).parse(), props, text)


@dataclass(frozen=True, eq=False)
class DFA:
    """A complete deterministic finite automaton over the letters ``2**len(propositions)``.

    Column ``c`` of ``delta`` is the letter where exactly the propositions ``propositions[k]``
    with bit ``k`` of ``c`` set are true.  :func:`to_dfa` returns the minimal DFA, numbered
    canonically (breadth first from ``initial = 0``), so two DFAs are equal (``==``) iff they
    have the same propositions and the same language; a non-accepting sink (the trap) is an
    explicit state whenever some prefix cannot be completed to an accepted trace.

    Attributes
    ----------
    propositions : tuple of str
    n_states : int
    initial : int
    accepting : frozenset of int
    delta : numpy.ndarray
        ``int32``, shape ``(n_states, 2**len(propositions))``, read-only.
    """

    propositions: tuple[str, ...]
    n_states: int
    initial: int
    accepting: frozenset[int]
    delta: np.ndarray

    def __repr__(self) -> str:
        acc = f"{len(self.accepting)} accepting"
        return one_line(
            "DFA", [f"{self.n_states} states", acc, f"over {', '.join(self.propositions)}"]
        )

    def __post_init__(self) -> None:
        delta = np.array(self.delta, dtype=np.int32)
        shape = (self.n_states, 1 << len(self.propositions))
        if delta.shape != shape:
            raise SpecError("dfa.delta", delta.shape, f"the shape must be {shape}")
        if delta.size and (delta.min() < 0 or delta.max() >= self.n_states):
            raise SpecError("dfa.delta", "out of range", f"states are 0..{self.n_states - 1}")
        if not 0 <= self.initial < self.n_states:
            raise SpecError("dfa.initial", self.initial, f"states are 0..{self.n_states - 1}")
        accepting = frozenset(int(q) for q in self.accepting)
        if any(not 0 <= q < self.n_states for q in accepting):
            raise SpecError(
                "dfa.accepting", sorted(accepting), "an accepting state is out of range"
            )
        delta.setflags(write=False)
        object.__setattr__(self, "delta", delta)
        object.__setattr__(self, "accepting", accepting)
        object.__setattr__(self, "propositions", tuple(self.propositions))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DFA):
            return NotImplemented
        return (self.propositions, self.n_states, self.initial, self.accepting) == (
            other.propositions,
            other.n_states,
            other.initial,
            other.accepting,
        ) and bool(np.array_equal(self.delta, other.delta))

    def __hash__(self) -> int:
        return hash((self.propositions, self.initial, self.accepting, self.delta.tobytes()))

    def letter(self, true_props: Collection[str]) -> int:
        """The column of ``delta`` where exactly ``true_props`` are true."""
        if isinstance(true_props, str):
            raise SpecError("ltl", true_props, "a letter is a collection of names, not one string")
        mask = 0
        for p in true_props:
            try:
                mask |= 1 << self.propositions.index(p)
            except ValueError:
                raise SpecError(
                    "ltl",
                    p,
                    f"not a proposition of this automaton; it has {list(self.propositions)}",
                ) from None
        return mask

    def step(self, state: int, true_props: Collection[str]) -> int:
        """The successor of ``state`` on the letter where exactly ``true_props`` hold."""
        if not 0 <= state < self.n_states:
            raise SpecError("dfa.state", state, f"states are 0..{self.n_states - 1}")
        return int(self.delta[state, self.letter(true_props)])

    def accepts(self, trace: Sequence[Collection[str]]) -> bool:
        """Whether the finite trace (one set of true propositions per position) is accepted."""
        q = self.initial
        for true_props in trace:
            q = int(self.delta[q, self.letter(true_props)])
        return q in self.accepting

    @property
    def trap(self) -> int | None:
        """The non-accepting sink (every letter loops), or None if it has none."""
        for q in range(self.n_states):
            if q not in self.accepting and bool((self.delta[q] == q).all()):
                return q
        return None


def _nnf(node: Node, positive: bool, table: NNF, bit: dict[str, int]) -> int:
    """The negation normal form of ``node`` (negated when not ``positive``) in ``table``."""
    op, args = node.op, node.args
    if op is Op.PROP:
        return table.literal(bit[node.name], positive)
    if op in (Op.TRUE, Op.FALSE):
        return table.true if (op is Op.TRUE) == positive else table.false
    if op is Op.NOT:
        return _nnf(args[0], not positive, table, bit)

    def sub(i: int, pos: bool = positive) -> int:
        return _nnf(args[i], pos, table, bit)

    if op in (Op.AND, Op.OR):
        kind = Kind.AND if (op is Op.AND) == positive else Kind.OR
        return table.junction(kind, [sub(0), sub(1)])
    if op is Op.IMPLIES:  # a -> b = !a | b
        kind = Kind.OR if positive else Kind.AND
        return table.junction(kind, [sub(0, not positive), sub(1)])
    if op is Op.IFF:  # (a & b) | (!a & !b), negated: (a & !b) | (!a & b)
        both = table.junction(Kind.AND, [sub(0, True), sub(1, positive)])
        neither = table.junction(Kind.AND, [sub(0, False), sub(1, not positive)])
        return table.junction(Kind.OR, [both, neither])
    dual = {
        Op.NEXT: (Kind.NEXT, Kind.WEAK_NEXT),
        Op.WEAK_NEXT: (Kind.WEAK_NEXT, Kind.NEXT),
        Op.EVENTUALLY: (Kind.EVENTUALLY, Kind.ALWAYS),
        Op.ALWAYS: (Kind.ALWAYS, Kind.EVENTUALLY),
        Op.UNTIL: (Kind.UNTIL, Kind.RELEASE),
        Op.RELEASE: (Kind.RELEASE, Kind.UNTIL),
    }[op]
    kind = dual[0] if positive else dual[1]
    if len(args) == 1:
        return table.unary(kind, sub(0))
    return table.binary(kind, sub(0), sub(1))


def to_dfa(formula: Formula, *, max_states: int = MAX_STATES) -> DFA:
    """The minimal complete DFA of the finite traces that satisfy ``formula`` (LTLf).

    The construction progresses the formula through the letters of the propositions it uses
    (:mod:`symabs.spec.automata`), minimizes, and spreads the columns over every proposition
    of ``formula.propositions`` (the others do not change a transition).

    Raises
    ------
    ResourceRefusal
        If the automaton has more than ``max_states`` states before minimization, the
        formula uses more than ``MAX_USED_PROPOSITIONS`` propositions, or the table would
        exceed 1 GiB.

    Examples
    --------
    >>> d = to_dfa(parse_ltl("a U b", ["a", "b"]))
    >>> d.delta.tolist(), sorted(d.accepting), d.trap
    ([[1, 0, 2, 2], [1, 1, 1, 1], [2, 2, 2, 2]], [2], 1)
    """
    props = formula.propositions
    used = [p for p in props if p in formula.used]
    if len(used) > MAX_USED_PROPOSITIONS:
        raise ResourceRefusal(
            "the automaton",
            0,
            0,
            f"refusing the automaton: the formula uses {len(used)} propositions, above the "
            f"limit of {MAX_USED_PROPOSITIONS} (2**k letters are enumerated)",
        )
    table = NNF()
    root = _nnf(formula.node, True, table, {p: k for k, p in enumerate(used)})
    delta, accepting, initial = build(table, root, len(used), max_states=max_states)
    delta, accepting, initial = minimize(delta, accepting, initial)
    need = delta.shape[0] * (4 << len(props))
    if need > 1 << 30:
        raise ResourceRefusal("the automaton's table", need, 1 << 30)
    columns = np.arange(1 << len(props))
    letter = np.zeros_like(columns)
    for j, p in enumerate(used):
        letter |= ((columns >> props.index(p)) & 1) << j
    return DFA(props, int(delta.shape[0]), initial, accepting, delta[:, letter])
