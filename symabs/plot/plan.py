"""``plan``'s plan.png (:func:`plan_figure`): cells, obstacles, goals and the simulated
closed-loop trajectories (Proposition 3.18) of a :class:`symabs.apps.plan_result.PlanResult`;
the frame it draws (:func:`plan_frame`) is shared with :mod:`symabs.plot.animation`."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from . import canvas
from .canvas import TIME_LABEL, place_panels, save_figure, space_label
from .cells import draw_boxes, draw_regions, plane_corners, project_cells
from .styles import LEGEND_ROOM, AgentStyle, agent_styles, legend_entry, side_legend

__all__ = ["plan_figure", "plan_styles", "plan_frame", "obstacle_and_region_cells"]


def plan_styles(result) -> dict[str, AgentStyle]:
    """The agents' styles in a plan's figures: :func:`agent_styles` with the spec's
    ``[scenario] colors``."""
    sc = result.design.spec.scenario
    return agent_styles(list(result.initial), sc.colors if sc is not None else None)


def _plan_times(result) -> np.ndarray:
    """The times of :meth:`PlanResult.trajectories` samples."""
    t = [np.zeros(1)] + [s.result.times[1:] for s in result.steps]
    return np.concatenate(t)


def obstacle_and_region_cells(result, grid) -> tuple[np.ndarray, dict[str, list[np.ndarray]]]:
    """Obstacle cells (multi-indices) and per agent its regions' cells (goal last): the
    usable ones (inside, outside obstacles), or, for a region without any (an infeasible
    goal under an obstacle), the cells inside it, so that the figure still shows it."""
    obst = np.zeros(grid.n_cells, dtype=bool)
    for m in result.masks.values():
        obst |= m["obstacles"]
    regions = {}
    for i, m in result.masks.items():
        task = result.tasks.agents.get(i)
        regions[i] = [
            grid.unravel(np.flatnonzero(u if u.any() else r.mask(grid, "inside")))
            for u, r in zip(m["regions"], task.regions if task else (), strict=True)
        ]
    return grid.unravel(np.flatnonzero(obst)), regions


def _region_name(result, i: str, q: int, goal: bool, short: bool = False) -> str:
    """A region's label (``short``: the agent's id, waypoints ``w1:id``); an infeasible
    agent's goal says so."""
    if short:
        name = i if goal else f"w{q + 1}:{i}"
    else:
        name = f"goal {i}" if goal else f"waypoint {q + 1} of {i}"
    return f"{name} (infeasible)" if goal and result.agents[i].status == "infeasible" else name


def _plan_title(result, grid) -> str:
    """The figure's title: the outcome, and a closed loop only when one was simulated."""
    cells = " x ".join(map(str, grid.counts))
    if not result.steps:
        what = "proved on TS_i" if result.status == "infeasible" else "undecided"
        return (
            f"plan: {result.status} before any step ({what}), grid {cells}; "
            "no closed loop simulated"
        )
    return (
        f"plan: {result.status}, {len(result.steps)} steps of dt = {result.design.dt}, grid "
        f"{cells}; closed loop simulated (Proposition 3.18)"
    )


def plan_frame(ax, result, styles, pair: tuple[int, int] = (0, 1), traj=None) -> None:
    """Obstacles (cells meeting them grey, shapes outlined), goal and waypoint cells per
    agent (light), the goals labelled; zoomed to the agents and their goals (n >= 2; a
    projection on ``pair`` for n >= 3)."""
    from matplotlib.patches import Circle, Rectangle

    grid = result.design.required_grid()
    box = plane_corners(grid, pair)
    obst, regions = obstacle_and_region_cells(result, grid)
    if len(obst):
        draw_boxes(ax, *box(np.array(sorted(project_cells(obst, pair)))), face="0.55", alpha=0.6)
    for o in (
        *result.tasks.obstacles,
        *(o for t in result.tasks.agents.values() for o in t.obstacles),
    ):
        if o.kind == "box":
            (a, b), (c, d) = ((float(o.box[j][0]), float(o.box[j][1])) for j in pair)
            ax.add_patch(Rectangle((a, c), b - a, d - c, fill=False, ec="k", lw=1.2, zorder=5))
        elif o.kind == "ball":
            xy = (float(o.center[pair[0]]), float(o.center[pair[1]]))
            ax.add_patch(Circle(xy, float(o.radius), fill=False, ec="k", lw=1.2, zorder=5))
    seen = [np.zeros((0, 2))]
    goals: dict[str, set] = {}  # shared cells outlined (draw_regions), each region labelled
    ways: dict[str, set] = {}
    for i, regs in regions.items():
        for q, cells in enumerate(regs):
            if not len(cells):
                continue
            goal = q == len(regs) - 1
            keys = project_cells(cells, pair)
            (goals if goal else ways).setdefault(i, set()).update(keys)
            lo, hi = box(np.array(sorted(keys)))
            seen += [lo, hi]
            short = len(regions) > 6  # many agents: the id only, so that labels do not collide
            ax.annotate(  # above the region: an agent holding in its goal does not hide it
                _region_name(result, i, q, goal, short),
                ((lo.min(axis=0)[0] + hi.max(axis=0)[0]) / 2, hi.max(axis=0)[1]),
                xytext=(0, 1),
                textcoords="offset points",
                fontsize=6 if short else 7,
                ha="center",
                va="bottom",
                zorder=8,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "alpha": 0.7, "lw": 0},
            )
    draw_regions(ax, goals, box, styles, alpha=0.35, zorder=2)
    draw_regions(ax, ways, box, styles, alpha=0.18, zorder=2)
    for p in (traj or {}).values():
        seen.append(p[:, list(pair)])
    _zoom(ax, grid, pair, np.concatenate(seen))
    ax.set_aspect("equal")
    ax.set_xlabel(space_label(pair[0]))
    ax.set_ylabel(space_label(pair[1]))


