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
* :func:`winning_figure`, :func:`closed_loop_figure` -- ``synthesize``'s winning.png and
  closed_loop.png.

Every agent has one colour and one glyph (:func:`agent_styles`) and one legend entry; a
cell that several agents share is drawn as outlines (one per agent, inset), never as a
blend of colours; axes are labelled with their units (the spec's units: the paper's
systems carry none).

One module per figure kind -- :mod:`~symabs.plot.section6`,
:mod:`~symabs.plot.control_bounds`, :mod:`~symabs.plot.admissible_region`,
:mod:`~symabs.plot.study`, :mod:`~symabs.plot.plan`, :mod:`~symabs.plot.animation`,
:mod:`~symabs.plot.winning`, :mod:`~symabs.plot.closed_loop` -- over three shared ones:
:mod:`~symabs.plot.canvas` (figures, labels, margins, saving), :mod:`~symabs.plot.styles`
(agents' colours, glyphs and legends) and :mod:`~symabs.plot.cells` (cells as rectangles).
This package is the drawing layer's one public face (the brief: drawing only in
``symabs.plot``), so that, unlike the other subpackages, its ``__init__`` re-exports the
names of its modules: ``from symabs.plot import plan_figure`` as before the split.
"""

from __future__ import annotations

from .admissible_region import plot_admissible_region
from .animation import plan_animation
from .canvas import SPEED_UNIT as SPEED_UNIT
from .canvas import TIME_LABEL as TIME_LABEL
from .canvas import new_figure
from .canvas import space_label as space_label
from .closed_loop import closed_loop_figure
from .control_bounds import control_bounds_figure
from .control_bounds import control_terms as control_terms
from .plan import plan_figure
from .section6 import SECTION6_COLORS as SECTION6_COLORS
from .section6 import scenario_styles, section6_figure
from .study import study_figure
from .styles import GLYPHS as GLYPHS
from .styles import LEGEND_ROOM as LEGEND_ROOM
from .styles import TAB10 as TAB10
from .styles import AgentStyle, agent_styles
from .winning import winning_figure

__all__ = [
    "AgentStyle",
    "agent_styles",
    "new_figure",
    "control_bounds_figure",
    "section6_figure",
    "scenario_styles",
    "plot_admissible_region",
    "study_figure",
    "plan_figure",
    "plan_animation",
    "winning_figure",
    "closed_loop_figure",
]
