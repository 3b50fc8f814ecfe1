"""The cells the engine's one Post rule selects for balls (Definition 3.15 individual:ts,
(planning:condition)): cells meeting the closed ball B(c, rho) for rho > 0, cells containing
B(c, -rho) otherwise, decided in floats where a proven rounding bound separates the decision
from its threshold and in exact rationals elsewhere; and their compact form.

Examples
--------
>>> from fractions import Fraction as F
>>> from symabs.model.grid import Grid
>>> g = Grid.from_dmax(((F(0), F(4)),), F(1))
>>> ball_cells(g, np.array([[2.0]]), np.array([0.5])).cells(0)
[[1], [2]]
>>> ball_cells(g, np.array([[2.0]]), np.array([-0.25])).cells(0)  # straddles a face
[]
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .grid import Grid

__all__ = [
    "BallCells",
    "CompactCells",
    "ball_box_counts",
    "ball_cells",
    "ball_totals",
    "FAR_CELLS",
    "finite_rows",
    "local_ball_cells",
    "local_grid",
    "middle_cell",
    "pattern_box_counts",
    "ball_columns",
    "COLUMN_LIMIT",
    "same_cells",
]

_U = 2.0**-53
#: Balls are decided only while |c_j| + |lo_j| + |rho| <= FAR_CELLS h_j: the float cell
#: indices are then within 5/8 of a cell of the exact ones and fit in int64.
FAR_CELLS = 2.0**50


@dataclass(frozen=True)
class BallCells:
    """The cells of a grid that a transition rule selects for C balls, as column ranges.

    For a ball of radius ``rho > 0`` (row with ``meet``), the cells meeting the closed ball
    B(center, rho); for ``rho <= 0`` the cells containing the closed ball B(center, -rho).
    ``cols[c, q]`` is the multi-index (over the first n - 1 axes) of column q of row c and
    ``k0[c, q] .. k1[c, q]`` the selected cells of the last axis (empty when k1 < k0);
    cells outside the workspace are included and counted apart (never clipped)."""

    cols: np.ndarray  # (C, Q, n - 1)
    k0: np.ndarray  # (C, Q)
    k1: np.ndarray  # (C, Q)
    counts: tuple[int, ...]

    def inside_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """k0, k1 clipped to the workspace, with empty ranges for columns outside it."""
        got = self.__dict__.get("_inside")
        if got is None:
            got = self._inside_ranges()
            self.__dict__["_inside"] = got  # a cache of a function of the frozen fields
        return got

    def _inside_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        cnt = np.array(self.counts)
        ok = np.all((self.cols >= 0) & (self.cols < cnt[:-1]), axis=-1)
        a0 = np.maximum(self.k0, 0)
        a1 = np.where(ok, np.minimum(self.k1, cnt[-1] - 1), a0 - 1)
        return a0, a1

    def selected(self) -> tuple[np.ndarray, np.ndarray]:
        """Every selected cell inside the workspace at once: ``(rows, cells)`` with the row
        of each cell (M,) and the cells (M, n), lexicographic within a row."""
        a0, a1 = self.inside_ranges()
        C, Q = a0.shape
        cnt = np.maximum(a1 - a0 + 1, 0).ravel()
        rq = np.repeat(np.arange(C * Q), cnt)
        first = np.repeat(np.cumsum(cnt) - cnt, cnt)
        k = np.repeat(a0.ravel(), cnt) + (np.arange(len(rq)) - first)
        cols = self.cols.reshape(C * Q, -1)[rq]
        return rq // max(Q, 1), np.concatenate([cols, k[:, None]], axis=1)

    def cells_per_row(self) -> list[list[list[int]]]:
        """:meth:`cells` of every row (one pass)."""
        rows, cells = self.selected()
        cuts = np.searchsorted(rows, np.arange(1, self.k0.shape[0]))
        return [c.tolist() for c in np.split(cells, cuts)]

    def totals(self) -> tuple[np.ndarray, np.ndarray]:
        """Per row: (number of selected cells inside the workspace, number outside)."""
        tot = np.maximum(self.k1 - self.k0 + 1, 0).sum(axis=1)
        a0, a1 = self.inside_ranges()
        ins = np.maximum(a1 - a0 + 1, 0).sum(axis=1)
        return ins, tot - ins

    def cells(self, row: int) -> list[list[int]]:
        """The selected cells of one row inside the workspace, in lexicographic order."""
        a0, a1 = self.inside_ranges()
        out = []
        for q in range(self.cols.shape[1]):
            for k in range(int(a0[row, q]), int(a1[row, q]) + 1):
                out.append([*map(int, self.cols[row, q]), k])
        return sorted(out)


def ball_cells(grid: Grid, centers: np.ndarray, rho: np.ndarray) -> BallCells:
    """The one transition rule of the engine for C centres (float, taken as the exact binary
    rationals they are) and radii ``rho`` (idem): cells meeting B(center, rho) when rho > 0,
    cells containing B(center, -rho) otherwise.  Float decisions are used only where a proven
    rounding bound separates them from the threshold; every other (row, column) is decided in
    exact rational arithmetic, so the result is the exact rule."""
    c, r, bad, lo, h, scale, R, base = _balls(grid, centers, rho)
    n = grid.dimension
    offs = np.array(list(itertools.product(range(R), repeat=n - 1)), dtype=np.int64)
    offs = offs.reshape(len(offs), n - 1)
    cols = base[:, None, :] + offs[None, :, :]  # (C, Q, n - 1)
    k0, k1, amb = _ranges(c, r, cols, lo, h, scale)
    for row, q in zip(*np.nonzero(amb), strict=True):
        k0[row, q], k1[row, q] = _exact_range(
            grid, c[row], r[row], cols[row, q], k0[row, q], k1[row, q]
        )
    k1[bad] = k0[bad] - 1
    return BallCells(cols, k0, k1, grid.counts)


def ball_totals(grid: Grid, centers: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Per centre, the number of cells the one rule selects, inside the workspace and out:
    ``sum(ball_cells(grid, centers, rho).totals())``, without listing the columns.

    Compiled (:func:`ball_box_counts` over a single own cell, whose total is the number of
    selected cells) when the kernels pay off; a row with any ambiguous float decision is
    recounted by :func:`ball_cells` (exact), so the count is the exact rule's either way."""
    c = np.atleast_2d(np.asarray(centers, dtype=float))
    one = np.zeros(c.shape, dtype=np.int64)
    got = ball_box_counts(grid, c, rho, [0] * c.shape[1], one, one, np.ones(c.shape[1]))
    if got is None:
        ins, out = ball_cells(grid, centers, rho).totals()
        return ins + out
    tot, redo = got[1], np.nonzero(got[2])[0]
    if len(redo):
        rho_b = np.broadcast_to(np.asarray(rho, dtype=float), (len(c),))
        ins, out = ball_cells(grid, c[redo], rho_b[redo]).totals()
        tot[redo] = ins + out
    return tot


