"""Red team 3 (issue 24 item 6), the leftover: checksums kept beside the data prove nothing
against whoever can write both, so stores and numba caches are *signed* with this user's
key (:mod:`symabs.core.signing`).

* A store: an attacker who rewrites a chunk *and* its sha256 *and* the attributes' digest
  (all public formulas) is refused by the signature, naming the file (exit 2); a store
  signed with another user's key is used only with ``--trust-store``
  (:func:`symabs.engine.store.trust_store`), which signs it with this user's key.
* numba's cache: a cache file is unpickled only when the signed index records the sha256 of
  its bytes (:mod:`symabs.rigorous.compiled.signed_cache`); a planted or changed index or
  data file is never loaded (the function is compiled again).

The attacker's edits below use zarr, json and pickle, none of the project's functions.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

zarr = pytest.importorskip("zarr")

from symabs.core import signing  # noqa: E402
from symabs.core.errors import SpecError  # noqa: E402
from symabs.engine.store import build_store, open_store  # noqa: E402
from symabs.engine.store_files import chunk_tag  # noqa: E402
from symabs.spec.parse import load_spec  # noqa: E402

SPECS = Path(__file__).parent / "specs" / "redteam3"
ROOT = Path(__file__).resolve().parent.parent
CELLS = ["--agent", "1", "--cells", "20,20", "30,30", "--json"]


@pytest.fixture
def mine(tmp_path, monkeypatch):
    """A fresh private cache directory (so a fresh key) for this test."""
    d = tmp_path / "cache"
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(d))
    return d


@pytest.fixture
def built(mine, tmp_path):
    d = tmp_path / "s6.zarr"
    build_store(load_spec(SPECS / "section6.toml"), d, agents=["1"])
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(d), *CELLS)
    assert code == 0, err
    return d, json.loads(out)["successors"]


def _sha_of_chunk(key: str, name: str, c: int, values: np.ndarray) -> str:
    """The chunk checksum, as its documented formula (store_files.chunk_sha256) reads."""
    h = hashlib.sha256(f"{key}|{name}|{c}|{values.shape}|".encode())
    h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
    return h.hexdigest()


def _rewrite_chunk_and_checksums(d: Path) -> None:
    """Shift row 100 of agent 1's offsets by 0.3, then recompute that chunk's sha256 and the
    attributes' digest, as a writer of the store who knows the format but not the key."""
    g = zarr.open_group(str(d), mode="r+")
    a = g["tables/0/delta"]
    a[100] = a[100] + np.array([0.3, 0.3])
    meta = json.loads((d / "zarr.json").read_text())
    at = meta["attributes"]
    t = at["tables"][0]
    key = f"{at['spec_sha256']}|{t['table']}|{','.join(t['agents'])}|{t['kind']}"
    ch = t["chunk"]
    t["sha256"]["delta"][0] = _sha_of_chunk(key, "delta", 0, np.asarray(a[:ch]))
    body = {k: at[k] for k in sorted(at) if k not in ("digest", "signature")}
    at["digest"] = hashlib.sha256(
        json.dumps(body, sort_keys=True, default=str).encode()
    ).hexdigest()
    (d / "zarr.json").write_text(json.dumps(meta))


def test_a_chunk_rewritten_with_its_checksum_is_refused(built, tmp_path) -> None:
    """The brief's case: chunk and checksum (and digest) tampered together -> exit 2,
    one line naming the store's zarr.json; no successor list is printed."""
    d, _ = built
    t = tmp_path / "t.zarr"
    shutil.copytree(d, t)
    _rewrite_chunk_and_checksums(t)
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(t), *CELLS)
    assert code == 2 and out == "", err
    assert err.startswith("symabs post: error: --store") and len(err.splitlines()) == 1
    assert "signature does not verify" in err and str(t / "zarr.json") in err


def test_a_store_of_another_user_needs_trust(built, tmp_path, monkeypatch) -> None:
    """Signed with another key: refused naming the key ids; ``--trust-store`` checks it,
    signs it with this key, answers as before, and later reads need no flag."""
    d, successors = built
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "other-user"))
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(d), *CELLS)
    assert code == 2 and out == "" and "signed with another key" in err, err
    code, out, err = cli(
        "post", str(SPECS / "section6.toml"), "--store", str(d), "--trust-store", *CELLS
    )
    assert code == 0 and json.loads(out)["successors"] == successors, err
    assert "rows recomputed" in err and "signed with this user's key" in err
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(d), *CELLS)
    assert code == 0 and json.loads(out)["successors"] == successors, err
    assert "trust" not in err


def test_trust_store_needs_a_store() -> None:
    code, _, err = cli("post", str(SPECS / "section6.toml"), "--trust-store", *CELLS)
    assert code == 2 and "--trust-store" in err


def test_a_chunk_tag_is_checked_on_read(built) -> None:
    """Per-chunk signatures are verified on every read (here a tag changed in memory after
    the attributes' signature was checked)."""
    d, _ = built
    st = open_store(d)
    st.tables["1"]["hmac"]["eps"][0] = "0" * 64
    ab = st.abstraction("1")
    with pytest.raises(SpecError, match="signature does not verify"):
        ab.posts(np.array([[[20, 20], [30, 30]]]))


def test_chunk_tags_are_bound_to_every_field() -> None:
    k = bytes(range(32))
    base = chunk_tag(k, "spec|0|1|patterns", "delta", 0, "ab" * 32)
    others = [
        chunk_tag(bytes(32), "spec|0|1|patterns", "delta", 0, "ab" * 32),
        chunk_tag(k, "spec|0|3|patterns", "delta", 0, "ab" * 32),
        chunk_tag(k, "spec|0|1|patterns", "eps", 0, "ab" * 32),
        chunk_tag(k, "spec|0|1|patterns", "delta", 1, "ab" * 32),
        chunk_tag(k, "spec|0|1|patterns", "delta", 0, "ac" * 32),
    ]
    assert base not in others and len(set(others)) == len(others)


