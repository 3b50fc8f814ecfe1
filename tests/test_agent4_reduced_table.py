"""Agent 4 of Section 6 on a reduced workspace: the tiered pattern table (Definition 3.4
reference:trajectories, Case (i) reference:IVP1; Definition 3.15 individual:ts) keeps its
counts and Post sets (issue 27 item 1: any change to the integration of agent 4's patterns
must not change a count).

The workspace [-3, 3]^2 with Section 6's dmax gives 14 x 14 cells, so agent 4 (members 4, 3,
2: ``N_4^3`` is empty, so Case (i) holds and the IVP of its 2-cell configuration is the
decoupled subsystem of agents 4, 3, 2) has 27^4 = 531,441 offset patterns and 7,529,536
configurations.  Three checks, each against something computed another way:

* fixed counts: the numbers of today's engine (recorded on 2026-12-24, before any change
  of this round), so a change of the tiers or the kernels that moves a single transition
  fails here (no trajectory here reaches the saturation kink, |x3 - x4| <= 7.88 < rho, so
  the event location at the kink is tested by tests/test_events.py's reduced tables: rho =
  2 on this workspace, and rho = 10 on [-5, 5]^2);
* the tight tier alone (no coarse tier at all) gives the same counts: a pattern a coarse
  tier keeps is *decided* (its set is the exact set of cells meeting B(chi_4(dt), r_4)),
  so no route through the tiers may change a count;
* an independent oracle: per configuration, agent 4's reference trajectory by a 400-step
  float RK4 written here (its own field, in absolute coordinates) and the cells meeting
  the ball B(chi_4(dt), r) by the Euclidean distance to each cell box, written here; on
  every configuration whose oracle ball is robust (no cell within 1e-6 of the sphere), the
  table's Post set is that set.
"""

from __future__ import annotations

import numpy as np
import pytest

from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import parse_spec
from symabs.theory.design import design

SECTION6 = "examples/paper_section6.toml"
#: today's counts of the reduced table (transitions, dropped outside the workspace, blocking),
#: from the engine at commit e5a9989 (tiers and tight tier alone both give them)
REDUCED = (60_510_268, 877_084, 0)


def _reduced():
    text = open(SECTION6).read().split("[scenario]")[0]  # its initial states lie outside
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-3, 3], [-3, 3]]")
    D = design(parse_spec(text))
    assert D.grid.counts == (14, 14)
    return D


@pytest.fixture(scope="module")
def reduced():
    D = _reduced()
    ab = AgentAbstraction(D, "4")
    assert ab.ref.order == ("4", "3", "2") and ab.use_patterns
    return D, ab, ab.table()


def test_reduced_counts_are_todays(reduced) -> None:
    _, ab, tab = reduced
    assert tab.n_configurations == 196**3
    assert (tab.transitions, tab.dropped, tab.blocking) == REDUCED


def test_tight_tier_alone_gives_the_same_counts(reduced) -> None:
    D, _, tab = reduced
    tight = AgentAbstraction(D, "4", tiers=())
    t2 = tight.table()
    assert (t2.transitions, t2.dropped, t2.blocking) == (tab.transitions, tab.dropped, tab.blocking)


def _oracle_field(X: np.ndarray, rho: float) -> np.ndarray:
    """sat(x3 - x4, rho) and sat(x2 - x3, rho) for rows (4, 3, 2); agent 2 at rest."""

    def sat(v: np.ndarray) -> np.ndarray:
        nv = np.sqrt((v * v).sum(axis=-1, keepdims=True))
        return v * np.minimum(1.0, rho / np.maximum(nv, 1e-300))

    out = np.zeros_like(X)
    out[:, 0] = sat(X[:, 1] - X[:, 0])
    out[:, 1] = sat(X[:, 2] - X[:, 1])
    return out


def test_post_sets_match_an_independent_oracle(reduced) -> None:
    D, ab, _ = reduced
    pt = ab.patterns()
    rng = np.random.default_rng(27)
    N = np.array(D.grid.counts)
    cfg = np.stack([rng.integers(0, c, size=(3000, 3)) for c in N], axis=-1)
    lo = np.array([float(x) for x in D.grid.lo])
    h = np.array([float(x) for x in D.grid.h])
    X = lo + (cfg + 0.5) * h  # the cells' reference points (centres)
    dt, steps = float(D.dt), 400
    k = dt / steps
    for _ in range(steps):  # classical RK4, written here
        k1 = _oracle_field(X, 10.0)
        k2 = _oracle_field(X + 0.5 * k * k1, 10.0)
        k3 = _oracle_field(X + 0.5 * k * k2, 10.0)
        k4 = _oracle_field(X + k * k3, 10.0)
        X = X + k / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    c = X[:, 0]  # chi_4(dt)
    r = float(pt.rule.r_lower)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in N], indexing="ij"), -1).reshape(-1, 2)
    cell_lo, cell_hi = lo + idx * h, lo + (idx + 1) * h
    nearest = np.clip(c[:, None, :], cell_lo[None], cell_hi[None])
    dist = np.sqrt(((c[:, None, :] - nearest) ** 2).sum(axis=-1))  # (C, cells)
    robust = (np.abs(dist - r) > 1e-6).all(axis=1)
    assert robust.mean() > 0.99
    got, _ = pt.successors(cfg)
    checked = 0
    for j in np.flatnonzero(robust):
        want = {tuple(int(v) for v in idx[q]) for q in np.flatnonzero(dist[j] < r)}
        assert {tuple(x) for x in got[j]} == want, (cfg[j].tolist(), c[j].tolist())
        checked += 1
    assert checked > 2900


def test_tier_profile_accounts_for_every_pattern(reduced) -> None:
    """The build's per-tier profile (PatternTable.tiers): the first tier integrates every
    representative, each later tier exactly those the one before did not keep, and the
    last (tight) tier keeps all it gets."""
    _, ab, _ = reduced
    pt = ab.patterns()
    tiers = pt.tiers
    assert tiers and tiers[0].patterns == pt.integrated
    for a, b in zip(tiers, tiers[1:], strict=False):
        assert b.patterns == a.patterns - a.kept and a.trials >= a.patterns * a.steps
    assert sum(t.kept for t in tiers) == pt.integrated
    assert all(t.integrate_s >= 0 and t.decide_s >= 0 for t in tiers)
    assert all(t.integrate_cpu_s >= 0 for t in tiers)  # summed over the chunks, never nan
