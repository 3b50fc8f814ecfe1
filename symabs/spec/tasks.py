"""Planning and synthesis tasks (the ``[tasks]`` table of a spec): goals, waypoints, obstacles,
separation, and the synthesis objectives (``reach``, ``safe``, ``reach_avoid``,
``reach_and_stay``, ``patrol``, ``ltl``) over named regions and relative predicates.

A task gives, per agent, a goal region, optional ordered waypoints (visit A, then B, then the
goal) and optional obstacles; shared obstacles and a ``min_distance`` between agents apply to
everyone.  Regions are exact (numbers through :func:`symabs.core.exact.to_fraction`):

* a list of cells ``[[k_1, ..., k_n], ...]`` (multi-indices of the grid, Definition 3.1);
* a box ``{ box = [[lo, hi], ...] }`` in R^n;
* a ball ``{ center = [...], radius = r }`` in R^n (Euclidean, closed).

On a grid a region selects cells exactly (:meth:`Region.mask`): a goal or waypoint is the set
of cells *inside* the region (every point of the closed cell lies in it, so landing anywhere
in such a cell is being in the region); an obstacle excludes every cell *meeting* it (closed
cell and closed region intersect).  Malformed input raises
:class:`~symabs.core.errors.SpecError` naming the field, e.g. ``tasks.1.goal``.

.. code-block:: toml

    [tasks]
    min_distance = "1/2"                          # optional, between any two agents
    obstacles = [{ box = [[-1, 1], [-3, 3]] }]    # optional, shared
    [tasks.1]
    goal = { center = [5, -2], radius = 1 }
    waypoints = [{ box = [[6, 8], [0, 2]] }]      # optional, in order
    obstacles = [{ center = [0, 0], radius = 1 }] # optional, this agent only

Synthesis objectives (docs/synthesis.md) name regions of ``[tasks.regions]`` (or give them
inline) and relative predicates of ``[tasks.predicates]`` (``"distance(i, j) >= d"`` or
``<= d``, the exact box-to-box distance of the two agents' cells, parsed by a regular
expression, never evaluated).  Exactly one objective per agent; a legacy ``goal`` means
*reach and stay* (waypoints first, in order) unless ``reach_only = true``:

.. code-block:: toml

    [tasks.regions]
    home = { box = [[-7, -5], [-2, 0]] }
    far = [[0, 0], [0, 1]]                        # a list of cells
    [tasks.predicates]
    apart = "distance(1, 2) >= 1/10"
    [tasks.1]
    reach_avoid = { reach = "home", avoid = ["far"] }
    keep = ["apart"]                              # holds at every step t = k dt
    mode = "robust"                               # auto | robust | cooperative
    contract = { corridor = 1 }                   # optional: stays within 1 cell of its plan
    [tasks.3]
    ltl = "F home & G !far"

Examples
--------
>>> from decimal import Decimal
>>> from fractions import Fraction as F
>>> ws = ((F(-10), F(10)), (F(-10), F(10)))
>>> t = parse_tasks({"1": {"goal": {"center": [5, -2], "radius": Decimal("1.5")}},
...                  "obstacles": [{"box": [[-1, 1], [-3, 3]]}]}, ["1", "2"], 2, ws)
>>> t.agents["1"].goal.kind, t.agents["1"].goal.radius, len(t.obstacles_for("1"))
('ball', Fraction(3, 2), 1)
>>> try:
...     parse_tasks({"1": {"goal": {"box": [[1, 0], [0, 1]]}}}, ["1"], 2, ws)
... except Exception as exc:
...     print(exc.field)
tasks.1.goal.box[0]
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from enum import StrEnum
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import SpecError
from ..core.exact import exact_box, fraction_str, to_fraction
from .contract import Contract, parse_contract

__all__ = [
    "Region",
    "AgentTask",
    "Tasks",
    "Objective",
    "ObjectiveKind",
    "SynthesisMode",
    "Distance",
    "parse_tasks",
    "load_tasks",
    "split_tasks",
    "parse_distance",
    "TASK_KEYS",
    "AGENT_TASK_KEYS",
]

TASK_KEYS = ("min_distance", "obstacles", "regions", "predicates")
_OBJECTIVE_KEYS = ("goal", "reach", "safe", "reach_avoid", "reach_and_stay", "patrol", "ltl")
#: the fields of ``[tasks.ID]``
AGENT_TASK_KEYS = (
    *_OBJECTIVE_KEYS,
    "waypoints",
    "obstacles",
    "reach_only",
    "keep",
    "mode",
    "contract",
)
_AGENT_KEYS = AGENT_TASK_KEYS
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_DISTANCE = re.compile(
    r"^\s*distance\(\s*([A-Za-z0-9_\-]+)\s*,\s*([A-Za-z0-9_\-]+)\s*\)\s*(>=|<=)\s*"
    r"([0-9][0-9./eE+\-]*)\s*$"
)


class ObjectiveKind(StrEnum):
    """What a synthesised controller guarantees for one agent (docs/synthesis.md)."""

    REACH = "reach"  # eventually inside the region
    SAFE = "safe"  # always inside the region
    REACH_AVOID = "reach_avoid"  # inside the target before meeting an avoided region
    REACH_AND_STAY = "reach_and_stay"  # eventually always inside (waypoints first)
    PATROL = "patrol"  # every region visited infinitely often (Buchi)
    LTL = "ltl"  # an LTLf formula, scored by its language class (synthesis.objectives)


class SynthesisMode(StrEnum):
    """How an agent's controller is synthesised (docs/synthesis.md "Modes")."""

    AUTO = "auto"
    ROBUST = "robust"
    COOPERATIVE = "cooperative"


