"""Planning tasks (the ``[tasks]`` table of a spec): goals, waypoints, obstacles, separation.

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
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import SpecError
from ..core.exact import exact_box, fraction_str, to_fraction

__all__ = [
    "Region",
    "AgentTask",
    "Tasks",
    "parse_tasks",
    "load_tasks",
    "split_tasks",
    "TASK_KEYS",
    "AGENT_TASK_KEYS",
]

TASK_KEYS = ("min_distance", "obstacles")
AGENT_TASK_KEYS = ("goal", "waypoints", "obstacles")  #: the fields of ``[tasks.ID]``
_AGENT_KEYS = AGENT_TASK_KEYS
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
class AgentTask:
    """One agent's task: visit ``waypoints`` in order, then the ``goal``; never enter a cell
    meeting one of ``obstacles`` (besides the shared ones)."""

    agent: str
    goal: Region
    waypoints: tuple[Region, ...] = ()
    obstacles: tuple[Region, ...] = ()

    @property
    def regions(self) -> tuple[Region, ...]:
        """The regions to visit, in order (waypoints, then the goal)."""
        return (*self.waypoints, self.goal)

    def to_json(self) -> dict[str, Any]:
        return {
            "goal": self.goal.to_json(),
            "waypoints": [w.to_json() for w in self.waypoints],
            "obstacles": [o.to_json() for o in self.obstacles],
        }


@dataclass(frozen=True)
class Tasks:
    """The validated ``[tasks]`` table."""

    agents: dict[str, AgentTask] = field(default_factory=dict)
    obstacles: tuple[Region, ...] = ()
    min_distance: Fraction | None = None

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


def _agent_task(aid: str, v: Any, dim: int, ws: Box | None) -> AgentTask:
    name = f"tasks.{aid}"
    if not isinstance(v, dict):
        raise SpecError(
            name, v, "expected a table { goal = ..., waypoints = [...], obstacles = [...] }"
        )
    for key in v:
        if key not in _AGENT_KEYS:
            raise SpecError(f"{name}.{key}", v[key], f"unknown field; expected {list(_AGENT_KEYS)}")
    if "goal" not in v:
        raise SpecError(f"{name}.goal", None, "missing: every listed agent needs a goal")
    goal = _region(v["goal"], dim, f"{name}.goal", True)
    way = _region_list(v.get("waypoints", []), dim, f"{name}.waypoints", True)
    obs = _region_list(v.get("obstacles", []), dim, f"{name}.obstacles", False)
    for r in (goal, *way):
        if not _meets_workspace(r, ws):
            raise SpecError(r.field, r.to_json(), "does not meet the workspace (system.workspace)")
    return AgentTask(aid, goal, way, obs)


def parse_tasks(raw: Any, agent_ids: Sequence[str], dimension: int, workspace: Box | None) -> Tasks:
    """Validate a ``[tasks]`` table (as read by ``tomllib`` with ``parse_float=Decimal``).

    ``agent_ids`` are the spec's agents, ``dimension`` n and ``workspace`` the box of
    ``[system]`` (None: goals are not checked against it).  The keys ``min_distance`` and
    ``obstacles`` are reserved; every other key is an agent id with a table."""
    if not isinstance(raw, dict):
        raise SpecError("tasks", raw, "expected a table")
    ids = [str(a) for a in agent_ids]
    md = None
    if "min_distance" in raw:
        md = to_fraction(raw["min_distance"], "tasks.min_distance")
        if not md > 0:
            raise SpecError("tasks.min_distance", raw["min_distance"], "expected a positive number")
    shared = _region_list(raw.get("obstacles", []), dimension, "tasks.obstacles", False)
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
        agents[key] = _agent_task(key, v, dimension, workspace)
    if not agents:
        raise SpecError("tasks", sorted(raw), "no agent has a goal ([tasks.ID] goal = ...)")
    return Tasks(agents, shared, md)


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
