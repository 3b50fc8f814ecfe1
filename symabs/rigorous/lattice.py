"""Float points of exact lattices and the proven bounds of their errors.

The reference IVPs of Definition 3.4 (reference:trajectories) start at the cell centres
``x_{l,G}`` (cells:centers), rationals; the integrator starts at their nearest floats.
:func:`lattice_error` bounds ``max_a |X0[c, a] - x_exact[c, a]|`` per configuration for
points ``offset + idx * step`` with rational offset and step (a premise ``x0_err`` of
:func:`symabs.rigorous.integrate.validated_rk4`); :func:`offset_endpoints` composes a cell centre
with an endpoint offset of a translation-invariant agent, adding the errors of the centre's
float value and of the sum; :func:`fraction_points` does it element by element for any
rational states.  Outward-rounded arithmetic throughout (:mod:`symabs.rigorous.enclosures`); the
compiled :func:`lattice_error` (:mod:`symabs.rigorous.compiled.kernels`) performs the same
operations.
"""

from __future__ import annotations

import functools
from fractions import Fraction
from typing import Any

import numpy as np

from .interval_arithmetic import Pair, enclose_fraction, iadd, imul, norm_upper, round_up

__all__ = ["lattice_error", "scaled_points", "offset_endpoints", "fraction_points"]

#: The most index combinations of one member that :func:`scaled_points` tabulates (else it
#: calls :func:`lattice_error` on the points).
TABLE_ROWS = 1 << 20


def _upper(x: Fraction | float | int) -> float:
    """A float >= x (x exact)."""
    return enclose_fraction(Fraction(x))[1]


def _agent_norm(p: Pair) -> Any:
    """Upper bound of max over agents of the Euclidean norm (axes -2, -1)."""
    return np.max(norm_upper(p[0], p[1]), axis=-1)


def offset_endpoints(grid: Any, cell: np.ndarray, delta: np.ndarray, eps: np.ndarray):
    """``(x_G + delta, eps')`` for own cells (C, n) of ``grid`` and endpoint offsets delta
    (C, n) with proven margins eps (translation-invariant agents): eps' adds the errors of
    x_G's float value (:func:`lattice_error`) and of the float sum, rounded up."""
    xg = grid.centers(cell)
    off = [a + h / 2 for a, h in zip(grid.lo, grid.h, strict=True)]
    e_xg = lattice_error(xg[:, None, :], off, grid.h, cell[:, None, :])
    ctr = xg + delta
    e_sum = np.nextafter(2.0**-53 * np.linalg.norm(ctr, axis=-1) * 1.0000001, np.inf)
    return ctr, np.nextafter(eps + e_xg + e_sum, np.inf)


def lattice_error(X0: np.ndarray, offset: Any, step: Any, idx: np.ndarray) -> np.ndarray:
    """Bound per configuration of ``max_a |X0[c, a] - (offset + idx[c, a] * step)|``
    where the exact points have rational ``offset`` and ``step`` per axis (e.g. grid
    centres: ``offset = lo + h/2``, ``step = h``; relative offsets: ``offset = 0``).

    Examples
    --------
    >>> from symabs.model.cells import Grid
    >>> g = Grid.from_dmax(((Fraction(-10), Fraction(10)),) * 2, Fraction(9, 14))
    >>> idx = np.array([[[0, 43], [21, 22]]])
    >>> off = [a + h / 2 for a, h in zip(g.lo, g.h)]
    >>> e = lattice_error(g.centers(idx), off, g.h, idx)
    >>> 0 < float(e[0]) < 1e-13
    True
    """
    idx = np.asarray(idx)
    o = [enclose_fraction(Fraction(x)) for x in offset]
    s = [enclose_fraction(Fraction(x)) for x in step]
    olo, ohi = np.array([p[0] for p in o]), np.array([p[1] for p in o])
    slo, shi = np.array([p[0] for p in s]), np.array([p[1] for p in s])
    k = idx.astype(float)
    if np.any(np.abs(idx) >= 2**53):
        raise ValueError("lattice indices must be below 2**53 in magnitude")
    X0 = np.asarray(X0, dtype=float)
    if X0.ndim == 3 and X0.shape == k.shape and X0.size >= 4096:
        from .compiled.rk4 import pays_off

        if pays_off(X0.size * 2e-7):  # compiled: the same operations, the same values
            from .compiled.kernels import lattice_error as kernel

            out = np.empty(len(X0))
            kernel(np.ascontiguousarray(X0), np.ascontiguousarray(k), olo, ohi, slo, shi, out)
            return out
    plo, phi = iadd((olo, ohi), imul((k, k), (slo, shi)))
    dev = np.maximum(round_up(np.abs(X0 - plo)), round_up(np.abs(phi - X0)))
    return _agent_norm((dev, dev))


