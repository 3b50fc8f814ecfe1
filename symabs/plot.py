"""All drawing (matplotlib, optional extra ``plot``); every function returns the
:class:`~matplotlib.figure.Figure` it drew (and saves it when given a path).

* :func:`section6_figure` -- the figure Section 6 describes (sec:example): agent 2's
  sampled positions, the reachable cells of agents 3 (blue), 1 (magenta) and 4 (yellow), the
  chosen cells of agent 3 red; one panel per design.  In every dimension: n = 2 as the
  paper's plane, n = 1 as a space-time plot (x against t, the cells reachable at t = k dt as
  bands around k dt), n >= 3 as 2-D projections (one panel per pair of axes).
* :func:`control_bounds_figure` -- the worst-case control over [0, dt] split into the
  terms of (feedback:ki) against v_max (fig:control:bounds, fig:remaining:control), one
  panel per class of agents with identical bounds, on a grid.
* :func:`study_figure`, :func:`plot_admissible_region`, :func:`plan_figure`,
  :func:`plan_animation` -- ``study --plot``, the admissible (dt, d_max) region
  (deltat:interval, dmax:interval), ``plan``'s plan.png and plan.gif.

Every agent has one colour and one glyph (:func:`agent_styles`) and one legend entry; a
cell that several agents share is drawn as outlines (one per agent, inset), never as a
blend of colours; axes are labelled with their units (the spec's units: the paper's
systems carry none).
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .apps.reach import ScenarioResult
from .certify.verify import Certificate

__all__ = [
    "AgentStyle",
    "agent_styles",
    "new_figure",
    "control_bounds_figure",
    "section6_figure",
    "scenario_styles",
    "plot_admissible_region",
]

TIME_LABEL = "t (time units of the spec)"
SPEED_UNIT = "spec units per time unit"


def space_label(axis: int) -> str:
    """The label of state axis ``axis`` (0-based): ``x_1 (spec units)`` ..."""
    return f"x_{axis + 1} (spec units)"


def new_figure(**kw):
    """``(fig, axes)`` as ``plt.subplots(**kw)`` makes them, on an Agg canvas without
    importing pyplot (a fifth of a second at startup); nothing to close afterwards."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=kw.pop("figsize", None))
    FigureCanvasAgg(fig)
    return fig, fig.subplots(**kw)


def _save(fig, path: str | Path | None, dpi: int) -> None:
    if path is not None:
        fig.savefig(Path(path), dpi=dpi)


def _place(
    fig, ncols: int, *, left: float, right: float, bottom: float, top: float, gap: float
) -> None:
    """``subplots_adjust`` with the margins and the gap between panels in inches.

    The figures of ``symabs run`` have fixed font sizes, so their text needs fixed room;
    ``tight_layout`` measures it by drawing the figure once more, which took about half of
    each figure's time (0.6-0.7 s of 1.2-1.6 s on the 2-core machine)."""
    w, h = fig.get_size_inches()
    panel = (w - left - right - gap * (ncols - 1)) / ncols
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, wspace=gap / panel
    )


# -- agents: one colour and one glyph each ----------------------------------------------------
GLYPHS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p")
TAB10 = tuple(f"tab:{c}" for c in "blue orange green red purple brown pink gray olive cyan".split())


@dataclass(frozen=True)
class AgentStyle:
    """How one agent is drawn: its colour (a matplotlib colour) and its marker glyph."""

    color: Any
    glyph: str


def agent_styles(
    ids: Sequence[str], colors: Mapping[str, Any] | None = None
) -> dict[str, AgentStyle]:
    """One colour and one glyph per agent, in the order of ``ids``: the colours given in
    ``colors`` (e.g. the spec's ``[scenario] colors``), the others from tab10 (colours not
    given already) for at most 10 agents, else from the ``turbo`` colormap; the glyphs
    cycle through :data:`GLYPHS`.

    Examples
    --------
    >>> s = agent_styles(["1", "2", "3"], {"3": "blue"})  # no second blue
    >>> [(s[i].color, s[i].glyph) for i in "123"]
    [('tab:orange', 'o'), ('tab:green', 's'), ('blue', '^')]
    >>> len({agent_styles([str(k) for k in range(20)])[str(k)].color for k in range(20)})
    20
    """
    given = dict(colors or {})
    free = [i for i in ids if i not in given]
    if len(ids) <= len(TAB10):
        taken = {str(c).removeprefix("tab:") for c in given.values()}
        palette: list[Any] = [c for c in TAB10 if c.removeprefix("tab:") not in taken]
        palette = palette or list(TAB10)
    else:
        from matplotlib import colormaps

        cmap = colormaps["turbo"]
        palette = [cmap(float(x)) for x in np.linspace(0.05, 0.95, max(1, len(free)))]
    pick = dict(zip(free, itertools.cycle(palette), strict=False))
    return {
        i: AgentStyle(given.get(i, pick.get(i)), GLYPHS[k % len(GLYPHS)]) for k, i in enumerate(ids)
    }


