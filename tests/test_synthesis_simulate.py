"""``symabs simulate`` verdicts (symabs.apps.synthesis_loop; Proposition 3.18
discrete:transitions:result replayed, a simulation: at best passed): leaving the winning
domain is a warning (``outside_winning``), not a violation; a patrol reports its completed
rounds; a run that stops before the steps asked for is unknown (exit 3) and says why; an
obstacle met after a reach goal is a violation."""

from __future__ import annotations

from pathlib import Path

import pytest

from symabs.apps.planner import load_plan_spec
from symabs.apps.synthesis_loop import SimulationResult, simulate
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.controller import load_controllers, save_controllers
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


def _agent(met=True, violations=0, outside=0):
    return {"met": met, "violations": violations, "outside_winning": outside}


@pytest.mark.parametrize(
    "agents, violations, stopped, status, code",
    [
        ({"1": _agent()}, 0, "", Status.PASSED, 0),
        ({"1": _agent(outside=7)}, 0, "", Status.PASSED, 0),  # a warning only
        ({"1": _agent()}, 0, "exogenous agent(s) ['2'] left the workspace", Status.UNKNOWN, 3),
        ({"1": _agent(met=False)}, 0, "", Status.REFUTED, 1),
        ({"1": _agent(violations=1)}, 1, "x", Status.REFUTED, 1),
    ],
)
def test_the_verdict_rule(agents, violations, stopped, status, code):
    res = SimulationResult(agents, [], violations, stopped, steps_asked=40)
    assert res.status is status and res.exit_code == code
    js = res.to_json()
    assert js["steps_asked"] == 40 and js["outside_winning"] == sum(
        a["outside_winning"] for a in agents.values()
    )


@pytest.fixture(scope="module")
def free_neighbour(tmp_path_factory):
    """synthesis_1d_safe.toml with agent 2 controlled (no task): it moves within its Post."""
    text = (EX / "synthesis_1d_safe.toml").read_text().replace("exogenous = { 2 = [0] }", "")
    path = tmp_path_factory.mktemp("free") / "free.toml"
    path.write_text(text)
    spec, tasks = load_plan_spec(path)
    return spec, tasks, verify(spec, falsify=False)


def _replay(tmp_path, spec, cert, raw, mode=SynthesisMode.ROBUST, **kw):
    tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    res = synthesize(cert, tasks, mode, horizon=kw.get("steps"))
    save_controllers(tmp_path, res.header, res.controllers)
    head, ctrls = load_controllers(tmp_path)
    return res, simulate(cert, tasks, head, ctrls, **kw)


def test_outside_the_winning_domain_is_a_warning(tmp_path, free_neighbour):
    spec, _, cert = free_neighbour
    raw = {"regions": {"band": {"box": [[6, 14]]}}, "1": {"safe": "band"}}
    res, sim = _replay(tmp_path, spec, cert, raw, neighbours="random", steps=40, seed=0)
    a = sim.agents["1"]
    assert a["met"]  # the band is kept in this run
    # the initial configuration is outside the winning domain (the free neighbour's
    # envelope may drag agent 1 out of the band): every step is a warning, not a violation
    assert res.agents["1"].winning_initial is False and a["outside_winning"] == 40
    assert a["violations"] == 0 and sim.violations == 0
    assert sim.status is Status.PASSED and sim.exit_code == 0


def test_patrol_reports_its_rounds(tmp_path, free_neighbour):
    spec, _, cert = free_neighbour
    raw = {
        "regions": {"l": {"box": [[6, 10]]}, "r": {"box": [[10, 14]]}},
        "1": {"patrol": ["l", "r"]},
    }
    res, sim = _replay(tmp_path, spec, cert, raw, SynthesisMode.COOPERATIVE, steps=30)
    # the free neighbour follows a lasso (its own dependency is at rest): a lasso plan,
    # proved for every step; the run shows the rounds of its cycle
    assert res.agents["1"].status is Status.PROVED and res.agents["1"].plan["lasso"]
    a = sim.agents["1"]
    assert a["rounds"] == len(a["accepting_steps"]) >= 2
    assert a["met"] and sim.exit_code == 0


@pytest.mark.slow
def test_a_run_cut_short_by_an_exogenous_agent_is_unknown(tmp_path):
    """Section 6: agent 2 (exogenous, velocity (-1, -4)) leaves the workspace before step
    40: the run stops there, says so, and exits 3 (not a silent pass)."""
    from inprocess import cli

    spec = str(EX / "section6_synthesis.toml")
    code, _, err = cli("synthesize", spec, "--out", str(tmp_path), "--no-falsify")
    assert code in (0, 3), err
    code, stdout, err = cli(
        "simulate", spec, "--controller", str(tmp_path), "--steps", "40", "--no-falsify"
    )
    assert code == 3, err
    assert "of 40 steps" in stdout and "left the workspace" in stdout
