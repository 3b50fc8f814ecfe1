"""The lead rows' part of the cascade tier (:func:`symabs.rigorous.cascade.cascade_rk4`;
issue 27 item 1, round 11; ``docs/integration-margin.md``, "Round 11"): the split of the
members, the shared members' curves, and one lead step or piece, its RK4 and its defect bound
reading the shared rows' curve (used by :mod:`symabs.rigorous.cascade` and
:mod:`symabs.rigorous.cascade_events`).

Examples
--------
>>> import numpy as np
>>> p = (np.array([[[0.0]], [[1.0]], [[-2.0]]]), np.array([[[1.0]], [[3.0]], [[0.5]]]))
>>> [x.tolist() for x in _hull(p, 0, 3)]   # over the fine steps 0, 1, 2
[[[-2.0]], [[3.0]]]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .hermite import (
    _along_both,
    _curve_enclosures,
    _defect_bound,
    _exact_rows,
    _hermite_balls,
    _pair,
)
from .integrate import VectorField
from .interval_arithmetic import Pair, outward

__all__ = ["Cascade", "SharedPart"]


@dataclass(frozen=True)
class Cascade:
    """The split of a reference IVP's members for :func:`cascade_rk4`.

    Attributes
    ----------
    lead, shared : tuple of int
        The rows reading member 0 (member 0 first) and the others (:func:`shared_members`).
    anchor : int
        The shared row whose frame the shared part is computed in (the first moving one).
    lead_field : VectorField
        The field of the lead rows' expressions on the whole state (the shared rows'
        velocity 0 there: their curve is supplied, never taken from it).
    shared_field : VectorField
        The shared members' own field, on their rows only (in ``shared`` order).
    """

    lead: tuple[int, ...]
    shared: tuple[int, ...]
    anchor: int
    lead_field: VectorField
    shared_field: VectorField


@dataclass(frozen=True)
class SharedPart:
    """The shared members' own-frame curves, one per distinct offset (:func:`shared_part`).

    Attributes
    ----------
    nodes, slopes : ndarray (fine + 1, U, S, n)
        The float RK4 nodes at ``k dt / fine`` and their slopes (the Hermite data).
    boxes : tuple of three pairs, each of arrays (fine, U, S, n)
        Enclosures of ``Y_S``, ``Y_S'``, ``Y_S''`` over each fine step.
    J : ndarray (U,)
        Upper bounds of ``int_0^dt |Y_S' - F_S(Y_S)|`` (inf where not finite).
    x0_err : ndarray (U,)
        Bounds of the own-frame initial points' errors (:func:`scaled_points`).
    hq : (float, float)
        Two adjacent floats enclosing the exact fine step ``dt / fine``.
    """

    nodes: np.ndarray
    slopes: np.ndarray
    boxes: tuple
    J: np.ndarray
    x0_err: np.ndarray
    hq: tuple[float, float]


def _hull(p: Pair, a: int, b: int) -> Pair:
    """The hull of the fine steps ``a .. b - 1`` of the boxes ``p`` (fine, U, S, n)."""
    return np.min(p[0][a:b], axis=0), np.max(p[1][a:b], axis=0)


def _shared_at(part: SharedPart, inv: np.ndarray, c: np.ndarray, t: Fraction) -> tuple:
    """The shared rows' curve ``c + Y_S`` at the fine time ``t`` (in fine steps): ``(value,
    Y, Y', Y'')``, the float value (for the lead's RK4 stages: any value is sound) and
    enclosures (P, S, n).  At a fine node the value is the node (the curve passes through
    it exactly), the slope its slope, and Y'' the hull of the two pieces' boxes there;
    inside a fine piece the Hermite balls at the exact dyadic ``theta``."""
    F = len(part.nodes) - 1
    if t.denominator == 1:
        i = int(t)
        y = c + part.nodes[i][inv]
        v = part.slopes[i][inv]
        acc = _pick(_hull(part.boxes[2], max(i - 1, 0), min(i + 1, F)), inv)
        return y, outward(y, y), (v, v), acc
    i = int(t)  # floor: t > 0
    theta = _exact_rows([t - i])
    hb = np.full((len(part.J), 1, 1), part.hq[1])
    Y0, S0, Y1, S1 = part.nodes[i], part.slopes[i], part.nodes[i + 1], part.slopes[i + 1]
    yb, vb, ab, _ = _hermite_balls(Y0, S0, Y1, S1, hb, theta)
    y_lo, y_hi = _pair(yb)
    value = c + yb[0][0][inv]
    return (
        value,
        outward(c + y_lo[0][inv], c + y_hi[0][inv]),
        _pick(_pair(vb), inv, 0),
        _pick(_pair(ab), inv, 0),
    )


def _lead_slope(cas: Cascade, part: SharedPart, inv, c, Y_lead: np.ndarray, t: Fraction):
    """The lead rows' float velocity at their state ``Y_lead`` and the fine time ``t``."""
    sh, ld = list(cas.shared), list(cas.lead)
    Z = np.empty((len(Y_lead), len(ld) + len(sh), Y_lead.shape[2]))
    Z[:, ld], Z[:, sh] = Y_lead, _shared_at(part, inv, c, t)[0]
    return cas.lead_field.f(Z)[:, ld]