def _names(ids: Sequence[str], most: int = 6) -> str:
    """``agents 1, 3 and 4`` (at most ``most`` named, then how many more)."""
    ids = list(ids)
    if len(ids) == 1:
        return f"agent {ids[0]}"
    shown = ", ".join(ids[:most]) if len(ids) > most else ", ".join(ids[:-1]) + f" and {ids[-1]}"
    return f"agents {shown}" + (f" and {len(ids) - most} more" if len(ids) > most else "")


def _proxy(style: AgentStyle, label: str, ls: str = "-"):
    """A legend entry for an agent: its colour, line and glyph."""
    from matplotlib.lines import Line2D

    return Line2D([], [], color=style.color, marker=style.glyph, ls=ls, ms=6, label=label)


def _legend(ax, handles: list, n_agents: int) -> None:
    """The legend beside the panel (outside the axes: it never covers data), in columns
    when there are many entries; the callers leave room for it (:data:`LEGEND_ROOM`)."""
    ax.legend(
        handles=handles,
        fontsize=6 if n_agents > 6 else 7,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        ncol=1 + len(handles) // 22,
    )


LEGEND_ROOM = 3.0  #: inches beside each panel for its legend (:func:`_legend`)


# -- cells as rectangles ------------------------------------------------------------------------
def _boxes(ax, lo, hi, *, face="none", edge="none", alpha=1.0, lw=0.0, zorder=1):
    """Axis-aligned rectangles ``lo .. hi`` ((k, 2) corners) as one PolyCollection."""
    from matplotlib.collections import PolyCollection

    lo, hi = np.asarray(lo, dtype=float).reshape(-1, 2), np.asarray(hi, dtype=float).reshape(-1, 2)
    corners = [
        (lo[:, 0], lo[:, 1]),
        (hi[:, 0], lo[:, 1]),
        (hi[:, 0], hi[:, 1]),
        (lo[:, 0], hi[:, 1]),
    ]
    verts = np.stack([np.stack(c, axis=-1) for c in corners], axis=1)
    pc = PolyCollection(
        verts, facecolors=face, edgecolors=edge, alpha=alpha, linewidths=lw, zorder=zorder
    )
    ax.add_collection(pc)
    return pc


