"""Compiled loops of the robust games (numba where available, numpy otherwise; the same
results): the successor table and the union over i's successors at selected states.

``SYMABS_KERNEL=numpy`` turns the compiled paths off (:func:`symabs.rigorous.compiled.rk4.available`).
Kernels compile on first use (no on-disk cache: nothing is read back from a cache directory).

Examples
--------
>>> import numpy as np
>>> ext = np.array([False, True, False, False])        # the eroded set, then the sentinel
>>> succ = np.array([[1, 3], [2, 3], [0, 2]])
>>> any_successor(ext, succ, np.array([0, 1, 2])).tolist()
[True, False, False]
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = [
    "any_successor",
    "successor_table",
    "compiled",
    "COMPILED_MIN_STATES",
    "COMPILED_MIN_ROWS",
]

#: Games of fewer states build their successor table with numpy (no compilation).
COMPILED_MIN_STATES = 100_000
#: Fewer selected states than this take the numpy union.
COMPILED_MIN_ROWS = 10_000

_JIT: dict[str, Callable[..., None]] = {}


def compiled() -> bool:
    """The numba kernels may run (numba installed, ``SYMABS_KERNEL`` not ``numpy``)."""
    from ..rigorous.compiled.rk4 import available

    return available()


def _kernels() -> dict[str, Callable[..., None]]:
    if not _JIT:
        _JIT["any"] = _any_successor_kernel()
        _JIT["table"] = _table_kernel()
    return _JIT


def _any_successor_kernel() -> Callable[..., None]:
    import numba

    @numba.njit(nogil=True, cache=False)
    def any_succ(ext, succ, idx, out):  # pragma: no cover - compiled
        Q = succ.shape[1]
        for k in range(idx.shape[0]):
            s = idx[k]
            hit = False
            for q in range(Q):
                if ext[succ[s, q]]:
                    hit = True
                    break
            out[k] = hit

    return any_succ


def _table_kernel() -> Callable[..., None]:
    import numba

    @numba.njit(nogil=True, cache=False)
    def table(counts, A, off, cnt, spans, shift, out):  # pragma: no cover - compiled
        n = counts.shape[0]
        N = 1
        for k in range(n):
            N *= counts[k]
        R = 1
        for _ in range(A - 1):
            R *= N
        S = N * R
        Q = out.shape[1]
        own = np.empty(n, np.int64)
        cell = np.empty(n, np.int64)
        for s in range(S):
            f = s // R
            for k in range(n - 1, -1, -1):
                own[k] = f % counts[k]
                f //= counts[k]
            key = 0
            rest = s % R
            # members' multi-indices, last member first (row-major in the members)
            digits = np.empty((A - 1) * n, np.int64)
            r = rest
            for m in range(A - 2, -1, -1):
                f2 = r % N
                r //= N
                for k in range(n - 1, -1, -1):
                    cell[k] = f2 % counts[k]
                    f2 //= counts[k]
                for k in range(n):
                    digits[m * n + k] = cell[k] - own[k] + shift[m * n + k]
            for d in range(digits.shape[0]):
                key = key * spans[d] + digits[d]
            c = cnt[key]
            for q in range(Q):
                t = S
                if q < c:
                    ok = True
                    flat = 0
                    for k in range(n):
                        u = own[k] + off[key, q, k]
                        if u < 0 or u >= counts[k]:
                            ok = False
                            break
                        flat = flat * counts[k] + u
                    if ok:
                        t = flat * R + rest
                out[s, q] = t

    return table


def any_successor(ext: np.ndarray, succ: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """For the states ``idx``: some successor t of ``succ[s]`` has ``ext[t]``."""
    if compiled() and len(idx) > COMPILED_MIN_ROWS:
        out = np.empty(len(idx), dtype=bool)
        _kernels()["any"](ext, succ, np.ascontiguousarray(idx, dtype=np.int64), out)
        return out
    return ext[succ[idx]].any(axis=1)


def successor_table(
    counts, A: int, off: np.ndarray, cnt: np.ndarray, spans, shift, dtype
) -> np.ndarray | None:
    """The compiled successor table (None without numba: the caller's numpy path)."""
    S = int(np.prod(counts)) ** A
    if not compiled() or S < COMPILED_MIN_STATES:
        return None
    out = np.empty((S, off.shape[1]), dtype=dtype)
    _kernels()["table"](
        np.asarray(counts, dtype=np.int64),
        A,
        np.ascontiguousarray(off, dtype=np.int64),
        np.ascontiguousarray(cnt, dtype=np.int64),
        np.asarray(spans, dtype=np.int64),
        np.asarray(shift, dtype=np.int64),
        out,
    )
    return out