Box = tuple[tuple[Fraction, Fraction], ...]


@dataclass(frozen=True)
class Region:
    """A set of R^n or of cells: ``kind`` is "cells", "box" or "ball"; ``field`` names where
    it was given (for messages)."""

    field: str
    kind: str
    cells: tuple[tuple[int, ...], ...] = ()
    box: Box = ()
    center: tuple[Fraction, ...] = ()
    radius: Fraction = Fraction(0)

    def to_json(self) -> dict[str, Any]:
        if self.kind == "cells":
            return {"cells": [list(c) for c in self.cells]}
        if self.kind == "box":
            return {"box": [[fraction_str(a), fraction_str(b)] for a, b in self.box]}
        return {
            "center": [fraction_str(c) for c in self.center],
            "radius": fraction_str(self.radius),
        }

    def mask(self, grid: Any, mode: str) -> np.ndarray:
        """Boolean mask over the grid's cells (flat, row-major as ``Grid.ravel``): ``mode``
        "inside" (the closed cell lies in the region) or "meets" (they intersect), decided in
        exact rational arithmetic.  ``grid`` has ``lo``, ``h``, ``counts`` (a
        :class:`symabs.model.cells.Grid`).  Listed cells are checked against the grid."""
        counts = tuple(grid.counts)
        out = np.zeros(counts, dtype=bool)
        if self.kind == "cells":
            for c in self.cells:
                if len(c) != len(counts) or not all(
                    0 <= k < n for k, n in zip(c, counts, strict=False)
                ):
                    raise SpecError(
                        self.field, list(c), f"outside the grid of {list(counts)} cells"
                    )
                out[tuple(c)] = True
            return out.reshape(-1)
        lo, h = tuple(grid.lo), tuple(grid.h)
        if self.kind == "box":
            ranges = [
                _box_range(a, b, g, hj, n, mode)
                for (a, b), g, hj, n in zip(self.box, lo, h, counts, strict=True)
            ]
            if all(len(r) for r in ranges):
                out[np.ix_(*[np.array(r) for r in ranges])] = True
            return out.reshape(-1)
        return self._ball_mask(out, lo, h, counts, mode)

    def _ball_mask(self, out: np.ndarray, lo, h, counts, mode: str) -> np.ndarray:
        """Cells meeting / inside the closed ball, exactly: per axis the squared distance
        from the centre to the cell's interval (meets) or to its far end (inside)."""
        r2 = self.radius * self.radius
        axes = []
        for c, g, hj, n in zip(self.center, lo, h, counts, strict=True):
            k0 = max(0, math.floor((c - self.radius - g) / hj) - 1)
            k1 = min(n - 1, math.floor((c + self.radius - g) / hj) + 1)
            vals = []
            for k in range(k0, k1 + 1):
                a, b = g + k * hj, g + (k + 1) * hj
                d = (
                    (a - c if c < a else (c - b if c > b else Fraction(0)))
                    if mode == "meets"
                    else max(abs(a - c), abs(b - c))
                )
                vals.append((k, d * d))
            axes.append(vals)
        for combo in itertools.product(*axes):
            if sum((d2 for _, d2 in combo), Fraction(0)) <= r2:
                out[tuple(k for k, _ in combo)] = True
        return out.reshape(-1)


