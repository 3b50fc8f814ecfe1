"""Pattern tables of translation-invariant agents (Definition 3.15 individual:ts): the
endpoint offset chi_i(dt) - x_{l_i,G} and its proven margin per offset pattern, one validated
integration per orbit of the proved symmetries (:mod:`symabs.model.symmetry`), and the exact
transition counts over all configurations, per pattern, without a loop over configurations.

The table is built by and for a :class:`symabs.engine.transys.AgentAbstraction` (its integration
tiers, its one Post rule); this module holds the table and the engine's limits.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ResourceRefusal
from ..model.cells import (
    BallCells,
    CompactCells,
    ball_box_counts,
    blocking,
    box_counts,
    never_blocking,
)

__all__ = [
    "PatternTable",
    "pattern_seconds",
    "pattern_keys",
    "offset_spans",
    "realizable",
    "realizable_patterns",
    "own_cells",
    "MEMORY_LIMIT",
    "TIME_LIMIT_S",
    "PATTERN_SECONDS",
    "KEY_SECONDS",
    "COMPILED_PATTERN_SECONDS",
    "COMPILED_KEY_SECONDS",
    "COUNT_SECONDS",
    "MATERIALIZE",
    "CHUNK",
    "PATTERN_CHUNK",
]

MEMORY_LIMIT = 8 * 2**30
TIME_LIMIT_S = 600.0  # a table estimated longer is refused (``table --budget F`` scales it)
PATTERN_SECONDS = 8e-5  # one validated pattern (tiers; agent 4 of Section 6: 6.6e-5 to 9.6e-5)
KEY_SECONDS = 1.1e-7  # measured cost of one pattern key under one symmetry (canonical)
#: The same with the compiled kernels (symabs.rigorous.compiled.rk4, compiled_orbits): one orbit,
#: integrated and counted (agent 4 of Section 6, unrolled tape: 2.9e-5 to 3.4e-5), and one
#: key under one symmetry (representatives and unfolding: 1.2e-8).
COMPILED_PATTERN_SECONDS = 3e-5
COMPILED_KEY_SECONDS = 1.5e-8
COUNT_SECONDS = 2.2e-6  # the numpy counts of one orbit's representative (agent 4, Section 6)
CHUNK = 200_000  # patterns per chunk of the counts (bounds their memory)
PATTERN_CHUNK = 100_000  # patterns per chunk of the integration
ORBIT_CHUNK = 4_000_000  # patterns per chunk of the compiled orbit representatives
#: Tables of at most this many patterns keep every pattern's successor offsets (compact);
#: larger ones apply the one rule to the patterns asked for (the same cells, O(1) each).
MATERIALIZE = 4_000_000


@dataclass
class PatternTable:
    """Endpoint offsets chi_i(dt) - x_{l_i,G} and margins per offset pattern.

    Patterns are the offsets of the other members' cells relative to agent i's cell, each
    coordinate in ``-(c_j - 1) .. c_j - 1``; the key of a pattern is its mixed-radix index."""

    abstraction: Any  # the symabs.engine.transys.AgentAbstraction it belongs to (no import: layer)
    delta: np.ndarray  # (P, n)
    eps: np.ndarray  # (P,)
    spans: tuple[int, ...]
    shift: np.ndarray
    _cells: BallCells | None = None
    integrated: int = 0  # patterns integrated (one per orbit of the symmetries)
    #: (representative keys, orbit sizes) when the table was built one orbit at a time
    orbits: tuple[np.ndarray, np.ndarray] | None = None
    #: the largest margin of the integrated patterns (``inf`` when one has no bound); None
    #: when unknown (a table read from a store, whose attributes hold it)
    eps_max: float | None = None
    #: seconds of the build's phases: "representatives", "integration", "unfolding" (empty
    #: for a table that was not built here)
    seconds: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        agent = getattr(self.abstraction, "agent", "?")
        parts = [f"agent {agent}", f"{len(self.eps):,} patterns", f"{self.integrated:,} integrated"]
        return one_line("PatternTable", [*parts, f"{self.nbytes / 2**20:.3g} MiB"])

    @staticmethod
    def build(
        ab: Any,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
    ) -> PatternTable:
        """Validate every offset pattern, or refuse with the estimate (memory or time)."""
        n, A = ab.grid.dimension, ab.n_members
        spans = ab._spans
        P = math.prod(spans)
        need = P * (n + 1) * 8 * 4
        what = f"the pattern table of agent {ab.agent} ({P:,} offset patterns)"
        if need > memory_limit:
            raise ResourceRefusal(what, need, memory_limit)
        est = pattern_seconds(P, len(ab.symmetries), n, realizable_patterns(ab.grid.counts, A))
        if est > time_limit_s:
            raise ResourceRefusal.time(what, est, time_limit_s)
        return PatternTable._build_orbits(ab, progress, est)

    @staticmethod
    def _build_orbits(
        ab: Any, progress: Callable[[float], None] | None, est: float
    ) -> PatternTable:
        """:meth:`build`: the orbit representative of every pattern, computed once
        (:func:`_representatives`); one integration per representative that some
        configuration has (:func:`realizable`); the others unfolded, chi(p) = Q^T chi(Q p);
        the orbits and their sizes kept for :meth:`count_transitions` (None when every
        pattern is integrated).

        A pattern that no configuration of the grid has is not integrated: it holds
        ``delta = 0`` and ``eps = inf`` ("no bound"; Post of a configuration never reads
        it, its counts are 0, and its rule selects no cell).  Realizability is the same on
        an orbit (a proved symmetry maps the grid's index box onto itself, see
        :meth:`count_transitions`), so an orbit is integrated or skipped whole.  Agent 4 of
        Section 6: 56 % of the 5.7e7 patterns are realizable (the members' offsets must fit
        in 44 cells per axis)."""
        P = math.prod(ab._spans)
        compiled = _orbit_build(P)
        t0 = time.perf_counter()
        own, rep, which = _representatives(ab, P, compiled, progress)
        t1 = time.perf_counter()
        if compiled:  # a long build (estimate est) runs with the tape's straight-line module
            from ..rigorous.compiled.rk4 import specialize_for

            specialize_for(
                getattr(ab._field, "program", None), est, getattr(progress, "note", None)
            )
        delta, eps = np.zeros((P, ab.grid.dimension)), np.full(P, np.inf)
        for s in range(0, len(own), PATTERN_CHUNK):
            k = own[s : s + PATTERN_CHUNK]
            rel = _pattern_offsets(k, ab._spans, ab._shift, ab.n_members, ab.grid.dimension)
            delta[k], eps[k] = ab._integrate_offsets(rel)
            if progress:
                progress(0.05 + 0.4 * min(1.0, (s + len(k)) / len(own)))
        t2 = time.perf_counter()
        sizes = _unfold(ab, own, rep, which, delta, eps)
        del rep, which
        took = {
            "representatives": t1 - t0,
            "integration": t2 - t1,
            "unfolding": time.perf_counter() - t2,
        }
        orbits = (own, sizes) if len(own) < P else None
        top = float(np.max(eps[own], initial=0.0))  # of every orbit, before _keep
        table = PatternTable(
            ab, delta, eps, ab._spans, ab._shift, integrated=len(own), orbits=orbits
        )
        table._keep(ab._cache)
        table.eps_max = max([top] + [float(v[1]) for v in ab._cache.values()])
        table.seconds = took
        if progress:
            progress(0.5)
        return table

    def _keep(self, cache: dict[bytes, tuple[np.ndarray, float]]) -> None:
        """Patterns already answered (``post``, reachability) keep their pair: each
        pattern's (delta, eps) is computed once per abstraction."""
        if not cache or not self.spans:
            return
        ab = self.abstraction
        rel = np.stack([np.frombuffer(k, dtype=np.int64) for k in cache])
        rel = rel.reshape(len(cache), ab.n_members, ab.grid.dimension)
        got = list(cache.values())
        k = self.key(rel)
        self.delta[k] = np.array([g[0] for g in got])
        self.eps[k] = np.array([g[1] for g in got])

    def lookup(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Endpoint offsets and margins of offset patterns rel (P, A, n)."""
        k = pattern_keys(rel, self.spans, self.shift)
        return self.delta[k], self.eps[k]

    def key(self, configs: np.ndarray) -> np.ndarray:
        """Pattern keys of configurations (C, A, n)."""
        return pattern_keys(configs - configs[:, :1, :], self.spans, self.shift)

    def endpoints(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = self.key(configs)
        return self.abstraction._compose(configs[:, 0, :], self.delta[k], self.eps[k])

    def cells(self, k: np.ndarray | None = None) -> BallCells:
        """The successor offsets of every pattern (the one rule in the own cell's frame), or
        of the patterns ``k``; stored compactly (:class:`symabs.model.cells.CompactCells`)."""
        if self._cells is None and len(self.eps) > MATERIALIZE:
            kk = np.arange(len(self.eps)) if k is None else k
            return self.abstraction.relative_cells(self.delta[kk], self.eps[kk])
        if self._cells is None:
            self._cells = self._compact_cells()
        c = self._cells
        if isinstance(c, BallCells):
            return c if k is None else BallCells(c.cols[k], c.k0[k], c.k1[k], c.counts)
        return c.rows(k)

    def _compact_cells(self) -> CompactCells | BallCells:
        """The successor offsets of every pattern, computed in chunks of :data:`CHUNK`
        patterns (the rule is per pattern) and joined compactly; at once when the chunks'
        column patterns differ."""
        rc, P = self.abstraction.relative_cells, len(self.eps)
        if P <= CHUNK:
            return CompactCells.of(rc(self.delta, self.eps))
        parts = [
            CompactCells.of(rc(self.delta[s : s + CHUNK], self.eps[s : s + CHUNK]))
            for s in range(0, P, CHUNK)
        ]
        joined = CompactCells.concat(parts)
        return joined if joined is not None else CompactCells.of(rc(self.delta, self.eps))

    @property
    def nbytes(self) -> int:
        """Bytes held by the table: offsets, margins, the compact successor offsets (tables
        of at most :data:`MATERIALIZE` patterns) and the orbits."""
        self.cells(np.zeros(0, dtype=np.int64))
        c = self._cells
        held = (
            0
            if c is None
            else (c.nbytes if isinstance(c, CompactCells) else c.cols.nbytes + 2 * c.k0.nbytes)
        )
        orb = 0 if self.orbits is None else self.orbits[0].nbytes + self.orbits[1].nbytes
        return int(self.delta.nbytes + self.eps.nbytes + held + orb)

    def successors(self, configs: np.ndarray) -> tuple[list[list[list[int]]], np.ndarray]:
        """Post_i of configurations (C, A, n) from the pattern table: cells and dropped."""
        rc = self.cells(self.key(configs))
        own = configs[:, 0, :]
        bc = BallCells(
            rc.cols + own[:, None, :-1],
            rc.k0 + own[:, -1:],
            rc.k1 + own[:, -1:],
            self.abstraction.grid.counts,
        )
        return bc.cells_per_row(), bc.totals()[1]

    def count_transitions(self, progress: Callable[[float], None] | None = None):
        """Exact (transitions, dropped, blocking) over all configurations, per pattern and
        successor offset, without a loop over configurations: for a pattern with member
        offsets R and a successor offset o, the own cells c with every member and c + o
        inside the grid form a box, counted axis by axis (:func:`symabs.model.cells.box_counts`),
        in chunks of patterns.

        A table built one orbit at a time counts each orbit's representative times the
        orbit's size.  That is exact: a proved symmetry Q permutes only coordinates with
        equal cell sides and counts (:mod:`symabs.model.symmetry`), so it maps the grid's index
        box and its cells to themselves (negating an axis reflects it about its centre);
        the successor offsets of Q p are Q applied to those of p (delta(Q p) = Q delta(p)
        exactly, the same eps, and the rule selects the exact set of cells meeting the
        ball, a set that Q maps to the set of the image ball); and Q acts on the own cells
        as a bijection of the index box (axes permuted, negated axes reflected, c -> N - 1
        - c) that maps the workspace onto itself, so it maps the configurations of p, their
        successors inside the grid, those outside and the blocking ones to those of Q p."""
        ab = self.abstraction
        N = np.array(ab.grid.counts, dtype=np.int64)
        transitions = total = blocking = 0
        if self.orbits is not None:
            rows, weights = self.orbits
        else:
            rows, weights = np.arange(len(self.eps)), None
        for s in range(0, len(rows), CHUNK):
            keys = rows[s : s + CHUNK]
            rel = _pattern_offsets(keys, self.spans, self.shift, ab.n_members, ab.grid.dimension)
            lo_c, hi_c = own_cells(rel, N)  # (P, n): own cells with members inside
            w = np.ones(len(keys), dtype=np.int64) if weights is None else weights[s : s + CHUNK]
            ins, tot, nb = self._counts(keys, lo_c, hi_c, w)
            transitions, total, blocking = transitions + ins, total + tot, blocking + nb
            if progress:
                progress(0.5 + 0.5 * min(1.0, (s + len(keys)) / len(rows)))
        return transitions, total - transitions, blocking

    def _counts(self, keys, lo_c, hi_c, w) -> tuple[int, int, int]:
        """(inside, total, blocking) of the patterns ``keys`` (own-cell boxes lo_c .. hi_c),
        pattern p weighted by w[p].  Without stored cells and with the kernels loaded, the
        counts are taken per pattern compiled (:func:`symabs.model.cells.ball_box_counts`), and
        only the patterns with an ambiguous float decision get their cells listed; blocking
        lists the cells only of the patterns :func:`symabs.model.cells.never_blocking` does not
        clear (:func:`symabs.model.cells.blocking`)."""
        ab = self.abstraction
        N = np.array(ab.grid.counts, dtype=np.int64)
        delta, rho = self.delta[keys], ab.radius_for(self.eps[keys])
        got = None
        if self._cells is None and len(keys):
            local = ab._local_grid(delta, rho)
            got = ball_box_counts(local, delta, rho, ab._middle(local), lo_c, hi_c, N)
        if got is None:
            ins = tot = 0
            listed = np.arange(len(keys))  # every pattern's cells are listed and counted
        else:
            ok = ~got[2]
            ins, tot = int(got[0][ok] @ w[ok]), int(got[1][ok] @ w[ok])
            listed = np.flatnonzero(got[2])
        h = np.array([float(x) for x in ab.grid.h])
        open_ = ~never_blocking(lo_c, hi_c, h, N, delta, rho)
        nb = 0
        for v in np.unique(w):
            count = listed[w[listed] == v]
            block = np.flatnonzero((w == v) & open_)
            part = np.union1d(count, block)  # sorted
            if not len(part):
                continue
            rc = self.cells(keys[part])

            def rows(r: np.ndarray, rc: BallCells = rc, part: np.ndarray = part) -> BallCells:
                ix = np.searchsorted(part, r)
                return BallCells(rc.cols[ix], rc.k0[ix], rc.k1[ix], rc.counts)

            if len(count):
                a, b = box_counts(lo_c[count], hi_c[count], rows(count), N)
                ins, tot = ins + int(v) * a, tot + int(v) * b
            if len(block):
                sub = rows(block)
                nb += int(v) * blocking(
                    ab.grid, lo_c[block], hi_c[block], delta[block], rho[block], sub
                )
        return ins, tot, nb


def _group(ab: Any) -> list[Any]:
    """The symmetries the orbits are taken under: ``ab.symmetries``, or the identity alone
    (no symmetry, or a single member)."""
    if len(ab.symmetries) > 1 and ab.n_members > 1:
        return ab.symmetries
    from ..model.symmetry import SignedPermutation

    n = ab.grid.dimension
    return [SignedPermutation(tuple(range(n)), (1,) * n)]


def _digits_of(ab: Any) -> tuple[np.ndarray, np.ndarray]:
    """The mixed radix of the pattern keys (spans, shift), as the kernels take them."""
    return np.array(ab._spans, dtype=np.int64), np.asarray(ab._shift, dtype=np.int64)


def _representatives(
    ab: Any, P: int, compiled: bool, progress: Callable[[float], None] | None
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``(own, rep, which)``: the keys of the orbits' representatives (the least key of
    each orbit under :func:`_group`) that some configuration has (:func:`realizable`, the
    same on a whole orbit), in increasing order.  Compiled
    (:func:`symabs.rigorous.compiled.orbits.representative_range`: exact integers, in threads; rep
    and which are None), or on the numpy path :meth:`AgentAbstraction.canonical` (the
    oracle), with every pattern's representative key ``rep`` and symmetry index ``which``
    (-1 for both where the pattern is not realizable)."""
    A, n = ab.n_members, ab.grid.dimension
    if compiled:
        from ..rigorous.compiled.orbits import group_arrays, representative_range
        from ..rigorous.compiled.rk4 import ranges_in_threads

        perms, signs = group_arrays(_group(ab), n)
        is_rep = np.empty(P, dtype=bool)
        counts = np.array(ab.grid.counts, dtype=np.int64)
        args = (*_digits_of(ab), perms, signs, A - 1, n, counts, is_rep)
        for s in range(0, P, ORBIT_CHUNK):
            ranges_in_threads(representative_range, s, min(P, s + ORBIT_CHUNK), args, 1 << 18)
            if progress:
                progress(0.05 * min(P, s + ORBIT_CHUNK) / P)
        return np.flatnonzero(is_rep), None, None
    rep, which = np.empty(P, dtype=np.int64), np.empty(P, dtype=np.int8)
    symmetric = len(_group(ab)) > 1
    for s in range(0, P, PATTERN_CHUNK):
        keys = np.arange(s, min(P, s + PATTERN_CHUNK))
        rel = _pattern_offsets(keys, ab._spans, ab._shift, A, n)
        r, w = ab.canonical(rel)
        live = realizable(rel, ab.grid.counts)
        rep[keys] = np.where(live, ab.pattern_keys(r) if symmetric else keys, -1)
        which[keys] = np.where(live, w, -1)
        if progress:
            progress(0.05 * (s + len(keys)) / P)
    return np.flatnonzero(rep == np.arange(P)), rep, which


def _unfold(
    ab: Any,
    own: np.ndarray,
    rep: np.ndarray | None,
    which: np.ndarray | None,
    delta: np.ndarray,
    eps: np.ndarray,
) -> np.ndarray:
    """Give every other pattern p of a representative's orbit its pair, unfolded:
    delta(p) = Q^T delta(Q p), eps(p) = eps(Q p), Q the first symmetry taking p to the
    representative; returns the orbits' sizes.  From the numpy path's ``rep`` and ``which``
    (:meth:`AgentAbstraction._unfold`), or compiled from the representatives
    (:func:`symabs.rigorous.compiled.orbits.unfold_orbits`, rep None): the same float operations."""
    if rep is None:
        from ..rigorous.compiled.orbits import group_arrays, unfold_orbits
        from ..rigorous.compiled.rk4 import ranges_in_threads

        n = ab.grid.dimension
        perms, signs = group_arrays(_group(ab), n)
        sizes = np.empty(len(own), dtype=np.int64)
        args = (
            own,
            *_digits_of(ab),
            perms,
            signs,
            signs.astype(float),
            ab.n_members - 1,
            n,
            delta,
            eps,
            sizes,
        )
        ranges_in_threads(unfold_orbits, 0, len(own), args, 1 << 16)
        return sizes
    P = len(rep)
    for s in range(0, P, ORBIT_CHUNK):
        other = s + np.flatnonzero(which[s : s + ORBIT_CHUNK] > 0)
        delta[other] = ab._unfold(delta[rep[other]], which[other])
        eps[other] = eps[rep[other]]
    return np.bincount(rep[rep >= 0], minlength=P)[own]


def _compiled() -> bool:
    """The compiled kernels are installed (the estimates; no import of numba)."""
    from ..rigorous.compiled.rk4 import available

    return available()


def _orbit_build(rows: int) -> bool:
    """Build one orbit at a time (compiled representatives): a large table, or the kernels
    loaded already, and they load."""
    from ..rigorous.compiled import rk4 as compiled_rk4

    if not compiled_rk4.available() or not (compiled_rk4._LOADED or rows >= 1_000_000):
        return False
    return compiled_rk4.ready()


def pattern_seconds(
    rows: int, symmetries: int, dimension: int = 2, realizable: int | None = None
) -> float:
    """The estimated time of a pattern table of ``rows`` offset patterns, ``realizable`` of
    them (:func:`realizable_patterns`; default all) had by some configuration: one validated
    integration per orbit of the realizable ones (about realizable / |group| orbits), plus the
    representatives' keys (|group| keys per pattern, computed once) and, on the numpy path,
    the counts of one representative per orbit; the compiled constants when the kernels
    are installed.  The constants are measured in 2-D (agent 4
    of Section 6) and scaled by (dimension / 2)^3 (a 3-D agent with 48 symmetries took 3.3
    and 4.7 times the 2-D constants, compiled and numpy)."""
    g = max(1, int(symmetries))
    orbits = -(-int(rows if realizable is None else realizable) // g)
    scale = (max(1, int(dimension)) / 2) ** 3
    if _compiled():
        keys = int(rows) * g * COMPILED_KEY_SECONDS if g > 1 else 0.0
        return orbits * COMPILED_PATTERN_SECONDS * scale + keys
    keys = int(rows) * g * KEY_SECONDS if g > 1 else 0.0
    return orbits * (PATTERN_SECONDS + COUNT_SECONDS) * scale + keys


def pattern_keys(rel: np.ndarray, spans: tuple[int, ...], shift: np.ndarray) -> np.ndarray:
    """Mixed-radix keys of offset patterns rel (P, A, n): the other members' offsets from
    ``-shift`` in ``spans`` (the inverse of :func:`_pattern_offsets`)."""
    if len(spans) == 0 or not len(rel):
        return np.zeros(len(rel), dtype=np.int64)
    flat = rel[:, 1:, :].reshape(len(rel), -1) + shift
    return np.ravel_multi_index(tuple(flat.T), tuple(spans))


def own_cells(rel: np.ndarray, counts: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per offset pattern rel (P, A, n), the box ``lo .. hi`` (P, n) of own cells whose
    members all lie inside a grid of ``counts`` cells per axis (empty where lo > hi)."""
    N = np.asarray(counts, dtype=np.int64)
    return np.maximum(0, -rel.min(axis=1)), np.minimum(N - 1, N - 1 - rel.max(axis=1))


def realizable(rel: np.ndarray, counts: tuple[int, ...]) -> np.ndarray:
    """The offset patterns rel (P, A, n) that some configuration of a grid of ``counts``
    cells per axis has: their box of own cells (:func:`own_cells`) is not empty, i.e. per
    axis the members' offsets, the own 0 included, span at most ``count - 1`` cells."""
    lo, hi = own_cells(rel, counts)
    return (lo <= hi).all(axis=1)


def realizable_patterns(counts: tuple[int, ...], members: int) -> int:
    """How many offset patterns of ``members`` agents some configuration has (the count of
    :func:`realizable`): per axis with L = count - 1, the k = members - 1 offsets together
    with 0 span at most L.  Grouped by m = min(0, offsets): m = 0 gives (L + 1)^k tuples
    (all in 0..L), each m in -L..-1 gives (L + 1)^k - L^k (all in m..m + L, one equal to m).

    Examples
    --------
    >>> realizable_patterns((44, 44), 3)   # agent 4 of Section 6: 5677^2 of 87^4
    32228329
    >>> realizable_patterns((44, 44), 2) == 87**2   # two members: every pattern
    True
    """
    k = members - 1
    out = 1
    for c in counts:
        L = int(c) - 1
        out *= (L + 1) ** k + L * ((L + 1) ** k - L**k)
    return out


def offset_spans(counts: tuple[int, ...], members: int) -> tuple[list[int], list[int]]:
    """``(spans, shift)`` of the offset patterns of ``members`` agents on a grid of ``counts``
    cells per axis: each other member's offset per axis in ``-(c - 1) .. c - 1``."""
    return [2 * c - 1 for c in counts] * (members - 1), [c - 1 for c in counts] * (members - 1)


def _pattern_offsets(keys: np.ndarray, spans, shift, A: int, n: int) -> np.ndarray:
    """Offset patterns (k, A, n) of pattern keys: agent i at 0, the others relative to it."""
    zero = np.zeros((len(keys), 1, n), dtype=np.int64)
    if A == 1:
        return zero
    rel = np.stack(np.unravel_index(keys, spans), axis=1) - shift
    return np.concatenate([zero, rel.reshape(len(keys), A - 1, n)], axis=1)
