"""Per-agent transition systems TS_i (Definition 3.15 individual:ts, Definition 2.3).

States are cells, actions m-cell configurations (in the order of
:func:`symabs.neighbors.neighborhood`), and ``l_i -> l_i'`` under a
configuration iff the transition is well posed.  By (planning:condition)
every cell meeting ``B(chi_i(dt), r_i)`` is a successor; the engine reports
the cells meeting ``B(chi_numeric(dt), r_i - eps)`` where eps bounds the
integration error (:mod:`symabs.trajectories`) plus float allowances, so
every reported transition is well posed despite numerical error.  Cells
outside the workspace are dropped and counted, never clipped.

Full tables keep successor sets implicit: one float32 centre per
configuration (n * 4 bytes); :meth:`TransitionTable.successors` recomputes a
set on demand.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from .cells import Grid
from .certificates import Design
from .errors import ResourceRefusal, SpecError
from .exact import fraction_str
from .trajectories import ReferenceSystem, error_bound, rk4_steps_for

__all__ = [
    "AgentAbstraction",
    "PostResult",
    "TransitionTable",
    "count_cells_in_balls",
    "MEMORY_LIMIT",
]

MEMORY_LIMIT = 8 * 2**30
_FLOAT_ALLOW = 1e-9


@dataclass(frozen=True)
class PostResult:
    agent: str
    order: tuple[str, ...]
    cells: tuple[tuple[int, ...], ...]
    successors: list[list[int]]
    center: list[float]
    radius: Fraction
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
            "radius": f"{float(self.radius):.17g}",
            "r": fraction_str(self.r_lower),
            "eps": self.eps,
            "dropped_outside_workspace": self.dropped,
            "well_posed": self.well_posed,
        }


def count_cells_in_balls(
    grid: Grid, centers: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each centre (C, n), the number of grid cells meeting the closed ball of the
    given radius, and the number of such cells outside the workspace (dropped).

    Vectorised column method: for each offset of the first n-1 axes, the slice
    of the ball in the last axis is an interval whose cell range is counted.
    """
    c = np.asarray(centers, dtype=float)
    n = grid.dimension
    lo = np.array([float(a) for a in grid.lo])
    h = np.array([float(x) for x in grid.h])
    cnt = np.array(grid.counts)
    u = (c - lo) / h  # centre in cell units
    # the ball spans the columns floor((c - r - lo)/h) .. floor((c + r - lo)/h)
    R = [int(math.ceil(2 * radius / h[j])) for j in range(n)]
    base = np.floor(u[:, : n - 1] - radius / h[: n - 1]).astype(np.int64)
    inside = np.zeros(len(c), dtype=np.int64)
    total = np.zeros(len(c), dtype=np.int64)
    import itertools

    offs = list(itertools.product(*[range(0, R[j] + 1) for j in range(n - 1)]))
    r2 = radius * radius
    for off in offs:
        k = base + np.array(off, dtype=np.int64)  # (C, n-1) cell indices of the column
        d2 = np.zeros(len(c))
        ok_axis = np.ones(len(c), dtype=bool)
        for j in range(n - 1):
            a = lo[j] + k[:, j] * h[j]
            e = np.maximum(np.maximum(a - c[:, j], c[:, j] - (a + h[j])), 0.0)
            d2 += e * e
            ok_axis &= (k[:, j] >= 0) & (k[:, j] < cnt[j])
        rem = r2 - d2
        hit = rem >= 0
        w = np.sqrt(np.where(hit, rem, 0.0))
        jl = n - 1
        k0 = np.floor((c[:, jl] - w - lo[jl]) / h[jl]).astype(np.int64)
        k1 = np.floor((c[:, jl] + w - lo[jl]) / h[jl]).astype(np.int64)
        num = np.where(hit, k1 - k0 + 1, 0)
        total += num
        a0 = np.maximum(k0, 0)
        a1 = np.minimum(k1, cnt[jl] - 1)
        inside += np.where(hit & ok_axis, np.maximum(a1 - a0 + 1, 0), 0)
    return inside, total - inside


