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

__all__ = [
    "box_totals",
    "float_ranges",
    "pattern_counts",
    "same_cells",
    "SAME",
    "DIFFER",
    "UNSURE",
]

_jit = signed_jit(error_model="numpy", nogil=True)  # njit(cache=True), content-checked

_U = 2.0**-53


@_jit
def _near(u, err):
    """cells._near"""
    return abs(u - np.rint(u)) <= err


@_jit
def _meet(cn, d2, s, S, tau, lo_n, h_n):
    """The meeting rule's (k0, k1, amb) on the last axis of a column whose squared distance
    from the centre over the first n - 1 axes is d2 (radius s > 0, row scale S, tau =
    64 n u S^2): cells._float_ranges's operations, in its order."""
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
        return _meet(cn, d2, s, S, tau, lo_n, h_n)
    a0 = np.int64(math.ceil(v0) - 1)
    a1 = np.int64(math.floor(v1)) if ok else a0 - 1
    return a0, a1, amb_c or _near(v0, err_v) or _near(v1, err_v)


@_jit
def _row_constants(c, r, lo, h, S, i):
    """Row i's S, tau, tol, err_v, v0, v1 (cells._float_ranges's per-row values; S its
    scale)."""
    n = c.shape[1]
    m = n - 1
    s = abs(r[i])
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
        S, tau, tol, err_v, v0, v1 = _row_constants(c, r, lo, h, scale[i], i)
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
def _column_of(base, b, q, R, col):
    """The q-th column base[b] + offset, offsets in itertools.product order."""
    rest = q
    for j in range(len(col) - 1, -1, -1):
        col[j] = base[b, j] + rest % R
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
        ins[i], tot[i], amb[i] = _box_row(
            c, r, i, base, i, scale[i], lo, h, shift, lo_c, hi_c, N, col
        )


@_jit
def _box_row(c, r, i, base, b, S, lo, h, shift, lo_c, hi_c, N, col):
    """:func:`box_totals` of row i (its columns from base[b], its scale S): (inside, total,
    ambiguous)."""
    m = base.shape[1]
    S, tau, tol, err_v, v0, v1 = _row_constants(c, r, lo, h, S, i)
    R = _own_columns(r, h, i, m)
    valid = 1
    for j in range(m + 1):
        valid *= max(hi_c[i, j] - lo_c[i, j] + 1, 0)
    t = 0
    got = 0
    a = False
    for q in range(R**m):
        _column_of(base, b, q, R, col)
        k0, k1, amb_q = _column(c, r, col, lo, h, S, tau, tol, err_v, v0, v1, i)
        a = a or amb_q
        dt, dg = _column_count(col, k0, k1, valid, shift, lo_c, hi_c, N, i)
        t += dt
        got += dg
    return got, t, a


@_jit
def _column_count(col, k0, k1, valid, shift, lo_c, hi_c, N, i):
    """(total, inside) of one column's selected cells k0 .. k1 over row i's own cells
    (``valid`` of them): the pairs (own cell, offset), and those landing in the grid."""
    m = len(col)
    if k1 < k0:
        return 0, 0
    f = 1
    for j in range(m):
        o = col[j] - shift[j]
        f *= max(min(hi_c[i, j], N[j] - 1 - o) - max(lo_c[i, j], -o) + 1, 0)
    got = 0
    if f != 0:
        for k in range(k0, k1 + 1):
            o = k - shift[m]
            got += f * max(min(hi_c[i, m], N[m] - 1 - o) - max(lo_c[i, m], -o) + 1, 0)
    return (k1 - k0 + 1) * valid, got


@_jit
def _column_distance2(c, i, col, lo, h, m):
    """Squared distance from centre ``c[i]`` to column ``col`` (its first m axes), summed in
    axis order: the operations of cells._float_ranges's column distance, written once for
    :func:`_meet_box_row` and :func:`same_cells`."""
    d2 = 0.0
    for j in range(m):
        a = lo[j] + col[j] * h[j]
        cc = c[i, j]
        e = max(max(a - cc, cc - (a + h[j])), 0.0)
        d2 = e * e if j == 0 else d2 + e * e
    return d2


