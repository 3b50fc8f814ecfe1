"""The canvas every figure of :mod:`symabs.plot` is drawn on: a figure without pyplot
(:func:`new_figure`, the one place figures are made, so that a test can wrap it), the axis
labels in the spec's units, fixed margins in inches (:func:`place_panels`) and saving
(:func:`save_figure`, :func:`replace_into`)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "TIME_LABEL",
    "SPEED_UNIT",
    "space_label",
    "new_figure",
    "save_figure",
    "replace_into",
    "place_panels",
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


def save_figure(fig, path: str | Path | None, dpi: int) -> None:
    """Save ``fig`` to ``path`` at ``dpi`` dots per inch (nothing when ``path`` is None)."""
    if path is not None:
        fig.savefig(Path(path), dpi=dpi)


def place_panels(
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


def replace_into(fig, path: str | Path, dpi: int) -> Path:
    """Save ``fig`` to a temporary name beside ``path``, then rename it into place (a reader
    never sees half a file); returns ``path``."""
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=dpi)
    os.replace(tmp, out)
    return out
