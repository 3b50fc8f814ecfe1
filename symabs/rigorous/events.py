"""Event location at a saturation kink for :func:`symabs.rigorous.integrate.validated_rk4`
(``events=K``): the reference trajectories chi^[i] of Definition 3.4
(reference:trajectories) are only C^1 where a member's ``sat`` switches
(``|x_l - x_k| = rho``, dynamics of Section 6, label ``example``); proof in
``docs/integration-margin.md``, "Event location".

On a step ``[t, t + H]`` that contains a switching time the cubic Hermite comparison
function ``Y`` is smooth while ``F(Y)`` has a kink, so ``|Y' - F(Y)|`` is ``O(J H)`` and its
integral ``O(J H^2)`` (J: the jump of d/dt F).  Only a step boundary near the switching
time removes it.  When a trial step is non-smooth on some defect sub-interval and over its
budget, :func:`locate` finds ``j`` in ``1 .. 2^K - 1`` by bisection on the branches of the
field's non-smooth operations (:func:`branch_function`) at the float points
``Y(u H / 2^K)`` of that trial's cubic, and the step is replaced by the two steps
``[t, t + j H / 2^K]`` and ``[t + j H / 2^K, t + H]``, whose defect sub-intervals are graded
toward the event node (:func:`symabs.rigorous.hermite.graded_subdivision`), so that the
sub-interval that straddles the kink is the small one next to the node (usually: nothing
rests on it, every sub-interval gets the bound its box allows).

Soundness does not rest on the location: the two pieces are RK4 steps of exact rational
lengths ``u dt / (steps 2^(d+K))`` (enclosed in two adjacent floats, :func:`tables`), and
their defect integrals and Gronwall factors ``e^{L_F h}`` (bounded above per length) are
the proven bounds of any other step.  A wrong estimate of the crossing only makes the bound
larger; the pieces are taken only when their defect integral is smaller than the plain
step's (either choice gives a proven bound of the value it returns).

Examples
--------
>>> from fractions import Fraction
>>> tb = tables(Fraction(3, 14), 2, 0, 3, 2.0)
>>> bool(tb.hlo[4] <= 3 / 56 <= tb.hhi[4]), tb.eL.shape   # u = 4 of 8: half of dt / 2
(True, (1, 9))
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..spec.evaluation import evaluate_node
from ..spec.tree import Node, Op
from .hermite import _basis, _defect_integral, _rk4_node, _up, exp_upper, graded_subdivision
from .interval_arithmetic import enclose_fraction

__all__ = [
    "EventTables",
    "tables",
    "grade",
    "branch_function",
    "locate",
    "event_pieces",
    "try_events",
]

#: The graded sub-intervals of the first piece kept apart next to its event node, the others
#: merged (:func:`symabs.rigorous.hermite.graded_subdivision`).
KEEP = 2
#: The second piece's: it starts at the located node, after the crossing when the location
#: is right (not guaranteed: a node clamped to ``2^K - 1``, or a second kink, puts a crossing
#: inside it; any sub-interval then gets the first-order bound), so mostly only its first
#: sub-interval's box straddles the kink; it is graded one level less (``grade(K) - 1``)
#: with one sub-interval kept apart (two in all).  Measured on agent 4 of Section 6,
#: 100,000 orbit representatives, every tier, one thread, three rounds alternated: 5.52 ->
#: 5.43 us per representative
#: (docs/integration-margin.md, "Event location").
KEEP_AFTER = 1
#: The most location bits.  The Hermite coefficients at ``u / 2^K`` stay exact floats up to
#: K = 16, but :func:`tables` bounds ``e^{L h}`` for each of the ``(D + 1)(2^K + 1)`` piece
#: lengths with mpmath: 3.1 s at K = 10 with 20 halvings, 37 s at K = 16 without (measured by
#: the review of the event location), so K is capped at 10 (the engine uses 6: 0.05 s).
MAX_EVENTS = 10


def grade(K: int) -> int:
    """The grading ``g`` of the pieces' sub-intervals for ``K`` location bits: the straddling
    sub-interval of width ``2^-g`` of a piece contributes ``O(J (2^-g h)^2)`` and the node's
    distance to the crossing (about ``2^-K H``) ``O(J 2^-K H h)``, so ``g = ceil(K / 2)``
    balances them (measured: ``docs/integration-margin.md``)."""
    return max(1, (K + 1) // 2)


@dataclass(frozen=True)
class EventTables:
    """What the event pieces of one :func:`validated_rk4` call need (:func:`tables`).

    ``coef[u] = (a0, b0, c0)``: the Hermite value basis at ``u / 2^K`` (exact floats);
    ``hmid, hlo, hhi`` (2^K + 1,): the float nearest to, and two adjacent floats enclosing,
    the exact length ``u dt / (steps 2^K)`` of a level-0 piece (level d: times 2^-d, exact);
    ``eL[d, u]``: an upper bound of ``e^{L_F u dt / (steps 2^(d+K))}``; ``sub_a``,
    ``sub_b``: the graded sub-intervals of the first piece (toward its end: :data:`KEEP`)
    and of the second (toward its start, graded one level less: :data:`KEEP_AFTER`)."""

    K: int
    g: int
    coef: np.ndarray
    hmid: np.ndarray
    hlo: np.ndarray
    hhi: np.ndarray
    eL: np.ndarray
    sub_a: tuple[np.ndarray, np.ndarray]
    sub_b: tuple[np.ndarray, np.ndarray]


@functools.lru_cache(maxsize=32)
def tables(dt: Fraction, steps: int, D: int, K: int, L: float) -> EventTables:
    """The :class:`EventTables` of ``K`` location bits for ``steps`` coarse steps of ``dt``,
    at most ``D`` halvings, Lipschitz bound ``L`` (a float upper bound of L_F); computed
    once per argument tuple.  Raises ValueError when a piece length is not a normal float
    (its enclosure would not be two adjacent floats)."""
    if not 1 <= K <= MAX_EVENTS:
        raise ValueError(f"events must be in 0..{MAX_EVENTS}; got {K}")
    n = 1 << K
    coef = np.array([[float(c) for c in _basis(Fraction(u, n))[:3]] for u in range(n + 1)])
    for u in range(n + 1):
        assert all(
            Fraction(f) == c for f, c in zip(coef[u], _basis(Fraction(u, n))[:3], strict=True)
        )
    exact = [Fraction(dt) / steps * Fraction(u, n) for u in range(n + 1)]
    enc = [enclose_fraction(x) for x in exact]
    hlo, hhi = np.array([e[0] for e in enc]), np.array([e[1] for e in enc])
    if not (hlo[1:] > 2.0**-1000).all() or np.any(hhi - hlo > hlo * 2.0**-51):
        raise ValueError(
            f"event piece lengths (dt / steps / 2^{K}, dt = {float(dt):.6g}, steps = {steps}) "
            "must be normal floats: use fewer events"
        )
    hmid = np.array([float(x) for x in exact])
    eL = np.array(
        [[exp_upper(math.nextafter(L * hhi[u], math.inf) * 2.0**-d) for u in range(n + 1)]
         for d in range(D + 1)]
    )  # fmt: skip
    g = grade(K)
    a, b = graded_subdivision(g, True, KEEP), graded_subdivision(max(1, g - 1), False, KEEP_AFTER)
    return EventTables(K, g, coef, hmid, hlo, hhi, eL, a, b)


# --------------------------------------------------------------------------- branches
def _branch_nodes(node: Node, out: list[Node]) -> None:
    """The non-constant non-smooth nodes of ``node`` in postorder (sat, abs, min, max)."""
    if node.op == Op.POS or node.op == Op.NUM or node.const:
        return
    for a in node.args:
        if isinstance(a, Node):
            _branch_nodes(a, out)
    if node.op in (Op.SAT, Op.MIN, Op.MAX) or (node.op == Op.F1 and node.args[0] == "abs"):
        out.append(node)


def _norm_squared(v: np.ndarray) -> np.ndarray:
    """``sum_k v_k^2`` over the last axis, in component order (as the language's ``dot``
    and the compiled ``_field``: the same floats)."""
    out = v[..., 0:1] * v[..., 0:1]
    for k in range(1, v.shape[-1]):
        out = out + v[..., k : k + 1] * v[..., k : k + 1]
    return out


def _branch(node: Node, pos: dict[str, np.ndarray]) -> np.ndarray:
    """The branch of one non-smooth node at ``pos``, shape (C,): sat inside (``|v| < r``, the
    float test of the evaluation), abs of a nonnegative value, min/max taking the first."""
    if node.op == Op.SAT:
        v, r = evaluate_node(node.args[0], pos), evaluate_node(node.args[1], pos)
        got = np.sqrt(_norm_squared(v)) < r
    elif node.op == Op.F1:
        got = evaluate_node(node.args[-1], pos) >= 0
    else:
        a, b = evaluate_node(node.args[0], pos), evaluate_node(node.args[1], pos)
        got = a <= b if node.op == Op.MIN else a >= b
    got = np.broadcast_to(got, np.broadcast_shapes(np.shape(got), (1,)))
    return np.all(got, axis=-1) if got.ndim > 1 else got


def branch_function(exprs: list[Any], reads: list[dict[str, int]]) -> Any:
    """``branches(X) -> (C, B)`` bool: the branch of every non-smooth operation of the field
    ``F_a = exprs[a]`` (sat, abs, min, max; ``norm`` at 0 is not located) at the float states
    X (C, A, n); None when the field has none.  Only compared for equality (an estimate:
    nothing proven rests on it)."""
    nodes: list[tuple[int, Node]] = []
    for a, ex in enumerate(exprs):
        found: list[Node] = []
        if ex is not None:
            _branch_nodes(ex.root, found)
        nodes += [(a, nd) for nd in found]
    if not nodes:
        return None

    def branches(X: np.ndarray) -> np.ndarray:
        cols = []
        for a, nd in nodes:
            pos = {i: X[..., b, :] for i, b in reads[a].items()}
            cols.append(np.broadcast_to(_branch(nd, pos), X.shape[:1]))
        return np.stack(cols, axis=1)

    return branches


# --------------------------------------------------------------------------- the pieces
def locate(branches: Any, tb: EventTables, Y, S, Y1, S1, h) -> np.ndarray:
    """``j`` per configuration (0: none located): the branches at ``Y(j H / 2^K)`` of the
    trial's float Hermite cubic differ from those at ``Y(0)``, and those at
    ``Y((j - 1) H / 2^K)`` do not (bisection, K evaluations; j is kept in 1 .. 2^K - 1).
    ``h`` (C, 1, 1): the trial's float step."""
    n = 1 << tb.K
    m0 = branches(Y)
    has = np.any(m0 != branches(Y1), axis=1)
    lo, hi = np.zeros(len(Y), np.int64), np.full(len(Y), n)
    D = Y1 - Y
    for _ in range(tb.K):
        mid = (lo + hi) // 2
        a0, b0, c0 = (tb.coef[mid, q][:, None, None] for q in range(3))
        Yt = 1.0 * Y + a0 * D + (h * b0) * S + (h * c0) * S1
        same = np.all(branches(Yt) == m0, axis=1)
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return np.where(has, np.minimum(hi, n - 1), 0)


