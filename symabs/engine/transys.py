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

Offset patterns are integrated in tiers
(:meth:`symabs.engine.offset_integrator.OffsetIntegrator.integrate`): a few plain validated
RK4 steps first, kept where the successor set is *decided* (the same for every radius in
[r_i - eps - 2 T, r_i + eps], T a bound of the tight tier's margin, hence exactly the cells
meeting B(chi_i(dt), r_i), which no smaller margin could enlarge); the tight tier (refined
to tol = 5e-7) for the rest.
Every stored margin is proven; a decided pattern's margin is the coarse one (about 1e-4
here), the tight tier's stays below 1e-6 on Section 6.
:meth:`AgentAbstraction.post` (one configuration) integrates its pattern with the tight
tier too, only for what it shows: its successors are those of the stored pair, and the
centre and margin shown are the tight pair's when that selects the same cells.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..core.display import agent_list, count_str, facts_html, facts_repr
from ..core.errors import ResourceRefusal, SpecError, UnknownAgent
from ..core.exact import frac_of_mpf, fraction_str
from ..model.cells import BallCells, Grid, beyond
from ..model.symmetry import SignedPermutation
from ..model.trajectories import ReferenceSystem
from ..rigorous.lattice import lattice_error
from ..theory.design import Design
from .offset_integrator import COARSE, DEFAULT_STEPS, OffsetIntegrator
from .offset_patterns import pattern_seconds, realizable_patterns
from .pattern_table import (
    MEMORY_LIMIT,
    TIME_LIMIT_S,
    PatternTable,
)
from .post_rule import PostRule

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
    eps: float  # bounds |center - chi_i(dt)| (composed)
    dropped: int
    rule_eps: float | None = None  # the margin the rule used (the pattern's, x_G exact)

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
            "rule_eps": self.eps if self.rule_eps is None else self.rule_eps,
            "dropped_outside_workspace": self.dropped,
            "well_posed": self.well_posed,
        }


