"""The engine's one Post rule (Definition 3.15 individual:ts, (planning:condition)).

The engine knows chi_i(dt) only as a float centre ``c`` with a *proven* error bound ``eps``;
the rule reports the cells of :func:`symabs.model.cells.ball_cells` with radius
``rho = r_i - eps`` rounded down (Remark 3.16 remark:post:nonempty for rho <= 0: the cells
containing B(c, -rho), each of which contains chi_i(dt)).  :class:`PostRule` is that rule,
in the workspace grid and in the own cell's frame (the *relative cells* of a
translation-invariant agent), with the *decided* test of the tiered integration
(:class:`symabs.engine.offset_integrator.OffsetIntegrator`): a pattern whose successor set is the
same for every radius in [r_i - eps - 2 T, r_i + eps], T a bound of the tight tier's margin.

Examples
--------
>>> from fractions import Fraction
>>> from symabs.model.cells import Grid
>>> g = Grid.from_dmax(((Fraction(-10), Fraction(10)),) * 2, Fraction(9, 14))
>>> rule = PostRule(g, Fraction(1, 2))
>>> float(rule.radius([0.0])[0]) < 0.5
True
>>> rc = rule.relative_cells(np.zeros((1, 2)), np.zeros(1))
>>> rule.at_cells(rc, np.array([[20, 20]])).cells_per_row()[0][:2]
[[19, 19], [19, 20]]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, cast

import numpy as np

from ..model.ball_cells import (
    finite_rows,
    local_ball_cells,
    local_grid,
    middle_cell,
    pattern_box_counts,
    same_cells,
)
from ..model.cells import BallCells, Grid, ball_box_counts, ball_cells

__all__ = ["PostRule"]


@dataclass(frozen=True)
class PostRule:
    """The one rule with radius ``r_i - eps`` (rounded down) on ``grid``.

    Parameters
    ----------
    grid : the workspace grid (Definition 3.1, dmax:dfn).
    r_lower : the exact lower bound of r_i (Definition 3.15 individual:ts).
    r_upper : an exact upper bound of r_i (None: ``r_lower`` is r_i exactly); only
        :meth:`far` reads it, to prove a configuration *blocking*.
    """

    grid: Grid
    r_lower: Fraction
    r_upper: Fraction | None = None

    def far(self, eps: np.ndarray) -> np.ndarray:
        """r_i + eps rounded up: a configuration whose centre is farther than this from the
        workspace blocks (no cell of W meets B(chi_i(dt), r_i) for any chi_i within eps,
        :func:`symabs.model.cell_counts.empty_posts`); non-finite for a non-finite eps."""
        top = self.r_lower if self.r_upper is None else self.r_upper
        return np.nextafter(_float_up(top) + np.asarray(eps, dtype=float), np.inf)

    def radius(self, eps: np.ndarray) -> np.ndarray:
        """rho = r_i - eps rounded down (the exact binary value is the rule's radius)."""
        r = float(self.r_lower)
        r = r if Fraction(r) <= self.r_lower else math.nextafter(r, -math.inf)
        return np.nextafter(r - np.asarray(eps, dtype=float), -np.inf)

    def cells(self, centers: np.ndarray, eps: np.ndarray) -> BallCells:
        """The rule in the workspace grid: centres (C, n) with margins eps (C,)."""
        return ball_cells(self.grid, np.asarray(centers, dtype=float), self.radius(eps))

    def relative_cells(self, delta: np.ndarray, eps: np.ndarray) -> BallCells:
        """The one rule in the own cell's frame (translation-invariant agents): for endpoint
        offsets ``delta`` (P, n) of chi_i(dt) from x_{l_i,G} (floats, exact binary values) and
        margins eps, the selected cells as offsets from the own cell.  The centre x_G + delta
        is exact (x_G = 0 in a local grid whose cell 0 is the own cell), so the rule is
        exactly invariant under the lattice shifts of the own cell."""
        return self.local_cells(delta, self.radius(eps))

    def local_cells(self, delta: np.ndarray, rho: np.ndarray) -> BallCells:
        """:func:`ball_cells` with radii rho around offsets delta, in the own cell's frame
        (:func:`symabs.model.ball_cells.local_ball_cells`)."""
        return local_ball_cells(self.grid, delta, rho, self.r_lower)

    def at_cells(self, rc: BallCells, own: np.ndarray) -> BallCells:
        """Relative cells ``rc`` (one row per own cell) moved to the own cells (C, n) of the
        workspace grid (cells outside it are then dropped by :meth:`BallCells.totals`)."""
        return BallCells(
            rc.cols + own[:, None, :-1], rc.k0 + own[:, -1:], rc.k1 + own[:, -1:], self.grid.counts
        )

    @staticmethod
    def middle(local: Grid) -> np.ndarray:
        """The own cell's index per axis in a grid of :meth:`local_grid`: its middle cell."""
        return middle_cell(local)

    def local_grid(self, delta: np.ndarray, rho: np.ndarray) -> Grid:
        """:func:`symabs.model.ball_cells.local_grid`: every ball B(delta, |rho|) and
        B(delta, r_lower) with two cells to spare, the own cell in the middle."""
        return local_grid(self.grid, delta, rho, self.r_lower)

    def box_counts(
        self, delta: np.ndarray, rho: np.ndarray, lo_c: np.ndarray, hi_c: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """:func:`symabs.model.cells.ball_box_counts` of balls B(delta, rho) in the own
        cell's frame over the own-cell boxes ``lo_c .. hi_c`` (None without the kernels)."""
        local = self.local_grid(delta, rho)
        N = np.array(self.grid.counts, dtype=np.int64)
        own = cast("Sequence[int]", self.middle(local))
        return ball_box_counts(local, delta, rho, own, lo_c, hi_c, N)

    def pattern_counts(
        self, delta: np.ndarray, rho: np.ndarray, lo_c: np.ndarray, hi_c: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """:meth:`box_counts` and, per row, whether the ball meets the workspace from every
        own cell of its box (:func:`symabs.model.cells.never_blocking`), in one compiled
        pass (:func:`symabs.model.ball_cells.pattern_box_counts`; None without the
        kernels)."""
        local = self.local_grid(delta, rho)
        N = np.array(self.grid.counts, dtype=np.int64)
        own = cast("Sequence[int]", self.middle(local))
        return pattern_box_counts(local, delta, rho, own, lo_c, hi_c, N, self.grid.h_float)

    def decided(self, delta: np.ndarray, eps: np.ndarray, tight: Any) -> np.ndarray:
        """Patterns whose successor set is the same for every radius in
        [r - eps - 2 T, r + eps], T = ``tight`` (a float or one per pattern: a bound of the
        margin a tight integration of the pattern gives, :meth:`symabs.engine.
        offset_integrator.OffsetIntegrator.tight_margin`).  The sets are nested (the one rule
        is monotone in the radius for radii > 0), so equal counts mean equal sets.  Such a
        pattern's set at ``r - eps`` is exactly the set of cells meeting B(chi_i(dt), r_i)
        (the window holds [r - eps, r + eps]: B(c, r - eps) lies in B(chi, r), which lies in
        B(c, r + eps)), and it is the set a tight pair (c_t, eps_t <= T) selects, since
        |c - c_t| <= eps + eps_t puts B(c, r - eps - 2 T) inside B(c_t, r - eps_t), which
        lies in B(c, r + eps) (docs/integration-margin.md, "The decided window"; both ends
        are rounded outward, ``lo`` from the rule's own radius at eps, less 4 ulps of r for
        the rounding of the tight pair's radius, so the first claim holds for every
        T >= 0).  A
        non-finite margin or offset is never decided, nor a pattern with
        ``r - eps - 2 T <= 0``; their balls are not looked at (a huge finite margin used to
        build a local grid of its size here, and be refused).  The two sets are compared by
        :func:`symabs.model.ball_cells.same_cells` (one compiled pass per pattern, exact where
        floats cannot tell); ``tests/test_decided.py`` keeps the former two counts of
        :func:`symabs.model.cells.ball_totals` as its oracle."""
        eps = np.asarray(eps, dtype=float)
        T = _tight(tight, eps.shape)
        ok = np.isfinite(eps) & finite_rows(delta) & np.isfinite(T) & (T >= 0)
        e, T = np.where(ok, eps, 0.0), np.where(ok, T, 0.0)
        r_up = _float_up(self.r_lower)
        # lo <= the rule's radius at eps, and <= r_i - eps - 2 T less 4 ulps of r_i (the
        # rounding of a tight pair's own radius, radius(eps_t) >= r_i - eps_t - 3 ulp)
        lo = np.nextafter(self.radius(e) - 2 * T - 4 * np.spacing(r_up), -np.inf)
        hi = np.nextafter(r_up + e, np.inf)  # >= r_i + eps exactly
        ok &= lo > 0
        rows = np.flatnonzero(ok)
        if len(rows):
            d = delta[rows]
            ok[rows] = same_cells(self.local_grid(d, hi[rows]), d, lo[rows], hi[rows])
        return ok


def _float_up(q: Fraction) -> float:
    """The least float >= q."""
    r = float(q)
    return r if Fraction(r) >= q else math.nextafter(r, math.inf)


def _tight(tight: Any, shape: tuple[int, ...]) -> np.ndarray:
    """:meth:`PostRule.decided`'s ``tight`` as floats of ``shape``: a real number or one per
    pattern (not a string, None or another shape: those are refused, never read as
    "undecided")."""
    a = np.asarray(tight)
    if a.dtype.kind not in "fiu" or a.shape not in ((), shape):
        raise ValueError(
            "decided: tight must be a real number or one per pattern (shape "
            f"{shape}); got {tight!r}"
        )
    return np.broadcast_to(a.astype(float), shape)