def _zoom(ax, grid, pair, pts: np.ndarray) -> None:
    """Limits around ``pts`` with a margin of two cells, inside the grid."""
    for j, (lim, a) in enumerate(((ax.set_xlim, pair[0]), (ax.set_ylim, pair[1]))):
        lo, hi, h = float(grid.lo[a]), float(grid.hi[a]), float(grid.h[a])
        if len(pts):
            lim(max(lo, pts[:, j].min() - 2 * h), min(hi, pts[:, j].max() + 2 * h))
        else:
            lim(lo, hi)


def plan_figure(result, path: str | Path | None = None):
    """Cells, obstacles, goals and the simulated closed-loop trajectories of a
    :class:`symabs.apps.plan_result.PlanResult`: n = 2 in the plane, n = 1 as a space-time plot
    (x against t; goals and obstacles as bands over all t, the chosen cells as outlined
    bands at t = k dt), n >= 3 as projections.  Obstacle cells grey with the shapes
    outlined, goal cells (waypoints lighter) in each agent's colour and labelled, the
    chosen cells outlined, the paths from a circle (start) to the agent's glyph (end); a
    colormap beyond 10 agents; zoomed to the agents and goals."""
    grid = result.design.required_grid()
    n, styles = grid.dimension, plan_styles(result)
    pairs = list(itertools.combinations(range(n), 2)) if n >= 3 else [(0, 1)]
    extra = LEGEND_ROOM + (1.6 if len(styles) > 6 else 0.6)  # beside each panel: its legend
    ncols = min(3, len(pairs))
    nrows = math.ceil(len(pairs) / ncols)
    fig, axes = canvas.new_figure(
        nrows=nrows,
        ncols=ncols,
        figsize=((6.5 + extra) * ncols, (6.3 if n > 1 else 5) * nrows),
        squeeze=False,
    )
    traj = result.trajectories()
    for ax in list(axes.ravel())[len(pairs) :]:
        ax.set_axis_off()
    for ax, pair in zip(axes.ravel(), pairs, strict=False):
        if n == 1:
            _plan_space_time(ax, result, styles, traj)
        else:
            _plan_plane(ax, result, styles, traj, pair)
        side_legend(ax, _plan_handles(result, styles), len(styles))
    ids = "; goals labelled by agent id" if len(result.masks) > 6 else ""
    fig.suptitle(_plan_title(result, grid) + ids, fontsize=9)
    place_panels(fig, ncols, left=0.8, right=0.3 + extra, bottom=0.6, top=0.55, gap=0.9 + extra)
    if nrows > 1:
        fig.subplots_adjust(hspace=0.3)
    save_figure(fig, path, 110)
    return fig


def _plan_handles(result, styles) -> list:
    from matplotlib.patches import Patch

    out = [
        legend_entry(
            s,
            _plan_label(result, i),
            ls="--" if result.agents[i].status == "exogenous" else "-",
        )
        for i, s in styles.items()
    ]
    out.append(Patch(fc="none", ec="0.25", lw=0.9, label="chosen cells (outlined)"))
    out.append(Patch(fc="0.55", alpha=0.6, label="cells meeting an obstacle"))
    return out