def _box_range(a: Fraction, b: Fraction, g: Fraction, h: Fraction, n: int, mode: str) -> range:
    """Indices k of one axis whose cell [g + k h, g + (k+1) h] meets / lies in [a, b]."""
    if mode == "meets":
        k0, k1 = math.ceil((a - g) / h) - 1, math.floor((b - g) / h)
    else:
        k0, k1 = math.ceil((a - g) / h), math.floor((b - g) / h) - 1
    return range(max(k0, 0), min(k1, n - 1) + 1)


@dataclass(frozen=True)
class Distance:
    """A relative predicate ``distance(a, b) >= bound`` (or ``<=``) on two agents' cells, at
    t = k dt: ``>=`` holds when the closed cells are at least ``bound`` apart (so are the
    agents), ``<=`` when every two points of them are at most ``bound`` apart (the largest
    distance of the cells, exact)."""

    field: str
    a: str
    b: str
    at_least: bool
    bound: Fraction

    def holds(self, offset: Sequence[int], h: Sequence[Fraction], some: bool = False) -> bool:
        """The predicate for cells at multi-index offset ``offset`` (b's cell minus a's): for
        every two points of the closed cells, or (``some``) for at least one pair (the
        negation of a negated occurrence: no pair satisfies it).  ``>=`` compares the least
        distance of the cells (``some``: the largest), ``<=`` the largest (``some``: the
        least); per axis they are (|k| - 1) h clipped at 0 and (|k| + 1) h."""
        d2 = Fraction(0)
        least = self.at_least != some
        for k, hk in zip(offset, h, strict=True):
            gap = abs(int(k)) * hk - hk if least else abs(int(k)) * hk + hk
            d2 += max(gap, Fraction(0)) ** 2
        return d2 >= self.bound**2 if self.at_least else d2 <= self.bound**2

    def text(self) -> str:
        op = ">=" if self.at_least else "<="
        return f"distance({self.a}, {self.b}) {op} {fraction_str(self.bound)}"


def parse_distance(text: Any, name: str, agent_ids: Sequence[str]) -> Distance:
    """``"distance(i, j) >= d"`` or ``<= d`` (d >= 0 exact; i, j agents of the spec)."""
    m = _DISTANCE.match(text) if isinstance(text, str) else None
    if m is None:
        raise SpecError(name, text, 'expected "distance(i, j) >= d" or "distance(i, j) <= d"')
    a, b, op, d = m.groups()
    for who in (a, b):
        if who not in agent_ids:
            raise SpecError(
                name, text, f"unknown agent {who!r}; the spec has {list(agent_ids)[:20]}"
            )
    if a == b:
        raise SpecError(name, text, "a distance needs two different agents")
    bound = to_fraction(d, name)
    if bound < 0:
        raise SpecError(name, text, "expected a distance d >= 0")
    return Distance(name, a, b, op == ">=", bound)


@dataclass(frozen=True)
class Objective:
    """One agent's synthesis objective: ``kind`` over ``targets`` (reach, safe, stay: one
    region; patrol: the regions visited infinitely often), ``avoid`` (reach_avoid), the
    ``waypoints`` visited first (a legacy goal) and the ``ltl`` text (its propositions are
    the names of ``[tasks.regions]`` and ``[tasks.predicates]``)."""

    kind: ObjectiveKind
    field: str
    targets: tuple[Region, ...] = ()
    avoid: tuple[Region, ...] = ()
    waypoints: tuple[Region, ...] = ()
    ltl: str | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind.value}
        if self.targets:
            out["targets"] = [r.to_json() for r in self.targets]
        if self.avoid:
            out["avoid"] = [r.to_json() for r in self.avoid]
        if self.waypoints:
            out["waypoints"] = [r.to_json() for r in self.waypoints]
        if self.ltl is not None:
            out["ltl"] = self.ltl
        return out


