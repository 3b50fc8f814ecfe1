"""An empty Post caused by the margin alone is never a counterexample (issue 24 items 2 and 4;
remark:post:nonempty, planning:condition, individual:ts).

With lambda_low = 0 the planning radius is r_i = 0 (distance:r): the only target is
chi_i(dt) itself (x_i(dt) = chi_i(dt), w_i = 0), and Post_i contains the closed cells holding
it (cell:decomposition; one cell, or the cells sharing a face).  The engine knows chi_i(dt)
within eps only, so its rule (cells containing B(c, eps - r_i)) lists nothing when that ball
crosses a face: such a configuration is *undecided*, and *blocking* only when
dist(c, W) > r_i + eps (no cell of W can meet B(chi_i(dt), r_i)).

* ``tests/specs/face_r0.toml`` (the review's reproducer): agent 1 moves h/2 exactly when
  saturated, so chi_1(dt) lies on a face for the 90 configurations whose members are three
  or more cells apart.  ``table`` counts 0 blocking and 90 undecided, ``verify`` says
  ``agent.1.workspace`` unknown with the same 90, exit 3.
* The counts over own-cell boxes (:func:`symabs.model.cells.empty_posts`) against brute
  force written here: every own cell, exact rationals, per-axis containment.
* The full table of a small 2-D spec with r_i = 0 against its configurations one by one
  (interior configurations included: the old count scanned only the boundary layer).
"""

from __future__ import annotations

import itertools
import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.certify.workspace import workspace_obligation
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.model.ball_cells import local_ball_cells
from symabs.model.cells import Grid, empty_posts
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

SPEC = Path(__file__).parent / "specs" / "face_r0.toml"


def test_face_reproducer_table_counts_undecided_not_blocking():
    tab = AgentAbstraction(design(load_spec(SPEC)), "1").table()
    assert (tab.n_configurations, tab.transitions, tab.blocking, tab.undecided) == (144, 54, 0, 90)
    code, out, _ = cli("table", str(SPEC), "--agent", "1", "--json", "--quiet")
    info = json.loads(out)
    assert code == 0
    assert (info["blocking_configurations"], info["undecided_configurations"]) == (0, 90)
    code, out, _ = cli("table", str(SPEC), "--agent", "1", "--quiet")
    assert "0 configurations without a successor inside it, 90 undecided" in out


def test_face_reproducer_verify_says_what_the_engine_says():
    """verify: agent.1.workspace unknown naming the 90 undecided configurations (the
    engine's count), agent.1.planning proved (its inclusion holds: the engine lists only
    cells meeting B(chi_1(dt), 0)), exit 3 (unknown), nothing refuted."""
    o = workspace_obligation(design(load_spec(SPEC)), "1")
    assert o.verdict is Status.UNKNOWN
    assert "90 configurations undecided" in o.detail and o.counterexample["undecided"] == 90
    code, out, _ = cli("verify", str(SPEC), "--json", "--no-falsify")
    got = {x["id"]: x["status"] for x in json.loads(out)["obligations"]}
    assert (got["agent.1.workspace"], got["agent.2.workspace"]) == ("unknown", "proved")
    assert got["agent.1.planning"] == "proved"
    assert code == 3 and "refuted" not in got.values()
    code, out, _ = cli("verify", str(SPEC), "--no-falsify", "--wide")
    # an undecided configuration is shown as a witness, never as a counterexample
    assert "witness for agent.1.workspace" in out and "counterexample for agent.1" not in out


# -- the counts over own-cell boxes against brute force ----------------------------------
def _contains(lo, h, N, y, s) -> bool:
    """Oracle: some cell k of the grid (0 <= k < N per axis) contains the closed ball
    B(y, s) (absolute y, exact): per axis lo + k h <= y - s and y + s <= lo + (k + 1) h."""
    for a in range(len(N)):
        k_hi = math.floor((y[a] - s - lo[a]) / h[a])
        k_lo = math.ceil((y[a] + s - lo[a]) / h[a]) - 1
        if max(k_lo, 0) > min(k_hi, N[a] - 1):
            return False
    return True


def _dist2(lo, h, N, y) -> Fraction:
    e = [max(lo[a] - y[a], y[a] - lo[a] - N[a] * h[a], Fraction(0)) for a in range(len(N))]
    return sum((x * x for x in e), Fraction(0))


def _brute(grid: Grid, lo_c, hi_c, delta, rho, far) -> tuple[int, int]:
    """(empty, blocking) over every own cell of every row, exact rationals."""
    lo, h, N = grid.lo, grid.h, grid.counts
    empty = blocking = 0
    for p in range(len(rho)):
        r, f = Fraction(float(rho[p])), Fraction(float(far[p]))
        for cell in itertools.product(
            *(range(a, b + 1) for a, b in zip(lo_c[p], hi_c[p], strict=True))
        ):
            y = [
                lo[a] + (cell[a] + Fraction(1, 2)) * h[a] + Fraction(float(delta[p][a]))
                for a in range(len(N))
            ]
            d2 = _dist2(lo, h, N, y)
            none = d2 > r * r if r > 0 else not _contains(lo, h, N, y, -r)
            empty += none
            blocking += none and d2 > f * f
    return empty, blocking


