"""The grid: uniform hyper-rectangular cell decompositions (Definition 3.1, dmax:dfn, reference:points).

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

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..core.errors import HypothesisViolation, SpecError

__all__ = ["Grid", "MAX_CELLS"]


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
    from ..spec.model import approx, budget_refusal

    shape = " x ".join(approx(c) for c in counts)
    raise budget_refusal(
        "design.dmax",
        approx(dmax) if dmax >= 1 else f"{float(dmax):.6g}",
        f"the grid of (dmax:dfn) over system.workspace ({shape} cells)",
        total,
        MAX_CELLS,
        "cells",
        hint="choose a larger d_max or a smaller workspace",
    )


def _frozen(values: list[float]) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Grid:
    """A uniform grid over the workspace box."""

    lo: tuple[Fraction, ...]
    hi: tuple[Fraction, ...]
    counts: tuple[int, ...]

    @staticmethod
    def from_dmax(workspace: Sequence[tuple[Fraction, Fraction]], dmax: Fraction) -> Grid:
        """The coarsest uniform grid whose cells have diameter <= dmax (dmax:dfn).

        Refused with a :class:`~symabs.core.errors.ResourceRefusal` naming ``design.dmax`` (the
        estimate and the limit in the message) when it would have more than
        :data:`MAX_CELLS` cells: cell indices and their products must stay far inside int64.
        """
        n = len(workspace)
        if not dmax > 0:
            raise HypothesisViolation(
                f"design.dmax: (dmax:dfn) requires d_max > 0; got dmax={dmax}",
                label="dmax:dfn",
                field="design.dmax",
            )
        counts = tuple(_min_count(hi - lo, Fraction(dmax), n) for lo, hi in workspace)
        _check_size(counts, Fraction(dmax))
        return Grid(tuple(lo for lo, _ in workspace), tuple(hi for _, hi in workspace), counts)

    @property
    def dimension(self) -> int:
        return len(self.counts)

    @functools.cached_property
    def h(self) -> tuple[Fraction, ...]:
        """The cell widths, exactly (computed once: the grid is immutable)."""
        return tuple((b - a) / c for a, b, c in zip(self.lo, self.hi, self.counts, strict=True))

    @functools.cached_property
    def lo_float(self) -> np.ndarray:
        """The lower corner in floats (read-only, computed once)."""
        return _frozen([float(a) for a in self.lo])

    @functools.cached_property
    def h_float(self) -> np.ndarray:
        """The cell widths in floats (read-only, computed once)."""
        return _frozen([float(x) for x in self.h])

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
                f"cell {list(idx)} needs {self.dimension} indices (dimension mismatch)",
            )
        for k, c in zip(idx, self.counts, strict=True):
            if not 0 <= k < c:
                raise SpecError(
                    "cells",
                    list(idx),
                    f"cell {list(idx)} is outside the grid of {list(self.counts)} cells",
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
        return self.lo_float + (np.asarray(idx, dtype=float) + 0.5) * self.h_float

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """Multi-index of the cell containing each point (points on a face go up)."""
        k = np.floor((np.asarray(x, dtype=float) - self.lo_float) / self.h_float).astype(np.int64)
        return np.minimum(np.maximum(k, 0), np.array(self.counts) - 1)

    def ravel(self, idx: np.ndarray | Sequence[int]) -> np.ndarray:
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
        from ..core.exact import fraction_str

        return {
            "lo": [fraction_str(x) for x in self.lo],
            "hi": [fraction_str(x) for x in self.hi],
            "counts": list(self.counts),
            "h": [fraction_str(x) for x in self.h],
        }


def _product(ranges: list[range]):
    return itertools.product(*ranges)