def _plane(grid, axes: tuple[int, int]) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Corners of projected cells (k, 2) of ``grid`` in the plane of ``axes``."""
    h = np.array([float(grid.h[a]) for a in axes])
    lo = np.array([float(grid.lo[a]) for a in axes])

    def box(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p0 = lo + np.asarray(keys, dtype=float).reshape(-1, 2) * h
        return p0, p0 + h

    return box


def _project(cells, axes: Sequence[int]) -> set[tuple[int, ...]]:
    """Cells (multi-indices) projected on ``axes``: each projected cell once."""
    return {tuple(int(c[a]) for a in axes) for c in cells}


def _regions(ax, keys: Mapping[str, set], box, styles, *, alpha=0.45, zorder=1) -> None:
    """The cells of several agents: a cell of one agent filled in its colour, a cell that
    several agents share drawn as outlines, one per agent, inset by its rank (no blend of
    colours hides an agent).  ``box`` maps keys to rectangle corners."""
    owners = Counter(k for ks in keys.values() for k in ks)
    for rank, (i, ks) in enumerate(keys.items()):
        own = np.array([k for k in ks if owners[k] == 1]).reshape(-1, 2)
        both = np.array([k for k in ks if owners[k] > 1]).reshape(-1, 2)
        color = styles[i].color
        if len(own):
            _boxes(ax, *box(own), face=color, alpha=alpha, zorder=zorder)
        if len(both):
            lo, hi = box(both)
            inset = (hi - lo) * 0.09 * (rank % 4 + 0.5)
            _boxes(ax, lo + inset, hi - inset, edge=color, lw=1.1, zorder=zorder + 1)


# -- control bounds (fig:control:bounds) ------------------------------------------------------
_TERM_LABELS = {
    "k1_neighbours": "k1: L1 sqrt(Nmax) (alpha_i + beta)",
    "k1_self": "k1: L2 |x_i - chi_i|",
    "k2": "k2: d_max / (2 dt)",
    "k3": "k3: zeta_i v_max",
}


def control_terms(cert: Certificate, agent: str, t: np.ndarray) -> dict[str, np.ndarray]:
    """The worst-case bounds of the terms of (feedback:ki) along [0, dt], from the one
    :class:`~symabs.theory.control_bound.ControlBound` evaluated in floats (for drawing only)."""
    D = cert.design
    cb = D.control_bound(agent).convert(float)
    zeta = D.agents[agent].zeta.zeta_float(t)
    Z = np.concatenate([[0.0], np.cumsum((zeta[1:] + zeta[:-1]) / 2 * np.diff(t))])
    terms = cb.terms(t, zeta, Z)
    return {_TERM_LABELS[k]: np.broadcast_to(v, t.shape) for k, v in terms.items()}


def control_bounds_figure(cert: Certificate, path: str | Path | None = None):
    """Stacked worst-case control terms against v_max (fig:control:bounds): one panel per
    class of agents whose drawn bounds and obligation status are identical (the formation
    of 20 agents: a few panels, not 20), the panels on a grid of at most four columns."""
    D = cert.design
    t = np.linspace(0, float(D.dt), 401)
    v = float(D.constants.vmax)
    status = {o.id: o.status for o in cert.obligations}
    classes: dict[Any, tuple[list[str], dict[str, np.ndarray]]] = {}
    for i in D.agents:
        terms = control_terms(cert, i, t)
        key = (tuple(np.asarray(x).tobytes() for x in terms.values()), status[f"agent.{i}.control"])
        classes.setdefault(key, ([], terms))[0].append(i)
    ncols = min(4, math.ceil(math.sqrt(len(classes))))
    nrows = math.ceil(len(classes) / ncols)
    fig, axes = new_figure(
        nrows=nrows, ncols=ncols, figsize=(max(6.5, 4.2 * ncols), 3.3 * nrows + 1.1), squeeze=False
    )
    flat = list(axes.ravel())
    for ax, ((_, st), (ids, terms)) in zip(flat, classes.items(), strict=False):
        ax.stackplot(t, *terms.values(), labels=list(terms), alpha=0.8)
        total = np.sum(list(terms.values()), axis=0)
        ax.plot(t, np.full_like(t, v), "k--", label="v_max")
        over = total > v
        if over.any():
            ax.fill_between(t, v, total, where=over, color="red", alpha=0.5, label="excess")
        ax.set_title(f"{_names(ids, 4)}: {st} (margin {v - total.max():.3g})", fontsize=9)
        ax.set_xlabel(TIME_LABEL, fontsize=8)
        ax.set_ylabel(f"|k_i| bound ({SPEED_UNIT})", fontsize=7)
        ax.set_ylim(0, max(v, total.max()) * 1.1)
    for ax in flat[len(classes) :]:
        ax.set_axis_off()
    flat[0].legend(fontsize=6, loc="lower right")
    k = len(classes)
    fig.suptitle(
        f"worst-case control over [0, dt], Theorem {D.bounds.theorem}\ndt = {D.dt}, "
        f"d_max = {D.dmax}, zeta = {D.parameters.zeta}\n{len(D.agents)} agents in "
        f"{k} {'class' if k == 1 else 'classes'} of identical bounds",
        fontsize=10,
    )
    _place(fig, ncols, left=0.8, right=0.15, bottom=0.55, top=1.1, gap=0.75)
    if nrows > 1:
        fig.subplots_adjust(hspace=0.6)
    _save(fig, path, 120)
    return fig


# -- the Section 6 figure -----------------------------------------------------------------------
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
    and green for agent 2); the other agents get colours of :func:`agent_styles`."""
    n = results[0][1].design.required_grid().dimension
    pairs = list(itertools.combinations(range(n), 2))[:6] if n >= 3 else [None]
    rows, cols = (len(results), len(pairs)) if n >= 3 else (1, len(results))
    wide = 6.2 if n == 2 else 7.5 if n == 1 else 5.0
    tall = 6.0 if n == 2 else 4.8
    extra = LEGEND_ROOM  # room for a legend beside each panel
    fig, axes = new_figure(
        nrows=rows, ncols=cols, figsize=((wide + extra) * cols, tall * rows), squeeze=False
    )
    for k, (title, r) in enumerate(results):
        styles = scenario_styles(r, colors)
        for q, pair in enumerate(pairs):
            ax = axes[k][q] if n >= 3 else axes[0][k]
            if n == 1:
                handles = _panel_1d(ax, r, styles)
            else:
                handles = _panel_2d(ax, r, styles, pair or (0, 1))
            _legend(ax, handles, len(styles))
            ax.set_title(_s6_title(title, r, pair), fontsize=9)
    if rows > 1:
        fig.subplots_adjust(hspace=0.45)
    _place(fig, cols, left=0.8, right=0.25 + extra, bottom=0.55, top=0.8, gap=0.8 + extra)
    _save(fig, path, 110)
    return fig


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
            out.append(_proxy(s, f"agent {i}: exogenous, sampled positions", ls="none"))
        elif i in reach:
            out.append(
                _proxy(s, f"agent {i}: reachable cells ({len(reach[i].union)}), closed loop")
            )
        else:
            out.append(_proxy(s, f"agent {i}: closed loop"))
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
    box = _plane(grid, pair)
    reach = {**r.reach, **r.dependent}
    _regions(ax, {i: _project(rr.union, pair) for i, rr in reach.items()}, box, styles)
    if r.plan_cells:
        _boxes(
            ax,
            *box(np.array(sorted(_project(r.plan_cells, pair)))),
            face=styles[r.plan_agent].color,
            edge="k",
            lw=1.0,
            alpha=0.9,
            zorder=3,
        )
    for a, pts in r.exo_positions.items():
        s = styles[a]
        ax.plot(
            pts[:, pair[0]],
            pts[:, pair[1]],
            s.glyph,
            mfc="none",
            mec=s.color,
            ms=8,
            mew=2,
            zorder=5,
        )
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
    _regions(ax, bands, box, styles)
    if r.plan_steps and r.plan_agent is not None:
        pa = r.plan_agent
        chosen = [(k + 1, s.targets[pa][0]) for k, s in enumerate(r.plan_steps)]
        _boxes(
            ax, *box(np.array(chosen)), face=styles[pa].color, edge="k", lw=1.0, alpha=0.9, zorder=3
        )
    for a, pts in r.exo_positions.items():
        s = styles[a]
        ax.plot(
            np.arange(len(pts)) * dt,
            pts[:, 0],
            s.glyph,
            mfc="none",
            mec=s.color,
            ms=8,
            mew=2,
            zorder=5,
        )
    for a, (t, p) in _paths(r).items():
        ax.plot(t, p[:, 0], "-", color=styles[a].color, lw=0.9, zorder=4)
        ax.plot(t[-1], p[-1, 0], styles[a].glyph, color=styles[a].color, ms=5, zorder=6)
    ax.set_xlim(-0.5 * dt, (r.steps + 0.5) * dt)
    ax.set_ylim(float(grid.lo[0]), float(grid.hi[0]))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(space_label(0))
    return _agent_roles(r, styles)


