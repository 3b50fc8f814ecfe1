"""What a lost robust game means (issue 25 review, finding 4).  The robust game lets every
member move anywhere in its envelope E_j(l_j), an over-approximation of its moves (the
envelope obligations, docs/synthesis.md "Envelopes"), so a lost game is no proof that the
task is lost under a cooperative plan: the reason says so.  A user who forces
``mode = "robust"`` keeps exit 1 (the initial configuration is outside the winning
domain); AUTO's robust fallback after a budget refused the cooperative (lasso) search --
its own or a dependency's -- is unknown (exit 3), since the refused search could have won."""

from __future__ import annotations

from pathlib import Path

import pytest

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis import run as run_module
from symabs.synthesis.lasso_plan import plan_lasso
from symabs.synthesis.outcomes import LOST_ROBUST
from symabs.synthesis.synthesize import synthesize

EX = Path(__file__).resolve().parent.parent / "examples"


def test_a_forced_robust_game_that_is_lost_is_refuted_with_the_clear_reason():
    spec, _ = load_plan_spec(EX / "synthesis_1d_safe.toml")
    cert = verify(spec, falsify=False)
    # the beacon at 10 pulls agent 1 towards it: [11, 12] lies beyond it (lost)
    raw = {"regions": {"g": {"box": [[11, 12]]}}, "1": {"reach": "g", "mode": "robust"}}
    tasks = parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)
    res = synthesize(cert, tasks)
    a = res.agents["1"]
    assert a.mode == "robust" and a.winning_initial is False
    assert a.status is Status.REFUTED and res.exit_code == 1
    assert LOST_ROBUST in a.reason and "outside the winning domain" in a.reason
    assert "not a proof that the task is lost under a cooperative plan" in LOST_ROBUST


@pytest.fixture(scope="module")
def patrol():
    spec, tasks = load_plan_spec(EX / "synthesis_patrol.toml")
    return tasks, verify(spec, falsify=False)


def test_auto_after_a_refused_lasso_is_unknown_not_refuted(patrol, monkeypatch):
    """examples/synthesis_patrol.toml with the lasso budget lowered to 10 states: agent 1's
    lasso is refused, agent 3 (which follows agent 1) then gets its robust game and loses
    it: unknown, exit 3.  With the lasso plans (the default budget) agent 3 is proved."""
    tasks, cert = patrol
    full = synthesize(cert, tasks)
    assert full.agents["3"].status is Status.PROVED

    def small(*args, **kw):
        return plan_lasso(*args, **{**kw, "budget": 10})

    monkeypatch.setattr(run_module, "plan_lasso", small)
    res = synthesize(cert, tasks, SynthesisMode.AUTO)
    a = res.agents["3"]
    assert a.mode == "robust" and a.winning_initial is False
    assert a.status is Status.UNKNOWN and res.exit_code == 3
    assert "a budget refused its lasso plan (agent 1)" in a.reason
    coop = synthesize(cert, tasks, SynthesisMode.COOPERATIVE)
    assert coop.exit_code == 3
