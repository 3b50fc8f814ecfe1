"""Per-agent transition systems TS_i (Definition 3.15 individual:ts, Definition 2.3).

States are cells, actions m-cell configurations (in the order of
:func:`symabs.model.neighbors.neighborhood`), and ``l_i -> l_i'`` under a configuration iff the
transition is well posed.  By (planning:condition) every cell meeting B(chi_i(dt), r_i) is a
successor.  The engine knows chi_i(dt) only as a float ``c`` with a *proven* error bound
``eps`` (:meth:`symabs.model.trajectories.ReferenceSystem.integrate_validated`, floating point
included), so it reports, for each configuration, exactly the cells of the one rule
:func:`symabs.model.cells.ball_cells` with radius ``rho = r_i - eps`` (rounded down):

* rho > 0: the cells meeting B(c, rho) -- each meets B(chi_i(dt), r_i);
* rho <= 0: the cells containing B(c, -rho) -- each contains chi_i(dt), which is what
  (planning:condition) gives for r_i <= eps (e.g. r_i = 0 when lambda_low = 0).

Every reported transition is therefore well posed; ``post``, ``table`` (counts and exports)
and reachability use this same rule.  Cells outside the workspace are dropped and counted,
never clipped.

Translation-invariant agents (f_l(x + c) = f_l(x) for every member, decided soundly by
:mod:`symabs.spec.expressions`) have chi_i(dt) - x_{l_i,G} depending only on the cell offsets of
the members relative to agent i: the full table is then the *pattern table*, one endpoint
offset and one margin per offset pattern; successors and counts of any configuration derive
from it.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> ab = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "1")
>>> res = ab.post([[41, 30], [30, 30]])
>>> len(res.successors), res.eps < 1e-6
(9, True)

Offset patterns are integrated in tiers (:meth:`AgentAbstraction._integrate_offsets`): a
few plain validated RK4 steps first, kept where the successor set is *decided* (the same
for every radius in [r_i - 3 eps - 2 tol, r_i + eps], hence exactly the cells meeting
B(chi_i(dt), r_i), which no smaller margin could enlarge); the tight tier (refined to
tol = 5e-7) for the rest.  Every stored margin is proven; a decided pattern's margin is the
coarse one (about 1e-4 here), the tight tier's stays below 1e-6 on Section 6.
:meth:`AgentAbstraction.post` (one configuration) integrates its pattern with the tight
tier too, only for what it shows: its successors are those of the stored pair, and the
centre and margin shown are the tight pair's when that selects the same cells.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.display import agent_list, count_str, facts_html, facts_repr
from ..core.errors import ResourceRefusal, SpecError, UnknownAgent
from ..core.exact import fraction_str
from ..model.cells import BallCells, Grid, ball_cells, ball_totals
from ..model.symmetry import SignedPermutation, symmetry_group
from ..model.trajectories import ReferenceSystem
from ..rigorous.integrate import reference_field, validated_rk4
from ..rigorous.lattice import lattice_error, offset_endpoints
from ..theory.design import Design
from .pattern_table import (
    MEMORY_LIMIT,
    TIME_LIMIT_S,
    PatternTable,
    offset_spans,
    pattern_keys,
    pattern_seconds,
    realizable_patterns,
)

__all__ = [
    "AgentAbstraction",
    "PostResult",
    "TransitionTable",
    "PatternTable",
    "shared_groups",
    "MEMORY_LIMIT",
    "DEFAULT_STEPS",
    "pattern_seconds",
]

DEFAULT_STEPS = 16
#: The coarse tiers of the pattern integration: (RK4 steps, defect sub-intervals, halvings).
COARSE = ((2, 1, 0), (4, 2, 0), (8, 2, 0), (16, 2, 3))  # measured: see docs/integration-margin.md
#: The tolerance of the tight tier (the integration part of eps, validated_rk4's ``tol``).
TIGHT_TOL = 5e-7
#: Defect sub-intervals of the tight tier (2 takes fewer trial steps than 1 on Section 6).
TIGHT_SUBINTERVALS = 2


@dataclass(frozen=True)
class PostResult:
    """Post_i(l_i; configuration) of one configuration (the engine's one rule)."""

    agent: str
    order: tuple[str, ...]
    cells: tuple[tuple[int, ...], ...]
    successors: list[list[int]]
    center: list[float]
    radius: float
    r_lower: Fraction
    eps: float
    dropped: int

    def _facts(self) -> list[tuple[str, str]]:
        cfg = " ".join(str(tuple(c)) for c in self.cells)
        return [
            ("agent", f"agent {self.agent}"),
            ("configuration", f"configuration {cfg}"),
            ("successors", f"{len(self.successors):,} successors"),
            ("r_i", f"r={fraction_str(self.r_lower)}"),
            ("outside the workspace", f"{self.dropped:,} dropped"),
        ]

    def __repr__(self) -> str:
        return facts_repr("PostResult", self._facts())

    def _repr_html_(self) -> str:
        return facts_html("Post_i (Definition 3.15)", self._facts())

    @property
    def well_posed(self) -> bool:
        """Remark 3.16 (remark:post:nonempty): Post_i is nonempty."""
        return bool(self.successors)

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "order": list(self.order),
            "cells": [list(c) for c in self.cells],
            "successors": self.successors,
            "center": self.center,
            "radius": f"{self.radius:.17g}",
            "rule": "meets B(center, radius)" if self.radius > 0 else "contains B(center, -radius)",
            "r": fraction_str(self.r_lower),
            "eps": self.eps,
            "dropped_outside_workspace": self.dropped,
            "well_posed": self.well_posed,
        }