_REGION_STYLE = {"5.5": "tab:green", "5.1": "tab:orange"}


def plot_admissible_region(result, path: str | Path | None = None):
    """The admissible (dt, d_max) region of a design, one curve family per theorem.

    ``result`` is a :class:`~symabs.theory.derivations.ConstraintsReport` made with a design
    (``constraints_report(spec=design(spec))``) or its ``.spec``.  Per theorem: the d_max
    bounds at t = 0 and t = dt (dmax:interval), their min shaded where dt < dt_sup
    (deltat:interval) and, for Theorem 5.1, dt < t_bar (time:tbar); the design's point.  For a
    Theorem 5.5 design the Theorem 5.1 region (the spec's cbar, else 1/2) is drawn too, so
    the gain of the zero-deviation case shows.  Floats only for drawing: membership of a
    point is decided exactly by :meth:`~symabs.theory.derivations.SpecRegion.contains`."""
    import sympy as sp

    from .theory.derivations import SYMBOLS

    sc = getattr(result, "spec", result)
    if sc is None or not hasattr(sc, "regions"):
        raise ValueError("plot_admissible_region needs constraints_report(spec=design(spec))")
    fig, ax = new_figure(figsize=(10, 5.2))
    caps = [float(r.dt_sup) for r in sc.regions.values() if r.dt_sup is not None]
    hi = 1.1 * max([*caps, 1.5 * float(sc.dt)])
    dt = np.linspace(hi / 4000, hi, 1200)
    top = float(sc.dmax)
    lines = []
    for name, r in sc.regions.items():
        col = _REGION_STYLE.get(name, "tab:blue")
        left, right = (
            np.broadcast_to(sp.lambdify(SYMBOLS.dt, e, "numpy")(dt), dt.shape).astype(float)
            for e in (r.dmax_left, r.dmax_right)
        )
        lim = np.inf if r.dt_sup is None else float(r.dt_sup)
        if r.t_bar is not None:
            lim = min(lim, float(r.t_bar.lo))
            if float(r.t_bar.lo) <= hi:
                ax.axvline(float(r.t_bar.lo), color=col, ls=(0, (1, 3)), label=f"{name}: t_bar")
        low = np.minimum(left, right)
        ok = (dt < lim) & (low > 0)
        tag = f"Thm {name}" + (f" (cbar = {r.cbar}, {r.cbar_source})" if r.cbar else "")
        ax.plot(dt, left, color=col, ls="--", lw=1, label=f"{tag}: d_max bound at t = 0")
        ax.plot(dt, right, color=col, ls=":", lw=1.3, label=f"{tag}: d_max bound at t = dt")
        ax.fill_between(dt, 0, low, where=ok, color=col, alpha=0.3, label=f"{tag}: admissible")
        if r.dt_sup is not None:
            ax.axvline(float(r.dt_sup), color=col, ls="-.", lw=1, label=f"{name}: dt < {r.dt_sup}")
        if ok.any():
            top = max(top, float(low[ok].max()))
        sup = r.dmax_sup(sc.dt)
        tb = "" if r.t_bar is None else f" and dt < t_bar = {float(r.t_bar):.6g}"
        lines.append(f"Thm {name}: dt < {r.dt_sup}{tb}, d_max <= {sup} at dt = {sc.dt}")
    inside = "inside" if sc.in_region else "outside"
    ax.plot(
        [float(sc.dt)],
        [float(sc.dmax)],
        "k*",
        ms=12,
        zorder=5,
        label=f"design ({sc.dt}, {sc.dmax}), {inside}",
    )
    ax.set_xlim(0, hi)
    ax.set_ylim(0, 1.25 * top)
    ax.set_xlabel("dt (time units of the spec)")
    ax.set_ylabel("d_max (spec units)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("\n".join(lines), fontsize=9)
    fig.tight_layout()
    _save(fig, path, 120)
    return fig


# -- study --plot -------------------------------------------------------------------------------
__all__ += ["study_figure"]


def study_figure(result, path: str | Path | None = None):
    """The degree-m trade-off (``symabs study --plot``), m on the x-axis of three panels:
    dt (time units); d_max and the least planning radius r_i (spec units); the build cost:
    the size of the largest transition system (offset patterns or configurations, log
    scale) and the summed seconds of the distinct tables built (right axis).  Every
    (quantity, swept value) is its own series with its own colour, marker and line style.
    Build seconds are drawn only where every table of the design point was built; a point
    with tables not built is a hollow marker on the top edge (no value, never 0 s), and one
    note below the axes says which agents were not built at which m."""
    from fractions import Fraction

    fig, (ax, lx, bx) = new_figure(nrows=1, ncols=3, figsize=(14, 5.0))
    cx = bx.twinx()
    ms = sorted({r["m"] for r in result.rows if "error" not in r})
    series = _study_series(result.rows)
    notes: list[str] = []
    for k, (name, rows) in enumerate(series):
        x, tag = [r["m"] for r in rows], f", {name}" if name else ""
        c = [f"C{(5 * k + q) % 10}" for q in range(5)]  # a colour per quantity and sweep
        dts = [float(Fraction(r["dt"])) for r in rows]
        ax.plot(x, dts, "o-", color=c[0], label="dt" + tag)
        for m, r, y in zip(x, rows, dts, strict=True):
            ax.annotate(
                f"Thm {r['theorem']}",
                (m, y),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=7,
                color=c[0],
            )
        lx.plot(
            x, [float(Fraction(r["dmax"])) for r in rows], "D--", color=c[1], label="d_max" + tag
        )
        rmin = [min(float(Fraction(a["r"][0])) for a in r["agents"].values()) for r in rows]
        lx.plot(x, rmin, "s:", color=c[2], label="min r_i" + tag)
        size = [
            max((a["patterns"] or a["configurations"]) for a in r["agents"].values()) for r in rows
        ]
        bx.semilogy(x, size, ":", marker="^", color=c[3], label="largest table" + tag)
        notes += _study_seconds(cx, x, rows, c[4], tag, name)
    ax.set_ylabel("dt (time units of the spec)")
    lx.set_ylabel("d_max, min r_i (spec units)")
    bx.set_ylabel("largest table (patterns or configurations)")
    cx.set_ylabel("build time of the distinct tables (s)")
    cx.set_ylim(bottom=0)
    for a, title in ((ax, "time step"), (lx, "lengths"), (bx, "build cost")):
        a.set_xlabel("degree of decentralization m")
        a.set_title(title, fontsize=9)
        a.set_xticks(ms)
        a.margins(x=0.12)
    below = {"loc": "upper center", "bbox_to_anchor": (0.5, -0.14), "fontsize": 7}
    ax.legend(ncols=min(3, max(1, len(series))), **below)
    lx.legend(ncols=2, **below)
    h1, l1 = bx.get_legend_handles_labels()
    h2, l2 = cx.get_legend_handles_labels()
    bx.legend(h1 + h2, l1 + l2, ncols=2, **below)
    if notes:
        fig.text(0.01, 0.01, "\n".join(notes), fontsize=7, ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.03 * (len(notes) + 1), 1, 1))
    _save(fig, path, 110)
    return fig


