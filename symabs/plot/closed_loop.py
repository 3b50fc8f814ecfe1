"""``closed_loop.png`` of ``symabs synthesize --figures all``: one simulated run of the
synthesised controllers in closed loop (a simulation, not a proof)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import canvas
from .canvas import replace_into, space_label

__all__ = ["closed_loop_figure"]


def closed_loop_figure(loop, grid, path: str | Path, *, initial=None) -> Path:
    """``closed_loop.png`` (``synthesize --figures all``): the simulated run of the closed
    loop (:class:`symabs.apps.synthesis_loop.SimulationResult`, a simulation, not a proof),
    the centre of each agent's chosen cell per step, in workspace units: position against
    step in 1-D, the path in the first two axes otherwise; ``initial`` marked with a star."""
    fig, axes = canvas.new_figure(figsize=(6.4, 4.2))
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
    return replace_into(fig, path, 100)
