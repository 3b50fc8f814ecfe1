"""Agent i's robust game on its abstraction TS_i (Definition 3.15 individual:ts).

The state is the m-cell configuration ``l = (l_i, l_j, ...)`` of i's m-neighbour set (in the
order of :func:`symabs.model.neighbors.neighborhood`).  Agent i chooses its successor
``l_i'`` in Post_i(l_i; pr_i(l)) (the engine's one rule,
:meth:`symabs.engine.transys.AgentAbstraction.posts`); every other member j moves to any cell
of its *envelope* E_j(l_j), a fixed stencil of cell offsets that contains every cell j can
reach in one step (:mod:`symabs.synthesis.envelopes`: a controlled member's cells meeting
B(x_{l_j,G}, M dt + r_j), an exogenous member's prescribed or adversarial moves; each an
obligation).  An exogenous member leaving the workspace loses the game (outside the
workspace there is no abstraction).

Moves of a controlled member outside the workspace do not exist (its Post lies inside it).
Arrays are flat over the configurations in the lexicographic order of the members' flat
cells (as :meth:`symabs.engine.transys.AgentAbstraction.configurations`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import SpecError
from ..engine.transys import AgentAbstraction
from ..model.cells import BallCells, Grid
from ..spec.model import budget_refusal
from ..spec.tasks import Distance, Region
from .envelopes import Envelope
from .kernels import any_successor, successor_table
from .objectives import TaskAutomaton

__all__ = [
    "RobustGame",
    "own_successor_offsets",
    "label_arrays",
    "erode",
    "GAME_MEMORY",
]

#: Bytes a game may hold (successor table, labels, fixed-point arrays); above it, refused.
GAME_MEMORY = 4 * 2**30


# -- the own successors -------------------------------------------------------------------
def _offset_rows(rc: BallCells, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row of relative ball cells: ``(offsets (R, Q, n) padded, counts (R,))``."""
    big = 1 + int(
        max(
            np.abs(rc.cols).max(initial=0),
            np.abs(rc.k0).max(initial=0),
            np.abs(rc.k1).max(initial=0),
        )
    )
    shifted = BallCells(rc.cols + big, rc.k0 + big, rc.k1 + big, (2 * big + 1,) * n)
    rows, cells = shifted.selected()
    R = rc.k0.shape[0]
    cnt = np.bincount(rows, minlength=R)
    Q = int(cnt.max(initial=0))
    out = np.zeros((R, max(Q, 1), n), dtype=np.int64)
    slot = np.arange(len(rows)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    out[rows, slot] = cells - big
    return out, cnt


def own_successor_offsets(ab: AgentAbstraction) -> tuple[np.ndarray, np.ndarray]:
    """Post_i's successor offsets (from the own cell) of every offset pattern of a
    translation-invariant agent: ``(offsets (P, Q, n), counts (P,))`` from the pattern table
    (the engine's one rule; cells outside the workspace are dropped per configuration)."""
    pt = ab.patterns()
    return _offset_rows(pt.cells(), ab.grid.dimension)


# -- labels ---------------------------------------------------------------------------------
def _member_axes(shape_counts: Sequence[int], A: int) -> list[list[np.ndarray]]:
    """Broadcastable index arrays of each member's axes over the state array."""
    n = len(shape_counts)
    full = tuple(shape_counts) * A
    out = []
    for m in range(A):
        axes = []
        for k in range(n):
            s = [1] * (A * n)
            s[m * n + k] = full[m * n + k]
            axes.append(np.arange(full[m * n + k]).reshape(s))
        out.append(axes)
    return out


def _pair_table(p: Distance, grid: Grid, some: bool = False) -> np.ndarray:
    """The predicate on every cell offset (b - a), indexed by offset + (count - 1) (``some``:
    for some pair of points, :meth:`symabs.spec.tasks.Distance.holds`)."""
    spans = [2 * c - 1 for c in grid.counts]
    tab = np.zeros(spans, dtype=bool)
    for idx in itertools.product(*(range(s) for s in spans)):
        off = [k - (c - 1) for k, c in zip(idx, grid.counts, strict=True)]
        tab[idx] = p.holds(off, grid.h, some)
    return tab


def _prop_mask(src, meets: bool, grid: Grid, order: Sequence[str], owner: str, axes) -> np.ndarray:
    """A proposition over the states (broadcast shape)."""
    if isinstance(src, Region):
        m = src.mask(grid, "meets" if meets else "inside").reshape(grid.counts)
        return m[tuple(axes[0])]
    for who in (src.a, src.b):
        if who not in order:
            raise SpecError(
                src.field,
                src.text(),
                f"agent {who} is not in the m-neighbour set {list(order)} of agent {owner}: "
                "the predicate is not a function of its configuration",
            )
    a, b = order.index(src.a), order.index(src.b)
    tab = _pair_table(src, grid, meets)
    idx = tuple(axes[b][k] - axes[a][k] + (c - 1) for k, c in enumerate(grid.counts))
    return tab[idx]


def label_arrays(
    grid: Grid,
    order: Sequence[str],
    automaton: TaskAutomaton,
    forbidden: Sequence[Region],
    keep: Sequence[Distance],
) -> tuple[np.ndarray, np.ndarray]:
    """``(labels, allowed)`` over the states (flat): the bitmask of the automaton's
    propositions, and the states whose own cell meets no ``forbidden`` region and whose
    members satisfy every ``keep`` predicate (exact)."""
    A = len(order)
    axes = _member_axes(grid.counts, A)
    shape = tuple(grid.counts) * A
    dtype = np.uint8 if len(automaton.propositions) <= 8 else np.int64
    lab = np.zeros(shape, dtype=dtype)
    for k, p in enumerate(automaton.sources):
        lab |= (_prop_mask(p.source, p.meets, grid, order, order[0], axes) * (1 << k)).astype(dtype)
    ok = np.ones(shape, dtype=bool)
    for r in forbidden:
        ok &= ~_prop_mask(r, True, grid, order, order[0], axes)
    for d in keep:
        ok &= _prop_mask(d, False, grid, order, order[0], axes)
    return lab.reshape(-1), ok.reshape(-1)


# -- erosion --------------------------------------------------------------------------------
def _runs(offsets: np.ndarray) -> list[tuple[tuple[int, ...], int, int]]:
    """The stencil as runs along its last axis: (prefix, first, last)."""
    out = []
    rows = sorted(map(tuple, offsets.tolist()))
    for prefix, grp in itertools.groupby(rows, key=lambda o: o[:-1]):
        last = [o[-1] for o in grp]
        start = prev = last[0]
        for v in last[1:]:
            if v != prev + 1:
                out.append((prefix, start, prev))
                start = v
            prev = v
        out.append((prefix, start, prev))
    return out


def erode(W: np.ndarray, axis0: int, offsets: np.ndarray, outside: bool) -> np.ndarray:
    """AND over the stencil: ``out[.., l, ..] = all(W[.., l + e, ..] for e in offsets)`` on
    the n axes ``axis0 ..`` of the member; cells outside the grid read ``outside``."""
    n = offsets.shape[1]
    ext = np.abs(offsets).max(axis=0)
    pad = [(0, 0)] * W.ndim
    for k in range(n):
        pad[axis0 + k] = (int(ext[k]), int(ext[k]))
    P = np.pad(W, pad, constant_values=outside)
    sizes = W.shape

    def window(prefix: Sequence[int], a: int, b: int, source: np.ndarray, last_base: int) -> tuple:
        sl = [slice(None)] * W.ndim
        for k in range(n - 1):
            s = int(ext[k]) + prefix[k]
            sl[axis0 + k] = slice(s, s + sizes[axis0 + k])
        s = last_base + a
        sl[axis0 + n - 1] = slice(s, s + sizes[axis0 + n - 1])
        return tuple(sl)

    out = np.ones(sizes, dtype=bool)
    runs = _runs(offsets)
    if len(offsets) <= 2 * len(runs) + 4:  # small stencil: one AND per offset
        for prefix, a, b in runs:
            for v in range(a, b + 1):
                out &= P[window(prefix, v, v, P, int(ext[n - 1]))]
        return out
    last = axis0 + n - 1
    zeros = np.cumsum(~P, axis=last, dtype=np.int32)
    zeros = np.concatenate([np.zeros_like(np.take(zeros, [0], axis=last)), zeros], axis=last)
    cache: dict[int, np.ndarray] = {}
    L = P.shape[last]
    for prefix, a, b in runs:
        w = b - a + 1
        if w not in cache:  # all(P[k .. k + w - 1]) for every start k
            hi = np.take(zeros, np.arange(w, L + 1), axis=last)
            lo = np.take(zeros, np.arange(0, L + 1 - w), axis=last)
            cache[w] = hi == lo
        out &= cache[w][window(prefix, a, b, cache[w], int(ext[n - 1]))]
    return out


# -- the game -------------------------------------------------------------------------------
@dataclass
class RobustGame:
    """Agent i's robust game: ``successors[s, q]`` is the state index of (own successor q of
    state s, the other members where they are) or ``n_states`` (no successor);
    ``envelopes`` the members' stencils (order[1:])."""

    agent: str
    order: tuple[str, ...]
    grid: Grid
    successors: np.ndarray
    envelopes: tuple[Envelope, ...]
    automaton: TaskAutomaton
    labels: np.ndarray
    allowed: np.ndarray
    seconds: dict[str, float] = field(default_factory=dict)
    #: contract regions per member of ``order`` (flat bool over the grid's cells, None: no
    #: contract): the own one is guaranteed (folded into ``allowed``), the others' assumed
    #: (their envelope moves restricted to E_j(l_j) ∩ R_j, docs/synthesis.md "Contracts")
    regions: tuple[np.ndarray | None, ...] = ()

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.grid.counts) * len(self.order)

    @property
    def n_states(self) -> int:
        return int(self.successors.shape[0])

    @property
    def n_edges(self) -> int:
        """Edges of the game graph: (state, own successor, members' envelope moves)."""
        moves = math.prod(len(e.offsets) for e in self.envelopes)
        return int(np.count_nonzero(self.successors < self.n_states)) * moves

    def eroded(self, W: np.ndarray) -> np.ndarray:
        """The configurations every envelope move of the members takes into W (the
        erosion over the members' cell axes), flat, with the sentinel ``False`` appended."""
        E = W.reshape(self.shape)
        n = self.grid.dimension
        for m, env in enumerate(self.envelopes, start=1):
            R = self.assumed(m)
            if R is not None:  # a move of j outside R_j does not exist: reads as a win
                E = E | ~R
            E = erode(E, m * n, env.offsets, not env.leaves_loses)
        return np.concatenate([E.reshape(-1), [False]])

    def assumed(self, m: int) -> np.ndarray | None:
        """Member m's contract region broadcast over the state array (None: no contract)."""
        R = self.regions[m] if m < len(self.regions) else None
        if R is None:
            return None
        n, A = self.grid.dimension, len(self.order)
        shape = [1] * (A * n)
        shape[m * n : (m + 1) * n] = self.grid.counts
        return R.reshape(shape)

    def cpre(self, W: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """The robust predecessor of W (flat bool over the states): the states with a
        successor l_i' in Post_i such that every envelope move of the members lands in W
        (an erosion, then a union over i's successors); at the states ``idx`` only when
        given (the values there)."""
        ext = self.eroded(W)
        if idx is None:
            return ext[self.successors].any(axis=1)
        return any_successor(ext, self.successors, idx)

    def moves(self, state: int) -> list[tuple[int, list[int]]]:
        """The own successors of one state and, per successor, every state the members'
        envelope moves lead to (-1: leaves the workspace and loses)."""
        cfg = np.array(np.unravel_index(state, self.shape)).reshape(len(self.order), -1)
        out = []
        for t in self.successors[state]:
            if t >= self.n_states:
                continue
            own = np.array(np.unravel_index(int(t), self.shape)).reshape(len(self.order), -1)[0]
            out.append((int(t), self._landings(own, cfg)))
        return out

    def _landings(self, own: np.ndarray, cfg: np.ndarray) -> list[int]:
        counts = np.array(self.grid.counts)
        per = []
        for m, env in enumerate(self.envelopes, start=1):
            cells = cfg[m] + env.offsets
            ins = np.all((cells >= 0) & (cells < counts), axis=1)
            R = self.regions[m] if m < len(self.regions) else None
            keep = ins.copy()
            if R is not None:  # the contract: j stays in R_j
                keep[ins] &= R[np.ravel_multi_index(tuple(cells[ins].T), self.grid.counts)]
            opts: list[tuple[int, ...] | None] = [tuple(c) for c in cells[keep].tolist()]
            if env.leaves_loses and not ins.all():
                opts.append(None)
            per.append(opts)
        out = []
        for combo in itertools.product(*per):
            if any(c is None for c in combo):
                out.append(-1)
            else:
                full = np.concatenate([own, *[np.array(c) for c in combo]])
                out.append(int(np.ravel_multi_index(tuple(full), self.shape)))
        return out

    @staticmethod
    def build(
        ab: AgentAbstraction,
        envelopes: Sequence[Envelope],
        automaton: TaskAutomaton,
        forbidden: Sequence[Region],
        keep: Sequence[Distance],
        memory_limit: int = GAME_MEMORY,
        regions: Sequence[np.ndarray | None] = (),
    ) -> RobustGame:
        """The game of ``ab``'s agent (translation-invariant agents: the successor offsets of
        the pattern table), or a refusal with its estimate; ``regions`` the contract regions
        per member of the order (:attr:`regions`)."""
        import time

        grid, A = ab.grid, ab.n_members
        S = grid.n_cells**A
        est = estimate_bytes(ab, automaton)
        if est > memory_limit:
            raise budget_refusal(
                f"tasks.{ab.agent}",
                f"{S:,} configurations",
                f"the robust game of agent {ab.agent} ({grid.n_cells:,}^{A} configurations)",
                est,
                memory_limit,
                "bytes",
                bytes_per_unit=1,
                hint="mode = 'cooperative' plans it on TS_i with its neighbours' plans",
            )
        if not ab.use_patterns:
            raise SpecError(
                f"agents.{ab.agent}.dynamics",
                None,
                "robust synthesis needs translation-invariant dynamics (offset patterns); "
                "use mode = 'cooperative'",
            )
        t0 = time.perf_counter()
        off, cnt = own_successor_offsets(ab)
        t1 = time.perf_counter()
        succ = _successor_table(ab, off, cnt)
        t2 = time.perf_counter()
        lab, ok = label_arrays(grid, ab.order, automaton, forbidden, keep)
        regs = tuple(regions) + (None,) * (A - len(regions))
        for m, R in enumerate(regs):  # own cell in R_i (guaranteed), members in R_j (assumed)
            if R is not None:
                shape = [1] * (A * grid.dimension)
                shape[m * grid.dimension : (m + 1) * grid.dimension] = grid.counts
                ok = (ok.reshape(tuple(grid.counts) * A) & R.reshape(shape)).reshape(-1)
        secs = {"patterns": t1 - t0, "successors": t2 - t1, "labels": time.perf_counter() - t2}
        return RobustGame(
            ab.agent, ab.order, grid, succ, tuple(envelopes), automaton, lab, ok, secs, regs
        )


def estimate_bytes(ab: AgentAbstraction, automaton: TaskAutomaton) -> int:
    """Bytes of the game and its fixed points: the successor table (about 4 bytes per
    state and successor slot, up to 24 slots assumed), labels, and a few arrays per
    automaton state."""
    S = ab.grid.n_cells**ab.n_members
    slots = 24
    return int(S * (4 * slots + 2 + 8 * automaton.n_states + 8))


def _successor_table(ab: AgentAbstraction, off: np.ndarray, cnt: np.ndarray) -> np.ndarray:
    """successors[s, q] (int32 where it fits): the state of own successor q of state s."""
    grid, A, n = ab.grid, ab.n_members, ab.grid.dimension
    N = grid.n_cells
    S, R = N**A, N ** (A - 1)
    Q = off.shape[1]
    dtype = np.int32 if S < 2**31 - 1 else np.int64
    spans, shift = ab.integrator.digits() if ab.integrator is not None else ([], [])
    fast = successor_table(grid.counts, A, off, cnt, spans, shift, dtype)
    if fast is not None:
        return fast
    out = np.empty((S, Q), dtype=dtype)
    counts = np.array(grid.counts, dtype=np.int64)
    chunk = max(1, 2**22 // max(1, Q * n))
    for s0 in range(0, S, chunk):
        s = np.arange(s0, min(S, s0 + chunk), dtype=np.int64)
        cfg = ab.configurations(s)  # (C, A, n)
        key = ab.pattern_keys(cfg - cfg[:, :1, :])
        own = cfg[:, 0, :]
        u = own[:, None, :] + off[key]  # (C, Q, n)
        valid = np.all((u >= 0) & (u < counts), axis=2) & (
            np.arange(Q)[None, :] < cnt[key][:, None]
        )
        uflat = np.ravel_multi_index(
            tuple(np.moveaxis(np.where(valid[..., None], u, 0), -1, 0)), grid.counts
        )
        t = uflat * R + (s % R)[:, None]
        out[s0 : s0 + len(s)] = np.where(valid, t, S)
    return out
