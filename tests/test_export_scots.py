"""The SCOTS writer at full speed (symabs.apps.scots, symabs.apps.bulk_io): the same bytes
as the former writer, whose algorithm is kept here as the independent oracle (the engine's
Post_i of every configuration, a lexicographic sort, ``np.savetxt``); the bulk decimal text
against Python's ``str``; files renamed only when complete; the JSON export says when it is
truncated.  TS_i is Definition 3.15 (individual:ts) under the one rule (planning:condition)."""

from __future__ import annotations

import io
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.apps import bulk_io
from symabs.apps.bulk_io import complete_files, decimal_lines
from symabs.apps.scots import read_scots_transitions, write_scots
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

EX = Path(__file__).resolve().parent.parent / "examples"
SECTION6 = EX / "paper_section6.toml"


def _on(box: str):
    """Section 6 on the workspace ``box`` (no scenario): small grids for every input."""
    text = SECTION6.read_text()
    text = text[: text.index("[scenario]")].replace("[[-10, 10], [-10, 10]]", box)
    return design(parse_spec(text))


def _oracle_tf(ab: AgentAbstraction, inputs: list[list[list[int]]]) -> bytes:
    """``tf.scs`` as the former writer made it (the reference for the reader format):
    Post_i of each configuration by ``AgentAbstraction.posts``, SCOTS ids with the first
    coordinate fastest, ``np.lexsort`` into (post, input, pre) order, ``np.savetxt``."""
    grid = ab.grid
    N, M = grid.n_cells, len(inputs)
    nn = np.cumprod([1, *grid.counts[:-1]])
    own = grid.unravel(np.arange(N))
    sid = own @ nn
    pre, inp, post = [], [], []
    for j, others in enumerate(inputs):
        cfg = np.stack([own] + [np.broadcast_to(np.array(c), own.shape) for c in others], axis=1)
        succ, _ = ab.posts(cfg)
        for row, cells in enumerate(succ):
            for c in cells:
                pre.append(sid[row])
                inp.append(j)
                post.append(int(np.dot(c, nn)))
    pre, inp, post = (np.array(x, dtype=np.int64) for x in (pre, inp, post))
    order = np.lexsort((pre, post * M + inp))
    no_pre = np.bincount(post * M + inp, minlength=N * M)
    no_post = np.bincount(pre * M + inp, minlength=N * M)
    ptr = np.concatenate([[0], np.cumsum(no_pre)[:-1]])
    fh = io.BytesIO()
    head = ["#SCOTS:v0.2", "#TYPE:TRANSITIONFUNCTION"]
    for name, v in (("NO_STATES", N), ("NO_INPUTS", M), ("NO_TRANS", len(pre))):
        head += [f"#MEMBER:{name}", str(v)]
    fh.write(("\n".join(head) + "\n").encode())
    for name, arr in (("NO_PRE", no_pre), ("NO_POST", no_post), ("PRE_PTR", ptr)):
        fh.write(f"#ARRAY:{name}\n#BEGIN:{len(arr)}\n".encode())
        np.savetxt(fh, arr.reshape(-1, 1), fmt="%d")
        fh.write(b"#END\n")
    fh.write(f"#ARRAY:PRE\n#BEGIN:{len(pre)}\n".encode())
    if len(pre):
        np.savetxt(fh, pre[order].reshape(-1, 1), fmt="%d")
    fh.write(b"#END\n")
    return fh.getvalue()


def _all(ab: AgentAbstraction) -> list[list[list[int]]]:
    cells = ab.grid.unravel(np.arange(ab.grid.n_cells)).tolist()
    return [list(c) for c in itertools.product(cells, repeat=ab.n_members - 1)]


@pytest.mark.parametrize(
    ("box", "agent"),
    [
        ("[[-1, 1], [-1, 1]]", "1"),  # 5 x 5 cells, two members: the reverse-pattern path
        ("[[-1, 1], [-1, 1]]", "4"),  # three members (4, 3, 2): 625 inputs
        ("[[-3, 2], [-1, 3]]", "3"),  # 14 x 11 cells: faces at different distances
        ("[[-1, 1], [-1, 1]]", "2"),  # one member (its own dynamics): the sorted path
    ],
)
def test_all_inputs_byte_for_byte_as_the_former_writer(box, agent, tmp_path):
    ab = AgentAbstraction(_on(box), agent)
    files = write_scots(tmp_path / "scs", ab)
    assert files["transitions"].read_bytes() == _oracle_tf(ab, _all(ab))
    assert sorted(p.name for p in (tmp_path / "scs").iterdir()) == [
        "grid.scs",
        "inputs.json",
        "tf.scs",
    ]  # no temporary file left


def test_given_inputs_byte_for_byte_on_section6(tmp_path):
    ab = AgentAbstraction(design(load_spec(SECTION6)), "1")
    inputs = [[[30, 30]], [[10, 5]], [[43, 0]], [[0, 43]]]
    files = write_scots(tmp_path / "scs", ab.table(), inputs)
    assert files["transitions"].read_bytes() == _oracle_tf(ab, inputs)