def _study_seconds(cx, x: list, rows: list, c: str, tag: str, name: str) -> list[str]:
    """The build seconds of one series of :func:`study_figure`: a line through the points
    whose every table was built; a hollow marker on the top edge (axes coordinates, no
    value) where some or all were not; returns the note lines naming those agents."""
    from matplotlib.transforms import blended_transform_factory

    full = [(m, _distinct_build_s(r)) for m, r in zip(x, rows, strict=True) if not _unbuilt(r)]
    full = [(m, b) for m, b in full if b is not None]
    if full:
        cx.plot(*zip(*full, strict=True), "h-", color=c, alpha=0.8, label="build s" + tag)
    missing = [(m, _unbuilt(r)) for m, r in zip(x, rows, strict=True) if _unbuilt(r)]
    if not missing:
        return []
    edge = blended_transform_factory(cx.transData, cx.transAxes)
    cx.plot(
        [m for m, _ in missing],
        [1.0] * len(missing),
        "v",
        color=c,
        mfc="none",
        ms=8,
        mew=1.5,
        transform=edge,
        clip_on=False,
        label="tables not built (note below)" + tag,
    )
    where = "; ".join(f"m = {m}: {_names(left, 4)}" for m, left in missing)
    return [f"not built{' (' + name + ')' if name else ''}, build s not drawn: {where}"]


