"""``winning.png`` of ``symabs synthesize`` (issue 25; :mod:`symabs.synthesis`): the
winning domains of the synthesised controllers, one panel per agent, in workspace units."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import canvas
from .canvas import replace_into, space_label

__all__ = ["winning_figure"]


def winning_figure(result, grid, path: str | Path, *, tasks=None, initial=None) -> Path:
    """``winning.png`` of :func:`symabs.synthesis.synthesize.synthesize`: one panel per agent,
    in workspace units (``x_k (spec units)``).

    Robust agents (initial automaton state): n = 2, the own cells coloured by the fraction
    of the other members' configurations from which they win; n = 3, that fraction averaged
    over the third axis; n = 1 with members, the win over (own position, first member's
    position), averaged over the other members; n = 1 alone, the win along the line.  Every
    panel has its colour bar (0 to 1) and says so when nothing wins.  Cooperative agents: the
    planned cells.  With ``tasks`` (:class:`symabs.spec.tasks.Tasks`), the agent's target,
    waypoint and avoided regions and the shared obstacles are outlined; with ``initial``
    (agent id -> position), the initial configuration is marked.  Written to a temporary
    name, then renamed."""
    agents = list(result.agents)
    fig, axes = canvas.new_figure(
        ncols=max(1, len(agents)), figsize=(4.6 * max(1, len(agents)), 4.0)
    )
    for ax, a in zip(np.atleast_1d(axes), agents, strict=False):
        s = result.agents[a]
        ax.set_title(f"agent {a}: {s.objective}, {s.mode}, {s.status.value}", fontsize=9)
        _winning_panel(fig, ax, result, grid, a, initial or {})
        _winning_regions(ax, grid, tasks, a)
    fig.tight_layout()
    return replace_into(fig, path, 100)


def _winning_panel(fig, ax, result, grid, a: str, initial) -> None:
    """One agent's panel: the winning fraction (robust) or the planned cells (cooperative)."""
    s, c = result.agents[a], result.controllers.get(a)
    lo, hi = [float(v) for v in grid.lo], [float(v) for v in grid.hi]
    counts, n = tuple(grid.counts), grid.dimension
    order = list(c.header["order"]) if c is not None else [a]
    if c is None or c.rank is None:
        cells = np.array(s.plan["cells"]) if s.plan and s.plan.get("cells") else None
        if cells is not None and len(cells):
            h = [(b - x) / k for x, b, k in zip(lo, hi, counts, strict=True)]
            pos = lo[0] + (cells[:, 0] + 0.5) * h[0]
            y = lo[1] + (cells[:, 1] + 0.5) * h[1] if n >= 2 else np.arange(len(cells))
            ax.plot(pos, y, "o-", ms=3, color="tab:blue", label="planned cells")
        ax.set_ylabel(space_label(1) if n >= 2 else "step")
        ax.set_xlim(lo[0], hi[0])
        if n >= 2:
            ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel(space_label(0))
        _mark_initial(ax, initial, order, n, two_agents=False)
        return
    win = c.rank[int(c.header["automaton"]["initial"])] >= 0
    N = int(np.prod(counts))
    rest = max(1, win.size // N)
    pair = n == 1 and rest > 1
    if pair:  # (own position, first member's position), the other members averaged
        img = win.reshape(N, counts[0], rest // counts[0]).mean(axis=2)
        extent = (lo[0], hi[0], lo[0], hi[0])
        ax.set_ylabel(f"agent {order[1]}: {space_label(0)}")
    else:
        img = win.reshape(N, rest).mean(axis=1).reshape(counts)
        img = img[:, None] if n == 1 else (img.mean(axis=2) if n == 3 else img)
        extent = (lo[0], hi[0], 0.0, 1.0) if n == 1 else (lo[0], hi[0], lo[1], hi[1])
        ax.set_ylabel(space_label(1) if n >= 2 else "")
        if n == 1:
            ax.set_yticks([])
    im = ax.imshow(
        img.T, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis", extent=extent
    )
    alone = rest == 1 or (pair and rest == counts[0])
    label = "winning (1) or not (0)" if alone else "fraction of the other members' cells winning"
    fig.colorbar(im, ax=ax, fraction=0.046, label=label)
    if not win.any():
        ax.text(
            0.5,
            0.5,
            "no winning configuration",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="white",
            fontsize=10,
            fontweight="bold",
        )
    ax.set_xlabel(f"agent {a}: {space_label(0)}" if pair else space_label(0))
    _mark_initial(ax, initial, order, n, two_agents=pair)


def _mark_initial(ax, initial, order: list, n: int, *, two_agents: bool) -> None:
    """The initial configuration: own position (and the first member's, 1-D pair panel)."""
    own = initial.get(order[0])
    if own is None:
        return
    if two_agents and len(order) > 1 and order[1] in initial:
        xy = (float(own[0]), float(initial[order[1]][0]))
    elif n >= 2:
        xy = (float(own[0]), float(own[1]))
    else:
        xy = (float(own[0]), 0.5)
    ax.plot(*xy, marker="*", ms=13, color="red", mec="white", ls="none", label="initial", zorder=5)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.7)


_LTL_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:olive", "tab:cyan")


def _winning_regions(ax, grid, tasks, a: str) -> None:
    """Outline the agent's objective regions and the shared obstacles (cells they cover)."""
    if tasks is None or a not in tasks.agents:
        return
    task = tasks.agents[a]
    obj = task.objective
    groups = [("target", "magenta", "inside", obj.targets if obj else ())]
    groups.append(("waypoint", "gold", "inside", obj.waypoints if obj else ()))
    groups.append(("avoid", "red", "meets", (obj.avoid if obj else ()) + tuple(task.obstacles)))
    groups.append(("obstacle", "black", "meets", tuple(tasks.obstacles)))
    if obj is not None and obj.ltl:  # the regions the formula names
        import re

        words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", obj.ltl))
        for j, (name, r) in enumerate(sorted(tasks.regions.items())):
            if name in words:
                color = _LTL_COLORS[j % len(_LTL_COLORS)]
                groups.append((f"ltl: {name}", color, "inside", (r,)))
    lo, hi, counts = [float(v) for v in grid.lo], [float(v) for v in grid.hi], grid.counts
    for name, color, mode, regions in groups:
        for k, r in enumerate(regions):
            mask = np.asarray(r.mask(grid, mode)).reshape(tuple(counts))
            if not mask.any():
                continue
            label = name if k == 0 else None
            if grid.dimension == 1:
                h = (hi[0] - lo[0]) / counts[0]
                for run in _runs(mask):
                    ax.axvline(lo[0] + run[0] * h, color=color, lw=1.5, ls="--", label=label)
                    ax.axvline(lo[0] + run[1] * h, color=color, lw=1.5, ls="--")
                    label = None
            else:
                m2 = mask if grid.dimension == 2 else mask.any(axis=2)
                ax.contour(
                    m2.T.astype(float),
                    levels=[0.5],
                    colors=[color],
                    linewidths=1.5,
                    extent=(lo[0], hi[0], lo[1], hi[1]),
                    origin="lower",
                )
                ax.plot([], [], color=color, label=label)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.7)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs ``[i, j)`` of True in a 1-D mask."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
