"""Assume-guarantee contracts of the robust games (symabs.synthesis.contracts,
docs/synthesis.md "Contracts"): the ``contract`` field, the restricted game, the round's
obligations, the proof that no contract exists for the 20-agent formation, and an
independent oracle: on small 1-D networks with two controlled agents and a distance
predicate, the joint game is brute-forced (the explicit product of both agents' choices
under the composed controllers) and must be won whenever the contract synthesis says both
agents win (the induction of ``synthesis.contracts``, discrete:transitions:result)."""

from __future__ import annotations

import json
import tempfile
from fractions import Fraction as F
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.apps.planner import load_plan_spec
from symabs.certify.verify import verify
from symabs.core.errors import SpecError
from symabs.core.status import Status
from symabs.spec.contract import ContractKind
from symabs.spec.tasks import parse_tasks
from symabs.synthesis.contracts import dilate
from symabs.synthesis.controller import allowed_successors
from symabs.synthesis.problem import robust_game
from symabs.synthesis.synthesize import synthesize

ROOT = Path(__file__).resolve().parent
SPEC = ROOT / "specs" / "synthesis_contracts_1d.toml"
EX = ROOT.parent / "examples"
WS = ((F(0), F(20)),)


# -- the field ------------------------------------------------------------------------------------
def test_contract_field_forms_and_round_trip():
    raw = {
        "regions": {"band": {"box": [[2, 8]]}},
        "1": {"safe": "band", "contract": "band"},
        "2": {"safe": "band", "contract": {"corridor": 2}},
        "3": {"safe": "band", "contract": False},
        "4": {"safe": "band"},
    }
    t = parse_tasks(raw, ["1", "2", "3", "4"], 1, WS)
    kinds = {a: (x.contract.kind if x.contract else None) for a, x in t.agents.items()}
    assert kinds == {
        "1": ContractKind.REGION,
        "2": ContractKind.CORRIDOR,
        "3": ContractKind.NONE,
        "4": None,
    }
    assert t.agents["2"].contract.corridor == 2
    again = parse_tasks({a: x.to_json() for a, x in t.agents.items()}, list(t.agents), 1, WS)
    assert {a: x.contract for a, x in again.agents.items()}["2"] == t.agents["2"].contract
    assert again.agents["1"].contract.region.box == ((F(2), F(8)),)


@pytest.mark.parametrize(
    "value, field",
    [
        (True, "tasks.1.contract"),
        ({"corridor": -1}, "tasks.1.contract.corridor"),
        ({"corridor": 1.5}, "tasks.1.contract.corridor"),
        ({"corridor": True}, "tasks.1.contract.corridor"),
        ({"corridor": 10**6}, "tasks.1.contract.corridor"),
        ({"corridor": 1, "width": 2}, "tasks.1.contract"),
        ("nowhere", "tasks.1.contract"),
        ({"box": [[3, 1]]}, "tasks.1.contract.box[0]"),
    ],
)
def test_contract_field_bad_input_names_the_field(value, field):
    raw = {"regions": {"band": {"box": [[2, 8]]}}, "1": {"safe": "band", "contract": value}}
    with pytest.raises(SpecError) as exc:
        parse_tasks(raw, ["1"], 1, WS)
    assert exc.value.field == field


def test_dilate_is_the_chebyshev_ball():
    m = dilate([[1, 1]], 1, (4, 4)).reshape(4, 4)
    want = np.array([[max(abs(a - 1), abs(b - 1)) <= 1 for b in range(4)] for a in range(4)])
    assert (m == want).all()


# -- the 1-D example --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def example():
    spec, tasks = load_plan_spec(SPEC)
    return spec, tasks, verify(spec, falsify=False)


def test_plain_games_are_lost_and_contracts_win_them(example):
    spec, tasks, cert = example
    plain = _without_contracts(tasks)
    res0 = synthesize(cert, plain)
    assert res0.exit_code == 1
    assert all(a.winning_initial is False for a in res0.agents.values())
    res = synthesize(cert, tasks)
    assert res.exit_code == 0 and res.status is Status.PROVED
    for i in ("1", "2"):
        a = res.agents[i]
        assert a.winning_initial is True
        assert {"synthesis.contracts", f"synthesis.contract.{i}"} <= set(a.rests_on)
        assert a.contract["round"].startswith("derived corridor")
        assert a.contract["contract_exists"] is True
    ind = res.obligation("synthesis.contracts")
    assert ind.status is Status.PROVED and "synthesis.contract.1" in ind.premises
    assert "agent.2.control" in ind.premises


