"""Hybrid feedback laws and closed-loop execution (Section 4, Proposition 3.18).

For a cell configuration and a successor chosen for every agent, each agent i gets the law
(feedback:ki) ``k = k_1 + k_2 + k_3`` with ``k_1 = f_i(chi_i(t), chi_j(t)) - f_i(x_i, x_j)``
(feedback:ki1), ``k_2 = (x_G - x_i0)/dt`` (feedback:ki2), ``k_3 = zeta_i(t) w_i``
(feedback:ki3:plan) and ``w_i = (x_i' - chi_i(dt)) / Z_i(dt)`` (vector:wi), where the target
x_i' lies in the chosen cell within r_i - eps of the numerical chi_i(dt) (hence within r_i of
the exact one); when the engine's rule is containment (r_i <= eps, e.g. r_i = 0) the target
is chi_i(dt) itself and w_i = 0.  The coupled closed loop of all agents is integrated at once
with the package's RK4 (:func:`symabs.rigorous.integrate.rk4`); exogenous agents (a prescribed constant
velocity, as agent 2 in Section 6) are not controlled.  This is a *simulation*: each step
reports whether every agent landed in its chosen cell at dt and the largest |v_i(t)| seen
(feedback:consistency), which the reports mark as simulated.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> D = design(load_spec("examples/paper_section6.toml"))
>>> abs_ = {i: AgentAbstraction(D, i) for i in ("1", "2")}
>>> x0 = {"1": [9.0, 4.0], "2": [4.0, 4.0]}
>>> post = abs_["1"].post([[41, 30], [30, 30]]).successors
>>> r = closed_loop_step(D, abs_, x0, {"1": post[0]}, exogenous={"2": [-1.0, -4.0]},
...                      agents=["1", "2"])
>>> r.landed["1"], r.max_v["1"] <= 5
(True, True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import SpecError
from ..engine.transys import AgentAbstraction
from ..rigorous.integrate import rk4
from ..theory.design import Design

__all__ = ["StepResult", "closed_loop_step", "execute_plan", "target_point"]

Exogenous = Mapping[str, Sequence[float] | np.ndarray]


@dataclass
class StepResult:
    """One closed-loop step of Proposition 3.18 (a simulation)."""

    start: dict[str, list[float]]
    end: dict[str, list[float]]
    cells: dict[str, list[int]]
    targets: dict[str, list[int]]
    target_points: dict[str, list[float]]
    landed: dict[str, bool]
    landing_error: dict[str, float]
    max_v: dict[str, float]
    times: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    path: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    def __repr__(self) -> str:
        v = max(self.max_v.values(), default=0.0)
        return one_line(
            "StepResult",
            [
                f"{len(self.landed)} agents",
                f"{sum(self.landed.values())} landed",
                f"max |v| {v:.6g}",
            ],
        )

    @property
    def ok(self) -> bool:
        return all(self.landed.values())

    def to_json(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "end": self.end,
            "cells": self.cells,
            "targets": self.targets,
            "target_points": self.target_points,
            "landed": self.landed,
            "landing_error": self.landing_error,
            "max_abs_v": self.max_v,
            "method": "simulation",
        }


def target_point(
    ab: AgentAbstraction, center: np.ndarray, eps: float, cell: Sequence[int]
) -> np.ndarray | None:
    """The target x_i' in ``cell`` for the numerical chi_i(dt) ``center`` with margin eps:
    the point of the cell closest to the centre, pulled slightly into the cell while it stays
    within r_i - eps; None when the rule is containment (target chi_i(dt), w_i = 0).  An error
    if the cell is not in Post_i (planning:condition)."""
    succ, _ = ab.successors_at(center, eps)
    if list(map(int, cell)) not in succ:
        raise SpecError("targets", list(cell), f"the cell is not in Post_{ab.agent} here")
    rho = float(ab.radius_for(np.array([eps]))[0])
    if rho <= 0:
        return None
    lo, hi = ab.grid.box(cell)
    lo_f, hi_f = np.array([float(x) for x in lo]), np.array([float(x) for x in hi])
    p = np.clip(center, lo_f, hi_f)
    q = p + 1e-7 * ((lo_f + hi_f) / 2 - p)
    return q if np.linalg.norm(q - center) <= rho else p


def _canon(node: Any, reads: dict[str, int]) -> Any:
    """The expression tree with every position leaf replaced by its place in ``reads``:
    equal keys mean equal functions of the read positions (agents renamed)."""
    if not hasattr(node, "op"):
        return node
    if node.op == "pos":
        return ("pos", reads.get(node.args[0], node.args[0]))
    return (node.op, tuple(_canon(a, reads) for a in node.args), node.shape)


class _Fields:
    """Many dynamics f_a on rows of one state array (..., R, n), evaluated group by group:
    the items whose expressions are equal up to renaming (:func:`_canon`) are one call of
    :meth:`~symabs.spec.expressions.Expression.evaluate` on stacked rows.  Elementwise, so the
    values are those of one call per item, bit for bit."""

    def __init__(self, items: list[tuple[Any, list[str], int, list[int]]]) -> None:
        groups: dict[Any, list] = {}
        for ex, ids, out_row, rows in items:
            if ex is None or ex.is_zero:
                continue
            key = _canon(ex.root, {a: k for k, a in enumerate(ids)})
            try:
                hash(key)
            except TypeError:  # an unhashable constant: no grouping for this item
                key = ("item", out_row)
            groups.setdefault(key, [ex, ids, [], []])
            groups[key][2].append(out_row)
            groups[key][3].append(rows)
        self.groups = [
            (ex, [(a, _index(np.array(r)[:, k])) for k, a in enumerate(ids)], _index(o), len(o))
            for ex, ids, o, r in groups.values()
        ]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        out = np.zeros(X.shape, dtype=X.dtype)
        for ex, cols, outs, count in self.groups:
            val = ex.evaluate({a: X[..., idx, :] for a, idx in cols})
            shape = (*X.shape[:-2], count, X.shape[-1])
            out[..., outs, :] = val if val.shape == shape else np.broadcast_to(val, shape)
        return out


def _index(rows: Sequence[int] | np.ndarray) -> slice | np.ndarray:
    """The rows as a slice when they are consecutive (a view instead of a copy: the same
    values), else as an index array."""
    rows = np.asarray(rows, dtype=np.int64)
    if len(rows) and np.array_equal(rows, np.arange(rows[0], rows[0] + len(rows))):
        return slice(int(rows[0]), int(rows[0]) + len(rows))
    return rows


def _reference_items(ab: AgentAbstraction, base: int) -> list:
    """The moving members of agent i's reference IVP as :class:`_Fields` items (rows from
    ``base``), as :meth:`symabs.model.trajectories.ReferenceSystem.rhs` evaluates them."""
    ref, items = ab.ref, []
    for k, idx in ref.nbr_index.items():
        a = ref.order[k]
        ids = [a, *ref.dyn.neighbors[a]]
        items.append((ref.dyn.exprs[a], ids, base + k, [base + k] + [base + x for x in idx]))
    return items


def _plans(design: Design, abstractions, cells, targets, ctrl, steps: int) -> dict:
    """Every controlled agent's law for one step: the reference trajectories of all of them
    in one RK4 (the same values as one ``ReferenceSystem.integrate`` each), x_G, w_i and
    the target."""
    grid, items, cfgs, base = design.required_grid(), [], {}, 0
    for i in ctrl:
        ab = abstractions[i]
        cfgs[i] = (np.array([[cells[a] for a in ab.order]], dtype=np.int64), base)
        items += _reference_items(ab, base)
        base += ab.n_members
    if not ctrl:
        return {}
    X0 = np.concatenate([grid.centers(cfgs[i][0]) for i in ctrl], axis=1)
    traj = _reference_paths(items, X0, design.dt, steps)
    out = {}
    for i in ctrl:
        ab, (cfg, b) = abstractions[i], cfgs[i]
        tr = traj[:, :, b : b + ab.n_members]
        ctr, eps = ab.endpoints(cfg)
        xp = target_point(ab, ctr[0], float(eps[0]), targets[i])
        z = design.agents[i].zeta
        Zdt = float(z.Z_float(np.array([float(design.dt)]))[0])
        w = np.zeros(grid.dimension) if xp is None or Zdt == 0 else (xp - tr[-1, 0, 0]) / Zdt
        out[i] = {
            "chi": tr[:, 0],  # (2 steps + 1, A, n)
            "xp": tr[-1, 0, 0] if xp is None else xp,
            "w": w,
            "xG": X0[0, b],
            "zeta": z,
            "pos": {a: k for k, a in enumerate(ab.order)},
        }
    return out


def _program(items: list, rows: int, n: int) -> Any:
    """The :class:`_Fields` items as one tape of :mod:`symabs.rigorous.compiled.rk4` (the same
    values, bit for bit), or None: outside the compiled subset, or no kernel has run in this
    process (a first load costs more than a closed-loop step; see
    :func:`symabs.apps.reach.run_scenario`, which loads it for long scenarios)."""
    from ..rigorous.compiled import rk4 as compiled_rk4

    if not compiled_rk4.loaded():
        return None
    key = (
        rows,
        n,
        tuple(
            (id(ex), id(getattr(ex, "root", None)), tuple(ids), o, tuple(r))
            for ex, ids, o, r in items
        ),
    )
    got = _PROGRAMS.get(key)
    if got is None:  # the same agents step after step: built once
        exprs: list[Any] = [None] * rows
        reads: list[dict[str, int]] = [{} for _ in range(rows)]
        for ex, ids, out_row, rws in items:
            if ex is not None and not ex.is_zero:
                exprs[out_row], reads[out_row] = ex, dict(zip(ids, rws, strict=True))
        if len(_PROGRAMS) >= 256:
            _PROGRAMS.clear()
        # the expressions and their roots are kept with the tape, so that the ids in the key
        # stay theirs (a root replaced later has another id: another key)
        alive = [(it[0], getattr(it[0], "root", None)) for it in items]
        got = _PROGRAMS[key] = (compiled_rk4.program(exprs, reads, n), alive)
    return got[0]


_PROGRAMS: dict[tuple, tuple[Any, list]] = {}


def _half_step(t: float, h: float) -> int:
    """The row of the half-step tables (f_i(chi) on t = k h/2) at the stage time t."""
    return int(round(t / (h / 2)))


def _stage_rows(steps: int, h: float, at: dict[float, int]) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the zeta table (``at``: stage time -> row) and of f_ref (half steps) at
    the stage times t, t + h/2, t + h of every step, computed as :func:`rk4` and the
    numpy field compute them."""
    zi, fi = np.empty((steps, 3), np.int64), np.empty((steps, 3), np.int64)
    for j in range(steps):
        t = 0.0 + j * h
        for q, u in enumerate((t, t + 0.5 * h, t + h)):
            zi[j, q], fi[j, q] = at[u], _half_step(u, h)
    return zi, fi


