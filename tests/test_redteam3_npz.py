"""Red team 3 (issue 24 item 6), ``redteam3/repro_npz_tracebacks.sh``: malformed
``[network]`` neighbour files (truncated, bad CRC, encrypted, an unknown compression
method, random bytes, sizes beyond the budget) are bad input: exit 2, one line naming
``network.neighbors`` and the file, never a traceback (the archives are the red team's,
copied to ``tests/specs/redteam3/``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

from symabs.core.errors import SpecError
from symabs.spec import network as network_mod
from symabs.spec.parse import load_spec

SPECS = Path(__file__).parent / "specs" / "redteam3"


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("truncated", "not a zip file"),
        ("crc", "Bad CRC-32"),
        ("method99", "compression method 99"),
        ("encrypted", "encrypted"),
    ],
)
def test_malformed_npz_is_bad_input_naming_the_file(name, why) -> None:
    code, out, err = cli("verify", str(SPECS / f"npz_{name}.toml"))
    assert code == 2 and out == ""
    assert err.startswith("symabs verify: error: network.neighbors: ")
    assert why in err and f"npz_{name}.npz" in err and len(err.splitlines()) == 1


def _spec_with(tmp_path: Path, data: bytes | None = None, **arrays) -> Path:
    """npz_crc.toml (10 agents) beside a neighbour file of the given bytes or arrays."""
    spec = (SPECS / "npz_crc.toml").read_text().replace("npz_crc.npz", "x.npz")
    (tmp_path / "x.toml").write_text(spec)
    if data is not None:
        (tmp_path / "x.npz").write_bytes(data)
    else:
        np.savez(tmp_path / "x.npz", **arrays)
    return tmp_path / "x.toml"


def test_random_bytes_are_not_called_pickled_data(tmp_path) -> None:
    rng = np.random.default_rng(0)
    code, _, err = cli("verify", str(_spec_with(tmp_path, rng.bytes(1000))))
    assert code == 2 and "pickle" not in err and "not a zip file" in err


def test_object_arrays_are_refused_without_unpickling(tmp_path) -> None:
    spec = _spec_with(
        tmp_path, indptr=np.array([object()], dtype=object), indices=np.zeros(0, np.int64)
    )
    with pytest.raises(SpecError, match=r"network\.neighbors.*allow_pickle|Object arrays"):
        load_spec(spec)


def test_missing_or_too_many_members_are_refused(tmp_path) -> None:
    spec = _spec_with(tmp_path, indptr=np.arange(11))
    with pytest.raises(SpecError, match="expected indices.npy and indptr.npy"):
        load_spec(spec)
    extra = {f"a{k}": np.zeros(1) for k in range(15)}
    spec = _spec_with(tmp_path, indptr=np.arange(11), indices=np.roll(np.arange(10), 1), **extra)
    with pytest.raises(SpecError, match="expected indices.npy and indptr.npy"):
        load_spec(spec)


def test_declared_sizes_beyond_the_budget(tmp_path, monkeypatch) -> None:
    """A member whose zip header declares more than MAX_EDGES_BYTES decompressed is refused
    before it is decompressed (a 1 KiB file declaring 800 KB here, limit 10,000 bytes)."""
    spec = _spec_with(tmp_path, indptr=np.arange(11), indices=np.zeros(0, np.int64))
    np.savez_compressed(tmp_path / "x.npz", indptr=np.zeros(100_000, np.int64), indices=[0])
    assert (tmp_path / "x.npz").stat().st_size < 10_000
    monkeypatch.setattr(network_mod, "MAX_EDGES_BYTES", 10_000)
    with pytest.raises(SpecError, match=r"indptr.npy decompresses to 800,128 bytes > 1 GiB"):
        load_spec(spec)


def test_narrow_indices_are_budgeted_as_int64(monkeypatch) -> None:
    """int8 indices whose int64 copy would exceed MAX_EDGES_BYTES are refused before the
    copy (the red team's 18 MB file asked for 7.45 GiB)."""
    monkeypatch.setattr(network_mod, "MAX_EDGES_BYTES", 79)
    ring = np.roll(np.arange(10), 1).astype(np.int8)
    with pytest.raises(SpecError, match="10 neighbour entries need 80 bytes as int64"):
        network_mod._check_csr(10, np.arange(11), ring)


def test_a_good_file_still_loads(tmp_path) -> None:
    shutil.copy(SPECS / "net_ring10.npz", tmp_path / "x.npz")
    spec = (SPECS / "npz_crc.toml").read_text().replace("npz_crc.npz", "x.npz")
    (tmp_path / "x.toml").write_text(spec)
    assert len(load_spec(tmp_path / "x.toml").agents) == 10
