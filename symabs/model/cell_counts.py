"""Counts over own-cell boxes (offset pattern tables, Definition 3.15 individual:ts): the
transitions inside the workspace grid, and the configurations whose Post has no cell inside
it (remark:post:nonempty), without a loop over configurations.

A configuration whose Post_i (the engine's one rule, radius rho = r_i - eps) has no cell
inside the workspace W is *blocking* only when no cell of W can meet B(chi_i(dt), r_i) for any
chi_i within eps of the centre c, i.e. dist(c, W) > r_i + eps (decided exactly); otherwise it
is *undecided*: the margin alone may have emptied Post (r_i - eps <= 0 near a cell face,
issue 24 item 4).  :class:`EmptyPosts` holds the two counts.

Examples
--------
A 1-D grid of 4 unit cells, r_i = 0 and eps = 1/4: the centre 2 lies on a face (no cell
contains B(2, 1/4), Post is empty, yet chi_i(dt) is inside W: undecided); the centre -1
is farther than r_i + eps from W (blocking); the centre 1/2 has a successor.

>>> from fractions import Fraction as F
>>> from symabs.model.ball_cells import ball_cells
>>> g = Grid.from_dmax(((F(0), F(4)),), F(1))
>>> c, rho, far = np.array([[2.0], [-1.0], [0.5]]), np.full(3, -0.25), np.full(3, 0.25)
>>> zero = np.zeros((3, 1), dtype=np.int64)  # own cell 0, centres relative to it
>>> delta = c - g.centers(zero)
>>> empty_posts(g, zero, zero, delta, rho, far, ball_cells(g, delta + 0.5, rho))
EmptyPosts(empty=2, blocking=1)
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .ball_cells import BallCells
from .grid import Grid

__all__ = ["EmptyPosts", "box_counts", "never_blocking", "empty_posts", "beyond", "landing"]


@dataclass(frozen=True)
class EmptyPosts:
    """Configurations whose Post_i has no cell inside the workspace grid (``empty``), and of
    those the ones proved *blocking* (dist(c, W) > r_i + eps, exact); the others are
    :attr:`undecided` (module docstring)."""

    empty: int = 0
    blocking: int = 0

    @property
    def undecided(self) -> int:
        """Empty Posts the margin cannot decide: never a counterexample."""
        return self.empty - self.blocking

    def __add__(self, other: EmptyPosts) -> EmptyPosts:
        return EmptyPosts(self.empty + other.empty, self.blocking + other.blocking)

    def times(self, w: int) -> EmptyPosts:
        """The counts of ``w`` copies (an orbit of the proved symmetries)."""
        return EmptyPosts(w * self.empty, w * self.blocking)


def box_counts(lo_c, hi_c, cells: BallCells, N: np.ndarray) -> tuple[int, int]:
    """Exact (inside, total) over rows p of all own cells c in the box lo_c[p] .. hi_c[p]
    (P, n) and all selected offsets o of row p (relative to c): ``total`` counts the pairs
    (c, o), ``inside`` those with c + o in the grid of N cells per axis.  Per (p, o) the
    own cells with c + o inside form a box, counted axis by axis; no loop over c."""
    valid = np.prod(np.maximum(hi_c - lo_c + 1, 0), axis=1)
    width = np.maximum(cells.k1 - cells.k0 + 1, 0)  # (P, Q)
    total = int(np.sum(width.sum(axis=1) * valid))
    inside = np.zeros(len(lo_c), dtype=np.int64)
    cols_f = np.ones(width.shape, dtype=np.int64)
    for j in range(len(N) - 1):  # per column, the factor of axes 0 .. n - 2
        a = np.maximum(lo_c[:, None, j], -cells.cols[..., j])
        b = np.minimum(hi_c[:, None, j], N[j] - 1 - cells.cols[..., j])
        cols_f = cols_f * np.maximum(b - a + 1, 0)
    K = int(np.max(width, initial=0))
    for dk in range(K):  # the last axis, offset by offset within each column's range
        k = cells.k0 + dk
        used = dk < width
        a = np.maximum(lo_c[:, None, -1], -k)
        b = np.minimum(hi_c[:, None, -1], N[-1] - 1 - k)
        inside += np.sum(np.where(used, cols_f * np.maximum(b - a + 1, 0), 0), axis=1)
    return int(inside.sum()), total


def never_blocking(lo_c, hi_c, h, N, delta, rho) -> np.ndarray:
    """Rows (rho > 0) for which the ball B(x_G + delta, rho) meets the workspace for every
    own cell x_G of the box lo_c .. hi_c (P, n), by the float test of
    :meth:`symabs.engine.pattern_table.PatternTable._blocking` at its worst cell: the squared distance
    to the workspace is separable over the axes and, per axis, largest at an end of the
    box (the float excess is monotone on either side of the workspace), so the largest
    squared distance and the largest guard are those of the box ends, per axis."""
    ends = np.stack([lo_c, hi_c])  # (2, P, n)
    y = (ends + 0.5) * h + delta[None]
    e = np.maximum(np.maximum(-y, y - N * h), 0.0)
    d2 = np.sum(np.max(e * e, axis=0), axis=-1)
    r2 = rho**2
    top = np.max(np.abs(y) + N * h, axis=(0, 2))
    tol = 1e-12 * (1.0 + r2 + top**2)
    empty = np.any(hi_c < lo_c, axis=1)  # no configuration has this pattern
    with np.errstate(invalid="ignore"):  # inf - inf: a ball without a bound is not cleared
        return empty | ((rho > 0) & np.isfinite(d2) & (d2 < r2 - tol))


def empty_posts(grid: Grid, lo_c, hi_c, delta, rho, far, rc: BallCells) -> EmptyPosts:
    """:class:`EmptyPosts` over rows p: own cells x_G in the box lo_c[p] .. hi_c[p], centres
    x_G + delta[p], rule radii rho[p], upper bounds far[p] >= r_i + eps[p] and successor
    offsets rc[p] (relative to the own cell).  Every configuration of every row is counted.

    * rho > 0: the cells of the grid tile W, so Post meets W iff B(c, rho) meets W; the own
      cells with dist(c, W) > rho lie within reach of the edges of W, where they are tested
      (float with a rounding guard, exact where undecided), on the rows
      :func:`never_blocking` does not clear.
    * rho <= 0 (the cells *containing* B(c, -rho)): the offsets O form a product of one
      interval per axis (containment is a condition per axis), so the own cells x with some
      x + o inside the grid form the box x_j in [-max O_j, N_j - 1 - min O_j]: counted axis
      by axis over the whole own-cell box, no loop over cells (issue 24 item 2).
    * blocking (either rule): dist(c, W) > far, tested like the first case with far.

    A row with a non-finite centre, radius or bound selects no cell and proves nothing: each
    of its configurations is empty and none is blocking."""
    N = np.array(grid.counts, dtype=np.int64)
    h = grid.h_float
    delta, rho, far = np.asarray(delta, float), np.asarray(rho, float), np.asarray(far, float)
    size = np.prod(np.maximum(hi_c - lo_c + 1, 0), axis=1)
    fin = np.isfinite(delta).all(axis=1) & np.isfinite(rho) & np.isfinite(far)
    empty = int(size[~fin].sum())
    contain = np.flatnonzero(fin & (rho <= 0))
    if len(contain):
        sub = BallCells(rc.cols[contain], rc.k0[contain], rc.k1[contain], rc.counts)
        lands = landing(lo_c[contain], hi_c[contain], sub, N)
        empty += int((size[contain] - lands).sum())
    with np.errstate(invalid="ignore"):
        meet = fin & (rho > 0) & ~never_blocking(lo_c, hi_c, h, N, delta, rho)
        far_open = fin & ~never_blocking(lo_c, hi_c, h, N, delta, far)
    todo = np.flatnonzero(meet | far_open)
    if not len(todo):
        return EmptyPosts(empty, 0)
    reach = np.ceil((np.abs(delta[todo]).max(axis=0) + np.abs(far[todo]).max()) / h)
    layer = _layer(N, reach)
    blocking = 0
    for s in range(0, len(todo), 512):
        p = todo[s : s + 512]
        ok = np.all((layer[None] >= lo_c[p, None]) & (layer[None] <= hi_c[p, None]), axis=-1)
        y = (layer[None] + 0.5) * h + delta[p, None]  # x_G + delta - lo, per axis
        e = np.maximum(np.maximum(-y, y - N * h), 0.0)
        d2 = np.sum(e * e, axis=-1)
        top = (np.abs(y) + N * h).max(axis=-1) ** 2
        m = ok & meet[p, None]
        empty += _beyond_count(grid, layer, delta[p], rho[p], d2, top, m)
        blocking += _beyond_count(grid, layer, delta[p], far[p], d2, top, ok & far_open[p, None])
    return EmptyPosts(empty, blocking)


def _layer(N: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """The own cells within ``reach + 2`` cells (per axis) of an edge of the grid, each once
    (slab j: axis j in its edge band, the axes before it inside theirs), without listing the
    interior."""
    n = len(N)
    K = np.minimum(np.asarray(reach, dtype=np.int64) + 2, N)  # band width per end and axis
    edge = [np.unique(np.r_[0 : K[a], N[a] - K[a] : N[a]]) for a in range(n)]
    inner = [np.arange(K[a], N[a] - K[a]) for a in range(n)]
    full = [np.arange(N[a]) for a in range(n)]
    slabs = []
    for j in range(n):
        axes = [*inner[:j], edge[j], *full[j + 1 :]]
        if all(len(x) for x in axes):
            mesh = np.meshgrid(*axes, indexing="ij")
            slabs.append(np.stack([m.ravel() for m in mesh], axis=-1))
    return np.concatenate(slabs) if slabs else np.zeros((0, n), dtype=np.int64)


def _beyond_count(grid, layer, delta, R, d2, top, mask) -> int:
    """Pairs (row, layer cell) of ``mask`` with dist(x_G + delta, W) > R: the float squared
    distance d2 against R^2 with a rounding guard, exact (:func:`_misses_workspace`) where
    the guard does not separate them."""
    r2 = (R**2)[:, None]
    tol = 1e-12 * (1.0 + r2 + top)
    count = int(np.count_nonzero(mask & (d2 > r2 + tol)))
    for pi, li in zip(*np.nonzero(mask & (np.abs(d2 - r2) <= tol)), strict=True):
        count += int(_misses_workspace(grid, layer[li], delta[pi], R[pi]))
    return count


def beyond(grid: Grid, centers: np.ndarray, far: np.ndarray) -> np.ndarray:
    """Per absolute centre c (C, n): dist(c, W) > far, exactly (float with a rounding guard,
    exact rationals where the guard does not decide); False for a non-finite value."""
    c = np.atleast_2d(np.asarray(centers, dtype=float))
    far = np.broadcast_to(np.asarray(far, dtype=float), (len(c),))
    fin = np.isfinite(c).all(axis=1) & np.isfinite(far)
    N = np.array(grid.counts, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        y = np.where(fin[:, None], c, 0.0) - grid.lo_float
        e = np.maximum(np.maximum(-y, y - N * grid.h_float), 0.0)
        d2, r2 = np.sum(e * e, axis=-1), np.where(fin, far, 0.0) ** 2
    tol = 1e-12 * (1.0 + r2 + ((np.abs(y) + N * grid.h_float).max(axis=-1)) ** 2)
    out = fin & (d2 > r2 + tol)
    for k in np.flatnonzero(fin & (np.abs(d2 - r2) <= tol)):
        x = [Fraction(float(v)) for v in c[k]]
        out[k] = _dist2(grid, x) > Fraction(float(far[k])) ** 2
    return out


def _dist2(grid: Grid, x) -> Fraction:
    """dist(x, W)^2 exactly, x rational."""
    d2 = Fraction(0)
    for j in range(grid.dimension):
        e = max(grid.lo[j] - x[j], x[j] - grid.hi[j], Fraction(0))
        d2 += e * e
    return d2


def _misses_workspace(grid: Grid, cell: np.ndarray, delta: np.ndarray, rho: float) -> bool:
    """Exact: does B(x_G + delta, rho) miss the workspace, x_G the centre of ``cell``?"""
    x = [
        grid.lo[j] + (int(cell[j]) + Fraction(1, 2)) * grid.h[j] + Fraction(float(delta[j]))
        for j in range(grid.dimension)
    ]
    return _dist2(grid, x) > Fraction(float(rho)) ** 2


def landing(lo_c, hi_c, rc: BallCells, N: np.ndarray) -> np.ndarray:
    """Per row (containment rule): the own cells x of the box lo_c .. hi_c with some
    selected offset o (rc, a product of intervals) and x + o inside the grid of N cells."""
    sel = rc.k1 >= rc.k0  # (P, Q) columns with cells
    any_ = sel.any(axis=1)
    big = np.iinfo(np.int64).max // 4
    o_lo = np.empty(lo_c.shape, dtype=np.int64)
    o_hi = np.empty(lo_c.shape, dtype=np.int64)
    n = len(N)
    for j in range(n - 1):
        o_lo[:, j] = np.where(sel, rc.cols[..., j], big).min(axis=1, initial=big)
        o_hi[:, j] = np.where(sel, rc.cols[..., j], -big).max(axis=1, initial=-big)
    o_lo[:, -1] = np.where(sel, rc.k0, big).min(axis=1, initial=big)
    o_hi[:, -1] = np.where(sel, rc.k1, -big).max(axis=1, initial=-big)
    a = np.maximum(lo_c, -o_hi)
    b = np.minimum(hi_c, N - 1 - o_lo)
    return np.where(any_, np.prod(np.maximum(b - a + 1, 0), axis=1), 0)