@dataclass(frozen=True)
class AgentTask:
    """One agent's task: visit ``waypoints`` in order, then the ``goal``; never enter a cell
    meeting one of ``obstacles`` (besides the shared ones).  ``objective`` is what synthesis
    guarantees (a goal: reach and stay, or reach with ``reach_only``); ``keep`` the relative
    predicates that hold at every step; ``mode`` the task's synthesis mode (None: the
    command's); ``contract`` the region the agent commits to stay in for ever
    (:mod:`symabs.spec.contract`; None: derived when needed).  Tasks given by a synthesis
    objective have no ``goal``."""

    agent: str
    goal: Region | None
    waypoints: tuple[Region, ...] = ()
    obstacles: tuple[Region, ...] = ()
    objective: Objective | None = None
    keep: tuple[Distance, ...] = ()
    mode: SynthesisMode | None = None
    contract: Contract | None = None

    @property
    def regions(self) -> tuple[Region, ...]:
        """The regions to visit, in order (waypoints, then the goal; for an objective
        without a goal its target regions)."""
        if self.goal is None:
            obj = self.objective
            return () if obj is None else (*obj.waypoints, *obj.targets)
        return (*self.waypoints, self.goal)

    def to_json(self) -> dict[str, Any]:
        """The task as a ``[tasks.ID]`` table would give it (regions inline): parsing it
        again gives the same task."""
        obj = self.objective
        out: dict[str, Any] = {}
        if self.goal is not None:
            out = {"goal": self.goal.to_json(), "waypoints": [w.to_json() for w in self.waypoints]}
            if obj is not None and obj.kind is ObjectiveKind.REACH:
                out["reach_only"] = True
        elif obj is not None:
            tg = [r.to_json() for r in obj.targets]
            if obj.kind is ObjectiveKind.PATROL:
                out["patrol"] = tg
            elif obj.kind is ObjectiveKind.REACH_AVOID:
                out["reach_avoid"] = {"reach": tg[0], "avoid": [r.to_json() for r in obj.avoid]}
            elif obj.kind is ObjectiveKind.LTL:
                out["ltl"] = obj.ltl
            else:
                out[obj.kind.value] = tg[0]
        out["obstacles"] = [o.to_json() for o in self.obstacles]
        if self.keep:
            out["keep"] = [k.text() for k in self.keep]
        if self.mode is not None:
            out["mode"] = self.mode.value
        if self.contract is not None:
            out["contract"] = self.contract.to_json()
        return out


@dataclass(frozen=True)
class Tasks:
    """The validated ``[tasks]`` table."""

    agents: dict[str, AgentTask] = field(default_factory=dict)
    obstacles: tuple[Region, ...] = ()
    min_distance: Fraction | None = None
    regions: dict[str, Region] = field(default_factory=dict)
    predicates: dict[str, Distance] = field(default_factory=dict)

    def __repr__(self) -> str:
        parts = [
            f"{len(self.agents):,} agents with a goal",
            f"{len(self.obstacles)} shared obstacles",
        ]
        if self.min_distance is not None:
            parts.append(f"min_distance={fraction_str(self.min_distance)}")
        return one_line("Tasks", parts)

    def obstacles_for(self, agent: str) -> tuple[Region, ...]:
        """The shared obstacles and the agent's own."""
        own = self.agents[agent].obstacles if agent in self.agents else ()
        return (*self.obstacles, *own)

    def to_json(self) -> dict[str, Any]:
        return {
            "min_distance": None if self.min_distance is None else fraction_str(self.min_distance),
            "obstacles": [o.to_json() for o in self.obstacles],
            "agents": {i: t.to_json() for i, t in self.agents.items()},
            "regions": {k: r.to_json() for k, r in self.regions.items()},
            "predicates": {k: p.text() for k, p in self.predicates.items()},
        }