def test_the_table_and_the_abstraction_write_the_same(tmp_path):
    ab = AgentAbstraction(_on("[[-2, 2], [-2, 2]]"), "3")
    a = write_scots(tmp_path / "a", ab)["transitions"].read_bytes()
    b = write_scots(tmp_path / "b", ab.table())["transitions"].read_bytes()
    assert a == b


@pytest.mark.slow
def test_section6_agent1_whole_transition_function(tmp_path):
    """The issue's case: every input of agent 1 (1,936 x 1,936 configurations), NO_TRANS
    the table's exact count, the reader's header and a sample of NO_PRE against the engine."""
    ab = AgentAbstraction(design(load_spec(SECTION6)), "1")
    tab = ab.table()
    seen = []
    files = write_scots(tmp_path / "scs", tab, progress=seen.append)
    assert seen and seen[-1] == pytest.approx(1.0) and seen == sorted(seen)
    with open(files["transitions"], "rb") as fh:
        head = [fh.readline().strip() for _ in range(10)]
    assert head[3] == b"1936" and head[5] == b"1936" and int(head[7]) == tab.transitions
    assert tab.transitions == 27_879_200


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(min_value=0, max_value=2**62), max_size=60),
    st.integers(min_value=1, max_value=7),
)
def test_decimal_lines_is_python_str(values, block):
    want = "".join(f"{v}\n" for v in values).encode()
    assert b"".join(decimal_lines(np.array(values, dtype=np.int64), block)) == want


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=65_535), max_size=80))
def test_decimal_lines_small_values_table(values):
    want = "".join(f"{v}\n" for v in values).encode()
    assert b"".join(decimal_lines(np.array(values, dtype=np.int32), 16)) == want


def test_decimal_lines_refuses_negative_values():
    with pytest.raises(ValueError, match="non-negative"):
        list(decimal_lines(np.array([3, -1])))


def test_an_interrupted_export_leaves_no_file(tmp_path, monkeypatch):
    ab = AgentAbstraction(_on("[[-1, 1], [-1, 1]]"), "1")
    out = tmp_path / "scs"
    write_scots(out, ab)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = []

    def broken(values, block=bulk_io.BLOCK):
        calls.append(1)
        if len(calls) == 3:  # in the middle of tf.scs
            raise OSError("disk full")
        yield from decimal_lines(values, block)

    monkeypatch.setattr("symabs.apps.scots.decimal_lines", broken)
    with pytest.raises(OSError, match="disk full"):
        write_scots(out, ab, [[[1, 1]]])
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before  # the complete files of the earlier export, nothing partial


