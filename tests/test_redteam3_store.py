"""Red team 3 (issue 24 item 6) on stores: ``redteam3/repro_store_tamper.sh``,
``repro_store_dirs.sh`` and ``repro_store_concurrent.sh`` as tests.

A store is trusted only as far as it is checked (:mod:`symabs.engine.store_files`): every
chunk's values carry a checksum bound to its spec, table and agents; a tampered chunk is an
error (exit 2), never data; a reader opens no FIFO, device or symlink; a build never
deletes what it did not write, and two builds into one directory cannot interleave.  The
edits below are the attacker's (written here with zarr, none of the project's functions)."""

from __future__ import annotations

import json
import os
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

zarr = pytest.importorskip("zarr")

from symabs.core.errors import SpecError  # noqa: E402
from symabs.engine import store as store_mod  # noqa: E402
from symabs.engine.store import build_store, open_store  # noqa: E402
from symabs.engine.store_files import MAX_STORE_FILE  # noqa: E402
from symabs.spec.parse import load_spec  # noqa: E402

SPECS = Path(__file__).parent / "specs" / "redteam3"
ROOT = Path(__file__).resolve().parent.parent
CELLS = ["--agent", "1", "--cells", "20,20", "30,30", "--json"]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Agents 1 and 2 of Section 6 (two pattern tables: 7,569 and 1 rows), about 2 s."""
    d = tmp_path_factory.mktemp("rt3store") / "s6.zarr"
    build_store(load_spec(SPECS / "section6.toml"), d, agents=["1", "2"])
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(d), *CELLS)
    assert code == 0, err
    return d, json.loads(out)["successors"]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


def _meta(d: Path, arr: str) -> Path:
    return d / "tables" / "0" / arr / "zarr.json"


def _edit_json(path: Path, edit) -> None:
    m = json.loads(path.read_text())
    edit(m)
    path.write_text(json.dumps(m))


def _tamper(d: Path, how: str) -> None:
    g = zarr.open_group(str(d), mode="r+")
    if how == "shift_delta":  # 0.4 added to every stored offset (finite values)
        a = g["tables/0/delta"]
        a[:] = a[:] + 0.4
    elif how == "shift_one_row":
        a = g["tables/0/delta"]
        a[100] = a[100] + np.array([0.3, 0.3])
    elif how in ("eps_neg", "eps_inf", "eps_zero"):
        g["tables/0/eps"][:] = {"eps_neg": -1.0, "eps_inf": np.inf, "eps_zero": 0.0}[how]
    elif how == "fill0_del":  # fill value 0 and the chunks deleted
        for a in ("delta", "eps"):
            _edit_json(_meta(d, a), lambda m: m.update(fill_value=0.0))
            shutil.rmtree(d / "tables" / "0" / a / "c")
    elif how == "endian":

        def big(m):
            m["codecs"][0]["configuration"]["endian"] = "big"

        _edit_json(_meta(d, "delta"), big)
    elif how == "truncate":
        f = d / "tables" / "0" / "delta" / "c" / "0" / "0"
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    elif how == "swap_tables":
        t = d / "tables"
        os.rename(t / "0", t / "tmp")
        os.rename(t / "1", t / "0")
        os.rename(t / "tmp", t / "1")
    elif how == "spec_swap":  # another spec, its sha256 and the attributes' digest recomputed
        import hashlib

        def swap(m):
            a = m["attributes"]
            a["spec_text"] = (SPECS / "section6_rho5.toml").read_text()
            a["spec_sha256"] = hashlib.sha256(a["spec_text"].encode()).hexdigest()
            body = {k: a[k] for k in sorted(a) if k != "digest"}
            text = json.dumps(body, sort_keys=True, default=str).encode()
            a["digest"] = hashlib.sha256(text).hexdigest()

        _edit_json(d / "zarr.json", swap)


@pytest.mark.parametrize(
    "how",
    [
        "shift_delta",
        "shift_one_row",
        "eps_neg",
        "eps_inf",
        "eps_zero",
        "fill0_del",
        "endian",
        "truncate",
        "swap_tables",
        "spec_swap",
    ],
)
def test_a_tampered_store_is_an_error_never_data(built, tmp_path, how) -> None:
    """The reproducer's edits (and a few more): post from the store exits 2 with one line
    naming --store; no successor list is printed."""
    d, _ = built
    t = _copy(d, tmp_path / f"{how}.zarr")
    _tamper(t, how)
    spec = SPECS / ("section6_rho5.toml" if how == "spec_swap" else "section6.toml")
    code, out, err = cli("post", str(spec), "--store", str(t), *CELLS)
    assert code == 2 and out == "", (how, err)
    assert err.startswith("symabs post: error: --store") and len(err.splitlines()) == 1


def test_an_untampered_copy_answers_as_on_the_fly(built, tmp_path) -> None:
    d, successors = built
    code, out, err = cli("post", str(SPECS / "section6.toml"), *CELLS)
    assert code == 0 and json.loads(out)["successors"] == successors


def test_checksums_are_bound_to_the_table() -> None:
    """chunk_sha256 changes with each of key, array, index, value and byte order."""
    from symabs.engine.store_files import chunk_sha256

    v = np.arange(6.0).reshape(3, 2)
    base = chunk_sha256("k", "delta", 0, v)
    assert base == chunk_sha256("k", "delta", 0, v.astype(">f8"))  # the values, not bytes
    others = [
        chunk_sha256("k2", "delta", 0, v),
        chunk_sha256("k", "eps", 0, v),
        chunk_sha256("k", "delta", 1, v),
        chunk_sha256("k", "delta", 0, v + 1e-300),
        chunk_sha256("k", "delta", 0, v.reshape(2, 3)),
    ]
    assert base not in others and len(set(others)) == len(others)


@pytest.mark.parametrize("kind", ["fifo", "symlink_dev_zero", "symlink_outside", "big"])
def test_special_files_in_a_store_are_refused(built, tmp_path, kind) -> None:
    """A FIFO chunk hung ``post --store``; a symlink to /dev/zero read until the memory
    cap: both are refused before zarr opens anything."""
    d, _ = built
    t = _copy(d, tmp_path / "s.zarr")
    chunk = t / "tables" / "0" / "delta" / "c" / "0" / "0"
    chunk.unlink()
    if kind == "fifo":
        os.mkfifo(chunk)
    elif kind == "symlink_dev_zero":
        os.symlink("/dev/zero", chunk)
    elif kind == "symlink_outside":
        (tmp_path / "elsewhere").write_bytes(b"x")
        os.symlink(tmp_path / "elsewhere", chunk)
    else:
        with open(chunk, "wb") as f:
            f.truncate(MAX_STORE_FILE + 1)  # sparse
    with pytest.raises(SpecError, match="FIFO|symbolic link|bytes, above"):
        open_store(t)


def test_a_rebuild_never_deletes_foreign_files(built, tmp_path) -> None:
    """``repro_store_dirs.sh``: files added to a built store survive a rebuild attempt,
    which is refused naming them."""
    d, _ = built
    t = _copy(d, tmp_path / "s.zarr")
    (t / "NOTES.txt").write_text("notes")
    (t / "mydata").mkdir()
    (t / "mydata" / "results.csv").write_text("1,2")
    code, _, err = cli("table", str(SPECS / "section6.toml"), "--agent", "1", "--store", str(t))
    assert code == 2 and "NOTES.txt" in err and "mydata" in err
    assert (t / "NOTES.txt").read_text() == "notes"
    assert (t / "mydata" / "results.csv").read_text() == "1,2"
    assert open_store(t).tables.keys() == {"1", "2"}  # the old store is intact


def test_a_planted_zarr_json_does_not_wipe_a_directory(tmp_path) -> None:
    proj = tmp_path / "proj"
    (proj / "paper").mkdir(parents=True)
    (proj / "paper" / "thesis.tex").write_text("precious")
    meta = {"zarr_format": 3, "node_type": "group", "attributes": {"format": "symabs-store/1"}}
    (proj / "zarr.json").write_text(json.dumps(meta))
    code, _, err = cli(
        "table", str(SPECS / "section6.toml"), "--agent", "1", "--store", str(proj), "--quiet"
    )
    assert code == 2 and "paper" in err
    assert (proj / "paper" / "thesis.tex").read_text() == "precious"


def test_a_rebuild_swaps_the_store_in_whole(built, tmp_path) -> None:
    """A rebuild of a clean store replaces it (agent 2 only now); a failing rebuild leaves
    the old store as it was and no temporary directory behind."""
    d, _ = built
    t = _copy(d, tmp_path / "s.zarr")
    spec = load_spec(SPECS / "section6.toml")
    build_store(spec, t, agents=["2"])
    assert open_store(t).tables.keys() == {"2"}

    def fail(job):
        raise RuntimeError("worker lost")

    orig = store_mod.build_task
    store_mod.build_task = fail
    try:
        with pytest.raises(RuntimeError):
            build_store(spec, t, agents=["1"])
    finally:
        store_mod.build_task = orig
    assert open_store(t).tables.keys() == {"2"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [".s.zarr.lock", "s.zarr"]


def test_two_builds_into_one_directory_cannot_interleave(tmp_path) -> None:
    """``repro_store_concurrent.sh``: while one build holds the lock, a second is refused
    at once (exit 2); the first completes and its store opens."""
    from symabs.engine.store_files import build_lock

    d = tmp_path / "s.zarr"
    held, release = threading.Event(), threading.Event()

    def hold():
        with build_lock(d.resolve()):
            held.set()
            release.wait(30)

    th = threading.Thread(target=hold)
    th.start()
    held.wait(30)
    try:
        code, _, err = cli("table", str(SPECS / "section6.toml"), "--agent", "1", "--store", str(d))
        assert code == 2 and "another build into this store is running" in err
        assert not d.exists()
    finally:
        release.set()
        th.join()
    code, _, err = cli(
        "table", str(SPECS / "section6.toml"), "--agent", "1", "--store", str(d), "--quiet"
    )
    assert code == 0, err
    assert open_store(d).tables.keys() == {"1"}


def _forge_spec(d: Path, spec_text: str) -> None:
    """A forger who knows the format but not the key: the stored spec swapped, its sha256,
    every chunk's checksum (bound to the new sha256) and the attributes' digest recomputed,
    the signature dropped."""
    import hashlib

    from symabs.engine.store_files import chunk_sha256, table_key

    meta = json.loads((d / "zarr.json").read_text())
    a = meta["attributes"]
    a["spec_text"] = spec_text
    a["spec_sha256"] = hashlib.sha256(spec_text.encode()).hexdigest()
    g = zarr.open_group(str(d), mode="r")
    for t in a["tables"]:
        key, ch = table_key(a["spec_sha256"], t), t["chunk"]
        for name in t["sha256"]:
            arr = g[f"tables/{t['table']}/{name}"][:]
            t["sha256"][name] = [
                chunk_sha256(key, name, c, arr[c * ch : (c + 1) * ch])
                for c in range(len(t["sha256"][name]))
            ]
    a.pop("signature", None)  # without the builder's key it cannot be recomputed
    body = {k: a[k] for k in sorted(a) if k not in ("digest", "signature")}
    a["digest"] = hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()
    (d / "zarr.json").write_text(json.dumps(meta))


def test_a_fully_forged_store_is_refused_by_its_signature(built, tmp_path) -> None:
    """Checksums without a key do not stop a forger: the signature does (the forger has no
    key), naming zarr.json; trusted explicitly (``--trust-store``), the random rows
    recomputed from the stored spec refute it (rho = 5 instead of 10 moves every centre at
    distance > 5)."""
    d, _ = built
    t = _copy(d, tmp_path / "forged.zarr")
    _forge_spec(t, (SPECS / "section6_rho5.toml").read_text())
    code, out, err = cli("post", str(SPECS / "section6_rho5.toml"), "--store", str(t), *CELLS)
    assert code == 2 and out == "", err
    assert "signature does not verify" in err and str(t / "zarr.json") in err
    trusted = ("--store", str(t), "--trust-store", *CELLS)
    code, out, err = cli("post", str(SPECS / "section6_rho5.toml"), *trusted)
    assert code == 2 and out == "", err
    assert "recomputed from the stored spec" in err


def test_an_honest_forgery_is_trusted_only_explicitly(built, tmp_path) -> None:
    """The oracle of the check itself: the same spec text re-hashed without the key is
    refused until ``--trust-store`` checks it and signs it; then it is the same store."""
    d, successors = built
    t = _copy(d, tmp_path / "resigned.zarr")
    _forge_spec(t, (SPECS / "section6.toml").read_text())
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(t), *CELLS)
    assert code == 2 and "signature does not verify" in err
    trusted = ("--store", str(t), "--trust-store", *CELLS)
    code, out, err = cli("post", str(SPECS / "section6.toml"), *trusted)
    assert code == 0 and json.loads(out)["successors"] == successors, err
    assert "rows recomputed from the stored spec" in err and "signed with this user's key" in err
    code, out, err = cli("post", str(SPECS / "section6.toml"), "--store", str(t), *CELLS)
    assert code == 0 and json.loads(out)["successors"] == successors, err


def test_a_store_with_unproven_patterns_reads_back(tmp_path) -> None:
    """A table whose patterns include some without a proven ball (eps = +inf, written by the
    build itself: agents 2 and 3 of examples/line1d.toml, three members each) is read back:
    ``post --store`` answers as ``post`` on the fly (review of issue 24: the reader refused
    its own store)."""
    spec = str(ROOT / "examples" / "line1d.toml")
    store = tmp_path / "line.zarr"
    code, _, err = cli("table", spec, "--store", str(store))
    assert code == 0, err
    eps = zarr.open_group(str(store), mode="r")["tables/1/eps"][:]
    assert np.isinf(eps).any() and not np.isnan(eps).any()
    cells = ("--agent", "2", "--cells", "3", "4", "5", "--json")
    on_the_fly = cli("post", spec, *cells)
    from_store = cli("post", spec, "--store", str(store), *cells)
    assert on_the_fly[0] == from_store[0] == 0, from_store[2]
    assert json.loads(on_the_fly[1])["successors"] == json.loads(from_store[1])["successors"]