def _plan_label(result, i: str) -> str:
    """An agent's legend entry, saying what its status means: a kept goal held from its
    step on, a reach-only goal visited, a goal left (shorter beyond 6 agents)."""
    o = result.agents[i]
    if len(result.agents) > 6 and o.status == "reached":
        how = "kept" if o.keeps_goal else "visited"
        return f"agent {i} (reached, {how} from step {o.reached_step})"
    if len(result.agents) > 6 and o.left_goal:
        return f"agent {i} ({o.status}, left goal at {o.left_goal[-1]})"
    if o.status == "reached":
        if o.keeps_goal:
            return f"agent {i} (reached: in its goal from step {o.reached_step} to the end)"
        return f"agent {i} (reached: goal visited at step {o.reached_step}, reach only)"
    if o.left_goal:
        return f"agent {i} ({o.status}: left its goal at step {', '.join(map(str, o.left_goal))})"
    return f"agent {i} ({o.status})"


def _plan_plane(ax, result, styles, traj, pair) -> None:
    grid = result.design.required_grid()
    plan_frame(ax, result, styles, pair, traj)
    box = plane_corners(grid, pair)
    for i in styles:
        chosen = {
            tuple(c[a] for a in pair) for c in (s.chosen[i] for s in result.steps if i in s.chosen)
        }
        if chosen:
            draw_boxes(ax, *box(np.array(sorted(chosen))), edge=styles[i].color, lw=0.8, zorder=3)
    for i, p in traj.items():
        s, exo = styles[i], result.agents[i].status == "exogenous"
        ax.plot(p[:, pair[0]], p[:, pair[1]], "--" if exo else "-", color=s.color, lw=1.4, zorder=4)
        ax.plot(p[0, pair[0]], p[0, pair[1]], "o", color=s.color, ms=5, mfc="white", zorder=6)
        ax.plot(p[-1, pair[0]], p[-1, pair[1]], s.glyph, color=s.color, ms=9, zorder=6)
    if grid.dimension >= 3:
        ax.set_title(f"projection on (x_{pair[0] + 1}, x_{pair[1] + 1})", fontsize=9)


def _plan_space_time(ax, result, styles, traj) -> None:
    """The 1-D plan: x against t; obstacles and goals as bands over all t (goals labelled),
    the chosen cells as outlined bands of 0.6 dt at t = k dt, the trajectories x(t)."""
    grid, dt = result.design.required_grid(), float(result.design.dt)
    h, lo = float(grid.h[0]), float(grid.lo[0])
    t = _plan_times(result)
    T = max(float(t[-1]), dt)

    def bands(cells: np.ndarray, t0, t1, **kw) -> None:
        x0 = lo + np.asarray(cells, dtype=float) * h
        t0, t1 = np.broadcast_to(t0, x0.shape), np.broadcast_to(t1, x0.shape)
        draw_boxes(ax, np.stack([t0, x0], 1), np.stack([t1, x0 + h], 1), **kw)

    obst, regions = obstacle_and_region_cells(result, grid)
    if len(obst):
        bands(obst[:, 0], 0.0, T, face="0.55", alpha=0.6)
    for i, regs in regions.items():
        for q, cells in enumerate(regs):
            if len(cells):
                goal = q == len(regs) - 1
                bands(cells[:, 0], 0.0, T, face=styles[i].color, alpha=0.3 if goal else 0.15)
                name = _region_name(result, i, q, goal)
                y = lo + (cells[:, 0].max() + 1) * h  # above the band, at its start
                ax.annotate(
                    name,
                    (0.0, y),
                    xytext=(3, 1),
                    textcoords="offset points",
                    fontsize=7,
                    ha="left",
                    va="bottom",
                    zorder=8,
                )
    for i in styles:
        marks = np.array([(s.k + 1, s.chosen[i][0]) for s in result.steps if i in s.chosen])
        if len(marks):
            k = marks[:, 0] * dt
            bands(marks[:, 1], k - 0.3 * dt, k + 0.3 * dt, edge=styles[i].color, lw=0.9, zorder=3)
    for i, p in traj.items():
        s, exo = styles[i], result.agents[i].status == "exogenous"
        ax.plot(t, p[:, 0], "--" if exo else "-", color=s.color, lw=1.4, zorder=4)
        ax.plot(t[0], p[0, 0], "o", color=s.color, ms=5, mfc="white", zorder=6)
        ax.plot(t[-1], p[-1, 0], s.glyph, color=s.color, ms=9, zorder=6)
    pts = np.concatenate(
        [p[:, 0] for p in traj.values()] + [lo + c[:, 0] * h for r in regions.values() for c in r]
    )
    ax.set_xlim(-0.3 * dt, T + 0.3 * dt)
    ax.set_ylim(max(lo, pts.min() - 2 * h), min(float(grid.hi[0]), pts.max() + 3 * h))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(space_label(0))
