"""Cooperative synthesis: agent i planned on TS_i with the planned cells of the agents it
depends on (Definition 3.15 individual:ts), within the horizon.  (When those cells are
ultimately periodic, :mod:`symabs.synthesis.lasso_plan` plans a lasso instead, for every
step; this module's bounded plans are for dependencies that are not periodic, and for reach
tasks whose lasso would reach the goal after the horizon.)

With the cells of every other member of i's m-neighbour set known at each step (exogenous
agents: their exact prescribed cells; controlled ones: their plans, made first in the
dependency order), TS_i is deterministic in time: from cell c at step t the successors are
Post_i(c; the members' cells at t) (:meth:`symabs.engine.transys.AgentAbstraction.posts`).
The forward layers of reachable cells over t = 0..K, then an exact backward dynamic
programme over the product with the task automaton (:mod:`symabs.synthesis.objectives`) on
those layers, decide the objective *within the horizon* (bounded semantics):

* reach: an accepting state by step K, the least such step (a shortest path);
* safe: accepting at every step 0..K;
* reach and stay: accepting from some step through K, the least entry step;
* patrol: at least one completed round by K, the most rounds.

Every plan also keeps the ``allowed`` states (obstacles, kept predicates) at every step and
has a successor at every step (it can be executed to K).  ``infeasible`` only when the
search is exhausted: no path of the layers satisfies it (proved on TS_i as the engine builds
it, with the given neighbours' cells).

Examples
--------
>>> from fractions import Fraction as F
>>> exact_cell([F(-10), F(10)], (F(-10),), (F(5, 11),), (44,))
[0]
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

import numpy as np

from ..core.errors import SpecError
from ..core.exact import fraction_str
from ..engine.transys import AgentAbstraction
from ..model.cells import Grid
from ..spec.tasks import Distance, Region
from ..theory.design import Design
from .objectives import Acceptance, TaskAutomaton

__all__ = [
    "Plan",
    "plan_cooperative",
    "solve_layers",
    "exact_cell",
    "exogenous_positions",
    "exogenous_cells",
    "free_plan",
    "cell_labels",
    "CellTrack",
    "Known",
    "Labeler",
]

INF = np.iinfo(np.int64).max // 4


class CellTrack(Protocol):
    """A member's cells over time: ``track[t]`` is its cell (a multi-index) at step t (a
    planned list of cells, or a view such as :class:`symabs.synthesis.joint.Current`)."""

    def __getitem__(self, t: int, /) -> Sequence[int]: ...


#: The known cells of the other members of an m-neighbour set, by agent.
Known = Mapping[str, CellTrack]
#: ``labels_at(t, flat own cells) -> (proposition bitmasks, allowed flags)``.
Labeler = Callable[[int, np.ndarray], tuple[np.ndarray, np.ndarray]]


def exact_cell(p: Sequence[Fraction], lo, h, counts) -> list[int]:
    """The cell of a point (faces go up, the upper face of the workspace is the last cell)."""
    return [
        min(max(math.floor((x - a) / hk), 0), c - 1)
        for x, a, hk, c in zip(p[: len(lo)], lo, h, counts, strict=True)
    ]


def exogenous_positions(design: Design, K: int) -> dict[str, list[list[Fraction]]]:
    """Exact positions of the exogenous agents at t = k dt, k = 0..K; leaving the
    workspace within the horizon is bad input (cells are never clipped)."""
    sc, grid = design.spec.scenario, design.required_grid()
    out: dict[str, list[list[Fraction]]] = {}
    if sc is None:
        return out
    for a, vel in sc.exogenous.items():
        out[a] = []
        for k in range(K + 1):
            pos = [x + w * k * design.dt for x, w in zip(sc.initial[a], vel, strict=True)]
            if not all(lo <= x <= hi for x, lo, hi in zip(pos, grid.lo, grid.hi, strict=True)):
                raise SpecError(
                    f"scenario.exogenous.{a}",
                    [fraction_str(w) for w in vel],
                    f"agent {a} leaves the workspace at t = {k * design.dt} within the "
                    f"horizon of {K} steps; cells are never clipped",
                )
            out[a].append(pos)
    return out


def exogenous_cells(design: Design, K: int) -> dict[str, list[list[int]]]:
    """Exact cells of the exogenous agents at t = k dt, k = 0..K (of
    :func:`exogenous_positions`)."""
    g = design.required_grid()
    return {
        a: [exact_cell(pos, g.lo, g.h, g.counts) for pos in track]
        for a, track in exogenous_positions(design, K).items()
    }


@dataclass
class Plan:
    """A cooperative plan: ``cells[t]`` for t = 0..K (multi-indices) when found;
    ``status`` "found" | "infeasible" (exhausted) | "budget"; ``value`` the least
    accepting / entry step (reach, stay), the rounds (patrol), 0 (safe)."""

    agent: str
    status: str
    cells: list[list[int]]
    automaton_states: list[int]
    value: int | None
    layers: list[int]
    edges: int
    reason: str = ""

    def to_json(self) -> dict:
        return {
            "status": self.status,
            "value": self.value,
            "reason": self.reason,
            "cells": self.cells,
            "automaton_states": self.automaton_states,
            "layer_sizes": self.layers,
            "edges": self.edges,
        }


def _layers(ab: AgentAbstraction, start: int, known: Known, K: int, budget: int):
    """Forward layers: cells[t] (flat, sorted) and CSR successors t -> t + 1."""
    grid = ab.grid
    cells = [np.array([start], dtype=np.int64)]
    csr = []
    edges = 0
    for t in range(K):
        cur = cells[-1]
        cfg = np.empty((len(cur), ab.n_members, grid.dimension), dtype=np.int64)
        cfg[:, 0, :] = grid.unravel(cur)
        for m, a in enumerate(ab.order[1:], start=1):
            cfg[:, m, :] = known[a][t]
        succ, _ = ab.posts(cfg)
        flat = [
            grid.ravel(np.asarray(s, dtype=np.int64).reshape(-1, grid.dimension))
            if len(s)
            else np.zeros(0, np.int64)
            for s in succ
        ]
        nxt = np.unique(np.concatenate(flat)) if flat else np.zeros(0, np.int64)
        indptr = np.concatenate([[0], np.cumsum([len(f) for f in flat])])
        idx = np.searchsorted(nxt, np.concatenate(flat)) if len(nxt) else np.zeros(0, np.int64)
        edges += len(idx)
        if edges > budget:
            return None, None, edges
        csr.append((indptr, idx))
        cells.append(nxt)
    return cells, csr, edges


def _csr_reduce(vals: np.ndarray, indptr: np.ndarray, fn, empty) -> np.ndarray:
    """fn over each CSR row of vals (rows without entries give ``empty``)."""
    out = np.full(len(indptr) - 1, empty, dtype=vals.dtype)
    has = indptr[1:] > indptr[:-1]
    if has.any() and len(vals):
        red = fn.reduceat(vals, indptr[:-1][has])
        out[has] = red
    return out


def plan_cooperative(
    ab: AgentAbstraction,
    automaton: TaskAutomaton,
    start: Sequence[int],
    known: Known,
    K: int,
    labels_at: Labeler,
    budget: int = 50_000_000,
) -> Plan:
    """The exact plan of one agent (module docstring).  ``known[a][t]`` are the cells of
    the other members at t; ``labels_at(t, flat_cells)`` gives (labels, allowed)."""
    grid = ab.grid
    s0 = int(grid.ravel(np.asarray(start)))
    cells, csr, edges = _layers(ab, s0, known, K, budget)
    if cells is None:
        return Plan(ab.agent, "budget", [], [], None, [], edges, f"over {budget:,} edges")
    delta, acc = automaton.delta, automaton.accepting_mask()
    lab, ok, post = [], [], []
    for t in range(K + 1):
        lb, al = labels_at(t, cells[t])
        lab.append(lb)
        ok.append(al)
        post.append(delta[:, lb.astype(np.int64)])  # (nq, n_t)
    sizes = [len(c) for c in cells]
    v0, path, qs, survives = solve_layers(
        automaton.acceptance, csr, post, ok, acc, automaton.initial
    )
    if path is None:
        return Plan(ab.agent, "infeasible", [], [], None, sizes, edges, _why(automaton, survives))
    out = [grid.unravel(cells[t][c]).tolist() for t, c in enumerate(path)]
    return Plan(ab.agent, "found", out, qs, v0, sizes, edges)


def solve_layers(acceptance: Acceptance, csr, post, ok, acc: np.ndarray, q0: int):
    """The bounded objective on layered successors (module docstring): ``csr[t]`` =
    (indptr, idx) from layer t to t + 1 (layer 0: the start alone), ``post[t]`` the
    automaton's state after each (q, node) of layer t, ``ok[t]`` the allowed nodes.
    Returns ``(value, path of node indices, automaton states, the start survives)``; the
    path is None when no path satisfies it."""
    K = len(post) - 1
    nq = post[0].shape[0]
    surv: list = [None] * (K + 1)
    surv[K] = ok[K].copy()
    for t in range(K - 1, -1, -1):
        ip, ix = csr[t]
        reach = _csr_reduce(surv[t + 1][ix].astype(np.int8), ip, np.maximum, 0)
        surv[t] = ok[t] & reach.astype(bool)
    value, stay = _values(acceptance, K, csr, post, surv, acc, nq)
    v0 = int(value[0][q0, 0])
    found = v0 < INF if acceptance is not Acceptance.BUCHI else v0 >= 1
    if not found:
        return None, None, None, bool(surv[0][0])
    path, qs = _extract(acceptance, K, csr, post, surv, value, stay, q0)
    return v0, path, qs, True


def _why(aut: TaskAutomaton, survives: bool) -> str:
    if not survives:
        return "no path keeps the allowed cells (obstacles, kept predicates) through the horizon"
    return f"no path within the horizon satisfies the objective ({aut.acceptance.value})"


def _values(acceptance, K, csr, post, surv, acc, nq):
    """Backward values per step: (nq, n_t) int64 (module docstring); ``stay`` (co-Buchi)."""
    value, stay = [None] * (K + 1), [None] * (K + 1)
    for t in range(K, -1, -1):
        P = post[t]
        good = surv[t][None, :] & acc[P]
        n_t = P.shape[1]
        if t == K:
            if acceptance is Acceptance.BUCHI:
                value[t] = np.where(surv[t][None, :], good.astype(np.int64), -INF)
            else:
                value[t] = np.where(good, 0, INF)
            stay[t] = good
            continue
        ip, ix = csr[t]
        nxt = np.empty((nq, n_t), dtype=np.int64)
        nst = np.zeros((nq, n_t), dtype=bool)
        for q in range(nq):
            p = np.repeat(P[q], np.diff(ip))  # post-state per edge
            vals = value[t + 1][p, ix]
            if acceptance is Acceptance.BUCHI:
                nxt[q] = _csr_reduce(vals, ip, np.maximum, -INF)
            else:
                nxt[q] = _csr_reduce(vals, ip, np.minimum, INF)
            nst[q] = _csr_reduce(stay[t + 1][p, ix].astype(np.int8), ip, np.maximum, 0).astype(bool)
        alive = surv[t][None, :]
        if acceptance is Acceptance.REACH:
            value[t] = np.where(good, 0, np.where(alive & (nxt < INF), nxt + 1, INF))
        elif acceptance is Acceptance.SAFE:
            value[t] = np.where(good & (nxt == 0), 0, INF)
        elif acceptance is Acceptance.CO_BUCHI:
            stay[t] = good & nst
            value[t] = np.where(stay[t], 0, np.where(alive & (nxt < INF), nxt + 1, INF))
        else:
            value[t] = np.where(alive & (nxt > -INF), nxt + good, -INF)
        if stay[t] is None:
            stay[t] = good
    return value, stay


def _extract(acceptance, K, csr, post, surv, value, stay, q0):
    """Follow an optimal successor from (q0, the start) to K."""
    c, q, path, qs = 0, q0, [0], [q0]
    reached = False
    for t in range(K):
        ip, ix = csr[t]
        opts = ix[ip[c] : ip[c + 1]]
        p = int(post[t][q, c])
        v = value[t + 1][p, opts]
        if acceptance is Acceptance.BUCHI:
            pick = opts[np.argmax(v)]
        elif acceptance is Acceptance.CO_BUCHI and stay[t][q, c]:
            pick = opts[np.flatnonzero(stay[t + 1][p, opts])[0]]
        elif acceptance is Acceptance.REACH and (reached or value[t][q, c] == 0):
            reached = True
            pick = opts[np.flatnonzero(surv[t + 1][opts])[0]]
        else:
            pick = opts[np.argmin(v)]
        c, q = int(pick), p
        path.append(c)
        qs.append(q)
    return path, qs


def free_plan(ab: AgentAbstraction, start: Sequence[int], known: Known, K: int):
    """The cells of a controlled agent without a task that others depend on: at each step
    the successor nearest to chi_i(dt) (as ``plan`` does), a deterministic choice."""
    grid = ab.grid
    cur = np.asarray(start, dtype=np.int64)
    out = [cur.tolist()]
    for t in range(K):
        cfg = np.empty((1, ab.n_members, grid.dimension), dtype=np.int64)
        cfg[0, 0] = cur
        for m, a in enumerate(ab.order[1:], start=1):
            cfg[0, m] = known[a][t]
        succ = np.asarray(ab.posts(cfg)[0][0], dtype=np.int64).reshape(-1, grid.dimension)
        if not len(succ):
            raise SpecError(
                f"agents.{ab.agent}", None, "Post_i is empty (planning:condition): no plan"
            )
        ctr = ab.endpoints(cfg)[0][0]
        d = np.linalg.norm(grid.centers(succ) - ctr, axis=1)
        cur = succ[int(np.argmin(d))]
        out.append(cur.tolist())
    return out


def cell_labels(
    automaton: TaskAutomaton,
    grid: Grid,
    order: Sequence[str],
    forbidden: Sequence[Region],
    keep: Sequence[Distance],
    known: Known,
) -> Labeler:
    """``labels_at(t, flat cells)`` for :func:`plan_cooperative`: region propositions on the
    own cell (exact masks, computed once), predicates with the members' cells at t."""
    region_masks: dict[int, np.ndarray] = {}
    for k, p in enumerate(automaton.sources):
        if isinstance(p.source, Region):
            region_masks[k] = p.source.mask(grid, "meets" if p.meets else "inside")
    forbid = np.zeros(grid.n_cells, dtype=bool)
    for r in forbidden:
        forbid |= r.mask(grid, "meets")
    me = order[0]

    def cells_of(a: str, t: int, own: np.ndarray) -> np.ndarray:
        if a == me:
            return own
        if a not in known:
            raise SpecError("tasks", a, f"agent {a} is not in the m-neighbour set {list(order)}")
        return np.broadcast_to(np.asarray(known[a][t]), own.shape)

    def pred(p: Distance, t: int, own: np.ndarray, some: bool = False) -> np.ndarray:
        ca, cb = cells_of(p.a, t, own), cells_of(p.b, t, own)
        return np.array(
            [p.holds(list(b - a), grid.h, some) for a, b in zip(ca, cb, strict=True)], bool
        )

    def labels_at(t: int, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        own = grid.unravel(flat).reshape(len(flat), grid.dimension)
        lab = np.zeros(len(flat), dtype=np.int64)
        for k, prop in enumerate(automaton.sources):
            src = prop.source
            m = region_masks[k][flat] if isinstance(src, Region) else pred(src, t, own, prop.meets)
            lab |= m.astype(np.int64) << k
        ok = ~forbid[flat]
        for d in keep:
            ok &= pred(d, t, own)
        return lab, ok

    return labels_at
