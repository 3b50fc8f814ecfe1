"""Exports of the per-agent transition systems TS_i (Definition 3.15, individual:ts).

* networkx node-link JSON of a :class:`networkx.DiGraph` for a FIXED neighbour configuration
  (the other members of the m-neighbour set in given cells): nodes are cells by their flat
  index (:meth:`symabs.model.cells.Grid.ravel`, row-major) with attributes ``cell`` (multi-index)
  and ``center``; an edge l -> l' for every l' in Post_i(l; configuration), carrying the
  neighbour configuration as ``label`` (a string, e.g. ``"2=30,30"``) and ``configuration``
  (agent -> cell).  This is the shape of P_MAS_TG's ``MotionFts`` and TuLiP's FTS (states,
  labelled transitions).
* SCOTS v0.2 ``.scs`` files: ``grid.scs`` (``#TYPE:UNIFORMGRID``: ETA = the cell widths,
  LOWER_LEFT / UPPER_RIGHT = the first and last cell centres), ``tf.scs``
  (``#TYPE:TRANSITIONFUNCTION``; the neighbour configurations are SCOTS's inputs) and
  ``inputs.json`` (input id -> configuration).  SCOTS numbers a cell
  ``sum_k idx_k NN[k]`` with the first coordinate fastest (NN[0] = 1,
  NN[k] = NN[k-1] counts[k-1]); the inputs of the default export (every configuration)
  run the other way, the last member and within a cell the last coordinate fastest
  (:data:`INPUT_ID_ORDER`, the ``input_id`` key of ``inputs.json``); ``NO_PRE[k M + j]``
  and ``PRE_PTR[k M + j]`` index the pre states of post state k under input j in
  ``PRE``, ``NO_POST[i M + j]`` counts the posts of state i under input j (SCOTS's
  ``TransitionFunction``).

Successors are the engine's (:meth:`symabs.engine.transys.AgentAbstraction.posts`, or
:meth:`symabs.engine.transys.TransitionTable.successors` for a table): the cells inside the
workspace; the ones dropped outside are counted in the metadata.  Readers for both formats
give the relation back for round trips.  Requests that do not fit raise
:class:`~symabs.core.errors.ResourceRefusal` with the estimate.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> ab = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "1")
>>> g = to_networkx(ab, {"2": [30, 30]})
>>> src = int(ab.grid.ravel([41, 30]))
>>> g.number_of_nodes(), src, sorted(g.successors(src))[:2]
(1936, 1834, [1701, 1702])
>>> g.nodes[1701]["cell"], g.edges[src, 1701]["label"]
([38, 29], '2=30,30')
>>> post = ab.post([[41, 30], [30, 30]]).successors
>>> [g.nodes[s]["cell"] for s in sorted(g.successors(src))] == post
True
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import ResourceRefusal, SpecError
from ..engine.transys import AgentAbstraction, TransitionTable
from ..model.cells import BallCells, ball_cells
from ..synthesis.scots_layout import (
    SCOTS_VERSION,
    TRANSITION_ARRAYS,
    pre_pointers,
    scots_arrays,
    scs_lines,
    write_transition_function,
)
from .bulk_io import BLOCK, complete_files, decimal_lines

__all__ = [
    "EXPORT_LIMIT",
    "SCOTS_FILES",
    "INPUT_ID_ORDER",
    "check_scots_size",
    "posts_many",
    "frozen_graph",
    "csr_min",
    "bfs_distances",
    "ball_reach",
    "frozen_posts",
    "frozen_posts_many",
    "to_networkx",
    "write_networkx",
    "read_networkx",
    "scots_ids",
    "write_scots",
    "read_scots_grid",
    "read_scots_transitions",
    "ScotsGrid",
    "ScotsTransitions",
    "export",
]

EXPORT_LIMIT = 2**30
#: How ``inputs.json`` numbers the inputs of the default export (every configuration of
#: the other members): NOT the SCOTS state order.  Written once, here; the file's
#: ``input_id`` key and docs/planning.md quote it.
INPUT_ID_ORDER = (
    "with every configuration (the default): j = sum_r f(c_r) n^(A-2-r) over the other "
    "members r = 0 .. A-2 in 'order' (after the agent), the LAST member fastest, where n is "
    "the number of cells and f(c) = row-major flat index of cell c (the LAST coordinate "
    "fastest: numpy's ravel_multi_index), the reverse of state_id's order; with given "
    "inputs: their order; either way 'inputs' lists id -> configuration"
)
#: The files of the SCOTS export (:func:`write_scots`), by role, in its directory.
SCOTS_FILES = {"grid": "grid.scs", "transitions": "tf.scs", "inputs": "inputs.json"}
Source = AgentAbstraction | TransitionTable
Progress = Callable[[float], None]


def posts_many(ab: AgentAbstraction, cfg: np.ndarray, chunk: int = 256):
    """Post_i of configurations (C, A, n) by the engine's rule as (lengths (C,), successor
    cells flat, row-major): :meth:`AgentAbstraction.posts` in chunks once the offset patterns
    are integrated in one batch (the abstraction caches them)."""
    grid = ab.grid
    cfg = np.asarray(cfg, dtype=np.int64)
    if ab.use_patterns and len(cfg) > chunk:
        ab.endpoints(cfg)
    else:
        chunk = max(1, len(cfg))
    lens, flat = [], []
    for s in range(0, len(cfg), chunk):
        succ, _ = ab.posts(cfg[s : s + chunk])
        lens += [len(x) for x in succ]
        flat += [np.asarray(x, dtype=np.int64).reshape(-1, grid.dimension) for x in succ]
    cells = np.concatenate(flat) if flat else np.zeros((0, grid.dimension), dtype=np.int64)
    return np.array(lens, dtype=np.int64), (grid.ravel(cells) if len(cells) else cells[:, 0])


def frozen_graph(
    ab: AgentAbstraction,
    neighbours: Mapping[str, Any] | Sequence[Any],
    rows: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """TS_i for a fixed neighbour configuration as CSR arrays ``(indptr, successors)`` over
    the flat (row-major) cells: the successors of the own cells ``rows`` (default all; other
    rows are empty) by the engine's rule, without the cells flagged in ``exclude``."""
    grid = ab.grid
    N, n = grid.n_cells, grid.dimension
    rows = np.arange(N) if rows is None else np.asarray(rows, dtype=np.int64)
    cfg = np.empty((len(rows), ab.n_members, n), dtype=np.int64)
    cfg[:, 0] = grid.unravel(rows)
    for k, c in enumerate(_others(ab, neighbours), 1):
        cfg[:, k] = c
    lens, flat = posts_many(ab, cfg)
    keep = np.ones(len(flat), dtype=bool) if exclude is None else ~exclude[flat]
    src = np.repeat(rows, lens)[keep]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=N))])
    return indptr, flat[keep][np.argsort(src, kind="stable")]