def test_a_contract_given_in_the_spec_is_applied(example, tmp_path):
    """contract = REGION: the region's cells inside, guaranteed by the own game and assumed
    by the other's; a region missing the initial cell leaves the induction refuted."""
    text = SPEC.read_text()
    good = text.replace(
        'mode = "robust"\n\n[tasks.2]', 'mode = "robust"\ncontract = "left"\n\n[tasks.2]'
    )
    good = good.replace(
        'keep = ["distance(2, 1) >= 1"]\nmode = "robust"',
        'keep = ["distance(2, 1) >= 1"]\nmode = "robust"\ncontract = "right"',
    )
    p = tmp_path / "given.toml"
    p.write_text(good)
    spec, tasks = load_plan_spec(p)
    res = synthesize(verify(spec, falsify=False), tasks)
    assert res.exit_code == 0
    a = res.agents["1"]
    assert a.contract["round"] == "spec" and a.contract["region"]["source"].startswith("spec")
    h = res.controllers["1"].header["contracts"]
    D = verify(spec, falsify=False).design
    right = tasks.regions["right"].mask(D.grid, "inside")
    assert sorted(h["2"]) == np.flatnonzero(right).tolist()
    bad = good.replace("right = { box = [[12, 18]] }", "right = { box = [[16, 18]] }")
    p.write_text(bad)
    spec, tasks = load_plan_spec(p)
    res = synthesize(verify(spec, falsify=False), tasks)
    ind = res.obligation("synthesis.contracts")
    assert ind.status is Status.REFUTED and "2" in ind.detail
    assert res.exit_code == 1


def test_cli_writes_the_contract_round(tmp_path):
    code, stdout, err = cli(
        "synthesize", str(SPEC), "--out", str(tmp_path), "--no-falsify", "--no-plot", "--json"
    )
    assert code == 0, err
    js = json.loads((tmp_path / "synthesis.json").read_text())
    assert js["agents"]["1"]["contract"]["region"]["source"].startswith("derived")
    ids = {o["id"] for o in js["obligations"]}
    assert {"synthesis.contracts", "synthesis.contract.1", "synthesis.contract.2"} <= ids
    code, stdout, err = cli(
        "simulate", str(SPEC), "--controller", str(tmp_path), "--neighbours", "random"
    )
    assert code == 0, stdout + err


def _without_contracts(tasks):
    import dataclasses

    from symabs.spec.contract import Contract

    none = Contract(ContractKind.NONE, "test")
    agents = {a: dataclasses.replace(t, contract=none) for a, t in tasks.agents.items()}
    return dataclasses.replace(tasks, agents=agents)