def same_cells(grid: Grid, centers: np.ndarray, s_a: np.ndarray, s_b: np.ndarray) -> np.ndarray:
    """Per centre, whether the one rule selects the same cells for the radii s_a and s_b:
    ``ball_totals(grid, centers, s_a) == ball_totals(grid, centers, s_b)``, which for radii
    > 0 (the meeting rule, monotone in the radius) says the two sets are equal.

    Compiled when the kernels pay off (``symabs.rigorous.compiled.cells.same_cells``: one
    pass per row over the columns that can meet the larger ball, both radii decided per
    column with :func:`ball_cells`'s float decisions, stopped at the first column whose
    decided ranges differ); a row whose float decisions are not separated from their
    thresholds, or with a radius <= 0, or too far from the origin for the kernel, is
    decided by :func:`ball_totals` (exact).  So the answer is the exact one either way.

    Examples
    --------
    >>> from fractions import Fraction as F
    >>> g = Grid.from_dmax(((F(0), F(4)),), F(1))
    >>> same_cells(g, np.array([[2.25], [2.25]]), np.array([0.5, 0.2]), np.array([0.7, 0.3]))
    array([ True, False])
    """
    c = np.ascontiguousarray(np.atleast_2d(np.asarray(centers, dtype=float)))
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(s_a, dtype=float), (len(c),)))
    b = np.ascontiguousarray(np.broadcast_to(np.asarray(s_b, dtype=float), (len(c),)))
    got = _same_compiled(grid, c, a, b)
    if got is None:
        return ball_totals(grid, c, a) == ball_totals(grid, c, b)
    from ..rigorous.compiled.cells import SAME, UNSURE

    same = got == SAME
    redo = np.flatnonzero(got == UNSURE)
    if len(redo):
        same[redo] = ball_totals(grid, c[redo], a[redo]) == ball_totals(grid, c[redo], b[redo])
    return same


