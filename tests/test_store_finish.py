"""The client's side of a store build (:mod:`symabs.engine.store_finish`, issue 27 item 4):
each batch's chunks are signed as its results arrive, not all after the last batch, and a
cluster's batch tasks carry the grouping's future and their index, not their jobs.

The oracle for the tags is written here: HMAC-SHA256 with the user's key over the
domain, the table's key, the array, the chunk's index and the chunk's sha256, as
docs/cluster.md states it (an independent second version of
:func:`symabs.engine.store_files.chunk_tag`), and the tags a store re-signed from scratch
(``_sign_into`` without ``keep_tags``) gets (Definitions 3.4 and 3.16: TS_i's stored rows).
"""

from __future__ import annotations

import hashlib
import hmac
import json

import pytest
from test_store import NON_INVARIANT, _same_bits

from symabs.core.signing import user_key
from symabs.engine import store as S
from symabs.engine.store import build_store, open_store
from symabs.engine.store_files import _sign_into
from symabs.spec.generate import ring
from symabs.spec.parse import parse_spec

pytest.importorskip("zarr")


def _oracle_tag(key: bytes, tkey: str, name: str, chunk: int, sha: str) -> str:
    """The chunk tag as docs/cluster.md defines it, written again: HMAC-SHA256 with the
    user's key of "symabs/1" and the fields, each prefixed by its length (8 bytes, little
    endian): the domain, the table's key, the array, the chunk's index and its sha256."""
    h = hmac.new(key, b"symabs/1", hashlib.sha256)
    for part in ("symabs-store chunk", tkey, name, str(chunk), sha):
        b = part.encode()
        h.update(len(b).to_bytes(8, "little") + b)
    return h.hexdigest()


def _attrs(path) -> dict:
    return json.loads((path / "zarr.json").read_text())["attributes"]


@pytest.mark.parametrize("text", [ring(5, half_width=2), NON_INVARIANT])
def test_tags_signed_as_batches_arrive_are_the_from_scratch_tags(tmp_path, text, monkeypatch):
    """A build's chunk tags (computed batch by batch) equal those of the same attributes
    signed from scratch, and the store opens (its signature verifies)."""
    monkeypatch.setattr(S, "CHUNK", 100)  # the general engine's table in 2 chunks
    b = build_store(parse_spec(text), tmp_path / "s.zarr")
    got = _attrs(tmp_path / "s.zarr")
    assert all(t["hmac"] for t in got["tables"]) and len(b.tables) == len(got["tables"])

    class Root:  # _sign_into's zarr group, a store that is not a local directory
        class store:
            root = None

        attrs: dict = {}

    body = {k: got[k] for k in ("format", "spec_text", "spec_sha256", "design", "refused")}
    tables = [{k: v for k, v in t.items() if k != "hmac"} for t in got["tables"]]
    _sign_into(Root, {**body, "tables": tables}, user_key())
    assert [t["hmac"] for t in Root.attrs["tables"]] == [t["hmac"] for t in got["tables"]]
    assert Root.attrs["signature"] == got["signature"]
    key = user_key()
    for t in got["tables"]:  # the independent oracle
        tkey = f"{got['spec_sha256']}|{t['table']}|{','.join(t['agents'])}|{t['kind']}"
        for name, shas in t["sha256"].items():
            want = [_oracle_tag(key, tkey, name, c, sha) for c, sha in enumerate(shas)]
            assert t["hmac"][name] == want
    open_store(tmp_path / "s.zarr")  # verifies every signature


def test_summary_task_leaves_the_jobs_on_the_workers():
    """What the client fetches of the grouping: plan, refusals, design and a count."""
    grouped = {"plan": [1], "refused": {}, "design": {"m": 2}, "batches": [{"jobs": [0]}] * 3}
    assert S.summary_task(grouped) == {"plan": [1], "refused": {}, "design": {"m": 2}, "batches": 3}


@pytest.mark.slow  # 8.1 s with the cluster's start on this 2-core machine (issue 27 item 5: the not-slow suite)
def test_cluster_batches_carry_an_index_not_their_jobs(tmp_path, local_cluster, monkeypatch):
    """40 tables are 9 guided batches on 2 workers, 4 of them submitted with the plan:
    every batch task the client submits is batch_task(k, the grouping's future), k = 0..8
    once each, none given a batch's jobs (build_batch with its jobs: 9 KB each through
    client and scheduler, as the later batches were before)."""
    from distributed import Client, Future

    submitted, real = [], Client.submit

    def spy(self, fn, *args, **kw):
        submitted.append((fn, args))
        return real(self, fn, *args, **kw)

    monkeypatch.setattr(Client, "submit", spy)
    spec = parse_spec(ring(40, half_width=2))
    build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    monkeypatch.setattr(Client, "submit", real)
    batches = [args for fn, args in submitted if fn is S.batch_task]
    n = len(S._batches([{"kind": "patterns", "shape": (1089, 2)}] * 40, 2))
    assert n == 9 > 2 * S.AHEAD_PER_THREAD
    assert sorted(k for k, _ in batches) == list(range(n))
    assert all(isinstance(f, Future) for _, f in batches)
    assert not [fn for fn, _ in submitted if fn is S.build_batch]
    build_store(spec, tmp_path / "in.zarr")
    _same_bits(tmp_path / "in.zarr", tmp_path / "lc.zarr")


def test_the_summary_runs_before_the_batches_of_its_worker(tmp_path, local_cluster):
    """The client's summary of the grouping runs on the grouping's worker before any batch
    there (priority): queued behind that worker's first two batches, the client learnt
    the number of batches late and the other worker ran out of them for 0.12-0.15 s."""
    from distributed.diagnostics.task_stream import TaskStreamPlugin

    spec = parse_spec(ring(40, half_width=2))
    sched = local_cluster.scheduler  # its task stream, read here: no second Client open
    plugin = TaskStreamPlugin(sched)  # during the build (one hung a build in 20-30)
    sched.add_plugin(plugin, name="symabs-test-stream")
    try:
        build_store(spec, tmp_path / "lc.zarr", scheduler=local_cluster.scheduler_address)
    finally:
        sched.remove_plugin(name="symabs-test-stream")
    by_key = [(str(t["key"]), t["worker"], t["startstops"]) for t in plugin.buffer]

    def start(steps) -> float:
        return min(s["start"] for s in steps if s["action"] == "compute")

    (where, at) = next((w, start(ss)) for k, w, ss in by_key if "summary_task" in k)
    batches = [start(ss) for k, w, ss in by_key if "batch_task" in k and w == where]
    assert batches and at < min(batches), (at, sorted(batches))
