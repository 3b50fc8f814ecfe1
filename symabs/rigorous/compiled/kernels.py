"""The numba kernels of :mod:`symabs.rigorous.compiled.rk4`: the operations of
:mod:`symabs.rigorous.integrate` and :mod:`symabs.rigorous.enclosures`, scalar by scalar, in their order.

Each function names the numpy function it repeats.  Intervals are (lo, hi) float pairs;
``_lo``/``_hi`` are :func:`symabs.rigorous.enclosures.outward` (``x -+ (|x| 2^-52 + 2^-1022)``),
``_min``/``_max`` are ``np.minimum``/``np.maximum`` (NaN wins).  A jet row of ``J`` holds
value, first and second derivative along the curve: ``J[i, 0:2]``, ``J[i, 2:4]``,
``J[i, 4:6]`` (lo, hi) per component; ``T[i]`` says whether node i has tangents (numpy's
``None``), ``K[i]`` its smoothness (``ok``), ``W[i]`` its width (1 or n).
"""

from __future__ import annotations

import math

import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

from .signed_cache import signed_jit

__all__ = ["validated_range"]

_C = 2.0**-52
_ETA = 2.0**-1022
_FLOOR = 2.0**-400  # integrate.RADIUS_FLOOR
_BALL_REL = 2.0**-46
_GROW = 1.0 + 2.0**-48
_NAN = np.nan
_INF = np.inf
_IMAX = np.iinfo(np.int64).max
CONST, POS, ADD, SUB, NEG, MUL, DIV, DOT, NORM, SAT, COMP, VEC = range(12)
_jit = signed_jit(error_model="numpy", nogil=True)  # njit(cache=True), content-checked
#: Inlined into the caller (numba IR inlining, the same operations in their order): a
#: call increments and decrements the reference count of every array it is passed or
#: unpacks (atomic, contended between threads), 40 % of a trial step of agent 4's table.
_inline = signed_jit(error_model="numpy", nogil=True, inline="always")


@intrinsic
def _borrow(typingctx, x):
    """``x`` (an array or a tuple) with its arrays' meminfo and parent NULL: no atomic reference
    counts (19 % of agent 4's trial step).  numba frees a variable after its last use, which
    may be this call: borrow only parameters, or what ``_keep`` uses last; return nothing
    borrowed (tests/test_compiled_borrow_rule.py checks the source)."""

    def strip(context, builder, ty, v):
        if isinstance(ty, types.Array):
            ary = context.make_array(ty)(context, builder, value=v)
            ary.meminfo = ary.parent = cgutils.get_null_value(ary.meminfo.type)  # both i8*
            return ary._getvalue()
        for k, t in enumerate(ty) if isinstance(ty, types.BaseTuple) else ():
            v = builder.insert_value(v, strip(context, builder, t, builder.extract_value(v, k)), k)
        return v

    return x(x), lambda context, builder, sig, args: strip(context, builder, sig.args[0], args[0])


@_jit
def _merged(wf):
    """hermite's test of a merged graded width, per entry of wf: frexp's mantissa is not 1/2
    (once per chunk; a libm call per sub-interval and trial step before)."""
    mg = np.empty(len(wf), dtype=np.bool_)
    for j in range(len(wf)):
        mg[j] = math.frexp(wf[j])[0] != 0.5
    return mg


@_jit
def _keep(x):
    """Nothing: a use of ``x`` that keeps it alive to here (see :func:`_borrow`)."""
    return None


@_jit
def _lo(x):
    return x - (abs(x) * _C + _ETA)


@_jit
def _hi(x):
    return x + (abs(x) * _C + _ETA)


@_jit
def _min(a, b):
    if a != a or b != b:
        return _NAN
    return a if a <= b else b


@_jit
def _max(a, b):
    if a != a or b != b:
        return _NAN
    return a if a >= b else b


@_jit
def _sqrt(x):
    if x != x or x < 0:
        return _NAN
    return math.sqrt(x)


@_jit
def _hull4(a, b, c, d):
    """(_min(_min(a, b), _min(c, d)), _max(_max(a, b), _max(c, d))) with one NaN test of the
    four (the nested tests repeat it on the pairs' results): the same values, ties included."""
    if a != a or b != b or c != c or d != d:
        return _NAN, _NAN
    ab, cd = (a if a <= b else b), (c if c <= d else d)
    AB, CD = (a if a >= b else b), (c if c >= d else d)
    return (ab if ab <= cd else cd), (AB if AB >= CD else CD)


@_jit
def _imul(al, ah, bl, bh):
    """interval_eval.imul"""
    lo, hi = _hull4(al * bl, al * bh, ah * bl, ah * bh)
    return _lo(lo), _hi(hi)


@_jit
def _idiv(al, ah, bl, bh):
    """interval_eval.idiv"""
    if bl <= 0 and bh >= 0:
        return -_INF, _INF
    lo, hi = _hull4(al / bl, al / bh, ah / bl, ah / bh)
    return _lo(lo), _hi(hi)


@_jit
def _isqr(al, ah):
    """interval_eval.isqr (through iabs)"""
    if al + ah != al + ah:
        ml = _NAN
    elif al >= 0:
        ml = al
    elif ah <= 0:
        ml = -ah
    else:
        ml = 0.0
    mh = _max(abs(al), abs(ah))
    return _max(_lo(ml * ml), 0.0), _hi(mh * mh)


