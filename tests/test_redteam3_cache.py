"""Red team 3 (issue 24 item 6), ``redteam3/repro_cache_rce.sh``: numba loads its cache
index (a pickle) from ``SYMABS_CACHE_DIR/tapes/__pycache__``, so whoever can write there
runs code in the next long table build.  A cache directory is used only when it is this
user's and nobody else can write it (:func:`symabs.rigorous.compiled.tapes.unsafe_reason`);
otherwise the build runs on the interpreter (the same values) and a warning says why.

No test here compiles a tape: :func:`load` returning None is what keeps numba away from
the planted files."""

from __future__ import annotations

import os
import pickle
import stat
import sys
from fractions import Fraction
from pathlib import Path

import pytest

pytest.importorskip("numba")

from symabs.rigorous.compiled import tapes
from symabs.rigorous.integrate import expression_field
from symabs.spec.expressions import parse_expression


class _Payload:
    """What the attacker pickles: unpickling it writes a file (the proof of execution)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "CODE-EXECUTION"))


def _program():
    ids = {"1", "2"}
    ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, ids)
    return expression_field([ex, None], [{"1": 0, "2": 1}, {}]).program


def _plant(root: Path, name: str, marker: Path) -> None:
    """As ``redteam3/cache_plant.py``: index files for every function of the module."""
    pc = root / "tapes" / "__pycache__"
    pc.mkdir(parents=True, exist_ok=True)
    for func in ("_along", "_field", "_defect", "_one", "_chunk", "validated_range"):
        (pc / f"{name}.{func}-1.py311.nbi").write_bytes(pickle.dumps(_Payload(marker)))


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(tapes, "_WARNED", set())
    return monkeypatch


def test_world_writable_cache_dir_is_refused(fresh, tmp_path) -> None:
    """The reproducer: a 1777 shared directory with planted index files is not used."""
    shared, marker = tmp_path / "shared", tmp_path / "PWNED.txt"
    shared.mkdir()
    os.chmod(shared, 0o1777)
    prog = _program()
    name, _ = tapes._name_and_source(prog)  # the generator covers it (else load is None anyway)
    fresh.delitem(sys.modules, name, raising=False)  # loaded by another test: load it again
    _plant(shared, name, marker)
    fresh.setenv("SYMABS_CACHE_DIR", str(shared))
    with pytest.warns(UserWarning, match=r"SYMABS_CACHE_DIR=.*writable by group or others"):
        assert tapes.load(prog) is None
    assert not tapes.cached(prog)
    assert not marker.exists()
    assert not (shared / "tapes" / f"{name}.py").exists()  # nothing written there either


def test_new_cache_dir_is_created_private(fresh, tmp_path) -> None:
    root = tmp_path / "mine"
    fresh.setenv("SYMABS_CACHE_DIR", str(root))
    path = tapes._cache_dir()
    assert path == root / "tapes"
    for d in (root, path):
        assert stat.S_IMODE(os.stat(d).st_mode) == 0o700
    assert tapes.unsafe_reason(root) is None


@pytest.mark.parametrize("how", ["pycache_mode", "foreign_file", "symlink", "other_owner"])
def test_unsafe_layouts_are_refused(fresh, tmp_path, how) -> None:
    """A private root is not enough: a group-writable ``__pycache__``, a file of another
    user inside, a symlinked root, or a root owned by another user are all refused."""
    root = tmp_path / "c"
    (root / "tapes" / "__pycache__").mkdir(parents=True)
    for d in (root, root / "tapes", root / "tapes" / "__pycache__"):
        os.chmod(d, 0o700)
    if how == "pycache_mode":
        os.chmod(root / "tapes" / "__pycache__", 0o777)
        want = "writable by group or others"
    elif how == "foreign_file":
        f = root / "tapes" / "__pycache__" / "x.nbi"
        f.write_bytes(b"planted")
        os.chmod(f, 0o666)
        want = "is not this user's"
    elif how == "symlink":
        link = tmp_path / "link"
        link.symlink_to(root)
        root = link
        want = "symbolic link"
    else:
        if os.getuid() != 0:
            pytest.skip("changing a directory's owner needs root")
        os.chown(root, 12345, 12345)
        want = "owned by uid 12345"
    fresh.setenv("SYMABS_CACHE_DIR", str(root))
    with pytest.warns(UserWarning, match=want):
        assert tapes._cache_dir() is None


def test_unsafe_reason_of_a_file(tmp_path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    assert tapes.unsafe_reason(f) == "is not a directory"


def test_an_unsafe_numba_cache_dir_is_refused(fresh, tmp_path) -> None:
    """With NUMBA_CACHE_DIR set numba keeps its index there: the same rule applies."""
    shared = tmp_path / "numba"
    shared.mkdir()
    os.chmod(shared, 0o777)
    fresh.setenv("SYMABS_CACHE_DIR", str(tmp_path / "mine"))
    fresh.setenv("NUMBA_CACHE_DIR", str(shared))
    with pytest.warns(UserWarning, match="NUMBA_CACHE_DIR=.*writable by group or others"):
        assert tapes._cache_dir() is None
