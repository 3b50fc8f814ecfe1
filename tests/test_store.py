"""The chunked store of TS_i (Definitions 3.4, 3.16) and its builds on Dask (issue 11).

Post_i read from the store is checked cell by cell against the engine run in process; the
build on a ``distributed.LocalCluster`` (two worker processes on loopback) and on Dask's
process pool against the in-process build, bit for bit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.core.errors import ResourceRefusal, SpecError
from symabs.engine.store import build_store, open_store
from symabs.engine.transys import AgentAbstraction
from symabs.spec.generate import ring
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

zarr = pytest.importorskip("zarr")


@pytest.fixture(scope="module")
def section6_store(tmp_path_factory):
    spec = load_spec("examples/paper_section6.toml")
    path = tmp_path_factory.mktemp("store") / "s6.zarr"
    with pytest.MonkeyPatch.context() as mp:  # agent 4 (about 3 min) is left out at 60 s
        mp.setattr("symabs.engine.store.TIME_LIMIT_S", 60.0)
        build = build_store(spec, path)  # every agent: agent 4 is left out (over the limit)
    return spec, path, build


def test_section6_store_contents(section6_store) -> None:
    spec, path, build = section6_store
    js = build.to_json()
    assert js["shared"] == [["1", "3"]]  # identical agents up to renaming share a table
    assert set(js["refused"]) == {"4"} and "57,289,761" in js["refused"]["4"]
    st = open_store(path)
    assert st.tables["1"]["transitions"] == 27_879_200  # the count of the in-process table
    assert st.tables["1"]["rows"] == 87 * 87
    with pytest.raises(SpecError, match="left out|refusing"):
        st.abstraction("4")


@pytest.mark.parametrize("agent", ["1", "2", "3"])
def test_store_post_equals_the_engine(section6_store, agent: str) -> None:
    spec, path, _ = section6_store
    ab_store = open_store(path).abstraction(agent)
    ab = AgentAbstraction(design(spec), agent)
    rng = np.random.default_rng(int(agent))
    cfg = rng.integers(0, 44, size=(200, ab.n_members, 2))
    got, dropped_s = ab_store.posts(cfg)
    want, dropped = ab.posts(cfg)
    assert got == want
    assert np.array_equal(dropped_s, dropped)


def test_store_reads_rows_not_the_whole_table(section6_store) -> None:
    spec, path, _ = section6_store
    ab = open_store(path).abstraction("1")
    rows = ab.patterns().delta  # a view that reads rows from zarr on demand
    assert not isinstance(rows, np.ndarray)
    assert rows[np.array([5, 5, 7568])].shape == (3, 2)


def test_stale_store_is_refused(section6_store) -> None:
    _, path, _ = section6_store
    with pytest.raises(SpecError, match="another spec"):
        open_store(path).check_spec(load_spec("examples/paper_example22.toml"))


def test_requested_agent_over_the_limits_writes_nothing(tmp_path, monkeypatch) -> None:
    spec = load_spec("examples/paper_section6.toml")
    monkeypatch.setattr("symabs.engine.store.TIME_LIMIT_S", 60.0)  # agent 4: estimated 186 s
    with pytest.raises(ResourceRefusal, match="57,289,761"):
        build_store(spec, tmp_path / "x.zarr", agents=["4"])
    assert not (tmp_path / "x.zarr").exists()


def _bits(store_path, table: str, name: str) -> np.ndarray:
    a = open_store(store_path).root[f"tables/{table}/{name}"][:]
    return np.ascontiguousarray(a).view(np.uint64)


def _same_bits(a, b) -> None:
    A, B = open_store(a), open_store(b)
    assert [t["agents"] for t in A.attrs["tables"]] == [t["agents"] for t in B.attrs["tables"]]
    for ta, tb in zip(A.attrs["tables"], B.attrs["tables"], strict=True):
        for k in ("transitions", "dropped", "blocking", "eps_max", "rows"):
            assert ta[k] == tb[k], k
        vec = "delta" if ta["kind"] == "patterns" else "center"
        for name in (vec, "eps"):
            assert np.array_equal(_bits(a, ta["table"], name), _bits(b, ta["table"], name))


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
def test_local_cluster_build_is_bit_for_bit(tmp_path, local_cluster) -> None:
    spec = parse_spec(ring(6, half_width=2))
    build_store(spec, tmp_path / "in.zarr")
    res = build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    assert res.scheduler.startswith("distributed tcp://127.0.0.1:")
    assert len(res.tables) == 6  # heterogeneous: no two agents share
    _same_bits(tmp_path / "in.zarr", tmp_path / "lc.zarr")


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
def test_dask_process_pool_is_bit_for_bit(tmp_path) -> None:
    pytest.importorskip("dask")
    spec = parse_spec(ring(3, half_width=2))
    build_store(spec, tmp_path / "in.zarr")
    res = build_store(spec, tmp_path / "pp.zarr", workers=2)
    assert res.scheduler == "dask processes x2"
    _same_bits(tmp_path / "in.zarr", tmp_path / "pp.zarr")


NON_INVARIANT = """
[system]
dimension = 2
workspace = [[-2, 2], [-2, 2]]
[agents]
1 = { neighbors = [], dynamics = "sat(-x1, 1)" }
[bounds]
M = 2
L1 = 1
L2 = 1
vmax = 1
[design]
m = 1
lambda_low = "2/5"
lambda_high = "9/10"
cbar = "1/2"
"""


def test_general_engine_store_in_chunks(tmp_path, monkeypatch) -> None:
    """A non-translation-invariant agent: chunks of configurations are the tasks."""
    import symabs.engine.store as store

    spec = parse_spec(NON_INVARIANT)
    D = design(spec)
    ab = AgentAbstraction(D, "1")
    assert not ab.use_patterns
    n = ab.n_configurations()
    monkeypatch.setattr(store, "CHUNK", max(7, n // 5))
    build_store(spec, tmp_path / "g.zarr")
    st = open_store(tmp_path / "g.zarr")
    t = st.tables["1"]
    tab = ab.table()
    assert (t["transitions"], t["dropped"], t["blocking"]) == (
        tab.transitions,
        tab.dropped,
        tab.blocking,
    )
    cfg = ab.configurations(np.arange(n))
    assert st.abstraction("1").posts(cfg)[0] == ab.posts(cfg)[0]


def test_cli_store_round_trip(tmp_path) -> None:
    s6 = "examples/paper_section6.toml"
    code, so, err = cli("table", s6, "--store", str(tmp_path / "c.zarr"), "--agent", "1", "--json")
    assert code == 0, err
    assert json.loads(so)["transitions"] == 27_879_200
    cells = ["--cells", "41,30", "30,30"]
    a = cli("post", "--store", str(tmp_path / "c.zarr"), "--agent", "1", *cells, "--json")
    b = cli("post", s6, "--agent", "1", *cells, "--json")
    assert a[0] == b[0] == 0 and a[1] == b[1]
    code, so, err = cli("post", "--store", str(tmp_path / "c.zarr"), "--agent", "3", *cells)
    assert code == 2 and "--agent" in err
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "keep.txt").write_text("mine")
    code, so, err = cli("table", s6, "--store", str(tmp_path / "data"))
    assert code == 2 and "not a symabs store" in err
    assert (tmp_path / "data" / "keep.txt").read_text() == "mine"
    code, so, err = cli("table", s6, "--agent", "1", "--workers", "2")
    assert code == 2 and "--store" in err


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
def test_run_and_plan_read_the_store(section6_store, tmp_path) -> None:
    """Reachability and the closed loop from the store give the cells of the in-process job
    (Section 6: 154 / 208 / 187 over 9 steps)."""
    _, path, _ = section6_store
    s6 = "examples/paper_section6.toml"
    code, so, err = cli(
        "run", s6, "--out", str(tmp_path / "a"), "--store", str(path), "--no-compare"
    )
    assert code == 0, err
    assert "read from the store" in err
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    assert rep["reachable_cells"] == {"1": 154, "3": 208, "4": 187}
    # agents 1 and 3 are read from the store: no table is shared in this run
    assert rep["shared_pattern_tables"] == [] and "sharing" not in so
    assert rep["abstractions"]["1"]["shares_pattern_table_with"] is None
    code, so, err = cli(
        "run", "examples/section6_plan.toml", "--out", str(tmp_path / "b"), "--store", str(path)
    )
    assert code == 2 and "another spec" in err


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_damaged_stores_are_refused(section6_store, tmp_path) -> None:
    """A missing chunk never reads as zeros (NaN fill), hand-edited attributes are caught
    by the digest, and every damage is one line, exit 2 (review findings U1, U2, C9)."""
    import shutil

    _, path, _ = section6_store
    cells = ["--agent", "1", "--cells", "3,3", "20,20"]
    t = _copy(path, tmp_path / "chunk.zarr")
    shutil.rmtree(t / "tables" / "0" / "delta" / "c")
    code, so, err = cli("post", "--store", str(t), *cells)
    assert code == 2 and "missing" in err and so == "", err
    t = _copy(path, tmp_path / "attrs.zarr")
    meta = json.loads((t / "zarr.json").read_text())
    meta["attributes"]["spec_text"] = meta["attributes"]["spec_text"].replace(
        "vmax = 5", "vmax = 4"
    )
    (t / "zarr.json").write_text(json.dumps(meta))
    code, so, err = cli("post", "--store", str(t), *cells)
    assert code == 2 and "changed after the build" in err, err
    t = _copy(path, tmp_path / "json.zarr")
    (t / "zarr.json").write_text("{not json")
    code, so, err = cli("post", "--store", str(t), *cells)
    assert code == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err


def test_a_foreign_zarr_group_is_not_overwritten(tmp_path) -> None:
    d = tmp_path / "precious"
    zarr.open_group(str(d), mode="w").attrs["mine"] = 1
    (d / "thesis.txt").write_text("years of work")
    code, so, err = cli("table", "examples/paper_section6.toml", "--store", str(d), "--agent", "2")
    assert code == 2 and "not a symabs store" in err
    assert (d / "thesis.txt").read_text() == "years of work"


def test_chunks_missing_after_the_build_are_an_error(tmp_path, monkeypatch) -> None:
    """Workers that write to a store the client does not see (no shared file system)."""
    import symabs.engine.store as store

    monkeypatch.setattr(store, "build_task", _skip)
    spec = load_spec("examples/paper_section6.toml")
    with pytest.raises(SpecError, match="missing after the build"):
        store.build_store(spec, tmp_path / "s.zarr", agents=["2"])
    assert not (tmp_path / "s.zarr").exists()


def _skip(job):
    """A task that writes nothing where the client looks (it reports the chunk files it
    wrote on its own file system)."""
    t = job["table"]
    return {
        "files": [f"tables/{t}/delta/c/0/0", f"tables/{t}/eps/c/0"],
        "sha256": {},
        "table": t,
        "transitions": 0,
        "dropped": 0,
        "blocking": 0,
        "eps_max": 0.0,
        "seconds": 0.0,
    }


def test_plain_and_compressed_layouts_read_the_same(tmp_path) -> None:
    """A build stores its arrays plain (read with numpy, no zarr:
    :class:`symabs.engine.store_read._RawArray`); the same values rewritten by zarr with a
    compressor (another layout) are read through zarr and give the same Post."""
    import shutil

    from symabs.engine.store_read import _plain

    spec = "examples/paper_section6.toml"
    d = tmp_path / "s.zarr"
    build_store(load_spec(spec), d, agents=["1"])
    meta = json.loads((d / "tables" / "0" / "delta" / "zarr.json").read_text())
    assert _plain(meta) and not (d / "tables" / "0" / "delta" / "c" / "0" / "0").stat().st_size % 8
    cells = ("--agent", "1", "--cells", "20,20", "30,30", "--json")
    code, plain, err = cli("post", spec, "--store", str(d), *cells)
    assert code == 0, err
    g = zarr.open_group(str(d), mode="r+")
    for name in ("delta", "eps"):
        a = g[f"tables/0/{name}"]
        values, chunks = np.asarray(a[:]), a.chunks
        shutil.rmtree(d / "tables" / "0" / name)
        g.create_array(f"tables/0/{name}", data=values, chunks=chunks, fill_value=np.nan)
    meta = json.loads((d / "tables" / "0" / "delta" / "zarr.json").read_text())
    assert not _plain(meta)  # zstd: zarr's default compressor
    code, compressed, err = cli("post", spec, "--store", str(d), *cells)
    assert code == 0 and json.loads(compressed) == json.loads(plain), err


@settings(max_examples=50, deadline=None)
@given(
    sizes=st.lists(st.integers(1, 70_000), min_size=0, max_size=300),
    workers=st.integers(1, 8),
)
def test_batches_keep_every_job_once_in_order(sizes, workers):
    """The build's batches (store._batches): every job once, in order; a batch over the
    batch size holds one job; in process the largest batches (fewest tasks); with several
    workers a batch of more than one job takes at most a 1/(SHARE workers) share of the
    rows left (rounded up to MIN_BATCH_ROWS), so the batches shrink towards the end."""
    from symabs.engine import store as S

    jobs = [{"kind": "patterns", "shape": (n, 2), "id": k} for k, n in enumerate(sizes)]
    out = S._batches(jobs, workers)
    assert [j["id"] for b in out for j in b["jobs"]] == list(range(len(sizes)))
    left = sum(sizes)
    for b in out:
        rows = sum(j["shape"][0] for j in b["jobs"])
        assert b["jobs"] and (rows <= S.BATCH_ROWS or len(b["jobs"]) == 1)
        share = max(S.MIN_BATCH_ROWS, -(-left // (S.SHARE * workers)))
        assert workers == 1 or rows <= share or len(b["jobs"]) == 1
        left -= rows
    if workers == 1:  # in process: the largest batches (fewest tasks)
        assert all(
            sum(j["shape"][0] for j in a["jobs"] + b["jobs"][:1]) > S.BATCH_ROWS
            for a, b in zip(out, out[1:], strict=False)
        )


def test_batches_of_the_ring_benchmark():
    """store_build_1000's tables (1,000 of 1,089 rows): 17 batches in process (the largest,
    fewest tasks); on 2 workers 28 batches, 60 tables each down to 2 (guided: the last
    ones leave a worker idle for about 3 tables, 0.02 s, at most; equal batches of 42
    tables left one idle for up to 0.25 s)."""
    from symabs.engine import store as S

    jobs = [{"kind": "patterns", "shape": (1089, 2)} for _ in range(1000)]
    assert len(S._batches(jobs, 1)) == -(-1000 // (S.BATCH_ROWS // 1089))
    sizes = [len(b["jobs"]) for b in S._batches(jobs, 2)]
    assert len(sizes) == 28 and sizes[0] == 60 and max(sizes[-5:]) <= 3, sizes
    assert sizes == sorted(sizes, reverse=True)


def test_a_store_of_another_integration_is_named_so(tmp_path, monkeypatch) -> None:
    """A store built by a symabs that integrates otherwise (here: a one-step first tier, as
    a store built before the event location had other tiers) is refused by ``--trust-store``
    naming both integrations, never called forged (review of the event location: 966 of
    4,000 agent-4 rows of an older store differ)."""
    from symabs.engine import offset_integrator as oi
    from symabs.engine.store import build_store
    from symabs.engine.store_read import trust_store

    spec = load_spec("examples/paper_section6.toml")
    now = [list(t) for t in oi.COARSE]
    with monkeypatch.context() as m:
        m.setattr(oi, "COARSE", ((1, 1, 0),))
        b = build_store(spec, tmp_path / "old.zarr", agents=["1"])
    assert b.tables[0]["integration"]["tiers"] == [[1, 1, 0]]
    signing = pytest.importorskip("symabs.core.signing")
    monkeypatch.setattr(signing, "_KEYS", {})  # another user's key: the store is foreign
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "other-user"))
    with pytest.raises(SpecError) as e:
        trust_store(tmp_path / "old.zarr")
    msg = str(e.value)
    assert "built with tiers [[1, 1, 0]]" in msg and str(now) in msg and "rebuild it" in msg
    assert "forged" not in msg


def test_a_signal_between_the_two_renames_of_swap_in_waits_for_the_second(tmp_path, monkeypatch):
    """Review r9: a SIGINT after the old store was renamed aside and before the new one took
    its place left no store at DIR (the old one hidden, the new one then deleted).  Now both
    renames happen, then the signal is delivered."""
    import os
    import signal

    from symabs.engine import store_files

    final, new = tmp_path / "s.zarr", tmp_path / ".s.zarr.building-x"
    final.mkdir()
    (final / "old").write_text("old")
    new.mkdir()
    (new / "new").write_text("new")
    real = os.rename
    calls: list[int] = []

    def rename_then_signal(a, b):
        real(a, b)
        calls.append(1)
        if len(calls) == 1:  # the old store is aside: the worst moment for a Ctrl-C
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(store_files.os, "rename", rename_then_signal)
    # Python's own SIGINT handler for the test, whatever an earlier test of this process
    # left installed (an ignored SIGINT made this test fail once in a full run)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            store_files.swap_in(new, final)
    finally:
        signal.signal(signal.SIGINT, before)
    assert sorted(p.name for p in final.iterdir()) == ["new"]
    assert len(calls) == 2


def test_a_killed_builds_directories_are_removed_by_the_next_build(tmp_path):
    """A build ended by SIGKILL leaves its ``.<name>.building-*`` directory (no cleanup
    runs); the next build into the same store, holding the lock, removes it and any
    ``.removing-*`` one, and leaves an ``.old-*`` one (it may hold the only copy of a
    store) and other names alone."""
    from symabs.engine.store_files import remove_stale_builds

    final = tmp_path / "s.zarr"
    for name in (
        ".s.zarr.building-abc",
        ".s.zarr.removing-def",
        ".s.zarr.old-ghi",
        ".t.zarr.building-x",
    ):
        (tmp_path / name / "tables").mkdir(parents=True)
        (tmp_path / name / "tables" / "f").write_text("x")
    (tmp_path / ".s.zarr.building-file").write_text("not a directory")
    assert remove_stale_builds(final) == [".s.zarr.building-abc", ".s.zarr.removing-def"]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == [".s.zarr.building-file", ".s.zarr.old-ghi", ".t.zarr.building-x"]


def test_trusting_a_store_already_signed_reads_every_chunk(tmp_path) -> None:
    """``trust_store`` of a store this user signed (review rsb, low): nothing to re-sign and
    no row recomputed, but every chunk is read against its sha256 and its signature, so a
    chunk changed after the build is refused at once, naming it (before: reported as
    trusted without a chunk read; the change was caught only by the read meeting it)."""
    from symabs.engine.store_read import trust_store

    build_store(parse_spec(ring(3, half_width=2)), tmp_path / "s.zarr")
    rep = trust_store(tmp_path / "s.zarr")
    assert rep.already_signed and rep.rows_recomputed == 0
    assert rep.chunks == 3 * 2  # 3 tables of 1 chunk, delta and eps
    assert "6 chunks were read against their sha256 and signatures" in rep.message()
    chunk = tmp_path / "s.zarr" / "tables" / "2" / "delta" / "c" / "0" / "0"
    data = bytearray(chunk.read_bytes())
    data[-1] ^= 0x40
    chunk.write_bytes(bytes(data))
    with pytest.raises(
        SpecError, match=r"chunk 0 does not match its checksum.*s.zarr/tables/2/delta"
    ):
        trust_store(tmp_path / "s.zarr")