def _vector(v: Any, dim: int, name: str) -> tuple[Fraction, ...]:
    if not isinstance(v, list) or len(v) != dim:
        raise SpecError(name, v, f"expected a list of {dim} numbers (dimension mismatch)")
    return tuple(to_fraction(x, f"{name}[{k}]") for k, x in enumerate(v))


def _cells(v: list, dim: int, name: str) -> Region:
    if not v:
        raise SpecError(name, v, "expected a nonempty list of cells")
    out = []
    for k, c in enumerate(v):
        ok = isinstance(c, list) and len(c) == dim
        if not ok or any(isinstance(x, bool) or not isinstance(x, int) or x < 0 for x in c):
            raise SpecError(f"{name}[{k}]", c, f"expected a cell: {dim} integers >= 0")
        out.append(tuple(c))
    return Region(name, "cells", cells=tuple(out))


def _region(v: Any, dim: int, name: str, solid: bool) -> Region:
    """A cells list, box or ball; ``solid`` (goals, waypoints) needs a nonempty interior."""
    if isinstance(v, list):
        if not solid:
            raise SpecError(
                name, v, "obstacles are boxes { box = ... } or balls { center, radius }"
            )
        return _cells(v, dim, name)
    if not isinstance(v, dict):
        raise SpecError(
            name,
            v,
            "expected a list of cells, { box = [[lo, hi], ...] } or { center = [...], radius = r }",
        )
    keys = set(v)
    if keys == {"cells"} and solid:  # the form Region.to_json writes
        return _cells(v["cells"], dim, name)
    if keys == {"box"}:
        b = v["box"]
        if not isinstance(b, list) or len(b) != dim:
            raise SpecError(f"{name}.box", b, f"expected {dim} pairs [lo, hi] (dimension mismatch)")
        return Region(name, "box", box=exact_box(b, f"{name}.box", strict=solid))
    if keys == {"center", "radius"}:
        c = _vector(v["center"], dim, f"{name}.center")
        r = to_fraction(v["radius"], f"{name}.radius")
        if not (r > 0 if solid else r >= 0):
            raise SpecError(
                f"{name}.radius",
                v["radius"],
                "expected a positive number" if solid else "expected a number >= 0",
            )
        return Region(name, "ball", center=c, radius=r)
    raise SpecError(name, v, "expected exactly the keys 'box', or 'center' and 'radius'")


def _meets_workspace(r: Region, ws: Box | None) -> bool:
    if ws is None or r.kind == "cells":
        return True
    if r.kind == "box":
        return all(a <= hi and lo <= b for (a, b), (lo, hi) in zip(r.box, ws, strict=True))
    d2 = Fraction(0)
    for c, (lo, hi) in zip(r.center, ws, strict=True):
        e = lo - c if c < lo else (c - hi if c > hi else Fraction(0))
        d2 += e * e
    return d2 <= r.radius * r.radius


def _region_list(v: Any, dim: int, name: str, solid: bool) -> tuple[Region, ...]:
    if not isinstance(v, list):
        raise SpecError(name, v, "expected a list of regions")
    return tuple(_region(x, dim, f"{name}[{k}]", solid) for k, x in enumerate(v))


class _Context:
    """What an agent's task refers to: the named regions and predicates, the spec's agents,
    the dimension and the workspace."""

    def __init__(self, regions, predicates, ids, dim, ws) -> None:
        self.regions, self.predicates, self.ids, self.dim, self.ws = (
            regions,
            predicates,
            ids,
            dim,
            ws,
        )

    def region(self, v: Any, name: str) -> Region:
        """A region by name (``[tasks.regions]``) or inline; it must meet the workspace."""
        if isinstance(v, str):
            if v not in self.regions:
                raise SpecError(
                    name, v, f"unknown region; [tasks.regions] has {sorted(self.regions)[:20]}"
                )
            return self.regions[v]
        r = _region(v, self.dim, name, True)
        if not _meets_workspace(r, self.ws):
            raise SpecError(r.field, r.to_json(), "does not meet the workspace (system.workspace)")
        return r

    def regions_of(self, v: Any, name: str, nonempty: bool = True) -> tuple[Region, ...]:
        if not isinstance(v, list) or (nonempty and not v):
            raise SpecError(name, v, "expected a nonempty list of regions (names or inline)")
        return tuple(self.region(x, f"{name}[{k}]") for k, x in enumerate(v))


