"""Offset patterns of translation-invariant agents (Definition 3.15 individual:ts): the
offsets of the other members' cells relative to agent i's cell, their mixed-radix keys,
which of them some configuration of the grid has, and the estimated time of a table of them.

A pattern of ``members`` agents on a grid of ``counts`` cells per axis holds, per other
member and axis, an offset in ``-(c - 1) .. c - 1``; its key is the mixed-radix index of
those offsets shifted by ``c - 1`` (:func:`pattern_keys`, inverted by :func:`pattern_offsets`).

Examples
--------
>>> spans, shift = offset_spans((44, 44), 2)
>>> rel = np.array([[[0, 0], [3, -2]]])
>>> k = pattern_keys(rel, tuple(spans), np.array(shift))
>>> pattern_offsets(k, tuple(spans), np.array(shift), 2, 2).tolist()
[[[0, 0], [3, -2]]]
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "offset_spans",
    "pattern_keys",
    "pattern_offsets",
    "digit_offsets",
    "own_cells",
    "realizable",
    "realizable_patterns",
    "pattern_seconds",
    "PATTERN_SECONDS",
    "KEY_SECONDS",
    "COMPILED_PATTERN_SECONDS",
    "COMPILED_KEY_SECONDS",
    "COUNT_SECONDS",
]

PATTERN_SECONDS = 8e-5  # one validated pattern (tiers; agent 4 of Section 6: 6.6e-5 to 9.6e-5)
KEY_SECONDS = 1.1e-7  # measured cost of one pattern key under one symmetry (canonical)
#: The same with the compiled kernels (symabs.rigorous.compiled.rk4, compiled_orbits): one orbit,
#: integrated and counted (agent 4 of Section 6, unrolled tape: 2.9e-5 to 3.4e-5), and one
#: key under one symmetry (representatives and unfolding: 1.2e-8).
COMPILED_PATTERN_SECONDS = 3e-5
COMPILED_KEY_SECONDS = 1.5e-8
COUNT_SECONDS = 2.2e-6  # the numpy counts of one orbit's representative (agent 4, Section 6)


def _compiled() -> bool:
    """The compiled kernels are installed (the estimates; no import of numba)."""
    from ..rigorous.compiled.rk4 import available

    return available()


def pattern_seconds(
    rows: int, symmetries: int, dimension: int = 2, realizable: int | None = None
) -> float:
    """The estimated time of a pattern table of ``rows`` offset patterns, ``realizable`` of
    them (:func:`realizable_patterns`; default all) had by some configuration: one validated
    integration per orbit of the realizable ones (about realizable / |group| orbits), plus the
    representatives' keys (|group| keys per pattern, computed once) and, on the numpy path,
    the counts of one representative per orbit; the compiled constants when the kernels
    are installed.  The constants are measured in 2-D (agent 4
    of Section 6) and scaled by (dimension / 2)^3 (a 3-D agent with 48 symmetries took 3.3
    and 4.7 times the 2-D constants, compiled and numpy)."""
    g = max(1, int(symmetries))
    orbits = _seconds_float(-(-int(rows if realizable is None else realizable) // g))
    scale = (max(1, int(dimension)) / 2) ** 3
    n = _seconds_float(int(rows) * g)  # a count beyond a float's range: inf seconds
    if _compiled():
        keys = n * COMPILED_KEY_SECONDS if g > 1 else 0.0
        return orbits * COMPILED_PATTERN_SECONDS * scale + keys
    keys = n * KEY_SECONDS if g > 1 else 0.0
    return orbits * (PATTERN_SECONDS + COUNT_SECONDS) * scale + keys


def _seconds_float(count: int) -> float:
    """``count`` as a float, +inf beyond the float range (an estimate, never compared for
    a verdict: a request estimated at inf seconds is refused with its count)."""
    try:
        return float(count)
    except OverflowError:
        return math.inf


def pattern_keys(rel: np.ndarray, spans: tuple[int, ...], shift: np.ndarray) -> np.ndarray:
    """Mixed-radix keys of offset patterns rel (P, A, n): the other members' offsets from
    ``-shift`` in ``spans`` (the inverse of :func:`pattern_offsets`)."""
    if len(spans) == 0 or not len(rel):
        return np.zeros(len(rel), dtype=np.int64)
    flat = rel[:, 1:, :].reshape(len(rel), -1) + shift
    return np.ravel_multi_index(tuple(flat.T), tuple(spans))


def own_cells(rel: np.ndarray, counts: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per offset pattern rel (P, A, n), the box ``lo .. hi`` (P, n) of own cells whose
    members all lie inside a grid of ``counts`` cells per axis (empty where lo > hi)."""
    N = np.asarray(counts, dtype=np.int64)
    low, high = rel[:, 0].copy(), rel[:, 0].copy()
    for a in range(1, rel.shape[1]):  # member by member: a reduction over the short axis 1
        np.minimum(low, rel[:, a], out=low)  # took 5 times as long (exact integers either way)
        np.maximum(high, rel[:, a], out=high)
    np.negative(low, out=low)
    np.maximum(low, 0, out=low)
    np.subtract(N - 1, high, out=high)
    return low, np.minimum(N - 1, high, out=high)


