"""The files of a store (:mod:`symabs.engine.store`): what a build may replace, what a
reader may open, and the checksums that bind each chunk to its table.

A store is trusted only as far as it is checked (issue 24, red team 3):

* every chunk's values carry a sha256 (:func:`chunk_sha256`) bound to the spec, the table,
  its agents, the array and the chunk's index (:func:`table_key`), recorded in the store's
  attributes (themselves covered by their digest) and verified on every read: a changed
  value, byte order, fill value, chunk shape, or a chunk moved to another table is an
  error, never data.  (Without a secret key a forger can recompute every checksum and the
  digest; :func:`symabs.engine.store.spot_check` recomputes a few random rows from the
  stored spec on opening, which refutes a forged spec but cannot prove a store honest.)
* a reader opens only real directories and regular files of bounded size
  (:func:`check_tree`): a symlink, FIFO or device is refused before zarr opens anything.
* a build never deletes what it did not write: it builds into a new directory beside the
  target and swaps it in (:func:`swap_in`) only when the target is absent, empty, or a
  store holding nothing else (:func:`check_target`, :func:`foreign_entries`); two builds
  into one directory cannot interleave (:func:`build_lock`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError

__all__ = [
    "FORMAT",
    "MAX_STORE_FILE",
    "chunk_sha256",
    "table_key",
    "is_store",
    "foreign_entries",
    "check_target",
    "check_tree",
    "swap_in",
    "build_lock",
]

FORMAT = "symabs-store/1"


def table_key(spec_sha256: str, entry: dict[str, Any]) -> str:
    """What a table's chunk checksums are bound to: the spec's sha256, the table's id, its
    agents and its kind (a chunk moved to another table, agent or spec does not match)."""
    return f"{spec_sha256}|{entry['table']}|{','.join(entry['agents'])}|{entry['kind']}"


def chunk_sha256(key: str, name: str, chunk: int, values: np.ndarray) -> str:
    """sha256 of one chunk's values (little-endian float64, C order) bound to its table
    (:func:`table_key`), array and index: a changed value, dtype, byte order, fill value,
    chunk shape or a moved chunk gives another digest."""
    h = hashlib.sha256(f"{key}|{name}|{chunk}|{values.shape}|".encode())
    h.update(np.ascontiguousarray(values, dtype="<f8").tobytes())
    return h.hexdigest()


def is_store(path: str | Path) -> bool:
    """True iff ``path`` holds a symabs store (its zarr.json names the format)."""
    try:
        meta = json.loads((Path(path) / "zarr.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and (meta.get("attributes") or {}).get("format") == FORMAT


#: What a store holds at its top level (anything else is another's data).
_STORE_ENTRIES = {"zarr.json", "network", "tables"}


def foreign_entries(path: Path, limit: int = 5) -> list[str]:
    """Entries of the directory ``path`` that a store build does not write (at most
    ``limit``): anything beside zarr.json, network/ and tables/, and in tables/ anything
    but numbered tables of delta/center/eps arrays (their zarr.json and chunks)."""
    out: list[str] = []
    for e in sorted(os.listdir(path)):
        if e not in _STORE_ENTRIES:
            out.append(e)
    tables = path / "tables"
    if tables.is_dir() and not tables.is_symlink():
        for t in sorted(os.listdir(tables)):
            tdir = tables / t
            if t == "zarr.json":
                continue
            if not t.isdigit() or not tdir.is_dir():
                out.append(f"tables/{t}")
                continue
            extra = set(os.listdir(tdir)) - {"zarr.json", "delta", "center", "eps"}
            out += [f"tables/{t}/{x}" for x in sorted(extra)]
    return out[:limit]


def check_target(path: Path) -> None:
    """``path`` may receive a store: absent, an empty directory, or a symabs store holding
    nothing else (:func:`foreign_entries`); a build never deletes what it did not write."""
    if not os.path.lexists(path):
        return
    if path.is_symlink() or not path.is_dir():
        raise SpecError("--store", str(path), "exists and is not a directory")
    if not any(path.iterdir()):
        return
    if not is_store(path):
        raise SpecError(
            "--store",
            str(path),
            "a non-empty directory that is not a symabs store (it would be overwritten)",
        )
    extra = foreign_entries(path)
    if extra:
        raise SpecError(
            "--store",
            str(path),
            f"the store holds files it did not write ({', '.join(extra)}): move them out, "
            "or build into a new directory (a rebuild would delete them)",
        )
    check_tree(path)


def swap_in(new: Path, final: Path) -> None:
    """Put the complete store ``new`` at ``final``: the old store (checked by
    :func:`check_target`) is renamed aside and removed only after the rename."""
    if os.path.lexists(final):
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        os.rename(final, old / "store")
        try:
            os.rename(new, final)
        except OSError:
            os.rename(old / "store", final)  # put it back
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(new, final)


@contextlib.contextmanager
def build_lock(final: Path):
    """An exclusive lock of the build into ``final``: the file ``.<name>.lock`` beside it,
    held with ``flock`` for the whole build (released when the process ends in any way).
    A second build into the same directory is refused at once (exit 2)."""
    import fcntl

    lock = final.parent / f".{final.name}.lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    except OSError as exc:
        raise SpecError("--store", str(final), f"cannot create its lock {lock} ({exc})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SpecError(
                "--store",
                str(final),
                f"another build into this store is running (it holds {lock}); wait for it",
            ) from None
        yield
    finally:
        os.close(fd)  # releases the lock


def check_tree(path: Path) -> None:
    """Every entry of the store at ``path`` is a real directory or a regular file no larger
    than :data:`MAX_STORE_FILE` (a symlink, FIFO, device or socket is refused: reading one
    could hang, read without end, or read outside the store)."""
    for top, dirs, files in os.walk(path, followlinks=False):
        for name in dirs + files:
            p = os.path.join(top, name)
            st = os.lstat(p)
            if stat.S_ISDIR(st.st_mode):
                continue
            if not stat.S_ISREG(st.st_mode):
                kind = _KINDS.get(stat.S_IFMT(st.st_mode), "special file")
                raise SpecError("--store", str(path), f"{p} is a {kind}, not a regular file")
            if st.st_size > MAX_STORE_FILE:
                raise SpecError(
                    "--store",
                    str(path),
                    f"{p} has {st.st_size:,} bytes, above the {MAX_STORE_FILE:,} of any "
                    "file a build writes",
                )


MAX_STORE_FILE = 256 * 2**20  #: bytes of one file of a store (a chunk is <= 2 MiB for n = 3)
_KINDS = {
    stat.S_IFLNK: "symbolic link",
    stat.S_IFIFO: "FIFO",
    stat.S_IFCHR: "character device",
    stat.S_IFBLK: "block device",
    stat.S_IFSOCK: "socket",
}