# -- the formation: no contract exists -------------------------------------------------------------
@pytest.mark.slow
def test_formation20_no_contract_exists(tmp_path):
    """Every agent of the ring loses even with its predecessor held at its initial cell
    (a move of every contract game), so no contract wins it: exit 1, said per agent."""
    code, stdout, err = cli(
        "synthesize",
        str(EX / "formation20_synthesis.toml"),
        "--out",
        str(tmp_path),
        "--no-falsify",
        "--no-plot",
        "--no-simulate",
        "--json",
    )
    assert code == 1, err
    js = json.loads((tmp_path / "synthesis.json").read_text())
    for a in js["agents"].values():
        assert a["status"] == "refuted" and a["contract"]["contract_exists"] is False
        assert "no contract can win it" in a["reason"]
    # independently: with the predecessor held at its initial cell, every cell agent i can
    # reach by its own successors (any choice) misses its goal ball (every corner of the
    # cell within the radius, exact), so reach-and-stay is impossible whatever i does
    from symabs.synthesis.problem import initial_cells

    spec, tasks = load_plan_spec(EX / "formation20_synthesis.toml")
    D = verify(spec, falsify=False).design
    g, init = D.grid, initial_cells(D)
    for i, t in tasks.agents.items():
        game = robust_game(D, tasks, i)
        j = game.order[1]
        N = g.n_cells
        s0 = int(g.ravel(np.asarray(init[i]))) * N + int(g.ravel(np.asarray(init[j])))
        seen, todo = {s0}, [s0]
        while todo:
            for nxt in game.successors[todo.pop()]:
                if nxt < game.n_states and int(nxt) not in seen:
                    seen.add(int(nxt))
                    todo.append(int(nxt))
        ball = t.objective.targets[0]
        cells = {s // N for s in seen}
        assert len(cells) < 10, (i, len(cells))
        for c in cells:
            k = g.unravel(np.array([c]))[0]
            corners = [
                [g.lo[d] + (k[d] + e[d]) * g.h[d] for d in range(2)]
                for e in ((0, 0), (0, 1), (1, 0), (1, 1))
            ]
            inside = all(
                sum((x - y) ** 2 for x, y in zip(p, ball.center, strict=True)) <= ball.radius**2
                for p in corners
            )
            assert not inside, (i, k.tolist())


# -- the oracle: the joint game brute-forced ---------------------------------------------------------
SPEC_TEMPLATE = """
[system]
dimension = 1
workspace = [[0, {W}]]
[agents]
1 = {{ neighbors = [2], dynamics = "{s1}tanh(x2 - x1) / {c1}" }}
2 = {{ neighbors = [1], dynamics = "{s2}tanh(x1 - x2) / {c2}" }}
[bounds]
M = 1
L1 = 1
L2 = 1
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
[scenario]
initial = {{ 1 = [{x1}], 2 = [{x2}] }}
horizon = 2
[tasks.regions]
a = {{ box = [[{a0}, {a1}]] }}
b = {{ box = [[{b0}, {b1}]] }}
ta = {{ box = [[{a0}, {ta1}]] }}
tb = {{ box = [[{tb0}, {b1}]] }}
[tasks.1]
{k1} = "{r1}"
keep = ["distance(1, 2) >= {d}"]
mode = "robust"
[tasks.2]
{k2} = "{r2}"
keep = ["distance(2, 1) >= {d}"]
mode = "robust"
"""


@st.composite
def instances(draw):
    W = draw(st.integers(8, 14))
    a0 = draw(st.integers(0, W // 2 - 3))
    a1 = draw(st.integers(a0 + 2, W // 2))
    b0 = draw(st.integers(a1 - 1, W - 3))
    b1 = draw(st.integers(b0 + 2, W))
    x1 = F(a0 + a1, 2) + draw(st.sampled_from([F(0), F(1, 3), F(-1, 3)]))
    x2 = F(b0 + b1, 2) + draw(st.sampled_from([F(0), F(1, 3), F(-1, 3)]))
    return dict(
        W=W,
        a0=a0,
        a1=a1,
        b0=b0,
        b1=b1,
        x1=f'"{x1}"',
        x2=f'"{x2}"',
        s1=draw(st.sampled_from(["", "-"])),
        s2=draw(st.sampled_from(["", "-"])),
        c1=draw(st.sampled_from([10, 20, 40])),
        c2=draw(st.sampled_from([10, 20, 40])),
        d=draw(st.sampled_from(["1/2", "1", "2"])),
        k1=(k1 := draw(st.sampled_from(["safe", "reach_and_stay", "reach"]))),
        k2=(k2 := draw(st.sampled_from(["safe", "reach_and_stay", "reach"]))),
        r1="ta" if k1 == "reach" else "a",
        r2="tb" if k2 == "reach" else "b",
        ta1=a0 + 1,
        tb0=b1 - 1,
    )


def _inside(grid, k, band):
    """Cell k lies inside [lo, hi] (independent of Region.mask)."""
    lo = grid.lo[0] + k * grid.h[0]
    return band[0] <= lo and lo + grid.h[0] <= band[1]


def _apart(grid, k1, k2, d):
    """The closed cells are at least d apart (box to box), written here independently."""
    return max(abs(k1 - k2) - 1, 0) * grid.h[0] >= d


def joint_game_won(D, tasks, res, params) -> tuple[bool, str]:
    """The closed loop of both controllers, every choice each allows, explored to its fixed
    point: every reachable joint state keeps the distance and each agent's task (safe: its
    cell inside its band at every step; reach and stay: no cycle through a cell outside;
    reach: no cycle of states not yet inside, a flag per agent kept in the joint state)."""
    grid = D.grid
    games, ctrls = {}, {}
    for i in ("1", "2"):
        c = res.controllers[i]
        regions = {
            a: np.isin(np.arange(grid.n_cells), cells) for a, cells in c.header["contracts"].items()
        }
        games[i] = robust_game(D, tasks, i, regions=regions)
        ctrls[i] = c
    kind = {"1": params["k1"], "2": params["k2"]}
    band = {  # the task's region: a reach target is the outer end of the agent's band
        "1": (params["a0"], params["a1"] if kind["1"] != "reach" else params["ta1"]),
        "2": (params["b0"] if kind["2"] != "reach" else params["tb0"], params["b1"]),
    }
    d = F(params["d"])
    N = grid.n_cells
    x0 = {a: int(grid.ravel(np.asarray(res.header_init[a]))) for a in ("1", "2")}
    aut1, aut2 = games["1"].automaton, games["2"].automaton
    f0 = tuple(_inside(grid, x0[a], band[a]) for a in ("1", "2"))
    start = (x0["1"], x0["2"], aut1.initial, aut2.initial, *f0)
    seen, todo, edges = {start}, [start], []
    while todo:
        s = todo.pop()
        l1, l2, q1, q2, f1, f2 = s
        if not _apart(grid, l1, l2, d):
            return False, f"distance broken at {s}"
        for i, li in (("1", l1), ("2", l2)):
            if kind[i] == "safe" and not _inside(grid, li, band[i]):
                return False, f"agent {i} outside its band at {s}"
        nxt, post_q = {}, {}
        for i, own, other, q in (("1", l1, l2, q1), ("2", l2, l1, q2)):
            g, c = games[i], ctrls[i]
            st_ = own * N + other
            r = int(c.rank[q, st_])
            if r < 0:
                return False, f"agent {i} outside its winning domain at {s}"
            aut = g.automaton
            p = int(aut.delta[q, int(g.labels[st_])])
            ok = allowed_successors(aut.acceptance, c.rank, p, r, g.moves(st_), p in aut.accepting)
            if not ok:
                return False, f"agent {i}'s controller allows nothing at {s}"
            nxt[i] = sorted({t // N for t, _ in ok})
            post_q[i] = p
        for a in nxt["1"]:
            for b in nxt["2"]:
                f = (f1 or _inside(grid, a, band["1"]), f2 or _inside(grid, b, band["2"]))
                t = (a, b, post_q["1"], post_q["2"], *f)
                edges.append((s, t))
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
    G = nx.DiGraph(edges)
    G.add_nodes_from(seen)
    for comp in nx.strongly_connected_components(G):
        cyc = len(comp) > 1 or any(G.has_edge(v, v) for v in comp)
        if not cyc:
            continue
        for i, pos in (("1", 0), ("2", 1)):
            if kind[i] == "reach_and_stay" and any(
                not _inside(grid, v[pos], band[i]) for v in comp
            ):
                return False, f"agent {i} cycles outside its band"
            if kind[i] == "reach" and any(not v[4 + pos] for v in comp):
                return False, f"agent {i} cycles without reaching its band"
    return True, f"{len(seen)} joint states"


def _solve_instance(params):
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "i.toml"
        p.write_text(SPEC_TEMPLATE.format(**params))
        spec, tasks = load_plan_spec(p)
        cert = verify(spec, falsify=False)
        res = synthesize(cert, tasks)
        from symabs.synthesis.problem import initial_cells

        res.header_init = initial_cells(cert.design)
        return cert.design, tasks, res


def test_oracle_on_the_example(example):
    spec, tasks, cert = example
    res = synthesize(cert, tasks)
    from symabs.synthesis.problem import initial_cells

    res.header_init = initial_cells(cert.design)
    params = dict(a0=2, a1=8, b0=12, b1=18, d="1", k1="safe", k2="safe")
    won, why = joint_game_won(cert.design, tasks, res, params)
    assert res.exit_code == 0 and won, why


@pytest.mark.slow
@settings(max_examples=14, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_oracle_joint_game_is_won_when_both_contract_games_are(params):
    """Random bands, starts, couplings, distances and tasks (safe, reach and stay, reach): when
    synthesis says both agents win (with the contracts it derived, or without any), the
    brute-forced joint game is won by the composed controllers.  (Dropping the guarantee
    "always in R_i" from the games makes this fail: the other agent then leaves the region
    its neighbour assumed.)"""
    D, tasks, res = _solve_instance(params)
    if not all(x.winning_initial is True for x in res.agents.values()):
        return
    for i in ("1", "2"):
        res.controllers[i].header.setdefault("contracts", {})  # won without a contract
    won, why = joint_game_won(D, tasks, res, params)
    assert won, why


def test_scs_game_export_keeps_the_spec_contracts(tmp_path):
    """table --format scs-game applies contract = REGION of the spec (the members' moves
    restricted, the own cell kept): the exported game is the one synthesize solves in its
    'spec' round, and says that it rests on synthesis.contracts."""
    from symabs.apps.scots import read_scots_transitions

    text = SPEC.read_text().replace('safe = "left"', 'reach = "left"\ncontract = "left"')
    text = text.replace('safe = "right"', 'safe = "right"\ncontract = "right"')
    p = tmp_path / "c.toml"
    p.write_text(text)
    out = tmp_path / "g"
    code, _, err = cli(
        "table", str(p), "--agent", "1", "--export", str(out), "--format", "scs-game"
    )
    assert code == 0, err
    meta = json.loads((out / "game.json").read_text())
    assert set(meta["contracts"]) == {"1", "2"} and "synthesis.contracts" in meta["rests_on"]
    tf = read_scots_transitions(out / "tf.scs")
    spec, tasks = load_plan_spec(p)
    D = verify(spec, falsify=False).design
    right = np.flatnonzero(tasks.regions["right"].mask(D.grid, "inside"))
    N = D.grid.n_cells
    S = N * N
    for k in range(tf.no_states - 1):  # every post's member cell lies in R_2
        for j in range(tf.no_inputs):
            if len(tf.pre(k, j)):
                assert (k % S) % N in set(right.tolist())