@_jit
def _isqrt(al, ah):
    """interval_eval.isqrt"""
    if al < 0:
        return _NAN, _NAN
    return _max(_lo(_sqrt(al)), 0.0), _hi(_sqrt(ah))


# ----------------------------------------------------------------------------- jets
@_jit
def _comb(J, i, c, L, hx, xl, xh, hy, yl, yh, sign):
    """interval_eval._ta into J[i, L:L+2, c]: x + sign*y with None for a missing part."""
    if hy and sign < 0:
        yl, yh = -yh, -yl
    if not hx:
        J[i, L, c], J[i, L + 1, c] = yl, yh
    elif not hy:
        J[i, L, c], J[i, L + 1, c] = xl, xh
    else:
        J[i, L, c], J[i, L + 1, c] = _lo(xl + yl), _hi(xh + yh)


@_jit
def _jadd(J, T, K, W, x, y, i, sign, top):
    """interval_eval._jadd (sign -1: sub); tangents up to row ``top`` (2: first order)"""
    w = max(W[x], W[y])
    for c in range(w):
        cx = c if W[x] > 1 else 0
        cy = c if W[y] > 1 else 0
        if sign > 0:
            J[i, 0, c], J[i, 1, c] = _lo(J[x, 0, cx] + J[y, 0, cy]), _hi(J[x, 1, cx] + J[y, 1, cy])
        else:
            J[i, 0, c], J[i, 1, c] = _lo(J[x, 0, cx] - J[y, 1, cy]), _hi(J[x, 1, cx] - J[y, 0, cy])
        for L in range(2, top + 1, 2):
            xl, xh, yl, yh = J[x, L, cx], J[x, L + 1, cx], J[y, L, cy], J[y, L + 1, cy]
            _comb(J, i, c, L, T[x], xl, xh, T[y], yl, yh, sign)
    W[i], T[i], K[i] = w, T[x] or T[y], K[x] and K[y]


@_jit
def _jmul(J, T, K, W, a, b, i, top):
    """interval_eval._jmul (order 2)"""
    w = max(W[a], W[b])
    ha, hb = T[a], T[b]
    for c in range(w):
        ca = c if W[a] > 1 else 0
        cb = c if W[b] > 1 else 0
        al, ah, bl, bh = J[a, 0, ca], J[a, 1, ca], J[b, 0, cb], J[b, 1, cb]
        J[i, 0, c], J[i, 1, c] = _imul(al, ah, bl, bh)
        for L in range(2, top + 1, 2):
            xl = xh = yl = yh = 0.0
            if ha:
                xl, xh = _imul(bl, bh, J[a, L, ca], J[a, L + 1, ca])
            if hb:
                yl, yh = _imul(al, ah, J[b, L, cb], J[b, L + 1, cb])
            _comb(J, i, c, L, ha, xl, xh, hb, yl, yh, 1)
        if ha and hb and top == 4:
            pl, ph = _imul(J[a, 2, ca], J[a, 3, ca], J[b, 2, cb], J[b, 3, cb])
            pl, ph = _imul(2.0, 2.0, pl, ph)
            J[i, 4, c], J[i, 5, c] = _lo(J[i, 4, c] + pl), _hi(J[i, 5, c] + ph)
    W[i], T[i], K[i] = w, ha or hb, K[a] and K[b]


@_jit
def _jdiv(J, T, K, W, a, b, i, top):
    """interval_eval._jdiv (order 2)"""
    w = max(W[a], W[b])
    ha, hb = T[a], T[b]
    il, ih = _idiv(1.0, 1.0, J[b, 0, 0], J[b, 1, 0])  # 1/b (one value when b is a scalar)
    for c in range(w):
        ca = c if W[a] > 1 else 0
        cb = c if W[b] > 1 else 0
        bl, bh = J[b, 0, cb], J[b, 1, cb]
        ql, qh = _idiv(J[a, 0, ca], J[a, 1, ca], bl, bh)
        J[i, 0, c], J[i, 1, c] = ql, qh
        if not (ha or hb):
            continue
        if cb > 0:
            il, ih = _idiv(1.0, 1.0, bl, bh)
        tl = th = 0.0
        if hb:
            tl, th = _imul(ql, qh, J[b, 2, cb], J[b, 3, cb])
        _comb(J, i, c, 2, ha, J[a, 2, ca], J[a, 3, ca], hb, tl, th, -1)
        J[i, 2, c], J[i, 3, c] = _imul(il, ih, J[i, 2, c], J[i, 3, c])
        if top < 4:
            continue
        if hb:
            tl, th = _imul(J[i, 2, c], J[i, 3, c], J[b, 2, cb], J[b, 3, cb])
            tl, th = _imul(2.0, 2.0, tl, th)
        _comb(J, i, c, 4, ha, J[a, 4, ca], J[a, 5, ca], hb, tl, th, -1)
        if hb:
            tl, th = _imul(ql, qh, J[b, 4, cb], J[b, 5, cb])
            _comb(J, i, c, 4, True, J[i, 4, c], J[i, 5, c], True, tl, th, -1)
        J[i, 4, c], J[i, 5, c] = _imul(il, ih, J[i, 4, c], J[i, 5, c])
    W[i], T[i], K[i] = w, ha or hb, K[a] and K[b]