def _study_series(rows: list) -> list[tuple[str, list]]:
    """The study's rows with a design, grouped by their swept values (one line each)."""
    out: dict[str, list] = {}
    for r in rows:
        if "error" not in r:
            name = ", ".join(f"{k}={v}" for k, v in r.get("swept", {}).items())
            out.setdefault(name, []).append(r)
    return list(out.items())


def _unbuilt(row: dict) -> list[str]:
    """The agents of a study row whose table was not built (nor shared with a built one)."""
    done = set()
    for i, a in row["agents"].items():
        if a.get("build_s") is not None:
            done |= {i, *(a.get("shares_with") or [])}
    return [i for i in row["agents"] if i not in done]


def _distinct_build_s(row: dict) -> float | None:
    """Build seconds of one study row, each shared table counted once; None when no table
    of the row was built (``--no-build``, or every agent over the study's budget)."""
    seen, total = set(), 0.0
    for i, a in row["agents"].items():
        key = tuple(a.get("shares_with") or [i])
        if a.get("build_s") is not None and key not in seen:
            seen.add(key)
            total += a["build_s"]
    return total if seen else None


# -- planning (symabs.apps.planner) -------------------------------------------------------------
__all__ += ["plan_figure", "plan_animation"]


def _plan_styles(result) -> dict[str, AgentStyle]:
    sc = result.design.spec.scenario
    return agent_styles(list(result.initial), sc.colors if sc is not None else None)


