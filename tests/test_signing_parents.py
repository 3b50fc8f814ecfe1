"""The signing key's directory and file (:mod:`symabs.core.signing`), hardened after the
review of issue 24 (review/keyperm.sh, last case): a 0700 cache directory inside a parent
that others can write (not sticky) is refused, since another user could rename it away and
put theirs in its place; and the key file is checked again on the opened descriptor
(``fstat``: the same inode as ``lstat``, a regular private file of this user's), so a file
swapped in between the check and the open is never read as the key."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from symabs.core import signing
from symabs.core.errors import SpecError


@pytest.fixture(autouse=True)
def _fresh_keys(monkeypatch):
    monkeypatch.setattr(signing, "_KEYS", {})


def test_a_private_dir_in_a_world_writable_parent_is_refused(tmp_path, monkeypatch) -> None:
    par = tmp_path / "par"
    par.mkdir()
    os.chmod(par, 0o777)
    (par / "c").mkdir(mode=0o700)
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(par / "c"))
    with pytest.raises(SpecError, match="SYMABS_CACHE_DIR") as e:
        signing.user_key()
    assert "writable by others and not sticky" in str(e.value) and str(par) in str(e.value)
    assert not (par / "c" / "key").exists()  # nothing created there


def test_a_sticky_world_writable_parent_is_accepted(tmp_path, monkeypatch) -> None:
    """As /tmp (1777): others cannot rename what they do not own."""
    par = tmp_path / "sticky"
    par.mkdir()
    os.chmod(par, 0o1777)
    (par / "c").mkdir(mode=0o700)
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(par / "c"))
    assert len(signing.user_key()) == signing.KEY_BYTES


def test_a_parent_owned_by_another_user_is_refused(tmp_path, monkeypatch) -> None:
    if os.getuid() != 0:
        pytest.skip("chown to another user needs root")
    par = tmp_path / "theirs"
    par.mkdir()
    (par / "c").mkdir(mode=0o700)
    os.chown(par, 65534, 65534)
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(par / "c"))
    with pytest.raises(SpecError, match="owned by uid 65534"):
        signing.user_key()


def test_a_key_swapped_after_its_check_is_not_read(tmp_path, monkeypatch) -> None:
    """Between the ``lstat`` of the checks and the ``open``, the key is replaced (a rename
    of another 0600 file over it): the descriptor's inode differs, refused."""
    d = tmp_path / "cache"
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(d))
    key = signing.user_key()
    monkeypatch.setattr(signing, "_KEYS", {})
    other = d / "planted"
    other.write_bytes(bytes(signing.KEY_BYTES))
    os.chmod(other, 0o600)
    real = os.lstat
    calls = []

    def lstat_then_swap(p, *a, **k):
        st = real(p, *a, **k)
        if Path(p) == d / "key":
            calls.append(p)
            if len(calls) == 3:  # lexists, key_reason, then _read_key's: swap before open
                os.rename(other, d / "key")
        return st

    monkeypatch.setattr(os, "lstat", lstat_then_swap)
    with pytest.raises(SpecError, match="replaced while opened"):
        signing.user_key()
    monkeypatch.setattr(os, "lstat", real)
    assert signing.user_key() != key  # the planted file is what is there now, and it is read
