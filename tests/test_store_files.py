"""The plain zarr v3 arrays a store build writes without zarr
(:func:`symabs.engine.store_files.write_plain_array`): zarr itself is the oracle, its files
for the same array (``create_array(..., fill_value=nan, compressors=None)``) are compared
byte for byte, and zarr reads ours back."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.engine.store_files import write_plain_array

zarr = pytest.importorskip("zarr")


def _files(base: Path) -> dict[str, bytes]:
    out = {}
    for d, _, fs in os.walk(base):
        for f in fs:
            p = Path(d) / f
            out[str(p.relative_to(base))] = p.read_bytes()
    return out


@settings(max_examples=25, deadline=None)
@given(
    rows=st.integers(1, 40),
    n=st.sampled_from([0, 1, 2, 3]),
    per=st.integers(1, 16),
    seed=st.integers(0, 2**32 - 1),
)
def test_same_files_as_zarr(tmp_path_factory, rows, n, per, seed):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((rows, n) if n else (rows,))
    a[rng.random(a.shape) < 0.1] = np.inf  # unrealizable patterns hold eps = inf
    ours = tmp_path_factory.mktemp("ours")
    theirs = tmp_path_factory.mktemp("zarr")
    (ours / "zarr.json").write_text(
        json.dumps({"attributes": {}, "zarr_format": 3, "node_type": "group"})
    )
    write_plain_array(ours, "tables/7/delta", a, per)
    g = zarr.open_group(str(theirs), mode="w")
    chunks = (per, n) if n else (per,)
    g.create_array("tables/7/delta", data=a, chunks=chunks, fill_value=np.nan, compressors=None)
    mine, zs = _files(ours), _files(theirs)
    assert set(mine) == set(zs)
    for rel in zs:
        if rel.endswith("zarr.json"):
            assert json.loads(mine[rel]) == json.loads(zs[rel]), rel
        else:  # zarr pads the edge chunk with the fill value, NaN, as write_plain_array does
            assert mine[rel] == zs[rel], rel
    back = zarr.open_group(str(ours), mode="r")["tables/7/delta"][:]
    np.testing.assert_array_equal(back, a)


def test_store_reads_it_without_zarr(tmp_path):
    from symabs.engine.store_read import _plain, _RawArray

    a = np.arange(21.0).reshape(7, 3)
    write_plain_array(tmp_path, "t/delta", a, 4)
    meta = json.loads((tmp_path / "t" / "delta" / "zarr.json").read_text())
    assert _plain(meta)
    np.testing.assert_array_equal(_RawArray(str(tmp_path), "t/delta", meta)[:], a)
    np.testing.assert_array_equal(_RawArray(str(tmp_path), "t/delta", meta)[2:6], a[2:6])