@_jit
def _jsum(J, T, K, W, x, i, top):
    """interval_eval._jsum (through _isum)"""
    for L in range(0, top + 1, 2):
        if L > 0 and not T[x]:
            break
        lo, hi = J[x, L, 0], J[x, L + 1, 0]
        for c in range(1, W[x]):
            lo, hi = _lo(lo + J[x, L, c]), _hi(hi + J[x, L + 1, c])
        J[i, L, 0], J[i, L + 1, 0] = lo, hi
    W[i], T[i], K[i] = 1, T[x], K[x]


@_jit
def _norm_value(J, W, x):
    """interval_eval._norm_value"""
    lo, hi = _isqr(J[x, 0, 0], J[x, 1, 0])
    for c in range(1, W[x]):
        sl, sh = _isqr(J[x, 0, c], J[x, 1, c])
        lo, hi = _lo(lo + sl), _hi(hi + sh)
    return _isqrt(_max(lo, 0.0), hi)


@_jit
def _jnorm(J, T, K, W, x, i, floor, use_floor, nl, nh, top):
    """interval_eval._jnorm (order 2) with the value (nl, nh) given"""
    if use_floor:
        nl, nh = _max(nl, floor), _max(nh, floor)
    J[i, 0, 0], J[i, 1, 0] = nl, nh
    W[i] = 1
    if not T[x]:
        T[i], K[i] = False, K[x]
        return
    w = W[x]
    y1l = y1h = sl = sh = 0.0
    for c in range(w):
        ul, uh = _idiv(J[x, 0, c], J[x, 1, c], nl, nh)
        ul, uh = _max(ul, -1.0), _min(uh, 1.0)
        pl, ph = _imul(ul, uh, J[x, 2, c], J[x, 3, c])
        ql = qh = 0.0
        if top == 4:
            ql, qh = _imul(J[x, 2, c], J[x, 3, c], J[x, 2, c], J[x, 3, c])
            rl, rh = _imul(J[x, 0, c], J[x, 1, c], J[x, 4, c], J[x, 5, c])
            ql, qh = _lo(ql + rl), _hi(qh + rh)
        if c == 0:
            y1l, y1h, sl, sh = pl, ph, ql, qh
        else:
            y1l, y1h = _lo(y1l + pl), _hi(y1h + ph)
            sl, sh = _lo(sl + ql), _hi(sh + qh)
    J[i, 2, 0], J[i, 3, 0] = y1l, y1h
    T[i], K[i] = True, K[x] and nl > 0
    if top < 4:
        return
    pl, ph = _imul(y1l, y1h, y1l, y1h)
    sl, sh = _lo(sl + -ph), _hi(sh + -pl)
    il, ih = _idiv(1.0, 1.0, nl, nh)
    J[i, 4, 0], J[i, 5, 0] = _imul(il, ih, sl, sh)


@_jit
def _select(J, T, K, W, m_in, m_out, a, b, i, top):
    """interval_eval._select (scalar masks)"""
    w = max(W[a], W[b])
    for c in range(w):
        ca = c if W[a] > 1 else 0
        cb = c if W[b] > 1 else 0
        for L in range(0, top + 1, 2):
            if L > 0 and not (T[a] or T[b]):
                break
            al, ah = (J[a, L, ca], J[a, L + 1, ca]) if (L == 0 or T[a]) else (0.0, 0.0)
            bl, bh = (J[b, L, cb], J[b, L + 1, cb]) if (L == 0 or T[b]) else (0.0, 0.0)
            if m_in:
                J[i, L, c], J[i, L + 1, c] = al, ah
            elif m_out:
                J[i, L, c], J[i, L + 1, c] = bl, bh
            else:
                J[i, L, c], J[i, L + 1, c] = _min(al, bl), _max(ah, bh)
    W[i], T[i] = w, T[a] or T[b]
    K[i] = K[a] if m_in else (K[b] if m_out else False)


@_jit
def _jsat(J, T, K, W, x, r, i, s, top):
    """interval_eval._jsat (order 2); rows s, s+1, s+2 are scratch.  Where the box is
    inside (|v| < r decided), the select takes x alone, so the outside branch is skipped."""
    pl, ph = _norm_value(J, W, x)
    rl, rh = J[r, 0, 0], J[r, 1, 0]
    inside, outside = ph < rl, pl > rh
    if inside:
        w = W[x]
        for c in range(w):
            for L in range(0, top + 2):
                J[i, L, c] = J[x, L, c] if (L < 2 or T[x]) else 0.0
        W[i], T[i], K[i] = w, T[x] or T[r], K[x]
    else:
        _jnorm(J, T, K, W, x, s, rl, True, pl, ph, top)
        _jdiv(J, T, K, W, x, s, s + 1, top)
        for c in range(W[s + 1]):
            J[s + 1, 0, c] = _max(J[s + 1, 0, c], -1.0)
            J[s + 1, 1, c] = _min(J[s + 1, 1, c], 1.0)
        _jmul(J, T, K, W, r, s + 1, s + 2, top)
        o = s + 2
        for c in range(W[o]):
            cx = c if W[x] > 1 else 0
            J[o, 0, c] = _max(J[o, 0, c], _min(J[x, 0, cx], 0.0))
            J[o, 1, c] = _min(J[o, 1, c], _max(J[x, 1, cx], 0.0))
        _select(J, T, K, W, False, outside, x, o, i, top)
    if not rl > 0:
        for c in range(W[i]):
            J[i, 0, c], J[i, 1, c] = _NAN, _NAN