def _same_compiled(grid: Grid, c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """:func:`same_cells`'s compiled pass (SAME, DIFFER or UNSURE per row; rows with a
    non-finite value are UNSURE), in threads; None when the kernels do not pay off (about
    1 us per row on the numpy path)."""
    from ..rigorous.compiled.rk4 import pays_off, ranges_in_threads

    if len(c) < 2048 or not pays_off(len(c) * 1e-6):
        return None
    from ..rigorous.compiled.cells import UNSURE
    from ..rigorous.compiled.cells import same_cells as kernel

    out = np.empty(len(c), dtype=np.int8)
    lo, h = np.ascontiguousarray(grid.lo_float), np.ascontiguousarray(grid.h_float)
    finite = finite_rows(c) & np.isfinite(a) & np.isfinite(b)
    cc = np.where(finite[:, None], c, 0.0) if not finite.all() else c
    ranges_in_threads(kernel, 0, len(c), (cc, a, b, lo, h, out), 8192)
    out[~finite] = UNSURE  # ball_totals decides it (such a ball selects nothing)
    return out


def ball_box_counts(
    grid: Grid,
    centers: np.ndarray,
    rho: np.ndarray,
    own: Sequence[int],
    lo_c: np.ndarray,
    hi_c: np.ndarray,
    N: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per ball, :func:`box_counts` of the cells the one rule selects, without listing
    them: ``(inside, total, ambiguous)`` per row, for balls in the frame of ``grid`` whose
    cell ``own`` (per axis) is the own cell, offsets counted over the own cells
    ``lo_c .. hi_c`` of a grid of N cells per axis.  Compiled
    (``symabs.rigorous.compiled.cells.box_totals``, the float decisions of :func:`ball_cells`); the
    counts of an ``ambiguous`` row are not the rule's (count it with :func:`ball_cells`).
    None when the compiled kernels do not pay off."""
    from ..rigorous.compiled.rk4 import pays_off, ranges_in_threads

    c, r, bad, lo, h, scale, R, base = _balls(grid, centers, rho)
    size = len(c) * R ** (grid.dimension - 1)
    if size < 4096 or not pays_off(size * 4e-7):
        return None
    from ..rigorous.compiled.cells import box_totals

    C = len(c)
    ins, tot, amb = np.empty(C, np.int64), np.empty(C, np.int64), np.empty(C, dtype=bool)
    args = (
        c,
        r,
        np.ascontiguousarray(base),
        scale,
        lo,
        h,
        np.asarray(own, dtype=np.int64),
        np.ascontiguousarray(lo_c, dtype=np.int64),
        np.ascontiguousarray(hi_c, dtype=np.int64),
        np.asarray(N, dtype=np.int64),
        ins,
        tot,
        amb,
    )
    ranges_in_threads(box_totals, 0, C, args, 8192)
    ins[bad], tot[bad], amb[bad] = 0, 0, False
    return ins, tot, amb


def pattern_box_counts(
    grid: Grid,
    centers: np.ndarray,
    rho: np.ndarray,
    own: Sequence[int],
    lo_c: np.ndarray,
    hi_c: np.ndarray,
    N: np.ndarray,
    h: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`ball_box_counts` (``inside, total, ambiguous`` per row: the same counts where
    neither is ambiguous, from the same float decisions per column, and never more
    ambiguous rows, as a row of radius > 0 visits only the columns that can meet its ball)
    and :func:`symabs.model.cell_counts.never_blocking` (``cleared``: the ball meets the
    workspace of N cells of widths h from every own cell of the box, bit for bit) in one
    compiled pass per row (``symabs.rigorous.compiled.cells.pattern_counts``), in threads.
    A row too far from the grid's origin for exact decisions is ``ambiguous`` (listing its
    cells refuses it, as :func:`ball_box_counts` does).  None when the kernels do not pay
    off."""
    from ..rigorous.compiled.rk4 import pays_off, ranges_in_threads

    c = np.ascontiguousarray(np.atleast_2d(np.asarray(centers, dtype=float)))
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(rho, dtype=float), (len(c),)))
    n = grid.dimension
    hf = grid.h_float
    bad = ~(finite_rows(c) & np.isfinite(r))  # as in _balls: radius -1
    top = np.where(bad, 1.0, np.abs(r)).max(initial=0.0)
    R = ball_columns(top, hf) if len(c) else 1
    _column_budget(len(c), R, n, np.array([top]))
    size = len(c) * R ** (n - 1)
    if size < 4096 or not pays_off(size * 4e-7):
        return None
    from ..rigorous.compiled.cells import pattern_counts

    C = len(c)
    ins, tot = np.empty(C, np.int64), np.empty(C, np.int64)
    amb, clear = np.empty(C, dtype=bool), np.empty(C, dtype=bool)
    i64 = np.int64
    args = (
        c,
        r,
        np.ascontiguousarray(grid.lo_float),
        np.ascontiguousarray(hf),
        np.asarray(own, dtype=i64),
        np.ascontiguousarray(lo_c, dtype=i64),
        np.ascontiguousarray(hi_c, dtype=i64),
        np.asarray(N, dtype=i64),
        np.ascontiguousarray(h, dtype=float),
        FAR_CELLS,
        ins,
        tot,
        amb,
        clear,
    )
    ranges_in_threads(pattern_counts, 0, C, args, 8192)
    return ins, tot, amb, clear


