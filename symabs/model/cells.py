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

The grid is :mod:`symabs.model.grid`, the one rule's cells :mod:`symabs.model.ball_cells`, the
counts over own-cell boxes :mod:`symabs.model.cell_counts`; this module gathers their public
names (``from symabs.model.cells import Grid, ball_cells`` keeps working).
"""

from __future__ import annotations

from .ball_cells import FAR_CELLS, BallCells, CompactCells, ball_box_counts, ball_cells, ball_totals
from .cell_counts import EmptyPosts, beyond, box_counts, empty_posts, never_blocking
from .grid import MAX_CELLS, Grid

__all__ = [
    "Grid",
    "BallCells",
    "CompactCells",
    "ball_box_counts",
    "ball_cells",
    "ball_totals",
    "EmptyPosts",
    "beyond",
    "empty_posts",
    "box_counts",
    "never_blocking",
    "MAX_CELLS",
    "FAR_CELLS",
]