@_jit
def _jets(op, A_, B_, Kk, vargs, cj, cok, J, T, K, W, N, n, cur, top):
    """interval_eval._ev over the tape; cur (6, A, n): x lo/hi, x' lo/hi, x'' lo/hi;
    tangents to row ``top`` (4: second order, 2: first order only)."""
    for i in range(N):
        o = op[i]
        if o == CONST:
            for c in range(W[i]):
                J[i, 0, c], J[i, 1, c] = cj[i, 0, c], cj[i, 1, c]
            K[i] = cok[i]
        elif o == POS:
            r = Kk[i]
            for c in range(n):
                for L in range(top + 2):
                    J[i, L, c] = cur[L, r, c]
            K[i] = True
        elif o == ADD:
            _jadd(J, T, K, W, A_[i], B_[i], i, 1, top)
        elif o == SUB:
            _jadd(J, T, K, W, A_[i], B_[i], i, -1, top)
        elif o == NEG:
            x = A_[i]
            for c in range(W[x]):
                for L in range(0, top + 1, 2):
                    if L == 0 or T[x]:
                        J[i, L, c], J[i, L + 1, c] = -J[x, L + 1, c], -J[x, L, c]
            K[i] = K[x]
        elif o == MUL:
            _jmul(J, T, K, W, A_[i], B_[i], i, top)
        elif o == DIV:
            _jdiv(J, T, K, W, A_[i], B_[i], i, top)
        elif o == DOT:
            _jmul(J, T, K, W, A_[i], B_[i], N, top)
            _jsum(J, T, K, W, N, i, top)
        elif o == NORM:
            nl, nh = _norm_value(J, W, A_[i])
            _jnorm(J, T, K, W, A_[i], i, 0.0, False, nl, nh, top)
        elif o == SAT:
            _jsat(J, T, K, W, A_[i], B_[i], i, N, top)
        elif o == COMP:
            x, q = A_[i], Kk[i]
            for L in range(top + 2):
                if L < 2 or T[x]:
                    J[i, L, 0] = J[x, L, q]
            K[i] = K[x]
        else:  # VEC
            ok = True
            for c in range(W[i]):
                p = vargs[Kk[i] + c]
                for L in range(top + 2):
                    J[i, L, c] = J[p, L, 0] if (L < 2 or T[p]) else 0.0
                ok = ok and K[p]
            K[i] = ok


@_inline
def _along(prog, J, T, K, W, cur, g, top):
    """integrate.expression_field.along: g (6, A, n) = G, G1, G2 (lo, hi) (G2 only for
    ``top = 4``); returns ``smooth``."""
    op, A_, B_, Kk, vargs, cj, cok, roots, rows, n = prog
    _jets(op, A_, B_, Kk, vargs, cj, cok, J, T, K, W, len(op) - 6, n, cur, top)
    g[:] = 0.0
    ok = True
    for j in range(len(roots)):
        rt, row = roots[j], rows[j]
        for c in range(n):
            cc = c if W[rt] > 1 else 0
            for L in range(top + 2):
                if L < 2 or T[rt]:
                    g[L, row, c] = J[rt, L, cc]
        ok = ok and K[rt]
    return ok


# ----------------------------------------------------------------------------- floats
@_inline
def _field(prog, F, X, out):
    """ReferenceSystem.rhs / Expression.evaluate: F (rows, 4) scratch; out (A, n)."""
    op, A_, B_, Kk, vargs, cf, W, roots, rows, n = prog
    for i in range(len(op) - 6):
        o = op[i]
        w = W[i]
        if o == CONST:
            for c in range(w):
                F[i, c] = cf[i, c]
        elif o == POS:
            for c in range(n):
                F[i, c] = X[Kk[i], c]
        elif o == NEG:
            for c in range(w):
                F[i, c] = -F[A_[i], c]
        elif o == COMP:
            F[i, 0] = F[A_[i], Kk[i]]
        elif o == VEC:
            for c in range(w):
                F[i, c] = F[vargs[Kk[i] + c], 0]
        elif o == NORM:
            a = A_[i]
            s = F[a, 0] * F[a, 0]
            for c in range(1, W[a]):
                s = s + F[a, c] * F[a, c]
            F[i, 0] = math.sqrt(s)
        elif o == SAT:
            a, r = A_[i], B_[i]
            s = F[a, 0] * F[a, 0]
            for c in range(1, W[a]):
                s = s + F[a, c] * F[a, c]
            nv = math.sqrt(s)
            rr = F[r, 0]
            scale = 1.0 if nv < rr else rr / (1.0 if nv == 0 else nv)
            for c in range(w):
                F[i, c] = F[a, c] * scale
        else:
            a, b = A_[i], B_[i]
            wab = max(W[a], W[b])
            for c in range(wab):
                x = F[a, c if W[a] > 1 else 0]
                y = F[b, c if W[b] > 1 else 0]
                if o == ADD:
                    F[i, c] = x + y
                elif o == SUB:
                    F[i, c] = x - y
                elif o == MUL or o == DOT:
                    F[i, c] = x * y
                else:
                    F[i, c] = x / y
            if o == DOT:
                s = F[i, 0]
                for c in range(1, wab):
                    s = s + F[i, c]
                F[i, 0] = s
    out[:] = 0.0
    for j in range(len(roots)):
        rt = roots[j]
        for c in range(n):
            out[rows[j], c] = F[rt, c if W[rt] > 1 else 0]