@_jit
def _meet_box_row(c, r, i, S, lo, h, shift, lo_c, hi_c, N, col, first, last):
    """:func:`_box_row` of a row with r[i] > 0 within 2^40 cells of the origin, over the
    columns that can meet its ball only (:func:`_first_column`, :func:`_last_column`; a
    column outside selects no cell exactly); each column's range from cells._float_ranges's
    operations (the meeting rule's, as :func:`_column` does them), so the counts are
    :func:`_box_row`'s where neither is ambiguous (and fewer columns can be ambiguous)."""
    n = c.shape[1]
    m = n - 1
    s = abs(r[i])
    tau = 64 * n * _U * S * S
    valid = 1
    for j in range(n):
        valid *= max(hi_c[i, j] - lo_c[i, j] + 1, 0)
    for j in range(m):
        first[j] = _first_column(c[i, j], s, lo[j], h[j])
        last[j] = _last_column(c[i, j], s, lo[j], h[j])
        if last[j] < first[j]:
            return 0, 0, False
        col[j] = first[j]
    t, got, a = 0, 0, False
    while True:
        d2 = _column_distance2(c, i, col, lo, h, m)
        k0, k1, amb_q = _meet(c[i, m], d2, s, S, tau, lo[m], h[m])
        a = a or amb_q
        dt, dg = _column_count(col, k0, k1, valid, shift, lo_c, hi_c, N, i)
        t += dt
        got += dg
        j = m - 1  # the next column, like an odometer
        while j >= 0 and col[j] == last[j]:
            col[j] = first[j]
            j -= 1
        if j < 0:
            return got, t, a
        col[j] += 1


@_jit
def _nmax(a, b):
    """np.maximum of two floats (a NaN operand gives NaN)."""
    return a if (a >= b or a != a) else b


@_jit
def _never_blocking_row(c, r, lo_c, hi_c, hw, N, i):
    """cell_counts.never_blocking of row i (centre offset c[i], radius r[i], own-cell box
    lo_c[i] .. hi_c[i], workspace cells hw wide, N per axis): its operations in its order."""
    d2 = 0.0
    top = 0.0
    empty = False
    for j in range(c.shape[1]):
        Nh = N[j] * hw[j]
        y0 = (lo_c[i, j] + 0.5) * hw[j] + c[i, j]
        y1 = (hi_c[i, j] + 0.5) * hw[j] + c[i, j]
        e0 = _nmax(_nmax(-y0, y0 - Nh), 0.0)
        e1 = _nmax(_nmax(-y1, y1 - Nh), 0.0)
        q = _nmax(e0 * e0, e1 * e1)
        d2 = q if j == 0 else d2 + q
        top = _nmax(top, _nmax(abs(y0) + Nh, abs(y1) + Nh))
        empty = empty or hi_c[i, j] < lo_c[i, j]
    r2 = r[i] * r[i]
    tol = 1e-12 * (1.0 + r2 + top * top)
    return empty or (r[i] > 0 and np.isfinite(d2) and d2 < r2 - tol)


@_jit
def pattern_counts(c, r, lo, h, shift, lo_c, hi_c, N, hw, far, ins, tot, amb, clear, start, stop):
    """:func:`box_totals` and cell_counts.never_blocking in one pass per row, with
    cells._balls's per-row inputs computed here (its scale and base column, in its order):
    ``clear[i]`` that row i's ball meets the workspace from every own cell of its box.  A
    row with a non-finite value counts 0 (cells._balls: it selects nothing); a row ``far``
    or more cells from the grid's origin counts 0 and is ``amb`` (the caller lists its
    cells, and cells._balls refuses it).  A row with a radius > 0 within 2^40 cells is
    counted over the columns that can meet its ball (:func:`_meet_box_row`: 2 to 3 columns
    per row in Section 6, against box_totals's 7), the others as box_totals counts them.
    Rows start .. stop - 1."""
    n = c.shape[1]
    m = n - 1
    lmax, hmax = 0.0, 0.0
    for j in range(n):
        lmax = max(lmax, abs(lo[j]))
        hmax = max(hmax, h[j])
    col = np.empty(m, np.int64)
    lo_col = np.empty(m, np.int64)
    hi_col = np.empty(m, np.int64)
    base = np.empty((1, m), np.int64)
    for i in range(start, stop):
        clear[i] = _never_blocking_row(c, r, lo_c, hi_c, hw, N, i)
        ins[i], tot[i], amb[i] = 0, 0, False
        finite = np.isfinite(r[i])
        cells = 0.0
        for j in range(n):
            finite = finite and np.isfinite(c[i, j])
            cells = max(cells, (abs(c[i, j]) + abs(lo[j]) + abs(r[i])) / h[j])
        if not finite:
            continue
        if cells >= far:
            amb[i] = True
            continue
        S = _row_scale(c, i, r[i], lmax, hmax)
        if r[i] > 0 and cells < _NEAR_CELLS:
            ins[i], tot[i], amb[i] = _meet_box_row(
                c, r, i, S, lo, h, shift, lo_c, hi_c, N, col, lo_col, hi_col
            )
            continue
        for j in range(m):
            span = abs(r[i]) / h[j] + 2
            base[0, j] = np.int64(math.floor((c[i, j] - lo[j]) / h[j] - span))
        ins[i], tot[i], amb[i] = _box_row(c, r, i, base, 0, S, lo, h, shift, lo_c, hi_c, N, col)


