"""The envelopes of agent i's game (:mod:`symabs.synthesis.game`): per other member j of
i's m-neighbour set a fixed stencil of cell offsets E_j(l_j) containing every cell j can
reach in one step from cell l_j, each an obligation.

* a controlled agent follows its own abstraction (Definition 3.15 individual:ts), so its
  successor meets B(chi_j(dt), r_j) with |chi_j(dt) - x_{l_j,G}| <= M dt (dynamics:bound):
  E_j holds the cells meeting B(x_{l_j,G}, M dt + r_j), an obligation resting on
  ``bounds.j.M`` and ``agent.j.planning`` (:func:`abstraction_envelope`);
* an exogenous agent with the constant velocity v of ``[scenario] exogenous`` lands in a
  cell its moved point can lie in (prescribed, :func:`prescribed_stencil`), or,
  adversarial, a cell meeting S_{l_j} + B(0, |v| dt) (:func:`speed_stencil`); its leaving
  the workspace loses the game.

Stencils are exact (rational cell widths and radii).

Examples
--------
>>> from fractions import Fraction as F
>>> ball_stencil((F(1),), F(3, 2)).ravel().tolist()      # cells [k - 1/2, k + 1/2] meeting B(0, 3/2)
[-2, -1, 0, 1, 2]
>>> prescribed_stencil((F(1),), (F(1, 4),)).ravel().tolist()   # cells are [k, k + 1)
[0, 1]
>>> prescribed_stencil((F(1),), (F(0),)).ravel().tolist()        # at rest: its own cell
[0]
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from fractions import Fraction
from typing import Any

import numpy as np

from ..certify.obligations import Obligation, exact_obligation
from ..core.exact import fraction_str
from ..theory.design import Design

__all__ = [
    "EnvelopeKind",
    "Envelope",
    "ball_stencil",
    "prescribed_stencil",
    "speed_stencil",
    "abstraction_envelope",
    "exogenous_envelope",
]


class EnvelopeKind(StrEnum):
    """Where the envelope of a member comes from."""

    ABSTRACTION = "abstraction"  # a controlled agent: the cells meeting B(x_G, M dt + r_j)
    PRESCRIBED = "exogenous prescribed"  # constant velocity v: the cells of x + v dt, x in S_l
    ADVERSARIAL = "exogenous adversarial"  # any velocity of norm <= |v|


def _axis_gap(o: int, h: Fraction, width: Fraction) -> Fraction:
    """Distance from 0 to the interval [o h - width, o h + width] (exact)."""
    return max(abs(o) * h - width, Fraction(0))


def _stencil(h: Sequence[Fraction], reach: Sequence[int], keep) -> np.ndarray:
    rows = [
        o
        for o in itertools.product(*(range(-r, r + 1) for r in reach))
        if keep(o)  # every candidate tested exactly
    ]
    return np.array(rows, dtype=np.int64).reshape(len(rows), len(h))


def ball_stencil(h: Sequence[Fraction], R: Fraction) -> np.ndarray:
    """Offsets o of the cells [o h - h/2, o h + h/2] meeting the closed ball B(0, R)."""
    reach = [math.floor(R / hk + Fraction(1, 2)) + 1 for hk in h]
    R2 = R * R
    return _stencil(
        h,
        reach,
        lambda o: sum(_axis_gap(k, hk, hk / 2) ** 2 for k, hk in zip(o, h, strict=True)) <= R2,
    )


def prescribed_stencil(h: Sequence[Fraction], shift: Sequence[Fraction]) -> np.ndarray:
    """Offsets o of the cells a point of a cell can be in after moving by ``shift`` (v dt).

    Cells are read as :meth:`symabs.model.cells.Grid.cell_of` reads them: per axis
    [a, b) (faces go up), the workspace's upper face in its last cell.  From [a, b) the
    point lands in [a + s, b + s), which meets the cells of offsets s/h - 1 < o < s/h + 1;
    from the upper face b of the last cell (s < 0, s/h an integer) also o = s/h + 1."""
    axes = []
    for s, hk in zip(shift, h, strict=True):
        ratio = s / hk
        opts = [
            o
            for o in range(math.floor(ratio) - 1, math.ceil(ratio) + 2)
            if ratio - 1 < o < ratio + 1
        ]
        if ratio.denominator == 1 and s < 0:
            opts.append(int(ratio) + 1)
        axes.append(sorted(set(opts)))
    rows = list(itertools.product(*axes))
    return np.array(rows, dtype=np.int64).reshape(len(rows), len(h))


def speed_stencil(h: Sequence[Fraction], reach2: Fraction) -> np.ndarray:
    """Offsets o of the cells meeting [-h/2, h/2] + B(0, rho), rho^2 = ``reach2``."""
    reach = [math.isqrt(math.ceil(reach2 / (hk * hk))) + 2 for hk in h]
    return _stencil(
        h,
        reach,
        lambda o: sum(_axis_gap(k, hk, hk) ** 2 for k, hk in zip(o, h, strict=True)) <= reach2,
    )


@dataclass(frozen=True)
class Envelope:
    """E_j: the cells member ``agent`` may move to in one step, as offsets from its cell.
    ``leaves_loses``: a move outside the workspace loses the game (exogenous agents); else
    such moves do not exist (controlled agents)."""

    agent: str
    kind: EnvelopeKind
    offsets: np.ndarray
    leaves_loses: bool
    obligation: Obligation

    def __post_init__(self) -> None:
        if not self.leaves_loses and not (self.offsets == 0).all(axis=1).any():
            # the erosion reads a member without any move as a win: a controlled member
            # always has one (its Post is nonempty and inside E_j, which holds its own cell)
            raise ValueError("the envelope of a controlled member must contain its own cell")

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "kind": self.kind.value,
            "cells": int(len(self.offsets)),
            "extent": np.abs(self.offsets).max(axis=0, initial=0).tolist(),
            "leaving_the_workspace": "loses" if self.leaves_loses else "impossible",
            "obligation": self.obligation.id,
        }


def abstraction_envelope(design: Design, agent: str, owner: str) -> Envelope:
    """The envelope of a controlled member: the cells meeting B(x_{l_j,G}, M dt + r_j).

    Post_j(l_j; .) holds the cells meeting B(c, rho), |c - chi_j(dt)| <= eps and
    rho = r_j - eps, or those containing B(c, -rho) (:mod:`symabs.engine.transys`): each meets
    B(chi_j(dt), max(r_j, 0)), and |chi_j(dt) - x_{l_j,G}| <= M dt by (dynamics:bound)."""
    r = max(design.agents[agent].zeta.radius_lower(), Fraction(0))
    R = design.constants.M * design.dt + r
    off = ball_stencil(design.required_grid().h, R)
    ob = exact_obligation(
        f"synthesis.envelope.{owner}.{agent}",
        "individual:ts",
        f"every cell of Post_{agent}(l_{agent}; .) meets B(x_(l_{agent},G), M dt + r_{agent}) = "
        f"B(., {fraction_str(R)}): {len(off)} cell offsets (exact stencil)",
        True,
        R,
        detail="|chi_j(dt) - x_G| <= M dt (dynamics:bound); the engine's rule selects cells "
        "meeting B(chi_j(dt), r_j) (planning:condition)",
        agent=owner,
        premises=(f"bounds.{agent}.M", f"agent.{agent}.planning"),
    )
    return Envelope(agent, EnvelopeKind.ABSTRACTION, off, False, ob)


def exogenous_envelope(
    design: Design, agent: str, owner: str, velocity: Sequence[Fraction], adversarial: bool
) -> Envelope:
    """The envelope of an exogenous member (constant velocity v): the cells of x + v dt for
    x in its cell (prescribed, :func:`prescribed_stencil`) or the cells meeting
    S_l + B(0, |v| dt) (adversarial)."""
    h, dt = design.required_grid().h, design.dt
    v = [Fraction(x) for x in velocity]
    if adversarial:
        reach2 = sum(x * x for x in v) * dt * dt
        off, kind = speed_stencil(h, reach2), EnvelopeKind.ADVERSARIAL
        claim = f"agent {agent} moves at speed <= |v| = sqrt({fraction_str(reach2 / dt / dt)})"
    else:
        off, kind = prescribed_stencil(h, [x * dt for x in v]), EnvelopeKind.PRESCRIBED
        claim = f"agent {agent} moves by v dt = {[fraction_str(x * dt) for x in v]}"
    ob = exact_obligation(
        f"synthesis.envelope.{owner}.{agent}",
        "individual:ts",
        f"{claim}: its next cell is one of {len(off)} cell offsets (exact)",
        True,
        agent=owner,
    )
    return Envelope(agent, kind, off, True, ob)