# ----------------------------------------------------------------------------- defect
@_inline
def _row_norm(Z, il, ih, A, n, diff):
    """integrate._agent_norm of ``(Z[il], Z[ih])`` (of (hi - lo, hi - lo) when diff), read in
    place (a view of a work array costs a reference-count increment and decrement)."""
    best = -_INF
    for a in range(A):
        s = 0.0
        for c in range(n):
            lo, hi = Z[il, a, c], Z[ih, a, c]
            x, y = (hi - lo, hi - lo) if diff else (lo, hi)
            mm = _max(abs(x), abs(y))
            sq = _hi(mm * mm)
            s = sq if c == 0 else _hi(s + sq)
        v = _hi(_sqrt(s))
        best = _max(best, v) if a > 0 else v
    return best


@_jit
def _ball(c1, x1, c2, x2, c3, x3, c4, x4):
    """integrate._ball of up to four terms (c4 = nan: three terms) as (lo, hi, mag)."""
    t = c1 * x1
    mid, mag = t, abs(t)
    t = c2 * x2
    mid, mag = mid + t, mag + abs(t)
    t = c3 * x3
    mid, mag = mid + t, mag + abs(t)
    if c4 == c4:
        t = c4 * x4
        mid, mag = mid + t, mag + abs(t)
    rad = mag * _BALL_REL + _FLOOR
    return mid, rad


@_inline
def _defect(prog, J, T, K, W, cur, box, g, gb, y3, Y0, S0, Y1, S1, hh, theta, wf, mg):
    """hermite._defect_integral for one configuration: (integral bound, rounding part, some
    sub-interval not smooth); sub-interval j has width hh wf[j], rounded up where mg[j].  The
    work arrays come one by one (not in a tuple unpacked per call: see :func:`_row_norm`)."""
    A, n = Y0.shape
    inv = 1.0 / hh
    inv2 = inv * inv
    for a in range(A):
        for c in range(n):
            D = Y1[a, c] - Y0[a, c]
            mid, rad = _ball(
                -12.0 * (inv2 * inv), D, 6.0 * inv2, S0[a, c], 6.0 * inv2, S1[a, c], _NAN, 0.0
            )
            y3[0, a, c], y3[1, a, c] = _lo(mid - rad), _hi(mid + rad)
            y3[2, a, c] = _hi(abs(mid) + rad)
    intg = rnd = 0.0
    rough = False
    for j in range(len(wf)):
        w = hh * wf[j]
        if mg[j]:  # a merged graded width (_merged): rounded up
            w = _hi(w)
        half, eighth, cube = 0.5 * w, 0.125 * w * w, w * w * w / 48.0
        w2, w3 = _hi(_hi(w * w) * 0.25), _hi(_hi(_hi(w * w) * w) / 24.0)
        a0, b0, c0 = theta[0, j], theta[1, j], theta[2, j]
        a1, b1, c1 = theta[3, j], theta[4, j], theta[5, j]
        a2, b2, c2 = theta[6, j], theta[7, j], theta[8, j]
        for a in range(A):
            for c in range(n):
                D = Y1[a, c] - Y0[a, c]
                ym, yr = _ball(1.0, Y0[a, c], a0, D, hh * b0, S0[a, c], hh * c0, S1[a, c])
                vm, vr = _ball(a1 * inv, D, b1, S0[a, c], c1, S1[a, c], _NAN, 0.0)
                am, ar = _ball(a2 * inv2, D, b2 * inv, S0[a, c], c2 * inv, S1[a, c], _NAN, 0.0)
                cur[0, a, c], cur[1, a, c] = _lo(ym - yr), _hi(ym + yr)
                cur[2, a, c], cur[3, a, c] = _lo(vm - vr), _hi(vm + vr)
                cur[4, a, c], cur[5, a, c] = _lo(am - ar), _hi(am + ar)
                m_v, m_a, m_3 = _hi(abs(vm) + vr), _hi(abs(am) + ar), y3[2, a, c]
                r = (((yr + half * m_v) + eighth * m_a) + cube * m_3) * _GROW + _FLOOR
                box[0, a, c], box[1, a, c] = _lo(ym - r), _hi(ym + r)
                r = ((vr + half * m_a) + eighth * m_3) * _GROW + _FLOOR
                box[2, a, c], box[3, a, c] = _lo(vm - r), _hi(vm + r)
                r = (ar + half * m_3) * _GROW + _FLOOR
                box[4, a, c], box[5, a, c] = _lo(am - r), _hi(am + r)
        _along(prog, J, T, K, W, cur, g, 2)
        smooth = _along(prog, J, T, K, W, box, gb, 4)
        # d0 = vs - G (in cur[0:2]), d1 = acs - G1 (cur[2:4]), aT - GT1, y3 - GT2 (box)
        for a in range(A):
            for c in range(n):
                vl, vh, al, ah = cur[2, a, c], cur[3, a, c], cur[4, a, c], cur[5, a, c]
                cur[0, a, c], cur[1, a, c] = _lo(vl - g[1, a, c]), _hi(vh - g[0, a, c])
                cur[2, a, c], cur[3, a, c] = _lo(al - g[3, a, c]), _hi(ah - g[2, a, c])
                tl, th = box[4, a, c], box[5, a, c]
                box[0, a, c], box[1, a, c] = _lo(tl - gb[3, a, c]), _hi(th - gb[2, a, c])
                box[2, a, c] = _lo(y3[0, a, c] - gb[5, a, c])
                box[3, a, c] = _hi(y3[1, a, c] - gb[4, a, c])
        first = _hi(w * _row_norm(cur, 0, 1, A, n, False))
        bb1 = _hi(w2 * _row_norm(box, 0, 1, A, n, False))
        bb2 = _hi(
            _hi(w2 * _row_norm(cur, 2, 3, A, n, False))
            + _hi(w3 * _row_norm(box, 2, 3, A, n, False))
        )
        if not smooth:
            bb2, rough = _INF, True
        best = _NAN if (bb1 != bb1 or bb2 != bb2) else _min(bb1, bb2)
        per = _hi(first + best)
        rd = _hi(w * _row_norm(cur, 0, 1, A, n, True))
        intg = per if j == 0 else _hi(intg + per)
        rnd = rd if j == 0 else _hi(rnd + rd)
    return intg, rnd, rough