def _reference_paths(items: list, X0: np.ndarray, dt: Any, steps: int) -> np.ndarray:
    """The dense RK4 path (2 steps + 1, 1, R, n) of the reference trajectories of
    :func:`_plans`, compiled when the kernel is loaded (the same values)."""
    prog = _program(items, X0.shape[-2], X0.shape[-1])
    if prog is None:
        field = _Fields(items)
        return rk4(lambda t, X: field(X), X0, dt, steps, dense=True)[1]
    from ..rigorous.compiled.rk4 import dense_rk4, no_law

    h = float(dt) / steps
    idx = np.zeros((steps, 3), np.int64)  # no law: its tables are never read
    _, path, _ = dense_rk4(prog, X0[0], h, idx, idx, no_law(X0.shape[-1]))
    return path[:, None]


def _check_agents(design: Design, ids: list[str], exo: Exogenous) -> None:
    for i in ids:
        if i not in exo:
            missing = [j for j in design.spec.agents[i].neighbors if j not in ids]
            if missing:
                raise SpecError("agents", ids, f"agent {i} needs its neighbours {missing}")


def closed_loop_step(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    x0: Mapping[str, Sequence[float] | np.ndarray],
    targets: Mapping[str, Sequence[int]],
    *,
    exogenous: Exogenous | None = None,
    steps: int = 64,
    agents: Sequence[str] | None = None,
    t0: float = 0.0,
) -> StepResult:
    """Integrate the closed loop (general:feedback:law), (feedback:for:all) over one step.

    ``agents`` (default: all) must contain the neighbours of its controlled members;
    ``exogenous`` maps agents to a constant velocity (not controlled)."""
    spec, grid = design.spec, design.required_grid()
    exo = {a: np.asarray(v, dtype=float) for a, v in (exogenous or {}).items()}
    ids = list(agents) if agents is not None else list(spec.agents)
    _check_agents(design, ids, exo)
    X0 = np.stack([np.asarray(x0[i], dtype=float) for i in ids])
    cells = {i: grid.cell_of(X0[k]) for k, i in enumerate(ids)}
    ctrl = [i for i in ids if i not in exo]
    plans = _plans(design, abstractions, cells, targets, ctrl, steps)
    dyn = abstractions[ctrl[0]].ref.dyn if ctrl else None
    dt = float(design.dt)
    h = dt / steps
    X, path, peak = _loop_field(design, dyn, ids, ctrl, exo, plans, X0, steps).integrate()
    max_v = {i: float(peak[g]) for g, i in enumerate(ctrl)}
    return _step_result(design, ids, ctrl, X0, X, path[::2], cells, targets, plans, max_v, t0, h)