def event_pieces(field: Any, tb: EventTables, Y, S, j, d, E):
    """The two steps of an event at ``j`` (C,) (level d (C,), error bounds E (C,) at the
    step's start): ``(Y2, S2, E2, I)``: the end node and slope, the error bound at the end
    ``up(eL2 up(up(eL1 up(E + I1)) + I2))`` and ``I = up(I1 + I2)`` (inf where not finite)."""
    n = 1 << tb.K
    scale = np.ldexp(1.0, -d)
    E2, parts = E, []
    for u, sub in ((j, tb.sub_a), (n - j, tb.sub_b)):
        h = (tb.hmid[u] * scale)[:, None, None]
        Y1, S1 = _rk4_node(field.f, Y, S, h)
        intg = _defect_integral(field, Y, S, Y1, S1, (tb.hlo[u] * scale, tb.hhi[u] * scale), sub)[0]
        E2 = _up(tb.eL[d, u] * _up(E2 + intg))
        parts.append(intg)
        Y, S = Y1, S1
    total = _up(parts[0] + parts[1])
    bad = ~(np.isfinite(total) & np.isfinite(Y).reshape(len(Y), -1).all(axis=1))
    return Y, S, E2, np.where(bad, np.inf, total)


def try_events(field: Any, tb: EventTables, trial: tuple, d, E, budget, want, refinable) -> tuple:
    """The event rule of one trial step of :func:`validated_rk4` (both paths): for the
    configurations ``want`` (finite, some sub-interval not smooth, over ``budget``), locate
    an event (:func:`locate`) and compute its two pieces (:func:`event_pieces`); take them
    where they are finite, their integral is below the plain trial's and either within the
    budget or the plain step cannot be refined (``refinable``).  ``trial = (Y, S, Y1, S1, h,
    intg)``; where taken, ``Y1, S1, intg`` are overwritten in place by the pieces' end node,
    slope and integral.  Returns ``(take, E2, tried)``: the mask, the error bounds at the
    end of the pieces (valid where taken) and where pieces were computed (two trial steps)."""
    Y, S, Y1, S1, h, intg = trial
    take, E2, tried = np.zeros(len(Y), dtype=bool), np.zeros(len(Y)), np.zeros(len(Y), dtype=bool)
    idx = np.flatnonzero(want)
    if field.branches is None or not idx.size:
        return take, E2, tried
    j = locate(field.branches, tb, Y[idx], S[idx], Y1[idx], S1[idx], h[idx])
    idx, j = idx[j > 0], j[j > 0]
    if not idx.size:
        return take, E2, tried
    tried[idx] = True
    Y2, S2, E2[idx], I2 = event_pieces(field, tb, Y[idx], S[idx], j, d[idx], E[idx])
    got = (I2 < intg[idx]) & ((I2 <= budget[idx]) | ~refinable[idx])
    sel = idx[got]
    take[sel] = True
    Y1[sel], S1[sel], intg[sel] = Y2[got], S2[got], I2[got]
    return take, E2, tried