def ball_columns(radius: float, h: np.ndarray) -> int:
    """The columns R per axis that a ball of radius ``radius`` can select on a grid of cell
    widths ``h`` (its span and a margin of 2 cells, :func:`pattern_box_counts`): R^(n-1)
    columns a ball, at most :data:`COLUMN_LIMIT` for the balls of one call."""
    n = len(h)
    return int(np.ceil(2 * (radius / np.asarray(h)[: n - 1] + 2).max())) + 1 if n > 1 else 1


#: The columns of the balls of one call of the rule's counts, at most (64 bytes each).
COLUMN_LIMIT = 50_000_000


def _column_budget(rows: int, R: int, n: int, r: np.ndarray) -> None:
    """Refuse (:class:`~symabs.core.errors.ResourceRefusal`) past :data:`COLUMN_LIMIT`
    columns of balls."""
    if rows * R ** (n - 1) > COLUMN_LIMIT:
        from ..core.errors import ResourceRefusal

        raise ResourceRefusal(
            f"{rows:,} balls of radius up to {np.abs(r).max():.3g} on this grid",
            rows * R ** (n - 1) * 64,
            COLUMN_LIMIT * 64,
        )


def _balls(grid: Grid, centers: np.ndarray, rho: np.ndarray):
    """:func:`ball_cells`'s inputs: centres c and radii r (a ball that is not proven, with a
    non-finite value, selects nothing: row ``bad``), the grid's float corners and widths,
    the per-row magnitude bound ``scale``, and the R^(n-1) columns from ``base`` per row
    that can be selected.  Refuses (:class:`~symabs.core.errors.ResourceRefusal`) past 5e7
    columns."""
    c = np.atleast_2d(np.asarray(centers, dtype=float)).copy()
    r = np.broadcast_to(np.asarray(rho, dtype=float), (len(c),)).copy()
    bad = ~(np.isfinite(c).all(axis=1) & np.isfinite(r))  # no proven ball: selects nothing
    c[bad], r[bad] = 0.0, -1.0
    n = grid.dimension
    lo, h = grid.lo_float, grid.h_float
    scale = np.abs(c).max(axis=1) + np.abs(lo).max() + np.abs(r) + h.max() + 1.0
    cells = ((np.abs(c) + np.abs(lo) + np.abs(r)[:, None]) / h).max(axis=1, initial=0.0)
    if len(c) and cells.max() >= FAR_CELLS:
        from ..core.errors import ResourceRefusal

        i = int(np.argmax(cells))
        raise ResourceRefusal(
            "",
            0,
            0,
            (
                f"refusing the one rule's cells for the ball B({c[i].tolist()}, {r[i]:.6g}): "
                f"it reaches {cells[i]:.3g} cells from the grid's origin, and the rule decides "
                f"its cells exactly only within {FAR_CELLS:.3g} cells (symabs.model.cells.ball_cells)"
            ),
        )
    # columns that can be selected, per axis: within FAR_CELLS, the float base column is
    # within 5/8 of a cell of the exact one, so the margin of 2 cells covers it
    span = np.abs(r)[:, None] / h + 2
    R = int(np.ceil(2 * span[:, : n - 1].max())) + 1 if n > 1 and len(c) else 1
    base = np.floor((c[:, : n - 1] - lo[: n - 1]) / h[: n - 1] - span[:, : n - 1]).astype(np.int64)
    _column_budget(len(c), R, n, r)
    return c, r, bad, lo, h, scale, R, base


