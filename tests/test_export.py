"""Exports of TS_i (symabs.apps.export): networkx node-link JSON for a fixed neighbour
configuration and SCOTS v0.2 .scs files round-trip, cell by cell, against the engine's
AgentAbstraction.posts / post; sizes that do not fit are refused with the estimate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from symabs.apps.export import export, read_networkx, write_networkx
from symabs.apps.frozen_posts import frozen_graph
from symabs.apps.scots import read_scots_grid, read_scots_transitions, scots_ids, write_scots
from symabs.core.errors import ResourceRefusal, SpecError
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

EX = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def s6():
    return design(load_spec(EX / "paper_section6.toml"))


@pytest.fixture(scope="module")
def tiny():
    """Section 6 on the workspace [-1, 1]^2: a 5 x 5 grid, small enough for every input."""
    text = (EX / "paper_section6.toml").read_text()
    text = text[: text.index("[scenario]")].replace("[[-10, 10], [-10, 10]]", "[[-1, 1], [-1, 1]]")
    return design(parse_spec(text))


def _engine(ab, others):
    """Post_i of every own cell with the other members in ``others`` (engine, batched)."""
    grid = ab.grid
    cfg = np.empty((grid.n_cells, ab.n_members, grid.dimension), dtype=np.int64)
    cfg[:, 0] = grid.unravel(np.arange(grid.n_cells))
    for k, c in enumerate(others, 1):
        cfg[:, k] = c
    return ab.posts(cfg)[0]


def test_networkx_round_trip(s6, tmp_path):
    ab = AgentAbstraction(s6, "4")  # three members: 4, 3, 2
    others = {"3": [12, 30], "2": [30, 28]}
    path = write_networkx(tmp_path / "ts4.json", ab, others)
    g = read_networkx(path)
    grid = ab.grid
    assert g.is_directed() and g.number_of_nodes() == grid.n_cells
    assert g.graph["agent"] == "4" and g.graph["order"] == list(ab.order)
    engine = _engine(ab, [others[a] for a in ab.order[1:]])
    rng = np.random.default_rng(7)
    sample = set(rng.integers(0, grid.n_cells, 25).tolist())
    for k in range(grid.n_cells):
        node = g.nodes[k]
        assert node["cell"] == grid.unravel(np.array([k]))[0].tolist()
        assert np.allclose(node["center"], grid.centers(np.array(node["cell"])))
        succ = sorted(g.nodes[s]["cell"] for s in g.successors(k))
        assert succ == sorted(engine[k])  # cell by cell, the engine's Post
        if k in sample:
            assert succ == ab.post([node["cell"], others["3"], others["2"]]).successors
        for s in g.successors(k):
            assert g.edges[k, s]["label"] == "3=12,30;2=30,28"
            assert g.edges[k, s]["configuration"] == others
    data = json.loads(path.read_text())
    assert set(data) >= {"nodes", "edges", "directed"} and data["directed"]


def test_networkx_from_a_table_matches_the_abstraction(tiny, tmp_path):
    ab = AgentAbstraction(tiny, "1")
    tab = ab.table()
    g1 = read_networkx(write_networkx(tmp_path / "a.json", ab, [[2, 3]]))
    g2 = read_networkx(write_networkx(tmp_path / "t.json", tab, [[2, 3]]))
    assert sorted(g1.edges) == sorted(g2.edges) and g1.number_of_edges() > 0


def test_scots_round_trip_given_inputs(s6, tmp_path):
    ab = AgentAbstraction(s6, "1")
    inputs = [{"2": [30, 30]}, {"2": [10, 5]}, [[43, 0]]]
    files = write_scots(tmp_path / "scs", ab, inputs)
    lines = files["grid"].read_text().splitlines()
    assert lines[:4] == ["#SCOTS:v0.2", "#TYPE:UNIFORMGRID", "#MEMBER:DIM", "2"]
    assert lines[4:6] == ["#VECTOR:ETA", "#BEGIN:2"] and lines[8] == "#END"
    tf = files["transitions"].read_text().splitlines()
    assert tf[:2] == ["#SCOTS:v0.2", "#TYPE:TRANSITIONFUNCTION"]
    assert [tf[k] for k in (2, 4, 6)] == [
        "#MEMBER:NO_STATES",
        "#MEMBER:NO_INPUTS",
        "#MEMBER:NO_TRANS",
    ]
    arrays = [x for x in tf if x.startswith("#ARRAY:")]
    assert arrays == ["#ARRAY:NO_PRE", "#ARRAY:NO_POST", "#ARRAY:PRE_PTR", "#ARRAY:PRE"]
    sg = read_scots_grid(files["grid"])
    grid = ab.grid
    assert sg.dim == 2 and sg.counts == grid.counts
    assert np.allclose(sg.eta, [float(h) for h in grid.h])
    assert np.allclose(sg.lower_left, grid.centers(np.array([0, 0])))
    assert np.allclose(sg.upper_right, grid.centers(np.array(grid.counts) - 1))
    meta = json.loads(files["inputs"].read_text())
    assert [m["configuration"] for m in meta["inputs"]] == [
        {"2": [30, 30]},
        {"2": [10, 5]},
        {"2": [43, 0]},
    ]
    t = read_scots_transitions(files["transitions"])
    assert (t.no_states, t.no_inputs) == (grid.n_cells, 3) and t.no_trans == meta["transitions"]
    ids = scots_ids(grid.counts, grid.unravel(np.arange(grid.n_cells)))
    for j, m in enumerate(meta["inputs"]):
        engine = _engine(ab, [m["configuration"]["2"]])
        posts = t.posts(j)
        for k in range(grid.n_cells):  # cell by cell
            got = sorted(sg.cell(posts[ids[k]]).tolist())
            assert got == sorted(engine[k])
            assert t.no_post[ids[k] * t.no_inputs + j] == len(engine[k])
        c = grid.unravel(np.array([int(k) for k in range(0, grid.n_cells, 97)]))
        for cell in c.tolist():
            got = sorted(sg.cell(posts[int(scots_ids(grid.counts, [cell])[0])]).tolist())
            assert got == ab.post([cell, m["configuration"]["2"]]).successors
    assert np.array_equal(t.pre_ptr, np.concatenate([[0], np.cumsum(t.no_pre)[:-1]]))


def test_scots_all_inputs_on_a_small_grid(tiny, tmp_path):
    ab = AgentAbstraction(tiny, "1")
    files = write_scots(tmp_path / "all", ab)  # every configuration of agent 2
    t = read_scots_transitions(files["transitions"])
    sg = read_scots_grid(files["grid"])
    meta = json.loads(files["inputs"].read_text())
    grid = ab.grid
    assert t.no_inputs == grid.n_cells == 25 and len(meta["inputs"]) == 25
    ids = scots_ids(grid.counts, grid.unravel(np.arange(grid.n_cells)))
    for j, m in enumerate(meta["inputs"]):
        engine = _engine(ab, [m["configuration"]["2"]])
        posts = t.posts(j)
        for k in range(grid.n_cells):
            assert sorted(sg.cell(posts[ids[k]]).tolist()) == sorted(engine[k])
    tab_files = export(ab.table(), tmp_path / "tab", "scs")
    assert read_scots_transitions(tab_files[1]).pre_list.tolist() == t.pre_list.tolist()


def test_scots_ids_first_coordinate_fastest():
    assert scots_ids((3, 4), [[1, 2], [0, 0], [2, 3]]).tolist() == [7, 0, 11]


def test_frozen_graph_is_the_engine_relation(s6):
    ab = AgentAbstraction(s6, "3")
    indptr, succ = frozen_graph(ab, {"2": [20, 20]})
    engine = _engine(ab, [[20, 20]])
    for k in range(0, ab.grid.n_cells, 37):
        cells = ab.grid.unravel(succ[indptr[k] : indptr[k + 1]]).tolist()
        assert sorted(cells) == sorted(engine[k])


def test_refusals_and_bad_input(s6, tmp_path):
    ab = AgentAbstraction(s6, "4")
    with pytest.raises(ResourceRefusal) as exc:  # 1936^2 neighbour configurations
        write_scots(tmp_path / "big", ab)
    assert "GiB" in str(exc.value) and exc.value.needed_bytes > exc.value.limit_bytes
    with pytest.raises(ResourceRefusal):
        write_networkx(tmp_path / "g.json", ab, [[1, 1], [2, 2]], limit_bytes=1000)
    with pytest.raises(SpecError) as exc:
        write_networkx(tmp_path / "g.json", ab, {"3": [1, 1]})
    assert exc.value.field == "neighbours"
    with pytest.raises(SpecError) as exc:
        write_networkx(tmp_path / "g.json", ab, [[1, 1], [99, 2]])
    assert exc.value.field == "neighbours"
    with pytest.raises(SpecError) as exc:
        export(ab, tmp_path / "x", "graphml")
    assert exc.value.field == "format"
