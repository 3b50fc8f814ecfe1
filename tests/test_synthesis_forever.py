"""Tasks that must hold forever (safe, reach_and_stay, patrol, the legacy goal, safety
``ltl``) are never proved by a finite plan.  With the beacon at rest (its cells a lasso of
period 1) AUTO plans them as lassos on the finite product (no horizon; exact and exhaustive,
docs/synthesis.md "Modes"); with a moving beacon (not periodic) AUTO solves their robust game
and a cooperative plan of one is at most unknown ("held within the horizon K only"), exit 3,
naming the beacon's motion (Definition 3.15 individual:ts).  The drifting agent of the 1-D
example keeps the band [6, 14] within a short horizon but leaves it later: the lasso search
and the robust game both prove it lost (its Post moves it right at every step, exact), and
an independent check here (every successor lies right of its cell) confirms it."""

from __future__ import annotations

from pathlib import Path

import pytest

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.engine.transys import AgentAbstraction
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def drift(tmp_path_factory):
    """The drifting agent of synthesis_1d_unreachable.toml on the workspace [0, 40]."""
    text = (EX / "synthesis_1d_unreachable.toml").read_text()
    text = text.replace("workspace = [[0, 20]]", "workspace = [[0, 40]]")
    path = tmp_path_factory.mktemp("drift") / "drift.toml"
    path.write_text(text)
    spec, _ = load_plan_spec(path)
    return spec, verify(spec, falsify=False)


@pytest.fixture(scope="module")
def moving(tmp_path_factory):
    """The same with the beacon moving right at 1/10 (its cells are not periodic)."""
    text = (EX / "synthesis_1d_unreachable.toml").read_text()
    text = text.replace("workspace = [[0, 20]]", "workspace = [[0, 40]]")
    text = text.replace("exogenous = { 2 = [0] }", 'exogenous = { 2 = ["1/10"] }')
    path = tmp_path_factory.mktemp("moving") / "moving.toml"
    path.write_text(text)
    spec, _ = load_plan_spec(path)
    return spec, verify(spec, falsify=False)


def _tasks(spec, raw):
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


BAND = {"band": {"box": [[6, 14]]}, "far": {"box": [[30, 40]]}, "ahead": {"box": [[12, 13]]}}
FOREVER = [
    {"safe": "band"},
    {"reach_and_stay": "band"},
    {"goal": "band"},
    {"patrol": ["band", "far"]},
]


def test_the_band_is_left_on_ts1(drift):
    """Independent: from cell c, every successor on TS_1 lies right of c (the drift beats
    the control radius), so after enough steps every run leaves the band."""
    spec, cert = drift
    ab = AgentAbstraction(cert.design, "1")
    g = cert.design.grid
    beacon = int(g.cell_of([15])[0])
    for c in range(g.n_cells - 1):
        succ = [s[0] for s in ab.post([[c], [beacon]]).successors]
        assert succ and min(succ) > c


@pytest.mark.parametrize("raw", FOREVER)
def test_auto_plans_forever_tasks_as_lassos_and_agrees_with_the_game(drift, raw):
    """The beacon at rest: a lasso plan (no horizon), proved lost on the exhausted product;
    the robust game says the same (the far region is reached, the band never again)."""
    spec, cert = drift
    tasks = _tasks(spec, {"regions": BAND, "1": raw})
    res = synthesize(cert, tasks)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "lasso" in a.why, a.why
    assert a.status is Status.REFUTED and res.exit_code == 1
    assert "exhaustive" in a.reason and a.plan["product_states"] > 0
    game = synthesize(cert, tasks, SynthesisMode.ROBUST).agents["1"]
    assert game.status is Status.REFUTED


@pytest.mark.parametrize("raw", FOREVER)
def test_a_bounded_plan_of_a_forever_task_is_unknown(moving, raw):
    """The beacon moves (not periodic): no lasso, so a cooperative plan within the horizon
    (at most unknown) and AUTO's robust game, both naming the beacon's motion."""
    spec, cert = moving
    tasks = _tasks(spec, {"regions": BAND, "1": raw})
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, horizon=2)
    a = res.agents["1"]
    assert a.mode == "cooperative"
    assert a.status is not Status.PROVED and res.exit_code in (1, 3)
    if a.plan["status"] == "found":
        assert a.status is Status.UNKNOWN and res.exit_code == 3
        assert "within the horizon" in a.reason and "2 steps" in a.reason
    assert "exogenous agent 2: its prescribed motion (1/10) is not periodic" in a.reason
    auto = synthesize(cert, tasks).agents["1"]
    assert auto.mode == "robust" and "forever" in auto.why and "(1/10)" in auto.why


def test_safety_ltl_is_a_forever_task(drift, moving):
    spec, cert = moving
    tasks = _tasks(spec, {"regions": BAND, "1": {"ltl": "G band"}})
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, horizon=2)
    assert res.agents["1"].acceptance == "safe"
    assert res.agents["1"].status is Status.UNKNOWN and res.exit_code == 3
    res = synthesize(cert, tasks)  # AUTO: the robust game proves it lost
    assert res.agents["1"].mode == "robust" and res.agents["1"].status is Status.REFUTED
    spec, cert = drift  # the beacon at rest: the lasso search proves it lost
    tasks = _tasks(spec, {"regions": BAND, "1": {"ltl": "G band"}})
    res = synthesize(cert, tasks, SynthesisMode.COOPERATIVE, horizon=2)
    assert res.agents["1"].status is Status.REFUTED and res.agents["1"].plan["lasso"] is None


def test_reach_stays_cooperative_and_proved(drift):
    spec, cert = drift
    res = synthesize(cert, _tasks(spec, {"regions": BAND, "1": {"reach": "ahead"}}), horizon=30)
    a = res.agents["1"]
    assert a.mode == "cooperative" and a.status is Status.PROVED and res.exit_code == 0