def _stage_times(steps: int, h: float) -> np.ndarray:
    """The times at which :func:`symabs.rigorous.integrate.rk4` calls its field (as it computes them)."""
    t = np.arange(steps) * h
    return np.unique(np.concatenate([t, t + 0.5 * h, t + h]))


def _loop_field(design, dyn, ids, ctrl, exo, plans, X0, steps):
    """The closed loop's field (general:feedback:law) with the law (feedback:ki) of every
    controlled agent, as a :class:`_Loop`; f_i(chi) and zeta_i are tabulated on the RK4
    times, f_i(x) is evaluated per stage (:class:`_Fields`), the values are those of one
    evaluation per agent and stage."""
    spec, dt = design.spec, float(design.dt)
    h = dt / steps
    row = {a: k for k, a in enumerate(ids)}
    items = [
        (
            dyn.exprs[i],
            [i, *spec.agents[i].neighbors],
            row[i],
            [row[a] for a in (i, *spec.agents[i].neighbors)],
        )
        for i in ctrl
    ]
    f_ref = np.zeros((2 * steps + 1, len(ctrl), X0.shape[1]))
    for g, i in enumerate(ctrl):
        p = plans[i]
        ref = {a: p["chi"][:, p["pos"][a]] for a in (i, *spec.agents[i].neighbors)}
        f_ref[:, g] = dyn.f(i, ref)
    times, n = _stage_times(steps, h), X0.shape[1]
    zeta, c, w = np.zeros((len(times), 0)), np.zeros((0, n)), np.zeros((0, n))
    if ctrl:
        zeta = np.stack([plans[i]["zeta"].zeta_float(times) for i in ctrl], axis=1)
        c = np.stack([(plans[i]["xG"] - X0[row[i]]) / dt for i in ctrl])
        w = np.stack([plans[i]["w"] for i in ctrl])
    exo_rows = [
        (row[a], np.broadcast_to(np.asarray(v, dtype=float), (n,)))  # out[r] = v
        for a, v in exo.items()
        if a in row
    ]
    exo_r = np.array([r for r, _ in exo_rows], dtype=np.int64)
    exo_v = np.array([v for _, v in exo_rows]).reshape(len(exo_rows), n)
    ctrl_r = np.array([row[i] for i in ctrl], dtype=np.int64)
    law = (ctrl_r, f_ref, zeta, c, w, exo_r, exo_v, np.zeros(len(ctrl)))
    return _Loop(items, law, X0, dt, steps, {float(t): k for k, t in enumerate(times)})


