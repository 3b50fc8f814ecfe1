"""The one RK4 integrator of the package and a rigorous a-posteriori error bound for
the reference trajectories chi^[i] of Definition 3.4 (reference:trajectories).

:func:`rk4` is classical fixed-step RK4 on arrays of any shape.  :func:`validated_rk4`
integrates an autonomous field ``X' = F(X)`` over ``[0, dt]`` with the same RK4
steps, refined dyadically where needed, and returns with ``X(dt)`` a *proved*
bound ``eps`` on ``|X_numeric(dt) - X(dt)|`` (max over agents of the Euclidean
norm), floating point included.  :func:`reference_margin` applies it to the IVP
(reference:IVP1) / (reference:IVP2)-(reference:IVP2:constant:terms) of one agent.

Method (defect bound; proof in ``docs/integration-margin.md``)
--------------------------------------------------------------
Let ``Y`` be the piecewise cubic Hermite interpolant of the numerical nodes ``Y_k``
at the exact times ``tau_k`` with slopes ``S_k = fl(F(Y_k))`` (any slopes give a
continuous piecewise polynomial), and ``delta = Y' - F(Y)``.  With ``L_F`` a
Lipschitz constant of ``F`` (premise), Gronwall's inequality gives, step by step,

    |X(tau_{k+1}) - Y_{k+1}| <= e^{L_F h_k} (|X(tau_k) - Y_k| + int_{step k} |delta|).

On a sub-interval ``T`` (width ``w``, midpoint ``s``): ``delta`` is Lipschitz and
``delta' = Y'' - (F o Y)'`` lies a.e. in the enclosure of ``Y''(T) - (F o Y)'(T)``
(Clarke's chain rule), so ``int_T |delta| <= w |delta(s)| + (w^2/4) |delta'(T)|``;
where every non-smooth operation is decided on the box ``Y(T)`` (F is C^2 there),
Taylor's formula gives ``<= w |delta(s)| + (w^2/4) |delta'(s)| + (w^3/24)
|delta''(T)|``, third order in ``w``.  The derivatives of ``F o Y`` come from
:func:`symabs.rigorous.enclosures.enclose_along` (interval Taylor mode along the curve),
everything in outward-rounded arithmetic.  Steps whose bound exceeds their share of
``tol`` are halved (saturation kinks), so a few coarse steps suffice.  ``Y(dt)`` is
the returned float ``X``: ``eps`` bounds the error of exactly the value returned.

The initial points' errors (:func:`lattice_error`, :func:`offset_endpoints`,
:func:`fraction_points`) live in :mod:`symabs.rigorous.lattice` and are importable from here too.

Premises: ``L_F`` (from the declared L1, L2: ``L2 + L1 sqrt(N_max)``), IEEE
arithmetic and the libm accuracy of :mod:`symabs.rigorous.enclosures`.  A NaN or an
infinity anywhere gives ``eps = inf``, never a finite margin.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from mpmath import iv

from ..core.exact import Surd, frac_of_mpf
from .enclosures import enclose_along
from .interval_arithmetic import Pair, enclose_fraction, isub, outward, round_up
from .lattice import (  # the initial points' errors: importable from here too
    _agent_norm,
    _upper,
    fraction_points,  # noqa: F401
    lattice_error,  # noqa: F401
    offset_endpoints,  # noqa: F401
)

__all__ = [
    "rk4",
    "VectorField",
    "expression_field",
    "reference_field",
    "Validated",
    "validated_rk4",
    "validated_error",
    "reference_margin",
    "lipschitz_bound",
    "lipschitz_upper",
]

_INF = np.inf


# --------------------------------------------------------------------------- RK4
def _rk4_step(rhs: Callable, t: Any, X: np.ndarray, h: Any, k1: np.ndarray | None = None):
    """The four stages of one classical RK4 step (expression order fixed: results are
    bit-identical wherever this helper is used)."""
    if k1 is None:
        k1 = rhs(t, X)
    k2 = rhs(t + 0.5 * h, X + 0.5 * h * k1)
    k3 = rhs(t + 0.5 * h, X + 0.5 * h * k2)
    k4 = rhs(t + h, X + h * k3)
    return k1, k2, k3, k4


def rk4(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    X0: np.ndarray,
    dt: Fraction | float,
    steps: int,
    *,
    t0: float = 0.0,
    dense: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Classical RK4 with ``steps`` fixed steps of ``h = float(dt) / steps`` from ``t0``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, X) -> dX/dt``, on float arrays of the shape of ``X0``.
    X0 : array_like
        The initial state (any shape, e.g. (configurations, agents, n)).
    dt : Fraction or float
        The time span.
    steps : int
        Number of steps.
    dense : bool
        Also return the states at every half step, shape ``(2 steps + 1, *X0.shape)``;
        the half-step value is the continuous extension of RK4 from the same stages,
        ``X + h (5 k1 + 4 k2 + 4 k3 - k4) / 24`` (third order, as in
        ``ReferenceSystem.integrate``), not the cubic Hermite value.

    Returns
    -------
    X : ndarray
        The state at ``t0 + dt``; with ``dense`` the pair ``(X, traj)``.

    Examples
    --------
    >>> X = rk4(lambda t, x: -x, np.ones((1, 1, 1)), 1.0, 20)
    >>> abs(float(X[0, 0, 0]) - math.exp(-1)) < 1e-7
    True
    >>> X, traj = rk4(lambda t, x: np.ones_like(x) * t, np.zeros(1), 2.0, 4, dense=True)
    >>> traj.shape, float(X[0])           # x(t) = t^2 / 2, exact for RK4
    ((9, 1), 2.0)
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    X = np.array(X0, dtype=float)
    h = float(dt) / steps
    traj = [X.copy()] if dense else []
    for j in range(steps):
        t = t0 + j * h
        k1, k2, k3, k4 = _rk4_step(rhs, t, X, h)
        if dense:
            traj.append(X + h * (5 * k1 + 4 * k2 + 4 * k3 - k4) / 24)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if dense:
            traj.append(X.copy())
    if dense:
        return X, np.stack(traj)
    return X


# --------------------------------------------------------------------------- fields
@dataclass(frozen=True)
class VectorField:
    """An autonomous vector field ``F`` on states of shape (..., A, n) with an interval
    extension along curves.

    Attributes
    ----------
    f : callable
        ``f(X) -> F(X)`` in floats, on arrays (C, A, n).
    along : callable
        ``along(curve, order) -> (G, G1, G2, smooth)``: for ``curve = (Y, Y1, Y2)``,
        pairs (lo, hi) of shape (..., A, n) enclosing ``y(t), y'(t), y''(t)`` over a
        time interval, enclosures of ``g = F(y(t))``, ``g'`` (Clarke hull: ``g' in G1``
        almost everywhere) and, where ``smooth`` (...,), ``g''``; see
        :func:`symabs.rigorous.enclosures.enclose_along`.
    program : Program or None
        The same field as a tape for the compiled run of :func:`validated_rk4`
        (:mod:`symabs.rigorous.compiled.rk4`: the same values bit for bit), or None.
    """

    f: Callable[[np.ndarray], np.ndarray]
    along: Callable[[tuple[Pair, Pair, Pair], int], tuple[Pair, Any, Any, np.ndarray]]
    program: Any = None


def expression_field(
    exprs: list[Any],
    reads: list[dict[str, int]],
    f: Callable | None = None,
    *,
    same_values: bool = False,
) -> VectorField:
    """The field ``F_a(X) = exprs[a](positions)`` of A agents.

    Parameters
    ----------
    exprs : list
        One :class:`~symabs.spec.expressions.Expression` per agent, or None for an agent
        with zero velocity (frozen agents of Case (ii), reference:IVP2:constant:terms).
    reads : list of dict
        ``reads[a][id] = b``: the expression of agent a reads ``x<id>`` from state row b.
    f : callable, optional
        A float evaluation to use instead of the expressions (e.g. ``ReferenceSystem.rhs``).
    same_values : bool
        ``f`` returns exactly the values of the expressions (so the compiled run of
        :func:`validated_rk4` may be used; it is whenever ``f`` is None).

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("x2 - x1", 1, {}, {"1", "2"})
    >>> F = expression_field([ex, None], [{"1": 0, "2": 1}, {}])
    >>> F.f(np.array([[[0.0], [3.0]]])).tolist()
    [[[3.0], [0.0]]]
    >>> z, one = np.zeros((1, 2, 1)), np.ones((1, 2, 1))
    >>> G, G1, G2, ok = F.along(((z, one), (z, z), (z, z)), 2)
    >>> float(G[0][0, 0, 0]) <= -1 and float(G[1][0, 0, 0]) >= 1, bool(ok[0])
    (True, True)
    """

    def f_float(X: np.ndarray) -> np.ndarray:
        out = np.zeros_like(X)
        for a, ex in enumerate(exprs):
            if ex is not None:
                out[..., a, :] = ex.evaluate({i: X[..., b, :] for i, b in reads[a].items()})
        return out

    def along(curve: tuple[Pair, Pair, Pair], order: int):
        Y = curve[0]
        outs: list[Any] = [(np.zeros_like(Y[0]), np.zeros_like(Y[0])) for _ in range(order + 1)]
        smooth = np.ones(np.shape(Y[0])[:-2], dtype=bool)
        for a, ex in enumerate(exprs):
            if ex is None:
                continue
            sub: dict[str, Any] = {
                i: tuple((c[0][..., b, :], c[1][..., b, :]) for c in curve)
                for i, b in reads[a].items()
            }
            res = enclose_along(ex, sub, order)
            for k in range(order + 1):
                rk = res[k]
                if rk is not None:
                    outs[k][0][..., a, :], outs[k][1][..., a, :] = rk
            smooth &= res[3]
        outs += [None] * (2 - order)
        return outs[0], outs[1], outs[2], smooth

    prog = None
    if f is None or same_values:
        from .compiled.rk4 import program

        dims = {ex.dimension for ex in exprs if ex is not None}
        prog = program(exprs, reads, dims.pop()) if len(dims) == 1 else None
    return VectorField(f if f is not None else f_float, along, prog)


def reference_field(ref: Any) -> VectorField:
    """The field of the reference IVP of Definition 3.4 for a
    :class:`~symabs.model.trajectories.ReferenceSystem` (frozen agents have zero velocity);
    its float part is ``ref.rhs`` itself.

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> from symabs.model.trajectories import ReferenceSystem
    >>> ref = ReferenceSystem.build(load_spec("examples/paper_section6.toml"), "1", 2)
    >>> F = reference_field(ref)
    >>> F.f(np.array([[[9.0, 4.0], [4.0, 4.0]]])).tolist()
    [[[-5.0, 0.0], [0.0, 0.0]]]
    """
    exprs: list[Any] = []
    reads: list[dict[str, int]] = []
    for k, a in enumerate(ref.order):
        ex = ref.dyn.exprs[a]
        if k not in ref.nbr_index or ex is None or ex.is_zero:
            exprs.append(None)
            reads.append({})
            continue
        exprs.append(ex)
        reads.append({a: k, **dict(zip(ref.dyn.neighbors[a], ref.nbr_index[k], strict=True))})
    return expression_field(exprs, reads, f=ref.rhs, same_values=True)


# --------------------------------------------------------------------------- helpers
def _up(x: Any) -> Any:
    """An upper bound of the exact value of a correctly rounded result (see
    :func:`symabs.rigorous.enclosures.outward`)."""
    return round_up(x)


def _exp_upper(x: float) -> float:
    """A float >= exp(x), by mpmath's directed-rounding interval exponential."""
    v = iv.exp(iv.mpf(x))  # outward rounded at whatever precision iv has
    return math.nextafter(float(v.b), math.inf)


