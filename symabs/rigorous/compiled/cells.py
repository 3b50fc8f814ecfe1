"""The compiled kernel of the one Post rule's float part (:func:`symabs.model.cells._float_ranges`),
element by element in its order, so the values are the numpy path's bit for bit
(``tests/test_compiled_rk4.py``).  Self-contained: numba's cache of a function is renewed
only when its own file changes, so the kernels that call each other share a file
(:mod:`symabs.rigorous.compiled.kernels`) and this one calls none of them.
"""

from __future__ import annotations

import math

import numpy as np

from .signed_cache import signed_jit

__all__ = ["box_totals", "float_ranges"]

_jit = signed_jit(error_model="numpy", nogil=True)  # njit(cache=True), content-checked

_U = 2.0**-53


@_jit
def _near(u, err):
    """cells._near"""
    return abs(u - np.rint(u)) <= err


@_jit
def _column(c, r, cols_iq, lo, h, S, tau, tol, err_v, v0, v1, i):
    """The (k0, k1, amb) of one column of row i: cells._float_ranges's operations on one
    element, in its order (float_ranges and box_totals share it)."""
    n = c.shape[1]
    m = n - 1
    lo_n, h_n = lo[m], h[m]
    s = abs(r[i])
    cn = c[i, m]
    d2 = 0.0
    ok = True
    amb_c = False
    for j in range(m):
        a = lo[j] + cols_iq[j] * h[j]
        cc = c[i, j]
        e = max(max(a - cc, cc - (a + h[j])), 0.0)
        d2 = e * e if j == 0 else d2 + e * e
        ok = ok and (a <= cc - s) and (cc + s <= a + h[j])
        amb_c = amb_c or abs(a - (cc - s)) <= tol or abs(cc + s - a - h[j]) <= tol
    if r[i] > 0:
        rem = s * s - d2
        w = math.sqrt(max(rem, 0.0))
        err_w = tau / math.sqrt(max(rem, tau)) + 2 * _U * w
        u1 = (cn + w - lo_n) / h_n
        u0 = (cn - w - lo_n) / h_n
        err_u = (err_w + 16 * _U * S) / h_n + 4 * _U * (abs(u0) + abs(u1) + 1)
        a0 = np.int64(math.ceil(u0) - 1)
        a1 = np.int64(math.floor(u1)) if rem >= 0 else a0 - 1
        amb = abs(rem) <= tau or (rem > tau and (_near(u0, err_u) or _near(u1, err_u)))
        return a0, a1, amb
    a0 = np.int64(math.ceil(v0) - 1)
    a1 = np.int64(math.floor(v1)) if ok else a0 - 1
    return a0, a1, amb_c or _near(v0, err_v) or _near(v1, err_v)


@_jit
def _row_constants(c, r, lo, h, scale, i):
    """Row i's S, tau, tol, err_v, v0, v1 (cells._float_ranges's per-row values)."""
    n = c.shape[1]
    m = n - 1
    s = abs(r[i])
    S = scale[i]
    cn = c[i, m]
    tau = 64 * n * _U * S * S
    tol = 16 * _U * S
    v0 = (cn + s - lo[m]) / h[m]
    v1 = (cn - s - lo[m]) / h[m]
    err_v = 16 * _U * S / h[m] + 4 * _U * (abs(v0) + abs(v1) + 1)
    return S, tau, tol, err_v, v0, v1


@_jit
def float_ranges(c, r, cols, lo, h, scale, k0, k1, amb):
    """cells._float_ranges, element by element in its order (k0, k1, amb are outputs)."""
    C, Q = cols.shape[0], cols.shape[1]
    for i in range(C):
        S, tau, tol, err_v, v0, v1 = _row_constants(c, r, lo, h, scale, i)
        for q in range(Q):
            k0[i, q], k1[i, q], amb[i, q] = _column(
                c, r, cols[i, q], lo, h, S, tau, tol, err_v, v0, v1, i
            )


@_jit
def _own_columns(r, h, i, m):
    """Row i's R_i = ceil(2 max_j (|r_i| / h_j + 2)) + 1 columns per axis (see box_totals)."""
    span = 0.0
    for j in range(m):
        span = max(span, abs(r[i]) / h[j] + 2)
    return np.int64(math.ceil(2 * span)) + 1 if m > 0 else 1


@_jit
def _column_of(base, i, q, R, col):
    """The q-th column base[i] + offset of row i, offsets in itertools.product order."""
    rest = q
    for j in range(len(col) - 1, -1, -1):
        col[j] = base[i, j] + rest % R
        rest //= R


@_jit
def box_totals(c, r, base, scale, lo, h, shift, lo_c, hi_c, N, ins, tot, amb, first, stop):
    """Per row i (a ball in the frame of a local grid whose cell ``shift`` is the own cell):
    cells.box_counts of the cells the float ranges select, over the own cells
    lo_c[i] .. hi_c[i] of a grid of N cells per axis -- ``tot[i]`` the pairs (own cell,
    selected offset), ``ins[i]`` those landing inside the grid -- and whether any column's
    float decision is ambiguous (then the counts are not the rule's: the caller recounts
    the row).  The columns are cells.ball_cells's ``base[i] + offset``, offsets in
    ``range(R_i)^(n-1)`` with row i's own ``R_i = ceil(2 max_j (|r_i| / h_j + 2)) + 1``: a
    column past them lies more than |r_i| + h_j away from the centre along an axis
    (cells.ball_cells's base is within 5/8 of a cell of the exact one), so it selects no
    cell, exactly or in floats, and leaving it out changes no count.  Rows first .. stop - 1."""
    m = base.shape[1]
    col = np.empty(m, dtype=np.int64)
    for i in range(first, stop):
        S, tau, tol, err_v, v0, v1 = _row_constants(c, r, lo, h, scale, i)
        R = _own_columns(r, h, i, m)
        valid = 1
        for j in range(m + 1):
            valid *= max(hi_c[i, j] - lo_c[i, j] + 1, 0)
        t = 0
        got = 0
        a = False
        for q in range(R**m):
            _column_of(base, i, q, R, col)
            k0, k1, amb_q = _column(c, r, col, lo, h, S, tau, tol, err_v, v0, v1, i)
            a = a or amb_q
            if k1 < k0:
                continue
            t += (k1 - k0 + 1) * valid
            f = 1
            for j in range(m):
                o = col[j] - shift[j]
                f *= max(min(hi_c[i, j], N[j] - 1 - o) - max(lo_c[i, j], -o) + 1, 0)
            if f == 0:
                continue
            for k in range(k0, k1 + 1):
                o = k - shift[m]
                got += f * max(min(hi_c[i, m], N[m] - 1 - o) - max(lo_c[i, m], -o) + 1, 0)
        ins[i] = got
        tot[i] = t
        amb[i] = a