def _objective(name: str, v: dict, ctx: _Context, way: tuple[Region, ...]) -> Objective:
    """The one objective of an agent's table (a goal: reach and stay unless reach_only)."""
    given = [k for k in _OBJECTIVE_KEYS if k in v]
    if len(given) != 1:
        raise SpecError(
            name,
            given or None,
            f"expected exactly one objective of {list(_OBJECTIVE_KEYS)}",
        )
    key = given[0]
    f, val = f"{name}.{key}", v[key]
    if key != "goal" and "waypoints" in v:
        raise SpecError(f"{name}.waypoints", v["waypoints"], "waypoints go with a goal only")
    if "reach_only" in v and (key != "goal" or not isinstance(v["reach_only"], bool)):
        raise SpecError(f"{name}.reach_only", v["reach_only"], "a boolean, with a goal only")
    if key == "goal":
        kind = ObjectiveKind.REACH if v.get("reach_only") else ObjectiveKind.REACH_AND_STAY
        return Objective(kind, f, (ctx.region(val, f),), waypoints=way)
    if key in ("reach", "safe", "reach_and_stay"):
        return Objective(ObjectiveKind(key), f, (ctx.region(val, f),))
    if key == "patrol":
        return Objective(ObjectiveKind.PATROL, f, ctx.regions_of(val, f))
    if key == "reach_avoid":
        if not isinstance(val, dict) or set(val) != {"reach", "avoid"}:
            raise SpecError(f, val, "expected { reach = REGION, avoid = [REGION, ...] }")
        return Objective(
            ObjectiveKind.REACH_AVOID,
            f,
            (ctx.region(val["reach"], f"{f}.reach"),),
            ctx.regions_of(val["avoid"], f"{f}.avoid"),
        )
    if not isinstance(val, str) or not val.strip() or len(val) > 2000:
        raise SpecError(f, val, "expected a formula (a nonempty string of at most 2000 characters)")
    return Objective(ObjectiveKind.LTL, f, ltl=val)


def _agent_task(aid: str, v: Any, ctx: _Context) -> AgentTask:
    name = f"tasks.{aid}"
    if not isinstance(v, dict):
        raise SpecError(
            name, v, "expected a table { goal = ..., waypoints = [...], obstacles = [...] }"
        )
    for key in v:
        if key not in _AGENT_KEYS:
            raise SpecError(f"{name}.{key}", v[key], f"unknown field; expected {list(_AGENT_KEYS)}")
    if not any(k in v for k in _OBJECTIVE_KEYS):
        raise SpecError(
            f"{name}.goal",
            None,
            f"missing: every listed agent needs a goal or one of {_OBJECTIVE_KEYS[1:]}",
        )
    way = tuple(
        ctx.region(x, f"{name}.waypoints[{k}]")
        for k, x in enumerate(_list(v.get("waypoints", []), f"{name}.waypoints"))
    )
    obs = _region_list(v.get("obstacles", []), ctx.dim, f"{name}.obstacles", False)
    objective = _objective(name, v, ctx, way)
    goal = objective.targets[0] if "goal" in v else None
    keep = tuple(
        _keep(x, f"{name}.keep[{k}]", ctx, aid)
        for k, x in enumerate(_list(v.get("keep", []), f"{name}.keep"))
    )
    mode = None
    if "mode" in v:
        try:
            mode = SynthesisMode(v["mode"])
        except ValueError:
            raise SpecError(
                f"{name}.mode", v["mode"], f"expected one of {[m.value for m in SynthesisMode]}"
            ) from None
    contract = (
        parse_contract(v["contract"], f"{name}.contract", ctx.region) if "contract" in v else None
    )
    return AgentTask(aid, goal, way, obs, objective, keep, mode, contract)


def _list(v: Any, name: str) -> list:
    if not isinstance(v, list):
        raise SpecError(name, v, "expected a list")
    return v


