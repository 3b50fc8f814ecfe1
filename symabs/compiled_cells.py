"""The compiled kernel of the one Post rule's float part (:func:`symabs.cells._float_ranges`),
element by element in its order, so the values are the numpy path's bit for bit
(``tests/test_compiled_rk4.py``).  Self-contained: numba's cache of a function is renewed
only when its own file changes, so the kernels that call each other share a file
(:mod:`symabs.compiled_kernels`) and this one calls none of them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["float_ranges"]

_jit = njit(cache=True, error_model="numpy", nogil=True)

_U = 2.0**-53


@_jit
def _near(u, err):  # noqa: ANN001, ANN202
    """cells._near"""
    return abs(u - np.rint(u)) <= err


@_jit
def float_ranges(c, r, cols, lo, h, scale, k0, k1, amb):  # noqa: ANN001, ANN201, PLR0913
    """cells._float_ranges, element by element in its order (k0, k1, amb are outputs)."""
    C, Q = cols.shape[0], cols.shape[1]
    n = c.shape[1]
    m = n - 1
    lo_n, h_n = lo[m], h[m]
    for i in range(C):
        s = abs(r[i])
        S = scale[i]
        cn = c[i, m]
        tau = 64 * n * _U * S * S
        tol = 16 * _U * S
        v0 = (cn + s - lo_n) / h_n
        v1 = (cn - s - lo_n) / h_n
        err_v = 16 * _U * S / h_n + 4 * _U * (abs(v0) + abs(v1) + 1)
        for q in range(Q):
            d2 = 0.0
            ok = True
            amb_c = False
            for j in range(m):
                a = lo[j] + cols[i, q, j] * h[j]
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
                k0[i, q] = a0
                k1[i, q] = np.int64(math.floor(u1)) if rem >= 0 else a0 - 1
                amb[i, q] = abs(rem) <= tau or (rem > tau and (_near(u0, err_u)
                                                               or _near(u1, err_u)))  # fmt: skip
            else:
                a0 = np.int64(math.ceil(v0) - 1)
                k0[i, q] = a0
                k1[i, q] = np.int64(math.floor(v1)) if ok else a0 - 1
                amb[i, q] = amb_c or _near(v0, err_v) or _near(v1, err_v)