def realizable(rel: np.ndarray, counts: tuple[int, ...]) -> np.ndarray:
    """The offset patterns rel (P, A, n) that some configuration of a grid of ``counts``
    cells per axis has: their box of own cells (:func:`own_cells`) is not empty, i.e. per
    axis the members' offsets, the own 0 included, span at most ``count - 1`` cells."""
    lo, hi = own_cells(rel, counts)
    return np.asarray((lo <= hi).all(axis=1))


def realizable_patterns(counts: tuple[int, ...], members: int) -> int:
    """How many offset patterns of ``members`` agents some configuration has (the count of
    :func:`realizable`): per axis with L = count - 1, the k = members - 1 offsets together
    with 0 span at most L.  Grouped by m = min(0, offsets): m = 0 gives (L + 1)^k tuples
    (all in 0..L), each m in -L..-1 gives (L + 1)^k - L^k (all in m..m + L, one equal to m).

    Examples
    --------
    >>> realizable_patterns((44, 44), 3)   # agent 4 of Section 6: 5677^2 of 87^4
    32228329
    >>> realizable_patterns((44, 44), 2) == 87**2   # two members: every pattern
    True
    """
    k = members - 1
    out = 1
    for c in counts:
        L = int(c) - 1
        out *= (L + 1) ** k + L * ((L + 1) ** k - L**k)
    return out


def offset_spans(counts: tuple[int, ...], members: int) -> tuple[list[int], list[int]]:
    """``(spans, shift)`` of the offset patterns of ``members`` agents on a grid of ``counts``
    cells per axis: each other member's offset per axis in ``-(c - 1) .. c - 1``."""
    return [2 * c - 1 for c in counts] * (members - 1), [c - 1 for c in counts] * (members - 1)


def pattern_offsets(keys: np.ndarray, spans, shift, A: int, n: int) -> np.ndarray:
    """Offset patterns (k, A, n) of pattern keys: agent i at 0, the others relative to it."""
    if A == 1:
        return np.zeros((len(keys), 1, n), dtype=np.int64)
    rem = np.array(keys, dtype=np.int64).reshape(-1)
    size = math.prod(int(x) for x in spans)
    if len(rem) and (rem.min() < 0 or rem.max() >= size):
        bad = int(rem.min() if rem.min() < 0 else rem.max())
        raise ValueError(f"index {bad} is out of bounds for array with size {size}")
    digits = np.empty((len(rem), len(spans)), dtype=np.int64)
    for d in range(len(spans) - 1, -1, -1):  # the mixed-radix digits, least significant first
        rem, digits[:, d] = np.divmod(rem, int(spans[d]))
    return digit_offsets(digits, shift, A, n)


def digit_offsets(digits: np.ndarray, shift, A: int, n: int) -> np.ndarray:
    """Offset patterns (k, A, n) of the mixed-radix digits (k, (A - 1) n) of their keys
    (:func:`pattern_keys`'s layout: the other members' offsets plus ``shift``, member by
    member); agent i's own offsets are 0."""
    out = np.zeros((len(digits), A * n), dtype=np.int64)
    np.subtract(digits, np.asarray(shift, dtype=np.int64), out=out[:, n:])
    return out.reshape(len(digits), A, n)
