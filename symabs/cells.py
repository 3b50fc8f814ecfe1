"""Uniform hyper-rectangular cell decompositions (Definition 3.1, dmax:dfn, reference:points).

Cells are integer multi-indices ``[k_1, ..., k_n]`` counted from the lower
corner of the workspace; cell k covers ``[lo_j + k_j h_j, lo_j + (k_j+1) h_j]``.
The side count per axis is the least ``c_j`` with ``h_j = w_j / c_j <=
dmax/sqrt(n)`` (exact integer arithmetic), so the diameter ``sqrt(sum h_j^2)``
of every cell is at most d_max (dmax:dfn), and the reference points are the
centres, which satisfy (reference:points): ``|x_G - x| <= d_max/2``.

Examples
--------
Section 6: the workspace [-10, 10]^2 with d_max = 9/14 gives a 44 x 44 grid.

>>> from fractions import Fraction as F
>>> g = Grid.from_dmax(((F(-10), F(10)), (F(-10), F(10))), F(9, 14))
>>> g.counts, g.diameter_sq() <= F(9, 14) ** 2
((44, 44), True)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .errors import HypothesisViolation, SpecError

__all__ = ["Grid", "BallCells", "ball_cells", "MAX_CELLS"]



def _min_count(width: Fraction, dmax: Fraction, n: int) -> int:
    # least c with (w/c)^2 * n <= dmax^2  <=>  c^2 >= w^2 n / dmax^2
    q = width * width * n / (dmax * dmax)
    c = math.isqrt(q.numerator // q.denominator)
    while Fraction(c * c) < q:
        c += 1
    return max(c, 1)


#: The most cells a grid may have (docs/spec.md "Limits and budgets").
MAX_CELLS = 10**12


def _check_size(counts: Sequence[int], dmax: Fraction) -> None:
    """Refuse a grid of more than MAX_CELLS cells before anything is allocated."""
    total = math.prod(counts)
    if total <= MAX_CELLS:
        return
    from .spec import approx, budget_refusal

    shape = " x ".join(approx(c) for c in counts)
    raise budget_refusal(
        "design.dmax", approx(dmax) if dmax >= 1 else f"{float(dmax):.6g}",
        f"the grid of (dmax:dfn) over system.workspace ({shape} cells)", total, MAX_CELLS,
        "cells", hint="choose a larger d_max or a smaller workspace",
    )


@dataclass(frozen=True)
class Grid:
    """A uniform grid over the workspace box."""

    lo: tuple[Fraction, ...]
    hi: tuple[Fraction, ...]
    counts: tuple[int, ...]

    @staticmethod
    def from_dmax(workspace: Sequence[tuple[Fraction, Fraction]], dmax: Fraction) -> Grid:
        """The coarsest uniform grid whose cells have diameter <= dmax (dmax:dfn).

        Refused with a :class:`~symabs.errors.ResourceRefusal` naming ``design.dmax`` (the
        estimate and the limit in the message) when it would have more than
        :data:`MAX_CELLS` cells: cell indices and their products must stay far inside int64.
        """
        n = len(workspace)
        if not dmax > 0:
            raise HypothesisViolation(
                f"design.dmax: (dmax:dfn) requires d_max > 0; got dmax={dmax}", label="dmax:dfn",
                field="design.dmax",
            )  # fmt: skip
        counts = tuple(_min_count(hi - lo, Fraction(dmax), n) for lo, hi in workspace)
        _check_size(counts, Fraction(dmax))
        return Grid(tuple(lo for lo, _ in workspace), tuple(hi for _, hi in workspace), counts)

    @property
    def dimension(self) -> int:
        return len(self.counts)

    @property
    def h(self) -> tuple[Fraction, ...]:
        return tuple((b - a) / c for a, b, c in zip(self.lo, self.hi, self.counts, strict=True))

    @property
    def n_cells(self) -> int:
        return math.prod(self.counts)

    def diameter_sq(self) -> Fraction:
        """The squared diameter of every cell, exactly."""
        return sum((x * x for x in self.h), Fraction(0))

    def check_index(self, idx: Sequence[int]) -> None:
        if len(idx) != self.dimension:
            raise SpecError(
                "cells",
                list(idx),
                f"cell {list(idx)} needs {self.dimension} indices (dimension mismatch)"
            )
        for k, c in zip(idx, self.counts, strict=True):
            if not 0 <= k < c:
                raise SpecError(
                    "cells",
                    list(idx),
                    f"cell {list(idx)} is outside the grid of {list(self.counts)} cells"
                )

    def center(self, idx: Sequence[int]) -> tuple[Fraction, ...]:
        """The reference point x_{l,G} (the centre) of a cell, exactly."""
        return tuple(
            a + (k + Fraction(1, 2)) * h for a, k, h in zip(self.lo, idx, self.h, strict=True)
        )

    def box(self, idx: Sequence[int]) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        lo = tuple(a + k * h for a, k, h in zip(self.lo, idx, self.h, strict=True))
        return lo, tuple(x + h for x, h in zip(lo, self.h, strict=True))

    def centers(self, idx: np.ndarray) -> np.ndarray:
        """Float centres of an array of multi-indices (..., n)."""
        lo = np.array([float(a) for a in self.lo])
        h = np.array([float(x) for x in self.h])
        return lo + (np.asarray(idx, dtype=float) + 0.5) * h

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """Multi-index of the cell containing each point (points on a face go up)."""
        lo = np.array([float(a) for a in self.lo])
        h = np.array([float(v) for v in self.h])
        k = np.floor((np.asarray(x, dtype=float) - lo) / h).astype(np.int64)
        return np.minimum(np.maximum(k, 0), np.array(self.counts) - 1)

    def ravel(self, idx: np.ndarray) -> np.ndarray:
        return np.ravel_multi_index(tuple(np.moveaxis(np.asarray(idx), -1, 0)), self.counts)

    def unravel(self, flat: np.ndarray) -> np.ndarray:
        return np.stack(np.unravel_index(np.asarray(flat), self.counts), axis=-1)

    def ball_meets_box(
        self, center: Sequence[Fraction], radius: Fraction, idx: Sequence[int]
    ) -> bool:
        """Exact test: does the closed ball B(center, radius) meet the closed cell idx?"""
        lo, hi = self.box(idx)
        d2 = Fraction(0)
        for c, a, b in zip(center, lo, hi, strict=True):
            e = a - c if c < a else (c - b if c > b else Fraction(0))
            d2 += e * e
        return d2 <= radius * radius

    def cells_meeting_ball(
        self, center: Sequence[Fraction], radius: Fraction
    ) -> tuple[list[list[int]], int]:
        """All cells meeting B(center, radius), exactly; returns (inside, n_dropped) where
        cells outside the workspace are dropped and counted, never clipped."""
        ranges = []
        for c, a, h in zip(center, self.lo, self.h, strict=True):
            k0 = math.floor((c - radius - a) / h)
            k1 = math.floor((c + radius - a) / h)
            ranges.append(range(k0, k1 + 1))
        inside, dropped = [], 0
        for idx in _product(ranges):
            inside_grid = all(0 <= k < c for k, c in zip(idx, self.counts, strict=True))
            if self.ball_meets_box(center, radius, idx):
                if inside_grid:
                    inside.append(list(idx))
                else:
                    dropped += 1
        return inside, dropped

    def to_json(self) -> dict[str, object]:
        from .exact import fraction_str

        return {
            "lo": [fraction_str(x) for x in self.lo],
            "hi": [fraction_str(x) for x in self.hi],
            "counts": list(self.counts),
            "h": [fraction_str(x) for x in self.h],
        }


def _product(ranges: list[range]):  # noqa: ANN202
    import itertools

    return itertools.product(*ranges)


# -- the one Post rule, vectorised (planning:condition) ------------------------------------
_U = 2.0**-53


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
        cnt = np.array(self.counts)
        ok = np.all((self.cols >= 0) & (self.cols < cnt[:-1]), axis=-1)
        a0 = np.maximum(self.k0, 0)
        a1 = np.where(ok, np.minimum(self.k1, cnt[-1] - 1), a0 - 1)
        return a0, a1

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
    c = np.atleast_2d(np.asarray(centers, dtype=float)).copy()
    r = np.broadcast_to(np.asarray(rho, dtype=float), (len(c),)).copy()
    bad = ~(np.isfinite(c).all(axis=1) & np.isfinite(r))  # no proven ball: selects nothing
    c[bad], r[bad] = 0.0, -1.0
    n = grid.dimension
    lo = np.array([float(a) for a in grid.lo])
    h = np.array([float(x) for x in grid.h])
    scale = np.abs(c).max(axis=1) + np.abs(lo).max() + np.abs(r) + h.max() + 1.0
    span = np.abs(r)[:, None] / h + 2  # columns that can be selected, per axis
    R = int(np.ceil(2 * span[:, : n - 1].max())) + 1 if n > 1 and len(c) else 1
    base = np.floor((c[:, : n - 1] - lo[: n - 1]) / h[: n - 1] - span[:, : n - 1]).astype(np.int64)
    if len(c) * R ** (n - 1) > 50_000_000:
        from .errors import ResourceRefusal

        raise ResourceRefusal(f"{len(c):,} balls of radius up to {np.abs(r).max():.3g} on this grid",
                              len(c) * R ** (n - 1) * 64, 50_000_000 * 64)  # fmt: skip
    offs = np.array(list(itertools.product(range(R), repeat=n - 1)), dtype=np.int64)
    offs = offs.reshape(len(offs), n - 1)
    cols = base[:, None, :] + offs[None, :, :]  # (C, Q, n - 1)
    k0, k1, amb = _float_ranges(c, r, cols, lo, h, scale)
    for row, q in zip(*np.nonzero(amb), strict=True):
        k0[row, q], k1[row, q] = _exact_range(grid, c[row], r[row], cols[row, q], k0[row, q],
                                              k1[row, q])  # fmt: skip
    k1[bad] = k0[bad] - 1
    return BallCells(cols, k0, k1, grid.counts)


def _float_ranges(c, r, cols, lo, h, scale):  # noqa: ANN001, ANN202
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


def _exact_range(grid, c, r, col, k0f, k1f):  # noqa: ANN001, ANN202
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

        a0 = a1 = math.floor((cq[-1] - lo[-1]) / h[-1])  # meets: its last-axis distance is 0
        while meets(a1 + 1):
            a1 += 1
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
