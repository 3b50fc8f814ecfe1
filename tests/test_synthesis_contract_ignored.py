"""A ``contract`` that no robust game applies (issue 25 item 3; docs/synthesis.md
"Contracts"): an agent solved otherwise (here a joint cooperative plan of the dependency
cycle {1, 2}, symabs.synthesis.joint) says "contract ignored: cooperative mode" in its
synthesis.json entry, and forcing cooperative mode on an agent with a contract is bad input
naming ``tasks.ID.contract`` (CLI exit 2, nothing written); a robust agent's contract is
still applied (no "ignored")."""

from __future__ import annotations

import json

import pytest

from symabs.certify.verify import verify
from symabs.core.errors import SpecError
from symabs.spec.parse import parse_spec
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis.contracts import ignored_note
from symabs.synthesis.synthesize import synthesize
from tests.inprocess import cli
from tests.test_synthesis_joint import SPEC

TASKS = """
[tasks]
[tasks.regions]
g = { box = [[9, 10]] }
[tasks.1]
reach = "g"
contract = { corridor = 1 }
"""


@pytest.fixture(scope="module")
def pair():
    spec = parse_spec(SPEC, "pair.toml")
    return spec, verify(spec, falsify=False)


def _tasks(spec, extra=None):
    raw = {"regions": {"g": {"box": [[9, 10]]}}, "1": {"reach": "g", "contract": {"corridor": 1}}}
    raw["1"].update(extra or {})
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


def test_a_contract_on_a_joint_plan_is_reported_ignored(pair):
    spec, cert = pair
    res = synthesize(cert, _tasks(spec), horizon=8)
    a = res.agents["1"]
    assert a.mode == "cooperative" and "cycle" in a.why
    assert a.contract is not None
    assert a.contract["ignored"] == "contract ignored: cooperative mode"
    assert a.contract["given"] == {"corridor": 1} and a.contract["round"] is None
    assert res.to_json()["agents"]["1"]["contract"]["ignored"].startswith("contract ignored")


def test_a_robust_agent_keeps_its_contract(pair):
    spec, cert = pair
    res = synthesize(cert, _tasks(spec, {"mode": "robust"}), horizon=8)
    a = res.agents["1"]
    assert a.mode == "robust"
    assert a.contract is not None and "ignored" not in a.contract
    assert a.contract["rounds_tried"]  # the spec's round was solved


@pytest.mark.parametrize("how", ["library", "task"])
def test_forcing_cooperative_with_a_contract_is_bad_input(pair, how):
    spec, cert = pair
    if how == "library":
        tasks, mode = _tasks(spec), SynthesisMode.COOPERATIVE
    else:
        tasks, mode = _tasks(spec, {"mode": "cooperative"}), SynthesisMode.AUTO
    with pytest.raises(SpecError) as exc:
        synthesize(cert, tasks, mode, horizon=8)
    assert exc.value.field == "tasks.1.contract"
    assert exc.value.value == {"corridor": 1} and "cooperative" in exc.value.problem


def test_the_cli_exits_2_and_writes_nothing(tmp_path):
    path = tmp_path / "pair.toml"
    path.write_text(SPEC + TASKS)
    out = tmp_path / "out"
    code, _, err = cli("synthesize", str(path), "--out", str(out), "--mode", "cooperative")
    assert code == 2 and "tasks.1.contract" in err
    assert not out.exists() or not any(out.iterdir())
    code, _, _ = cli("synthesize", str(path), "--out", str(out), "--figures", "none")
    assert code in (0, 1)
    js = json.loads((out / "synthesis.json").read_text())
    assert js["agents"]["1"]["contract"]["ignored"] == "contract ignored: cooperative mode"


def test_the_note_names_the_mode():
    assert ignored_note("cooperative", True) == "contract ignored: cooperative mode"
    assert ignored_note("robust", False).endswith("its game was not solved")


def test_the_summary_line_says_a_contract_was_ignored():
    """The CLI's summary line names an ignored contract (symabs.cli.synthesis)."""
    from symabs.cli.synthesis import _contract_note

    assert _contract_note({"ignored": "contract ignored: cooperative mode"}) == (
        " [contract ignored: cooperative mode]"
    )
    assert _contract_note(None) == ""