def _sum_up(x: Any) -> Any:
    acc = x[0]
    for k in range(1, x.shape[0]):
        acc = _up(acc + x[k])
    return acc


@functools.lru_cache(maxsize=16)
def _theta_coefficients(m: int) -> np.ndarray:
    """Exact Hermite basis coefficients at the sub-interval midpoints theta = (2j+1)/(2m),
    shape (9, m, 1, 1, 1): for the value (a0, b0, c0), first (a1, b1, c1) and second
    (a2, b2, c2) derivatives (see :func:`_hermite_balls`)."""
    rows = []
    for j in range(m):
        t = Fraction(2 * j + 1, 2 * m)
        cs = (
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
        fl = [float(c) for c in cs]
        assert all(Fraction(f) == c for f, c in zip(fl, cs, strict=True))  # exact in binary
        rows.append(fl)
    return np.array(rows).T.reshape(9, m, 1, 1, 1)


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


def _hermite_balls(Y0, S0, Y1, S1, h_hi, m: int):
    """Balls (mid, rad) of Y, Y', Y'' at the m midpoints (leading axis) and of the
    constant Y''' of the cubic Hermite piece with Y(0) = Y0, Y(h) = Y1, slopes S0, S1:
    ``Y(th h) = Y0 + a0 D + h (b0 S0 + c0 S1)``, ``Y' = a1 D/h + b1 S0 + c1 S1``,
    ``Y'' = a2 D/h^2 + (b2 S0 + c2 S1)/h``, ``Y''' = -12 D/h^3 + 6 (S0 + S1)/h^2``,
    ``D = Y1 - Y0``.  The exact step h lies in [h_lo, h_hi], adjacent floats, so the
    float coefficients built from ``h_hi`` are within 16 u of the exact ones."""
    a0, b0, c0, a1, b1, c1, a2, b2, c2 = _theta_coefficients(m)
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
    field: VectorField,
    Y0: np.ndarray,
    S0: np.ndarray,
    Y1: np.ndarray,
    S1: np.ndarray,
    h: Pair,
    m: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Upper bound of int |Y' - F(Y)| over one Hermite step per configuration, and its
    part due to rounding widths (which refinement cannot reduce).

    On a sub-interval T of width w and midpoint s, with delta = Y' - F(Y):
    ``int_T |delta| <= w |delta(s)| + (w^2/4) |delta'(T)|`` (delta Lipschitz, delta' in
    the Clarke enclosure a.e.) and, where F is C^2 near Y(T),
    ``<= w |delta(s)| + (w^2/4) |delta'(s)| + (w^3/24) |delta''(T)|`` (Taylor); the
    smaller is used.  Y(T) = Y(s) + [-w/2, w/2] Y'(s) + [-w^2/8, w^2/8] Y''(s) +
    [-w^3/48, w^3/48] Y''' (Taylor of the cubic), and likewise Y'(T), Y''(T).
    """
    if np.any(h[1] - h[0] > h[0] * 2.0**-51):
        raise AssertionError("the step enclosure must be two adjacent floats")
    hb = h[1][:, None, None]
    yb, vb, ab, y3b = _hermite_balls(Y0, S0, Y1, S1, hb, m)
    ys, vs, acs, y3 = _pair(yb), _pair(vb), _pair(ab), _pair(y3b)
    w = h[1] / m  # exact: m is a power of two
    wb = w[:, None, None]
    half, eighth, cube = 0.5 * wb, 0.125 * wb * wb, wb * wb * wb / 48.0
    grow = 1.0 + 2.0**-48  # covers the few roundings of each radius below

    def box(mid: np.ndarray, *parts: Any) -> Pair:
        rad = sum(parts) * grow + RADIUS_FLOOR
        return outward(mid - rad, mid + rad)

    m_v, m_a, m_3 = _mag(vb), _mag(ab), _mag(y3b)
    yT = box(yb[0], yb[1], half * m_v, eighth * m_a, cube * m_3)
    vT = box(vb[0], vb[1], half * m_a, eighth * m_3)
    aT = box(ab[0], ab[1], half * m_3)
    G, G1, GT1, GT2, smooth = _along_both(field, (ys, vs, acs), (yT, vT, aT))
    d0, d1 = isub(vs, G), isub(acs, G1)
    w2 = round_up(round_up(w * w) * 0.25)
    w3 = round_up(round_up(round_up(w * w) * w) / 24.0)
    first = round_up(w * _agent_norm(d0))
    b1 = round_up(w2 * _agent_norm(isub(aT, GT1)))
    b2 = round_up(round_up(w2 * _agent_norm(d1)) + round_up(w3 * _agent_norm(isub(y3, GT2))))
    b2 = np.where(smooth, b2, np.inf)
    per = round_up(first + np.where(np.isnan(b1) | np.isnan(b2), np.nan, np.minimum(b1, b2)))
    rounding = _sum_up(round_up(w * _agent_norm((d0[1] - d0[0], d0[1] - d0[0]))))
    return _sum_up(per), rounding


_FUSE = 4096  # batches up to this size enclose midpoints and boxes in one call


def _along_both(field: VectorField, mid: tuple, box: tuple) -> tuple:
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
    g, g1, g2, ok = field.along(cat, 2)  # type: ignore[arg-type]
    lo, hi = slice(0, m), slice(m, None)
    return (
        (g[0][lo], g[1][lo]),
        (g1[0][lo], g1[1][lo]),
        (g1[0][hi], g1[1][hi]),
        (g2[0][hi], g2[1][hi]),
        ok[hi],
    )


@dataclass(frozen=True)
class Validated:
    """Result of :func:`validated_rk4`.

    Attributes
    ----------
    X : ndarray (C, A, n)
        The numerical state at ``dt``.
    eps : ndarray (C,)
        Proved bounds of ``max_a |X[c, a] - X_exact[c, a](dt)|`` (``inf``: no bound).
    steps : ndarray (C,)
        Accepted RK4 steps per configuration.
    trials : int
        Trial steps computed in all (accepted and rejected, over all configurations).
    """

    X: np.ndarray
    eps: np.ndarray
    steps: np.ndarray
    trials: int


# --------------------------------------------------------------------------- validated RK4
#: trial steps per coarse step after which :func:`validated_rk4` stops refining a configuration
TRIALS_PER_STEP = 256


def validated_rk4(
    field: VectorField,
    X0: np.ndarray,
    dt: Fraction | float,
    steps: int,
    L_F: Fraction | float,
    *,
    x0_err: Any = 0.0,
    tol: float = 5e-7,
    max_depth: int = 20,
    subintervals: int = 1,
    chunk: int = 16384,
) -> Validated:
    """RK4 for ``X' = F(X)`` on ``[0, dt]`` with a proved error bound per configuration.

    Each configuration starts with ``steps`` uniform RK4 steps; a step whose defect
    integral exceeds its share ``tol * h / dt`` is halved (up to ``max_depth`` times,
    and only while that can help: not when rounding dominates), and steps grow back
    on the dyadic grid once the defect is small.  Configurations never refined follow
    exactly (bit for bit) the steps of :func:`rk4` with ``steps`` steps.

    Parameters
    ----------
    field : VectorField
        ``F`` and its interval extension (:func:`expression_field`, :func:`reference_field`).
    X0 : ndarray (C, A, n)
        Float initial states.
    dt : Fraction or float
        The time span (exact; a float is taken as the exact binary value).
    steps : int
        Coarse steps.  The refinement has a budget: a configuration that has made
        :data:`TRIALS_PER_STEP` ``* steps`` trial steps is not halved again and grows back
        to the coarse step (its error bound stays proven, only larger), so an unreachable
        ``tol`` costs at most about that many steps, never ``steps * 2^max_depth``.
    L_F : Fraction or float
        Premise: a Lipschitz constant of F in the norm ``max_a |x_a|`` (Euclidean per
        agent), valid on all of R^(A n).
    x0_err : float or ndarray (C,)
        Premise: ``max_a |X0[c, a] - X_exact(0)[c, a]| <= x0_err`` (0 when X0 is exact);
        see :func:`lattice_error` and :func:`fraction_points`.
    tol : float
        Target for the integration part of eps (about ``eps <= e^{L_F dt} (x0_err + tol)``
        where refinement succeeds).
    max_depth : int
        Most halvings of a coarse step (0: plain RK4, see :func:`validated_error`).
    subintervals : int
        Sub-intervals per step for the defect enclosure (a power of two).
    chunk : int
        Configurations integrated together (bounds the memory; no effect on results).

    Returns
    -------
    Validated
        ``X`` (C, A, n), ``eps`` (C,) with ``max_a |X[c, a] - X_exact[c, a](dt)| <=
        eps[c]`` (``inf`` where no bound), accepted steps per configuration.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("x2 - x1", 1, {}, {"1", "2"})
    >>> F = expression_field([ex, None], [{"1": 0, "2": 1}, {}])
    >>> r = validated_rk4(F, np.array([[[0.0], [1.0]]]), 1, 8, 1)
    >>> err = abs(float(r.X[0, 0, 0]) - (1 - math.exp(-1)))   # x1(t) = 1 - e^{-t}
    >>> bool(err <= r.eps[0] < 1e-6), int(r.steps[0]) > 8    # some steps were halved
    (True, True)
    """
    m = int(subintervals)
    if m < 1 or m & (m - 1):
        raise ValueError(f"subintervals must be a power of two; got {subintervals}")
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    X0 = np.array(X0, dtype=float)
    C, D = X0.shape[0], int(max_depth)
    e0 = np.array(np.broadcast_to(np.asarray(x0_err, dtype=float), (C,)))
    if np.any(e0 < 0):
        raise ValueError("x0_err must be >= 0")
    hq = enclose_fraction(Fraction(dt) / steps)
    if not hq[0] > 0 or hq[1] - hq[0] > hq[0] * 2.0**-51:
        raise ValueError(f"dt / steps must be positive and a normal float; got dt = {dt}")
    if int(steps) << int(max_depth) >= 2**62:
        raise ValueError(f"steps * 2**max_depth must be below 2**62; got {steps}, {max_depth}")
    L = _upper(L_F)
    if not L >= 0:
        raise ValueError(f"L_F must be >= 0; got {L_F}")
    eL = np.array([_exp_upper(math.nextafter(L * hq[1], math.inf) * 2.0**-d) for d in range(D + 1)])
    cfg = (float(dt) / steps, hq, eL, tol / steps, D, m, TRIALS_PER_STEP * steps, steps << D)
    if _compiled(field, X0, steps):
        from .compiled.rk4 import run

        return _validated(*run(field.program, X0, e0, cfg, _theta_coefficients(m)))
    X, E, nacc, trials = np.empty_like(X0), np.empty(C), np.empty(C, np.int64), 0
    for s in range(0, C, chunk):
        st = _State(X0[s : s + chunk], field.f(X0[s : s + chunk]), e0[s : s + chunk])
        trials += _run(field, st, cfg)
        X[s : s + chunk], E[s : s + chunk], nacc[s : s + chunk] = st.Y, st.E, st.nacc
    return _validated(X, E, nacc, trials)


def _validated(X: np.ndarray, E: np.ndarray, nacc: np.ndarray, trials: int) -> Validated:
    """Both paths' result: no bound (inf) where the margin or the state is not finite."""
    bad = ~(np.isfinite(E) & np.isfinite(X).all(axis=(1, 2)))
    return Validated(X, np.where(bad, _INF, E), nacc, trials)


def _compiled(field: VectorField, X0: np.ndarray, steps: int) -> bool:
    """Use the compiled run (:mod:`symabs.rigorous.compiled.rk4`, same values bit for bit)?"""
    prog = field.program
    if prog is None or X0.ndim != 3 or X0.shape[2] != prog.n or prog.max_row >= X0.shape[1]:
        return False
    from .compiled.rk4 import worthwhile

    return worthwhile(X0.shape[0], steps)


def _run(field: VectorField, st: _State, cfg: tuple) -> int:
    """Advance every configuration of ``st`` to ``dt``; returns the number of trial steps."""
    trials = 0
    while True:
        act = np.flatnonzero(st.pos < cfg[-1])
        if act.size == 0:
            return trials
        trials += act.size
        _advance(field, st, act, cfg)


class _State:
    """Per-configuration state of :func:`validated_rk4`: node, slope, error bound, dyadic
    position (in units of the finest step) and level."""

    def __init__(self, Y: np.ndarray, S: np.ndarray, E: np.ndarray) -> None:
        C = Y.shape[0]
        self.Y, self.S, self.E = Y.copy(), S, E.astype(float)
        self.pos = np.zeros(C, np.int64)
        self.lev = np.zeros(C, np.int64)
        self.nacc = np.zeros(C, np.int64)
        self.tries = np.zeros(C, np.int64)


def _advance(field: VectorField, st: _State, act: np.ndarray, cfg: tuple) -> None:
    """One trial step for the configurations ``act``; accept, refine or coarsen."""
    hf, hq, eL, share, D, m, cap, _ = cfg
    d = st.lev[act]
    st.tries[act] += 1
    spent = st.tries[act] >= cap  # the refinement budget of these configurations is spent
    scale = np.ldexp(1.0, -d)
    h = (hf * scale)[:, None, None]
    Y, S = st.Y[act], st.S[act]
    k1, k2, k3, k4 = _rk4_step(lambda t, X: field.f(X), 0.0, Y, h, k1=S)
    Y1 = Y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    S1 = field.f(Y1)
    intg, rnd = _defect_integral(field, Y, S, Y1, S1, (hq[0] * scale, hq[1] * scale), m)
    budget = share * scale
    ok = np.isfinite(intg) & np.isfinite(Y1).reshape(len(act), -1).all(axis=1)
    refine = ok & (intg > budget) & (rnd <= 0.5 * intg) & (d < D) & ~spent
    acc = ~refine
    a, da = act[acc], d[acc]
    st.E[a] = _up(eL[da] * _up(st.E[a] + intg[acc]))
    st.Y[a], st.S[a] = Y1[acc], S1[acc]
    st.pos[a] += np.left_shift(np.int64(1), D - da)
    st.nacc[a] += 1
    dead = a[~ok[acc]]
    st.E[dead] = _INF
    st.pos[dead] = np.iinfo(np.int64).max  # no bound: stop integrating it
    grow = acc & ok & (d > 0) & ((8 * intg < budget) | spent)
    grow &= st.pos[act] % np.left_shift(np.int64(1), D - d + 1) == 0
    st.lev[act[grow]] -= 1
    st.lev[act[refine]] += 1


def validated_error(
    field: VectorField,
    X0: np.ndarray,
    dt: Fraction | float,
    steps: int,
    L_F: Fraction | float,
    *,
    x0_err: Any = 0.0,
    subintervals: int = 1,
) -> np.ndarray:
    """Proved bound per configuration of the error of plain :func:`rk4` with ``steps``
    steps (no refinement): ``max_a |rk4(...)[c, a] - X_exact[c, a](dt)| <= eps[c]``.

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ex = parse_expression("x2 - x1", 1, {}, {"1", "2"})
    >>> F = expression_field([ex, None], [{"1": 0, "2": 1}, {}])
    >>> X0 = np.array([[[0.0], [1.0]]])
    >>> eps = validated_error(F, X0, 1, 16, 1)
    >>> X = rk4(lambda t, X: F.f(X), X0, 1, 16)
    >>> bool(abs(float(X[0, 0, 0]) - (1 - math.exp(-1))) <= eps[0] < 1e-5)
    True
    """
    r = validated_rk4(
        field, X0, dt, steps, L_F, x0_err=x0_err, max_depth=0, subintervals=subintervals
    )
    return r.eps


def lipschitz_upper(L1: Fraction, L2: Fraction, nmax: int) -> float:
    """A float upper bound of ``L_F = L2 + L1 sqrt(N_max)``, the Lipschitz constant of the
    reference IVP's field in the max-over-agents norm (dynamics:bound1), (dynamics:bound2):
    the one place of the formula (:meth:`symabs.theory.design.Design.field_lipschitz` calls
    it with the design's constants).  Exact in Q(sqrt(N_max)), then rounded up.

    Examples
    --------
    >>> lipschitz_upper(Fraction(1), Fraction(1), 1), lipschitz_upper(Fraction(1), Fraction(0), 2)
    (2.0, 1.4142135623730951)
    """
    K = Surd(Fraction(0), Fraction(L1), nmax) if nmax >= 1 else Surd.of(0, 1)
    hi = frac_of_mpf((K + Fraction(L2)).interval(30).b)
    f = float(hi)
    return f if Fraction(f) >= hi else math.nextafter(f, math.inf)


def lipschitz_bound(ref: Any) -> float:
    """:func:`lipschitz_upper` of the spec's declared L1, L2 (dynamics:bound1),
    (dynamics:bound2) and the reference system's N_max -- a premise as good as those
    constants (the design's, possibly certified, constants: ``Design.field_lipschitz``).

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> from symabs.model.trajectories import ReferenceSystem
    >>> ref = ReferenceSystem.build(load_spec("examples/paper_section6.toml"), "4", 2)
    >>> 2.0 <= lipschitz_bound(ref) < 2.0 + 1e-12
    True
    """
    b = ref.spec.bounds
    return lipschitz_upper(b.L1, b.L2, int(ref.nmax))


def reference_margin(
    ref: Any,
    X0: np.ndarray,
    dt: Fraction | float,
    steps: int,
    L_F: Fraction | float | None = None,
    *,
    x0_err: Any = 0.0,
    tol: float = 5e-7,
    max_depth: int = 20,
    subintervals: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """``(chi(dt), eps)`` for the reference IVP of Definition 3.4 from X0 (C, A, n).

    ``X0`` follows ``ref.order``; ``eps[c]`` is a proved bound of ``max_a |X[c, a] -
    chi_a^[i](dt)|`` for the exact reference trajectories from the exact initial points
    (within ``x0_err`` of X0).  ``L_F`` defaults to :func:`lipschitz_bound`.  See
    :func:`validated_rk4` for the other parameters.

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> from symabs.model.trajectories import ReferenceSystem
    >>> ref = ReferenceSystem.build(load_spec("examples/paper_section6.toml"), "1", 2)
    >>> X0 = np.array([[[9.0, 4.0], [4.0, 4.0]], [[-9.5, -9.5], [9.5, 9.5]]])
    >>> X, eps = reference_margin(ref, X0, Fraction(3, 14), 16)
    >>> X.shape, bool(np.all(eps < 1e-6))
    ((2, 2, 2), True)
    """
    L = lipschitz_bound(ref) if L_F is None else L_F
    r = validated_rk4(
        reference_field(ref),
        X0,
        dt,
        steps,
        L,
        x0_err=x0_err,
        tol=tol,
        max_depth=max_depth,
        subintervals=subintervals,
    )
    return r.X, r.eps