@st.composite
def _rows(draw):
    n = draw(st.integers(1, 2))
    counts = [draw(st.integers(1, 5)) for _ in range(n)]
    side = [Fraction(draw(st.integers(1, 4)), draw(st.sampled_from([1, 2, 4]))) for _ in range(n)]
    grid = Grid(
        tuple(Fraction(0) for _ in range(n)),
        tuple(c * s for c, s in zip(counts, side, strict=True)),
        tuple(counts),
    )
    P = draw(st.integers(1, 4))
    lo_c, hi_c, delta, rho, far = [], [], [], [], []
    for _ in range(P):
        a = [draw(st.integers(0, c - 1)) for c in counts]
        lo_c.append(a)
        hi_c.append([draw(st.integers(x, c - 1)) for x, c in zip(a, counts, strict=True)])
        # offsets on the lattice of quarter cells (faces hit exactly) or anywhere
        delta.append(
            [
                float(draw(st.integers(-12, 12)) * s / 4)
                if draw(st.booleans())
                else draw(st.floats(-3.0 * float(s), 3.0 * float(s), allow_nan=False))
                for s in side
            ]
        )
        rho.append(draw(st.sampled_from([-0.5, -0.25, -1e-9, 0.25, 0.5, 1.0])) * float(min(side)))
        far.append(abs(rho[-1]) + draw(st.sampled_from([0.0, 1e-9, 0.25])) * float(min(side)))
    return grid, np.array(lo_c), np.array(hi_c), np.array(delta), np.array(rho), np.array(far)


@settings(max_examples=150, deadline=None)
@given(_rows())
def test_empty_posts_counts_every_configuration(case):
    """empty_posts = brute force over every own cell (the interior too: r_i - eps <= 0 there
    can empty Post as well, issue 24 item 2)."""
    grid, lo_c, hi_c, delta, rho, far = case
    rc = local_ball_cells(grid, delta, rho)
    got = empty_posts(grid, lo_c, hi_c, delta, rho, far, rc)
    assert (got.empty, got.blocking) == _brute(grid, lo_c, hi_c, delta, rho, far)
    assert got.undecided == got.empty - got.blocking >= 0


# -- a full table with r_i = 0 against its configurations one by one --------------------
_TWO_D = """
[system]
dimension = 2
workspace = [[0, 3], [0, 2]]
[agents]
1 = { neighbors = [2], dynamics = "sat(x2 - x1, 1) + [2, 0]" }
2 = { neighbors = [], dynamics = "0" }
[bounds]
M = 3
L1 = 1
L2 = 1
vmax = 5
[design]
m = 1
lambda_low = "0"
lambda_high = "9/10"
zeta = "theorem"
dt = "1/4"
dmax = "3/4"
"""


def test_table_with_r_zero_counts_every_configuration():
    """Every configuration's Post one by one (the engine's rule), and blocking decided here
    in exact rationals from the pattern's pair: dist(x_G + delta, W) > r_i + eps."""
    D = design(parse_spec(_TWO_D))
    ab = AgentAbstraction(D, "1")
    assert ab.r_lower == 0
    tab = ab.table()
    g = ab.grid
    empty = blocking = 0
    pt = tab.patterns
    assert pt is not None
    for k in range(tab.n_configurations):
        if tab.successors(k):
            continue
        empty += 1
        cfg = np.array([tab.configuration(k)])
        d, e = pt.lookup(cfg - cfg[:, :1, :])
        y = [c + Fraction(float(x)) for c, x in zip(g.center(cfg[0, 0]), d[0], strict=True)]
        far = Fraction(float(e[0]))  # r_i = 0
        blocking += _dist2(g.lo, g.h, g.counts, y) > far * far
    assert g.counts == (6, 4) and blocking > 0 and empty - blocking > 0
    assert (tab.blocking, tab.undecided) == (blocking, empty - blocking)
    o = workspace_obligation(D, "1")  # verify: refuted by a configuration that blocks
    assert o.verdict is Status.REFUTED and "r_i + eps (exact)" in o.counterexample["reason"]


def test_workspace_orbits_count_as_the_engine_and_as_without_symmetry(monkeypatch):
    """Without the drift, chi_1(dt) lands on a face whenever the pull is saturated along an
    axis: verify's exhaustive check (one pattern per orbit of the 4 proved symmetries of the
    6 x 4 grid,
    weighted by the orbit's size) counts the undecided configurations as the engine's table
    does, and as the check without symmetries does (every pattern integrated)."""
    import symabs.certify.workspace as ws

    D = design(parse_spec(_TWO_D.replace(' + [2, 0]"', '"')))
    tab = AgentAbstraction(D, "1").table()
    assert tab.blocking == 0 and tab.undecided > 0
    o = workspace_obligation(D, "1")
    assert "(24 orbits of 4 proved symmetries)" in o.detail
    monkeypatch.setattr(ws._Check, "_group", lambda self: [])
    plain = workspace_obligation(D, "1")
    assert "orbits" not in plain.detail
    for got in (o, plain):
        assert got.verdict is Status.UNKNOWN and got.counterexample["undecided"] == tab.undecided
