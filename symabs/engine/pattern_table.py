"""Pattern tables of translation-invariant agents (Definition 3.15 individual:ts): the
endpoint offset chi_i(dt) - x_{l_i,G} and its proven margin per offset pattern, one validated
integration per orbit of the proved symmetries (:mod:`symabs.model.symmetry`), and the exact
transition counts over all configurations, per pattern, without a loop over configurations.

The table is built from an offset integrator (:class:`symabs.engine.offset_integrator.OffsetIntegrator`:
its tiers, symmetries and cache) and the one Post rule (:class:`symabs.engine.post_rule.PostRule`);
this module holds the table and the engine's limits.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ResourceRefusal
from ..model.ball_cells import COLUMN_LIMIT, ball_columns
from ..model.cells import (
    BallCells,
    CompactCells,
    EmptyPosts,
    box_counts,
    empty_posts,
    never_blocking,
)
from .offset_patterns import (
    own_cells,
    pattern_keys,
    pattern_offsets,
    pattern_seconds,
    realizable,
    realizable_patterns,
)
from .table_estimate import estimate_table

if TYPE_CHECKING:
    from .offset_integrator import OffsetIntegrator
    from .post_rule import PostRule

__all__ = [
    "PatternTable",
    "MEMORY_LIMIT",
    "TIME_LIMIT_S",
    "MATERIALIZE",
    "CHUNK",
    "PATTERN_CHUNK",
]

MEMORY_LIMIT = 8 * 2**30
TIME_LIMIT_S = 600.0  # a table estimated longer is refused (``table --budget F`` scales it)
CHUNK = 200_000  # patterns per chunk of the counts (bounds their memory)
PATTERN_CHUNK = 100_000  # patterns per chunk of the integration
ORBIT_CHUNK = 4_000_000  # patterns per chunk of the compiled orbit representatives
#: Chunks of the integration in flight at once (:func:`_integrate_chunks`; 1: one after
#: another, for a profile whose per-tier seconds do not overlap).
DRIVERS = 2
#: Tables of at most this many patterns keep every pattern's successor offsets (compact);
#: larger ones apply the one rule to the patterns asked for (the same cells, O(1) each).
MATERIALIZE = 4_000_000


@dataclass
class PatternTable:
    """Endpoint offsets chi_i(dt) - x_{l_i,G} and margins per offset pattern.

    Patterns are the offsets of the other members' cells relative to agent i's cell, each
    coordinate in ``-(c_j - 1) .. c_j - 1``; the key of a pattern is its mixed-radix index."""

    integrator: OffsetIntegrator  # the radix, symmetries and tiers it was built with
    rule: PostRule  # the one Post rule its successors follow
    delta: np.ndarray  # (P, n)
    eps: np.ndarray  # (P,)
    spans: tuple[int, ...]
    shift: np.ndarray
    _cells: CompactCells | BallCells | None = None
    integrated: int = 0  # patterns integrated (one per orbit of the symmetries)
    #: (representative keys, orbit sizes) when the table was built one orbit at a time
    orbits: tuple[np.ndarray, np.ndarray] | None = None
    #: the largest margin of the integrated patterns (``inf`` when one has no bound); None
    #: when unknown (a table read from a store, whose attributes hold it)
    eps_max: float | None = None
    #: seconds of the build's phases: "representatives", "integration", "unfolding" (wall
    #: clock; empty for a table that was not built here); "unfolding_in_chunks": the seconds
    #: the compiled build's chunks spent unfolding, inside "integration" (overlapping the
    #: other chunk's); "<phase>_cpu": the process's CPU seconds in the phase (all threads:
    #: about twice the wall seconds when both cores work, as much when one does)
    seconds: dict = field(default_factory=dict)
    #: per tier of the integration, summed over the build's chunks: a
    #: :class:`symabs.engine.offset_integrator.TierStat` each (empty for a table not built here)
    tiers: list = field(default_factory=list)
    #: the successor offsets of every pattern were too many to hold (over the rule's column
    #: budget): :meth:`cells` computes those asked for, as for a table over MATERIALIZE
    _unheld: bool = False

    def __repr__(self) -> str:
        spans = "x".join(map(str, self.spans))
        parts = [f"{len(self.eps):,} patterns (spans {spans})", f"{self.integrated:,} integrated"]
        return one_line("PatternTable", [*parts, f"{self.nbytes / 2**20:.3g} MiB"])

    @staticmethod
    def build(
        integrator: OffsetIntegrator,
        rule: PostRule,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
        name: str = "",
    ) -> PatternTable:
        """Validate every offset pattern, or refuse with the estimate (memory or time);
        ``name`` (the agent) names the table in a refusal."""
        oi = integrator
        n, A = oi.grid.dimension, oi.n_members
        P = math.prod(oi.spans)
        need = P * (n + 1) * 8 * 4
        what = f"the pattern table of agent {name} ({P:,} offset patterns)"
        if need > memory_limit:
            raise ResourceRefusal(what, need, memory_limit)
        had = realizable_patterns(oi.grid.counts, A)
        est = pattern_seconds(P, len(oi.symmetries), n, had)
        if est > time_limit_s:
            raise ResourceRefusal.time(what, est, time_limit_s)
        orbits = -(-had // max(1, len(oi.symmetries)))
        _refuse_counts(oi, rule, what, orbits)
        measured = estimate_table(oi, orbits, est)  # a sample's trial steps (long dt)
        if measured.seconds > time_limit_s:
            raise ResourceRefusal.time(f"{what}; {measured.note()}", measured.seconds, time_limit_s)
        return PatternTable._build_orbits(oi, rule, progress, measured.work_s)

    @staticmethod
    def _build_orbits(
        oi: OffsetIntegrator,
        rule: PostRule,
        progress: Callable[[float], None] | None,
        est: float,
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
        P = math.prod(oi.spans)
        compiled = _orbit_build(P)
        t0, c0 = time.perf_counter(), time.process_time()
        own, rep, which = _representatives(oi, P, compiled, progress)
        t1, c1 = time.perf_counter(), time.process_time()
        # a long build (estimate est) runs with the tape's straight-line module, whether
        # its representatives are compiled or not (a table of under 1,000,000 patterns)
        from ..rigorous.compiled.rk4 import specialize_for

        specialize_for(oi.program, est, getattr(progress, "note", None))
        delta, eps = np.zeros((P, oi.grid.dimension)), np.empty(P)
        filled = _Fill(eps, np.inf)  # no bound until integrated, in the chunks' shadow
        unfold, sizes = _unfolder(oi, own, delta, eps) if rep is None else (None, None)
        try:
            stats, top, in_chunks = _integrate_chunks(
                oi, own, delta, eps, progress, unfold, filled.wait
            )
        except BaseException:
            filled.join()  # the build's own error is the one raised
            raise
        filled.wait()
        t2, c2 = time.perf_counter(), time.process_time()
        if sizes is None:  # the numpy path's orbits
            sizes = _unfold(oi, own, rep, which, delta, eps)
        del rep, which
        t3, c3 = time.perf_counter(), time.process_time()
        took = {
            "representatives": t1 - t0,
            "integration": t2 - t1,
            "unfolding": t3 - t2,
            "unfolding_in_chunks": in_chunks,
            "representatives_cpu": c1 - c0,
            "integration_cpu": c2 - c1,
            "unfolding_cpu": c3 - c2,
        }
        orbits = (own, sizes) if len(own) < P else None
        table = PatternTable(
            oi, rule, delta, eps, oi.spans, oi.shift, integrated=len(own), orbits=orbits
        )
        rel, d_c, e_c = oi.cached()
        table._keep(rel, d_c, e_c)
        table.eps_max = max(top, float(np.max(e_c, initial=0.0)))
        table.seconds = took
        table.tiers = _tier_totals(stats)
        if progress:
            progress(0.5)
        return table

    def _keep(self, rel: np.ndarray, delta: np.ndarray, eps: np.ndarray) -> None:
        """Patterns already answered (``post``, reachability: the integrator's cache) keep
        their pair: each pattern's (delta, eps) is computed once per integrator."""
        if not len(rel) or not self.spans:
            return
        k = self.key(rel)
        self.delta[k] = delta
        self.eps[k] = eps

    def lookup(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Endpoint offsets and margins of offset patterns rel (P, A, n)."""
        k = pattern_keys(rel, self.spans, self.shift)
        return self.delta[k], self.eps[k]

    def key(self, configs: np.ndarray) -> np.ndarray:
        """Pattern keys of configurations (C, A, n)."""
        return pattern_keys(configs - configs[:, :1, :], self.spans, self.shift)

    def endpoints(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = self.key(configs)
        return self.integrator.compose(configs[:, 0, :], self.delta[k], self.eps[k])

    def cells(self, k: np.ndarray | None = None) -> BallCells:
        """The successor offsets of every pattern (the one rule in the own cell's frame), or
        of the patterns ``k``; stored compactly (:class:`symabs.model.cells.CompactCells`)
        for a table of at most :data:`MATERIALIZE` patterns whose cells fit the rule's
        column budget, else computed for the patterns asked for (the same cells)."""
        if self._cells is None and (self._unheld or len(self.eps) > MATERIALIZE):
            kk = np.arange(len(self.eps)) if k is None else k
            return self.rule.relative_cells(self.delta[kk], self.eps[kk])
        if self._cells is None:
            try:
                self._cells = self._compact_cells()
            except ResourceRefusal:  # the same cells, computed for the rows asked for
                if k is None:
                    raise
                self._unheld = True
                return self.cells(k)
        c = self._cells
        if isinstance(c, BallCells):
            return c if k is None else BallCells(c.cols[k], c.k0[k], c.k1[k], c.counts)
        return c.rows(k)

    def _compact_cells(self) -> CompactCells | BallCells:
        """The successor offsets of every pattern, computed in chunks of :data:`CHUNK`
        patterns (the rule is per pattern) and joined compactly; at once when the chunks'
        column patterns differ."""
        rc, P = self.rule.relative_cells, len(self.eps)
        if P <= CHUNK:
            return CompactCells.of(rc(self.delta, self.eps))
        parts = [
            CompactCells.of(rc(self.delta[s : s + CHUNK], self.eps[s : s + CHUNK]))
            for s in range(0, P, CHUNK)
        ]
        joined = CompactCells.concat(parts)
        return joined if joined is not None else CompactCells.of(rc(self.delta, self.eps))

    @property
    def materialized(self) -> bool:
        """Every pattern's successor offsets are held (:meth:`cells` computed them once)."""
        return self._cells is not None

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
        bc = self.rule.at_cells(self.cells(self.key(configs)), configs[:, 0, :])
        return bc.cells_per_row(), bc.totals()[1]

    def count_transitions(self, progress: Callable[[float], None] | None = None):
        """(transitions, dropped, empty) of :meth:`counts`, ``empty`` the configurations whose
        Post has no cell inside the workspace (blocking or undecided)."""
        tr, dr, e = self.counts(progress)
        return tr, dr, e.empty

    def counts(
        self, progress: Callable[[float], None] | None = None
    ) -> tuple[int, int, EmptyPosts]:
        """Exact (transitions, dropped, :class:`~symabs.model.cells.EmptyPosts`) over all
        configurations, per pattern and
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
        successors inside the grid, those outside and the empty and blocking ones (their
        distances to W are equal) to those of Q p.  The chunks are counted :data:`DRIVERS`
        at a time (integer sums: the order does not matter, and they are taken in order)."""
        oi = self.integrator
        N = np.array(oi.grid.counts, dtype=np.int64)
        transitions = total = 0
        empty = EmptyPosts()
        if self.orbits is not None:
            rows, weights = self.orbits
        else:
            rows, weights = np.arange(len(self.eps)), None

        def one(s: int) -> tuple[int, int, EmptyPosts]:
            keys = rows[s : s + CHUNK]
            rel = pattern_offsets(keys, self.spans, self.shift, oi.n_members, oi.grid.dimension)
            lo_c, hi_c = own_cells(rel, N)  # (P, n): own cells with members inside
            w = np.ones(len(keys), dtype=np.int64) if weights is None else weights[s : s + CHUNK]
            return self._counts(keys, lo_c, hi_c, w)

        starts = list(range(0, len(rows), CHUNK))
        compiled = _kernels_loaded()
        for j, (ins, tot, nb) in enumerate(_in_drivers(one, starts, compiled)):
            transitions, total, empty = transitions + ins, total + tot, empty + nb
            if progress:
                progress(0.5 + 0.5 * (j + 1) / len(starts))
        return transitions, total - transitions, empty

    def _counts(self, keys, lo_c, hi_c, w) -> tuple[int, int, EmptyPosts]:
        """(inside, total, empty Posts) of the patterns ``keys`` (own-cell boxes lo_c .. hi_c),
        pattern p weighted by w[p].  Without stored cells and with the kernels loaded, the
        counts and the blocking test are taken per pattern in one compiled pass
        (:meth:`PostRule.pattern_counts`: :func:`symabs.model.cells.ball_box_counts` and
        :func:`symabs.model.cells.never_blocking`), and only the patterns with an ambiguous
        float decision get their cells listed; blocking lists the cells only of the patterns
        that :func:`symabs.model.cells.never_blocking` does not clear
        (:func:`symabs.model.cells.empty_posts`)."""
        rule = self.rule
        N = np.array(rule.grid.counts, dtype=np.int64)
        delta, eps = self.delta[keys], self.eps[keys]
        rho = rule.radius(eps)
        got = None
        if self._cells is None and len(keys):
            got = rule.pattern_counts(delta, rho, lo_c, hi_c)
        if got is None:
            ins = tot = 0
            count = np.ones(len(keys), dtype=bool)  # every pattern's cells listed and counted
            h = np.array([float(x) for x in rule.grid.h])
            open_ = ~never_blocking(lo_c, hi_c, h, N, delta, rho)
        else:
            count, open_ = got[2], ~got[3]
            ins, tot = int(np.where(count, 0, got[0]) @ w), int(np.where(count, 0, got[1]) @ w)
        special = np.flatnonzero(count | open_)
        nb = EmptyPosts()
        for v in np.unique(w[special]):
            part = special[w[special] == v]  # sorted
            rc = self.cells(keys[part])
            counted, blocked = count[part], open_[part]
            if counted.any():
                sub = _rows_of(rc, counted)
                a, b = box_counts(lo_c[part[counted]], hi_c[part[counted]], sub, N)
                ins, tot = ins + int(v) * a, tot + int(v) * b
            if blocked.any():
                block = part[blocked]
                got_e = empty_posts(
                    rule.grid,
                    lo_c[block],
                    hi_c[block],
                    delta[block],
                    rho[block],
                    rule.far(eps[block]),
                    _rows_of(rc, blocked),
                )
                nb = nb + got_e.times(int(v))
        return ins, tot, nb


def _rows_of(rc: BallCells, sel: np.ndarray) -> BallCells:
    """The rows ``sel`` (a mask) of ``rc``."""
    return BallCells(rc.cols[sel], rc.k0[sel], rc.k1[sel], rc.counts)


def _integrate_chunks(
    oi: OffsetIntegrator,
    own: np.ndarray,
    delta: np.ndarray,
    eps: np.ndarray,
    progress: Callable[[float], None] | None,
    unfold: Callable[[int, int], None] | None = None,
    ready: Callable[[], None] | None = None,
) -> tuple[list, float, float]:
    """``delta[own], eps[own]`` integrated (:meth:`OffsetIntegrator.integrate`) in chunks of
    :data:`PATTERN_CHUNK` patterns, :data:`DRIVERS` chunks at a time: while one chunk's
    driver runs Python (its decided tests, its initial errors, the tiers' bookkeeping) or
    unfolds its orbits (``unfold(lo, hi)`` of own[lo:hi], memory bound), the other's kernels
    keep both cores busy.  Each pattern's pair depends on its own chunk only (the chunks
    and their tiers are the same, ``integrate`` keeps no state between calls, and orbits
    are disjoint), so the values do not depend on the overlap.  Returns the chunks'
    profiles in chunk order (their seconds are wall clock, overlapping when DRIVERS > 1),
    the largest margin integrated (NaN propagated as np.max does) and the seconds spent
    unfolding.  ``progress`` is called from this thread only; ``ready()`` (if given) is called
    before a chunk writes into ``delta`` and ``eps`` (:class:`_Fill`: their initial values
    are written meanwhile)."""
    starts = list(range(0, len(own), PATTERN_CHUNK))
    alone = DRIVERS <= 1 or len(starts) <= 1  # then the chunk's unfolding takes both cores

    def one(s: int) -> tuple[list, float, float]:
        k = own[s : s + PATTERN_CHUNK]
        stats: list = []
        got = oi.integrate(oi.patterns_of(k), profile=stats)
        if ready is not None:
            ready()
        delta[k], eps[k] = got
        t = time.perf_counter()
        if unfold is not None and alone:
            from ..rigorous.compiled.rk4 import ranges_in_threads

            ranges_in_threads(lambda lo, hi: unfold(lo, hi), s, s + len(k), (), 1 << 15)
        elif unfold is not None:
            unfold(s, s + len(k))
        return stats, float(np.max(eps[k], initial=0.0)), time.perf_counter() - t

    out: list = []
    tops, took = [0.0], 0.0
    for j, (stats, top, t) in enumerate(_in_drivers(one, starts, unfold is not None)):
        out += stats
        tops.append(top)
        took += t
        if progress:
            progress(0.05 + 0.4 * (j + 1) / len(starts))
    return out, float(np.max(tops)), took


def _refuse_counts(oi: OffsetIntegrator, rule: PostRule, what: str, orbits: int) -> None:
    """The counts' balls (radius r_i - eps: about r_i) over the rule's column budget
    (:data:`symabs.model.ball_cells.COLUMN_LIMIT` for one chunk of :data:`CHUNK` orbits)
    refused before the integration, not after it.  Reckoned at half of r_i and at the
    fewest ``orbits`` the realizable patterns can make, so that no table whose counts pass
    is refused."""
    n = oi.grid.dimension
    r = abs(float(rule.r_lower))
    rows, R = min(CHUNK, orbits), ball_columns(r / 2, oi.grid.h_float)
    cols = rows * R ** (n - 1)
    if cols > COLUMN_LIMIT:
        raise ResourceRefusal(
            what,
            cols * 64,
            COLUMN_LIMIT * 64,
            f"refusing {what}: counting {rows:,} balls of radius about {r:.3g} (r_i) a chunk "
            f"needs at least {cols:,} columns (reckoned at half that radius), above the "
            f"rule's limit of {COLUMN_LIMIT:,} (symabs.model.ball_cells.COLUMN_LIMIT)",
        )


class _Fill:
    """``out[:] = value``, written in a background thread (numpy's fill releases the GIL):
    the first touch of a table's margins (458 MB for agent 4 of Section 6: 0.04-1 s of page
    faults on this machine, by the kernel's supply of huge pages) overlaps the first chunks'
    integration instead of running before it on one core.  :meth:`wait` returns when every
    entry is written (and raises what the fill raised); the build calls it before any
    write of its own into ``out``, so every value is the one a serial fill gives.  Arrays
    of fewer than :attr:`INLINE` entries are filled at once in this thread (a thread's
    start costs more than their fill: the store's small tables)."""

    BLOCK = 1 << 22
    INLINE = 1 << 20

    def __init__(self, out: np.ndarray, value: float, block: int | None = None) -> None:
        import threading

        self._error: BaseException | None = None
        step = self.BLOCK if block is None else block
        self._thread: threading.Thread | None = None
        if len(out) < self.INLINE:
            self.run(out, value, step)
            return
        self._thread = threading.Thread(
            target=self.run, args=(out, value, step), name="symabs-fill", daemon=True
        )
        self._thread.start()

    def run(self, out: np.ndarray, value: float, step: int) -> None:
        """The fill itself (in the background thread, or inline); an error is kept."""
        try:
            for s in range(0, len(out), step):
                out[s : s + step] = value
        except BaseException as exc:  # re-raised by wait(), in the build's thread
            self._error = exc

    def join(self) -> None:
        """Block until the fill has ended (written, or failed: its error is kept)."""
        if self._thread is not None:
            self._thread.join()

    def wait(self) -> None:
        """Block until the fill is written; raise its error, if any."""
        self.join()
        if self._error is not None:
            raise self._error


def _in_drivers(fn: Callable[[Any], Any], items: list, compiled: bool) -> Iterator[Any]:
    """``fn(item)`` of every item, in their order, computed :data:`DRIVERS` at a time in
    threads when ``compiled`` (the kernels do the work; on the numpy path one at a time, as
    its temporaries are large), else in this thread: ``fn`` must be safe to run
    concurrently and write only what its item owns.  A failure is raised here after the
    running calls end; the calls not started are cancelled."""
    drivers = min(DRIVERS, len(items)) if compiled else 1
    if drivers <= 1:
        yield from map(fn, items)
        return
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(drivers, thread_name_prefix="symabs-chunk")
    try:
        jobs = [pool.submit(fn, item) for item in items]
        for job in jobs:
            yield job.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _tier_totals(stats: list) -> list:
    """The build's per-chunk :class:`symabs.engine.offset_integrator.TierStat` records summed
    per tier (the tiers in their order)."""
    from .offset_integrator import TierStat

    out: dict[tuple, list] = {}
    for st in stats:
        key = (st.steps, st.subintervals, st.depth, st.events, st.fine)
        acc = out.setdefault(key, [0, 0, 0, 0.0, 0.0, 0.0])
        tot = (st.patterns, st.trials, st.kept, st.integrate_s, st.decide_s, st.integrate_cpu_s)
        for j, v in enumerate(tot):
            acc[j] += v
    return [
        TierStat(k[0], k[1], k[2], int(v[0]), int(v[1]), int(v[2]), v[3], v[4], k[3], v[5], k[4])
        for k, v in out.items()
    ]


def _group(oi: OffsetIntegrator) -> list[Any]:
    """The symmetries the orbits are taken under: ``oi.symmetries``, or the identity alone
    (no symmetry, or a single member)."""
    if len(oi.symmetries) > 1 and oi.n_members > 1:
        return oi.symmetries
    from ..model.symmetry import SignedPermutation

    n = oi.grid.dimension
    return [SignedPermutation(tuple(range(n)), (1,) * n)]


def _representatives(
    oi: OffsetIntegrator, P: int, compiled: bool, progress: Callable[[float], None] | None
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """``(own, rep, which)``: the keys of the orbits' representatives (the least key of
    each orbit under :func:`_group`) that some configuration has (:func:`realizable`, the
    same on a whole orbit), in increasing order.  Compiled
    (:func:`symabs.rigorous.compiled.orbits.representative_range`: exact integers, in threads; rep
    and which are None), or on the numpy path :meth:`OffsetIntegrator.canonical` (the
    oracle), with every pattern's representative key ``rep`` and symmetry index ``which``
    (-1 for both where the pattern is not realizable)."""
    A, n = oi.n_members, oi.grid.dimension
    if compiled:
        from ..rigorous.compiled.orbits import group_arrays, representative_range
        from ..rigorous.compiled.rk4 import ranges_in_threads

        perms, signs = group_arrays(_group(oi), n)
        is_rep = np.empty(P, dtype=bool)
        counts = np.array(oi.grid.counts, dtype=np.int64)
        args = (*oi.digits(), perms, signs, A - 1, n, counts, is_rep)
        for s in range(0, P, ORBIT_CHUNK):
            ranges_in_threads(representative_range, s, min(P, s + ORBIT_CHUNK), args, 1 << 18)
            if progress:
                progress(0.05 * min(P, s + ORBIT_CHUNK) / P)
        return np.flatnonzero(is_rep), None, None
    rep, which = np.empty(P, dtype=np.int64), np.empty(P, dtype=np.int8)
    symmetric = len(_group(oi)) > 1
    for s in range(0, P, PATTERN_CHUNK):
        keys = np.arange(s, min(P, s + PATTERN_CHUNK))
        rel = oi.patterns_of(keys)
        r, w = oi.canonical(rel)
        live = realizable(rel, oi.grid.counts)
        rep[keys] = np.where(live, oi.keys(r) if symmetric else keys, -1)
        which[keys] = np.where(live, w, -1)
        if progress:
            progress(0.05 * (s + len(keys)) / P)
    return np.flatnonzero(rep == np.arange(P)), rep, which


def _unfold(
    oi: OffsetIntegrator,
    own: np.ndarray,
    rep: np.ndarray | None,
    which: np.ndarray | None,
    delta: np.ndarray,
    eps: np.ndarray,
) -> np.ndarray:
    """Give every other pattern p of a representative's orbit its pair, unfolded:
    delta(p) = Q^T delta(Q p), eps(p) = eps(Q p), Q the first symmetry taking p to the
    representative; returns the orbits' sizes.  From the numpy path's ``rep`` and ``which``
    (:meth:`OffsetIntegrator.unfold`), or compiled from the representatives (rep None:
    :func:`_unfolder` over all of them, in threads; the build unfolds chunk by chunk
    instead): the same float operations."""
    if rep is None or which is None:
        from ..rigorous.compiled.rk4 import ranges_in_threads

        unfold, sizes = _unfolder(oi, own, delta, eps)
        ranges_in_threads(lambda lo, hi: unfold(lo, hi), 0, len(own), (), 1 << 16)
        return sizes
    P = len(rep)
    for s in range(0, P, ORBIT_CHUNK):
        other = s + np.flatnonzero(which[s : s + ORBIT_CHUNK] > 0)
        delta[other] = oi.unfold(delta[rep[other]], which[other])
        eps[other] = eps[rep[other]]
    return np.bincount(rep[rep >= 0], minlength=P)[own]


def _unfolder(
    oi: OffsetIntegrator, own: np.ndarray, delta: np.ndarray, eps: np.ndarray
) -> tuple[Callable[[int, int], None], np.ndarray]:
    """``(unfold, sizes)``: ``unfold(lo, hi)`` gives the other patterns of the orbits of the
    representatives own[lo:hi] their pairs (:func:`symabs.rigorous.compiled.orbits.unfold_orbits`,
    in the calling thread) and their orbits' sizes in ``sizes[lo:hi]``."""
    from ..rigorous.compiled.orbits import group_arrays, unfold_orbits

    n = oi.grid.dimension
    perms, signs = group_arrays(_group(oi), n)
    sizes = np.empty(len(own), dtype=np.int64)
    args = (own, *oi.digits(), perms, signs, signs.astype(float), oi.n_members - 1, n)
    return (lambda lo, hi: unfold_orbits(*args, delta, eps, sizes, lo, hi)), sizes


def _kernels_loaded() -> bool:
    """The compiled kernels run in this process (:func:`symabs.rigorous.compiled.rk4.loaded`)."""
    from ..rigorous.compiled import rk4 as compiled_rk4

    return compiled_rk4.loaded()


def _orbit_build(rows: int) -> bool:
    """Build one orbit at a time (compiled representatives): a large table, or the kernels
    loaded already, and they load."""
    from ..rigorous.compiled import rk4 as compiled_rk4

    if not compiled_rk4.available() or not (compiled_rk4.loaded() or rows >= 1_000_000):
        return False
    return compiled_rk4.ready()