def _ranges(c, r, cols, lo, h, scale):
    """:func:`_float_ranges`, compiled (``symabs.rigorous.compiled.cells.float_ranges``: the same
    operations element by element, so the same values) when the kernels are loaded or the
    batch is large; else numpy."""
    from ..rigorous.compiled.rk4 import pays_off

    if cols.size < 4096 or not pays_off(cols.size * 4e-7):  # numpy: about 0.4 us each
        return _float_ranges(c, r, cols, lo, h, scale)
    from ..rigorous.compiled.cells import float_ranges

    C, Q = cols.shape[:2]
    k0, k1 = np.empty((C, Q), dtype=np.int64), np.empty((C, Q), dtype=np.int64)
    amb = np.empty((C, Q), dtype=bool)
    float_ranges(
        np.ascontiguousarray(c),
        np.ascontiguousarray(r),
        np.ascontiguousarray(cols),
        np.ascontiguousarray(lo),
        np.ascontiguousarray(h),
        np.ascontiguousarray(scale),
        k0,
        k1,
        amb,
    )
    return k0, k1, amb


def _float_ranges(c, r, cols, lo, h, scale):
    """Float ranges of the last axis per column, and the (row, column) pairs whose float
    decision is not separated from its threshold by a proven rounding bound (ambiguous).

    All magnitudes are at most ``scale`` = S; a float grid coordinate lo + k h is within
    8 u S of the exact one (u = 2^-53), a squared distance within 64 n u S^2 (``tau``)."""
    n = c.shape[1]
    meet = r > 0
    s = np.abs(r)
    S = scale[:, None]
    a = lo[: n - 1] + cols * h[: n - 1]  # (C, Q, n - 1) column lower corners
    cc = c[:, None, : n - 1]
    e = np.maximum(np.maximum(a - cc, cc - (a + h[: n - 1])), 0.0)
    rem = (s * s)[:, None] - np.sum(e * e, axis=-1)
    tau = 64 * n * _U * S * S
    w = np.sqrt(np.maximum(rem, 0.0))
    err_w = tau / np.sqrt(np.maximum(rem, tau)) + 2 * _U * w
    cn, lo_n, h_n = c[:, None, -1], lo[-1], h[-1]
    # meeting B(c, s): cells k with lo + k h <= c + w and lo + (k + 1) h >= c - w
    u1, u0 = (cn + w - lo_n) / h_n, (cn - w - lo_n) / h_n
    err_u = (err_w + 16 * _U * S) / h_n + 4 * _U * (np.abs(u0) + np.abs(u1) + 1)
    km0, km1 = (np.ceil(u0) - 1).astype(np.int64), np.floor(u1).astype(np.int64)
    km1 = np.where(rem >= 0, km1, km0 - 1)
    amb_m = (np.abs(rem) <= tau) | ((rem > tau) & (_near(u0, err_u) | _near(u1, err_u)))
    # containing B(c, s): every axis a_j <= c_j - s and c_j + s <= a_j + h_j
    sb = s[:, None, None]
    ok = np.all((a <= cc - sb) & (cc + sb <= a + h[: n - 1]), axis=-1)
    tol = 16 * _U * S[..., None]
    amb_c = np.any((np.abs(a - (cc - sb)) <= tol) | (np.abs(cc + sb - a - h[: n - 1]) <= tol), -1)
    v0, v1 = (cn + s[:, None] - lo_n) / h_n, (cn - s[:, None] - lo_n) / h_n
    err_v = 16 * _U * S / h_n + 4 * _U * (np.abs(v0) + np.abs(v1) + 1)
    kc0, kc1 = (np.ceil(v0) - 1).astype(np.int64), np.floor(v1).astype(np.int64)
    kc1 = np.where(ok, kc1, kc0 - 1)
    amb_c = amb_c | _near(v0, err_v) | _near(v1, err_v)
    m = meet[:, None]
    return np.where(m, km0, kc0), np.where(m, km1, kc1), np.where(m, amb_m, amb_c)


