"""Graph algorithms on the grid's cells, as numpy arrays: the minimum per row of a CSR
layout (:func:`csr_min`), the least number of steps to a target on a CSR graph
(:func:`bfs_distances`), and the reachability of regions through the balls that contain
every Post_i (:func:`ball_reach`, planning:condition): what the planner
(:mod:`symabs.apps.planner`) runs on the transition systems TS_i (Definition 3.15)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import numpy as np

__all__ = ["csr_min", "bfs_distances", "ball_reach"]


def csr_min(vals: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Per row of a CSR layout the minimum of ``vals`` (inf for empty rows)."""
    out = np.full(len(indptr) - 1, np.inf)
    full = indptr[1:] > indptr[:-1]
    if vals.size and full.any():
        out[full] = np.minimum.reduceat(vals, indptr[:-1][full])
    return out


def bfs_distances(indptr: np.ndarray, succ: np.ndarray, target: np.ndarray) -> np.ndarray:
    """On a CSR graph (:func:`frozen_graph`), the least number of steps from each cell to a
    cell flagged in ``target`` (inf: none)."""
    d = np.where(target, 0.0, np.inf)
    while not np.array_equal(nd := np.minimum(d, 1.0 + csr_min(d[succ], indptr)), d):
        d = nd
    return d


def ball_reach(grid: Any, R: Any, free: np.ndarray, start: int, regions: Sequence[np.ndarray]):
    """On the graph whose successors of a cell are the cells meeting the closed ball of
    radius ``R`` (exact) about its centre, restricted to the ``free`` cells: the index of
    the first of ``regions`` (flat masks, visited in order from cell ``start``) that cannot
    be reached, or None.  With R = M dt + r_i the graph contains every Post_i (any
    neighbour configuration), so a miss proves the regions unreachable on TS_i."""
    span = [math.ceil(R / h + Fraction(1, 2)) for h in grid.h]

    def meets(o: tuple[int, ...]) -> bool:
        gaps = [
            max(abs(k - s) - Fraction(1, 2), 0) * h
            for k, s, h in zip(o, span, grid.h, strict=False)
        ]
        return sum(g * g for g in gaps) <= R * R

    offs = [
        [k - s for k, s in zip(o, span, strict=False)]
        for o in np.ndindex(*[2 * s + 1 for s in span])
    ]
    offs = [o for o in offs if meets(tuple(k + s for k, s in zip(o, span, strict=False)))]
    ok = np.asarray(free).reshape(grid.counts)
    cur = np.zeros(grid.counts, dtype=bool)
    cur.flat[start] = True
    for q, region in enumerate(regions):
        seen = cur
        while not np.array_equal(nxt := ok & _dilate(seen, offs), seen):
            seen = nxt
        if not (cur := seen & np.asarray(region).reshape(grid.counts)).any():
            return q
    return None


def _dilate(arr: np.ndarray, offs: list[list[int]]) -> np.ndarray:
    """``arr`` or-ed with its shifts ``out[c + o] = arr[c]`` (zero outside)."""
    out = arr.copy()
    for off in offs:
        src = tuple(slice(max(0, -d), arr.shape[j] - max(0, d)) for j, d in enumerate(off))
        dst = tuple(slice(max(0, d), arr.shape[j] - max(0, -d)) for j, d in enumerate(off))
        out[dst] |= arr[src]
    return out