# ----------------------------------------------------------------------------- driver
@_inline
def _finite(Y):
    """Every entry of Y (A, n) is finite (read in place: no flattened view)."""
    A, n = Y.shape
    for a in range(A):
        for q in range(n):
            if not math.isfinite(Y[a, q]):
                return False
    return True


@_inline
def _copy(dst, src):
    """dst[:] = src for (A, n) arrays, element by element (no slice views)."""
    A, n = src.shape
    for a in range(A):
        for q in range(n):
            dst[a, q] = src[a, q]


@_inline
def _rk4_stage(Z, Y, c, k):
    """Z = Y + c k (integrate._rk4_step's stage states, c = 0.5 h or h)"""
    A, n = Y.shape
    for a in range(A):
        for q in range(n):
            Z[a, q] = Y[a, q] + c * k[a, q]


@_inline
def _rk4_node(pf, F, Z, Y, S, k2, k3, k4, Y1, S1, h):
    """hermite._rk4_node: one RK4 step of h from (Y, S) into (Y1, S1 = F(Y1))"""
    _rk4_stage(Z, Y, 0.5 * h, S)
    _field(pf, F, Z, k2)
    _rk4_stage(Z, Y, 0.5 * h, k2)
    _field(pf, F, Z, k3)
    _rk4_stage(Z, Y, h, k3)
    _field(pf, F, Z, k4)
    h6 = h / 6
    A, n = Y.shape
    for a in range(A):
        for q in range(n):
            Y1[a, q] = Y[a, q] + h6 * (S[a, q] + 2 * k2[a, q] + 2 * k3[a, q] + k4[a, q])
    _field(pf, F, Y1, S1)


@_inline
def _branches(pf, F, X, out, M):
    """events.branch_function: M[i] = (|v| < r) of every sat node i at X, from the float
    values of the interpreted field (F); an estimate, compared for equality only."""
    _field(pf, F, X, out)
    op, A_, B_, W = pf[0], pf[1], pf[2], pf[6]
    for i in range(len(op) - 6):
        if op[i] == SAT:
            a = A_[i]
            s = F[a, 0] * F[a, 0]
            for c in range(1, W[a]):
                s = s + F[a, c] * F[a, c]
            M[i] = math.sqrt(s) < F[B_[i], 0]


@_jit
def _locate(pf, F, Z, out, M0, M1, Y, S, Y1, S1, h, coef, K):
    """events.locate for one configuration: j in 1 .. 2^K - 1, or 0 (the same branches at
    both ends); Z, out, M0, M1 are scratch."""
    _branches(pf, F, Y, out, M0)
    _branches(pf, F, Y1, out, M1)
    if not (M0 != M1).any():
        return 0
    lo, hi = 0, 1 << K
    A, n = Y.shape
    for _ in range(K):
        mid = (lo + hi) // 2
        a0, b0, c0 = coef[mid, 0], coef[mid, 1], coef[mid, 2]
        for a in range(A):
            for q in range(n):
                D = Y1[a, q] - Y[a, q]
                Z[a, q] = 1.0 * Y[a, q] + a0 * D + (h * b0) * S[a, q] + (h * c0) * S1[a, q]
        _branches(pf, F, Z, out, M1)
        if (M0 != M1).any():
            hi = mid
        else:
            lo = mid
    return min(hi, (1 << K) - 1)


@_inline
def _event_end(Ec, i1, i2, j, d, tb, P2):
    """events.event_pieces' end: (I = up(I1 + I2), inf where not finite; the error bound at
    the end of the pieces of lengths j and 2^K - j of a level-d step from the bound Ec)."""
    eLev = tb[2]
    Ec = _hi(eLev[d, len(eLev[0]) - 1 - j] * _hi(_hi(eLev[d, j] * _hi(Ec + i1)) + i2))
    total = _hi(i1 + i2)
    return (total if math.isfinite(total) and _finite(P2) else _INF), Ec


