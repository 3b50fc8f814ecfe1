"""Enclosures of dynamics expressions (general:feedback:law) with their Clarke Jacobians
or their time derivatives along a curve -- the rigorous core of the defect bound of the
reference trajectories (Definition 3.4) in :mod:`symabs.rigorous.integrate` -- built from the
outward-rounded interval arithmetic of :mod:`symabs.rigorous.interval_arithmetic` (whose premises
they inherit: IEEE 754 binary64 and the libm premise L; its public names are re-exported
here).

Non-smooth operations contribute the hull of their one-sided derivatives, a superset
of Clarke's generalised Jacobian: ``sat(v, r)`` ``I`` inside (``|v| < r``),
``(r/|v|)(I - u u^T)`` outside, the hull of both on a box straddling ``|v| = r``;
``norm`` at 0 entries in ``[-1, 1]``; ``abs``, ``min``, ``max`` the hull when sign or
order is undecided.  By Clarke's chain and sum rules (Clarke 1983, Thms 2.3.3, 2.6.6)
the result contains the generalised Jacobian of the whole expression on the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..spec.expressions import Expression
from ..spec.tree import Node, Op
from .interval_arithmetic import (
    _HALF_PI_HI,
    LIBM_ABS,
    LIBM_REL,
    Pair,
    _clip,
    _ilog,
    _imono,
    _ipow,
    _isin,
    _isum,
    _itan,
    enclose_fraction,
    iabs,
    iadd,
    idiv,
    imul,
    ineg,
    isqr,
    isqrt,
    isub,
    norm_upper,
    outward,
    round_up,
)

__all__ = [
    "LIBM_REL",
    "LIBM_ABS",
    "outward",
    "round_up",
    "enclose_fraction",
    "iadd",
    "isub",
    "imul",
    "idiv",
    "norm_upper",
    "Enclosure",
    "enclose_expression",
]


# --------------------------------------------------------------------------- jets
# A node value is a jet: the interval value v (..., k), tangents t1 (first derivative
# along P directions, (..., k, P)) and, for P = 1 only, t2 (second derivative along the
# curve), plus ``ok``: where every non-smooth operation below it is decided on the box
# (then the expression is C^2 near the box and t2 is meaningful).  None = zero tangent.
class _J:
    __slots__ = ("v", "t1", "t2", "ok")

    def __init__(self, v: Pair, t1: Pair | None = None, t2: Pair | None = None, ok: Any = True):
        self.v, self.t1, self.t2, self.ok = v, t1, t2, ok


def _col(p: Pair) -> Pair:
    return p[0][..., None], p[1][..., None]


def _ts(s: Pair, t: Pair | None) -> Pair | None:
    """Scale tangents (..., k, P) by a value interval (..., k)."""
    return None if t is None else imul(_col(s), t)


def _ta(a: Pair | None, b: Pair | None, sign: int = 1) -> Pair | None:
    if b is not None and sign < 0:
        b = ineg(b)
    if a is None:
        return b
    return a if b is None else iadd(a, b)


def _tt(a: Pair | None, b: Pair | None, k: float = 1.0) -> Pair | None:
    """k * a * b for tangents (P = 1)."""
    if a is None or b is None:
        return None
    p = imul(a, b)
    return p if k == 1.0 else imul((k, k), p)


def _chain(x: _J, val: Pair, order: int, d1: Any, d2: Any) -> _J:
    """y = f(x) with f' = d1(), f'' = d2() (called only when needed)."""
    if x.t1 is None or order == 0:
        return _J(val, ok=x.ok)
    f1 = d1()
    t2 = _ta(_ts(d2(), _tt(x.t1, x.t1)), _ts(f1, x.t2)) if order >= 2 else None
    return _J(val, _ts(f1, x.t1), t2, x.ok)


def _and(a: Any, b: Any) -> Any:
    if a is True:
        return b
    return a if b is True else a & b


def _sel(m_in: Any, m_out: Any, a: Pair | None, b: Pair | None, extra: int = 0) -> Pair | None:
    """a where m_in, b where m_out, else the hull (masks (..., 1) get ``extra`` axes)."""
    if a is None and b is None:
        return None
    z = (0.0, 0.0)
    a, b = a or z, b or z
    for _ in range(extra):
        m_in, m_out = m_in[..., None], m_out[..., None]
    lo, hi = np.minimum(a[0], b[0]), np.maximum(a[1], b[1])
    return (
        np.where(m_in, a[0], np.where(m_out, b[0], lo)),
        np.where(m_in, a[1], np.where(m_out, b[1], hi)),
    )