# -- the key --------------------------------------------------------------------------
def test_the_key_is_private(mine) -> None:
    key = signing.user_key()
    assert len(key) == signing.KEY_BYTES
    assert stat.S_IMODE(os.stat(mine).st_mode) == 0o700
    assert stat.S_IMODE(os.stat(mine / "key").st_mode) == 0o600
    assert (mine / "key").read_bytes() == key


@pytest.mark.parametrize("how", ["dir_world_writable", "key_group_readable", "key_short"])
def test_an_unsafe_key_is_refused(tmp_path, monkeypatch, how) -> None:
    """The rules of SYMABS_CACHE_DIR apply to the key: a build is refused (exit 2) naming
    SYMABS_CACHE_DIR, and nothing is written."""
    d = tmp_path / "c"
    d.mkdir(mode=0o700)
    (d / "key").write_bytes(os.urandom(32))
    os.chmod(d / "key", 0o600)
    if how == "dir_world_writable":
        os.chmod(d, 0o1777)
    elif how == "key_group_readable":
        os.chmod(d / "key", 0o640)
    else:
        (d / "key").write_bytes(b"short")
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(d))
    out = tmp_path / "s.zarr"
    code, _, err = cli("table", str(SPECS / "section6.toml"), "--agent", "1", "--store", str(out))
    assert code == 2 and "SYMABS_CACHE_DIR" in err, err
    assert not out.exists()


# -- numba's cache ----------------------------------------------------------------------
_MODULE = textwrap.dedent(
    """
    import numpy as np
    from symabs.rigorous.compiled.signed_cache import signed_jit

    @signed_jit(error_model="numpy", nogil=True)
    def sq(x):
        s = 0.0
        for v in x:
            s += v * v
        return s
    """
)
_RUN = (
    "import json, numpy as np, sqmod; v = sqmod.sq(np.arange(4.0)); "
    "print(json.dumps([v, sum(sqmod.sq.stats.cache_hits.values()), "
    "sqmod.sq._cache.cache_path]))"
)


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "CODE-EXECUTION"))


def _run(mod_dir: Path, cache: Path) -> tuple[float, int, Path]:
    env = {**os.environ, "SYMABS_CACHE_DIR": str(cache)}
    env["PYTHONPATH"] = os.pathsep.join([str(mod_dir), str(ROOT), env.get("PYTHONPATH", "")])
    p = subprocess.run(
        [sys.executable, "-c", _RUN], capture_output=True, text=True, env=env, timeout=300
    )
    assert p.returncode == 0, p.stderr
    v, hits, where = json.loads(p.stdout)
    return v, hits, Path(where)


@pytest.mark.parametrize("what", ["index", "data"])
def test_a_planted_cache_file_is_not_loaded(tmp_path, what) -> None:
    """Compiled once (files recorded), loaded from the cache the second time; then a
    pickle that runs code replaces the index or the data file: numba never unpickles it
    (no marker), compiles again (no cache hit) and gives the same value."""
    mod, cache, marker = tmp_path / "mod", tmp_path / "cache", tmp_path / "PWNED.txt"
    mod.mkdir()
    (mod / "sqmod.py").write_text(_MODULE)
    v1, hits1, where = _run(mod, cache)
    v2, hits2, _ = _run(mod, cache)
    assert v1 == v2 == 14.0 and hits1 == 0 and hits2 == 1
    assert where.is_relative_to(cache) and stat.S_IMODE(os.stat(where).st_mode) == 0o700
    index = json.loads((cache / "numba-index.json").read_text())["files"]
    files = sorted(where.iterdir())
    assert {str(f) for f in files} <= set(index) and len(files) == 2
    target = next(f for f in files if f.suffix == (".nbi" if what == "index" else ".nbc"))
    target.write_bytes(pickle.dumps(_Payload(marker)))
    v3, hits3, _ = _run(mod, cache)
    assert not marker.exists()
    assert v3 == 14.0 and hits3 == 0
    v4, hits4, _ = _run(mod, cache)  # the recompiled files were recorded again
    assert v4 == 14.0 and hits4 == 1 and not marker.exists()


def test_a_forged_index_is_not_believed(tmp_path) -> None:
    """The index itself is signed: an index that lists a planted file's true sha256 but
    carries no valid signature does not make numba load the file."""
    mod, cache, marker = tmp_path / "mod", tmp_path / "cache", tmp_path / "PWNED.txt"
    mod.mkdir()
    (mod / "sqmod.py").write_text(_MODULE)
    _, _, where = _run(mod, cache)
    nbi = next(where.glob("*.nbi"))
    nbi.write_bytes(pickle.dumps(_Payload(marker)))
    js = json.loads((cache / "numba-index.json").read_text())
    js["files"][str(nbi)] = hashlib.sha256(nbi.read_bytes()).hexdigest()
    (cache / "numba-index.json").write_text(json.dumps(js))
    _, hits, _ = _run(mod, cache)
    assert hits == 0 and not marker.exists()


def test_generated_tapes_use_the_signed_cache() -> None:
    """The tape modules of :mod:`symabs.rigorous.compiled.tapes` compile with signed_jit
    (so their numba files go through the signed index too), never numba's plain cache."""
    from fractions import Fraction

    from symabs.rigorous.compiled import tapes
    from symabs.rigorous.integrate import expression_field
    from symabs.spec.expressions import parse_expression

    ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, {"1", "2"})
    src = tapes.module_source(expression_field([ex, None], [{"1": 0, "2": 1}, {}]).program)
    assert "signed_jit(" in src and "cache=True" not in src
