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

import math
import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..core.errors import ResourceRefusal, SpecError
from .automata import MAX_STATES, NNF, Kind, build, minimize

__all__ = [
    "Language",
    "Op",
    "Node",
    "Formula",
    "DFA",
    "parse_ltl",
    "to_dfa",
    "MAX_TEXT",
    "MAX_DEPTH",
    "MAX_SECONDS",
    "MAX_PROPOSITIONS",
    "MAX_USED_PROPOSITIONS",
]

#: The longest formula text accepted (characters).
MAX_TEXT = 4000
#: The deepest nesting accepted: open parentheses, prefix operators and pending binary operators
#: (an n-ary chain of ``&`` or ``|`` is one level), each one level.
MAX_DEPTH = 100
#: The default time budget of one translation (seconds; ``to_dfa(max_seconds=None)``: none).
MAX_SECONDS = 60.0
#: The most propositions of a DFA (its ``delta`` has ``2**k`` columns).
MAX_PROPOSITIONS = 20
#: The most distinct propositions a formula may use (the translator enumerates their letters).
MAX_USED_PROPOSITIONS = 12


class Language(Enum):
    """The class of a DFA's language of non-empty traces (:attr:`DFA.language`).

    It decides what an infinite closed-loop run must do to meet an LTLf task (each finite
    prefix of the run is a trace; the initial configuration is its first letter):

    * ``CO_SAFE`` (extension closed: once a prefix satisfies the formula, every extension
      does): some prefix satisfies it -- reach an accepting state;
    * ``SAFETY`` (prefix closed: once a prefix fails, every extension fails -- a rejecting
      trap): every prefix satisfies it -- stay in accepting states forever;
    * ``BOTH`` (e.g. ``true``, ``false``, ``a``): both readings agree;
    * ``NEITHER`` (e.g. ``F goal & G !wall``, ``G(req -> F grant)``): every prefix from some
      step on satisfies it (co-Buchi on the accepting states).  This limit reading is the
      one of the other two classes too, where it coincides with theirs.
    """

    CO_SAFE = "co-safe"
    SAFETY = "safety"
    BOTH = "co-safe and safety"
    NEITHER = "neither co-safe nor safety"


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
    """A node of a formula's syntax tree: ``op``, its operands ``args``, a proposition's ``name``.

    ``&`` and ``|`` are n-ary and flat (``a & b & c`` and ``(a & b) & c`` are one node with
    three operands, never an ``&`` directly under an ``&``); the parser's depth limit keeps
    every tree shallow enough for recursion."""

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
        return "(" + f" {self.op.value} ".join(str(a) for a in self.args) + ")"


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

    def __str__(self) -> str:
        text = str(self.node)
        return text[1:-1] if text.startswith("(") and _outer_pair(text) else text

    def __repr__(self) -> str:
        text = str(self)
        text = text if len(text) <= 100 else text[:90] + f"... ({len(text)} chars)"
        return f"Formula({text!r}, propositions={_clip(list(self.propositions), 70)})"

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
    """An operator-precedence (shunting-yard) parser over the tokens of one formula.

    Iterative, so a long chain ``a & a & ... & a`` costs no recursion; chains of ``&`` and
    of ``|`` become one flat n-ary node.  The depth counted against :data:`MAX_DEPTH` is the
    nesting of the tree being built: each open parenthesis, each pending prefix operator and
    each pending binary operator is one level (the operands of one n-ary chain share one).
    """

    #: (precedence, right associative) of the binary operators; higher binds tighter.
    _PREC = {"<->": (0, True), "->": (1, True), "|": (2, False), "&": (3, False)}
    _PREC.update({"U": (4, True), "R": (4, True)})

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
        self.i = 0
        # pending operators: [token, column, operand count] ('(' and prefix ones count 0)
        self.ops: list[list] = []
        self.operands: list[Node] = []

    def fail(self, problem: str) -> None:
        raise SpecError("ltl", self.text, problem)

    def where(self) -> str:
        if self.i < len(self.tokens):
            return f"{self.tokens[self.i][1]!r} at column {self.tokens[self.i][2]}"
        return "the end of the formula"

    def push(self, token: str, col: int, count: int = 0) -> None:
        if len(self.ops) >= MAX_DEPTH:
            self.fail(f"the formula nests too deeply (more than {MAX_DEPTH} levels)")
        self.ops.append([token, col, count])

    def reduce(self) -> None:
        """Pop the top pending operator and build its node."""
        token, _, count = self.ops.pop()
        if token in _UNARY:
            self.operands.append(Node(_UNARY[token], (self.operands.pop(),)))
            return
        op, args = _BINARY[token], self.operands[-count:]
        del self.operands[-count:]
        if op in (Op.AND, Op.OR):  # associative: ``(a & b) & c`` is ``a & b & c``
            args = [x for a in args for x in (a.args if a.op is op else (a,))]
        self.operands.append(Node(op, tuple(args)))

    def operand_done(self) -> None:
        """An operand is complete: the prefix operators before it bind tightest."""
        while self.ops and self.ops[-1][0] in _UNARY:
            self.reduce()

    def parse(self) -> Node:
        if not self.tokens:
            self.fail("the formula is empty")
        expect_operand = True
        while self.i < len(self.tokens):
            kind, value, col = self.tokens[self.i]
            if expect_operand:
                expect_operand = self.operand(kind, value, col)
            else:
                self.operator(value)
                expect_operand = value != ")"
            self.i += 1
        if expect_operand:
            self.fail("the formula ends where an operand is expected")
        while self.ops:
            if self.ops[-1][0] == "(":
                self.fail(
                    f"expected ')' to close the '(' at column {self.ops[-1][1]}, found "
                    "the end of the formula"
                )
            self.reduce()
        return self.operands[0]

    def operand(self, kind: str, value: str, col: int) -> bool:
        """Read one token where an operand is expected; whether one is still expected."""
        if value in _UNARY or value == "(":
            self.push(value, col)
            return True
        if value in ("true", "false"):
            self.operands.append(Node(Op.TRUE if value == "true" else Op.FALSE))
        elif kind == "word" and value not in RESERVED:
            if value not in self.allowed:
                self.fail(
                    f"unknown proposition {value!r} at column {col}; the propositions are "
                    f"{list(self.props)}" + _hint(value)
                )
            self.operands.append(Node(Op.PROP, name=value))
        else:
            self.fail(
                "expected a proposition, true, false, a prefix operator or '(', found "
                + self.where()
            )
        self.operand_done()
        return False

    def operator(self, value: str) -> None:
        """Read a binary operator or ')' after a complete operand."""
        if value == ")":
            while self.ops and self.ops[-1][0] != "(":
                self.reduce()
            if not self.ops:
                self.fail(f"expected an operator or the end, found {self.where()}")
            self.ops.pop()
            self.operand_done()
            return
        if value not in self._PREC:
            self.fail(f"expected an operator or the end, found {self.where()}")
        prec, right = self._PREC[value]
        while self.ops and self.ops[-1][0] in self._PREC:
            top = self._PREC[self.ops[-1][0]][0]
            if top < prec or (top == prec and right):
                break
            if self.ops[-1][0] == value and not right:  # one more operand of the chain
                self.ops[-1][2] += 1
                return
            self.reduce()
        self.push(value, self.tokens[self.i][2], 2)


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

    def __repr__(self) -> str:
        shown = _clip(list(self.propositions), 70)
        acc = sorted(self.accepting)
        acc_text = _clip(acc, 30)
        return (
            f"DFA(propositions={shown}, n_states={self.n_states}, initial={self.initial}, "
            f"accepting={acc_text} ({len(acc)}), delta=<{self.delta.dtype} "
            f"{self.delta.shape[0]}x{self.delta.shape[1]}>)"
        )

    @property
    def language(self) -> Language:
        """Whether the language is co-safe, a safety language, both or neither (:class:`Language`).

        Decided on the states reachable by non-empty traces (the initial state rejects the
        empty trace, which is no LTLf trace): co-safe iff no such accepting state has a
        rejecting successor; safety iff no such rejecting state has an accepting successor.

        Examples
        --------
        >>> [to_dfa(parse_ltl(t, ["a"])).language.name for t in ("F a", "G a", "a", "F G a")]
        ['CO_SAFE', 'SAFETY', 'BOTH', 'NEITHER']
        """
        seen = np.zeros(self.n_states, dtype=bool)
        frontier = np.unique(self.delta[self.initial])
        seen[frontier] = True
        while frontier.size:
            nxt = np.unique(self.delta[frontier])
            frontier = nxt[~seen[nxt]]
            seen[frontier] = True
        acc = np.zeros(self.n_states, dtype=bool)
        acc[list(self.accepting)] = True
        succ_acc = acc[self.delta]  # (n_states, letters): is the successor accepting
        co_safe = not (seen & acc & ~succ_acc.all(axis=1)).any()
        safety = not (seen & ~acc & succ_acc.any(axis=1)).any()
        if co_safe and safety:
            return Language.BOTH
        if co_safe:
            return Language.CO_SAFE
        return Language.SAFETY if safety else Language.NEITHER

    @property
    def trap(self) -> int | None:
        """The non-accepting sink (every letter loops), or None if it has none."""
        for q in range(self.n_states):
            if q not in self.accepting and bool((self.delta[q] == q).all()):
                return q
        return None


