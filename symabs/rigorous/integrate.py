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
``tol`` are halved (saturation kinks), so a few coarse steps suffice; with ``events`` a step
over a kink may instead be split at a located switching time, with defect sub-intervals
graded toward it (:mod:`symabs.rigorous.events`).  The Hermite balls and the defect bound
live in :mod:`symabs.rigorous.hermite`.  ``Y(dt)`` is
the returned float ``X``: ``eps`` bounds the error of exactly the value returned.

The initial points' errors (:func:`lattice_error`, :func:`offset_endpoints`,
:func:`fraction_points`) live in :mod:`symabs.rigorous.lattice` and are importable from here too.

Premises: ``L_F`` (from the declared L1, L2: ``L2 + L1 sqrt(N_max)``), IEEE
arithmetic and the libm accuracy of :mod:`symabs.rigorous.enclosures`.  A NaN or an
infinity anywhere gives ``eps = inf``, never a finite margin.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.exact import Surd, frac_of_mpf
from .enclosures import enclose_along
from .events import MAX_EVENTS, branch_function, tables, try_events
from .hermite import (  # noqa: F401  (RADIUS_FLOOR: documented as integrate.RADIUS_FLOOR)
    RADIUS_FLOOR,
    _defect_integral,
    _rk4_node,
    _rk4_step,
    _up,
    exp_upper,
    uniform_subdivision,
)
from .interval_arithmetic import Pair, enclose_fraction
from .lattice import (  # the initial points' errors: importable from here too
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
    "member_expressions",
    "Validated",
    "validated_rk4",
    "validated_error",
    "reference_margin",
    "lipschitz_bound",
    "lipschitz_upper",
]

_INF = np.inf