def _select(m_in: Any, m_out: Any, a: _J, b: _J) -> _J:
    """Branch a on m_in, b on m_out, the Clarke hull (not smooth) where undecided."""
    ok = np.where(m_in, a.ok, np.where(m_out, b.ok, False))
    return _J(
        _sel(m_in, m_out, a.v, b.v),  # type: ignore[arg-type]
        _sel(m_in, m_out, a.t1, b.t1, 1),
        _sel(m_in, m_out, a.t2, b.t2, 1),
        ok,
    )


def _jsum(x: _J) -> _J:
    """Sum over the component axis."""
    t1 = None if x.t1 is None else _isum(x.t1, -2)
    return _J(_isum(x.v), t1, None if x.t2 is None else _isum(x.t2, -2), x.ok)


def _jmul(a: _J, b: _J, order: int) -> _J:
    t1 = _ta(_ts(b.v, a.t1), _ts(a.v, b.t1)) if order else None
    t2 = None
    if order >= 2:
        t2 = _ta(_ta(_ts(b.v, a.t2), _ts(a.v, b.t2)), _tt(a.t1, b.t1, 2.0))
    return _J(imul(a.v, b.v), t1, t2, _and(a.ok, b.ok))


def _jdiv(a: _J, b: _J, order: int) -> _J:
    q = idiv(a.v, b.v)
    if order == 0 or (a.t1 is None and b.t1 is None):
        return _J(q, ok=_and(a.ok, b.ok))
    inv = idiv((1.0, 1.0), b.v)
    q1 = _ts(inv, _ta(a.t1, _ts(q, b.t1), -1))
    q2 = None
    if order >= 2:
        q2 = _ts(inv, _ta(_ta(a.t2, _tt(q1, b.t1, 2.0), -1), _ts(q, b.t2), -1))
    return _J(q, q1, q2, _and(a.ok, b.ok))


def _unit_clip(p: Pair) -> Pair:
    return _clip(p, 0.0, 1.0)


_ONE = (1.0, 1.0)
# name: (value, f'(x), f''(x)) as functions of the argument a and the value y
_F1 = {
    "sin": (lambda a: _isin(a), lambda a, y: _isin(a, True), lambda a, y: ineg(y)),
    "cos": (lambda a: _isin(a, True), lambda a, y: ineg(_isin(a)), lambda a, y: ineg(y)),
    "tan": (
        _itan,
        lambda a, y: iadd(_ONE, isqr(y)),
        lambda a, y: imul((2.0, 2.0), imul(y, iadd(_ONE, isqr(y)))),
    ),
    "exp": (lambda a: _imono(np.exp, a, 0.0), lambda a, y: y, lambda a, y: y),
    "log": (_ilog, lambda a, y: idiv(_ONE, a), lambda a, y: ineg(isqr(idiv(_ONE, a)))),
    "sqrt": (
        isqrt,
        lambda a, y: idiv((0.5, 0.5), y),
        lambda a, y: imul((-2.0, -2.0), _icube(idiv((0.5, 0.5), y))),
    ),
    "tanh": (
        lambda a: _imono(np.tanh, a, -1.0, 1.0),
        lambda a, y: _unit_clip(isub(_ONE, isqr(y))),
        lambda a, y: imul((-2.0, -2.0), imul(y, _unit_clip(isub(_ONE, isqr(y))))),
    ),
    "atan": (
        lambda a: _imono(np.arctan, a, -_HALF_PI_HI, _HALF_PI_HI),
        lambda a, y: _unit_clip(idiv(_ONE, iadd(_ONE, isqr(a)))),
        lambda a, y: imul((-2.0, -2.0), imul(a, isqr(idiv(_ONE, iadd(_ONE, isqr(a)))))),
    ),
}


def _f1_jet(name: str, x: _J, order: int) -> _J:
    """Elementwise functions with their first and second derivatives (abs: Clarke hull
    [-1, 1] where the sign is undecided)."""
    a = x.v
    if name == "abs":
        flip = _J(ineg(a), _ta(None, x.t1, -1), _ta(None, x.t2, -1))
        out = _select(a[0] > 0, a[1] < 0, x, flip)
        return _J(iabs(a), out.t1, out.t2, _and(x.ok, out.ok))
    f, d1, d2 = _F1[name]
    y = f(a)
    return _chain(x, y, order, lambda: d1(a, y), lambda: d2(a, y))