def _clip(items: list, width: int) -> str:
    """``repr(items)``, or its first items and how many there are, in at most ``width``."""
    text = repr(items)
    k = len(items)
    while len(text) > width and k > 0:
        k -= 1
        text = repr(items[:k])[:-1] + (", " if k else "") + f"... {len(items)} in all]"
    return text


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
        return table.junction(kind, [sub(i) for i in range(len(args))])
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


def _check_budgets(max_states: object, max_seconds: object) -> None:
    """``max_states`` a positive int, ``max_seconds`` None or a positive finite number."""
    if isinstance(max_states, bool) or not isinstance(max_states, int) or max_states < 1:
        raise SpecError("max_states", max_states, "the state bound is a positive integer")
    if max_seconds is None:
        return
    if (
        not isinstance(max_seconds, int | float)
        or isinstance(max_seconds, bool)
        or not math.isfinite(max_seconds)
        or max_seconds <= 0
    ):
        raise SpecError(
            "max_seconds", max_seconds, "the time budget is a positive finite number of seconds"
        )


def to_dfa(
    formula: Formula, *, max_states: int = MAX_STATES, max_seconds: float | None = MAX_SECONDS
) -> DFA:
    """The minimal complete DFA of the finite traces that satisfy ``formula`` (LTLf).

    The construction progresses the formula through the letters of the propositions it uses
    (:mod:`symabs.spec.automata`), minimizes, and spreads the columns over every proposition
    of ``formula.propositions`` (the others do not change a transition).

    Parameters
    ----------
    formula : Formula
    max_states : int, optional
        The most states explored before minimization (a positive integer).
    max_seconds : float or None, optional
        The time budget of the exploration (None: no budget).

    Raises
    ------
    ResourceRefusal
        If the automaton has more than ``max_states`` states before minimization, the
        exploration exceeds ``max_seconds`` (with an estimate of the whole), the formula
        uses more than ``MAX_USED_PROPOSITIONS`` propositions, or the table would exceed
        1 GiB.
    SpecError
        If ``max_states`` is not a positive integer or ``max_seconds`` not a positive
        finite number.

    Examples
    --------
    >>> d = to_dfa(parse_ltl("a U b", ["a", "b"]))
    >>> d.delta.tolist(), sorted(d.accepting), d.trap
    ([[1, 0, 2, 2], [1, 1, 1, 1], [2, 2, 2, 2]], [2], 1)
    """
    _check_budgets(max_states, max_seconds)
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
    delta, accepting, initial = build(
        table, root, len(used), max_states=max_states, max_seconds=max_seconds
    )
    delta, accepting, initial = minimize(delta, accepting, initial)
    need = delta.shape[0] * (4 << len(props))
    if need > 1 << 30:
        raise ResourceRefusal("the automaton's table", need, 1 << 30)
    columns = np.arange(1 << len(props))
    letter = np.zeros_like(columns)
    for j, p in enumerate(used):
        letter |= ((columns >> props.index(p)) & 1) << j
    return DFA(props, int(delta.shape[0]), initial, accepting, delta[:, letter])
