"""Verify by class equals verify per agent, obligation by obligation (issue 24 item 1).

The class key of :mod:`symabs.model.agent_classes` (lemma:zero:deviation, |N_i|, f_i up to
renaming) decides the exact obligations; the reference IVP of Definition 3.4 up to renaming
(:func:`symabs.model.agent_classes.reference_signature`) decides the falsifier and the
workspace check (remark:post:nonempty), which run on every reference class
(:mod:`symabs.certify.by_class`).  The oracle is the per-agent verify of the same spec, and
for ``[network]`` specs the per-agent verify of an explicit expansion written here (the
template expanded by string formatting, independent of :mod:`symabs.spec.templates`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.certify.verify import verify
from symabs.core.status import Status
from symabs.model.agent_classes import reference_signature
from symabs.spec.parse import load_spec, parse_spec

SPECS = Path(__file__).resolve().parent / "specs" / "by_class"

_BASE = """\
[system]
dimension = 1
workspace = [[0, "0.63"]]
{body}
[bounds]
M = 100
L1 = 1
L2 = 1
vmax = 1
[design]
m = 2
lambda_low = "2/5"
lambda_high = "9/10"
zeta = "theorem"
cbar = "1/2"
dt = "3/13"
dmax = "0.106"
"""

#: (template, explicit expansion of one agent i with neighbours js): the oracle's own text
TEMPLATES = {
    "sum": (
        "sum_j(sat(x_i - x_j, 100))",
        lambda i, js: " + ".join(f"sat(x{i} - x{j}, 100)" for j in js) or "0",
    ),
    "mean": (
        "mean_j(sat(x_j - x_i, 1))",
        lambda i, js: (
            (f"({' + '.join(f'sat(x{j} - x{i}, 1)' for j in js)})/{len(js)}") if js else "0"
        ),
    ),
}


def _statuses(cert) -> dict[str, Status]:
    return {o.id: o.status for o in cert.obligations}


def _agree(per_agent, by_class) -> None:
    """Every per-agent obligation id has the same status by class (through the obligation
    that decides it there), and the exit codes are equal."""
    assert by_class.by_class and not per_agent.by_class
    for oid, s in _statuses(per_agent).items():
        assert by_class.obligation(oid).status is s, (oid, s, by_class.obligation(oid).id)
    assert per_agent.exit_code == by_class.exit_code


def _run(spec, **kw):
    return verify(spec, samples=4, steps=4, time_budget=None, **kw)


# -- the reproducers of issue 24 with their expected answers ------------------------------
def test_same_class_neighbour_dynamics() -> None:
    """A and B share the class key, not the reference IVP: B's neighbour is repelled, and
    6 of B's 216 configurations block (the oracle: the per-agent verify)."""
    spec = load_spec(SPECS / "same_class_neighbour_dyn.toml")
    bc, pa = _run(spec, by_class=True), _run(spec, by_class=False)
    assert bc.classes.class_of("A") == bc.classes.class_of("B")
    assert bc.obligation("agent.B.workspace").status is Status.REFUTED
    assert bc.obligation("agent.A.workspace").status is Status.PROVED
    assert int(bc.exit_code) == 1
    _agree(pa, bc)


def test_repulsion20_network_refutes_agents_2_7_12_17() -> None:
    net = load_spec(SPECS / "repulsion20_network.toml")
    explicit = load_spec(SPECS / "repulsion20_explicit.toml")
    bc = _run(net)
    pa = _run(explicit, by_class=False)
    refuted = {o.id for o in pa.obligations if o.status is Status.REFUTED}
    assert refuted == {f"agent.{i}.workspace" for i in (2, 7, 12, 17)}
    for i in range(1, 21):
        oid = f"agent.{i}.workspace"
        assert bc.obligation(oid).status is _statuses(pa)[oid], oid
    assert int(bc.exit_code) == int(pa.exit_code) == 1


