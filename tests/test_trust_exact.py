"""``--trust-store`` recomputes a sample of rows and requires each to equal the stored row
bit for bit (review of issue 24: a store whose every eps was inflated by 0.3, checksums and
digest recomputed without the key, was trusted and signed, and agent 1's reachable cells of
Section 6 dropped from 154 to 49).  A build is deterministic, so an honest store re-hashed
without its builder's key is trusted; a path that is not a store is an error naming
``--store`` (exit 2) with or without the flag.

The forger below uses hashlib, json and numpy only (the documented formulas), none of the
project's functions (an independent second version of the checksums and the digest).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

pytest.importorskip("zarr")

SPECS = Path(__file__).parent / "specs" / "redteam3"
S6 = str(SPECS / "section6.toml")
CELLS = ["--agent", "1", "--cells", "20,20", "30,30", "--json"]


@pytest.fixture
def built(tmp_path, monkeypatch):
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "cache"))
    d = tmp_path / "s6.zarr"
    code, _, err = cli("table", S6, "--agent", "1", "--store", str(d), "--quiet")
    assert code == 0, err
    code, out, err = cli("post", S6, "--store", str(d), *CELLS)
    assert code == 0, err
    return d, json.loads(out)["successors"]


def _forge(src: Path, dst: Path, add: float) -> None:
    """Every eps += ``add`` (centres kept), every checksum and the digest recomputed, the
    signature dropped: what a writer of the store without the key can do."""
    shutil.copytree(src, dst)
    meta = json.loads((dst / "zarr.json").read_text())
    a = meta["attributes"]
    for t in a["tables"]:
        tkey = f"{a['spec_sha256']}|{t['table']}|{','.join(t['agents'])}|{t['kind']}"
        vname = "delta" if t["kind"] == "patterns" else "center"
        rows, ch, n = t["rows"], t["chunk"], t["dimension"]
        for c in range(-(-rows // ch)):
            k = min(ch, rows - c * ch)
            fe = dst / "tables" / t["table"] / "eps" / "c" / str(c)
            fv = dst / "tables" / t["table"] / vname / "c" / str(c) / "0"
            eps = np.fromfile(fe, dtype="<f8") + add
            vec = np.fromfile(fv, dtype="<f8").reshape(-1, n)
            eps.astype("<f8").tofile(fe)
            for name, v in (("eps", eps[:k]), (vname, vec[:k])):
                h = hashlib.sha256(f"{tkey}|{name}|{c}|{v.shape}|".encode())
                h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
                t["sha256"][name][c] = h.hexdigest()
        t.pop("hmac", None)
    a.pop("signature", None)
    body = {k: a[k] for k in sorted(a) if k not in ("digest", "signature")}
    a["digest"] = hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()
    (dst / "zarr.json").write_text(json.dumps(meta))


def test_a_store_forged_on_every_row_is_refused(built, tmp_path) -> None:
    """eps + 0.3 on every row: the recomputed rows differ, refused naming table and row."""
    d, _ = built
    f = tmp_path / "forged.zarr"
    _forge(d, f, 0.3)
    code, out, err = cli("post", S6, "--store", str(f), "--trust-store", *CELLS)
    assert code == 2 and out == "", err
    assert "--store" in err and "table 0 (agent 1): row " in err and "bit for bit" in err
    assert "sampled rows only" in err
    code, _, err = cli("post", S6, "--store", str(f), *CELLS)  # and it was not signed
    assert code == 2 and "signature does not verify" in err


def test_a_tiny_inflation_is_refused_too(built, tmp_path) -> None:
    """eps + 1e-12: within any tolerance of the old check's kind, still not the same bits."""
    d, _ = built
    f = tmp_path / "forged.zarr"
    _forge(d, f, 1e-12)
    code, _, err = cli("post", S6, "--store", str(f), "--trust-store", *CELLS)
    assert code == 2 and "bit for bit" in err, err


def test_an_honest_store_rehashed_without_the_key_is_trusted(built, tmp_path) -> None:
    """The oracle of the check: add 0 (the same rows, re-hashed): trusted, same answer."""
    d, successors = built
    f = tmp_path / "honest.zarr"
    _forge(d, f, 0.0)
    code, out, err = cli("post", S6, "--store", str(f), "--trust-store", *CELLS)
    assert code == 0 and json.loads(out)["successors"] == successors, err
    assert "equal bit for bit" in err and "sampled rows only" in err


@pytest.mark.parametrize("kind", ["missing", "empty directory", "plain file"])
@pytest.mark.parametrize("trust", [True, False])
def test_a_path_that_is_not_a_store_exits_2(tmp_path, monkeypatch, kind, trust) -> None:
    """Missing path, empty directory, plain file: exit 2 naming ``--store``, with or without
    ``--trust-store`` (the review: exit 4, an internal error, with the flag)."""
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "cache"))
    p = tmp_path / "s.zarr"
    if kind == "empty directory":
        p.mkdir()
    elif kind == "plain file":
        p.write_text("")
    flag = ["--trust-store"] if trust else []
    code, out, err = cli("post", S6, "--store", str(p), *flag, *CELLS)
    assert code == 2 and out == "", err
    assert err.startswith("symabs post: error: --store: no zarr store there"), err


def test_rows_read_from_a_sampled_store_are_recomputed(built, tmp_path, monkeypatch) -> None:
    """A forgery the sample missed (here: the sample is switched off, as if it drew only
    honest rows) is trusted and signed, but every row a later read uses is recomputed
    (``trusted`` in the signed attributes): ``post`` refuses the forged row it reads."""
    from symabs.engine import store_read

    d, successors = built
    f = tmp_path / "forged.zarr"
    _forge(d, f, 0.3)
    monkeypatch.setattr(store_read, "spot_check", lambda *a, **k: 0)
    code, _, err = cli("post", S6, "--store", str(f), "--trust-store", *CELLS)
    assert code == 2, err
    assert "read from a store trusted by sampling" in err and "table 0 (agent 1): row " in err
    code, _, err = cli("post", S6, "--store", str(f), *CELLS)  # signed now; still refused
    assert code == 2 and "trusted by sampling" in err, err
    h = tmp_path / "honest.zarr"
    _forge(d, h, 0.0)
    code, out, err = cli("post", S6, "--store", str(h), "--trust-store", *CELLS)
    assert code == 0 and json.loads(out)["successors"] == successors, err
    assert json.loads((h / "zarr.json").read_text())["attributes"]["trusted"]["by"] == "sampling"