def _near(u: np.ndarray, err: np.ndarray) -> np.ndarray:
    return np.abs(u - np.round(u)) <= err


def _exact_range(grid, c, r, col, k0f, k1f):
    """The exact last-axis range of one column (Fractions); empty ranges are (k0, k0 - 1)."""
    cq = [Fraction(float(x)) for x in c]
    rq = Fraction(float(r))
    n = grid.dimension
    lo, h = grid.lo, grid.h
    empty = (int(k0f), int(k0f) - 1)
    if rq > 0:
        d2 = Fraction(0)
        for j in range(n - 1):
            a = lo[j] + int(col[j]) * h[j]
            e = a - cq[j] if cq[j] < a else (cq[j] - a - h[j] if cq[j] > a + h[j] else 0)
            d2 += e * e
        rem = rq * rq - d2
        if rem < 0:
            return empty

        def meets(k: int) -> bool:
            a = lo[-1] + k * h[-1]
            e = a - cq[-1] if cq[-1] < a else (cq[-1] - a - h[-1] if cq[-1] > a + h[-1] else 0)
            return e * e <= rem

        mid = math.floor((cq[-1] - lo[-1]) / h[-1])  # meets: its last-axis distance is 0
        w = _sqrt_near(rem, h[-1])  # within h / 4 of sqrt(rem): start next to the ends
        a1 = max(mid, math.floor((cq[-1] + w - lo[-1]) / h[-1]))
        a0 = min(mid, math.ceil((cq[-1] - w - lo[-1]) / h[-1]) - 1)
        while not meets(a1):
            a1 -= 1
        while meets(a1 + 1):
            a1 += 1
        while not meets(a0):
            a0 += 1
        while meets(a0 - 1):
            a0 -= 1
        return a0, a1
    s = -rq
    for j in range(n - 1):
        a = lo[j] + int(col[j]) * h[j]
        if not (a <= cq[j] - s and cq[j] + s <= a + h[j]):
            return empty
    k0 = math.ceil((cq[-1] + s - lo[-1]) / h[-1] - 1)
    k1 = math.floor((cq[-1] - s - lo[-1]) / h[-1])
    return (k0, k1) if k1 >= k0 else empty