def _icube(a: Pair) -> Pair:
    return imul(a, isqr(a))


def _jpow(x: _J, e: _J, order: int) -> _J:
    lo, hi = float(np.min(e.v[0])), float(np.max(e.v[1]))
    val = _ipow(x.v, e.v)
    thin = lo == hi and lo.is_integer()

    def shifted(k: int) -> Pair:
        if thin:
            return np.array([lo - k]), np.array([lo - k])
        return isub(e.v, (float(k), float(k)))

    d1 = lambda: imul(e.v, _ipow(x.v, shifted(1)))  # noqa: E731
    d2 = lambda: imul(imul(e.v, shifted(1)), _ipow(x.v, shifted(2)))  # noqa: E731
    return _chain(x, val, order, d1, d2)


def _norm_value(x: _J) -> Pair:
    lo, hi = _isum(isqr(x.v))
    return isqrt((np.maximum(lo, 0.0), hi))  # a sum of squares is >= 0


def _jnorm(x: _J, order: int, floor: Any = None, nv: Pair | None = None) -> _J:
    """|v| (value ``nv`` if known); with ``floor``, on the part of the box where
    |v| >= floor > 0 (for sat)."""
    nv = _norm_value(x) if nv is None else nv
    if floor is not None:
        nv = (np.maximum(nv[0], floor), np.maximum(nv[1], floor))
    if order == 0 or x.t1 is None:
        return _J(nv, ok=x.ok)
    u = _clip(idiv(x.v, nv), -1.0, 1.0)  # all of [-1, 1] where |v| may vanish
    y1 = _jsum(_J(x.v, _ts(u, x.t1))).t1
    ok = _and(x.ok, nv[0] > 0)
    y2 = None
    if order >= 2:
        s = _jsum(_J(x.v, _ta(_tt(x.t1, x.t1), _ts(x.v, x.t2)))).t1
        y2 = _ts(idiv((1.0, 1.0), nv), _ta(s, _tt(y1, y1), -1))
    return _J(nv, y1, y2, ok)


def _jsat(x: _J, r: _J, order: int) -> _J:
    """sat(v, r) = v if |v| < r else r v/|v|; Clarke hull on |v| = r; needs r > 0."""
    plain = _norm_value(x)
    inside, outside = plain[1] < r.v[0], plain[0] > r.v[1]
    nv = _jnorm(x, order, floor=r.v[0], nv=plain)  # |v| >= r >= r.lo on the outside part
    u = _jdiv(x, nv, order)
    u.v = _clip(u.v, -1.0, 1.0)
    out = _jmul(r, u, order)
    v = out.v  # r v/|v| = s v with s in (0, 1]: between 0 and v
    out.v = np.maximum(v[0], np.minimum(x.v[0], 0.0)), np.minimum(v[1], np.maximum(x.v[1], 0.0))
    res = _select(inside, outside, x, out)
    bad = ~(r.v[0] > 0)
    res.v = np.where(bad, np.nan, res.v[0]), np.where(bad, np.nan, res.v[1])
    return res


def _jminmax(op: Op, x: _J, y: _J) -> _J:
    if op == Op.MIN:
        first, second = x.v[1] < y.v[0], y.v[1] < x.v[0]
        val = np.minimum(x.v[0], y.v[0]), np.minimum(x.v[1], y.v[1])
    else:
        first, second = x.v[0] > y.v[1], y.v[0] > x.v[1]
        val = np.maximum(x.v[0], y.v[0]), np.maximum(x.v[1], y.v[1])
    res = _select(first, second, x, y)
    nan = np.isnan(x.v[0] + x.v[1] + y.v[0] + y.v[1])
    res.v = np.where(nan, np.nan, val[0]), np.where(nan, np.nan, val[1])
    return res


def _cat(ts: list[Pair | None], axis: int) -> Pair | None:
    """Concatenate pairs along ``axis`` after broadcasting (None: zeros)."""
    if all(t is None for t in ts):
        return None
    shape = np.broadcast_shapes(*(np.shape(x) for t in ts if t is not None for x in t))
    full = [(0.0, 0.0) if t is None else t for t in ts]
    return tuple(  # type: ignore[return-value]
        np.concatenate([np.broadcast_to(f[i], shape) for f in full], axis) for i in (0, 1)
    )