def csr_min(vals: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Per row of a CSR layout the minimum of ``vals`` (inf for empty rows)."""
    out = np.full(len(indptr) - 1, np.inf)
    full = indptr[1:] > indptr[:-1]
    if vals.size and full.any():
        out[full] = np.minimum.reduceat(vals, indptr[:-1][full])
    return out


def bfs_distances(indptr: np.ndarray, succ: np.ndarray, target: np.ndarray) -> np.ndarray:
    """On a CSR graph (:func:`frozen_graph`), the least number of steps from each cell to a
    cell flagged in ``target`` (inf: none)."""
    d = np.where(target, 0.0, np.inf)
    while not np.array_equal(nd := np.minimum(d, 1.0 + csr_min(d[succ], indptr)), d):
        d = nd
    return d


def ball_reach(grid: Any, R: Any, free: np.ndarray, start: int, regions: Sequence[np.ndarray]):
    """On the graph whose successors of a cell are the cells meeting the closed ball of
    radius ``R`` (exact) about its centre, restricted to the ``free`` cells: the index of
    the first of ``regions`` (flat masks, visited in order from cell ``start``) that cannot
    be reached, or None.  With R = M dt + r_i the graph contains every Post_i (any
    neighbour configuration), so a miss proves the regions unreachable on TS_i."""
    span = [math.ceil(R / h + Fraction(1, 2)) for h in grid.h]

    def meets(o: tuple[int, ...]) -> bool:
        gaps = [
            max(abs(k - s) - Fraction(1, 2), 0) * h
            for k, s, h in zip(o, span, grid.h, strict=False)
        ]
        return sum(g * g for g in gaps) <= R * R

    offs = [
        [k - s for k, s in zip(o, span, strict=False)]
        for o in np.ndindex(*[2 * s + 1 for s in span])
    ]
    offs = [o for o in offs if meets(tuple(k + s for k, s in zip(o, span, strict=False)))]
    ok = np.asarray(free).reshape(grid.counts)
    cur = np.zeros(grid.counts, dtype=bool)
    cur.flat[start] = True
    for q, region in enumerate(regions):
        seen = cur
        while not np.array_equal(nxt := ok & _dilate(seen, offs), seen):
            seen = nxt
        if not (cur := seen & np.asarray(region).reshape(grid.counts)).any():
            return q
    return None


def _dilate(arr: np.ndarray, offs: list[list[int]]) -> np.ndarray:
    """``arr`` or-ed with its shifts ``out[c + o] = arr[c]`` (zero outside)."""
    out = arr.copy()
    for off in offs:
        src = tuple(slice(max(0, -d), arr.shape[j] - max(0, d)) for j, d in enumerate(off))
        dst = tuple(slice(max(0, d), arr.shape[j] - max(0, -d)) for j, d in enumerate(off))
        out[dst] |= arr[src]
    return out


def _split(source: Source) -> tuple[AgentAbstraction, TransitionTable | None]:
    if isinstance(source, TransitionTable):
        return source.abstraction, source
    return source, None


def _others(ab: AgentAbstraction, neighbours: Mapping[str, Any] | Sequence[Any]) -> list[list[int]]:
    """The cells of the other members (ab.order[1:]) from a mapping or a list in that order."""
    rest = list(ab.order[1:])
    if isinstance(neighbours, Mapping):
        missing = [a for a in rest if a not in neighbours]
        extra = [a for a in neighbours if a not in rest]
        if missing or extra:
            raise SpecError(
                "neighbours",
                dict(neighbours),
                f"agent {ab.agent} needs one cell for each of {rest}",
            )
        cells = [neighbours[a] for a in rest]
    else:
        cells = list(neighbours)
        if len(cells) != len(rest):
            raise SpecError(
                "neighbours",
                cells,
                f"expected a list of {len(rest)} cells (one list of {ab.grid.dimension} "
                f"indices for each of {rest}), or a mapping {{agent: cell}}",
            )
    n = ab.grid.dimension
    for c in cells:  # exact integers only: a float or a bool is never rounded into a cell
        ok = isinstance(c, list | tuple | np.ndarray) and len(c) == n
        if not ok or any(isinstance(x, bool) or not isinstance(x, Integral) for x in c):
            raise SpecError(
                "neighbours", c, f"a cell is a list of {n} integer indices (no floats or bools)"
            )
        try:
            ab.grid.check_index(list(c))
        except SpecError as exc:
            raise SpecError("neighbours", c, exc.problem) from None
    return [[int(x) for x in c] for c in cells]


def frozen_posts(source: Source, neighbours: Mapping[str, Any] | Sequence[Any]):
    """Post_i(l; l with the other members in ``neighbours``) for every own cell l (flat,
    row-major) as (lengths, flat successors), from the table when one is given."""
    return frozen_posts_many(source, [neighbours])[0]


def frozen_posts_many(source: Source, configurations: Sequence[Any]) -> list[tuple]:
    """:func:`frozen_posts` for several neighbour configurations, in one batch."""
    ab, tab = _split(source)
    grid = ab.grid
    N, n, A = grid.n_cells, grid.dimension, ab.n_members
    others = [_others(ab, c) for c in configurations]
    own = grid.unravel(np.arange(N))
    if tab is not None:
        return [_table_posts(tab, o) for o in others]
    cfg = np.empty((len(others), N, A, n), dtype=np.int64)
    cfg[:, :, 0] = own
    for j, o in enumerate(others):
        for k, c in enumerate(o, 1):
            cfg[j, :, k] = c
    lens, flat = posts_many(ab, cfg.reshape(-1, A, n))
    ends = np.cumsum(lens)
    starts = ends - lens
    return [
        (lens[j * N : (j + 1) * N], flat[starts[j * N] : ends[(j + 1) * N - 1]])
        for j in range(len(others))
    ]


def _table_posts(tab: TransitionTable, others: list[list[int]]):
    """:func:`frozen_posts` from a built table, all own cells at once: the pattern table's
    successor offsets shifted to each own cell, or the one rule on the stored centres."""
    ab = tab.abstraction
    grid = ab.grid
    N = grid.n_cells
    own = np.arange(N)
    if tab.patterns is not None:
        cfg = np.empty((N, ab.n_members, grid.dimension), dtype=np.int64)
        cfg[:, 0] = grid.unravel(own)
        for k, c in enumerate(others, 1):
            cfg[:, k] = c
        rc = tab.patterns.cells(tab.patterns.key(cfg))
        o = cfg[:, 0, :]
        bc = BallCells(rc.cols + o[:, None, :-1], rc.k0 + o[:, -1:], rc.k1 + o[:, -1:], grid.counts)
    else:
        member = [own] + [np.full(N, int(grid.ravel(c))) for c in others]
        idx = np.ravel_multi_index(tuple(member), (N,) * ab.n_members)
        assert tab.centers is not None and tab.eps is not None  # a table of stored pairs
        bc = ball_cells(grid, tab.centers[idx], ab.radius_for(tab.eps[idx]))
    rows, cells = bc.selected()
    return np.bincount(rows, minlength=N), grid.ravel(cells) if len(cells) else rows[:0]


def _label(ab: AgentAbstraction, others: list[list[int]]) -> str:
    return ";".join(
        f"{a}={','.join(map(str, c))}" for a, c in zip(ab.order[1:], others, strict=False)
    )


def _estimate(ab: AgentAbstraction, inputs: int, per_edge: int, per_node: int) -> int:
    """Bytes of an export with ``inputs`` configurations: a sample of Post sizes."""
    grid = ab.grid
    rng = np.random.default_rng(0)
    cfg = grid.unravel(rng.integers(0, grid.n_cells, size=(16, ab.n_members)))
    mean = float(np.mean(posts_many(ab, cfg)[0]))
    return int(grid.n_cells * inputs * (per_node + mean * per_edge))


def _check_size(what: str, need: int, limit: int) -> None:
    if need > limit:
        raise ResourceRefusal(what, need, limit)


def to_networkx(
    source: Source, neighbours: Mapping[str, Any] | Sequence[Any], limit_bytes: int = EXPORT_LIMIT
):
    """The DiGraph of TS_i for a fixed neighbour configuration (see the module doc)."""
    import networkx as nx

    ab, _ = _split(source)
    grid = ab.grid
    others = _others(ab, neighbours)
    _check_size(
        f"the graph of agent {ab.agent} ({grid.n_cells:,} cells)",
        _estimate(ab, 1, 160, 200),
        limit_bytes,
    )
    lens, flat = frozen_posts(source, others)
    label = _label(ab, others)
    conf = {a: c for a, c in zip(ab.order[1:], others, strict=False)}
    g = nx.DiGraph(
        agent=ab.agent,
        order=list(ab.order),
        neighbours=conf,
        counts=list(grid.counts),
        rule="Post_i (planning:condition), the engine's rule",
    )
    cells = grid.unravel(np.arange(grid.n_cells))
    centers = grid.centers(cells)
    for k in range(grid.n_cells):
        g.add_node(k, cell=cells[k].tolist(), center=centers[k].tolist())
    src = np.repeat(np.arange(grid.n_cells), lens)
    g.add_edges_from(
        (int(a), int(b), {"label": label, "configuration": conf})
        for a, b in zip(src, flat, strict=False)
    )
    return g


def write_networkx(
    path: str | Path,
    source: Source,
    neighbours: Mapping[str, Any] | Sequence[Any],
    limit_bytes: int = EXPORT_LIMIT,
) -> Path:
    """Node-link JSON (``networkx.node_link_data``, key ``edges``) of :func:`to_networkx`."""
    import networkx as nx

    g = to_networkx(source, neighbours, limit_bytes)
    out = Path(path)
    with complete_files(out) as (tmp,):
        tmp.write_text(json.dumps(nx.node_link_data(g, edges="edges")) + "\n")
    return out


def read_networkx(path: str | Path):
    """The DiGraph back from node-link JSON written by :func:`write_networkx`."""
    import networkx as nx

    return nx.node_link_graph(json.loads(Path(path).read_text()), directed=True, edges="edges")


def _reverse_patterns(ab: AgentAbstraction, pt: Any):
    """The reverse patterns of :func:`_scots_transposed` as CSR over pattern keys:
    ``(tptr, u)``, the offsets u of T(q) in rows ``tptr[q] .. tptr[q + 1]``, each row in
    decreasing SCOTS weight ``u @ NN``."""
    grid = ab.grid
    n, A = grid.dimension, ab.n_members
    spans = np.array(pt.spans, dtype=np.int64).reshape(A - 1, n)
    P = int(np.prod(spans))
    keys = np.arange(P)
    digits = np.stack(np.unravel_index(keys, spans.ravel()), axis=1).reshape(P, A - 1, n)
    rc = pt.cells(keys)  # S(p): offsets from the own cell, columns x last-axis ranges
    cnt = np.maximum(rc.k1 - rc.k0 + 1, 0).ravel()
    pq = np.repeat(np.arange(rc.k0.size), cnt)
    first = np.repeat(np.cumsum(cnt) - cnt, cnt)
    last = np.repeat(rc.k0.ravel(), cnt) + np.arange(len(pq)) - first
    u = np.concatenate([rc.cols.reshape(rc.k0.size, n - 1)[pq], last[:, None]], axis=1)
    qd = digits[pq // max(rc.k0.shape[1], 1)] - u[:, None, :]  # q = p - u, as key digits
    ok = ((qd >= 0) & (qd < spans)).all(axis=(1, 2))
    qkey, u = (qd[ok] * _weights(spans)).sum(axis=(1, 2)), u[ok]
    lin = u @ np.cumprod([1, *grid.counts[:-1]]).astype(np.int64)
    order = np.lexsort((-lin, qkey))
    return np.searchsorted(qkey[order], np.arange(P + 1)), u[order]


def _weights(spans: np.ndarray) -> np.ndarray:
    """The mixed-radix weights of pattern-key digits (last digit fastest), shaped as spans."""
    flat = spans.ravel()
    return np.cumprod([1, *flat[::-1][:-1]])[::-1].reshape(spans.shape).astype(np.int64)


def _scots_transposed(ab: AgentAbstraction, pt: Any, progress: Progress | None):
    """The arrays of SCOTS's ``TransitionFunction`` over every neighbour configuration of
    a translation-invariant agent, built in SCOTS's order without a sort.

    Post_i(l; g) = l + S(g - l) for the successor offsets S(p) of offset pattern p (the
    pattern table, Definition 3.15 with the one rule), so l is a pre state of post state k
    under input g iff u = k - l lies in S(q + u) with q = g - k: the pre states of (k, g)
    are k - u over the "reverse pattern" T(q) = {u : u in S(q + u)}, inside the grid
    (:func:`_reverse_patterns`; listing T(g - k) in decreasing SCOTS weight of u gives the
    pre states ascending).  Inside-ness is one lookup: in a grid padded by R >= |u| per
    axis, the padded id of k - u maps to its SCOTS id or -1."""
    grid = ab.grid
    counts, A, N = np.array(grid.counts, dtype=np.int64), ab.n_members, grid.n_cells
    M = N ** (A - 1)
    tptr, u = _reverse_patterns(ab, pt)
    spans = np.array(pt.spans, dtype=np.int64).reshape(A - 1, grid.dimension)
    shift = np.array(pt.shift, dtype=np.int64).reshape(spans.shape)
    weight = _weights(spans)
    cells = grid.unravel(np.arange(N))
    gkey = np.zeros(M, dtype=np.int64)  # key(g - k) = gkey[j] - kkey[k] (q is in span)
    for i in range(A - 1):  # input j: the others' flat cells, row-major (itertools.product)
        gi = np.unravel_index(np.arange(M), (N,) * (A - 1))[i]
        gkey += (cells[gi] + shift[i]) @ weight[i]
    post = np.stack(np.unravel_index(np.arange(N), grid.counts, order="F"), axis=1)
    kkey = post @ weight.sum(axis=0)
    R = np.abs(u).max(axis=0, initial=0)
    wide = counts + 2 * R
    pw = np.cumprod([1, *wide[:-1]]).astype(np.int64)
    sid_of = np.full(int(np.prod(wide)), -1, dtype=np.int64)
    kpad = (post + R) @ pw
    sid_of[kpad] = np.arange(N)
    plin = u @ pw
    no_pre, no_post, parts = np.empty(N * M, dtype=np.int64), np.zeros(N * M, np.int64), []
    step = max(1, (1 << 18) // M)
    for k0 in range(0, N, step):
        ks = np.arange(k0, min(N, k0 + step))
        q = (gkey[None, :] - kkey[ks, None]).ravel()
        a, ln = tptr[q], tptr[q + 1] - tptr[q]
        ends = np.cumsum(ln)
        e = np.repeat(a - ends + ln, ln) + np.arange(int(ends[-1]))
        sid = sid_of[np.repeat(kpad[ks], ln.reshape(len(ks), M).sum(axis=1)) - plin[e]]
        bad = np.flatnonzero(sid < 0)  # outside the grid: few, near its faces
        no_pre[k0 * M : k0 * M + len(q)] = ln - np.bincount(
            np.searchsorted(ends, bad, side="right"), minlength=len(q)
        )
        j = np.repeat(np.tile(np.arange(M), len(ks)), ln)
        if len(bad):
            sid, j = np.delete(sid, bad), np.delete(j, bad)
        lo, hi = (int(sid.min()), int(sid.max()) + 1) if len(sid) else (0, 0)
        no_post[lo * M : hi * M] += np.bincount((sid - lo) * M + j, minlength=(hi - lo) * M)
        parts.append(sid.astype(np.int32 if N < 2**31 else np.int64))
        if progress:
            progress(0.8 * min(N, k0 + step) / N)
    return no_pre, no_post, parts


def _scots_sorted(source: Source, confs: list[list[list[int]]]):
    """SCOTS's arrays for the given neighbour configurations (any agent): the transitions
    listed per input and sorted into SCOTS's order (post state, input, pre state)."""
    ab, _ = _split(source)
    grid = ab.grid
    N, M = grid.n_cells, len(confs)
    sid = scots_ids(grid.counts, grid.unravel(np.arange(N)))  # row-major flat -> SCOTS id
    parts: tuple[list, list, list] = ([], [], [])
    for j, (lens, flat) in enumerate(frozen_posts_many(source, confs)):
        parts[0].append(np.repeat(sid, lens))
        parts[1].append(np.full(int(lens.sum()), j, dtype=np.int64))
        parts[2].append(sid[flat])
    pre, inp, post = (np.concatenate(x) for x in parts)
    arrays = scots_arrays(pre, inp, post, N, M)
    return arrays["NO_PRE"], arrays["NO_POST"], [arrays["PRE"]]


# -- SCOTS v0.2 -------------------------------------------------------------------------------
def scots_ids(counts: Sequence[int], cells: np.ndarray) -> np.ndarray:
    """SCOTS cell ids sum_k idx_k NN[k], NN[0] = 1, NN[k] = NN[k-1] counts[k-1]."""
    nn = np.cumprod([1, *counts[:-1]]).astype(np.int64)
    return np.asarray(cells, dtype=np.int64) @ nn


def check_scots_size(ab: AgentAbstraction, limit_bytes: int = EXPORT_LIMIT) -> int:
    """The bytes of the SCOTS export of every neighbour configuration (:func:`write_scots`
    with ``inputs=None``), estimated from the counts alone (states x inputs x bytes per
    state and input, a sample of 16 Post sizes: no table is built); raises
    :class:`~symabs.core.errors.ResourceRefusal` with the estimate when over ``limit_bytes``.
    ``symabs table --export D --format scs`` calls it before the build.

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> d = design(load_spec("examples/paper_section6.toml"))
    >>> check_scots_size(AgentAbstraction(d, "1")) < 2**30
    True
    >>> check_scots_size(AgentAbstraction(d, "4"))
    Traceback (most recent call last):
    ...
    symabs.core.errors.ResourceRefusal: refusing SCOTS export of agent 4: all 3,748,096
    neighbour configurations: it needs about 571... GiB, above the limit of 1.00 GiB
    """
    M = ab.grid.n_cells ** (ab.n_members - 1)
    need = _estimate(ab, M, 8, 24)
    _check_size(
        f"SCOTS export of agent {ab.agent}: all {M:,} neighbour configurations",
        need,
        limit_bytes,
    )
    return need


def _all_inputs(ab: AgentAbstraction, limit_bytes: int) -> list[list[list[int]]]:
    """Every configuration of the other members (refused when the export would not fit)."""
    grid = ab.grid
    check_scots_size(ab, limit_bytes)
    cells = grid.unravel(np.arange(grid.n_cells)).tolist()
    return [list(c) for c in itertools.product(cells, repeat=ab.n_members - 1)]


def write_scots(
    directory: str | Path,
    source: Source,
    inputs: Sequence[Mapping[str, Any] | Sequence[Any]] | None = None,
    limit_bytes: int = EXPORT_LIMIT,
    progress: Progress | None = None,
) -> dict[str, Path]:
    """Write ``grid.scs``, ``tf.scs`` and ``inputs.json`` into ``directory``.

    ``inputs`` are the neighbour configurations to export (SCOTS's input dimension; default:
    all configurations of the other members, refused with the estimate when too big).  All
    inputs of a translation-invariant agent take :func:`_scots_transposed` (no sort), others
    the sorted listing; the text is written in bulk (:func:`decimal_lines`), each file under
    a temporary name renamed when all three are complete (:func:`complete_files`).
    ``progress`` is called with the fraction done."""
    ab, tab = _split(source)
    grid = ab.grid
    confs = _all_inputs(ab, limit_bytes) if inputs is None else [_others(ab, c) for c in inputs]
    if not confs:
        raise SpecError("inputs", [], "expected at least one neighbour configuration")
    N, M = grid.n_cells, len(confs)
    _check_size(
        f"SCOTS export of agent {ab.agent} ({N:,} states x {M:,} inputs)",
        _estimate(ab, M, 8, 24),
        limit_bytes,
    )
    if inputs is None and ab.use_patterns and ab.n_members > 1:
        pt = tab.patterns if tab is not None and tab.patterns is not None else ab.patterns()
        no_pre, no_post, pre = _scots_transposed(ab, pt, progress)
    else:
        no_pre, no_post, pre = _scots_sorted(source, confs)
    T = sum(len(x) for x in pre)
    arrays = {
        "NO_PRE": [no_pre],
        "NO_POST": [no_post],
        "PRE_PTR": [pre_pointers(no_pre)],
        "PRE": pre,
    }
    names = {role: Path(directory) / name for role, name in SCOTS_FILES.items()}
    with complete_files(*names.values()) as (g, tf, js):
        _write_grid(g, grid)
        done, total = 0, 3 * N * M + T

        def encode(part: np.ndarray) -> Iterator[bytes]:  # decimal_lines, with progress
            nonlocal done
            for s, text in enumerate(decimal_lines(part)):
                yield text
                if progress:
                    done += min(BLOCK, len(part) - s * BLOCK)
                    progress(0.8 + 0.2 * done / total)

        with open(tf, "wb") as fh:
            write_transition_function(fh, N, M, arrays, encode)
        js.write_text(json.dumps(_inputs_json(ab, confs, T), indent=1) + "\n")
    return names


def _write_grid(path: Path, grid: Any) -> None:
    h = [float(x) for x in grid.h]
    first = grid.centers(np.zeros(grid.dimension, dtype=np.int64))
    last = grid.centers(np.array(grid.counts) - 1)
    lines = [SCOTS_VERSION, "#TYPE:UNIFORMGRID", "#MEMBER:DIM", str(grid.dimension)]
    lines += scs_lines("VECTOR", "ETA", [repr(x) for x in h])
    lines += scs_lines("VECTOR", "LOWER_LEFT", [repr(float(x)) for x in first])
    lines += scs_lines("VECTOR", "UPPER_RIGHT", [repr(float(x)) for x in last])
    path.write_text("\n".join(lines) + "\n")


def _inputs_json(ab: AgentAbstraction, confs: list[list[list[int]]], T: int) -> dict[str, Any]:
    return {
        "agent": ab.agent,
        "order": list(ab.order),
        "grid": ab.grid.to_json(),
        "state_id": "sum_k idx_k NN[k], NN[0] = 1, NN[k] = NN[k-1] * counts[k-1] "
        "(first coordinate fastest)",
        "input_id": INPUT_ID_ORDER,
        "transitions": T,
        "successors": "Post_i by the engine's rule (planning:condition), cells inside the "
        "workspace; each exported transition is well posed",
        "inputs": [
            {
                "id": j,
                "label": _label(ab, c),
                "configuration": dict(zip(ab.order[1:], c, strict=False)),
            }
            for j, c in enumerate(confs)
        ],
    }


def _read_scs(path: str | Path) -> dict[str, Any]:
    """Members, vectors and arrays of a .scs file (names -> values)."""
    lines = Path(path).read_text().splitlines()
    if not lines or not lines[0].startswith("#SCOTS:"):
        raise SpecError("scots", str(path), "not a SCOTS file (expected #SCOTS:v0.2)")
    out: dict[str, Any] = {"VERSION": lines[0].split(":", 1)[1]}
    k = 1
    while k < len(lines):
        line = lines[k]
        if line.startswith("#TYPE:"):
            out.setdefault("TYPE", line.split(":", 1)[1])
            k += 1
        elif line.startswith("#MEMBER:"):
            out[line.split(":", 1)[1]] = lines[k + 1]
            k += 2
        elif line.startswith(("#VECTOR:", "#ARRAY:")):
            name = line.split(":", 1)[1]
            n = int(lines[k + 1].split(":", 1)[1])
            if lines[k + 2 + n] != "#END":
                raise SpecError("scots", str(path), f"{name}: expected #END after {n} values")
            out[name] = lines[k + 2 : k + 2 + n]
            k += n + 3
        else:
            k += 1
    return out


@dataclass(frozen=True)
class ScotsGrid:
    """A SCOTS ``UNIFORMGRID``: cell widths, first and last cell centres."""

    dim: int
    eta: np.ndarray
    lower_left: np.ndarray
    upper_right: np.ndarray

    @property
    def counts(self) -> tuple[int, ...]:
        return tuple(int(round(x)) + 1 for x in (self.upper_right - self.lower_left) / self.eta)

    def cell(self, ids: np.ndarray) -> np.ndarray:
        """Multi-indices of SCOTS ids (first coordinate fastest)."""
        ids = np.asarray(ids, dtype=np.int64)
        return np.stack(np.unravel_index(ids, self.counts, order="F"), axis=-1)


def read_scots_grid(path: str | Path) -> ScotsGrid:
    d = _read_scs(path)
    if d.get("TYPE") != "UNIFORMGRID":
        raise SpecError("scots", str(path), "expected #TYPE:UNIFORMGRID")
    vec = {k: np.array([float(x) for x in d[k]]) for k in ("ETA", "LOWER_LEFT", "UPPER_RIGHT")}
    return ScotsGrid(int(d["DIM"]), vec["ETA"], vec["LOWER_LEFT"], vec["UPPER_RIGHT"])


@dataclass(frozen=True)
class ScotsTransitions:
    """A SCOTS ``TRANSITIONFUNCTION`` (the arrays of SCOTS's ``TransitionFunction``)."""

    no_states: int
    no_inputs: int
    no_trans: int
    no_pre: np.ndarray
    no_post: np.ndarray
    pre_ptr: np.ndarray
    pre_list: np.ndarray

    def pre(self, k: int, j: int) -> list[int]:
        """The pre states of post state k under input j."""
        a = int(self.pre_ptr[k * self.no_inputs + j])
        return self.pre_list[a : a + int(self.no_pre[k * self.no_inputs + j])].tolist()

    def posts(self, j: int) -> list[list[int]]:
        """For input j, the sorted post states of every state (index: SCOTS id)."""
        out: list[list[int]] = [[] for _ in range(self.no_states)]
        for k in range(self.no_states):
            for i in self.pre(k, j):
                out[i].append(k)
        return out


def read_scots_transitions(path: str | Path) -> ScotsTransitions:
    d = _read_scs(path)
    if d.get("TYPE") != "TRANSITIONFUNCTION":
        raise SpecError("scots", str(path), "expected #TYPE:TRANSITIONFUNCTION")
    N, M, T = (int(d[k]) for k in ("NO_STATES", "NO_INPUTS", "NO_TRANS"))
    arr = {k: np.array(d.get(k, []), dtype=np.int64) for k in TRANSITION_ARRAYS}
    for k in ("NO_PRE", "NO_POST", "PRE_PTR"):
        if len(arr[k]) != N * M:
            raise SpecError("scots", str(path), f"{k}: expected {N * M} values")
    if len(arr["PRE"]) != T:
        raise SpecError("scots", str(path), f"PRE: expected {T} values")
    return ScotsTransitions(N, M, T, arr["NO_PRE"], arr["NO_POST"], arr["PRE_PTR"], arr["PRE"])


def export(
    source: Source,
    path: str | Path,
    fmt: str,
    *,
    neighbours: Mapping[str, Any] | Sequence[Any] | None = None,
    inputs: Sequence[Any] | None = None,
    limit_bytes: int = EXPORT_LIMIT,
    progress: Progress | None = None,
) -> list[Path]:
    """One entry point for ``symabs table --export PATH --format networkx|scs``: networkx
    needs ``neighbours``; scs writes into the directory ``path`` (``inputs`` default all)."""
    if fmt == "networkx":
        if neighbours is None:
            raise SpecError(
                "neighbours", None, "the networkx export needs a fixed neighbour configuration"
            )
        return [write_networkx(path, source, neighbours, limit_bytes)]
    if fmt == "scs":
        return list(write_scots(path, source, inputs, limit_bytes, progress).values())
    raise SpecError("format", fmt, "expected 'networkx' or 'scs'")
