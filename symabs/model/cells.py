"""Uniform hyper-rectangular cell decompositions (Definition 3.1, dmax:dfn, reference:points):
the public names of the cell layer in one place.

Examples
--------
Section 6: [-10, 10]^2 with d_max = 9/14 is a 44 x 44 grid (as in :mod:`symabs.model.grid`):

>>> from fractions import Fraction as F
>>> Grid.from_dmax(((F(-10), F(10)), (F(-10), F(10))), F(9, 14)).counts
(44, 44)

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