class _Loop:
    """The closed loop of one step: :meth:`integrate` runs :func:`symabs.rigorous.integrate.rk4`
    (dense) with :meth:`rhs`, or the compiled run of the same field with the same values
    (:func:`symabs.rigorous.compiled.rk4.dense_rk4`) when a kernel is loaded."""

    def __init__(self, items, law, X0, dt, steps, at) -> None:
        self.items, self.law, self.X0, self.dt, self.steps, self.at = items, law, X0, dt, steps, at
        self.h = dt / steps  # as rk4 computes it
        self.act = _Fields(items)
        self.cr = _index(law[0].tolist())  # a slice when consecutive: views, the same values
        self.peak = law[7]

    def rhs(self, t: float, X: np.ndarray) -> np.ndarray:
        ctrl, f_ref, zeta, c, w, exo, exo_v, _ = self.law
        out = self.act(X)
        for r, v in zip(exo.tolist(), exo_v, strict=True):
            out[r] = v
        if len(ctrl):
            z = zeta[self.at[t]]
            f_act = out[self.cr]
            k = f_ref[_half_step(t, self.h)] - f_act + c + z[:, None] * w
            sq = k[:, 0] * k[:, 0]  # |k|^2 summed in component order (as the kernel does)
            for q in range(1, k.shape[1]):
                sq = sq + k[:, q] * k[:, q]
            np.maximum(self.peak, np.sqrt(sq), out=self.peak)
            out[self.cr] = f_act + k
        return out

    def integrate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(X(dt), dense path, peak |k| per controlled agent)``."""
        prog = _program(self.items, *self.X0.shape)
        if prog is None:
            X, path = rk4(self.rhs, self.X0, self.dt, self.steps, dense=True)
            return X, path, self.peak
        from ..rigorous.compiled.rk4 import dense_rk4

        zi, fi = _stage_rows(self.steps, self.h, self.at)
        return dense_rk4(prog, self.X0, self.h, zi, fi, self.law)


def _step_result(design, ids, ctrl, X0, X, path, cells, targets, plans, max_v, t0, h):
    grid = design.required_grid()
    landed, err = {}, {}
    for k, i in enumerate(ids):
        if i in ctrl:
            landed[i] = bool(np.array_equal(grid.cell_of(X[k]), np.asarray(targets[i])))
            err[i] = float(np.linalg.norm(X[k] - plans[i]["xp"]))
    return StepResult(
        start={i: X0[k].tolist() for k, i in enumerate(ids)},
        end={i: X[k].tolist() for k, i in enumerate(ids)},
        cells={i: cells[i].tolist() for i in ids},
        targets={i: list(map(int, targets[i])) for i in ctrl},
        target_points={i: np.asarray(plans[i]["xp"]).tolist() for i in ctrl},
        landed=landed,
        landing_error=err,
        max_v=max_v,
        times=t0 + h * np.arange(len(path)),
        path=path,
    )


def execute_plan(
    design: Design,
    abstractions: Mapping[str, AgentAbstraction],
    x0: Mapping[str, Sequence[float] | np.ndarray],
    plan: Sequence[Mapping[str, Sequence[int]]],
    *,
    exogenous: Exogenous | None = None,
    steps: int = 64,
    agents: Sequence[str] | None = None,
) -> list[StepResult]:
    """Execute a multi-step discrete plan: the state at the end of a step is the initial
    state of the next (contoler:compatibility)."""
    out = []
    x = {i: list(map(float, v)) for i, v in x0.items()}
    for k, targets in enumerate(plan):
        r = closed_loop_step(
            design,
            abstractions,
            x,
            targets,
            exogenous=exogenous,
            steps=steps,
            agents=agents,
            t0=k * float(design.dt),
        )
        out.append(r)
        x = r.end
    return out