def _lead_rk4(cas: Cascade, part: SharedPart, inv, c, YS: tuple, hf: float, t0, tH):
    """One RK4 step of the lead rows of float length ``hf`` (``tH`` fine steps) from ``t0``,
    reading the shared rows' curve at the stage times: the node and its slope."""
    Y, S = YS
    tm, t1 = t0 + tH / 2, t0 + tH
    k2 = _lead_slope(cas, part, inv, c, Y + 0.5 * hf * S, tm)
    k3 = _lead_slope(cas, part, inv, c, Y + 0.5 * hf * k2, tm)
    k4 = _lead_slope(cas, part, inv, c, Y + hf * k3, t1)
    Y1 = Y + hf / 6 * (S + 2 * k2 + 2 * k3 + k4)
    return Y1, _lead_slope(cas, part, inv, c, Y1, t1)


def _lead_defect(cas: Cascade, part: SharedPart, inv, c, nodes: tuple, hP: Pair, piece: tuple):
    """The lead rows' defect integral bound over one step or piece of ``tH`` fine steps from
    the fine time ``t0``, with the sub-intervals ``sub`` (``piece = (t0, tH, sub)``), and
    whether some sub-interval was not smooth: the lead rows' enclosures from their own
    nodes, the shared rows' from the fine curve (at each midpoint :func:`_shared_at`; over
    each sub-interval the hull of the boxes of the fine pieces it meets), and the norms over
    the lead rows only."""
    t0, tH, sub = piece
    sh, ld = list(cas.shared), list(cas.lead)
    Y0, S0, Y1, S1 = nodes
    enc = _curve_enclosures(Y0, S0, Y1, S1, hP, sub)
    mids, boxes = _shared_enclosures(part, inv, c, piece)
    mid = tuple(_rows(lp, sp, ld, sh) for lp, sp in zip(enc[:3], mids, strict=True))
    box = tuple(_rows(lp, sp, ld, sh) for lp, sp in zip(enc[4:7], boxes, strict=True))
    G, G1, GT1, GT2, smooth = _along_both(cas.lead_field, mid, box)
    G, G1, GT1, GT2 = ((g[0][:, :, ld], g[1][:, :, ld]) for g in (G, G1, GT1, GT2))
    I, _, rough = _defect_bound(enc, G, G1, GT1, GT2, smooth)
    return I, rough


def _shared_enclosures(part: SharedPart, inv, c, piece: tuple) -> tuple[list, list]:
    """The shared rows' enclosures of :func:`_lead_defect` on the sub-intervals ``sub`` of
    ``tH`` fine steps from the fine time ``t0`` (``piece = (t0, tH, sub)``): per sub-interval
    the pairs of ``c + Y_S``, ``Y_S'``, ``Y_S''`` at its midpoint (:func:`_shared_at`) and over
    it (the hull of the boxes of the fine pieces it meets), as ``(mids, boxes)``, each three
    lists (value, first, second derivative) of one pair (P, S, n) per sub-interval."""
    t0, tH, sub = piece
    yb, vb, ab = part.boxes
    mids: list[list[Pair]] = [[], [], []]
    boxes: list[list[Pair]] = [[], [], []]
    start = Fraction(0)
    for wf in sub[1].tolist():
        a, b = t0 + start * tH, t0 + (start + Fraction(wf)) * tH
        got = _shared_at(part, inv, c, (a + b) / 2)[1:]
        lo, hi = math.floor(a), max(math.ceil(b), math.floor(a) + 1)
        yT = _hull(yb, lo, hi)
        over = (outward(c + yT[0][inv], c + yT[1][inv]), _pick(_hull(vb, lo, hi), inv))
        for k, pair in enumerate((*over, _pick(_hull(ab, lo, hi), inv))):
            boxes[k].append(pair)
            mids[k].append(got[k])
        start += Fraction(wf)
    return mids, boxes


def _pick(p: Pair, inv: np.ndarray, first: int | None = None) -> Pair:
    """The pair's rows of ``inv`` (of its ``first`` leading entry when given)."""
    if first is not None:
        return p[0][first][inv], p[1][first][inv]
    return p[0][inv], p[1][inv]


def _rows(lead: Pair, shared: list[Pair], ld: list, sh: list) -> Pair:
    """The whole state's pair (m, P, A, n) from the lead rows' (m, P, L, n) and the shared
    rows' (P, S, n) of each of the m sub-intervals."""
    out = []
    for e in (0, 1):
        Z = np.empty((lead[e].shape[0], lead[e].shape[1], len(ld) + len(sh), lead[e].shape[3]))
        Z[:, :, ld] = lead[e]
        for j, pair in enumerate(shared):
            Z[j][:, sh] = pair[e]
        out.append(Z)
    return out[0], out[1]
