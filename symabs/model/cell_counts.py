"""Counts over own-cell boxes (offset pattern tables, Definition 3.15 individual:ts): the
transitions inside the workspace grid, and the configurations whose Post has no cell inside
it (remark:post:nonempty), without a loop over configurations."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .ball_cells import BallCells
from .grid import Grid

__all__ = ["box_counts", "never_blocking", "blocking"]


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


def blocking(grid: Grid, lo_c, hi_c, delta, rho, rc: BallCells) -> int:
    """Configurations without a successor inside the grid, over rows p: own cells x_G in
    the box lo_c[p] .. hi_c[p], centres x_G + delta[p], radii rho[p], successor offsets
    rc[p].  For rho > 0 the cells of the grid tile the workspace W, so Post meets W iff the
    ball B(x_G + delta, rho) meets W: blocking iff dist(x_G + delta, W) > rho, tested on the
    own cells near the edges (float with a rounding guard, exact where undecided) of the
    rows :func:`never_blocking` does not clear.  rho <= 0: a row's Post inside the grid is
    empty for an own cell iff no offset lands inside.  A row with a non-finite centre or
    radius selects no cell, so each of its own cells blocks."""
    N = np.array(grid.counts, dtype=np.int64)
    h = grid.h_float
    todo = np.flatnonzero(~never_blocking(lo_c, hi_c, h, N, delta, rho))
    # a ball with a non-finite centre or radius selects nothing (ball_cells): every own cell
    # of its box blocks; the edge layer below is taken over the finite balls only
    bad = ~(np.isfinite(delta[todo]).all(axis=1) & np.isfinite(rho[todo]))
    count = int(np.prod(np.maximum(hi_c[todo[bad]] - lo_c[todo[bad]] + 1, 0), axis=1).sum())
    todo = todo[~bad]
    if not len(todo):
        return count
    reach = np.ceil((np.abs(delta[todo]).max(axis=0) + np.abs(rho[todo]).max()) / h)
    own = grid.unravel(np.arange(grid.n_cells))
    layer = own[np.any((own < reach + 2) | (own > N - 3 - reach), axis=1)]
    for s in range(0, len(todo), 512):
        p = todo[s : s + 512]
        ok = np.all((layer[None] >= lo_c[p, None]) & (layer[None] <= hi_c[p, None]), axis=-1)
        y = (layer[None] + 0.5) * h + delta[p, None]  # x_G + delta - lo, per axis
        e = np.maximum(np.maximum(-y, y - N * h), 0.0)
        d2 = np.sum(e * e, axis=-1)
        r2 = (rho[p] ** 2)[:, None]
        tol = 1e-12 * (1.0 + r2 + (np.abs(y) + N * h).max(axis=-1) ** 2)
        meet = rho[p, None] > 0
        count += int(np.count_nonzero(ok & meet & (d2 > r2 + tol)))
        for pi, li in zip(*np.nonzero(ok & meet & (np.abs(d2 - r2) <= tol)), strict=True):
            count += int(_misses_workspace(grid, layer[li], delta[p[pi]], rho[p[pi]]))
        for pi in np.flatnonzero(~meet[:, 0]):  # containment rule: offsets landing inside
            q = p[pi]
            lands = _lands_inside(layer[ok[pi]], rc.cols[q], rc.k0[q], rc.k1[q], N)
            count += int(np.count_nonzero(~lands))
    return count


def _misses_workspace(grid: Grid, cell: np.ndarray, delta: np.ndarray, rho: float) -> bool:
    """Exact: does B(x_G + delta, rho) miss the workspace, x_G the centre of ``cell``?"""
    r = Fraction(float(rho))
    d2 = Fraction(0)
    for j in range(grid.dimension):
        x = grid.lo[j] + (int(cell[j]) + Fraction(1, 2)) * grid.h[j] + Fraction(float(delta[j]))
        e = max(grid.lo[j] - x, x - grid.hi[j], Fraction(0))
        d2 += e * e
    return d2 > r * r


def _lands_inside(own: np.ndarray, cols, k0, k1, N) -> np.ndarray:
    """For own cells (L, n) and one row's successor offsets (columns cols (Q, n - 1),
    last-axis ranges k0 .. k1 (Q,)): does some successor land inside the grid?"""
    tgt = own[:, None, :-1] + cols[None]  # (L, Q, n - 1)
    col_ok = np.all((tgt >= 0) & (tgt < N[:-1]), axis=-1)
    lo = np.maximum(own[:, -1:] + k0[None], 0)
    hi = np.minimum(own[:, -1:] + k1[None], N[-1] - 1)
    return np.any(col_ok & (lo <= hi), axis=1)
