"""TS_i (Definition 3.15, individual:ts) for FIXED neighbour configurations, from the
engine: Post_i of many configurations in one batch (:func:`posts_many`), the CSR graph of one
configuration (:func:`frozen_graph`), the successors of every own cell (:func:`frozen_posts`,
from a built table when given), and what the exports share: the neighbour cells checked
exactly (:func:`neighbour_cells`), their label, the size estimate and its refusal
(:func:`check_export_size`, :class:`~symabs.core.errors.ResourceRefusal`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from numbers import Integral
from typing import Any

import numpy as np

from ..core.errors import ResourceRefusal, SpecError
from ..engine.transys import AgentAbstraction, TransitionTable
from ..model.cells import BallCells, ball_cells

__all__ = [
    "EXPORT_LIMIT",
    "Source",
    "Progress",
    "posts_many",
    "frozen_graph",
    "split_source",
    "neighbour_cells",
    "frozen_posts",
    "frozen_posts_many",
    "configuration_label",
    "export_bytes",
    "check_export_size",
]

EXPORT_LIMIT = 2**30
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
    for k, c in enumerate(neighbour_cells(ab, neighbours), 1):
        cfg[:, k] = c
    lens, flat = posts_many(ab, cfg)
    keep = np.ones(len(flat), dtype=bool) if exclude is None else ~exclude[flat]
    src = np.repeat(rows, lens)[keep]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=N))])
    return indptr, flat[keep][np.argsort(src, kind="stable")]


def split_source(source: Source) -> tuple[AgentAbstraction, TransitionTable | None]:
    if isinstance(source, TransitionTable):
        return source.abstraction, source
    return source, None


def neighbour_cells(
    ab: AgentAbstraction, neighbours: Mapping[str, Any] | Sequence[Any]
) -> list[list[int]]:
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
    ab, tab = split_source(source)
    grid = ab.grid
    N, n, A = grid.n_cells, grid.dimension, ab.n_members
    others = [neighbour_cells(ab, c) for c in configurations]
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


def configuration_label(ab: AgentAbstraction, others: list[list[int]]) -> str:
    return ";".join(
        f"{a}={','.join(map(str, c))}" for a, c in zip(ab.order[1:], others, strict=False)
    )


def export_bytes(ab: AgentAbstraction, inputs: int, per_edge: int, per_node: int) -> int:
    """Bytes of an export with ``inputs`` configurations: a sample of Post sizes."""
    grid = ab.grid
    rng = np.random.default_rng(0)
    cfg = grid.unravel(rng.integers(0, grid.n_cells, size=(16, ab.n_members)))
    mean = float(np.mean(posts_many(ab, cfg)[0]))
    return int(grid.n_cells * inputs * (per_node + mean * per_edge))


def check_export_size(what: str, need: int, limit: int) -> None:
    if need > limit:
        raise ResourceRefusal(what, need, limit)
