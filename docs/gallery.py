"""The gallery: figures of the bundled examples, drawn when the documentation is built.

``docs/conf.py`` runs :func:`build` at ``builder-inited``; the figures go to
``docs/_build/gallery/`` (ignored by git), where ``docs/gallery.md`` shows them, so a figure that
cannot be drawn fails ``sphinx-build -W`` (a missing image is a warning).  Each figure is the
admissible (dt, d_max) region of an example's design: the bounds of (deltat:interval) and
(dmax:interval) of Theorems 5.1 and 5.5 (and Corollaries 5.3, 5.6 where they apply), derived
by sympy (``symabs formulas --constraints SPEC --plot FILE``), with the design's point.

Run it alone with ``python docs/gallery.py`` (about 15 s here).  The plans of the 1-D and
3-D examples are drawn too (:data:`PLANS`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "_build" / "gallery"

#: (example, caption): every bundled example with a [bounds] section (paper_example22.toml
#: has only the graph of Example 2.2, so it has no design to draw).
EXAMPLES = (
    ("paper_section6.toml", "Section 6: four agents, m = 2 (Theorem 5.5)"),
    ("section6_corollary.toml", "Section 6 under Corollary 5.6"),
    ("section6_plan.toml", "Section 6 with tasks (symabs plan)"),
    ("example22_sat.toml", "The graph of Example 2.2 with saturated consensus"),
    ("formation20.toml", "A 20-agent ring (cyclic pursuit), m = 1"),
    ("line1d.toml", "Four agents on a line, n = 1 (the tutorial's system)"),
    ("leader3d.toml", "Section 6's leader and followers in R^3"),
    ("section6_synthesis.toml", "Section 6 with synthesis objectives"),
    ("formation20_synthesis.toml", "The 20-agent ring with synthesis objectives"),
    ("synthesis_1d_safe.toml", "A 1-D safe-forever task"),
    ("synthesis_1d_unreachable.toml", "A 1-D goal proved unreachable"),
    ("synthesis_patrol.toml", "A 1-D patrol and a reach-and-stay proved as lassos"),
)
#: the examples whose plan (``symabs plan``) is drawn too: n = 1 as a space-time plot, n = 3 as
#: projections (a few seconds each)
PLANS = ("line1d.toml", "leader3d.toml")


def build(out: Path = OUT) -> list[Path]:
    """Draw every gallery figure into ``out``; returns their paths."""
    sys.path.insert(0, str(ROOT))
    import matplotlib
    import matplotlib.pyplot

    matplotlib.use("Agg")
    from symabs.plot import plot_admissible_region
    from symabs.spec.parse import load_spec
    from symabs.theory.derivations import constraints_report
    from symabs.theory.design import design

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, _ in EXAMPLES:
        rep = constraints_report(None, spec=design(load_spec(ROOT / "examples" / name)))
        paths.append(out / name.replace(".toml", ".png"))
        matplotlib.pyplot.close(plot_admissible_region(rep, paths[-1]))
    return paths + [_plan(ROOT / "examples" / name, out) for name in PLANS]


def _plan(spec: Path, out: Path) -> Path:
    """The plan figure of an example with tasks (the closed loop simulated, no GIF)."""
    import matplotlib.pyplot as plt

    from symabs.apps.planner import load_plan_spec, plan
    from symabs.certify.verify import verify
    from symabs.plot import plan_figure

    s, tasks = load_plan_spec(spec)
    path = out / spec.name.replace(".toml", "_plan.png")
    plt.close(plan_figure(plan(verify(s, falsify=False), tasks), path))
    return path


if __name__ == "__main__":
    t0 = time.perf_counter()
    for p in build():
        print(p)
    print(f"{time.perf_counter() - t0:.1f} s")
