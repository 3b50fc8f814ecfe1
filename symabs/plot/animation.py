"""``plan``'s plan.gif (:func:`plan_animation`): the agents moving along the simulated
closed loop of a plan, written as blitted GIF frames (:func:`write_gif`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import canvas
from .canvas import space_label
from .cells import draw_boxes
from .plan import obstacle_and_region_cells, plan_frame, plan_styles

__all__ = ["plan_animation", "write_gif"]


def plan_animation(result, path: str | Path | None = None, fps: int = 12, frames_per_step: int = 6):
    """A GIF (pillow, blitted frames: :func:`write_gif`) of the agents moving along the simulated
    closed loop of a :class:`symabs.apps.plan_result.PlanResult`, with trails, each agent's id
    beside it and the cell it targets in the current step outlined; the title gives the step
    and t.  n = 2 in the plane, n >= 3 projected on (x_1, x_2), n = 1 on a line (each agent
    on its own row).  Returns the Figure (its last frame)."""
    traj = result.trajectories()
    ids, grid = list(traj), result.design.required_grid()
    styles = plan_styles(result)
    n = max(1, len(result.steps))
    per = max(1, (len(next(iter(traj.values()))) - 1) // n)
    idx = _frame_samples(len(result.steps), per, frames_per_step)
    fig, ax = canvas.new_figure(
        figsize=(6, 6) if grid.dimension > 1 else (7, 1.2 + 0.45 * len(ids))
    )
    h = [float(x) for x in grid.h]
    if grid.dimension > 1:
        plan_frame(ax, result, styles, (0, 1), traj)
        pos = {i: traj[i][:, :2] for i in ids}
    else:
        pos = {i: np.stack([traj[i][:, 0], np.full(len(traj[i]), k)], 1) for k, i in enumerate(ids)}
        _line_axes(ax, result, styles, ids, pos)
    hh = (h[0], h[1] if grid.dimension > 1 else 0.6)
    dots, trails, names, boxes = _movers(ax, ids, styles, hh)
    title = ax.set_title("", fontsize=9)
    dt = float(result.design.dt)

    def draw(f: int):
        k = idx[f]
        s = min(k // per, len(result.steps) - 1)
        for r, i in enumerate(ids):
            p = pos[i]
            dots[i].set_data([p[k, 0]], [p[k, 1]])
            trails[i].set_data(p[: k + 1, 0], p[: k + 1, 1])
            names[i].xy = (p[k, 0], p[k, 1])
            c = result.steps[s].chosen.get(i) if result.steps else None
            boxes[i].set_visible(c is not None)
            if c is not None:
                y = float(grid.lo[1]) + c[1] * h[1] if grid.dimension > 1 else r - 0.3
                boxes[i].set_xy((float(grid.lo[0]) + c[0] * h[0], y))
        title.set_text(
            f"step {s + 1} of {len(result.steps)}, t = {k / per * dt:.3f}; "
            "target cells outlined (simulated closed loop)"
            if result.steps
            else f"plan: {result.status} before any step; no closed loop simulated"
        )
        return [*dots.values(), *trails.values(), *names.values(), *boxes.values(), title]

    draw(len(idx) - 1)  # the longest title, before the layout makes room for it
    fig.tight_layout()
    if path is not None:
        moving = [*dots.values(), *trails.values(), *names.values(), *boxes.values(), title]
        write_gif(fig, moving, draw, len(idx), Path(path), fps)
    return fig


def _frame_samples(steps: int, per: int, frames_per_step: int) -> list[int]:
    """The trajectory samples :func:`plan_animation` draws: the start, then
    ``frames_per_step`` per step of ``per`` samples (no step, infeasible or given up before
    one: the start only).

    Examples
    --------
    >>> _frame_samples(2, 4, 2)
    [0, 2, 4, 6, 8]
    >>> _frame_samples(0, 4, 6)
    [0]
    """
    return sorted(
        {0}
        | {
            round(k * per / frames_per_step) + s * per
            for s in range(steps)
            for k in range(1, frames_per_step + 1)
        }
    )


def write_gif(fig, moving: list, draw: Callable[[int], Any], frames: int, path: Path, fps: int):
    """The frames of an animation as a GIF (pillow), blitted: the still artists are drawn
    once and each frame redraws only the ``moving`` ones on a copy of that background (a
    full redraw per frame took 9 of 9.5 s of plan.gif for the 9 steps of
    examples/section6_plan.toml)."""
    from PIL import Image

    for a in moving:
        a.set_animated(True)
    surface = fig.canvas
    surface.draw()
    still = surface.copy_from_bbox(fig.bbox)
    images = []
    for f in range(frames):
        surface.restore_region(still)
        draw(f)
        for a in moving:
            a.axes.draw_artist(a) if a.axes is not None else fig.draw_artist(a)
        rgb = np.asarray(surface.buffer_rgba())[..., :3]
        images.append(Image.fromarray(rgb.copy()).quantize(colors=255))
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
    )
    for a in moving:
        a.set_animated(False)


def _movers(ax, ids, styles, cell) -> tuple[dict, dict, dict, dict]:
    """The artists :func:`plan_animation` moves per agent: its dot (glyph), trail, id and
    the outline of its target cell (``cell``: the outline's width and height)."""
    from matplotlib.patches import Rectangle

    dots, trails, names, boxes = {}, {}, {}, {}
    for i in ids:
        c = styles[i].color
        dots[i] = ax.plot([], [], styles[i].glyph, color=c, ms=7, zorder=7)[0]
        trails[i] = ax.plot([], [], "-", color=c, lw=1, zorder=6)[0]
        names[i] = ax.annotate(  # below right: the goal labels sit above their regions
            i,
            (0, 0),
            xytext=(5, -9),
            textcoords="offset points",
            fontsize=7,
            zorder=9,
            color=c,
            fontweight="bold",
        )
        box = Rectangle((0, 0), *cell, fill=False, ec=c, lw=1.3, zorder=6, visible=False)
        boxes[i] = ax.add_patch(box)
    return dots, trails, names, boxes


def _line_axes(ax, result, styles, ids, pos) -> None:
    """The frame of a 1-D animation: x horizontal, one row per agent; obstacle cells grey,
    each agent's goal cells on its row."""
    grid = result.design.required_grid()
    h, lo = float(grid.h[0]), float(grid.lo[0])
    obst, regions = obstacle_and_region_cells(result, grid)
    for c in obst[:, 0]:
        ax.axvspan(lo + c * h, lo + (c + 1) * h, color="0.55", alpha=0.6, lw=0)
    for r, i in enumerate(ids):
        for cells in regions.get(i, [])[-1:]:
            x0 = lo + cells[:, 0] * h
            draw_boxes(
                ax,
                np.stack([x0, np.full_like(x0, r - 0.35)], 1),
                np.stack([x0 + h, np.full_like(x0, r + 0.35)], 1),
                face=styles[i].color,
                alpha=0.35,
                zorder=2,
            )
    xs = np.concatenate([p[:, 0] for p in pos.values()])
    ax.set_xlim(max(lo, xs.min() - 2 * h), min(float(grid.hi[0]), xs.max() + 2 * h))
    ax.set_ylim(-0.7, len(ids) - 0.3)
    ax.set_yticks(range(len(ids)), [f"agent {i}" for i in ids], fontsize=7)
    ax.set_xlabel(space_label(0))
