"""Lassos: ultimately periodic cell sequences, and the search for one on a finite graph.

A run that must hold forever (safe, reach and stay, patrol, a safety or co-Buchi ``ltl``;
:attr:`symabs.synthesis.objectives.TaskAutomaton.forever`) cannot be shown by a finite
prefix, but on a *finite* product (the own cell, the phase of the dependencies' periodic
plans, the automaton state; :mod:`symabs.synthesis.lasso_plan`) a run satisfying it exists
iff a **lasso** does: a path from the initial node to a cycle, the cycle repeated forever.
:func:`find_lasso` decides that exactly, in time linear in the graph's edges:

* ``base``: the nodes a run may visit at all (allowed cells; for a safety task the
  accepting ones too);
* ``core``: the nodes the cycle must stay in (co-Buchi: accepting; a reach task: after the
  goal; else ``base``);
* ``buchi``: masks the cycle must each visit (patrol: the accepting states; several for a
  joint plan, a generalised Buchi condition).

The strongly connected components of the ``core`` subgraph (Tarjan's algorithm, iterative,
compiled with numba for big graphs) that are non-trivial (a cycle: two nodes or a self-loop)
and meet every ``buchi`` mask are the cycles' homes; the nodes of ``core`` that reach one
within ``core`` form the target T; a breadth-first search from the initial node within
``base`` to T gives the shortest prefix (the least entry step into the core), and
breadth-first searches inside the component close the cycle through one node of each
mask.  None means no lasso exists on the graph (exhaustive: every run of a finite graph
that meets the condition has a lasso of this form).

Examples
--------
>>> import numpy as np
>>> indptr, idx = np.array([0, 1, 2, 3, 4]), np.array([1, 2, 3, 2])  # 0->1->2->3->2
>>> everywhere = np.ones(4, bool)
>>> find_lasso(indptr, idx, everywhere, everywhere, [np.array([0, 0, 0, 1], bool)])
([0, 1], [2, 3])
>>> Lasso(((0,), (1,)), ((2,), (3,)))[7]
(3,)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Lasso", "Clock", "find_lasso", "strong_components", "bfs_parents", "COMPILED_EDGES"]

#: Graphs with more edges than this take the compiled strongly connected components.
COMPILED_EDGES = 200_000

Cell = tuple[int, ...]


@dataclass(frozen=True)
class Lasso:
    """An ultimately periodic cell sequence: ``prefix`` (cells at t = 0..P-1), then
    ``cycle`` repeated forever; ``track[t]`` is the cell at step t for every t >= 0 (a
    :class:`symabs.synthesis.cooperative.CellTrack` of any length)."""

    prefix: tuple[Cell, ...]
    cycle: tuple[Cell, ...]

    def __post_init__(self) -> None:
        if not self.cycle:
            raise ValueError("a lasso needs a non-empty cycle")

    def __getitem__(self, t: int) -> Cell:
        if t < len(self.prefix):
            return self.prefix[t]
        return self.cycle[(t - len(self.prefix)) % len(self.cycle)]

    @property
    def offset(self) -> int:
        """The prefix length P (the cycle starts at step P)."""
        return len(self.prefix)

    @property
    def period(self) -> int:
        return len(self.cycle)

    def unrolled(self, K: int) -> list[list[int]]:
        """The cells at t = 0..K."""
        return [list(self[t]) for t in range(K + 1)]

    @classmethod
    def constant(cls, cell: Sequence[int]) -> Lasso:
        """An agent that keeps its cell (e.g. exogenous at rest)."""
        return cls((), (tuple(int(c) for c in cell),))

    def to_json(self) -> dict[str, Any]:
        return {"prefix": [list(c) for c in self.prefix], "cycle": [list(c) for c in self.cycle]}

    @classmethod
    def from_json(cls, data: Any) -> Lasso:
        """The lasso of a controller header (``ValueError`` when malformed)."""
        if not isinstance(data, dict):
            raise ValueError("expected {'prefix': [...], 'cycle': [...]}")
        parts = []
        for key in ("prefix", "cycle"):
            cells = data.get(key)
            if not isinstance(cells, list) or not all(
                isinstance(c, list) and all(isinstance(v, int) for v in c) for c in cells
            ):
                raise ValueError(f"expected {key} as a list of cells (lists of integers)")
            parts.append(tuple(tuple(c) for c in cells))
        return cls(parts[0], parts[1])


@dataclass(frozen=True)
class Clock:
    """The phase of time for lassos of offsets <= ``offset`` and periods dividing
    ``period``: phase(t) = t before ``offset``, then ``offset + (t - offset) mod period``;
    a lasso's cell depends on t through the phase only, and phase p is first reached at
    t = p (so ``track[p]`` is the cell at phase p).

    Examples
    --------
    >>> c = Clock.of([Lasso(((0,),), ((1,), (2,))), Lasso((), ((5,), (6,), (7,)))])
    >>> c.offset, c.period, c.n_phases, [c.phase(t) for t in range(9)]
    (1, 6, 7, [0, 1, 2, 3, 4, 5, 6, 1, 2])
    """

    offset: int
    period: int

    @classmethod
    def of(cls, lassos: Sequence[Lasso]) -> Clock:
        offset = max((x.offset for x in lassos), default=0)
        period = math.lcm(*(x.period for x in lassos)) if lassos else 1
        return cls(offset, period)

    @property
    def n_phases(self) -> int:
        return self.offset + self.period

    def phase(self, t: int) -> int:
        return t if t < self.offset else self.offset + (t - self.offset) % self.period

    def next(self, p: int) -> int:
        return p + 1 if p + 1 < self.n_phases else self.offset


def _tarjan(indptr, idx, active, comp, self_loop):  # pragma: no cover - also compiled
    """Iterative Tarjan over the ``active`` nodes (edges between active nodes): ``comp``
    gets the component of every active node (-1 elsewhere), ``self_loop`` the nodes with an
    edge to themselves; returns the number of components."""
    n = indptr.shape[0] - 1
    index = np.full(n, -1, np.int64)
    low = np.zeros(n, np.int64)
    onstack = np.zeros(n, np.bool_)
    stack = np.empty(n, np.int64)
    cs_node = np.empty(n, np.int64)
    cs_edge = np.empty(n, np.int64)
    sp, counter, ncomp = 0, 0, 0
    for s in range(n):
        if not active[s] or index[s] >= 0:
            continue
        index[s] = counter
        low[s] = counter
        counter += 1
        stack[sp] = s
        sp += 1
        onstack[s] = True
        cs_node[0] = s
        cs_edge[0] = indptr[s]
        cp = 1
        while cp > 0:
            v = cs_node[cp - 1]
            e = cs_edge[cp - 1]
            if e < indptr[v + 1]:
                cs_edge[cp - 1] = e + 1
                w = idx[e]
                if not active[w]:
                    continue
                if w == v:
                    self_loop[v] = True
                if index[w] < 0:
                    index[w] = counter
                    low[w] = counter
                    counter += 1
                    stack[sp] = w
                    sp += 1
                    onstack[w] = True
                    cs_node[cp] = w
                    cs_edge[cp] = indptr[w]
                    cp += 1
                elif onstack[w] and index[w] < low[v]:
                    low[v] = index[w]
            else:
                cp -= 1
                if cp > 0:
                    u = cs_node[cp - 1]
                    if low[v] < low[u]:
                        low[u] = low[v]
                if low[v] == index[v]:
                    while True:
                        sp -= 1
                        w = stack[sp]
                        onstack[w] = False
                        comp[w] = ncomp
                        if w == v:
                            break
                    ncomp += 1
    return ncomp


_COMPILED: list = []


def strong_components(
    indptr: np.ndarray, idx: np.ndarray, active: np.ndarray
) -> tuple[np.ndarray, int, np.ndarray]:
    """``(component per node (-1 inactive), number of components, non-trivial per
    component)`` of the subgraph on ``active`` (non-trivial: two nodes or a self-loop).

    Examples
    --------
    >>> import numpy as np
    >>> comp, n, nontrivial = strong_components(
    ...     np.array([0, 1, 2, 3]), np.array([1, 0, 2]), np.ones(3, bool))
    >>> n, bool(comp[0] == comp[1]), nontrivial[comp].tolist()
    (2, True, [True, True, True])
    """
    n = len(indptr) - 1
    comp = np.full(n, -1, np.int64)
    self_loop = np.zeros(n, np.bool_)
    args = (
        np.ascontiguousarray(indptr, np.int64),
        np.ascontiguousarray(idx, np.int64),
        np.ascontiguousarray(active, np.bool_),
        comp,
        self_loop,
    )
    ncomp = _compiled_tarjan()(*args) if len(idx) > COMPILED_EDGES else _tarjan(*args)
    sizes = np.bincount(comp[comp >= 0], minlength=ncomp)
    nontrivial = sizes >= 2
    loops = comp[self_loop]
    nontrivial[loops[loops >= 0]] = True
    return comp, int(ncomp), nontrivial


def _bfs_queue(indptr, idx, sources, within, parent, dist):  # pragma: no cover - compiled
    """Queue breadth-first search (the compiled twin of :func:`bfs_parents`)."""
    n = indptr.shape[0] - 1
    queue = np.empty(n, np.int64)
    head, tail = 0, 0
    for s in sources:
        if parent[s] == -2:
            parent[s] = -1
            dist[s] = 0
            queue[tail] = s
            tail += 1
    while head < tail:
        v = queue[head]
        head += 1
        for e in range(indptr[v], indptr[v + 1]):
            w = idx[e]
            if within[w] and parent[w] == -2:
                parent[w] = v
                dist[w] = dist[v] + 1
                queue[tail] = w
                tail += 1


def _reverse_kernel(indptr, idx, rindptr, ridx):  # pragma: no cover - compiled
    """Counting sort of the edges by target: the reversed CSR (rindptr given)."""
    n = indptr.shape[0] - 1
    fill = rindptr[:-1].copy()
    for v in range(n):
        for e in range(indptr[v], indptr[v + 1]):
            w = idx[e]
            ridx[fill[w]] = v
            fill[w] += 1


def _jit(fn):
    """``fn`` compiled with numba (once), or None when the kernels may not run."""
    from .kernels import compiled

    if not compiled():
        return None
    for f, c in _COMPILED:
        if f is fn:
            return c
    import numba

    c = numba.njit(nogil=True, cache=False)(fn)
    _COMPILED.append((fn, c))
    return c


def _compiled_tarjan():
    return _jit(_tarjan) or _tarjan


def _edges_of(indptr: np.ndarray, idx: np.ndarray, nodes: np.ndarray):
    """(source, target) of every edge leaving ``nodes`` (vectorised CSR gather)."""
    starts, counts = indptr[nodes], indptr[nodes + 1] - indptr[nodes]
    total = int(counts.sum())
    src = np.repeat(nodes, counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    pos = np.arange(total, dtype=np.int64) - first + np.repeat(starts, counts)
    return src, idx[pos]


def bfs_parents(
    indptr: np.ndarray, idx: np.ndarray, sources: np.ndarray, within: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Level-synchronous breadth-first search from ``sources`` over the nodes ``within``
    (sources included as given): ``(parent, distance)`` of every node (parent -1 a source,
    -2 not reached), so following parents gives a shortest path."""
    n = len(indptr) - 1
    parent = np.full(n, -2, np.int64)
    dist = np.full(n, np.iinfo(np.int64).max, np.int64)
    kernel = _jit(_bfs_queue) if len(idx) > COMPILED_EDGES else None
    if kernel is not None:
        kernel(indptr, idx, np.asarray(sources, np.int64), within, parent, dist)  # dups: once
        return parent, dist
    frontier = np.unique(np.asarray(sources, np.int64))
    parent[frontier] = -1
    dist[frontier] = 0
    level = 0
    while len(frontier):
        level += 1
        src, dst = _edges_of(indptr, idx, frontier)
        keep = within[dst] & (parent[dst] == -2)
        dst, src = dst[keep], src[keep]
        dst, first = np.unique(dst, return_index=True)
        parent[dst] = src[first]
        dist[dst] = level
        frontier = dst
    return parent, dist


