"""Cells of the grid (Definition 3.4's cells, multi-indices) drawn as axis-aligned
rectangles: one collection per call (:func:`draw_boxes`), their corners in a plane of two
axes (:func:`plane_corners`, :func:`project_cells`), and the cells of several agents with
shared cells outlined, never blended (:func:`draw_regions`)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence

import numpy as np

__all__ = ["draw_boxes", "plane_corners", "project_cells", "draw_regions"]


def draw_boxes(ax, lo, hi, *, face="none", edge="none", alpha=1.0, lw=0.0, zorder=1):
    """Axis-aligned rectangles ``lo .. hi`` ((k, 2) corners) as one PolyCollection."""
    from matplotlib.collections import PolyCollection

    lo, hi = np.asarray(lo, dtype=float).reshape(-1, 2), np.asarray(hi, dtype=float).reshape(-1, 2)
    corners = [
        (lo[:, 0], lo[:, 1]),
        (hi[:, 0], lo[:, 1]),
        (hi[:, 0], hi[:, 1]),
        (lo[:, 0], hi[:, 1]),
    ]
    verts = np.stack([np.stack(c, axis=-1) for c in corners], axis=1)
    pc = PolyCollection(
        verts, facecolors=face, edgecolors=edge, alpha=alpha, linewidths=lw, zorder=zorder
    )
    ax.add_collection(pc)
    return pc


def plane_corners(
    grid, axes: tuple[int, int]
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Corners of projected cells (k, 2) of ``grid`` in the plane of ``axes``."""
    h = np.array([float(grid.h[a]) for a in axes])
    lo = np.array([float(grid.lo[a]) for a in axes])

    def box(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p0 = lo + np.asarray(keys, dtype=float).reshape(-1, 2) * h
        return p0, p0 + h

    return box


def project_cells(cells, axes: Sequence[int]) -> set[tuple[int, ...]]:
    """Cells (multi-indices) projected on ``axes``: each projected cell once."""
    return {tuple(int(c[a]) for a in axes) for c in cells}


def draw_regions(ax, keys: Mapping[str, set], box, styles, *, alpha=0.45, zorder=1) -> None:
    """The cells of several agents: a cell of one agent filled in its colour, a cell that
    several agents share drawn as outlines, one per agent, inset by its rank (no blend of
    colours hides an agent).  ``box`` maps keys to rectangle corners."""
    owners = Counter(k for ks in keys.values() for k in ks)
    for rank, (i, ks) in enumerate(keys.items()):
        own = np.array([k for k in ks if owners[k] == 1]).reshape(-1, 2)
        both = np.array([k for k in ks if owners[k] > 1]).reshape(-1, 2)
        color = styles[i].color
        if len(own):
            draw_boxes(ax, *box(own), face=color, alpha=alpha, zorder=zorder)
        if len(both):
            lo, hi = box(both)
            inset = (hi - lo) * 0.09 * (rank % 4 + 0.5)
            draw_boxes(ax, lo + inset, hi - inset, edge=color, lw=1.1, zorder=zorder + 1)
