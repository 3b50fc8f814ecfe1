"""The store build's completeness check (``store._check_counts``) counts each table's
distinct chunk files (the review of round 6, rcluster, finding 2: it counted the files the
tasks reported, so a task that built chunk 0 a second time instead of chunk 1 gave a signed
store that opened and reported a wrong transition count; Definitions 3.4 and 3.16: TS_i's
counts).  This test failed before the fix."""

from __future__ import annotations

import pytest
from test_store import NON_INVARIANT

from symabs.core.errors import SpecError
from symabs.engine import store as S
from symabs.spec.parse import parse_spec

pytest.importorskip("zarr")


def test_a_chunk_built_twice_instead_of_another_is_refused(tmp_path, monkeypatch) -> None:
    real = S.build_task

    def wrong_chunk(job):  # chunk 1's job builds (and reports) chunk 0 again
        if job["kind"] != "patterns" and job["rows"][0] > 0:
            job = {**job, "rows": (0, S.CHUNK)}
        return real(job)

    monkeypatch.setattr(S, "CHUNK", 100)  # 169 configurations: 2 chunks
    monkeypatch.setattr(S, "build_task", wrong_chunk)
    with pytest.raises(SpecError, match="--store"):
        S.build_store(parse_spec(NON_INVARIANT), tmp_path / "x.zarr")