def _keep(x: Any, name: str, ctx: _Context, aid: str) -> Distance:
    """A predicate of ``keep``: a name of ``[tasks.predicates]`` or its text; it must be
    about the agent itself."""
    p = ctx.predicates.get(x) if isinstance(x, str) else None
    p = p if p is not None else parse_distance(x, name, ctx.ids)
    if aid not in (p.a, p.b):
        raise SpecError(name, x, f"a kept predicate of agent {aid} must involve agent {aid}")
    return p


def _named(raw: Any, name: str, ctx: _Context, parse) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise SpecError(name, raw, "expected a table of NAME = ...")
    out = {}
    for k, v in raw.items():
        if not _NAME.match(k) or k in ctx.ids:
            raise SpecError(
                f"{name}.{k}",
                v,
                "expected an identifier (letters, digits, _) that is not an agent id",
            )
        out[k] = parse(v, f"{name}.{k}")
    return out


def parse_tasks(raw: Any, agent_ids: Sequence[str], dimension: int, workspace: Box | None) -> Tasks:
    """Validate a ``[tasks]`` table (as read by ``tomllib`` with ``parse_float=Decimal``).

    ``agent_ids`` are the spec's agents, ``dimension`` n and ``workspace`` the box of
    ``[system]`` (None: goals are not checked against it).  The keys of :data:`TASK_KEYS`
    are reserved; every other key is an agent id with a table."""
    if not isinstance(raw, dict):
        raise SpecError("tasks", raw, "expected a table")
    ids = [str(a) for a in agent_ids]
    md = None
    if "min_distance" in raw:
        md = to_fraction(raw["min_distance"], "tasks.min_distance")
        if not md > 0:
            raise SpecError("tasks.min_distance", raw["min_distance"], "expected a positive number")
    shared = _region_list(raw.get("obstacles", []), dimension, "tasks.obstacles", False)
    ctx = _Context({}, {}, ids, dimension, workspace)
    ctx.regions = _named(raw.get("regions"), "tasks.regions", ctx, ctx.region)
    ctx.predicates = _named(
        raw.get("predicates"), "tasks.predicates", ctx, lambda v, f: parse_distance(v, f, ids)
    )
    clash = sorted(set(ctx.regions) & set(ctx.predicates))
    if clash:
        raise SpecError("tasks.predicates", clash, "a name is both a region and a predicate")
    agents = {}
    for key, v in raw.items():
        if key in TASK_KEYS:
            continue
        if key not in ids:
            raise SpecError(
                f"tasks.{key}",
                v,
                f"unknown agent id; the spec has {ids[:20]} (reserved keys: {list(TASK_KEYS)})",
            )
        agents[key] = _agent_task(key, v, ctx)
    if not agents:
        raise SpecError("tasks", sorted(raw), "no agent has a goal ([tasks.ID] goal = ...)")
    return Tasks(agents, shared, md, ctx.regions, ctx.predicates)


_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_\-\"'. ]+?)\s*\]\]?\s*(#.*)?$")


def split_tasks(text: str) -> tuple[str, Any]:
    """``(text without the [tasks] / [tasks.*] tables, the raw [tasks] table or None)`` of a
    TOML spec: the bridge until :func:`symabs.spec.model.parse_spec` accepts ``[tasks]``."""
    try:
        raw = tomllib.loads(text, parse_float=Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", "<text>", f"not valid TOML ({exc})") from None
    out, skip = [], False
    for line in text.splitlines():
        if m := _HEADER.match(line):
            name = m.group(1).strip().strip("\"'")
            skip = name == "tasks" or name.startswith("tasks.")
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n", raw.get("tasks")


def load_tasks(
    path: str | Path, agent_ids: Sequence[str], dimension: int, workspace: Box | None
) -> Tasks:
    """The ``[tasks]`` table of a TOML spec file, validated (see :func:`parse_tasks`)."""
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"), parse_float=Decimal)
    except OSError as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", str(path), f"not valid TOML ({exc})") from None
    if "tasks" not in raw:
        raise SpecError("[tasks]", None, "this command needs a [tasks] section")
    return parse_tasks(raw["tasks"], agent_ids, dimension, workspace)
