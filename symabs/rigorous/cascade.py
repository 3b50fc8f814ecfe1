"""The cascade tier of an offset integration: the shared members' trajectory computed once per
distinct offset, the lead members' per pattern (issue 27 item 1, round 11; the proof is in
``docs/integration-margin.md``, "Round 11", "The decoupled cascade"; the lead step is in
:mod:`symabs.rigorous.cascade_lead`).

In Case (i)/(ii) of Definition 3.4 (``reference:trajectories``) a member whose field reads
member 0 neither directly nor through other members (:func:`shared_members`) has a trajectory
that does not depend on member 0's: for agent 4 of Section 6 (members 4, 3, 2) agent 3 reads
agent 2 only and agent 2 does not move, so agent 3's trajectory depends on the 7,569 offsets
of agent 2 from agent 3, not on agent 4's.  The reference IVP is translation invariant (the
integrator decides it), so in agent 3's own frame that trajectory is the same for every
pattern with the same offset.

The comparison function of :func:`cascade_rk4` (argument 1 of "Method and proof") is
``Y = (Y_L, c + Y_S)``: the lead rows' Hermite curve of ``steps`` uniform RK4 steps, and the
shared rows' own-frame Hermite curve ``Y_S`` of ``fine`` uniform steps, translated by the
float ``c``, the anchor member's initial float state.  With ``delta = Y' - F(Y)``,
``|delta| = max(|delta_L|, |delta_S|) <= |delta_L| + |delta_S|``, and
``delta_S`` is exactly the own-frame system's defect (translation invariance), so
``J = int_0^dt |delta_S|`` is bounded once per distinct offset; the lead's Gronwall recursion
``E_{k+1} = e^{L_F h} (E_k + I_k)`` started from ``E_0 = x0_err + J`` bounds
``|X(dt) - Y(dt)|`` (the remaining part of ``J`` is carried in ``E_k``: proof in the doc).
Only the lead's defect integrals ``I_k`` are per pattern; they read the shared rows' curve
through enclosures of ``c + Y_S``, ``Y_S'``, ``Y_S''`` over the lead's sub-intervals (hulls of
the fine pieces' boxes).  A numpy reference (vectorised over patterns), not compiled: the
oracle of a compiled version, and the measurement of what such a tier decides.

Examples
--------
>>> from symabs.spec.parse import load_spec
>>> from symabs.model.trajectories import ReferenceSystem
>>> from symabs.rigorous.integrate import member_expressions
>>> ref = ReferenceSystem.build(load_spec("examples/paper_section6.toml"), "4", 2)
>>> [ref.order[k] for k in shared_members(*member_expressions(ref))]
['3', '2']
>>> shared_members(*member_expressions(ReferenceSystem.build(
...     load_spec("examples/paper_section6.toml"), "1", 2)))   # agent 2 alone: nothing moves
()
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

from .cascade_events import event_step
from .cascade_lead import Cascade, SharedPart, _lead_defect, _lead_rk4, _lead_slope
from .events import MAX_EVENTS
from .hermite import (
    _along_both,
    _curve_enclosures,
    _defect_bound,
    _up,
    exp_upper,
)
from .hermite import uniform_subdivision as _uniform
from .integrate import Validated, expression_field
from .interval_arithmetic import Pair, enclose_fraction
from .lattice import _upper, scaled_points

__all__ = ["shared_members", "cascade_of", "shared_part", "cascade_rk4"]


def shared_members(exprs: list[Any], reads: list[dict[str, int]]) -> tuple[int, ...]:
    """The members (state rows) whose field reads member 0 neither directly nor through
    other members, when one of them moves; else ``()`` (round 9's, branch ``cascade``).

    Examples
    --------
    >>> shared_members(["f4", "f3", None], [{"4": 0, "3": 1}, {"3": 1, "2": 2}, {}])
    (1, 2)
    >>> shared_members(["f1", None], [{"1": 0, "2": 1}, {}])   # a frozen member only
    ()
    >>> shared_members(["f1", "f2"], [{"2": 1}, {"1": 0}])     # 2 reads 1: nothing shared
    ()
    """
    A = len(exprs)
    reach = {0}
    changed = True
    while changed:  # the members whose field reads member 0, directly or not
        changed = False
        for a in range(1, A):
            if a not in reach and any(b in reach for b in reads[a].values() if b != a):
                reach.add(a)
                changed = True
    rest = tuple(a for a in range(1, A) if a not in reach)
    return rest if any(exprs[a] is not None for a in rest) else ()


def cascade_of(exprs: list[Any], reads: list[dict[str, int]]) -> Cascade | None:
    """The :class:`symabs.rigorous.cascade_lead.Cascade` of a field's expressions, or None
    where no member is shared or a shared member's field is not translation invariant
    (``Expression.translation_invariant``: the shared curve is computed in the anchor's
    frame).

    Examples
    --------
    >>> from symabs.spec.expressions import parse_expression
    >>> ids = {"2", "3", "4"}
    >>> e4 = parse_expression("x3 - x4", 1, {}, ids)
    >>> e3 = parse_expression("x2 - x3", 1, {}, ids)
    >>> c = cascade_of([e4, e3, None], [{"4": 0, "3": 1}, {"3": 1, "2": 2}, {}])
    >>> c.lead, c.shared, c.anchor
    ((0,), (1, 2), 1)
    """
    shared = shared_members(exprs, reads)
    # the shared curve is computed in the anchor's frame and translated: only where every
    # shared member's field is translation invariant (decided from its expression)
    if not shared or not all(exprs[a] is None or exprs[a].translation_invariant for a in shared):
        return None
    lead = tuple(a for a in range(len(exprs)) if a not in shared)
    anchor = next(a for a in shared if exprs[a] is not None)
    lead_exprs = [ex if a in lead else None for a, ex in enumerate(exprs)]
    lead_reads = [rd if a in lead else {} for a, rd in enumerate(reads)]
    pos = {b: k for k, b in enumerate(shared)}
    sh_exprs = [exprs[a] for a in shared]
    sh_reads = [{i: pos[b] for i, b in reads[a].items()} for a in shared]
    return Cascade(
        lead,
        shared,
        anchor,
        expression_field(lead_exprs, lead_reads),
        expression_field(sh_exprs, sh_reads),
    )


def shared_part(cas: Cascade, own: np.ndarray, h: Any, dt: Fraction, fine: int) -> SharedPart:
    """The shared rows' curves for own-frame offsets ``own`` (U, S, n) (the anchor row 0):
    ``fine`` uniform RK4 steps of the shared field, the enclosures of each step
    (:func:`symabs.rigorous.hermite._curve_enclosures`, one sub-interval) and its defect
    bound (:func:`symabs.rigorous.hermite._defect_bound`), summed rounded up."""
    X0, e0 = scaled_points(h, own)
    f = cas.shared_field.f
    U = len(X0)
    hq = enclose_fraction(Fraction(dt) / fine)
    hf, hP = float(Fraction(dt) / fine), (np.full(U, hq[0]), np.full(U, hq[1]))
    sub = _uniform(1)
    Y, S = X0, f(X0)
    nodes, slopes = [Y], [S]
    boxes: tuple[list[Pair], list[Pair], list[Pair]] = ([], [], [])
    J = np.zeros(U)
    for _ in range(fine):
        Y1, S1 = _rk4(f, Y, S, hf)
        enc = _curve_enclosures(Y, S, Y1, S1, hP, sub)
        G, G1, GT1, GT2, smooth = _along_both(cas.shared_field, enc[:3], enc[4:7])
        J = _up(J + _defect_bound(enc, G, G1, GT1, GT2, smooth)[0])
        for k in range(3):
            boxes[k].append(enc[4 + k])
        Y, S = Y1, S1
        nodes.append(Y)
        slopes.append(S)
    J = np.where(np.isfinite(J), J, np.inf)
    stacked = tuple(
        (np.concatenate([b[0] for b in bk]), np.concatenate([b[1] for b in bk])) for bk in boxes
    )
    return SharedPart(np.stack(nodes), np.stack(slopes), stacked, J, e0, hq)


def _checked_args(dt: Any, steps: int, L_F: Any, fine: int, events: int) -> float:
    """The argument checks of :func:`cascade_rk4`, those of
    :func:`symabs.rigorous.integrate.validated_rk4` where they are the same hypotheses: a
    float upper bound of ``L_F``.  The proof's Gronwall factor ``e^{L_F h} >= 1`` needs a
    finite ``L_F >= 0`` (a Lipschitz constant of the field), the steps a positive ``dt``.

    Examples
    --------
    >>> _checked_args(Fraction(3, 14), 2, -5, 64, 0)
    Traceback (most recent call last):
    ...
    ValueError: L_F must be a finite number >= 0 (the field's Lipschitz constant ...); got -5
    >>> _checked_args(Fraction(0), 2, 2.0, 64, 0)
    Traceback (most recent call last):
    ...
    ValueError: dt / steps must be positive and a normal float; got dt = Fraction(0, 1)
    """
    if steps < 1 or fine < 2 * steps or fine % (2 * steps):
        raise ValueError(f"fine must be a positive multiple of 2 steps; got {fine}, {steps}")
    if isinstance(events, bool) or not isinstance(events, int) or not 0 <= events <= MAX_EVENTS:
        raise ValueError(f"events must be an integer in 0..{MAX_EVENTS}; got {events!r}")
    try:
        L = _upper(L_F)
    except (ValueError, OverflowError, TypeError):  # NaN, inf, not a number
        L = math.nan
    if not L >= 0 or not math.isfinite(L):
        raise ValueError(
            "L_F must be a finite number >= 0 (the field's Lipschitz constant in Gronwall's "
            f"bound); got {L_F!r}"
        )
    try:
        hq = enclose_fraction(Fraction(dt) / steps)
    except (ValueError, OverflowError, TypeError, ZeroDivisionError):
        hq = (math.nan, math.nan)
    if not hq[0] > 0 or hq[1] - hq[0] > hq[0] * 2.0**-51:
        raise ValueError(f"dt / steps must be positive and a normal float; got dt = {dt!r}")
    return L


def _rk4(f: Any, Y: np.ndarray, S: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of an autonomous field (:func:`symabs.rigorous.hermite._rk4_node`)."""
    from .hermite import _rk4_node

    return _rk4_node(f, Y, S, h)


def cascade_rk4(
    cas: Cascade,
    rel: np.ndarray,
    h: Any,
    dt: Fraction,
    steps: int,
    L_F: Any,
    *,
    fine: int = 64,
    events: int = 0,
    tol: float = 5e-7,
) -> Validated:
    """The cascade tier: ``steps`` uniform RK4 steps of the lead rows (one defect
    sub-interval each, no halving; with ``events = K`` a rough step over its share of ``tol``
    may be split at a located node, :mod:`symabs.rigorous.cascade_events`) against the
    shared rows' curve of ``fine``
    steps computed once per distinct own-frame offset; offset patterns ``rel`` (P, A, n)
    with member 0 at the origin, grid step ``h`` (rational per axis), as
    :meth:`symabs.engine.offset_integrator.OffsetIntegrator.start` makes them.

    Returns a :class:`symabs.rigorous.integrate.Validated` whose ``eps[p]`` bounds
    ``max_a |X[p, a] - X_exact[p, a](dt)|`` for the lead rows' ``X`` (the shared rows of
    ``X`` are their translated fine nodes), ``inf`` where any value is not finite.
    ``fine`` must be a multiple of ``2 steps``, so that the lead's stage times are fine
    nodes.

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> from symabs.engine.transys import AgentAbstraction
    >>> from symabs.rigorous.integrate import member_expressions
    >>> D = design(load_spec("examples/paper_section6.toml"))
    >>> oi = AgentAbstraction(D, "4").integrator
    >>> cas = cascade_of(*member_expressions(oi.ref))
    >>> r = cascade_rk4(cas, np.array([[[0, 0], [3, -2], [40, 1]]]), D.grid.h, D.dt, 2, oi.L_F)
    >>> 0 < float(r.eps[0]) < 1e-2
    True
    """
    L = _checked_args(dt, steps, L_F, fine, events)
    rel = np.asarray(rel, dtype=np.int64)
    P = len(rel)
    sh, ld = list(cas.shared), list(cas.lead)
    X0, x0_err = scaled_points(h, rel)
    own = rel[:, sh] - rel[:, [cas.anchor]]
    uniq, inv = np.unique(own.reshape(P, -1), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    part = shared_part(cas, uniq.reshape(len(uniq), len(sh), -1), h, dt, fine)
    c = X0[:, [cas.anchor]]  # (P, 1, n): the translation of the shared rows' curve
    # the comparison function's initial error: the lead rows' X0 and c are today's floats;
    # a shared row's start c + Y_S(0) is off by at most err(c) + its own-frame error
    E = _up(_up(x0_err + part.x0_err[inv]) + part.J[inv])
    hq = enclose_fraction(Fraction(dt) / steps)
    eL = exp_upper(math.nextafter(L * hq[1], math.inf))
    hf, hP, q = float(Fraction(dt) / steps), (np.full(P, hq[0]), np.full(P, hq[1])), fine // steps

    Y = X0[:, ld]
    S = _lead_slope(cas, part, inv, c, Y, Fraction(0))
    sub, trials = _uniform(1), P * steps
    for k in range(steps):
        t0, tH = Fraction(k * q), Fraction(q)
        Y1, S1 = _lead_rk4(cas, part, inv, c, (Y, S), hf, t0, tH)
        I, rough = _lead_defect(cas, part, inv, c, (Y, S, Y1, S1), hP, (t0, tH, sub))
        E1 = _up(eL * _up(E + I))
        if events:
            trial = (Y, S, Y1, S1, I, rough, E, E1)
            cfg = (dt, steps, events, L, k, q, tol / steps)
            Y1, S1, E1, tried = event_step(cas, part, inv, c, trial, cfg)
            trials += 2 * tried
        E, Y, S = E1, Y1, S1
    X = np.empty_like(X0)
    X[:, ld], X[:, sh] = Y, c + part.nodes[fine][inv]
    bad = ~(np.isfinite(E) & np.isfinite(X).all(axis=(1, 2)))
    return Validated(X, np.where(bad, np.inf, E), np.full(P, steps, np.int64), trials)
