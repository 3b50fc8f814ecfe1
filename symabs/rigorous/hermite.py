"""The Hermite comparison function of :func:`symabs.rigorous.integrate.validated_rk4` and the
bound of its defect integral (the reference trajectories chi^[i] of Definition 3.4,
reference:trajectories; proof in ``docs/integration-margin.md``, "Method and proof", 1-3).

Between two RK4 nodes the comparison function ``Y`` is the cubic Hermite polynomial of the
nodes and their slopes; :func:`_defect_integral` bounds ``int |Y' - F(Y)|`` over one step
from enclosures at the midpoints of *sub-intervals* of the step: ``m`` equal ones
(:func:`uniform_subdivision`) or, next to a located switching time, dyadic ones graded
toward one end of the step (:func:`graded_subdivision`, used by
:mod:`symabs.rigorous.events`).  Every midpoint is an exact dyadic, so the Hermite basis
coefficients there are exact floats (asserted), and every width is the step times a power
of two (exact).

Examples
--------
>>> theta, wf = graded_subdivision(3, True, 4)
>>> wf.tolist()                       # [0, 1/2], [1/2, 3/4], [3/4, 7/8], [7/8, 1]
[0.5, 0.25, 0.125, 0.125]
>>> graded_subdivision(3, False, 1)[1].tolist()   # [0, 1/8], [1/8, 1]
[0.125, 0.875]
>>> uniform_subdivision(2)[1].tolist()
[0.5, 0.5]
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
from mpmath import iv

from .interval_arithmetic import Pair, isub, outward, round_up
from .lattice import _agent_norm

__all__ = ["RADIUS_FLOOR", "uniform_subdivision", "graded_subdivision", "exp_upper"]


def _rk4_step(rhs: Callable, t: Any, X: np.ndarray, h: Any, k1: np.ndarray | None = None):
    """The four stages of one classical RK4 step (expression order fixed: results are
    bit-identical wherever this helper is used)."""
    if k1 is None:
        k1 = rhs(t, X)
    k2 = rhs(t + 0.5 * h, X + 0.5 * h * k1)
    k3 = rhs(t + 0.5 * h, X + 0.5 * h * k2)
    k4 = rhs(t + h, X + h * k3)
    return k1, k2, k3, k4


def _rk4_node(f: Callable, Y: np.ndarray, S: np.ndarray, h: Any):
    """One RK4 step of length h from (Y, S = f(Y)): the node and its slope ``f(node)``."""
    k1, k2, k3, k4 = _rk4_step(lambda t, X: f(X), 0.0, Y, h, k1=S)
    Y1 = Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return Y1, f(Y1)


def _up(x: Any) -> Any:
    """An upper bound of the exact value of a correctly rounded result (see
    :func:`symabs.rigorous.enclosures.outward`)."""
    return round_up(x)


def exp_upper(x: float) -> float:
    """A float >= exp(x), by mpmath's directed-rounding interval exponential."""
    v = iv.exp(iv.mpf(x))  # outward rounded at whatever precision iv has
    return math.nextafter(float(v.b), math.inf)


def _sum_up(x: Any) -> Any:
    acc = x[0]
    for k in range(1, x.shape[0]):
        acc = _up(acc + x[k])
    return acc


def _basis(t: Fraction) -> tuple[Fraction, ...]:
    """The Hermite basis (value a0 b0 c0, first a1 b1 c1, second a2 b2 c2 derivative) at t."""
    return (
        t * t * (3 - 2 * t),
        t * (1 - t) ** 2,
        -t * t * (1 - t),
        6 * t * (1 - t),
        (1 - t) * (1 - 3 * t),
        t * (3 * t - 2),
        6 - 12 * t,
        6 * t - 4,
        6 * t - 2,
    )


def _exact_rows(points: list[Fraction]) -> np.ndarray:
    """The basis at the dyadic points, shape (9, len(points), 1, 1, 1), each coefficient an
    exact float (asserted: the enclosures of :func:`_hermite_balls` count no rounding of it)."""
    rows = []
    for t in points:
        cs = _basis(t)
        fl = [float(c) for c in cs]
        assert all(Fraction(f) == c for f, c in zip(fl, cs, strict=True))  # exact in binary
        rows.append(fl)
    return np.array(rows).T.reshape(9, len(points), 1, 1, 1)