def _jvec(parts: list[_J]) -> _J:
    ok: Any = True
    for p in parts:
        ok = _and(ok, p.ok)
    cat = _cat  # values along the component axis, tangents along their row axis
    v = cat([p.v for p in parts], -1)
    return _J(v, cat([p.t1 for p in parts], -2), cat([p.t2 for p in parts], -2), ok)  # type: ignore[arg-type]


def _num(node: Node) -> _J:
    exact = getattr(node, "exact", None)
    if exact is not None:
        lo, hi = enclose_fraction(Fraction(exact[0]))[0], enclose_fraction(Fraction(exact[1]))[1]
        return _J((np.array([lo]), np.array([hi])))
    v = np.array([float(node.args[0])])
    return _J((v, v.copy()))


def _jadd(x: _J, y: _J, order: int, s: int = 1) -> _J:
    v = iadd(x.v, y.v) if s > 0 else isub(x.v, y.v)
    return _J(v, _ta(x.t1, y.t1, s), _ta(x.t2, y.t2, s), _and(x.ok, y.ok))


_BINARY: dict[Op, Any] = {
    Op.ADD: _jadd,
    Op.SUB: lambda x, y, o: _jadd(x, y, o, -1),
    Op.MUL: _jmul,
    Op.DIV: _jdiv,
    Op.DOT: lambda x, y, o: _jsum(_jmul(x, y, o)),
    Op.SAT: _jsat,
    Op.MIN: lambda x, y, o: _jminmax(Op.MIN, x, y),
    Op.MAX: lambda x, y, o: _jminmax(Op.MAX, x, y),
}


def _ev(node: Node, env: dict[str, _J], order: int) -> _J:
    """Evaluate a node of :mod:`symabs.spec.tree` (ops as in ``evaluation.evaluate_node``) on jets."""
    op, a = node.op, node.args
    if op == Op.NUM:
        return _num(node)
    if op == Op.POS:
        return env[a[0]]
    if op in _BINARY:
        return _BINARY[op](_ev(a[0], env, order), _ev(a[1], env, order), order)
    if op == Op.POW:
        return _jpow(_ev(a[0], env, order), _ev(a[1], env, 0), order)
    if op == Op.VEC:
        return _jvec([_ev(e, env, order) for e in a])
    x = _ev(a[-1] if op == Op.F1 else a[0], env, order)
    if op == Op.NEG:
        return _J(ineg(x.v), _ta(None, x.t1, -1), _ta(None, x.t2, -1), x.ok)
    if op == Op.F1:
        return _f1_jet(a[0], x, order)
    if op == Op.NORM:
        return _jnorm(x, order)
    if op == Op.COMP:
        i = slice(a[1], a[1] + 1)
        t1, t2 = ((None if t is None else (t[0][..., i, :], t[1][..., i, :])) for t in (x.t1, x.t2))
        return _J((x.v[0][..., i], x.v[1][..., i]), t1, t2, x.ok)
    raise AssertionError(op)  # pragma: no cover


# --------------------------------------------------------------------------- public evaluators
@dataclass(frozen=True)
class Enclosure:
    """Enclosure of an expression on a box.

    Attributes
    ----------
    lo, hi : ndarray, shape (..., n)
        Bounds of the value.
    d : dict
        ``d[agent] = (lo, hi)``, shape (..., n, n): bounds of the (Clarke) Jacobian
        with respect to the position of ``agent`` (agents it does not read are absent).
    """

    lo: np.ndarray
    hi: np.ndarray
    d: dict[str, Pair]


def _batch(pairs: Any) -> tuple[int, ...]:
    shape: tuple[int, ...] = ()
    for lo, hi in pairs:
        shape = np.broadcast_shapes(shape, np.shape(lo)[:-1], np.shape(hi)[:-1])
    return shape


def _root(
    expr: Expression, j: _J, shape: tuple[int, ...]
) -> tuple[Pair, Pair | None, Pair | None, Any]:
    """Broadcast a root jet to (..., n) (a scalar root fills every component)."""
    n = expr.dimension

    def bt(t: Pair | None) -> Pair | None:
        if t is None:
            return None
        P = np.shape(t[0])[-1]
        return tuple(np.broadcast_to(x, (*shape, n, P)) for x in t)  # type: ignore[return-value]

    v = tuple(np.broadcast_to(x, (*shape, n)) for x in j.v)
    ok = np.broadcast_to(np.all(np.asarray(j.ok), axis=-1) if np.ndim(j.ok) else j.ok, shape)
    return v, bt(j.t1), bt(j.t2), ok  # type: ignore[return-value]


