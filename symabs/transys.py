"""Per-agent transition systems TS_i (Definition 3.15 individual:ts, Definition 2.3).

States are cells, actions m-cell configurations (in the order of
:func:`symabs.neighbors.neighborhood`), and ``l_i -> l_i'`` under a configuration iff the
transition is well posed.  By (planning:condition) every cell meeting B(chi_i(dt), r_i) is a
successor.  The engine knows chi_i(dt) only as a float ``c`` with a *proven* error bound
``eps`` (:meth:`symabs.trajectories.ReferenceSystem.integrate_validated`, floating point
included), so it reports, for each configuration, exactly the cells of the one rule
:func:`symabs.cells.ball_cells` with radius ``rho = r_i - eps`` (rounded down):

* rho > 0: the cells meeting B(c, rho) -- each meets B(chi_i(dt), r_i);
* rho <= 0: the cells containing B(c, -rho) -- each contains chi_i(dt), which is what
  (planning:condition) gives for r_i <= eps (e.g. r_i = 0 when lambda_low = 0).

Every reported transition is therefore well posed; ``post``, ``table`` (counts and exports)
and reachability use this same rule.  Cells outside the workspace are dropped and counted,
never clipped.

Translation-invariant agents (f_l(x + c) = f_l(x) for every member, decided soundly by
:mod:`symabs.expressions`) have chi_i(dt) - x_{l_i,G} depending only on the cell offsets of
the members relative to agent i: the full table is then the *pattern table*, one endpoint
offset and one margin per offset pattern; successors and counts of any configuration derive
from it.

Examples
--------
>>> from symabs.design import design
>>> from symabs.spec import load_spec
>>> ab = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "1")
>>> res = ab.post([[41, 30], [30, 30]])
>>> len(res.successors), res.eps < 1e-6
(9, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from .cells import Grid, ball_cells
from .design import Design
from .errors import ResourceRefusal, SpecError, UnknownAgent
from .exact import fraction_str
from .integrate import lattice_error
from .trajectories import ReferenceSystem

__all__ = [
    "AgentAbstraction",
    "PostResult",
    "TransitionTable",
    "PatternTable",
    "MEMORY_LIMIT",
    "DEFAULT_STEPS",
]

MEMORY_LIMIT = 8 * 2**30
DEFAULT_STEPS = 16
_U = 2.0**-53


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
    design : a :class:`symabs.design.Design` with a grid.
    agent : the agent id.
    steps : RK4 steps of the reference trajectories (refined where the proven margin needs).
    patterns : use offset patterns (default: exactly when the agent is translation invariant;
        False forces the general engine, e.g. to cross-check).
    """

    def __init__(
        self, design: Design, agent: str, steps: int = DEFAULT_STEPS, patterns: bool | None = None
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
        self.eps = 0.0  # the largest margin met so far (reports)
        self.use_patterns = self.ref.translation_invariant if patterns is None else bool(patterns)
        if self.use_patterns and not self.ref.translation_invariant:
            raise SpecError(f"agents.{agent}.dynamics", None,
                            "offset patterns need translation-invariant dynamics")  # fmt: skip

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
        X, eps, _ = self.ref.integrate_validated(centers, self.design.dt, self.steps,
                                                 L_F=self.L_F, x0_err=x0_err, nodes=False)  # fmt: skip
        self.eps = max(self.eps, float(np.max(eps, initial=0.0)))
        return X[:, 0, :], eps

    def _offsets(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """chi_i(dt) - x_{l_i,G} and its margin for offset patterns rel (P, A, n), computed
        once per pattern (a cache keyed by the pattern; the pattern table fills it whole)."""
        if self._patterns is not None:
            return self._patterns.lookup(rel)
        keys = [r.tobytes() for r in rel]
        todo = [k for k, key in enumerate(keys) if key not in self._cache]
        if todo:
            d, e = self._integrate_offsets(rel[todo])
            for k, dk, ek in zip(todo, d, e, strict=True):
                self._cache[keys[k]] = (dk, ek)
        got = [self._cache[key] for key in keys]
        return np.array([g[0] for g in got]), np.array([g[1] for g in got])

    def _integrate_offsets(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X0 = rel * self._h
        x0_err = lattice_error(X0, [0] * self.grid.dimension, self.grid.h, rel)
        X, eps, _ = self.ref.integrate_validated(X0, self.design.dt, self.steps, L_F=self.L_F,
                                                 x0_err=x0_err, nodes=False)  # fmt: skip
        self.eps = max(self.eps, float(np.max(eps, initial=0.0)))
        return X[:, 0, :] - X0[:, 0, :], eps

    def _compose(self, cell: np.ndarray, delta: np.ndarray, eps: np.ndarray):  # noqa: ANN202
        """x_G + delta with the errors of x_G's float value and of the sum added."""
        xg = self.grid.centers(cell)
        off = [a + h / 2 for a, h in zip(self.grid.lo, self.grid.h, strict=True)]
        e_xg = lattice_error(xg[:, None, :], off, self.grid.h, cell[:, None, :])
        ctr = xg + delta
        e_sum = np.nextafter(_U * np.linalg.norm(ctr, axis=-1) * 1.0000001, np.inf)
        return ctr, np.nextafter(eps + e_xg + e_sum, np.inf)

    def successors_at(self, center: np.ndarray, eps: float) -> tuple[list[list[int]], int]:
        """The engine's rule for one centre with margin eps: (cells, dropped outside)."""
        bc = ball_cells(self.grid, np.asarray(center)[None, :], self.radius_for([eps]))
        ins, dropped = bc.totals()
        return bc.cells(0), int(dropped[0])

    def post(self, cells: Sequence[Sequence[int]]) -> PostResult:
        """Post_i(l_i; configuration) on the fly; ``cells`` follow ``self.order``."""
        if len(cells) != self.n_members:
            raise SpecError(
                "cells",
                [list(c) for c in cells],
                f"agent {self.agent} needs {self.n_members} cells, one per member of "
                f"its m-neighbour set in the order {list(self.order)}",
            )
        for c in cells:
            self.grid.check_index(c)
        ctr, eps = self.endpoints(np.array([cells], dtype=np.int64))
        succ, dropped = self.successors_at(ctr[0], float(eps[0]))
        return PostResult(
            self.agent, self.order, tuple(tuple(int(k) for k in c) for c in cells), succ,
            ctr[0].tolist(), float(self.radius_for([eps[0]])[0]), self.r_lower, float(eps[0]),
            dropped,
        )  # fmt: skip

    # -- full tables --------------------------------------------------------------------
    def patterns(self, progress: Callable[[float], None] | None = None) -> PatternTable:
        """The pattern table (translation-invariant agents): every offset pattern's endpoint
        offset and margin, or a refusal with its size."""
        if not self.use_patterns:
            raise SpecError(f"agents.{self.agent}.dynamics", None,
                            "a pattern table needs translation-invariant dynamics")  # fmt: skip
        if self._patterns is None:
            self._patterns = PatternTable.build(self, progress)
        return self._patterns

    def table(
        self, progress: Callable[[float], None] | None = None, memory_limit: int = MEMORY_LIMIT
    ) -> TransitionTable:
        """The full TS_i over all configurations (counts exact under the one rule)."""
        if self.use_patterns:
            pt = self.patterns(progress)
            return TransitionTable(self, pt, None, None, *pt.count_transitions(progress))
        C = self.n_configurations()
        need = C * (self.grid.dimension * 8 + 8)
        if need > memory_limit:
            raise ResourceRefusal(
                f"the full table of agent {self.agent} ({C:,} configurations = "
                f"{self.grid.n_cells:,}^{self.n_members})", need, memory_limit,
            )  # fmt: skip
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


@dataclass
class PatternTable:
    """Endpoint offsets chi_i(dt) - x_{l_i,G} and margins per offset pattern.

    Patterns are the offsets of the other members' cells relative to agent i's cell, each
    coordinate in ``-(c_j - 1) .. c_j - 1``; the key of a pattern is its mixed-radix index."""

    abstraction: AgentAbstraction
    delta: np.ndarray  # (P, n)
    eps: np.ndarray  # (P,)
    spans: tuple[int, ...]
    shift: np.ndarray

    @staticmethod
    def build(ab: AgentAbstraction, progress: Callable[[float], None] | None = None) -> PatternTable:
        A, n = ab.n_members, ab.grid.dimension
        spans = tuple([2 * c - 1 for c in ab.grid.counts] * (A - 1))
        P = math.prod(spans) if spans else 1
        if P * (n + 1) * 8 * 4 > MEMORY_LIMIT:
            raise ResourceRefusal(f"the pattern table of agent {ab.agent} ({P:,} patterns)",
                                  P * (n + 1) * 32, MEMORY_LIMIT)  # fmt: skip
        shift = np.array([c - 1 for c in ab.grid.counts] * (A - 1), dtype=np.int64)
        delta, eps = np.empty((P, n)), np.empty(P)
        chunk = 100_000
        for s in range(0, P, chunk):
            keys = np.arange(s, min(P, s + chunk))
            rel = _pattern_offsets(keys, spans, shift, A, n)
            delta[keys], eps[keys] = ab._integrate_offsets(rel)
            if progress:
                progress(0.5 * min(1.0, (s + len(keys)) / P))
        return PatternTable(ab, delta, eps, spans, shift)

    def lookup(self, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Endpoint offsets and margins of offset patterns rel (P, A, n)."""
        if len(self.spans) == 0:
            k = np.zeros(len(rel), dtype=np.int64)
        else:
            flat = rel[:, 1:, :].reshape(len(rel), -1) + self.shift
            k = np.ravel_multi_index(tuple(flat.T), self.spans)
        return self.delta[k], self.eps[k]

    def key(self, configs: np.ndarray) -> np.ndarray:
        """Pattern keys of configurations (C, A, n)."""
        if len(self.spans) == 0:
            return np.zeros(len(configs), dtype=np.int64)
        rel = (configs[:, 1:, :] - configs[:, :1, :]).reshape(len(configs), -1)
        return np.ravel_multi_index(tuple((rel + self.shift).T), self.spans)

    def endpoints(self, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = self.key(configs)
        return self.abstraction._compose(configs[:, 0, :], self.delta[k], self.eps[k])

    def count_transitions(self, progress: Callable[[float], None] | None = None):  # noqa: ANN201
        """Exact transition counts over all configurations: for every pattern, the agent's
        own cell ranges over the grid (other members follow); counted in chunks."""
        ab = self.abstraction
        grid = ab.grid
        own = grid.unravel(np.arange(grid.n_cells))  # (N, n)
        A, n = ab.n_members, grid.dimension
        P = len(self.delta)
        rel = _pattern_offsets(np.arange(P), self.spans, self.shift, A, n)
        cnt = np.array(grid.counts)
        transitions = dropped = blocking = 0
        per = max(1, 2_000_000 // grid.n_cells)
        for s in range(0, P, per):
            r = rel[s : s + per]  # (p, A, n)
            cfg = own[None, :, None, :] + r[:, None, :, :]  # (p, N, A, n)
            valid = np.all((cfg >= 0) & (cfg < cnt), axis=(-1, -2))  # members inside the grid
            pk, ok = np.nonzero(valid)
            if len(pk):
                ctr, e = ab._compose(own[ok], self.delta[s + pk], self.eps[s + pk])
                ins, dr = ball_cells(grid, ctr, ab.radius_for(e)).totals()
                transitions, dropped = transitions + int(ins.sum()), dropped + int(dr.sum())
                blocking += int(np.count_nonzero(ins == 0))
            if progress:
                progress(0.5 + 0.5 * min(1.0, (s + len(r)) / P))
        return transitions, dropped, blocking


def _pattern_offsets(keys: np.ndarray, spans, shift, A: int, n: int) -> np.ndarray:  # noqa: ANN001
    """Offset patterns (k, A, n) of pattern keys: agent i at 0, the others relative to it."""
    zero = np.zeros((len(keys), 1, n), dtype=np.int64)
    if A == 1:
        return zero
    rel = np.stack(np.unravel_index(keys, spans), axis=1) - shift
    return np.concatenate([zero, rel.reshape(len(keys), A - 1, n)], axis=1)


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

    @property
    def n_configurations(self) -> int:
        return self.abstraction.n_configurations()

    @property
    def bytes_per_configuration(self) -> float:
        if self.patterns is not None:
            nbytes = self.patterns.delta.nbytes + self.patterns.eps.nbytes
        else:
            nbytes = self.centers.nbytes + self.eps.nbytes
        return nbytes / max(1, self.n_configurations)

    def configuration(self, index: int) -> list[list[int]]:
        return self.abstraction.configurations(np.array([index]))[0].tolist()

    def successors(self, index: int) -> list[list[int]]:
        """Post_i for configuration number ``index`` (the one rule)."""
        ab = self.abstraction
        if self.patterns is not None:
            ctr, e = self.patterns.endpoints(ab.configurations(np.array([index])))
            return ab.successors_at(ctr[0], float(e[0]))[0]
        return ab.successors_at(self.centers[index], float(self.eps[index]))[0]

    def to_networkx(self, limit: int = 10_000):  # noqa: ANN201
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
        eps = self.patterns.eps if self.patterns is not None else self.eps
        return {
            "agent": ab.agent,
            "order": list(ab.order),
            "configurations": self.n_configurations,
            "patterns": None if self.patterns is None else len(self.patterns.delta),
            "transitions": self.transitions,
            "dropped_outside_workspace": self.dropped,
            "blocking_configurations": self.blocking,
            "r": fraction_str(ab.r_lower),
            "eps_max": float(np.max(eps, initial=0.0)),
            "steps": ab.steps,
            "bytes_per_configuration": self.bytes_per_configuration,
        }