class AgentAbstraction:
    """TS_i of one agent over the design's grid: an offset integrator
    (:class:`~symabs.engine.offset_integrator.OffsetIntegrator`, translation-invariant agents)
    composed with the one Post rule (:class:`~symabs.engine.post_rule.PostRule`).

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
    integrator : an offset integrator to use (an agent with the same reference IVP up to
        renaming built it: :func:`shared_groups`); its steps, tiers and symmetries are then
        the agent's.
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
        integrator: OffsetIntegrator | None = None,
    ) -> None:
        if design.grid is None:
            raise SpecError("system.workspace", None, "transition systems need a workspace grid")
        if agent not in design.agents:
            raise UnknownAgent("agent", agent, list(design.agents))
        self.design = design
        self.agent = agent
        self.grid: Grid = design.grid
        spec = design.spec
        self.ref = ReferenceSystem.build(spec, agent, design.parameters.m)
        self.order = self.ref.order
        z = design.agents[agent].zeta
        self.r_lower = z.radius_lower()
        r_exact = z.radius_exact()
        r_upper = r_exact if r_exact is not None else frac_of_mpf(z.radius_iv(40).b)
        self.rule = PostRule(self.grid, self.r_lower, r_upper)
        self.eps = 0.0  # the largest margin this abstraction met so far (reports)
        self.use_patterns = self.ref.translation_invariant if patterns is None else bool(patterns)
        if self.use_patterns and not self.ref.translation_invariant:
            raise SpecError(
                f"agents.{agent}.dynamics",
                None,
                "offset patterns need translation-invariant dynamics",
            )
        self.integrator: OffsetIntegrator | None = None
        if integrator is not None and (integrator.grid != self.grid or integrator.dt != design.dt):
            raise ValueError("a shared offset integrator needs the same grid and dt")
        if self.use_patterns:
            self.integrator = integrator or OffsetIntegrator(
                design, self.ref, self.rule.decided, steps, tiers, symmetry and self.use_patterns
            )
        self.steps = self.integrator.steps if self.integrator else int(steps)
        self.tiers = (
            self.integrator.tiers
            if self.integrator
            else (COARSE if tiers is None else tuple(tuple(t) for t in tiers))
        )
        self.L_F = self.integrator.L_F if self.integrator else design.field_lipschitz()
        self._tight: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}  # shown by post
        self._stored: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None

    def sharing(self, integrator: OffsetIntegrator) -> AgentAbstraction:
        """This agent's TS_i over ``integrator`` (one with the same reference IVP up to
        renaming: :func:`shared_groups`), so the two share their integrations and table."""
        return AgentAbstraction(
            self.design, self.agent, patterns=self.use_patterns, integrator=integrator
        )

    # -- sizes ---------------------------------------------------------------------
    @property
    def n_members(self) -> int:
        return len(self.order)

    def n_configurations(self) -> int:
        return self.grid.n_cells**self.n_members

    @property
    def translation_invariant(self) -> bool:
        return self.ref.translation_invariant

    @property
    def symmetries(self) -> list[SignedPermutation]:
        """The proved coordinate symmetries the offset patterns are integrated under."""
        return self.integrator.symmetries if self.integrator else []

    def radius_for(self, eps: np.ndarray) -> np.ndarray:
        """rho = r_i - eps rounded down (:meth:`PostRule.radius`)."""
        return self.rule.radius(eps)

    def _patterned(self) -> OffsetIntegrator:
        if self.integrator is None:
            raise SpecError(
                f"agents.{self.agent}.dynamics",
                None,
                "a pattern table needs translation-invariant dynamics",
            )
        return self.integrator

    # -- reference endpoints --------------------------------------------------------
    def endpoints(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(centers, eps)``: chi_i(dt) as floats (C, n) for configurations (C, A, n) of
        multi-indices, and proven bounds eps (C,) of their distance to the exact values."""
        configs = np.asarray(configs, dtype=np.int64)
        if self._stored is not None:
            return self._stored(configs)
        if self.integrator is not None:
            rel = configs - configs[:, :1, :]
            uniq, inv = np.unique(rel.reshape(len(rel), -1), axis=0, return_inverse=True)
            delta, eps_p = self.offsets(uniq.reshape(len(uniq), self.n_members, -1))
            inv = inv.reshape(-1)
            return self.integrator.compose(configs[:, 0, :], delta[inv], eps_p[inv])
        centers = self.grid.centers(configs)
        off = [a + h / 2 for a, h in zip(self.grid.lo, self.grid.h, strict=True)]
        x0_err = lattice_error(centers, off, self.grid.h, configs)
        X, eps, _ = self.ref.integrate_validated(
            centers, self.design.dt, self.steps, L_F=self.L_F, x0_err=x0_err, nodes=False
        )
        self.eps = max(self.eps, float(np.max(eps, initial=0.0)))
        return X[:, 0, :], eps

    def offsets(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """chi_i(dt) - x_{l_i,G} and its margin for offset patterns rel (P, A, n)
        (:meth:`OffsetIntegrator.offsets`: the table's, or integrated once per orbit)."""
        delta, eps, fresh = self._patterned().offsets(rel)
        self.eps = max(self.eps, fresh)
        return delta, eps

    def pattern_keys(self, rel: np.ndarray) -> np.ndarray:
        """Mixed-radix keys of offset patterns rel (P, A, n) (the pattern table's index)."""
        return self._patterned().keys(rel)

    def canonical(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The orbit representatives of patterns rel (:meth:`OffsetIntegrator.canonical`)."""
        return self._patterned().canonical(rel)

    def relative_cells(self, delta: np.ndarray, eps: np.ndarray) -> BallCells:
        """The one rule in the own cell's frame (:meth:`PostRule.relative_cells`)."""
        return self.rule.relative_cells(delta, eps)

    def posts(self, configs: np.ndarray) -> tuple[list[list[list[int]]], np.ndarray]:
        """Post_i of many configurations (C, A, n) under the one rule: the successor cells
        inside the workspace per configuration, and the numbers dropped outside it."""
        configs = np.asarray(configs, dtype=np.int64)
        if not len(configs):
            return [], np.zeros(0, dtype=np.int64)
        bc = self._post_cells(configs)
        return bc.cells_per_row(), bc.totals()[1]

    def posts_flat(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`posts` as arrays: the number of successor cells inside the workspace per
        configuration (C,) and those cells (S, n), row after row in the order of
        :meth:`posts` (no Python lists: for batches of many configurations)."""
        configs = np.asarray(configs, dtype=np.int64)
        n = self.grid.dimension
        if not len(configs):
            return np.zeros(0, dtype=np.int64), np.zeros((0, n), dtype=np.int64)
        rows, cells = self._post_cells(configs).selected()
        counts = np.bincount(rows, minlength=len(configs)).astype(np.int64)
        return counts, np.asarray(cells, dtype=np.int64).reshape(-1, n)

    def _post_cells(self, configs: np.ndarray) -> BallCells:
        """The one rule's cells of many configurations (:meth:`posts`)."""
        if not self.use_patterns:
            ctr, eps = self.endpoints(configs)
            return self.rule.cells(ctr, eps)
        delta, eps = self.offsets(configs - configs[:, :1, :])
        return self.rule.at_cells(self.rule.relative_cells(delta, eps), configs[:, 0, :])

    def successors_at(self, center: np.ndarray, eps: float) -> tuple[list[list[int]], int]:
        """The engine's rule for one centre with margin eps: (cells, dropped outside)."""
        bc = self.rule.cells(np.asarray(center)[None, :], np.array([eps]))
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
        succs, drops = self.posts(cfg)
        succ, dropped = succs[0], int(drops[0])
        rule_eps = eps
        if self.use_patterns:  # the rule's margin is the pattern's (x_G is exact there)
            ctr, eps, rule_eps = self._shown_pair(cfg, succ, dropped)
        return PostResult(
            self.agent,
            self.order,
            tuple(tuple(int(k) for k in c) for c in cells),
            succ,
            ctr[0].tolist(),
            float(self.radius_for(np.array([rule_eps[0]]))[0]),
            self.r_lower,
            float(eps[0]),
            dropped,
            float(rule_eps[0]),
        )

    def _shown_pair(self, cfg: np.ndarray, succ: list, dropped: int):
        """The centre and margin :meth:`post` shows for a configuration whose successors
        ``succ`` come from the stored pair of its pattern: the tight tier's pair when its
        rule selects exactly the same cells (then it is as true a description of Post and
        its margin is the smallest), else the stored pair.  Returns (centre, eps, rule eps):
        eps is the composed bound of |centre - chi_i(dt)| (the pattern's margin plus the
        rounding of x_G and of the sum, :func:`symabs.rigorous.lattice.offset_endpoints`);
        the rule eps is the pattern's margin, relative to the exact x_G, that selected the
        cells (issue 24 item 4)."""
        oi = self._patterned()
        rel = cfg - cfg[:, :1, :]
        key = rel[0].tobytes()
        if key not in self._tight:
            self._tight[key] = oi.integrate(rel, ())
            self.eps = max(self.eps, float(np.max(self._tight[key][1], initial=0.0)))
        d, e = self._tight[key]
        own = cfg[:, 0, :]
        bc = self.rule.at_cells(self.rule.relative_cells(d, e), own)
        if bc.cells_per_row()[0] == succ and int(bc.totals()[1][0]) == dropped:
            ctr, composed = oi.compose(own, d, e)
            return ctr, composed, e
        d, e = self.offsets(rel)
        ctr, composed = oi.compose(own, d, e)
        return ctr, composed, e

    # -- full tables --------------------------------------------------------------------
    def use_table(self, table: PatternTable) -> None:
        """Read the endpoint offsets and margins from ``table`` (e.g. one read from a store,
        :mod:`symabs.engine.store`); the agents sharing this integrator read it too."""
        self._patterned().use_table(table)

    def use_endpoints(self, endpoints: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]):
        """Read ``(centers, eps)`` of configurations from ``endpoints`` (the general engine's
        stored table, :mod:`symabs.engine.store`) instead of integrating them."""
        self._stored = endpoints

    def patterns(
        self,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
    ) -> PatternTable:
        """The pattern table (translation-invariant agents): every offset pattern's endpoint
        offset and margin, or a refusal with its size (built once per integrator:
        :meth:`PatternTable.build`)."""
        oi = self._patterned()
        if oi.table is None:
            pt = PatternTable.build(
                oi, self.rule, progress, memory_limit, time_limit_s, name=self.agent
            )
            oi.use_table(pt)
            self.eps = max(self.eps, float(pt.eps_max or 0.0))
        return oi.table  # type: ignore[return-value]

    def table(
        self,
        progress: Callable[[float], None] | None = None,
        memory_limit: int = MEMORY_LIMIT,
        time_limit_s: float = TIME_LIMIT_S,
    ) -> TransitionTable:
        """The full TS_i over all configurations (counts exact under the one rule)."""
        if self.use_patterns:
            pt = self.patterns(progress, memory_limit, time_limit_s)
            n_tr, n_dr, posts = pt.counts(progress)
            return TransitionTable(
                self, pt, None, None, n_tr, n_dr, posts.blocking, posts.undecided
            )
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
        transitions = dropped = blocking = undecided = 0
        chunk = 200_000
        for s in range(0, C, chunk):
            multi = self.configurations(np.arange(s, min(C, s + chunk)))
            ctr, e = self.endpoints(multi)
            centers[s : s + len(ctr)], eps[s : s + len(ctr)] = ctr, e
            ins, dr = self.rule.cells(ctr, e).totals()
            transitions, dropped = transitions + int(ins.sum()), dropped + int(dr.sum())
            empty = np.flatnonzero(ins == 0)  # blocking only when dist(c, W) > r_i + eps
            proved = int(np.count_nonzero(beyond(self.grid, ctr[empty], self.rule.far(e[empty]))))
            blocking, undecided = blocking + proved, undecided + len(empty) - proved
            if progress:
                progress(min(1.0, (s + len(ctr)) / C))
        return TransitionTable(self, None, centers, eps, transitions, dropped, blocking, undecided)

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
    return (members, ab.r_lower, ab.steps, ab.tiers, ab.L_F, ab.design.dt, ab.grid)


def shared_groups(abstractions: dict[str, AgentAbstraction]) -> list[list[str]]:
    """Groups of agents with the same reference IVP up to renaming (Section 6: agents 1 and
    3).  In each group the later agents' entries of ``abstractions`` are replaced by
    abstractions over the first one's offset integrator (:meth:`AgentAbstraction.sharing`),
    so the group integrates each pattern once and shares one pattern table.

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> D = design(load_spec("examples/paper_section6.toml"))
    >>> abs_ = {i: AgentAbstraction(D, i) for i in ("1", "2", "3")}
    >>> shared_groups(abs_)
    [['1', '3'], ['2']]
    >>> abs_["3"].integrator is abs_["1"].integrator
    True
    """
    by_sig: dict[Any, list[str]] = {}
    for i, ab in abstractions.items():
        sig = _signature(ab)
        by_sig.setdefault(sig if sig is not None else ("single", i), []).append(i)
    groups = list(by_sig.values())
    for g in groups:
        shared = abstractions[g[0]].integrator
        for i in g[1:]:
            if shared is not None and abstractions[i].integrator is not shared:
                abstractions[i] = abstractions[i].sharing(shared)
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
    #: configurations with no successor inside the workspace for any chi_i(dt) within the
    #: margin: dist(c, W) > r_i + eps, proved (:func:`symabs.model.cells.empty_posts`)
    blocking: int = 0
    #: configurations whose Post inside the workspace is empty under the margin, yet not
    #: provably blocking (e.g. r_i = 0 and chi_i(dt) on a cell face): never counterexamples
    undecided: int = 0

    def _facts(self) -> list[tuple[str, str]]:
        return [
            ("agent", f"agent {self.abstraction.agent}"),
            ("configurations", f"{count_str(self.n_configurations)} configurations"),
            ("transitions", f"{count_str(self.transitions)} transitions"),
            ("blocking configurations", f"{count_str(self.blocking)} blocking"),
            ("undecided configurations", f"{count_str(self.undecided)} undecided"),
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
            assert self.centers is not None and self.eps is not None  # stored pairs
            nbytes = self.centers.nbytes + self.eps.nbytes
        return nbytes / max(1, self.n_configurations)

    def configuration(self, index: int) -> list[list[int]]:
        return self.abstraction.configurations(np.array([index]))[0].tolist()

    def successors(self, index: int) -> list[list[int]]:
        """Post_i for configuration number ``index`` (the one rule)."""
        ab = self.abstraction
        if self.patterns is not None:
            return self.patterns.successors(ab.configurations(np.array([index])))[0][0]
        assert self.centers is not None and self.eps is not None  # stored pairs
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
            eps = self.eps if pt is None else pt.eps
            assert eps is not None
            eps_max = float(np.max(eps, initial=0.0))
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
            "undecided_configurations": self.undecided,
            "r": fraction_str(ab.r_lower),
            "eps_max": eps_max,
            "steps": ab.steps,
            "bytes_per_configuration": self.bytes_per_configuration,
        }