def scaled_points(step: Any, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(X0, err)``: the float points ``X0 = idx * float(step)`` of the exact lattice points
    ``idx * step`` (signed integer ``idx`` (C, A, n); any other index, by
    :func:`lattice_error` on the points; rational ``step`` per axis; the offset
    patterns of Definition 3.15 (individual:ts) from agent i's cell centre), and
    ``err = lattice_error(X0, 0, step, idx)``, the same floats.

    A member's term of :func:`lattice_error` (the norm bound of its row's deviations)
    depends only on its row of ``idx``, since its row of ``X0`` is a function of it; so
    the terms are computed once per index combination of the range that occurs (a table of
    at most :data:`TABLE_ROWS` rows, by :func:`lattice_error` itself; else it is called on
    the points) and each configuration takes
    the largest of its members' terms, which is what :func:`lattice_error` takes (a
    maximum of the same floats is exact).

    Examples
    --------
    >>> idx = np.array([[[0, 0], [3, -2], [43, 1]]])
    >>> X0, err = scaled_points((Fraction(5, 11), Fraction(5, 11)), idx)
    >>> bool(err[0] == lattice_error(X0, [0, 0], [Fraction(5, 11)] * 2, idx)[0] > 0)
    True
    """
    idx = np.asarray(idx)
    steps = tuple(Fraction(x) for x in step)
    X0 = idx * np.array([float(x) for x in steps])
    if idx.dtype.kind != "i" or idx.ndim != 3 or not idx.size or idx.shape[2] != len(steps):
        # not signed integers (floats, unsigned: a cast would truncate or wrap them), or
        # another shape: lattice_error itself bounds or refuses them
        return X0, lattice_error(X0, [0] * len(steps), steps, idx)
    idx = idx.astype(np.int64, copy=False)
    lo, hi = int(idx.min()), int(idx.max())  # one range for every axis (numpy's reductions
    span = hi - lo + 1  # over the short member axes are ten times slower than these)
    n = idx.shape[2]
    if float(span) ** n > TABLE_ROWS or max(-lo, hi) >= 2**53:
        return X0, lattice_error(X0, [0] * len(steps), steps, idx)
    table = _member_terms(steps, lo, span)
    flat = idx[..., 0] - lo
    for q in range(1, n):
        flat = flat * span + (idx[..., q] - lo)
    terms = table[flat]
    err = terms[:, 0]
    for a in range(1, idx.shape[1]):
        err = np.maximum(err, terms[:, a])
    return X0, err


@functools.lru_cache(maxsize=16)
def _member_terms(steps: tuple, lo: int, span: int) -> np.ndarray:
    """:func:`lattice_error` of one member at every index combination in ``lo .. lo + span
    - 1`` per axis (row-major), its point ``idx * float(step)``."""
    grids = np.meshgrid(*[np.arange(lo, lo + span)] * len(steps), indexing="ij")
    rows = np.stack([g.reshape(-1) for g in grids], axis=-1)[:, None, :]
    X0 = rows * np.array([float(x) for x in steps])
    out = lattice_error(X0, [0] * len(steps), steps, rows)
    out.flags.writeable = False
    return out


def fraction_points(X_exact: Any) -> tuple[np.ndarray, np.ndarray]:
    """Float states nearest to exact rational ones (nested lists or an object array of
    shape (C, A, n)), with the bound per configuration of their distance (per element
    Python: for tests and small batches; use :func:`lattice_error` for grids).

    Examples
    --------
    >>> X, err = fraction_points([[[Fraction(1, 3)], [Fraction(1, 2)]]])
    >>> X.tolist(), 0 < float(err[0]) < 1e-16
    ([[[0.3333333333333333], [0.5]]], True)
    """
    Q = np.asarray(X_exact, dtype=object)
    X = np.vectorize(lambda q: float(Fraction(q)), otypes=[float])(Q)
    dev = np.vectorize(lambda q, x: abs(Fraction(q) - Fraction(x)), otypes=[object])(Q, X)
    up = np.vectorize(lambda q: _upper(q), otypes=[float])(dev)
    return X, _agent_norm((up, up))