def _path_to(parent: np.ndarray, node: int) -> list[int]:
    out = [node]
    while parent[out[-1]] >= 0:
        out.append(int(parent[out[-1]]))
    return out[::-1]


def _reverse(indptr: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR of the reversed graph."""
    n = len(indptr) - 1
    rindptr = np.concatenate([[0], np.cumsum(np.bincount(idx, minlength=n))]).astype(np.int64)
    kernel = _jit(_reverse_kernel) if len(idx) > COMPILED_EDGES else None
    if kernel is not None:
        ridx = np.empty(len(idx), np.int64)
        kernel(indptr, idx, rindptr, ridx)
        return rindptr, ridx
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    return rindptr, src[np.argsort(idx, kind="stable")]


def _segment(indptr, idx, src: int, targets: np.ndarray, within: np.ndarray, step: bool):
    """A shortest path src -> a node of ``targets`` inside ``within`` (at least one edge
    when ``step``); [src] when src is a target and not ``step``."""
    if not step and targets[src]:
        return [src]
    succ = idx[indptr[src] : indptr[src + 1]]
    succ = succ[within[succ]]
    if not len(succ):
        return None
    parent, dist = bfs_parents(indptr, idx, succ, within)
    hit = np.flatnonzero(targets & (parent != -2))
    if not len(hit):
        return None
    return [src, *_path_to(parent, int(hit[np.argmin(dist[hit])]))]


def find_lasso(
    indptr: np.ndarray,
    idx: np.ndarray,
    base: np.ndarray,
    core: np.ndarray,
    buchi: Sequence[np.ndarray] = (),
    init: int = 0,
) -> tuple[list[int], list[int]] | None:
    """``(prefix nodes, cycle nodes)`` of a lasso from ``init`` (module docstring): every
    node in ``base``, the cycle inside ``core`` through a node of every ``buchi`` mask; the
    prefix is a shortest path from ``init`` into the nodes of ``core`` that reach such a
    cycle.  None when there is none (exhaustive)."""
    base = np.asarray(base, bool)
    core = np.asarray(core, bool) & base
    if not base[init]:
        return None
    comp, ncomp, nontrivial = strong_components(indptr, idx, core)
    if not ncomp:
        return None
    good = nontrivial.copy()
    for m in buchi:
        seen = np.zeros(ncomp, bool)
        sel = np.asarray(m, bool) & (comp >= 0)
        seen[comp[sel]] = True
        good &= seen
    home = (comp >= 0) & good[np.maximum(comp, 0)]
    if not home.any():
        return None
    rindptr, ridx = _reverse(indptr, idx)
    target = bfs_parents(rindptr, ridx, np.flatnonzero(home), core)[0] != -2
    parent, dist = bfs_parents(indptr, idx, np.array([init]), base)
    hit = np.flatnonzero(target & (parent != -2))
    if not len(hit):
        return None
    entry = int(hit[np.argmin(dist[hit])])  # the least entry step (the first such node)
    prefix = _path_to(parent, entry)
    to_home = _segment(indptr, idx, entry, home, core, False)
    assert to_home is not None  # entry reaches home within core (the target's definition)
    prefix += to_home[1:]
    v = prefix.pop()
    inside = comp == comp[v]
    cycle, cur = [v], v
    for m in buchi:
        seg = _segment(indptr, idx, cur, np.asarray(m, bool) & inside, inside, False)
        assert seg is not None  # the component meets every mask and is strongly connected
        cycle += seg[1:]
        cur = seg[-1]
    close = _segment(indptr, idx, cur, np.arange(len(inside)) == v, inside, cur == v)
    assert close is not None  # a non-trivial strongly connected component
    cycle += close[1:-1]
    return prefix, cycle