@_inline
def _work(pj, pf, A, n, rows, wf, tb):
    """The work arrays of :func:`_chunk` (made in it: inlined) and the _merged flags of the
    step's and the event pieces' sub-interval widths."""
    return (np.zeros((rows, 6, 4)), pj[-1].copy(), np.ones(rows, dtype=np.bool_), pf[6].copy(),
            np.empty((6, A, n)), np.empty((6, A, n)), np.empty((6, A, n)), np.empty((6, A, n)),
            np.empty((3, A, n)), np.zeros((rows, 4)), np.zeros(rows, np.bool_),
            np.zeros(rows, np.bool_), np.empty((A, n)), np.empty((A, n)), np.empty((A, n)),
            np.empty((A, n)), np.empty((A, n)), np.empty((A, n)), np.empty((A, n)),
            np.empty((A, n)), np.empty((A, n)), np.empty((A, n)), np.empty((A, n)),
            np.empty((A, n)), _merged(wf), _merged(tb[4]), _merged(tb[6]))  # fmt: skip


@_jit
def _chunk(pj, pf, X0, e0, out, lo, hi, sc, tabs, tb):
    """integrate._run / _advance for configurations lo..hi-1 (into out = X, E, nacc, tries):
    the loop over them here, the work arrays made once, the step's functions
    inlined (:data:`_inline`), every array :func:`_borrow`-ed (no reference counts in the loop).
    Events (``kb`` bits, tables ``tb``) as events.try_events: the trial step (stage 0) and the
    two pieces (1, 2) share one RK4 node and defect bound (inlined thrice: 5x the compile)."""
    X, E, nacc, tries = _borrow(out)  # _borrow: no reference counts in the loops below
    hf, hq1, share, D, cap, total, kb = sc
    eL, theta, wf, stop = _borrow(tabs)
    tb, pf, X0, e0, pjet = _borrow(tb), _borrow(pf), _borrow(X0), _borrow(e0), _borrow(pj[:-1])
    coef, hev, thA, wfA, thB, wfB = tb[0], tb[1], tb[3], tb[4], tb[5], tb[6]
    A, n, rows = X0.shape[1], X0.shape[2], len(pj[0])
    own = _work(pj, pf, A, n, rows, wf, tb)  # owned here, borrowed below
    J, T, K, W, cur, box, g, gb, y3, F, M0, M1, S, k2, k3, k4, Z, Y1, S1, Y = _borrow(own[:20])
    P0, P1, P2, P3, mg0, mgA, mgB = _borrow(own[20:])
    for cc in range(lo, hi):
        if stop[0] != 0:  # rk4.request_stop (a SIGTERM or SIGINT): rows from cc on not made
            break
        for a in range(A):
            for q in range(n):
                Y[a, q] = X0[cc, a, q]
        _field(pf, F, Y, S)
        Ec = e0[cc]
        pos = lev = nac = tri = 0
        while pos < total:
            tri += 1
            d = lev
            spent = tri >= cap
            scale = 1.0 / (1 << d)  # 2^-d exactly (d < 62), as math.ldexp(1.0, -d)
            h, budget = hf * scale, share * scale
            stage, j, take, i1, E2 = 0, 0, False, 0.0, 0.0
            intg, rnd, rough, ok, refinable = 0.0, 0.0, False, False, False
            while True:
                Yi, Si, Yo, So = (Y, S, Y1, S1) if stage == 0 else (
                    (Y, S, P0, P1) if stage == 1 else (P0, P1, P2, P3))  # fmt: skip
                u = j if stage == 1 else len(coef) - 1 - j
                hs, hh = (h, hq1 * scale) if stage == 0 else (hev[0, u] * scale, hev[2, u] * scale)
                th, ws, mg = (theta, wf, mg0) if stage == 0 else (
                    (thA, wfA, mgA) if stage == 1 else (thB, wfB, mgB))  # fmt: skip
                _rk4_node(pf, F, Z, Yi, Si, k2, k3, k4, Yo, So, hs)
                got = _defect(pjet, J, T, K, W, cur, box, g, gb, y3, Yi, Si, Yo, So, hh, th, ws, mg)
                if stage == 0:
                    intg, rnd, rough = got
                    ok = math.isfinite(intg) and _finite(Y1)
                    refinable = rnd <= 0.5 * intg and d < D and not spent
                    if kb > 0 and ok and rough and intg > budget:
                        j = _locate(pf, F, Z, k2, M0, M1, Y, S, Y1, S1, h, coef, kb)
                    if j > 0:
                        tri, stage = tri + 2, 1
                        continue
                    break
                if stage == 1:
                    i1, stage = got[0], 2
                    continue
                I2, E2 = _event_end(Ec, i1, got[0], j, d, tb, P2)
                if I2 < intg and (I2 <= budget or not refinable):
                    take, intg = True, I2
                    _copy(Y1, P2)
                    _copy(S1, P3)
                break
            if ok and intg > budget and refinable:
                lev += 1
                continue
            Ec = E2 if take else _hi(eL[d] * _hi(Ec + intg))
            _copy(Y, Y1)
            _copy(S, S1)
            pos += 1 << (D + kb - d)
            nac += 2 if take else 1
            if not ok:
                Ec = _INF
                pos = _IMAX
            elif d > 0 and (8 * intg < budget or spent) and pos % (1 << (D + kb - d + 1)) == 0:
                lev -= 1
        for a in range(A):
            for q in range(n):
                X[cc, a, q] = Y[a, q]
        E[cc], nacc[cc], tries[cc] = Ec, nac, tri
    _keep(own)  # own, the arrays borrowed above, lives to here


