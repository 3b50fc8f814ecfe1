"""The files of a store (:mod:`symabs.engine.store`): what a build may replace, what a
reader may open, and the checksums that bind each chunk to its table.

A store is trusted only as far as it is checked (issue 24, red team 3):

* every chunk's values carry a sha256 (:func:`chunk_sha256`) bound to the spec, the table,
  its agents, the array and the chunk's index (:func:`table_key`), recorded in the store's
  attributes (themselves covered by their digest) and verified on every read: a changed
  value, byte order, fill value, chunk shape, or a chunk moved to another table is an
  error, never data.
* checksums beside the data prove nothing against whoever can write both, so each chunk's
  sha256 is also *signed* (:func:`chunk_tag`: HMAC-SHA256 with this user's key,
  :func:`symabs.core.signing.user_key`, over the spec's sha256, the table, its agents, the
  array, the chunk's index and the chunk's sha256), and so is the attributes' digest
  (:func:`attrs_tag`).  A store whose signatures do not verify is refused naming the file;
  one built by another user or machine is trusted only explicitly (``--trust-store``:
  :func:`symabs.engine.store.trust_store` reads every chunk against its sha256, recomputes
  :data:`symabs.engine.store.TRUST_SPOT_CHECKS` random rows per table from the stored spec
  and signs the store with this user's key; a sample can refute a store, never prove it).
* a reader opens only real directories and regular files of bounded size
  (:func:`check_tree`): a symlink, FIFO or device is refused before zarr opens anything.
* a build never deletes what it did not write: it builds into a new directory beside the
  target and swaps it in (:func:`swap_in`) only when the target is absent, empty, or a
  store holding nothing else (:func:`check_target`, :func:`foreign_entries`); two builds
  into one directory cannot interleave (:func:`build_lock`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import shutil
import stat
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError
from ..core.signals import signals_held
from ..core.signing import key_id, sign
from ..model.agent_classes import local_spec
from ..spec.model import Spec
from ..theory.design import Design
from .transys import AgentAbstraction

__all__ = [
    "FORMAT",
    "MAX_STORE_FILE",
    "chunk_sha256",
    "chunk_tag",
    "attrs_tag",
    "table_key",
    "is_store",
    "foreign_entries",
    "check_target",
    "check_tree",
    "swap_in",
    "remove_build",
    "remove_stale_builds",
    "build_lock",
    "spec_digest",
    "spec_sections",
    "local_abstraction",
    "write_plain_array",
    "create_plain_array",
    "write_plain_chunk",
    "integration_record",
    "integration_mismatch",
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


def chunk_tag(key: bytes, tkey: str, name: str, chunk: int, sha256: str) -> str:
    """HMAC-SHA256 with ``key`` of one chunk: its table (:func:`table_key`: the spec's
    sha256, the table, its agents, its kind), array, index and the sha256 of its values
    (:func:`chunk_sha256`, which covers the chunk's bytes)."""
    return sign(key, "symabs-store chunk", tkey, name, str(int(chunk)), sha256)


def attrs_tag(key: bytes, digest: str) -> str:
    """HMAC-SHA256 with ``key`` of a store's attributes (their sha256 ``digest``: the spec
    text, the design, the tables, their counts, checksums and chunk tags)."""
    return sign(key, "symabs-store attributes", digest)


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
    :func:`check_target`) is renamed aside and removed only after the rename; a SIGTERM or
    SIGINT between the two renames waits for the second (review r9: it left no store at
    ``final`` and deleted the new one)."""
    if os.path.lexists(final):
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        with signals_held():  # both renames or neither: a SIGTERM/SIGINT waits for them
            os.rename(final, old / "store")
            try:
                os.rename(new, final)
            except BaseException:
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


# -- shared by the build (:mod:`symabs.engine.store`) and the reader (store_read) ---------
def _zarr():
    try:
        import zarr
    except ImportError as exc:  # pragma: no cover - zarr is in the test and dist extras
        raise SpecError("--store", None, "the store needs zarr: pip install symabs[dist]") from exc
    return zarr


_GROUP_META = {"attributes": {}, "zarr_format": 3, "node_type": "group"}
#: A plain array's codecs and chunk keys (zarr v3 defaults without compression): what
#: :func:`write_plain_array` writes and :class:`symabs.engine.store_read.Store` reads
#: without zarr.
_PLAIN_CODECS = [{"name": "bytes", "configuration": {"endian": "little"}}]
_PLAIN_KEYS = {"name": "default", "configuration": {"separator": "/"}}


def _plain_meta(shape: tuple[int, ...], chunks: tuple[int, ...]) -> dict[str, Any]:
    """The zarr.json of a plain float64 array (what ``zarr`` 3 writes for
    ``create_array(..., fill_value=nan, compressors=None)``; read back without zarr by
    :class:`symabs.engine.store_read.Store`)."""
    return {
        "shape": list(shape),
        "data_type": "float64",
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": list(chunks)}},
        "chunk_key_encoding": _PLAIN_KEYS,
        "fill_value": "NaN",
        "codecs": _PLAIN_CODECS,
        "attributes": {},
        "zarr_format": 3,
        "node_type": "array",
        "storage_transformers": [],
    }


def write_plain_array(base: str | Path, rel: str, data: np.ndarray, rows_per_chunk: int) -> None:
    """Write ``data`` (R,) or (R, n) float64 as the plain zarr v3 array ``rel`` of the group
    at ``base`` (:func:`create_plain_array`, then :func:`write_plain_chunk` for each chunk
    of ``rows_per_chunk`` rows, the last padded with NaN, the fill value).  The same files
    ``zarr`` writes (zarr reads them, ``tests/test_store_files.py``), without its per-array
    overhead (2 ms a call: 4 of a 1,000-table build's 12 s)."""
    a = np.ascontiguousarray(data, dtype="<f8")
    arr = create_plain_array(base, rel, a.shape, rows_per_chunk)
    ch = int(rows_per_chunk)
    for c in range(-(-len(a) // ch) if len(a) else 0):
        write_plain_chunk(arr, c, a[c * ch : (c + 1) * ch], ch)


def create_plain_array(
    base: str | Path, rel: str, shape: tuple[int, ...], rows_per_chunk: int
) -> Path:
    """The directories and metadata of the plain float64 array ``rel`` of shape ``shape``
    in the group at ``base`` (and the zarr.json of any group on the way that has none); its
    directory.  Idempotent: made again (a task that Dask runs again after its worker died,
    or a second copy of it) it writes the same bytes, and it never refuses an array that
    exists (zarr's ``create_array`` did: ``ContainsArrayError``, review rsb)."""
    chunks = (int(rows_per_chunk), *(int(k) for k in shape[1:]))
    parts = rel.split("/")
    here = Path(base)
    for p in parts[:-1]:
        here = here / p
        here.mkdir(exist_ok=True)  # not parents: a removed build directory is not made again
        meta = here / "zarr.json"
        if not meta.exists():
            meta.write_text(json.dumps(_GROUP_META, indent=2), encoding="utf-8")
    arr = here / parts[-1]
    arr.mkdir(exist_ok=True)
    (arr / "c").mkdir(exist_ok=True)
    meta_text = json.dumps(_plain_meta(tuple(int(k) for k in shape), chunks), indent=2)
    (arr / "zarr.json").write_text(meta_text, encoding="utf-8")
    return arr


def write_plain_chunk(arr: Path, c: int, block: np.ndarray, rows_per_chunk: int) -> None:
    """Chunk ``c`` of the plain array whose directory is ``arr`` (:func:`create_plain_array`):
    ``block``'s rows as little-endian float64, padded with NaN to ``rows_per_chunk`` rows.
    Written again (a task run again) it is the same bytes.  Written to a random temporary
    name (its mode as the umask gives, not mkstemp's 0600), then renamed over the chunk
    (``os.replace``): a reader, or a second copy of the same task that Dask runs at once
    after presuming a worker dead, sees the whole chunk or none, and a copy killed while it
    writes leaves the chunk as it was and, unless SIGKILLed, no temporary file (review
    rsbf M1: an in-place rewrite emptied a finished chunk, 9 kills in 10)."""
    block = np.ascontiguousarray(block, dtype="<f8")
    if len(block) < rows_per_chunk:
        pad = np.full((rows_per_chunk - len(block), *block.shape[1:]), np.nan, dtype="<f8")
        block = np.concatenate([block, pad])
    f = arr / "c" / str(c)
    if block.ndim == 2:
        f.mkdir(exist_ok=True)
        f = f / "0"
    tmp = f.with_name(f".{f.name}.tmp-{uuid.uuid4().hex}")  # not mkstemp: its mode is 0600
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)  # umask's
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(block.tobytes())
        os.replace(tmp, f)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)  # a write cut short (an error, a signal) leaves no temporary file
        raise


def spec_sections(spec: Spec) -> dict[str, str]:
    """sha256 of each section of :meth:`~symabs.spec.model.Spec.to_dict`: what the spec
    says, not how its text is written.  A store keeps the text; a Spec object whose sections
    differ from its text's is refused by a build (:func:`symabs.engine.store.build_store`)
    and by :meth:`~symabs.engine.store_read.Store.check_spec`."""
    return {
        k: hashlib.sha256(json.dumps(v, sort_keys=True, default=str).encode()).hexdigest()
        for k, v in spec.to_dict().items()
    }


def spec_digest(text: str, arrays: Any = None) -> str:
    """sha256 of the spec text (and of the CSR arrays of a [network] spec)."""
    h = hashlib.sha256(text.encode())
    for a in arrays or ():
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _arrays(spec: Spec) -> tuple[np.ndarray, np.ndarray] | None:
    return None if spec.network is None else (spec.network.indptr, spec.network.indices)


def local_abstraction(spec: Spec, D: Design, agent: str) -> AgentAbstraction:
    """TS_i of ``agent`` built on its sub-network (radius m + 1,
    :func:`symabs.model.agent_classes.local_spec`) with the whole network's design."""
    sub = local_spec(spec, agent, D.parameters.m + 1)
    return AgentAbstraction(dataclasses.replace(D, spec=sub), agent)


def integration_record(ab: AgentAbstraction) -> dict[str, Any]:
    """How a table's rows were integrated (recorded per table in the store): the coarse
    tiers (RK4 steps, defect sub-intervals, halvings, event bits) and the tight tier's
    steps.  Rows recomputed by a symabs whose integration differs are not equal bit for bit
    (the event location changed 966 of 4,000 agent-4 rows), and a reader says so instead of
    calling the store forged."""
    return {"tiers": [list(t) for t in ab.tiers], "steps": int(ab.steps)}


def integration_mismatch(entry: dict[str, Any], ab: AgentAbstraction) -> str | None:
    """Why a stored table's rows may differ from this symabs's honestly: its integration
    record is another (or absent: a store built before it was recorded), else None."""
    have = integration_record(ab)
    got = entry.get("integration")
    if got is None:
        return (
            "the store records no integration settings (built by an older symabs, whose rows "
            f"this version does not reproduce); rebuild it (this version: tiers {have['tiers']})"
        )
    if got != have:
        return (
            f"the store was built with tiers {got.get('tiers')} and {got.get('steps')} tight "
            f"steps, this symabs integrates with tiers {have['tiers']} and {have['steps']}; "
            "rebuild it"
        )
    return None


def _sign_into(root: Any, attrs: dict[str, Any], key: bytes, keep_tags: bool = False) -> None:
    """Sign every chunk of every table and the attributes with ``key``, and write them.
    With ``keep_tags`` a table's chunk tags already there (``hmac``: a build's, computed
    with this ``key`` as its batches arrived, :func:`symabs.engine.store_finish.take_batch`)
    are kept; otherwise (a store re-signed by ``trust_store``) every tag is computed."""
    for t in attrs["tables"]:
        if keep_tags and "hmac" in t:
            continue
        tkey = table_key(attrs["spec_sha256"], t)
        t["hmac"] = {
            n: [chunk_tag(key, tkey, n, c, sha) for c, sha in enumerate(shas)]
            for n, shas in t["sha256"].items()
        }
    attrs = {**attrs, "key_id": key_id(key)}
    digest = _digest(attrs)
    new = {**attrs, "digest": digest, "signature": attrs_tag(key, digest)}
    base = getattr(root.store, "root", None)
    if not isinstance(base, Path):  # not a local directory: let zarr write them
        root.attrs.update(new)
        return
    # one write of the group's zarr.json as zarr writes it (zarr's update rewrote the file
    # once per key: 0.4 s of a 1,000-table build)
    meta_path = base / "zarr.json"
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    meta["attributes"] = {**meta.get("attributes", {}), **new}
    tmp = meta_path.with_name(".zarr.json.new")
    tmp.write_text(json.dumps(meta), encoding="utf-8")  # the C encoder: indent=2 took 0.1 s
    os.replace(tmp, meta_path)


def _design_json(D: Design) -> dict[str, Any]:
    return json.loads(
        json.dumps(
            {
                "theorem": D.theorem,
                "dt": str(D.dt),
                "dmax": str(D.dmax),
                "m": D.parameters.m,
                "grid": D.required_grid().to_json(),
            }
        )
    )


def _digest(attrs: dict[str, Any]) -> str:
    """sha256 of the attributes (a hand edit of any of them is detected on opening)."""
    body = {k: attrs[k] for k in sorted(attrs) if k not in ("digest", "signature")}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def remove_build(tmp: Path, tries: int = 40) -> None:
    """Remove a failed or stopped build's directory, renamed first (``.removing-``): a task
    of the build that a cluster started just as the client stopped it
    (:func:`symabs.engine.store_worker.stop_build` saw it not yet running) then finds no
    directory to write into, and since its writes never make a missing parent
    (:func:`write_plain_array`), it cannot make the build's
    directory again; a file it was writing at the rename lands in the renamed directory,
    removed again until it is gone (``tries`` times, 25 ms more each time: under load a
    directory was left, with the files of such a task, beside an ``rmtree`` that ignored
    the errors of the files it no longer found)."""
    if not os.path.lexists(tmp):
        return
    trash = tmp.with_name(tmp.name.replace(".building-", ".removing-", 1))
    try:
        os.rename(tmp, trash)
    except OSError:  # e.g. the name is taken: remove it where it is
        trash = tmp
    for k in range(tries):
        shutil.rmtree(trash, ignore_errors=True)
        if not os.path.lexists(trash):
            return
        time.sleep(0.025 * (k + 1))


def remove_stale_builds(final: Path) -> list[str]:
    """Remove what builds into ``final`` that ended without their cleanup left beside it (a
    SIGKILL, the out-of-memory killer, a power cut): the directories ``.<name>.building-*``
    and ``.<name>.removing-*`` (:func:`remove_build`).  Called with the build's lock held
    (:func:`build_lock`: no other build into ``final`` runs), so none of them is in use.
    Only real directories of this user are touched; ``.<name>.old-*`` (the old store during
    :func:`swap_in`) is left: after a kill between its two renames it holds the only copy of
    the store.  Returns the names removed."""
    gone: list[str] = []
    prefixes = (f".{final.name}.building-", f".{final.name}.removing-")
    for entry in sorted(final.parent.iterdir()) if final.parent.is_dir() else []:
        if not entry.name.startswith(prefixes):
            continue
        st = os.lstat(entry)
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
            continue
        remove_build(entry)
        gone.append(entry.name)
    return gone