@functools.lru_cache(maxsize=16)
def _theta_coefficients(m: int) -> np.ndarray:
    """Exact Hermite basis coefficients at the sub-interval midpoints theta = (2j+1)/(2m),
    shape (9, m, 1, 1, 1): for the value (a0, b0, c0), first (a1, b1, c1) and second
    (a2, b2, c2) derivatives (see :func:`_hermite_balls`)."""
    return _exact_rows([Fraction(2 * j + 1, 2 * m) for j in range(m)])


@functools.lru_cache(maxsize=16)
def uniform_subdivision(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``(theta, wf)`` of m equal sub-intervals: the exact basis at their midpoints
    (:func:`_theta_coefficients`) and their widths as fractions of the step (1/m each)."""
    return _theta_coefficients(m), np.full(m, 1.0 / m)


@functools.lru_cache(maxsize=32)
def graded_subdivision(g: int, toward_end: bool, keep: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(theta, wf)`` of sub-intervals graded toward the end of the step or, mirrored,
    toward its start: the dyadic ``[0, 1/2], [1/2, 3/4], ..., [1 - 2^-(g-1), 1 - 2^-g],
    [1 - 2^-g, 1]``, of which the ``keep`` next to the node are kept and the others merged
    into one (``keep = g + 1``: all of them).  Next to an event node only the sub-interval
    of width 2^-g may straddle the switching time.  Midpoints are dyadic (exact basis);
    a merged width ``1 - 2^-k`` is not a power of two, so its product with the step is
    rounded up (:func:`_defect_integral`)."""
    if not (g >= 1 and 1 <= keep <= g + 1):
        raise ValueError(f"a graded subdivision needs g >= 1, 1 <= keep <= g + 1; got {g}, {keep}")
    widths = [Fraction(1, 2 ** (k + 1)) for k in range(g)] + [Fraction(1, 2**g)]
    if keep < len(widths):
        widths = [sum(widths[: len(widths) - keep], Fraction(0))] + widths[len(widths) - keep :]
    starts = [sum(widths[:k], Fraction(0)) for k in range(len(widths))]
    mids = [s + w / 2 for s, w in zip(starts, widths, strict=True)]
    if not toward_end:
        mids, widths = [1 - t for t in mids[::-1]], widths[::-1]
    assert sum(widths) == 1 and all(Fraction(float(w)) == w for w in widths)
    return _exact_rows(mids), np.array([float(w) for w in widths])


_BALL_REL = 2.0**-46  # 128 u: covers <= 17 roundings/ulps of h per term (see _ball)
#: The absolute floor of every ball and box radius of the Hermite enclosures.  Any floor
#: >= 2^-1022 covers underflow; 2^-400 (about 4e-121, far below any margin) keeps the
#: enclosures of frozen agents and of zero velocities, and their squares in the norms, on
#: normal floats: subnormal operands cost about 40 times a normal operation.
RADIUS_FLOOR = 2.0**-400


def _ball(*terms: tuple[Any, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint and radius enclosing ``sum c_i* x_i`` where the float coefficients c_i are
    within relative 16 u of the exact c_i* and x_i are floats: the float sum has error
    <= (gamma_k + 16 u (1 + gamma_k)) sum |c_i x_i| (Higham, eq. 3.5), k <= 4, and the
    computed sum of |c_i x_i| is within gamma_k of the exact one; 128 u covers both."""
    mid = mag = None
    for c, x in terms:
        t = c * x
        mid = t if mid is None else mid + t
        mag = np.abs(t) if mag is None else mag + np.abs(t)
    return mid, mag * _BALL_REL + RADIUS_FLOOR  # type: ignore[operator, return-value]


def _hermite_balls(Y0, S0, Y1, S1, h_hi, theta: np.ndarray):
    """Balls (mid, rad) of Y, Y', Y'' at the sub-interval midpoints of ``theta`` (leading axis) and of the
    constant Y''' of the cubic Hermite piece with Y(0) = Y0, Y(h) = Y1, slopes S0, S1:
    ``Y(th h) = Y0 + a0 D + h (b0 S0 + c0 S1)``, ``Y' = a1 D/h + b1 S0 + c1 S1``,
    ``Y'' = a2 D/h^2 + (b2 S0 + c2 S1)/h``, ``Y''' = -12 D/h^3 + 6 (S0 + S1)/h^2``,
    ``D = Y1 - Y0``.  The exact step h lies in [h_lo, h_hi], adjacent floats, so the
    float coefficients built from ``h_hi`` are within 16 u of the exact ones."""
    a0, b0, c0, a1, b1, c1, a2, b2, c2 = theta
    D = Y1 - Y0  # within u |D| of the exact difference (counted in _ball)
    inv = 1.0 / h_hi
    inv2 = inv * inv
    y = _ball((1.0, Y0), (a0, D), (h_hi * b0, S0), (h_hi * c0, S1))
    v = _ball((a1 * inv, D), (b1, S0), (c1, S1))
    acc = _ball((a2 * inv2, D), (b2 * inv, S0), (c2 * inv, S1))
    y3 = _ball((-12.0 * (inv2 * inv), D), (6.0 * inv2, S0), (6.0 * inv2, S1))
    return y, v, acc, y3


def _pair(ball: tuple[np.ndarray, np.ndarray]) -> Pair:
    return outward(ball[0] - ball[1], ball[0] + ball[1])


def _mag(ball: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Upper bound of |x| over a ball (rounded up)."""
    return round_up(np.abs(ball[0]) + ball[1])


def _defect_integral(
    field: Any,
    Y0: np.ndarray,
    S0: np.ndarray,
    Y1: np.ndarray,
    S1: np.ndarray,
    h: Pair,
    sub: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper bound of int |Y' - F(Y)| over one Hermite step per configuration, its part
    due to rounding widths (which refinement cannot reduce), and whether some sub-interval
    was not smooth (its box straddles a kink: only the first-order bound held there).
    ``sub = (theta, wf)``: the sub-intervals (:func:`uniform_subdivision`,
    :func:`graded_subdivision`), each of width ``w = wf h`` (exact: wf is a power of two).

    On a sub-interval T of width w and midpoint s, with delta = Y' - F(Y):
    ``int_T |delta| <= w |delta(s)| + (w^2/4) |delta'(T)|`` (delta Lipschitz, delta' in
    the Clarke enclosure a.e.) and, where F is C^2 near Y(T),
    ``<= w |delta(s)| + (w^2/4) |delta'(s)| + (w^3/24) |delta''(T)|`` (Taylor); the
    smaller is used.  Y(T) = Y(s) + [-w/2, w/2] Y'(s) + [-w^2/8, w^2/8] Y''(s) +
    [-w^3/48, w^3/48] Y''' (Taylor of the cubic), and likewise Y'(T), Y''(T).
    """
    enc = _curve_enclosures(Y0, S0, Y1, S1, h, sub)
    ys, vs, acs, y3, yT, vT, aT, w = enc
    G, G1, GT1, GT2, smooth = _along_both(field, (ys, vs, acs), (yT, vT, aT))
    return _defect_bound(enc, G, G1, GT1, GT2, smooth)


def _curve_enclosures(Y0, S0, Y1, S1, h: Pair, sub: tuple[np.ndarray, np.ndarray]) -> tuple:
    """The enclosures :func:`_defect_integral` reads of one Hermite step (sub-intervals on
    the leading axis): ``(ys, vs, acs, y3, yT, vT, aT, w)``, the pairs of Y, Y', Y'' at the
    midpoints s, of the constant third derivative, of Y, Y', Y'' over the sub-intervals T,
    and the widths w (upper bounds of the exact ones).  Each row (member) of the state
    comes from its own nodes and slopes only (:mod:`symabs.rigorous.cascade` uses that)."""
    if np.any(h[1] - h[0] > h[0] * 2.0**-51):
        raise AssertionError("the step enclosure must be two adjacent floats")
    hb = h[1][:, None, None]
    theta, wf = sub
    yb, vb, ab, y3b = _hermite_balls(Y0, S0, Y1, S1, hb, theta)
    ys, vs, acs, y3 = _pair(yb), _pair(vb), _pair(ab), _pair(y3b)
    w = h[1][None, :] * wf[:, None]  # exact where wf is a power of two (h / m when uniform)
    dyadic = np.frexp(wf)[0] == 0.5
    if not dyadic.all():  # a merged graded width: an upper bound of the exact width
        w = np.where(dyadic[:, None], w, round_up(w))
    wb = w[:, :, None, None]
    half, eighth, cube = 0.5 * wb, 0.125 * wb * wb, wb * wb * wb / 48.0
    grow = 1.0 + 2.0**-48  # covers the few roundings of each radius below

    def box(mid: np.ndarray, *parts: Any) -> Pair:
        rad = sum(parts) * grow + RADIUS_FLOOR
        return outward(mid - rad, mid + rad)

    m_v, m_a, m_3 = _mag(vb), _mag(ab), _mag(y3b)
    yT = box(yb[0], yb[1], half * m_v, eighth * m_a, cube * m_3)
    vT = box(vb[0], vb[1], half * m_a, eighth * m_3)
    aT = box(ab[0], ab[1], half * m_3)
    return ys, vs, acs, y3, yT, vT, aT, w


def _defect_bound(enc: tuple, G: Pair, G1: Pair, GT1: Pair, GT2: Pair, smooth: np.ndarray):
    """The bound of :func:`_defect_integral` from the curve's enclosures ``enc``
    (:func:`_curve_enclosures`) and the field's along it (``G, G1`` at the midpoints; ``GT1,
    GT2, smooth`` on the boxes): ``(integral bound, rounding part, some sub-interval not
    smooth)``.  Every norm is :func:`symabs.rigorous.lattice._agent_norm`, a maximum over
    the rows given."""
    ys, vs, acs, y3, yT, vT, aT, w = enc
    d0, d1 = isub(vs, G), isub(acs, G1)
    w2 = round_up(round_up(w * w) * 0.25)
    w3 = round_up(round_up(round_up(w * w) * w) / 24.0)
    first = round_up(w * _agent_norm(d0))
    b1 = round_up(w2 * _agent_norm(isub(aT, GT1)))
    b2 = round_up(round_up(w2 * _agent_norm(d1)) + round_up(w3 * _agent_norm(isub(y3, GT2))))
    b2 = np.where(smooth, b2, np.inf)
    per = round_up(first + np.where(np.isnan(b1) | np.isnan(b2), np.nan, np.minimum(b1, b2)))
    rounding = _sum_up(round_up(w * _agent_norm((d0[1] - d0[0], d0[1] - d0[0]))))
    return _sum_up(per), rounding, ~np.all(smooth, axis=0)


_FUSE = 4096  # batches up to this size enclose midpoints and boxes in one call


def _along_both(field: Any, mid: tuple, box: tuple) -> tuple:
    """``field.along`` at the sub-interval midpoints (order 1: G, G1) and on the boxes
    (order 2: GT1, GT2, smooth); small batches stacked in one call (the enclosures are
    elementwise, so the values are the same; it saves the per-call cost)."""
    if mid[0][0].size > _FUSE * 4:
        G, G1, _, _ = field.along(mid, 1)
        return (G, G1, *field.along(box, 2)[1:])
    m = mid[0][0].shape[0]
    cat = tuple(
        tuple(np.concatenate(x) for x in zip(a, b, strict=True))
        for a, b in zip(mid, box, strict=True)
    )
    g, g1, g2, ok = field.along(cat, 2)
    lo, hi = slice(0, m), slice(m, None)
    return (
        (g[0][lo], g[1][lo]),
        (g1[0][lo], g1[1][lo]),
        (g1[0][hi], g1[1][hi]),
        (g2[0][hi], g2[1][hi]),
        ok[hi],
    )