def _plan_times(result) -> np.ndarray:
    """The times of :meth:`PlanResult.trajectories` samples."""
    t = [np.zeros(1)] + [s.result.times[1:] for s in result.steps]
    return np.concatenate(t)


def _masks(result, grid) -> tuple[np.ndarray, dict[str, list[np.ndarray]]]:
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


def _plan_axes(ax, result, styles, pair: tuple[int, int] = (0, 1), traj=None) -> None:
    """Obstacles (cells meeting them grey, shapes outlined), goal and waypoint cells per
    agent (light), the goals labelled; zoomed to the agents and their goals (n >= 2; a
    projection on ``pair`` for n >= 3)."""
    from matplotlib.patches import Circle, Rectangle

    grid = result.design.required_grid()
    box = _plane(grid, pair)
    obst, regions = _masks(result, grid)
    if len(obst):
        _boxes(ax, *box(np.array(sorted(_project(obst, pair)))), face="0.55", alpha=0.6)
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
    goals: dict[str, set] = {}  # shared cells outlined (_regions), each region labelled
    ways: dict[str, set] = {}
    for i, regs in regions.items():
        for q, cells in enumerate(regs):
            if not len(cells):
                continue
            goal = q == len(regs) - 1
            keys = _project(cells, pair)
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
    _regions(ax, goals, box, styles, alpha=0.35, zorder=2)
    _regions(ax, ways, box, styles, alpha=0.18, zorder=2)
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
    :class:`symabs.apps.planner.PlanResult`: n = 2 in the plane, n = 1 as a space-time plot
    (x against t; goals and obstacles as bands over all t, the chosen cells as outlined
    bands at t = k dt), n >= 3 as projections.  Obstacle cells grey with the shapes
    outlined, goal cells (waypoints lighter) in each agent's colour and labelled, the
    chosen cells outlined, the paths from a circle (start) to the agent's glyph (end); a
    colormap beyond 10 agents; zoomed to the agents and goals."""
    grid = result.design.required_grid()
    n, styles = grid.dimension, _plan_styles(result)
    pairs = list(itertools.combinations(range(n), 2)) if n >= 3 else [(0, 1)]
    extra = LEGEND_ROOM + (1.6 if len(styles) > 6 else 0.6)  # beside each panel: its legend
    ncols = min(3, len(pairs))
    nrows = math.ceil(len(pairs) / ncols)
    fig, axes = new_figure(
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
        _legend(ax, _plan_handles(result, styles), len(styles))
    ids = "; goals labelled by agent id" if len(result.masks) > 6 else ""
    fig.suptitle(_plan_title(result, grid) + ids, fontsize=9)
    _place(fig, ncols, left=0.8, right=0.3 + extra, bottom=0.6, top=0.55, gap=0.9 + extra)
    if nrows > 1:
        fig.subplots_adjust(hspace=0.3)
    _save(fig, path, 110)
    return fig


def _plan_handles(result, styles) -> list:
    from matplotlib.patches import Patch

    out = [
        _proxy(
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
    _plan_axes(ax, result, styles, pair, traj)
    box = _plane(grid, pair)
    for i in styles:
        chosen = {
            tuple(c[a] for a in pair) for c in (s.chosen[i] for s in result.steps if i in s.chosen)
        }
        if chosen:
            _boxes(ax, *box(np.array(sorted(chosen))), edge=styles[i].color, lw=0.8, zorder=3)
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
        _boxes(ax, np.stack([t0, x0], 1), np.stack([t1, x0 + h], 1), **kw)

    obst, regions = _masks(result, grid)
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


def plan_animation(result, path: str | Path | None = None, fps: int = 12, frames_per_step: int = 6):
    """A GIF (pillow, blitted frames: :func:`_write_gif`) of the agents moving along the simulated
    closed loop of a :class:`symabs.apps.planner.PlanResult`, with trails, each agent's id
    beside it and the cell it targets in the current step outlined; the title gives the step
    and t.  n = 2 in the plane, n >= 3 projected on (x_1, x_2), n = 1 on a line (each agent
    on its own row).  Returns the Figure (its last frame)."""
    traj = result.trajectories()
    ids, grid = list(traj), result.design.required_grid()
    styles = _plan_styles(result)
    n = max(1, len(result.steps))
    per = max(1, (len(next(iter(traj.values()))) - 1) // n)
    idx = sorted(  # no step (infeasible or gave up before one): the start only
        {0}
        | {
            round(k * per / frames_per_step) + s * per
            for s in range(len(result.steps))
            for k in range(1, frames_per_step + 1)
        }
    )
    fig, ax = new_figure(figsize=(6, 6) if grid.dimension > 1 else (7, 1.2 + 0.45 * len(ids)))
    h = [float(x) for x in grid.h]
    if grid.dimension > 1:
        _plan_axes(ax, result, styles, (0, 1), traj)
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
        _write_gif(fig, moving, draw, len(idx), Path(path), fps)
    return fig


def _write_gif(fig, moving: list, draw: Callable[[int], Any], frames: int, path: Path, fps: int):
    """The frames of an animation as a GIF (pillow), blitted: the still artists are drawn
    once and each frame redraws only the ``moving`` ones on a copy of that background (a
    full redraw per frame took 9 of 9.5 s of plan.gif for the 9 steps of
    examples/section6_plan.toml)."""
    from PIL import Image

    for a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    still = canvas.copy_from_bbox(fig.bbox)
    images = []
    for f in range(frames):
        canvas.restore_region(still)
        draw(f)
        for a in moving:
            a.axes.draw_artist(a) if a.axes is not None else fig.draw_artist(a)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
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
    obst, regions = _masks(result, grid)
    for c in obst[:, 0]:
        ax.axvspan(lo + c * h, lo + (c + 1) * h, color="0.55", alpha=0.6, lw=0)
    for r, i in enumerate(ids):
        for cells in regions.get(i, [])[-1:]:
            x0 = lo + cells[:, 0] * h
            _boxes(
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


# == Synthesis (issue 25; symabs.synthesis): winning domains and simulated runs ==============
# This block is owned by the synthesis work; the figures above are not touched by it.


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
    import os

    agents = list(result.agents)
    fig, axes = new_figure(ncols=max(1, len(agents)), figsize=(4.6 * max(1, len(agents)), 4.0))
    for ax, a in zip(np.atleast_1d(axes), agents, strict=False):
        s = result.agents[a]
        ax.set_title(f"agent {a}: {s.objective}, {s.mode}, {s.status.value}", fontsize=9)
        _winning_panel(fig, ax, result, grid, a, initial or {})
        _winning_regions(ax, grid, tasks, a)
    fig.tight_layout()
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, out)
    return out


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


def closed_loop_figure(loop, grid, path: str | Path, *, initial=None) -> Path:
    """``closed_loop.png`` (``synthesize --figures all``): the simulated run of the closed
    loop (:class:`symabs.apps.synthesis_loop.SimulationResult`, a simulation, not a proof),
    the centre of each agent's chosen cell per step, in workspace units: position against
    step in 1-D, the path in the first two axes otherwise; ``initial`` marked with a star."""
    import os

    fig, axes = new_figure(figsize=(6.4, 4.2))
    ax = np.atleast_1d(axes)[0]
    lo, hi = [float(v) for v in grid.lo], [float(v) for v in grid.hi]
    h = [(b - x) / k for x, b, k in zip(lo, hi, grid.counts, strict=True)]
    ids = sorted({a for st in loop.steps for a in st.get("chosen", {})}, key=str)
    for k, a in enumerate(ids):
        cells = np.array([st["chosen"][a] for st in loop.steps if a in st.get("chosen", {})])
        pos = np.asarray(lo) + (cells + 0.5) * np.asarray(h)
        start = (initial or {}).get(a)
        if grid.dimension == 1:
            ax.plot(
                np.arange(1, len(pos) + 1), pos[:, 0], "o-", ms=2, color=f"C{k}", label=f"agent {a}"
            )
            if start is not None:
                ax.plot(0, float(start[0]), "*", ms=11, color=f"C{k}", mec="black")
        else:
            ax.plot(pos[:, 0], pos[:, 1], "o-", ms=2, color=f"C{k}", label=f"agent {a}")
            if start is not None:
                ax.plot(float(start[0]), float(start[1]), "*", ms=11, color=f"C{k}", mec="black")
    if grid.dimension == 1:
        ax.set_xlabel("step")
        ax.set_ylabel(space_label(0))
        ax.set_ylim(lo[0], hi[0])
    else:
        ax.set_xlabel(space_label(0))
        ax.set_ylabel(space_label(1))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_title(
        f"closed loop (one simulated run): {loop.status.value}, {loop.violations} violations",
        fontsize=9,
    )
    if ids:
        ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, out)
    return out


__all__ += ["winning_figure", "closed_loop_figure"]