@_jit
def validated_range(tape, X0, e0, out, lo, hi, sc, tabs, tb):
    """compiled_rk4.run: the configurations lo..hi-1 of X0 (C, A, n); releases the GIL,
    so threads run ranges in parallel.  ``tape``: the Program's arrays; ``out = (X, E,
    nacc, tries)``; ``sc = (hf, hq1, share, D, cap, total, events)``; ``tabs = (eL, theta,
    wf, stop)`` (``stop[0] != 0`` ends the loop before its next configuration); ``tb``: the
    event tables (events.EventTables as arrays)."""
    op, a, b, k, width, has_t, vargs, cf, cj, cok, roots, rows = tape
    n = X0.shape[2]
    pj = (op, a, b, k, vargs, cj, cok, roots, rows, n, has_t)
    pf = (op, a, b, k, vargs, cf, width, roots, rows, n)
    _chunk(pj, pf, X0, e0, out, lo, hi, sc, tabs, tb)


# ----------------------------------------------------------------------------- closed loop
@_jit
def _loop_rhs(pf, F, X, out, zi, fi, law):
    """control._loop_field's rhs at one stage (the plain field when ``law`` has no
    controlled rows): the tape's field, the exogenous velocities, then per controlled row
    k = f_ref - f + c + zeta w, the peak |k| updated as np.maximum does (a NaN operand is
    returned as it is, its sign bit too), f + k."""
    ctrl, f_ref, zeta, c, w, exo, exo_v, peak = law
    _field(pf, F, X, out)
    n = X.shape[1]
    for e in range(len(exo)):
        for q in range(n):
            out[exo[e], q] = exo_v[e, q]
    for g in range(len(ctrl)):
        r = ctrl[g]
        s = 0.0
        for q in range(n):
            f_act = out[r, q]
            k = f_ref[fi, g, q] - f_act + c[g, q] + zeta[zi, g] * w[g, q]
            s = k * k if q == 0 else s + k * k
            out[r, q] = f_act + k
        v, p = math.sqrt(s), peak[g]
        peak[g] = p if (p >= v or p != p) else v  # np.maximum: the first NaN, as is


@_jit
def dense_rk4(op, a, b, k, width, vargs, cf, roots, rows, n, X0, h, zi, fi, law, X, path):
    """integrate.rk4(..., dense=True) of the tape's field (with the closed-loop law
    ``law``, see :func:`_loop_rhs`) from X0 (R, n), ``len(zi)`` steps of h; zi, fi (steps,
    3): the zeta and f_ref rows of the stage times t, t + h/2, t + h.  X receives the end
    state, path (2 steps + 1, R, n) the dense states, in rk4's order of operations."""
    pf = (op, a, b, k, vargs, cf, width, roots, rows, n)
    R = X0.shape[0]
    F = np.zeros((len(op), 4))
    k1, k2, k3 = np.empty((R, n)), np.empty((R, n)), np.empty((R, n))
    k4, Z = np.empty((R, n)), np.empty((R, n))
    X[:] = X0
    path[0] = X0
    half, h6 = 0.5 * h, h / 6
    for j in range(len(zi)):
        _loop_rhs(pf, F, X, k1, zi[j, 0], fi[j, 0], law)
        _rk4_stage(Z, X, half, k1)
        _loop_rhs(pf, F, Z, k2, zi[j, 1], fi[j, 1], law)
        _rk4_stage(Z, X, half, k2)
        _loop_rhs(pf, F, Z, k3, zi[j, 1], fi[j, 1], law)
        _rk4_stage(Z, X, h, k3)
        _loop_rhs(pf, F, Z, k4, zi[j, 2], fi[j, 2], law)
        for r in range(R):
            for q in range(n):
                s = 5 * k1[r, q] + 4 * k2[r, q] + 4 * k3[r, q] - k4[r, q]
                path[2 * j + 1, r, q] = X[r, q] + h * s / 24
                X[r, q] = X[r, q] + h6 * (k1[r, q] + 2 * k2[r, q] + 2 * k3[r, q] + k4[r, q])
        path[2 * j + 2] = X


@_jit
def lattice_error(X0, k, olo, ohi, slo, shi, out):
    """integrate.lattice_error per configuration (out receives it), in its order."""
    C, A, n = X0.shape
    dev = np.empty((1, A, n))
    for i in range(C):
        for a in range(A):
            for q in range(n):
                p1, p2 = k[i, a, q] * slo[q], k[i, a, q] * shi[q]
                lo = _lo(_min(_min(p1, p2), _min(p1, p2)))
                hi = _hi(_max(_max(p1, p2), _max(p1, p2)))
                plo, phi = _lo(olo[q] + lo), _hi(ohi[q] + hi)
                x = X0[i, a, q]
                dev[0, a, q] = _max(_hi(abs(x - plo)), _hi(abs(phi - x)))
        out[i] = _row_norm(dev, 0, 0, A, n, False)
