"""The offset integrator of translation-invariant agents (Definition 3.4 reference:system,
Definition 3.15 individual:ts).

For translation-invariant dynamics (f_l(x + c) = f_l(x) for every member, decided soundly by
:mod:`symabs.spec.expressions`) chi_i(dt) - x_{l_i,G} depends only on the *offset pattern*: the
cell offsets of the members relative to agent i's cell.  :class:`OffsetIntegrator` owns what
that integration needs and nothing of the Post rule's: the pattern key radix (spans, shift),
the integration tiers, the proved coordinate symmetries (:mod:`symabs.model.symmetry`), the
reference field and its Lipschitz bound L_F, and the cache of integrated orbit
representatives (or the pattern table once one is used).  Agents with the same reference
IVP up to renaming share one integrator (:func:`symabs.engine.transys.shared_groups`).

Offset patterns are integrated in tiers (:meth:`OffsetIntegrator.integrate`): a few plain
validated RK4 steps first, kept where the successor set is *decided* (the rule's
:meth:`symabs.engine.post_rule.PostRule.decided`: the same for every radius in
[r_i - eps - 2 T, r_i + eps], T the tight tier's margin (:meth:`OffsetIntegrator.tight_margin`),
hence exactly the cells meeting B(chi_i(dt), r_i), which no smaller margin could enlarge, and
the cells the tight tier would select); the tight tier (refined to tol = 5e-7) for the rest.  Every
stored margin is proven.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> oi = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "1").integrator
>>> rel = np.array([[[0, 0], [3, -2]]])
>>> delta, eps = oi.integrate(rel)
>>> bool(np.all(np.isfinite(delta))) and 0 < float(eps[0]) < 1e-3
True
>>> bool(oi.keys(oi.patterns_of(oi.keys(rel)))[0] == oi.keys(rel)[0])
True
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..model.symmetry import SignedPermutation, symmetry_group
from ..rigorous.cascade import cascade_of, cascade_rk4
from ..rigorous.cascade_lead import Cascade
from ..rigorous.hermite import exp_upper
from ..rigorous.integrate import member_expressions, reference_field, validated_rk4
from ..rigorous.interval_arithmetic import enclose_fraction
from ..rigorous.lattice import offset_endpoints, scaled_points
from .offset_patterns import (
    offset_spans,
    pattern_keys,
    pattern_offsets,
    pattern_seconds,
    realizable_patterns,
)

if TYPE_CHECKING:
    from ..model.cells import Grid
    from ..model.trajectories import ReferenceSystem
    from ..theory.design import Design

__all__ = [
    "OffsetIntegrator",
    "Lookup",
    "TierStat",
    "COARSE",
    "TIGHT_TOL",
    "TIGHT_SUBINTERVALS",
    "DEFAULT_STEPS",
]

DEFAULT_STEPS = 16
#: The coarse tiers of the pattern integration: (RK4 steps, defect sub-intervals, halvings,
#: event location bits of :func:`symabs.rigorous.integrate.validated_rk4`; a missing fourth
#: entry is 0).  Measured: see docs/integration-margin.md, "Event location" and "The tiers
#: after the first" (issue 27); before events they were ((2, 1, 0), (4, 2, 0), (8, 2, 0),
#: (16, 2, 3)), with events first ((2, 1, 0, 6), (4, 2, 0, 6), (16, 2, 3)).
COARSE = ((2, 1, 0, 6), (3, 2, 0, 6), (8, 2, 0, 6), (16, 2, 3))
#: The tolerance of the tight tier (the integration part of eps, validated_rk4's ``tol``).
TIGHT_TOL = 5e-7
#: Defect sub-intervals of the tight tier (2 takes fewer trial steps than 1 on Section 6).
TIGHT_SUBINTERVALS = 2

#: decided(delta, eps, tight) -> bool per pattern (:meth:`symabs.engine.post_rule.PostRule.decided`)
Decided = Callable[[np.ndarray, np.ndarray, Any], np.ndarray]


@dataclass(frozen=True)
class TierStat:
    """What one tier of :meth:`OffsetIntegrator.integrate` did (its ``profile``): the tier
    (RK4 steps, defect sub-intervals, halvings), the patterns it integrated, the trial steps
    it made (accepted and rejected, :attr:`symabs.rigorous.integrate.Validated.trials`), how
    many of its patterns the rule's decided test kept (the last, tight tier keeps all), and
    the seconds of its integration and of its decided test, its event location bits
    (``validated_rk4(events=...)``), and the process CPU seconds of its integration (every
    thread of the process: a tier's own only when one driver runs, ``pattern_table.DRIVERS =
    1``), and for a cascade tier its shared members' fine steps (0: not a cascade).  A
    measurement (wall clock), not a result: nothing is decided from it."""

    steps: int
    subintervals: int
    depth: int
    patterns: int
    trials: int
    kept: int
    integrate_s: float
    decide_s: float
    events: int = 0
    integrate_cpu_s: float = math.nan
    fine: int = 0

    @property
    def tier(self) -> tuple[int, ...]:
        """The tier as :meth:`OffsetIntegrator.integrate` takes it: ``(steps, subintervals,
        depth, events)``, and a cascade tier's fifth entry ``fine`` (so that it never looks
        like the joint tier of its first four).

        Examples
        --------
        >>> TierStat(2, 1, 0, 10, 10, 5, 0.0, 0.0, 6).tier
        (2, 1, 0, 6)
        >>> TierStat(2, 1, 0, 10, 10, 5, 0.0, 0.0, 6, fine=64).tier
        (2, 1, 0, 6, 64)
        """
        head = (self.steps, self.subintervals, self.depth, self.events)
        return (*head, self.fine) if self.fine else head

    @property
    def trial_us(self) -> float:
        """Microseconds of integration per trial step (wall clock; nan without trials)."""
        return self.integrate_s / self.trials * 1e6 if self.trials else math.nan


class Lookup(Protocol):
    """What :meth:`OffsetIntegrator.use_table` takes: a pattern table
    (:class:`symabs.engine.pattern_table.PatternTable`, built here or read from a store)."""

    def lookup(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


class OffsetIntegrator:
    """Endpoint offsets chi_i(dt) - x_{l_i,G} and proven margins of offset patterns.

    Parameters
    ----------
    design : the :class:`symabs.theory.design.Design` (dt, L_F, the grid).
    ref : the agent's :class:`symabs.model.trajectories.ReferenceSystem` (translation
        invariant).
    decided : the Post rule's decided test, which lets a pattern stop at a coarse tier.
    steps : RK4 steps of the tight tier (refined where the proven margin needs).
    tiers : the coarse tiers (default :data:`COARSE`; ``()``: the tight tier only), each
        (steps, sub-intervals, halvings) or (steps, sub-intervals, halvings, events); a
        fifth entry ``fine > 0`` makes it a *cascade* tier
        (:func:`symabs.rigorous.cascade.cascade_rk4`: ``steps`` uniform steps, 1
        sub-interval, no halving, event location in the lead members with the tier's
        bits, the shared members' curve of ``fine`` steps once per distinct offset), which
        runs as the joint tier of the same steps where no member is shared
        (:attr:`cascade` is None).  No default tier is a cascade.
    symmetry : integrate one pattern per orbit of the proved coordinate symmetries.
    """

    def __init__(
        self,
        design: Design,
        ref: ReferenceSystem,
        decided: Decided,
        steps: int = DEFAULT_STEPS,
        tiers: tuple | None = None,
        symmetry: bool = True,
    ) -> None:
        self.grid: Grid = design.grid  # type: ignore[assignment]
        self.dt = design.dt
        self.ref = ref
        self.steps = int(steps)
        self.tiers = COARSE if tiers is None else tuple(tuple(t) for t in tiers)
        self.L_F = design.field_lipschitz()
        self.field = reference_field(ref)
        self._decided = decided
        # e^{L_F dt} bounded above: the exact product enclosed, then exp rounded up
        self._tight_factor = exp_upper(enclose_fraction(Fraction(self.L_F) * Fraction(self.dt))[1])
        spans, shift = offset_spans(self.grid.counts, self.n_members)
        self.spans: tuple[int, ...] = tuple(spans)
        self.shift = np.array(shift, dtype=np.int64)
        self.symmetries: list[SignedPermutation] = self._symmetries() if symmetry else []
        self._trajectories: dict[bytes, tuple[np.ndarray, float]] = {}
        self.table: Lookup | None = None
        self._cascade: list[Cascade | None] = []

    def _symmetries(self) -> list[SignedPermutation]:
        """The proved coordinate symmetries of the reference IVP on this grid
        (:func:`symabs.model.symmetry.symmetry_group`; identity first), or the identity
        alone when the representatives' keys would cost more than they save."""
        exprs = [self.ref.dyn.exprs[a] for a in self.ref.order]
        roots = [
            ex.root
            for ex, mv in zip(exprs, self.ref.moving, strict=True)
            if mv and ex is not None and not ex.is_zero
        ]
        group = symmetry_group(roots, self.grid.dimension, self.grid.h, self.grid.counts)
        rows = math.prod(self.spans)
        n = self.grid.dimension
        live = realizable_patterns(self.grid.counts, self.n_members)
        if len(group) > 1 and (
            pattern_seconds(rows, len(group), n, live) >= pattern_seconds(rows, 1, n, live)
        ):
            return group[:1]
        return group

    @property
    def n_members(self) -> int:
        return len(self.ref.order)

    @property
    def cascade(self) -> Cascade | None:
        """The split of the members into lead and shared ones
        (:func:`symabs.rigorous.cascade.cascade_of`, decided from the expressions), or
        None where no member is shared (then a cascade tier runs as the joint one)."""
        if not self._cascade:
            self._cascade.append(cascade_of(*member_expressions(self.ref)))
        return self._cascade[0]

    @property
    def program(self) -> Any:
        """The field's tape program (None for a field without one)."""
        return getattr(self.field, "program", None)

    def digits(self) -> tuple[np.ndarray, np.ndarray]:
        """The mixed radix of the pattern keys (spans, shift), as the kernels take them."""
        return np.array(self.spans, dtype=np.int64), self.shift.copy()

    # -- keys, orbits ---------------------------------------------------------------
    def keys(self, rel: np.ndarray) -> np.ndarray:
        """Mixed-radix keys of offset patterns rel (P, A, n) (the pattern table's index)."""
        return pattern_keys(rel, self.spans, self.shift)

    def patterns_of(self, keys: np.ndarray) -> np.ndarray:
        """The offset patterns (P, A, n) of pattern keys (the inverse of :meth:`keys`)."""
        return pattern_offsets(keys, self.spans, self.shift, self.n_members, self.grid.dimension)

    def canonical(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The representative ``Q p`` of each pattern's orbit under the proved symmetries
        (the one of least key) and the index of ``Q`` in ``self.symmetries`` (0: the
        identity, also when no symmetry is used)."""
        rel = np.asarray(rel, dtype=np.int64)
        qs = self.symmetries
        if len(qs) <= 1 or self.n_members == 1:
            return rel, np.zeros(len(rel), dtype=np.int64)
        which = _least_image(rel, qs, self.spans, self.shift)
        rep = rel.copy()
        for j, q in enumerate(qs[1:], start=1):
            sel = which == j
            if sel.any():
                rep[sel] = q.apply(rel[sel])
        return rep, which

    def unfold(self, delta_rep: np.ndarray, which: np.ndarray) -> np.ndarray:
        """Endpoint offsets of patterns p from those of their representatives Q p:
        chi(p) = Q^T chi(Q p) (:mod:`symabs.model.symmetry`; exact in floats)."""
        out = np.array(delta_rep, dtype=float, copy=True)
        for j, q in enumerate(self.symmetries[1:], start=1):
            sel = which == j
            if sel.any():
                out[sel] = q.apply_transpose(delta_rep[sel])
        return out

    def compose(self, cell: np.ndarray, delta: np.ndarray, eps: np.ndarray):
        """``(x_G + delta, eps')``: absolute endpoints of own cells (C, n), with the errors
        of x_G's float value and of the sum added (:func:`symabs.rigorous.lattice.offset_endpoints`)."""
        return offset_endpoints(self.grid, cell, delta, eps)

    # -- integration ----------------------------------------------------------------
    def start(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(X0, x0_err)``: the float initial states rel * h (P, A, n) of offset patterns
        (agent i's cell centre at 0) and a proven bound of their distance to the exact ones
        (:func:`symabs.rigorous.lattice.lattice_error`, tabulated per member:
        :func:`symabs.rigorous.lattice.scaled_points`)."""
        return scaled_points(self.grid.h, rel)

    def integrate(
        self, rel: np.ndarray, tiers: tuple | None = None, profile: list | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Endpoint offsets and proven margins of offset patterns rel (P, A, n), in tiers.

        Every tier is a validated integration (:func:`symabs.rigorous.integrate.validated_rk4`),
        so each pair (delta, eps) is proven.  A coarse tier (:data:`COARSE`: a few plain RK4
        steps) keeps a pattern when its successor set is *decided* (the rule's test), so the
        rule's set is exactly the set of cells meeting B(chi_i(dt), r_i) (planning:condition),
        which no tighter margin can enlarge.  The others go to the tight tier (``steps``
        coarse steps refined to ``tol``), whose pair is kept whatever it gives.  ``tiers``
        overrides ``self.tiers`` (``()``: the tight tier only).  ``profile``, a list, receives
        one :class:`TierStat` per tier run (the values returned do not depend on it)."""
        X0, x0_err = self.start(rel)
        delta, eps = np.empty(X0.shape[::2]), np.empty(len(X0))
        todo = np.arange(len(X0))
        tiers = (*(self.tiers if tiers is None else tiers), (self.steps, TIGHT_SUBINTERVALS, 20))
        for t, tier in enumerate(tiers):
            steps, m, depth, events, fine = (*tier, 0, 0)[:5]
            c0, t0 = time.process_time(), time.perf_counter()
            r = self._tier(rel, X0, x0_err, todo, (steps, m, depth, events, fine))
            delta[todo], eps[todo] = r.X[:, 0, :] - X0[todo, 0, :], r.eps
            t1, c1 = time.perf_counter(), time.process_time()
            last = t == len(tiers) - 1
            done = (
                np.ones(len(todo), dtype=bool)
                if last
                else self._decided(delta[todo], eps[todo], self.tight_margin(x0_err[todo]))
            )
            if profile is not None:
                t2 = time.perf_counter()
                kept = int(done.sum())
                stat = (int(steps), int(m), int(depth), len(todo), int(r.trials), kept)
                cpu = c1 - c0
                profile.append(TierStat(*stat, t1 - t0, t2 - t1, int(events), cpu, int(fine)))
            todo = todo[~done]
            if not len(todo):
                break
        return delta, eps

    def _tier(self, rel: np.ndarray, X0: np.ndarray, x0_err: np.ndarray, todo, tier: tuple):
        """One tier's validated integration of the patterns ``todo``: the joint
        :func:`symabs.rigorous.integrate.validated_rk4`, or the cascade tier
        (``fine > 0``, where :attr:`cascade` applies)."""
        steps, m, depth, events, fine = tier
        if fine and self.cascade is not None:
            if (m, depth) != (1, 0):
                raise ValueError(f"a cascade tier has 1 sub-interval and no halving; got {tier}")
            rel = np.asarray(rel, dtype=np.int64)[todo]
            h, cas = self.grid.h, self.cascade
            kw = {"fine": fine, "events": events, "tol": TIGHT_TOL}
            return cascade_rk4(cas, rel, h, self.dt, steps, self.L_F, **kw)
        return validated_rk4(
            self.field,
            X0[todo],
            self.dt,
            steps,
            self.L_F,
            x0_err=x0_err[todo],
            tol=TIGHT_TOL,
            max_depth=depth,
            subintervals=m,
            events=events,
        )

    def tight_margin(self, x0_err: Any) -> np.ndarray:
        """The margin the tight tier reaches where its refinement succeeds: an upper bound
        of ``e^{L_F dt} (x0_err + tol)`` (``tol`` = :data:`TIGHT_TOL`), per pattern.  The
        tight tier halves each step whose defect integral exceeds ``tol h / dt``, so its
        Gronwall sum (docs/integration-margin.md, "Method and proof", step 2) is at most
        ``e^{L_F dt} (x0_err + tol)``; the decided test's window ``[r - eps - 2 T, r + eps]``
        (:meth:`symabs.engine.post_rule.PostRule.decided`) uses it so that a pattern kept
        by a coarse tier has the cells its tight pair would select.  Not a premise of any
        margin: every stored eps is proven by its own integration.

        Examples
        --------
        >>> from symabs.theory.design import design
        >>> from symabs.spec.parse import load_spec
        >>> from symabs.engine.transys import AgentAbstraction
        >>> oi = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "4").integrator
        >>> T = float(oi.tight_margin(0.0))   # e^{2 * 3/14} * 5e-7 = 7.675e-07
        >>> 7.675e-07 < T < 7.676e-07
        True
        """
        x = np.asarray(x0_err, dtype=float) + TIGHT_TOL
        return np.nextafter(self._tight_factor * np.nextafter(x, np.inf), np.inf) * (1 + 2.0**-30)

    def offsets(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(delta, eps, fresh)`` of offset patterns rel (P, A, n): read from the pattern
        table when one is used, else integrated once per orbit representative (cached);
        ``fresh`` is the largest margin integrated by this call (0.0 when none was)."""
        if self.table is not None:
            d, e = self.table.lookup(rel)
            return d, e, 0.0
        rep, which = self.canonical(rel)
        keys = [r.tobytes() for r in rep]
        todo = list(
            {key: k for k, key in enumerate(keys) if key not in self._trajectories}.values()
        )
        fresh = 0.0
        if todo:
            d, e = self.integrate(rep[todo])
            fresh = float(np.max(e, initial=0.0))
            for k, dk, ek in zip(todo, d, e, strict=True):
                self._trajectories[keys[k]] = (dk, ek)
        got = [self._trajectories[key] for key in keys]
        delta = np.array([g[0] for g in got]).reshape(len(rel), self.grid.dimension)
        return self.unfold(delta, which), np.array([g[1] for g in got], dtype=float), fresh

    def cached(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The patterns integrated so far outside a table, ``(rel (K, A, n), delta (K, n),
        eps (K,))`` (a table built later keeps their pairs)."""
        A, n = self.n_members, self.grid.dimension
        if not self._trajectories:
            return np.zeros((0, A, n), dtype=np.int64), np.zeros((0, n)), np.zeros(0)
        rel = np.stack([np.frombuffer(k, dtype=np.int64) for k in self._trajectories])
        got = list(self._trajectories.values())
        return (
            rel.reshape(len(got), A, n),
            np.array([g[0] for g in got]),
            np.array([g[1] for g in got], dtype=float),
        )

    def use_table(self, table: Lookup) -> None:
        """Answer :meth:`offsets` from ``table`` from now on (built here, or read from a
        store): every agent sharing this integrator reads the same table."""
        self.table = table


def _least_image(
    rel: np.ndarray, qs: list, spans: tuple[int, ...], shift: np.ndarray
) -> np.ndarray:
    """Per pattern of ``rel`` (P, A, n), the index of the first symmetry of ``qs`` whose
    image has the least mixed-radix key (:func:`symabs.engine.offset_patterns.pattern_keys`).
    The key's first digit is its most significant one, so the least key is the image whose
    other members' offsets are lexicographically least: that order is used when the keys
    do not fit in int64 (an agent of many members, agent 6 of: ``symabs run
    examples/example22_sat.toml`` ended in an internal error, review rvr), and gives the
    same index where they do (ties: the first, as ``np.argmin``)."""
    if math.prod(spans) < 2**63:
        return np.argmin(
            np.stack([pattern_keys(q.apply(rel), spans, shift) for q in qs], axis=1), axis=1
        )
    images = np.stack([q.apply(rel)[:, 1:, :].reshape(len(rel), -1) for q in qs], axis=1)
    least = np.ones(images.shape[:2], dtype=bool)
    for c in range(images.shape[2]):
        col = np.where(least, images[:, :, c], np.iinfo(np.int64).max)
        least &= col == col.min(axis=1, keepdims=True)
    return np.argmax(least, axis=1)