# --------------------------------------------------------------------------- RK4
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
    branches : callable or None
        ``branches(X) -> (C, B)`` bool, the branches of the non-smooth operations at float
        states (:func:`symabs.rigorous.events.branch_function`), used only to locate events.
    """

    f: Callable[[np.ndarray], np.ndarray]
    along: Callable[[tuple[Pair, Pair, Pair], int], tuple[Pair, Any, Any, np.ndarray]]
    program: Any = None
    branches: Any = None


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
    return VectorField(f if f is not None else f_float, along, prog, branch_function(exprs, reads))


def member_expressions(ref: Any) -> tuple[list[Any], list[dict[str, int]]]:
    """``(exprs, reads)`` of the reference IVP of a
    :class:`~symabs.model.trajectories.ReferenceSystem`, as :func:`expression_field` takes
    them: one expression per member (None for a frozen member or zero dynamics) and the
    state rows it reads."""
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
    return exprs, reads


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
    exprs, reads = member_expressions(ref)
    return expression_field(exprs, reads, f=ref.rhs, same_values=True)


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
    events: int = 0,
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
    events : int
        Event location bits K (0: none, every result as before).  A trial step that is
        not smooth on some defect sub-interval and over its budget may be replaced by two
        steps meeting at a located switching time, to ``H / 2^K``
        (:mod:`symabs.rigorous.events`; sound whatever the location).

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
    m, K, D = int(subintervals), _event_bits(events), int(max_depth)
    X0, e0, hq, L = _checked(X0, x0_err, dt, steps, D, m, K, L_F)
    eL = np.array([exp_upper(math.nextafter(L * hq[1], math.inf) * 2.0**-d) for d in range(D + 1)])
    tb = tables(Fraction(dt), int(steps), D, K, L) if K else None
    total = steps << (D + K)
    cfg = (float(dt) / steps, hq, eL, tol / steps, D, m, TRIALS_PER_STEP * steps, total, K, tb)
    if _compiled(field, X0, steps):
        from .compiled.rk4 import run

        return _validated(*run(field.program, X0, e0, cfg, uniform_subdivision(m)))
    C = len(X0)
    X, E, nacc, trials = np.empty_like(X0), np.empty(C), np.empty(C, np.int64), 0
    for s in range(0, C, chunk):
        st = _State(X0[s : s + chunk], field.f(X0[s : s + chunk]), e0[s : s + chunk])
        trials += _run(field, st, cfg)
        X[s : s + chunk], E[s : s + chunk], nacc[s : s + chunk] = st.Y, st.E, st.nacc
    return _validated(X, E, nacc, trials)


def _event_bits(events: Any) -> int:
    """``events`` as an int, never coerced (2.5, True or "3" are refused)."""
    if isinstance(events, bool) or not isinstance(events, (int, np.integer)):
        raise ValueError(f"events must be an integer in 0..{MAX_EVENTS}; got {events!r}")
    return int(events)


def _checked(X0: Any, x0_err: Any, dt: Any, steps: int, D: int, m: int, K: int, L_F: Any):
    """The argument checks of :func:`validated_rk4` (before the two paths split): ``(X0,
    x0_err per configuration, the enclosure of dt / steps, a float upper bound of L_F)``."""
    if m < 1 or m & (m - 1):
        raise ValueError(f"subintervals must be a power of two; got {m}")
    if steps < 1:
        raise ValueError(f"steps must be >= 1; got {steps}")
    if not 0 <= K <= MAX_EVENTS:
        raise ValueError(f"events must be in 0..{MAX_EVENTS}; got {K}")
    X0 = np.array(X0, dtype=float)
    e0 = np.array(np.broadcast_to(np.asarray(x0_err, dtype=float), (X0.shape[0],)))
    if np.any(e0 < 0):
        raise ValueError("x0_err must be >= 0")
    hq = enclose_fraction(Fraction(dt) / steps)
    if not hq[0] > 0 or hq[1] - hq[0] > hq[0] * 2.0**-51:
        raise ValueError(f"dt / steps must be positive and a normal float; got dt = {dt}")
    if int(steps) << (D + K) >= 2**62:
        raise ValueError(
            "steps * 2**(max_depth + events) must be below 2**62; "
            f"got steps={steps}, max_depth={D}, events={K}"
        )
    L = _upper(L_F)
    if not L >= 0:
        raise ValueError(f"L_F must be >= 0; got {L_F}")
    return X0, e0, hq, L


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
        act = np.flatnonzero(st.pos < cfg[7])
        if act.size == 0:
            return trials
        trials += _advance(field, st, act, cfg)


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


def _advance(field: VectorField, st: _State, act: np.ndarray, cfg: tuple) -> int:
    """One trial step for the configurations ``act``; accept, refine or coarsen, or take the
    two pieces of an event (:func:`symabs.rigorous.events.try_events`); returns the trial
    steps made (the pieces included)."""
    hf, hq, eL, share, D, m, cap, _, K, tb = cfg
    d = st.lev[act]
    st.tries[act] += 1
    spent = st.tries[act] >= cap  # the refinement budget of these configurations is spent
    scale = np.ldexp(1.0, -d)
    h = (hf * scale)[:, None, None]
    Y, S = st.Y[act], st.S[act]
    Y1, S1 = _rk4_node(field.f, Y, S, h)
    sub = uniform_subdivision(m)
    intg, rnd, rough = _defect_integral(field, Y, S, Y1, S1, (hq[0] * scale, hq[1] * scale), sub)
    budget = share * scale
    ok = np.isfinite(intg) & np.isfinite(Y1).reshape(len(act), -1).all(axis=1)
    refinable = (rnd <= 0.5 * intg) & (d < D) & ~spent
    take, E2, pieces = np.zeros(len(act), dtype=bool), np.zeros(len(act)), 0
    if tb is not None:
        want = ok & rough & (intg > budget)
        trial = (Y, S, Y1, S1, h, intg)
        take, E2, tried = try_events(field, tb, trial, d, st.E[act], budget, want, refinable)
        st.tries[act[tried]] += 2
        pieces = 2 * int(tried.sum())
    refine = ok & (intg > budget) & refinable
    acc = ~refine
    a, da = act[acc], d[acc]
    st.E[a] = np.where(take[acc], E2[acc], _up(eL[da] * _up(st.E[a] + intg[acc])))
    st.Y[a], st.S[a] = Y1[acc], S1[acc]
    st.pos[a] += np.left_shift(np.int64(1), D + K - da)
    st.nacc[a] += 1 + take[acc]
    dead = a[~ok[acc]]
    st.E[dead] = _INF
    st.pos[dead] = np.iinfo(np.int64).max  # no bound: stop integrating it
    grow = acc & ok & (d > 0) & ((8 * intg < budget) | spent)
    grow &= st.pos[act] % np.left_shift(np.int64(1), D + K - d + 1) == 0
    st.lev[act[grow]] -= 1
    st.lev[act[refine]] += 1
    return len(act) + pieces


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
