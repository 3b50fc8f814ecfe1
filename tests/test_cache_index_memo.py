"""The signed numba index read once per process (``cache_index.read_index``'s memo, issue 27
items 2 and 3: ``symabs run`` read and verified the 1 MB index 6-7 times): the memo gives
only what was verified under the same key from the same file, a replaced or rewritten index
is read and verified again, and a caller's changes to the returned dict do not reach it."""

from __future__ import annotations

import json
import os

import pytest

from symabs.core.signing import user_key
from symabs.rigorous.compiled import cache_index, signed_cache


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(d))
    monkeypatch.setattr(cache_index, "_VERIFIED", [])
    monkeypatch.setattr(signed_cache, "_SEEN", {})
    return d


def _files(tmp_path, n: int) -> list[str]:
    out = []
    for i in range(n):
        p = tmp_path / f"f{i}.nbi"
        p.write_bytes(bytes([i]))
        out.append(str(p))
    return out


def test_a_second_read_gives_the_same_entries_and_a_fresh_dict(cache, tmp_path) -> None:
    key = user_key()
    (a,) = _files(tmp_path, 1)
    signed_cache._record(a, b"\x00")
    first = cache_index.read_index(key)
    assert list(first) == [a]
    first["planted"] = "0" * 64  # a caller's change (``_record`` adds to what it reads)
    again = cache_index.read_index(key)
    assert again == {a: first[a]} and again is not first


def test_a_replaced_index_is_read_again(cache, tmp_path) -> None:
    key = user_key()
    a, b = _files(tmp_path, 2)
    signed_cache._record(a, b"\x00")
    assert set(cache_index.read_index(key)) == {a}
    signed_cache._record(b, b"\x01")  # os.replace of a new file: a new identity
    assert set(cache_index.read_index(key)) == {a, b}


def test_an_index_rewritten_in_place_is_verified_again(cache, tmp_path) -> None:
    """Rewritten in place (same inode) without a valid signature: its size or mtime
    changes, so it is parsed and verified again, and refused."""
    key = user_key()
    a, b = _files(tmp_path, 2)
    signed_cache._record(a, b"\x00")
    assert set(cache_index.read_index(key)) == {a}
    where = cache_index.index_path()
    js = json.loads(where.read_text())
    js["files"][b] = "1" * 64
    st = os.stat(where)
    with open(where, "w") as f:  # the same inode
        f.write(json.dumps(js))
    assert os.stat(where).st_ino == st.st_ino
    assert cache_index.read_index(key) == {}


def test_another_key_is_not_given_the_memo(cache, tmp_path) -> None:
    key = user_key()
    (a,) = _files(tmp_path, 1)
    signed_cache._record(a, b"\x00")
    assert set(cache_index.read_index(key)) == {a}
    assert cache_index.read_index(b"another key of 32 bytes, not it.") == {}
    assert set(cache_index.read_index(key)) == {a}


def test_no_index_is_empty(cache) -> None:
    assert cache_index.read_index(b"k" * 32) == {}