class AgentAbstraction:
    """TS_i of one agent over the design's grid.

    Parameters
    ----------
    design : a :class:`symabs.theory.design.Design` with a grid.
    agent : the agent id.
    steps : RK4 steps of the reference trajectories (refined where the proven margin needs).
    patterns : use offset patterns (default: exactly when the agent is translation invariant;
        False forces the general engine, e.g. to cross-check).
    tiers : the coarse tiers of the pattern integration (default :data:`COARSE`; ``()``
        integrates every pattern with the tight tier, as the general engine does).
    symmetry : integrate one offset pattern per orbit of the proved coordinate symmetries
        (:mod:`symabs.model.symmetry`; default True; False integrates every pattern, e.g. to
        cross-check).
    """

    def _facts(self) -> list[tuple[str, str]]:
        return [
            ("agent", f"agent {self.agent}"),
            ("m-neighbour set", f"order {agent_list(self.order)}"),
            ("grid", "grid " + "x".join(map(str, self.grid.counts))),
            ("configurations", f"{count_str(self.n_configurations())} configurations"),
            ("engine", "offset patterns" if self.use_patterns else "general engine"),
        ]

    def __repr__(self) -> str:
        return facts_repr("AgentAbstraction", self._facts())

    def _repr_html_(self) -> str:
        return facts_html("TS_i (Definition 3.15)", self._facts())

    def __init__(
        self,
        design: Design,
        agent: str,
        steps: int = DEFAULT_STEPS,
        patterns: bool | None = None,
        tiers: tuple | None = None,
        symmetry: bool = True,
    ) -> None:
        if design.grid is None:
            raise SpecError("system.workspace", None, "transition systems need a workspace grid")
        if agent not in design.agents:
            raise UnknownAgent("agent", agent, list(design.agents))
        self.design = design
        self.agent = agent
        self.grid: Grid = design.grid
        spec = design.spec
        self.ref = ReferenceSystem.build(spec, agent, spec.design.m)
        self.order = self.ref.order
        self.r_lower = design.agents[agent].zeta.radius_lower()
        self.steps = int(steps)
        self.L_F = design.field_lipschitz()
        self._h = np.array([float(x) for x in self.grid.h])
        self._patterns: PatternTable | None = None
        self._cache: dict[bytes, tuple[np.ndarray, float]] = {}
        self._tight: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}  # shown by post
        self.eps = 0.0  # the largest margin met so far (reports)
        self.use_patterns = self.ref.translation_invariant if patterns is None else bool(patterns)
        self.tiers = COARSE if tiers is None else tuple(tuple(t) for t in tiers)
        self._field = reference_field(self.ref)
        if self.use_patterns and not self.ref.translation_invariant:
            raise SpecError(
                f"agents.{agent}.dynamics",
                None,
                "offset patterns need translation-invariant dynamics",
            )
        spans, shift = offset_spans(self.grid.counts, self.n_members)
        self._spans, self._shift = tuple(spans), np.array(shift, dtype=np.int64)
        self.symmetries = self._symmetries() if symmetry and self.use_patterns else []

    def _symmetries(self) -> list[SignedPermutation]:
        """The proved coordinate symmetries of the reference IVP on this grid
        (:func:`symabs.model.symmetry.symmetry_group`; identity first)."""
        dyn = self.ref.dyn
        roots = [
            dyn.exprs[a].root
            for a, mv in zip(self.order, self.ref.moving, strict=True)
            if mv and dyn.exprs[a] is not None and not dyn.exprs[a].is_zero
        ]
        group = symmetry_group(roots, self.grid.dimension, self.grid.h, self.grid.counts)
        rows = math.prod(self._spans)
        n = self.grid.dimension
        live = realizable_patterns(self.grid.counts, self.n_members)
        if len(group) > 1 and (
            pattern_seconds(rows, len(group), n, live) >= pattern_seconds(rows, 1, n, live)
        ):
            return group[:1]  # the representatives' keys would cost more than they save
        return group

    # -- sizes ---------------------------------------------------------------------
    @property
    def n_members(self) -> int:
        return len(self.order)

    def n_configurations(self) -> int:
        return self.grid.n_cells**self.n_members

    @property
    def translation_invariant(self) -> bool:
        return self.ref.translation_invariant

    def radius_for(self, eps: np.ndarray) -> np.ndarray:
        """rho = r_i - eps rounded down (the exact binary value is the rule's radius)."""
        r = float(self.r_lower)
        r = r if Fraction(r) <= self.r_lower else math.nextafter(r, -math.inf)
        return np.nextafter(r - np.asarray(eps, dtype=float), -np.inf)

    # -- reference endpoints --------------------------------------------------------
    def endpoints(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(centers, eps)``: chi_i(dt) as floats (C, n) for configurations (C, A, n) of
        multi-indices, and proven bounds eps (C,) of their distance to the exact values."""
        configs = np.asarray(configs, dtype=np.int64)
        if self.use_patterns:
            rel = configs - configs[:, :1, :]
            uniq, inv = np.unique(rel.reshape(len(rel), -1), axis=0, return_inverse=True)
            delta, eps_p = self._offsets(uniq.reshape(len(uniq), self.n_members, -1))
            return self._compose(configs[:, 0, :], delta[inv.reshape(-1)], eps_p[inv.reshape(-1)])
        centers = self.grid.centers(configs)
        off = [a + h / 2 for a, h in zip(self.grid.lo, self.grid.h, strict=True)]
        x0_err = lattice_error(centers, off, self.grid.h, configs)
        X, eps, _ = self.ref.integrate_validated(
            centers, self.design.dt, self.steps, L_F=self.L_F, x0_err=x0_err, nodes=False
        )
        self.eps = max(self.eps, float(np.max(eps, initial=0.0)))
        return X[:, 0, :], eps

    def _offsets(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """chi_i(dt) - x_{l_i,G} and its margin for offset patterns rel (P, A, n), computed
        once per orbit of the proved symmetries (a cache keyed by the orbit's
        representative; the pattern table fills it whole)."""
        if self._patterns is not None:
            return self._patterns.lookup(rel)
        rep, which = self.canonical(rel)
        keys = [r.tobytes() for r in rep]
        todo = list({key: k for k, key in enumerate(keys) if key not in self._cache}.values())
        if todo:
            d, e = self._integrate_offsets(rep[todo])
            for k, dk, ek in zip(todo, d, e, strict=True):
                self._cache[keys[k]] = (dk, ek)
        got = [self._cache[key] for key in keys]
        delta = np.array([g[0] for g in got]).reshape(len(rel), self.grid.dimension)
        return self._unfold(delta, which), np.array([g[1] for g in got], dtype=float)

    def pattern_keys(self, rel: np.ndarray) -> np.ndarray:
        """Mixed-radix keys of offset patterns rel (P, A, n) (the pattern table's index)."""
        return pattern_keys(rel, self._spans, self._shift)

    def canonical(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The representative ``Q p`` of each pattern's orbit under the proved symmetries
        (the one of least key) and the index of ``Q`` in ``self.symmetries`` (0: the
        identity, also when no symmetry is used)."""
        rel = np.asarray(rel, dtype=np.int64)
        qs = self.symmetries
        if len(qs) <= 1 or self.n_members == 1:
            return rel, np.zeros(len(rel), dtype=np.int64)
        keys = np.stack([self.pattern_keys(q.apply(rel)) for q in qs], axis=1)
        which = np.argmin(keys, axis=1)
        rep = rel.copy()
        for j, q in enumerate(qs[1:], start=1):
            sel = which == j
            if sel.any():
                rep[sel] = q.apply(rel[sel])
        return rep, which

    def _unfold(self, delta_rep: np.ndarray, which: np.ndarray) -> np.ndarray:
        """Endpoint offsets of patterns p from those of their representatives Q p:
        chi(p) = Q^T chi(Q p) (:mod:`symabs.model.symmetry`; exact in floats)."""
        out = np.array(delta_rep, dtype=float, copy=True)
        for j, q in enumerate(self.symmetries[1:], start=1):
            sel = which == j
            if sel.any():
                out[sel] = q.apply_transpose(delta_rep[sel])
        return out

    def _integrate_offsets(
        self, rel: np.ndarray, tiers: tuple | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Endpoint offsets and proven margins of offset patterns rel (P, A, n), in tiers.

        Every tier is a validated integration (:func:`symabs.rigorous.integrate.validated_rk4`), so
        each stored pair (delta, eps) is proven.  The coarse tier (:data:`COARSE`: a few
        plain RK4 steps, no refinement) keeps a pattern when its successor set is
        *decided*: the cells meeting B(delta, r - 3 eps - 2 tol) and B(delta, r + eps) are
        the same, so the rule's set is exactly the set of cells meeting B(chi_i(dt), r_i)
        (planning:condition), which no tighter margin can enlarge.  The others go to the
        tight tier (``self.steps`` coarse steps refined to ``tol``), whose pair is kept
        whatever it gives; a non-finite margin is never decided.  ``tiers`` overrides
        ``self.tiers`` (``()``: the tight tier only)."""
        X0 = rel * self._h
        x0_err = lattice_error(X0, [0] * self.grid.dimension, self.grid.h, rel)
        delta, eps = np.empty(X0.shape[::2]), np.empty(len(X0))
        todo = np.arange(len(X0))
        tiers = (*(self.tiers if tiers is None else tiers), (self.steps, TIGHT_SUBINTERVALS, 20))
        for t, (steps, m, depth) in enumerate(tiers):
            r = validated_rk4(
                self._field,
                X0[todo],
                self.design.dt,
                steps,
                self.L_F,
                x0_err=x0_err[todo],
                tol=TIGHT_TOL,
                max_depth=depth,
                subintervals=m,
            )
            delta[todo], eps[todo] = r.X[:, 0, :] - X0[todo, 0, :], r.eps
            if t == len(tiers) - 1:
                break
            todo = todo[~self._decided(delta[todo], eps[todo])]
            if not len(todo):
                break
        self.eps = max(self.eps, float(np.max(eps, initial=0.0)))
        return delta, eps

    def _decided(self, delta: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """Patterns whose successor set is the same for every radius in
        [r - 3 eps - 2 tol, r + eps] (see :meth:`_integrate_offsets`); the sets are nested
        (the one rule is monotone in the radius for radii > 0), so equal counts mean equal
        sets."""
        r = float(self.r_lower)
        ok = np.isfinite(eps) & np.isfinite(delta).all(axis=1)
        e = np.where(ok, eps, 0.0)
        lo = np.nextafter(r - 3 * e - 2 * TIGHT_TOL, -np.inf)
        hi = np.nextafter(r + e, np.inf)
        ok &= lo > 0
        grid = self._local_grid(delta, hi)  # covers both balls: lo <= hi
        return ok & (ball_totals(grid, delta, lo) == ball_totals(grid, delta, hi))

    def _compose(self, cell: np.ndarray, delta: np.ndarray, eps: np.ndarray):
        """x_G + delta with the errors of x_G's float value and of the sum added."""
        return offset_endpoints(self.grid, cell, delta, eps)

    def relative_cells(self, delta: np.ndarray, eps: np.ndarray) -> BallCells:
        """The one rule in the own cell's frame (translation-invariant agents): for endpoint
        offsets ``delta`` (P, n) of chi_i(dt) from x_{l_i,G} (floats, exact binary values) and
        margins eps, the selected cells as offsets from the own cell.  The centre x_G + delta
        is exact (x_G = 0 in a local grid whose cell 0 is the own cell), so the rule is
        exactly invariant under the lattice shifts of the own cell."""
        return self._local_cells(delta, self.radius_for(eps))

    def _local_cells(self, delta: np.ndarray, rho: np.ndarray) -> BallCells:
        """:func:`ball_cells` with radii rho around offsets delta, in the own cell's frame."""
        local = self._local_grid(delta, rho)
        bc = ball_cells(local, delta, rho)
        shift = self._middle(local)
        return BallCells(bc.cols - shift[:-1], bc.k0 - shift[-1], bc.k1 - shift[-1], bc.counts)

    @staticmethod
    def _middle(local: Grid) -> np.ndarray:
        """The own cell's index per axis in a grid of :meth:`_local_grid`: its middle cell."""
        return np.array([(c - 1) // 2 for c in local.counts], dtype=np.int64)

    def _local_grid(self, delta: np.ndarray, rho: np.ndarray) -> Grid:
        """A grid of an odd number of cells per axis whose middle cell (:meth:`_middle`) is
        the own cell, holding every ball B(delta, |rho|) (and B(delta, r_lower)) with two
        cells to spare."""
        h = self.grid.h
        d = np.abs(np.asarray(delta, dtype=float))
        ext = np.where(np.isfinite(d), d, 0.0).max(axis=0, initial=0.0)
        rho_f = np.abs(np.asarray(rho, dtype=float))
        rad = max(float(self.r_lower), float(np.max(rho_f[np.isfinite(rho_f)], initial=0.0)))
        K = [int(math.ceil((float(e) + rad) / float(hj))) + 2 for e, hj in zip(ext, h, strict=True)]
        return Grid(
            tuple(-hj / 2 - k * hj for hj, k in zip(h, K, strict=True)),
            tuple(hj / 2 + k * hj for hj, k in zip(h, K, strict=True)),
            tuple(2 * k + 1 for k in K),
        )

    def posts(self, configs: np.ndarray) -> tuple[list[list[list[int]]], np.ndarray]:
        """Post_i of many configurations (C, A, n) under the one rule: the successor cells
        inside the workspace per configuration, and the numbers dropped outside it."""
        configs = np.asarray(configs, dtype=np.int64)
        if not len(configs):
            return [], np.zeros(0, dtype=np.int64)
        if not self.use_patterns:
            ctr, eps = self.endpoints(configs)
            bc = ball_cells(self.grid, ctr, self.radius_for(eps))
            return bc.cells_per_row(), bc.totals()[1]
        rel = configs - configs[:, :1, :]
        delta, eps = self._offsets(rel)
        own = configs[:, 0, :]
        rc = self.relative_cells(delta, eps)
        shifted = BallCells(
            rc.cols + own[:, None, :-1], rc.k0 + own[:, -1:], rc.k1 + own[:, -1:], self.grid.counts
        )
        return shifted.cells_per_row(), shifted.totals()[1]

    def successors_at(self, center: np.ndarray, eps: float) -> tuple[list[list[int]], int]:
        """The engine's rule for one centre with margin eps: (cells, dropped outside)."""
        bc = ball_cells(self.grid, np.asarray(center)[None, :], self.radius_for([eps]))
        ins, dropped = bc.totals()
        return bc.cells(0), int(dropped[0])

    def check_configuration(self, cells: Sequence[Sequence[int]]) -> None:
        """A configuration: one cell multi-index of the grid per member, in ``self.order``
        (a :class:`~symabs.core.errors.SpecError` on field ``cells`` otherwise)."""
        if len(cells) != self.n_members:
            raise SpecError(
                "cells",
                [list(c) for c in cells],
                f"agent {self.agent} needs {self.n_members} cells, one per member of "
                f"its m-neighbour set in the order {list(self.order)}",
            )
        for c in cells:
            self.grid.check_index(c)

    def post(self, cells: Sequence[Sequence[int]]) -> PostResult:
        """Post_i(l_i; configuration); ``cells`` follow ``self.order``.  Read from the
        pattern table when it is built (:meth:`patterns`, :meth:`table`: one lookup),
        else computed on the fly (the same rule, the same cells)."""
        self.check_configuration(cells)
        cfg = np.array([cells], dtype=np.int64)
        ctr, eps = self.endpoints(cfg)
        succ, dropped = self.posts(cfg)
        succ, dropped = succ[0], int(dropped[0])
        if self.use_patterns:  # the rule's margin is the pattern's (x_G is exact there)
            ctr, eps = self._shown_pair(cfg, succ, dropped)
        return PostResult(
            self.agent,
            self.order,
            tuple(tuple(int(k) for k in c) for c in cells),
            succ,
            ctr[0].tolist(),
            float(self.radius_for([eps[0]])[0]),
            self.r_lower,
            float(eps[0]),
            dropped,
        )

    def _shown_pair(self, cfg: np.ndarray, succ: list, dropped: int):
        """The centre and margin :meth:`post` shows for a configuration whose successors
        ``succ`` come from the stored pair of its pattern: the tight tier's pair when its
        rule selects exactly the same cells (then it is as true a description of Post and
        its margin is the smallest), else the stored pair."""
        rel = cfg - cfg[:, :1, :]
        key = rel[0].tobytes()
        if key not in self._tight:
            self._tight[key] = self._integrate_offsets(rel, ())
        d, e = self._tight[key]
        own = cfg[:, 0, :]
        rc = self.relative_cells(d, e)
        bc = BallCells(
            rc.cols + own[:, None, :-1], rc.k0 + own[:, -1:], rc.k1 + own[:, -1:], self.grid.counts
        )
        if bc.cells_per_row()[0] == succ and int(bc.totals()[1][0]) == dropped:
            return self._compose(own, d, e)[0], e
        d, e = self._offsets(rel)
        return self._compose(own, d, e)[0], e

    # -- full tables --------------------------------------------------------------------
    def patterns(
        self,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
    ) -> PatternTable:
        """The pattern table (translation-invariant agents): every offset pattern's endpoint
        offset and margin, or a refusal with its size."""
        if not self.use_patterns:
            raise SpecError(
                f"agents.{self.agent}.dynamics",
                None,
                "a pattern table needs translation-invariant dynamics",
            )
        if self._patterns is None:
            owner = getattr(self, "_share", None)
            if owner is not None:  # an agent with the same IVP up to renaming built it
                pt = owner.patterns(progress, memory_limit, time_limit_s)
                self._patterns = dataclasses.replace(pt, abstraction=self)
            else:
                self._patterns = PatternTable.build(self, progress, memory_limit, time_limit_s)
        return self._patterns

    def table(
        self,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
    ) -> TransitionTable:
        """The full TS_i over all configurations (counts exact under the one rule)."""
        if self.use_patterns:
            pt = self.patterns(progress, memory_limit, time_limit_s)
            return TransitionTable(self, pt, None, None, *pt.count_transitions(progress))
        C = self.n_configurations()
        need = C * (self.grid.dimension * 8 + 8)
        if need > memory_limit:
            raise ResourceRefusal(
                f"the full table of agent {self.agent} ({C:,} configurations = "
                f"{self.grid.n_cells:,}^{self.n_members})",
                need,
                memory_limit,
            )
        centers = np.empty((C, self.grid.dimension))
        eps = np.empty(C)
        transitions = dropped = blocking = 0
        chunk = 200_000
        for s in range(0, C, chunk):
            multi = self.configurations(np.arange(s, min(C, s + chunk)))
            ctr, e = self.endpoints(multi)
            centers[s : s + len(ctr)], eps[s : s + len(ctr)] = ctr, e
            ins, dr = ball_cells(self.grid, ctr, self.radius_for(e)).totals()
            transitions, dropped = transitions + int(ins.sum()), dropped + int(dr.sum())
            blocking += int(np.count_nonzero(ins == 0))
            if progress:
                progress(min(1.0, (s + len(ctr)) / C))
        return TransitionTable(self, None, centers, eps, transitions, dropped, blocking)

    def configurations(self, index: np.ndarray) -> np.ndarray:
        """Multi-index configurations (k, A, n) of configuration numbers (lexicographic in
        the members' flat cell numbers)."""
        shape = (self.grid.n_cells,) * self.n_members
        members = np.stack(np.unravel_index(np.asarray(index), shape), axis=-1)
        return self.grid.unravel(members)


def _signature(ab: AgentAbstraction) -> tuple | None:
    """The reference IVP of a translation-invariant agent up to renaming: each member's
    dynamics with agent ids replaced by positions in the order, the frozen mask, the members'
    neighbour positions, r_i and the integration settings.  Equal signatures give equal
    endpoint offsets and margins for every offset pattern (the same IVP), hence one table."""
    if not ab.use_patterns:
        return None
    import re

    pos = {a: k for k, a in enumerate(ab.order)}
    dyn = ab.ref.dyn

    def canon(a: str) -> str:
        text = dyn.exprs[a].text if dyn.exprs[a] is not None else ""
        return re.sub(r"\bx([A-Za-z0-9_]+)\b", lambda m: f"x@{pos.get(m.group(1), '?')}", text)

    members = tuple(
        (
            canon(a) if mv else "frozen",
            tuple(pos.get(j, -1) for j in dyn.neighbors[a]) if mv else (),
        )
        for a, mv in zip(ab.order, ab.ref.moving, strict=True)
    )
    return (members, ab.r_lower, ab.steps, ab.tiers, ab.L_F, ab.design.dt, ab.grid.counts)


def shared_groups(abstractions: dict[str, AgentAbstraction]) -> list[list[str]]:
    """Groups of agents with the same reference IVP up to renaming (Section 6: agents 1 and
    3); the abstractions of each group are made to share one pattern table."""
    by_sig: dict[Any, list[str]] = {}
    for i, ab in abstractions.items():
        sig = _signature(ab)
        by_sig.setdefault(sig if sig is not None else ("single", i), []).append(i)
    groups = list(by_sig.values())
    for g in groups:
        first = abstractions[g[0]]
        for i in g[1:]:
            other = abstractions[i]
            other._cache = first._cache  # the same offsets for the same patterns
            other._share = first
    return groups


@dataclass
class TransitionTable:
    """The full TS_i of one agent with implicit successor sets (from patterns or stored
    float64 centres and margins); successors and counts follow the one rule."""

    abstraction: AgentAbstraction
    patterns: PatternTable | None
    centers: np.ndarray | None
    eps: np.ndarray | None
    transitions: int
    dropped: int
    blocking: int = 0

    def _facts(self) -> list[tuple[str, str]]:
        return [
            ("agent", f"agent {self.abstraction.agent}"),
            ("configurations", f"{count_str(self.n_configurations)} configurations"),
            ("transitions", f"{count_str(self.transitions)} transitions"),
            ("blocking configurations", f"{count_str(self.blocking)} blocking"),
            ("successors from", "patterns" if self.patterns is not None else "stored centres"),
        ]

    def __repr__(self) -> str:
        return facts_repr("TransitionTable", self._facts())

    def _repr_html_(self) -> str:
        return facts_html("TS_i transition table", self._facts())

    @property
    def n_configurations(self) -> int:
        return self.abstraction.n_configurations()

    @property
    def bytes_per_configuration(self) -> float:
        if self.patterns is not None:
            nbytes = self.patterns.nbytes
        else:
            nbytes = self.centers.nbytes + self.eps.nbytes
        return nbytes / max(1, self.n_configurations)

    def configuration(self, index: int) -> list[list[int]]:
        return self.abstraction.configurations(np.array([index]))[0].tolist()

    def successors(self, index: int) -> list[list[int]]:
        """Post_i for configuration number ``index`` (the one rule)."""
        ab = self.abstraction
        if self.patterns is not None:
            return self.patterns.successors(ab.configurations(np.array([index])))[0][0]
        return ab.successors_at(self.centers[index], float(self.eps[index]))[0]

    def to_networkx(self, limit: int = 10_000):
        """A networkx MultiDiGraph of the first ``limit`` configurations' transitions:
        nodes are cells (tuples), edges carry the configuration as ``action``."""
        import networkx as nx

        g = nx.MultiDiGraph(agent=self.abstraction.agent, order=list(self.abstraction.order))
        for k in range(min(limit, self.n_configurations)):
            cfg = self.configuration(k)
            src = tuple(cfg[0])
            for s in self.successors(k):
                g.add_edge(src, tuple(s), action=tuple(tuple(c) for c in cfg))
        return g

    def to_dot(self, limit: int = 200) -> str:
        """Graphviz DOT text of the first ``limit`` configurations' transitions; edges are
        labelled by the configuration (the action of Definition 3.15)."""
        lines = [f'digraph "TS_{self.abstraction.agent}" {{']
        for k in range(min(limit, self.n_configurations)):
            cfg = self.configuration(k)
            src = ",".join(map(str, cfg[0]))
            lab = ";".join(",".join(map(str, c)) for c in cfg)
            for s in self.successors(k):
                lines.append(f'  "{src}" -> "{",".join(map(str, s))}" [label="{lab}"];')
        lines.append("}")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        ab = self.abstraction
        pt = self.patterns
        eps_max = pt.eps_max if pt is not None else None
        if eps_max is None:
            eps_max = float(np.max(self.eps if pt is None else pt.eps, initial=0.0))
        return {
            "agent": ab.agent,
            "order": list(ab.order),
            "configurations": self.n_configurations,
            "patterns": None if self.patterns is None else len(self.patterns.delta),
            "patterns_integrated": None if self.patterns is None else self.patterns.integrated,
            "patterns_realizable": None
            if pt is None
            else realizable_patterns(ab.grid.counts, ab.n_members),
            "symmetries": [str(q) for q in ab.symmetries],
            "transitions": self.transitions,
            "dropped_outside_workspace": self.dropped,
            "blocking_configurations": self.blocking,
            "r": fraction_str(ab.r_lower),
            "eps_max": eps_max,
            "steps": ab.steps,
            "bytes_per_configuration": self.bytes_per_configuration,
        }