#: :func:`same_cells`'s answers per row.
SAME, DIFFER, UNSURE = 1, 0, 2
#: The float column bounds of :func:`same_cells` are within this many cells of the exact
#: ones (rows within 2^40 cells of the origin: 5 roundings of at most u 2^41 cells each).
_COLUMN_SLACK = 1.0 / 64
_NEAR_CELLS = 2.0**40  # rows farther (in cells, centre, corner and radius) are UNSURE


@_jit
def _first_column(cj, R, lo_j, h_j):
    """The least column index that can meet [cj - R, cj + R] on an axis: exactly, column k
    meets it only if k >= (cj - R - lo_j) / h_j - 1 (its upper face at lo_j + (k + 1) h_j)."""
    return np.int64(math.ceil((cj - R - lo_j) / h_j - 1 - _COLUMN_SLACK))


@_jit
def _last_column(cj, R, lo_j, h_j):
    """The largest such index: k <= (cj + R - lo_j) / h_j (its lower face at lo_j + k h_j)."""
    return np.int64(math.floor((cj + R - lo_j) / h_j + _COLUMN_SLACK))


@_jit
def _row_scale(c, i, r, lmax, hmax):
    """ball_cells._balls's per-row magnitude bound, in its order of additions."""
    cm = 0.0
    for j in range(c.shape[1]):
        cm = max(cm, abs(c[i, j]))
    return cm + lmax + abs(r) + hmax + 1.0


@_jit
def _same_row(c, i, s_a, s_b, lo, h, lmax, hmax, col, first, last):
    """:func:`same_cells` of row i: SAME, DIFFER or UNSURE."""
    n = c.shape[1]
    m = n - 1
    S_a, S_b = _row_scale(c, i, s_a, lmax, hmax), _row_scale(c, i, s_b, lmax, hmax)
    tau_a, tau_b = 64 * n * _U * S_a * S_a, 64 * n * _U * S_b * S_b
    R = max(s_a, s_b)
    for j in range(m):
        first[j] = _first_column(c[i, j], R, lo[j], h[j])
        last[j] = _last_column(c[i, j], R, lo[j], h[j])
        if last[j] < first[j]:
            return SAME  # no column meets the larger ball: both sets are empty
        col[j] = first[j]
    unsure = False
    while True:
        d2 = _column_distance2(c, i, col, lo, h, m)
        k0a, k1a, amb_a = _meet(c[i, m], d2, s_a, S_a, tau_a, lo[m], h[m])
        k0b, k1b, amb_b = _meet(c[i, m], d2, s_b, S_b, tau_b, lo[m], h[m])
        if amb_a or amb_b:
            unsure = True
        elif (k1a >= k0a or k1b >= k0b) and (k0a != k0b or k1a != k1b):
            return DIFFER  # decided in floats, so the exact ranges differ
        j = m - 1  # the next column, like an odometer (itertools.product order)
        while j >= 0 and col[j] == last[j]:
            col[j] = first[j]
            j -= 1
        if j < 0:
            return UNSURE if unsure else SAME
        col[j] += 1


@_jit
def same_cells(c, s_a, s_b, lo, h, out, start, stop):
    """Per row i, whether the one rule selects the same cells for the radii s_a[i] and
    s_b[i] (both > 0, the meeting rule: the cells whose closed box meets the closed ball
    B(c_i, s)), in the frame of a grid with float corner ``lo`` and cell widths ``h`` (the
    exact binary values of ball_cells's inputs): ``out[i]`` is SAME, DIFFER, or UNSURE when a
    column's float decision is not separated from its threshold (the caller decides the row
    exactly).  Each column is decided by the float operations of cells._float_ranges (per
    radius; its squared distance over the first n - 1 axes computed once); a column whose
    decisions are both separated gives the exact ranges, so one differing column means the
    exact sets differ.  Only the columns that can meet the larger ball are visited
    (:func:`_first_column`, :func:`_last_column`: the exact bounds widened by
    :data:`_COLUMN_SLACK`, which covers the float error of rows within 2^40 cells of the
    origin; farther rows, and rows with a radius that is not > 0, are UNSURE); a column
    outside meets neither ball exactly.  Rows start .. stop - 1."""
    m = c.shape[1] - 1
    lmax, hmax = 0.0, 0.0
    for j in range(m + 1):
        lmax = max(lmax, abs(lo[j]))
        hmax = max(hmax, h[j])
    col = np.empty(m, np.int64)
    first = np.empty(m, np.int64)
    last = np.empty(m, np.int64)
    for i in range(start, stop):
        a, b = s_a[i], s_b[i]
        cells = 0.0
        for j in range(m + 1):
            cells = max(cells, (abs(c[i, j]) + abs(lo[j]) + max(a, b)) / h[j])
        if not (a > 0 and b > 0 and cells < _NEAR_CELLS):  # NaN radii too
            out[i] = UNSURE
        else:
            out[i] = _same_row(c, i, a, b, lo, h, lmax, hmax, col, first, last)
