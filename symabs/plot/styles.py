"""How agents are drawn: one colour and one glyph per agent (:func:`agent_styles`), one
legend entry each (:func:`legend_entry`), the legend beside its panel (:func:`side_legend`)."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "GLYPHS",
    "TAB10",
    "AgentStyle",
    "agent_styles",
    "agent_names",
    "legend_entry",
    "side_legend",
    "LEGEND_ROOM",
]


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


def agent_names(ids: Sequence[str], most: int = 6) -> str:
    """``agents 1, 3 and 4`` (at most ``most`` named, then how many more)."""
    ids = list(ids)
    if len(ids) == 1:
        return f"agent {ids[0]}"
    shown = ", ".join(ids[:most]) if len(ids) > most else ", ".join(ids[:-1]) + f" and {ids[-1]}"
    return f"agents {shown}" + (f" and {len(ids) - most} more" if len(ids) > most else "")


def legend_entry(style: AgentStyle, label: str, ls: str = "-"):
    """A legend entry for an agent: its colour, line and glyph."""
    from matplotlib.lines import Line2D

    return Line2D([], [], color=style.color, marker=style.glyph, ls=ls, ms=6, label=label)


def side_legend(ax, handles: list, n_agents: int) -> None:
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


LEGEND_ROOM = 3.0  #: inches beside each panel for its legend (:func:`side_legend`)