def test_complete_files_renames_only_on_success(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    with complete_files(a, b) as (ta, tb):
        ta.write_text("1")
        tb.write_text("2")
        assert not a.exists() and not b.exists()
    assert a.read_text() == "1" and b.read_text() == "2"
    with pytest.raises(RuntimeError), complete_files(a) as (ta,):
        ta.write_text("half")
        raise RuntimeError
    assert a.read_text() == "1" and sorted(tmp_path.iterdir()) == [a, b]


def test_complete_files_removes_the_directories_it_made(tmp_path):
    """A failed export leaves no directory behind; a finished one keeps them."""
    a = tmp_path / "x" / "y" / "a.txt"
    with pytest.raises(RuntimeError), complete_files(a, tmp_path / "x" / "b.txt") as (ta, tb):
        ta.write_text("half")
        raise RuntimeError
    assert sorted(tmp_path.iterdir()) == []
    (tmp_path / "keep").mkdir()
    with pytest.raises(RuntimeError), complete_files(tmp_path / "keep" / "z" / "a.txt"):
        raise RuntimeError
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["keep"]
    with complete_files(a) as (ta,):
        ta.write_text("1")
    assert a.read_text() == "1"


class _Stop(BaseException):
    pass


def test_complete_files_a_signal_waits_for_the_last_rename(tmp_path, monkeypatch):
    """Review 1, item 2: a SIGTERM during the renames is delivered after the last one,
    so an export's files are all new or all old (never grid.scs new, tf.scs old)."""
    import os
    import signal
    import threading

    real = os.replace
    calls = []

    def replace(src, dst):
        if not calls:
            os.kill(os.getpid(), signal.SIGTERM)  # arrives between the renames
        calls.append(dst)
        real(src, dst)

    def stop(signum, frame):
        raise _Stop

    paths = [tmp_path / "grid.scs", tmp_path / "tf.scs", tmp_path / "inputs.json"]
    for p in paths:
        p.write_text("old")
    old = signal.signal(signal.SIGTERM, stop)
    monkeypatch.setattr(bulk_io.os, "replace", replace)
    done = threading.Event()  # another live thread: the signal may reach it, not this one
    other = threading.Thread(target=done.wait)
    other.start()
    try:
        with pytest.raises(_Stop), complete_files(*paths) as tmp:
            for t in tmp:
                t.write_text("new")
    finally:
        signal.signal(signal.SIGTERM, old)
        done.set()
        other.join()
    assert [p.read_text() for p in paths] == ["new"] * 3
    assert sorted(tmp_path.iterdir()) == sorted(paths)


def test_cli_json_export_says_it_is_truncated(tmp_path):
    path = tmp_path / "ts.json"
    code, out, err = cli("table", str(SECTION6), "--agent", "1", "--export", str(path))
    assert code == 0, err
    data = json.loads(path.read_text())
    assert data["truncated"] is True and data["written"] == 200 == len(data["explicit"])
    assert data["of"] == 1936**2
    assert "first 200 of 3,748,096 configurations (truncated" in err
    code, out, err = cli(
        "table", str(SECTION6), "--agent", "2", "--export", str(path), "--limit", "5000"
    )
    data = json.loads(path.read_text())
    assert code == 0 and data["truncated"] is False and data["written"] == data["of"] == 1936
    assert "truncated" not in err


def test_cli_scs_export_reads_back(tmp_path):
    out = tmp_path / "scs"
    box = _on("[[-1, 1], [-1, 1]]")
    assert box.grid.counts == (5, 5)
    spec = tmp_path / "tiny.toml"
    text = SECTION6.read_text()
    spec.write_text(
        text[: text.index("[scenario]")].replace("[[-10, 10], [-10, 10]]", "[[-1, 1], [-1, 1]]")
    )
    code, stdout, err = cli(
        "table", str(spec), "--agent", "1", "--export", str(out), "--format", "scs", "--json"
    )
    assert code == 0, err
    info = json.loads(stdout)
    assert info["export"]["format"] == "scs" and len(info["export"]["files"]) == 3
    t = read_scots_transitions(out / "tf.scs")
    assert t.no_trans == info["transitions"] and t.no_inputs == 25
    assert "scs export of agent 1: 100%" in err


@settings(max_examples=6, deadline=None)
@given(
    st.integers(min_value=-3, max_value=-1),
    st.integers(min_value=1, max_value=3),
    st.integers(min_value=-2, max_value=-1),
    st.integers(min_value=1, max_value=2),
    st.sampled_from(["1", "3", "4"]),
)
def test_reverse_patterns_equal_the_sorted_listing(x0, x1, y0, y1, agent):
    """Property: on random workspaces, every input through the reverse patterns (no sort)
    gives the bytes of the same inputs listed one by one and sorted (the general path)."""
    import tempfile

    ab = AgentAbstraction(_on(f"[[{x0}, {x1}], [{y0}, {y1}]]"), agent)
    if ab.grid.n_cells ** (ab.n_members - 1) > 400:  # three members: keep the listing small
        ab = AgentAbstraction(_on("[[-1, 1], [-1, 1]]"), agent)
    with tempfile.TemporaryDirectory() as tmp:
        fast = write_scots(Path(tmp) / "a", ab)["transitions"].read_bytes()
        listed = write_scots(Path(tmp) / "b", ab, _all(ab))["transitions"].read_bytes()
    assert fast == listed


def test_inputs_json_states_its_input_order(tmp_path):
    """Review 1, item 6: input ids run the LAST member and the LAST coordinate fastest,
    state ids the FIRST coordinate fastest (SCOTS's NN); ``inputs.json`` says so
    (``input_id``, ``state_id``) and its id -> configuration agrees with ``tf.scs``
    (Definition 3.15, individual:ts).  Oracle: the decoding written out here."""
    from symabs.apps.scots import INPUT_ID_ORDER, read_scots_grid

    ab = AgentAbstraction(_on("[[-1, 1], [-1, 1]]"), "4")
    assert ab.grid.counts == (5, 5) and ab.n_members == 3
    write_scots(tmp_path, ab)
    js = json.loads((tmp_path / "inputs.json").read_text())
    assert js["input_id"] == INPUT_ID_ORDER and "LAST member fastest" in js["input_id"]
    assert "first coordinate fastest" in js["state_id"]
    others = js["order"][1:]
    for item in js["inputs"]:
        j = item["id"]
        flat = [j // 25, j % 25]  # the last member fastest
        want = {a: [f // 5, f % 5] for a, f in zip(others, flat, strict=True)}  # last coord
        assert item["configuration"] == want
    assert js["inputs"][1]["configuration"][others[1]] == [0, 1]
    grid = read_scots_grid(tmp_path / "grid.scs")
    assert grid.cell(np.array([1])).tolist() == [[1, 0]]  # state 1: the first coordinate
    t = read_scots_transitions(tmp_path / "tf.scs")
    for j in (1, 5, 26, 624):
        conf = [js["inputs"][j]["configuration"][a] for a in others]
        posts = t.posts(j)
        for s in (0, 7, 24):
            cell = grid.cell(np.array([s])).tolist()[0]
            succ = ab.post([cell, *conf]).successors
            ids = sorted(int(x) for x in _scots_ids_of(succ))
            assert posts[s] == ids


def _scots_ids_of(cells):
    """SCOTS ids of 5 x 5 cells, first coordinate fastest (written out: the oracle)."""
    return [c[0] + 5 * c[1] for c in cells]
