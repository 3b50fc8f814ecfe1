"""The figure Section 6 describes (sec:example): agent 2's sampled positions, the reachable
cells of agents 3 (blue), 1 (magenta) and 4 (yellow), the chosen cells of agent 3 red; one
panel per design.  In every dimension: n = 2 as the paper's plane, n = 1 as a space-time
plot (x against t, the cells reachable at t = k dt as bands around k dt), n >= 3 as 2-D
projections (one panel per pair of axes)."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..apps.reach import ScenarioResult
from . import canvas
from .canvas import TIME_LABEL, place_panels, save_figure, space_label
from .cells import draw_boxes, draw_regions, plane_corners, project_cells
from .styles import LEGEND_ROOM, AgentStyle, agent_styles, legend_entry, side_legend

__all__ = ["SECTION6_COLORS", "section6_figure", "Section6Figure", "scenario_styles"]

SECTION6_COLORS = {"3": "blue", "1": "magenta", "4": "gold", "2": "green"}


def section6_figure(
    results: Sequence[tuple[str, ScenarioResult]],
    path: str | Path | None = None,
    colors: dict[str, str] | None = None,
):
    """The Section 6 figure, one panel per (title, result) (n >= 3: one row of projections
    per result).

    ``colors`` maps agent ids to their colour (default: the spec's ``[scenario] colors``,
    else :data:`SECTION6_COLORS`, the paper's blue / magenta / yellow for agents 3 / 1 / 4
    and green for agent 2); the other agents get colours of :func:`agent_styles`.  Drawn
    by :class:`Section6Figure`, panel by panel."""
    n = results[0][1].design.required_grid().dimension
    fig = Section6Figure(len(results), n, colors)
    for k, (title, r) in enumerate(results):
        fig.panel(k, title, r)
    return fig.save(path)


class Section6Figure:
    """:func:`section6_figure` drawn as its panels arrive (``symabs run``'s figure child
    draws a design's panel while the next design is computed: issue 27 item 3): the
    figure of ``count`` panels of dimension ``n``, :meth:`panel` for panel ``k`` in any
    order (each panel draws only in its own axes, which exist from the start, so the
    order does not change the picture), then :meth:`save` once every panel is drawn."""

    def __init__(self, count: int, n: int, colors: dict[str, str] | None = None) -> None:
        self.n, self.colors, self.count = n, colors, count
        self.pairs = list(itertools.combinations(range(n), 2))[:6] if n >= 3 else [None]
        self.rows, self.cols = (count, len(self.pairs)) if n >= 3 else (1, count)
        wide = 6.2 if n == 2 else 7.5 if n == 1 else 5.0
        tall = 6.0 if n == 2 else 4.8
        self.fig, self.axes = canvas.new_figure(
            nrows=self.rows,
            ncols=self.cols,
            figsize=((wide + LEGEND_ROOM) * self.cols, tall * self.rows),  # a legend beside
            squeeze=False,
        )
        self.drawn: set[int] = set()

    def panel(self, k: int, title: str, r: ScenarioResult) -> None:
        """Draw panel ``k`` (0 <= k < count) of the design result ``r``, titled ``title``."""
        if not 0 <= k < self.count or k in self.drawn:
            raise ValueError(f"panel {k} of {self.count}: out of range or drawn already")
        self.drawn.add(k)
        styles = scenario_styles(r, self.colors)
        for q, pair in enumerate(self.pairs):
            ax = self.axes[k][q] if self.n >= 3 else self.axes[0][k]
            if self.n == 1:
                handles = _panel_1d(ax, r, styles)
            else:
                handles = _panel_2d(ax, r, styles, pair or (0, 1))
            side_legend(ax, handles, len(styles))
            ax.set_title(_s6_title(title, r, pair), fontsize=9)

    def save(self, path: str | Path | None = None):
        """Lay the panels out and save the figure to ``path`` (nothing when None); returns
        the :class:`~matplotlib.figure.Figure`."""
        if len(self.drawn) != self.count:
            raise ValueError(f"{self.count - len(self.drawn)} of {self.count} panels not drawn")
        if self.rows > 1:
            self.fig.subplots_adjust(hspace=0.45)
        extra = LEGEND_ROOM
        place_panels(
            self.fig, self.cols, left=0.8, right=0.25 + extra, bottom=0.55, top=0.8, gap=0.8 + extra
        )
        save_figure(self.fig, path, 110)
        return self.fig


def scenario_styles(r: ScenarioResult, colors: Mapping[str, Any] | None = None):
    """The agents' styles in :func:`section6_figure`: ``colors``, else the spec's
    ``[scenario] colors``, else (agents among 1-4) :data:`SECTION6_COLORS`, the rest by
    :func:`agent_styles`."""
    sc = r.design.spec.scenario
    ids = list(r.design.spec.agents)
    paper = SECTION6_COLORS if set(ids) <= set(SECTION6_COLORS) else None  # its four agents
    given = colors or (sc.colors if sc is not None and sc.colors else paper)
    return agent_styles(ids, given)


def _s6_title(title: str, r: ScenarioResult, pair) -> str:
    grid = r.design.required_grid()
    reach = {**r.reach, **r.dependent}
    counts = ", ".join(f"{i}: {len(rr.union)}" for i, rr in list(reach.items())[:6])
    more = f" and {len(reach) - 6} more" if len(reach) > 6 else ""
    view = "" if pair is None else f", projection on (x_{pair[0] + 1}, x_{pair[1] + 1})"
    return (
        f"{title}{view}\ndt = {r.design.dt}, d_max = {r.design.dmax}, grid "
        f"{' x '.join(map(str, grid.counts))}\nreachable cells of agents {counts}{more}"
    )


def _agent_roles(r: ScenarioResult, styles) -> list:
    """One legend entry per agent, naming what is drawn for it."""
    reach = {**r.reach, **r.dependent}
    out = []
    for i, s in styles.items():
        if i in r.exo_positions:
            out.append(legend_entry(s, f"agent {i}: exogenous, sampled positions", ls="none"))
        elif i in reach:
            out.append(
                legend_entry(s, f"agent {i}: reachable cells ({len(reach[i].union)}), closed loop")
            )
        else:
            out.append(legend_entry(s, f"agent {i}: closed loop"))
    if r.plan_cells:
        from matplotlib.patches import Patch

        s = styles[r.plan_agent]
        out.append(
            Patch(
                fc=s.color, ec="k", lw=1.0, alpha=0.9, label=f"agent {r.plan_agent}: chosen cells"
            )
        )
    return out


def _paths(r: ScenarioResult) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per agent, the sampled closed loop: (times, positions (samples, n))."""
    order = list(r.design.spec.agents)
    out: dict[str, tuple[list, list]] = {a: ([], []) for a in order}
    for step in r.sample_plan:
        for k, a in enumerate(order[: step.path.shape[1]]):
            out[a][0].append(step.times)
            out[a][1].append(step.path[:, k, :])
    return {a: (np.concatenate(t), np.concatenate(p)) for a, (t, p) in out.items() if t}


def _panel_2d(ax, r: ScenarioResult, styles, pair: tuple[int, int]) -> list:
    """One plane (n = 2) or projection (n >= 3) of the Section 6 figure."""
    grid = r.design.required_grid()
    box = plane_corners(grid, pair)
    reach = {**r.reach, **r.dependent}
    draw_regions(ax, {i: project_cells(rr.union, pair) for i, rr in reach.items()}, box, styles)
    if r.plan_cells:
        draw_boxes(
            ax,
            *box(np.array(sorted(project_cells(r.plan_cells, pair)))),
            face=styles[r.plan_agent].color,
            edge="k",
            lw=1.0,
            alpha=0.9,
            zorder=3,
        )
    for a, pts in r.exo_positions.items():
        _exogenous_marks(ax, styles[a], pts[:, pair[0]], pts[:, pair[1]])
    for a, (_, p) in _paths(r).items():
        ax.plot(p[:, pair[0]], p[:, pair[1]], "-", color=styles[a].color, lw=0.8, zorder=4)
        ax.plot(
            p[-1, pair[0]], p[-1, pair[1]], styles[a].glyph, color=styles[a].color, ms=5, zorder=6
        )
    ax.set_xlim(float(grid.lo[pair[0]]), float(grid.hi[pair[0]]))
    ax.set_ylim(float(grid.lo[pair[1]]), float(grid.hi[pair[1]]))
    ax.set_aspect("equal")
    ax.set_xlabel(space_label(pair[0]))
    ax.set_ylabel(space_label(pair[1]))
    return _agent_roles(r, styles)


def _panel_1d(ax, r: ScenarioResult, styles) -> list:
    """The space-time plot of a 1-D scenario: x against t; the cells reachable at t = k dt
    as bands of width 0.6 dt around k dt; the sampled closed loop as lines."""
    grid, dt = r.design.required_grid(), float(r.design.dt)
    h, lo = float(grid.h[0]), float(grid.lo[0])

    def box(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        keys = np.asarray(keys, dtype=float).reshape(-1, 2)
        p0 = np.stack([keys[:, 0] * dt - 0.3 * dt, lo + keys[:, 1] * h], axis=1)
        return p0, p0 + [0.6 * dt, h]

    reach = {**r.reach, **r.dependent}
    bands = {
        i: {(k, c[0]) for k, cells in enumerate(rr.steps) for c in cells} for i, rr in reach.items()
    }
    draw_regions(ax, bands, box, styles)
    if r.plan_steps and r.plan_agent is not None:
        pa = r.plan_agent
        chosen = [(k + 1, s.targets[pa][0]) for k, s in enumerate(r.plan_steps)]
        draw_boxes(
            ax, *box(np.array(chosen)), face=styles[pa].color, edge="k", lw=1.0, alpha=0.9, zorder=3
        )
    for a, pts in r.exo_positions.items():
        _exogenous_marks(ax, styles[a], np.arange(len(pts)) * dt, pts[:, 0])
    for a, (t, p) in _paths(r).items():
        ax.plot(t, p[:, 0], "-", color=styles[a].color, lw=0.9, zorder=4)
        ax.plot(t[-1], p[-1, 0], styles[a].glyph, color=styles[a].color, ms=5, zorder=6)
    ax.set_xlim(-0.5 * dt, (r.steps + 0.5) * dt)
    ax.set_ylim(float(grid.lo[0]), float(grid.hi[0]))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(space_label(0))
    return _agent_roles(r, styles)


def _exogenous_marks(ax, style: AgentStyle, x: np.ndarray, y: np.ndarray) -> None:
    """An exogenous agent's sampled positions: hollow glyphs in its colour."""
    ax.plot(x, y, style.glyph, mfc="none", mec=style.color, ms=8, mew=2, zorder=5)