def enclose_expression(
    expr: Expression, boxes: dict[str, Pair], *, jacobian: bool = True
) -> Enclosure:
    """Enclose an :class:`~symabs.spec.expressions.Expression` and its Jacobian on a box.

    Parameters
    ----------
    expr : Expression
        A parsed dynamics expression (general:feedback:law).
    boxes : dict
        ``boxes[agent] = (lo, hi)``, arrays of shape (..., n): the box of each
        position the expression reads.
    jacobian : bool
        Also enclose the Jacobian (forward mode, one direction per coordinate).

    Returns
    -------
    Enclosure
        Contains ``f(x)`` and the generalised Jacobian of ``f`` at every ``x`` in
        the box, under the premises of the module doc.  NaN or inf endpoints mean
        no bound (e.g. a box leaving the domain of ``sqrt``).

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, {"1", "2"})
    >>> z = np.zeros(2)
    >>> e = enclose_expression(ex, {"1": (z, z), "2": (np.array([30.0, 40.0]),) * 2})
    >>> bool(np.all(e.lo <= [6, 8]) and np.all([6, 8] <= e.hi)), bool(np.all(e.hi - e.lo < 1e-12))
    (True, True)
    >>> J = e.d["2"]; bool(J[0][0, 0] <= 0.128 <= J[1][0, 0])   # (r/|v|)(1 - u_0^2) = 0.2 * 0.64
    True
    """
    n = expr.dimension
    shape = _batch(boxes.values())
    agents = sorted(a for a in boxes if a in expr.agents)
    P = n * len(agents)
    env = {}
    for q, a in enumerate(agents):
        lo, hi = (np.asarray(x, dtype=float) for x in boxes[a])
        t = np.zeros((n, P))
        t[:, q * n : (q + 1) * n] = np.eye(n)
        env[a] = _J((lo, hi), (t, t) if jacobian else None)
    v, t1, _, _ = _root(expr, _ev(expr.root, env, 1 if jacobian else 0), shape)
    d = {}
    if jacobian:
        for q, a in enumerate(agents):
            blk = (0.0, 0.0) if t1 is None else tuple(x[..., q * n : (q + 1) * n] for x in t1)
            d[a] = tuple(np.broadcast_to(x, (*shape, n, n)) for x in blk)
    return Enclosure(v[0], v[1], d)  # type: ignore[arg-type]


def enclose_along(
    expr: Expression, curve: dict[str, tuple[Pair, Pair, Pair]], order: int = 2
) -> tuple[Pair, Pair | None, Pair | None, np.ndarray]:
    """Enclose ``g(t) = f(x(t))`` and its first ``order`` time derivatives for a curve
    known by enclosures of ``x, x', x''`` (interval Taylor mode along the curve).

    Parameters
    ----------
    expr : Expression
        The expression f.
    curve : dict
        ``curve[agent] = (x, x', x'')``, each a pair (lo, hi) of shape (..., n),
        enclosing the position of the agent, its velocity and acceleration over a
        time interval T.
    order : int
        0, 1 or 2.

    Returns
    -------
    (g, g1, g2, smooth)
        Pairs of shape (..., n): g(T), g'(T) (first order: Clarke hulls at non-smooth
        points, so that g' lies in g1 almost everywhere), g''(T) (meaningful only
        where ``smooth``), and ``smooth`` (...,): every non-smooth operation is decided
        on the box, so g is C^2 on T there.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("x1 ** 2", 1, {}, {"1"})      # g = t^2 along x = t, t = 3
    >>> p = lambda v: (np.array([v]), np.array([v]))
    >>> g, g1, g2, ok = enclose_along(ex, {"1": (p(3.0), p(1.0), p(0.0))})
    >>> [float(x[0][0]) <= y <= float(x[1][0]) for x, y in ((g, 9), (g1, 6), (g2, 2))], bool(ok)
    ([True, True, True], True)
    """
    shape = _batch(c[0] for c in curve.values())
    env = {}
    for a, (x, x1, x2) in curve.items():
        env[a] = _J(
            tuple(np.asarray(z, dtype=float) for z in x),  # type: ignore[arg-type]
            _col(x1) if order >= 1 else None,
            _col(x2) if order >= 2 else None,
        )
    v, t1, t2, ok = _root(expr, _ev(expr.root, env, order), shape)

    def flat(t: Pair | None) -> Pair | None:
        return None if t is None else (t[0][..., 0], t[1][..., 0])

    return v, flat(t1), flat(t2), ok