class AgentAbstraction:
    """TS_i of one agent over the design's grid.

    Parameters
    ----------
    design : a :class:`symabs.certificates.Design` with a grid
    agent : the agent id
    eps_target : integration error to aim for (default: 1e-3 r_i)
    """

    def __init__(
        self,
        design: Design,
        agent: str,
        eps_target: float | None = None,
        max_steps: int | None = None,
    ) -> None:
        if design.grid is None:
            raise SpecError("system.workspace", None, "transition systems need a workspace grid")
        if agent not in design.agents:
            raise SpecError("--agent", agent, f"unknown agent; the spec has {list(design.agents)}")
        self.design = design
        self.agent = agent
        self.grid = design.grid
        spec = design.spec
        self.ref = ReferenceSystem.build(spec, agent, spec.design.m)
        self.order = self.ref.order
        self.r_lower = design.agents[agent].zeta.radius_lower()
        b = spec.bounds
        self._consts = (float(b.M), float(b.L1), float(b.L2), design.nmax, float(design.dt))
        target = eps_target if eps_target is not None else 5e-3 * float(self.r_lower)
        steps = rk4_steps_for(target, *self._consts)
        if max_steps is None:
            max_steps = 4096 if self.ref.translation_invariant else 256
        self.steps = min(max(steps, 4), max_steps)
        scale = float(
            max(max(abs(a), abs(c)) for a, c in zip(self.grid.lo, self.grid.hi, strict=True))
        )
        self.eps = error_bound(*self._consts, self.steps, scale=scale + float(b.M * design.dt))
        self.radius = float(self.r_lower) - self.eps - _FLOAT_ALLOW * (1 + scale)

    @property
    def n_members(self) -> int:
        return len(self.order)

    def n_configurations(self) -> int:
        return self.grid.n_cells**self.n_members

    # -- reference endpoints --------------------------------------------------------
    def endpoints(
        self, configs: np.ndarray, progress: Callable[[float], None] | None = None
    ) -> np.ndarray:
        """chi_i(dt) (numerical) for configurations (C, A, n) of multi-indices."""
        configs = np.asarray(configs, dtype=np.int64)
        centers = self.grid.centers(configs)
        if self.ref.translation_invariant:
            rel = configs - configs[:, :1, :]
            flat = rel.reshape(len(rel), -1)
            uniq, inv = np.unique(flat, axis=0, return_inverse=True)
            h = np.array([float(x) for x in self.grid.h])
            X0 = uniq.reshape(len(uniq), self.n_members, -1) * h
            X, _ = self.ref.integrate(X0, self.design.dt, self.steps)
            delta = X[:, 0, :] - X0[:, 0, :]
            return centers[:, 0, :] + delta[inv.reshape(-1)]
        out = np.empty((len(configs), self.grid.dimension))
        chunk = 200_000
        for s in range(0, len(configs), chunk):
            X, _ = self.ref.integrate(centers[s : s + chunk], self.design.dt, self.steps)
            out[s : s + chunk] = X[:, 0, :]
            if progress:
                progress(min(1.0, (s + chunk) / len(configs)))
        return out

    def successors_at(
        self, center: np.ndarray, radius: float | None = None
    ) -> tuple[list[list[int]], int]:
        """The cells meeting B(center, radius) by the exact rational ball-box test (the float
        centre is an exact binary rational), default radius r_i - eps; returns
        (cells in the workspace, number dropped outside it)."""
        rad = self.radius if radius is None else radius
        if rad <= 0:
            return [], 0
        return self.grid.cells_meeting_ball(
            tuple(Fraction(float(x)) for x in center), Fraction(rad)
        )

    def post(self, cells: Sequence[Sequence[int]]) -> PostResult:
        """Post_i(l_i; configuration) on the fly; ``cells`` follow ``self.order``."""
        if len(cells) != self.n_members:
            raise SpecError(
                "--cells",
                [list(c) for c in cells],
                f"agent {self.agent} needs {self.n_members} cells, one per member of "
                f"its m-neighbour set in the order {list(self.order)}",
            )
        for c in cells:
            try:
                self.grid.check_index(c)
            except ValueError as exc:
                raise SpecError("--cells", list(c), str(exc)) from None
        cfg = np.array([cells], dtype=np.int64)
        center = self.endpoints(cfg)[0]
        succ, dropped = self.successors_at(center)
        return PostResult(
            self.agent,
            self.order,
            tuple(tuple(int(k) for k in c) for c in cells),
            succ,
            center.tolist(),
            Fraction(max(self.radius, 0.0)),
            self.r_lower,
            self.eps,
            dropped,
        )

    def table(
        self, progress: Callable[[float], None] | None = None, memory_limit: int = MEMORY_LIMIT
    ) -> TransitionTable:
        """The full table over all configurations, or a refusal with the size estimate."""
        C = self.n_configurations()
        n = self.grid.dimension
        need = C * n * 4  # float32 centres; successor sets and counts are not kept
        work = min(C, 1_000_000) * (self.n_members * n * 8 * 4 + 64)
        if need + work > memory_limit:
            raise ResourceRefusal(
                f"the full table of agent {self.agent} ({C:,} configurations = "
                f"{self.grid.n_cells:,}^{self.n_members})",
                need + work,
                memory_limit,
            )
        centers = np.empty((C, n), dtype=np.float32)
        transitions = 0
        dropped = 0
        store_err = (
            float(np.finfo(np.float32).eps)
            * 2
            * (
                1
                + max(abs(float(x)) for x in (*self.grid.lo, *self.grid.hi))
                + 2 * float(self.r_lower)
            )
        )
        radius = self.radius - store_err
        chunk = 1_000_000
        ncell = self.grid.n_cells
        A = self.n_members
        delta_table = self._delta_table()
        for s in range(0, C, chunk):
            flat = np.arange(s, min(C, s + chunk), dtype=np.int64)
            members = np.stack(np.unravel_index(flat, (ncell,) * A), axis=1)  # (c, A)
            multi = self.grid.unravel(members)  # (c, A, n)
            if delta_table is not None:
                if A == 1:
                    key = np.zeros(len(flat), dtype=np.int64)
                else:
                    rel = (multi[:, 1:, :] - multi[:, :1, :]).reshape(len(flat), -1)
                    key = np.ravel_multi_index(tuple((rel + delta_table[1]).T), delta_table[2])
                ctr = self.grid.centers(multi[:, 0, :]) + delta_table[0][key]
            else:
                ctr = self.endpoints(multi)
            c32 = ctr.astype(np.float32)
            centers[s : s + len(flat)] = c32
            ins, dr = count_cells_in_balls(self.grid, c32.astype(float), radius)
            transitions += int(ins.sum())
            dropped += int(dr.sum())
            if progress:
                progress(min(1.0, (s + len(flat)) / C))
        return TransitionTable(self, centers, radius, transitions, dropped)

    def _delta_table(self) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]] | None:
        """Endpoint offsets for every relative configuration, when translation invariant
        and small enough; indexed by the mixed-radix key of the offsets."""
        if not self.ref.translation_invariant:
            return None
        A, n = self.n_members, self.grid.dimension
        if A == 1:
            dims: tuple[int, ...] = (1,)
            X0 = np.zeros((1, 1, n))
            X, _ = self.ref.integrate(X0, self.design.dt, self.steps)
            return (X[:, 0, :] - X0[:, 0, :]), np.zeros(1, dtype=np.int64), dims
        spans = [2 * c - 1 for c in self.grid.counts] * (A - 1)
        if math.prod(spans) > 4_000_000:
            return None
        shift = np.array([c - 1 for c in self.grid.counts] * (A - 1), dtype=np.int64)
        grids = np.stack(np.unravel_index(np.arange(math.prod(spans)), spans), axis=1) - shift
        h = np.array([float(x) for x in self.grid.h])
        X0 = np.concatenate(
            [np.zeros((len(grids), 1, n)), grids.reshape(len(grids), A - 1, n) * h], axis=1
        )
        X, _ = self.ref.integrate(X0, self.design.dt, self.steps)
        return X[:, 0, :] - X0[:, 0, :], shift, tuple(spans)


@dataclass
class TransitionTable:
    """The full TS_i of one agent with implicit successor sets."""

    abstraction: AgentAbstraction
    centers: np.ndarray  # (C, n) float32
    radius: float
    transitions: int
    dropped: int

    @property
    def n_configurations(self) -> int:
        return len(self.centers)

    @property
    def bytes_per_configuration(self) -> float:
        return self.centers.nbytes / max(1, len(self.centers))

    def configuration(self, index: int) -> list[list[int]]:
        ab = self.abstraction
        members = np.unravel_index(index, (ab.grid.n_cells,) * ab.n_members)
        return ab.grid.unravel(np.array(members)).tolist()

    def successors(self, index: int) -> list[list[int]]:
        """Post_i for configuration number ``index`` (exact ball-box test)."""
        return self.abstraction.successors_at(self.centers[index], self.radius)[0]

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
        return {
            "agent": ab.agent,
            "order": list(ab.order),
            "configurations": self.n_configurations,
            "transitions": self.transitions,
            "dropped_outside_workspace": self.dropped,
            "radius": self.radius,
            "eps": ab.eps,
            "steps": ab.steps,
            "bytes_per_configuration": self.bytes_per_configuration,
        }
