"""Orbit representatives of offset patterns under signed permutations, compiled (numba).

An offset pattern (the other members' cell offsets from agent i's cell) has the key of its
mixed-radix digits (:func:`symabs.engine.offset_patterns.pattern_keys`).  A signed permutation ``Q``,
``(Q x)_k = s_k x_{p_k}``, acts on every member's offset; the representative of a pattern's
orbit under a group of them is the pattern of least key, and ``which`` the index of the
first ``Q`` that reaches it (:meth:`symabs.engine.transys.AgentAbstraction.canonical`, whose numpy
code is the oracle of ``tests/test_symmetry.py``).  Integer arithmetic only: exact.

:func:`representative_range` marks the representatives that some configuration has, one
key after another (digits stepped like an odometer, the least-key test stopped at the first
smaller image); :func:`unfold_orbits` walks each representative's orbit and gives its other
patterns their unfolded pairs, so no per-pattern representative array is needed.

Examples
--------
One other member on a 3-cell axis (offsets -2 .. 2, keys 0 .. 4) under x -> -x: offset -o
has key 4 - k, so the keys 0, 1, 2 are the representatives; offsets -2 and 2 span 2 cells
with the own 0, which fits.

>>> from symabs.model.symmetry import signed_permutations
>>> perms, signs = group_arrays(signed_permutations(1), 1)
>>> own = np.zeros(5, dtype=bool)
>>> representative_range(np.array([5]), np.array([2]), perms, signs, 1, 1, np.array([3]),
...                      own, 0, 5)
>>> np.flatnonzero(own).tolist()
[0, 1, 2]
>>> delta, eps, sizes = np.array([[0.5], [0.25], [0.0], [0], [0]]), np.ones(5), np.zeros(3, int)
>>> unfold_orbits(np.array([0, 1, 2]), np.array([5]), np.array([2]), perms, signs,
...               signs.astype(float), 1, 1, delta, eps, sizes, 0, 3)
>>> delta.ravel().tolist(), sizes.tolist()  # chi(-p) = -chi(p): {-2, 2}, {-1, 1}, {0}
([0.5, 0.25, 0.0, -0.25, -0.5], [2, 2, 1])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .signed_cache import signed_jit

__all__ = ["group_arrays", "representative_range", "unfold_orbits"]


_jit = signed_jit(error_model="numpy", nogil=True)  # njit(cache=True), content-checked


def group_arrays(qs: list[Any], n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(perms, signs)`` (G, n) int64 of the signed permutations ``qs``."""
    perms = np.array([q.perm for q in qs], dtype=np.int64).reshape(len(qs), n)
    signs = np.array([q.signs for q in qs], dtype=np.int64).reshape(len(qs), n)
    return perms, signs


@_jit
def _digits(k, spans, shift, dig):
    """The offsets of the pattern of key k (offset_patterns.pattern_offsets), into dig."""
    for d in range(len(dig) - 1, -1, -1):
        dig[d] = k % spans[d] - shift[d]
        k //= spans[d]


@_jit
def _next(dig, spans, shift):
    """The digits of the next key: the last one up by 1, carried like an odometer."""
    d = len(dig) - 1
    while d >= 0 and dig[d] == spans[d] - 1 - shift[d]:
        dig[d] = -shift[d]
        d -= 1
    if d >= 0:
        dig[d] += 1


@_jit
def _live(dig, others, n, counts):
    """offset_patterns.realizable: per axis, the offsets with the own 0 span at most
    count - 1 cells (the same on an orbit)."""
    for c in range(n):
        low, high = 0, 0
        for j in range(others):
            low = min(low, dig[j * n + c])
            high = max(high, dig[j * n + c])
        if high - low > counts[c] - 1:
            return False
    return True


@_jit
def _below(dig, spans, shift, perms, signs, others, n, g):
    """Whether Q_g p has a smaller key than p (digits compared from the most significant,
    the order of the mixed-radix keys)."""
    for j in range(others):
        for c in range(n):
            d = j * n + c
            v = signs[g, c] * dig[j * n + perms[g, c]]
            if v != dig[d]:
                return v < dig[d]
    return False


@_jit
def representative_range(spans, shift, perms, signs, others, n, counts, own, lo, hi):
    """own[key] for the keys lo .. hi - 1: the pattern is realizable and has the least key
    of its orbit (no Q_g p below it), i.e. it is the representative
    AgentAbstraction.canonical gives its orbit."""
    dig = np.empty(others * n, np.int64)
    _digits(lo, spans, shift, dig)
    for key in range(lo, hi):
        if key > lo:
            _next(dig, spans, shift)
        ok = _live(dig, others, n, counts)
        g = 1
        while ok and g < perms.shape[0]:
            ok = not _below(dig, spans, shift, perms, signs, others, n, g)
            g += 1
        own[key] = ok


@_jit
def unfold_orbits(own, spans, shift, perms, signs, fsigns, others, n, delta, eps, sizes, lo, hi):
    """For the representatives own[lo:hi]: every other pattern p of the orbit of r gets
    delta[p] = Q_g^T delta[r] (``out[perm] = y * signs``, SignedPermutation.apply_transpose)
    and eps[p] = eps[r], with g the first symmetry with Q_g p = r (the ``which`` of
    AgentAbstraction.canonical: the first reaching the least key r); sizes[i] is the orbit's
    size.  Orbits are disjoint and representatives are never written: no split changes a
    value."""
    G, L = perms.shape[0], others * n
    dig = np.empty(L, np.int64)
    img = np.empty(L, np.int64)
    seen = np.empty(G, np.int64)
    m = delta.shape[1]
    for i in range(lo, hi):
        r = own[i]
        _digits(r, spans, shift, dig)
        seen[0] = r
        count = 1
        for g in range(1, G):
            for j in range(others):
                for c in range(n):
                    img[j * n + perms[g, c]] = signs[g, c] * dig[j * n + c]
            p = 0
            for d in range(L):
                p = p * spans[d] + img[d] + shift[d]
            new = True
            for t in range(count):
                new = new and seen[t] != p
            if new:
                seen[count] = p
                count += 1
                for k in range(m):
                    delta[p, perms[g, k]] = delta[r, k] * fsigns[g, k]
                eps[p] = eps[r]
        sizes[i] = count
