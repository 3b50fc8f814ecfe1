"""Orbit representatives of offset patterns under signed permutations, compiled (numba).

An offset pattern (the other members' cell offsets from agent i's cell) has the key of its
mixed-radix digits (:func:`symabs.pattern_table.pattern_keys`).  A signed permutation ``Q``,
``(Q x)_k = s_k x_{p_k}``, acts on every member's offset; the representative of a pattern's
orbit under a group of them is the pattern of least key, and ``which`` the index of the
first ``Q`` that reaches it (:meth:`symabs.transys.AgentAbstraction.canonical`, whose numpy
code is the oracle of ``tests/test_compiled_rk4.py``).  Integer arithmetic only: exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

__all__ = ["canonical_keys"]


def canonical_keys(
    keys: np.ndarray, spans: tuple[int, ...], shift: Any, qs: list[Any], members: int, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(representative keys, which)`` of the patterns ``keys`` under the signed
    permutations ``qs`` (identity first): the least key over ``Q p`` and the index of the
    first ``Q`` giving it.

    Examples
    --------
    >>> from symabs.symmetry import signed_permutations
    >>> qs = signed_permutations(1)                   # x -> x, x -> -x
    >>> rep, which = canonical_keys(np.arange(5), (5,), np.array([2]), qs, 2, 1)
    >>> rep.tolist(), which.tolist()                  # offsets -2..2: -o has key 4 - k
    ([0, 1, 2, 1, 0], [0, 0, 0, 1, 1])
    """
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    perms = np.array([q.perm for q in qs], dtype=np.int64).reshape(len(qs), n)
    signs = np.array([q.signs for q in qs], dtype=np.int64).reshape(len(qs), n)
    rep = np.empty_like(keys)
    which = np.empty(len(keys), dtype=np.int8)
    canonical_range(keys, np.array(spans, dtype=np.int64), np.asarray(shift, dtype=np.int64),
                    perms, signs, members - 1, n, rep, which)  # fmt: skip
    return rep, which


@njit(cache=True, error_model="numpy", nogil=True)
def canonical_range(keys, spans, shift, perms, signs, others, n, rep, which):  # noqa: ANN001, ANN201, PLR0913
    """The kernel of :func:`canonical_keys` (transys.AgentAbstraction.canonical on keys)."""
    G = perms.shape[0]
    L = others * n
    dig = np.empty(L, np.int64)
    for i in range(len(keys)):
        k = keys[i]
        for d in range(L - 1, -1, -1):
            dig[d] = k % spans[d] - shift[d]
            k //= spans[d]
        best, bw = -1, 0
        for g in range(G):
            key = 0
            for j in range(others):
                for c in range(n):
                    d = j * n + c
                    key = key * spans[d] + signs[g, c] * dig[j * n + perms[g, c]] + shift[d]
            if best < 0 or key < best:
                best, bw = key, g
        rep[i], which[i] = best, bw