def _sqrt_near(q: Fraction, h: Fraction) -> Fraction:
    """A rational within h / 4 of sqrt(q), q >= 0 (integer square root at 2^-B, 2^-B <=
    h / 8): the exact range's ends are then found a step or two from where it starts."""
    B = max(0, 3 - (h.numerator.bit_length() - h.denominator.bit_length() - 1))
    return Fraction(math.isqrt((q.numerator << (2 * B)) // q.denominator), 1 << B)


# -- the rule in the own cell's frame (translation-invariant agents) ---------------------
def middle_cell(local: Grid) -> np.ndarray:
    """The own cell's index per axis in a grid of :func:`local_grid`: its middle cell."""
    return np.array([(c - 1) // 2 for c in local.counts], dtype=np.int64)


def local_grid(grid: Grid, delta: np.ndarray, rho: np.ndarray, r_lower: Fraction) -> Grid:
    """A grid with the cell sides of ``grid``, an odd number of cells per axis and the own
    cell in the middle (:func:`middle_cell`), centred at 0, holding every ball
    B(delta, |rho|) (and B(delta, r_lower)) with two cells to spare."""
    h = grid.h
    d = np.abs(np.asarray(delta, dtype=float)).reshape(-1, len(h))
    ext = [float(np.where(np.isfinite(col), col, 0.0).max(initial=0.0)) for col in d.T]
    rho_f = np.abs(np.asarray(rho, dtype=float))
    rad = max(float(r_lower), float(np.max(rho_f[np.isfinite(rho_f)], initial=0.0)))
    K = [int(math.ceil((float(e) + rad) / float(hj))) + 2 for e, hj in zip(ext, h, strict=True)]
    return Grid(
        tuple(-hj / 2 - k * hj for hj, k in zip(h, K, strict=True)),
        tuple(hj / 2 + k * hj for hj, k in zip(h, K, strict=True)),
        tuple(2 * k + 1 for k in K),
    )


def local_ball_cells(
    grid: Grid, delta: np.ndarray, rho: np.ndarray, r_lower: Fraction = Fraction(0)
) -> BallCells:
    """:func:`ball_cells` for endpoint offsets ``delta`` (P, n) of chi_i(dt) from the own
    cell's centre x_{l_i,G} and radii ``rho``, as offsets from the own cell: the centre
    x_G + delta is exact in a grid whose own cell's centre is 0, so the rule is exactly
    invariant under the lattice shifts of the own cell (no rounding of x_G + delta)."""
    local = local_grid(grid, delta, rho, r_lower)
    bc = ball_cells(local, delta, rho)
    shift = middle_cell(local)
    return BallCells(bc.cols - shift[:-1], bc.k0 - shift[-1], bc.k1 - shift[-1], bc.counts)


def finite_rows(x: np.ndarray) -> np.ndarray:
    """``np.isfinite(x).all(axis=1)`` for x (C, n), column by column (numpy's reduction over
    a short last axis took 30 times as long).

    Examples
    --------
    >>> finite_rows(np.array([[0.0, 1.0], [np.nan, 2.0], [3.0, np.inf]])).tolist()
    [True, False, False]
    """
    x = np.asarray(x)
    ok = np.ones(len(x), dtype=bool)
    for j in range(x.shape[1]):
        ok &= np.isfinite(x[:, j])
    return ok


# -- compact successor offsets and counts over own-cell boxes (offset pattern tables) -------
def _small_int(x: np.ndarray) -> np.ndarray:
    """``x`` in the narrowest signed integer type that holds it exactly."""
    for t in (np.int8, np.int16, np.int32):
        info = np.iinfo(t)
        if x.size == 0 or (x.min() >= info.min and x.max() <= info.max):
            return x.astype(t)
    return x.astype(np.int64)


@dataclass(frozen=True)
class CompactCells:
    """A :class:`BallCells` whose columns are ``base + offs`` (as :func:`ball_cells` makes
    them) stored as the base column per row and narrow integers: the same cells, a few
    bytes per row and column.  :meth:`rows` gives the :class:`BallCells` back, exactly."""

    base: np.ndarray  # (C, n - 1)
    offs: np.ndarray  # (Q, n - 1)
    k0: np.ndarray  # (C, Q)
    k1: np.ndarray  # (C, Q)
    counts: tuple[int, ...]

    @staticmethod
    def of(bc: BallCells) -> CompactCells | BallCells:
        """The compact form of ``bc``, or ``bc`` itself when its columns are not a shifted
        common pattern."""
        if bc.cols.shape[0] == 0:
            return bc
        offs = bc.cols[0] - bc.cols[0, :1]
        base = bc.cols[:, 0]
        if not np.array_equal(bc.cols, base[:, None, :] + offs[None]):
            return bc
        return CompactCells(_small_int(base), offs, _small_int(bc.k0), _small_int(bc.k1), bc.counts)

    @staticmethod
    def concat(parts: list[CompactCells | BallCells]) -> CompactCells | BallCells | None:
        """The rows of ``parts`` in order, compact when every part is compact with the same
        column pattern (None when they cannot be joined so)."""
        compact = [p for p in parts if isinstance(p, CompactCells)]
        if not parts or len(compact) != len(parts):
            return None
        first = compact[0]
        if any(
            p.offs.shape != first.offs.shape or not np.array_equal(p.offs, first.offs)
            for p in compact
        ):
            return None

        def cat(name: str) -> np.ndarray:
            xs = [getattr(p, name) for p in parts]
            return np.concatenate(xs).astype(np.result_type(*xs), copy=False)

        return CompactCells(cat("base"), first.offs, cat("k0"), cat("k1"), first.counts)

    @property
    def nbytes(self) -> int:
        return sum(x.nbytes for x in (self.base, self.offs, self.k0, self.k1))

    def rows(self, k: np.ndarray | None = None) -> BallCells:
        """The :class:`BallCells` of rows ``k`` (all rows when None), int64."""
        sel = slice(None) if k is None else np.asarray(k)
        base = self.base[sel].astype(np.int64)
        cols = base[:, None, :] + self.offs[None]
        return BallCells(
            cols, self.k0[sel].astype(np.int64), self.k1[sel].astype(np.int64), self.counts
        )