@pytest.mark.slow
def test_drift_small_class_is_checked() -> None:
    """Agent 19 (f = [3, 0], a class of its own) is refuted by class too (456 blocking
    configurations of the issue's per-agent run)."""
    spec = load_spec(SPECS / "drift_small_class.toml")
    bc = verify(spec, by_class=True, falsify=False, time_budget=None)
    o = bc.obligation("agent.19.workspace")
    assert o.status is Status.REFUTED and o.counterexample["configuration"][0][0] >= 1
    assert int(bc.exit_code) == 1
    assert not any(o.id == "network.sample" for o in bc.obligations)
    # every reference class got its workspace obligation, none sampled away
    assert {o.agent for o in bc.obligations if o.id.endswith(".workspace")} == set(
        bc.reference.reps
    )


def test_cli_by_class_and_per_agent_exit_codes() -> None:
    path = str(SPECS / "same_class_neighbour_dyn.toml")
    flags = ("--json", "--samples", "4", "--steps", "4", "--time-budget", "0")
    assert cli("verify", path, "--by-class", *flags)[0] == 1
    assert cli("verify", path, "--per-agent", *flags)[0] == 1


def test_reference_signature_separates_the_neighbours_dynamics() -> None:
    spec = load_spec(SPECS / "same_class_neighbour_dyn.toml")
    assert reference_signature(spec, "A", 2)[0] != reference_signature(spec, "B", 2)[0]
    net = load_spec(SPECS / "repulsion20_network.toml")
    assert reference_signature(net, "2", 2)[0] == reference_signature(net, "7", 2)[0]
    assert reference_signature(net, "1", 2)[0] != reference_signature(net, "2", 2)[0]


# -- the differential test ----------------------------------------------------------------
@st.composite
def networks(draw):
    """Small random networks: 2..6 agents, 0..2 neighbours each, one template per network
    (sum, mean) or per agent in the explicit spec (mixed), some agents static."""
    n = draw(st.integers(2, 6))
    rows = []
    for k in range(n):
        others = [j for j in range(n) if j != k]
        rows.append(sorted(draw(st.lists(st.sampled_from(others), max_size=2, unique=True))))
    kind = draw(st.sampled_from(["sum", "mean", "mixed"]))
    kinds = [
        draw(st.sampled_from(["sum", "mean", "static"])) if kind == "mixed" else kind
        for _ in range(n)
    ]
    return rows, kind, kinds


def _explicit(rows, kinds) -> str:
    lines = ["[agents]"]
    for k, (js, kind) in enumerate(zip(rows, kinds, strict=True)):
        ids = [str(j + 1) for j in js]
        nb = ", ".join(f'"{j}"' for j in ids)
        if kind == "static" or not js:
            text = "0"
        else:
            text = TEMPLATES[kind][1](str(k + 1), ids)
        lines.append(f'"{k + 1}" = {{ neighbors = [{nb}], dynamics = "{text}" }}')
    return _BASE.format(body="\n".join(lines))


def _network(rows, kind, tmp_path: Path):
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    indices = np.array([j for r in rows for j in r], dtype=np.int64)
    body = (
        f'[network]\nagents = {len(rows)}\nneighbors = "net.npz"\n'
        f'dynamics = "{TEMPLATES[kind][0]}"\n'
    )
    return parse_spec(_BASE.format(body=body), network_arrays=(indptr, indices))


@pytest.mark.slow
@settings(max_examples=12, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(networks())
def test_by_class_equals_per_agent(tmp_path_factory, net) -> None:
    rows, kind, kinds = net
    explicit = parse_spec(_explicit(rows, kinds))
    per_agent = _run(explicit, by_class=False)
    _agree(per_agent, _run(explicit, by_class=True))
    if kind != "mixed":  # the [network] spec against its explicit expansion, per agent
        by_net = _run(_network(rows, kind, tmp_path_factory.mktemp("n")))
        for oid, s in _statuses(per_agent).items():
            if oid.startswith(("agent.", "bounds")) or oid in _statuses(by_net):
                assert by_net.obligation(oid).status is s, oid
        assert by_net.exit_code == per_agent.exit_code
