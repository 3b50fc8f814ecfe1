"""Root causes first (issue 26 item 3): verify names the obligations refuted by their own check.

A wrong constant (L1 = 1/2 declared for tanh coupling, whose certified L1 is 1: the
(dynamics:bound1) premise) refutes ``bounds.<i>.L1`` by its own check and, through the premises,
every obligation resting on ``bounds``: those are reported refuted with their own status proved.
The CLI prints the root causes (declared and certified value, counterexample) before the table,
then how many obligations they weaken; the table shows the own status beside the reported one.
:func:`root_causes` is checked against an independent oracle (networkx reachability).
"""

from __future__ import annotations

import json

import networkx as nx
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.certify.obligations import Obligation, resolve, root_causes
from symabs.cli import output
from symabs.core.status import Status

WRONG_L1 = """
[system]
dimension = 1
workspace = [[-4, 4]]
[agents]
1 = { neighbors = [2], dynamics = "tanh(x2 - x1)" }
2 = { neighbors = [1], dynamics = "tanh(x1 - x2)" }
[bounds]
M = 1
L1 = "1/2"
L2 = 1
vmax = "1/2"
[design]
m = 1
lambda_low = "1/5"
lambda_high = "9/10"
"""


def _spec(tmp_path):
    p = tmp_path / "wrong_l1.toml"
    p.write_text(WRONG_L1)
    return str(p)


def test_verify_prints_the_root_causes_first(tmp_path, monkeypatch):
    monkeypatch.setattr(output, "terminal_width", lambda: 100)
    code, out, _ = cli("verify", _spec(tmp_path))
    assert code == 1
    lines = out.splitlines()
    head = next(k for k, line in enumerate(lines) if line.startswith("ROOT CAUSES"))
    table = next(k for k, line in enumerate(lines) if line.startswith("status"))
    assert head < table
    causes = lines[head + 1 : table]
    l1 = next(line for line in causes if line.strip().startswith("bounds.1.L1"))
    assert "declared 1/2, certified 1," in l1  # the certified value beside the declared one
    assert "weakens" in l1
    assert not any(line.strip().startswith("agent.1.tube") for line in causes)
    assert any(line.startswith("They weaken ") for line in causes)
    assert lines[table].split()[:3] == ["status", "own", "obligation"]
    tube = next(line for line in lines[table:] if " agent.1.tube " in line)
    assert tube.split()[:2] == ["refuted", "proved"]  # reported refuted, its own check proved
    assert all(len(line) <= 100 for line in lines[table:-1])


def test_root_causes_in_the_json_match_own_statuses(tmp_path):
    code, out, _ = cli("verify", "--json", _spec(tmp_path))
    js = json.loads(out)
    assert code == 1
    own_refuted = [o["id"] for o in js["obligations"] if o["own_status"] == "refuted"]
    assert [r["id"] for r in js["root_causes"]] == own_refuted
    weakened = {w for r in js["root_causes"] for w in r["weakens"]}
    expected = {
        o["id"]
        for o in js["obligations"]
        if o["status"] == "refuted" and o["own_status"] != "refuted"
    }
    assert weakened == expected
    cx = next(o for o in js["obligations"] if o["id"] == "bounds.1.L1")["counterexample"]
    assert (cx["declared"], cx["certified"]) == ("1/2", "1")


def test_wide_keeps_every_cell(tmp_path, monkeypatch):
    monkeypatch.setattr(output, "terminal_width", lambda: 80)
    _, narrow, _ = cli("verify", _spec(tmp_path))
    _, wide, _ = cli("verify", "--wide", _spec(tmp_path))
    table = narrow[narrow.index("\nstatus") :].splitlines()[1:-1]
    assert all(len(line) <= 80 for line in table)
    assert any(line.rstrip().endswith("...") for line in table)  # the cut is marked
    assert "|f_i(x_i, x_j) - f_i(x_i, y_j)| <= L1 |x_j - y_j|" in wide
    assert "counterexample for bounds.1.L1" in wide


def test_no_root_causes_when_nothing_is_refuted():
    a = Obligation(id="a", label="lab", claim="claim", verdict=Status.PROVED, method="exact")
    b = Obligation(
        id="b", label="lab", claim="c", verdict=Status.UNKNOWN, method="exact", premises=("a",)
    )
    assert root_causes(resolve([a, b])) == {}


_VERDICTS = st.sampled_from([Status.REFUTED, Status.UNKNOWN, Status.PASSED, Status.PROVED])


@settings(max_examples=80, deadline=None)
@given(
    verdicts=st.lists(_VERDICTS, min_size=1, max_size=12),
    edges=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11)), max_size=30),
)
def test_root_causes_agree_with_reachability(verdicts, edges):
    n = len(verdicts)
    prem = {k: sorted({b for a, b in edges if a == k and b < k and b < n}) for k in range(n)}
    obls = [
        Obligation(
            id=f"o{k}",
            label="lab",
            claim="c",
            verdict=v,
            method="exact",
            premises=tuple(f"o{p}" for p in prem[k]),
        )
        for k, v in enumerate(verdicts)
    ]
    got = root_causes(resolve(obls))
    g = nx.DiGraph([(f"o{k}", f"o{p}") for k in prem for p in prem[k]])
    g.add_nodes_from(o.id for o in obls)
    want = {}
    for r in (o for o in obls if o.verdict is Status.REFUTED):
        want[r.id] = tuple(
            o.id
            for o in obls
            if o.status is Status.REFUTED
            and o.verdict is not Status.REFUTED
            and r.id in nx.descendants(g, o.id)
        )
    assert got == want
