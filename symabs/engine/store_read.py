"""Reading a store (:mod:`symabs.engine.store`): :class:`Store` answers Post_i from the stored
rows, a chunk at a time, every chunk checked against its sha256 and its signature
(:mod:`symabs.engine.store_files`); :func:`trust_store` checks a store built by another
user or machine and signs it with this user's key."""

from __future__ import annotations

import dataclasses
import hmac
import json
import os
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..core.display import one_line
from ..core.errors import SpecError, SymabsError
from ..core.signing import key_id, user_key
from ..spec.model import Spec
from ..spec.parse import parse_spec
from ..theory.design import design
from .pattern_table import PatternTable
from .store_files import (
    _PLAIN_CODECS,
    _PLAIN_KEYS,
    FORMAT,
    _arrays,
    _design_json,
    _digest,
    _sign_into,
    _zarr,
    attrs_tag,
    check_tree,
    chunk_sha256,
    chunk_tag,
    integration_mismatch,
    local_abstraction,
    spec_digest,
    spec_sections,
    table_key,
)
from .transys import AgentAbstraction

__all__ = ["Store", "open_store", "trust_store", "TrustReport", "spot_check", "TRUST_SPOT_CHECKS"]

CACHED_CHUNKS = 8  #: chunks kept per stored array when reading (<= 8 MiB for n = 2)


class _Rows:
    """Rows of a zarr array read on demand, a chunk at a time, with the last
    :data:`CACHED_CHUNKS` chunks kept (so that Post_i of one configuration after another is
    a numpy lookup, not a read; memory stays bounded by the cache)."""

    def __init__(
        self,
        arr: Any,
        key: str,
        name: str,
        sums: Sequence[str],
        store: str = "",
        tags: tuple[bytes, Sequence[str]] | None = None,
    ) -> None:
        self.arr, self.key, self.name, self.sums = arr, key, name, list(sums)
        self.tags = tags  # (this user's key, a tag per chunk), or None: sha256 only
        self.where = f"{store}/{arr.path}" if store else str(arr.path)  # named in errors
        self.shape = arr.shape
        self.chunk = int(arr.chunks[0])
        self._chunks: OrderedDict[int, np.ndarray] = OrderedDict()
        if len(self.sums) != -(-int(self.shape[0]) // self.chunk) or (
            tags is not None and len(tags[1]) != len(self.sums)
        ):
            why = f"{len(self.sums)} checksums for {arr.nchunks} chunks"
            raise SpecError("--store", self.where, f"damaged table ({why})")

    def __len__(self) -> int:
        return int(self.shape[0])

    def _chunk(self, c: int) -> np.ndarray:
        got = self._chunks.get(c)
        if got is None:
            try:
                got = np.asarray(self.arr[c * self.chunk : (c + 1) * self.chunk])
            except Exception as exc:
                where = self.where
                raise SpecError("--store", where, f"damaged chunk {c} ({exc})") from None
            if np.isnan(got).any():  # never written (NaN fill) or damaged: never data
                raise SpecError("--store", self.where, f"chunk {c} is missing or incomplete")
            sha = chunk_sha256(self.key, self.name, c, got)
            if sha != self.sums[c]:
                raise SpecError(
                    "--store",
                    self.where,
                    f"chunk {c} does not match its checksum (changed after the build, or "
                    "damaged): its values are not used",
                )
            if self.tags is not None:
                tag = chunk_tag(self.tags[0], self.key, self.name, c, sha)
                if not hmac.compare_digest(str(self.tags[1][c]), tag):
                    raise SpecError(
                        "--store",
                        f"{self.where}/c/{c}",
                        "the chunk's signature does not verify with this user's key "
                        "(changed after the build): its values are not used",
                    )
            # a build writes eps = +inf for a pattern without a proven ball (it blocks every
            # configuration: engine/pattern_table.py); nothing else is ever infinite
            bad = (got < 0).any() if self.name == "eps" else not np.isfinite(got).all()
            if bad:
                why = f"chunk {c} holds values no build writes (infinite, or a negative eps)"
                raise SpecError("--store", self.where, why)
            self._chunks[c] = got
            if len(self._chunks) > CACHED_CHUNKS:
                self._chunks.popitem(last=False)
        else:
            self._chunks.move_to_end(c)
        return got

    def check_chunk(self, c: int) -> None:
        """Read chunk ``c`` against its checksum (and signature), keeping nothing cached."""
        self._chunk(c)
        self._chunks.pop(c, None)

    check: Any = None  #: called with the row indices read (a store trusted by sampling)

    def __getitem__(self, k: Any) -> np.ndarray:
        k = np.asarray(k, dtype=np.int64)
        flat = k.reshape(-1)
        out = np.empty((len(flat),) + tuple(self.shape[1:]), dtype=self.arr.dtype)
        cid = flat // self.chunk
        for c in np.unique(cid).tolist():
            sel = cid == c
            out[sel] = self._chunk(c)[flat[sel] - c * self.chunk]
        if self.check is not None:
            self.check(flat)
        return out.reshape(k.shape + tuple(self.shape[1:]))


_DTYPES = {"float64": ("<f8", "NaN"), "int64": ("<i8", 0)}


def _plain(meta: dict[str, Any]) -> bool:
    """A zarr v3 array stored plain: float64 (fill NaN) or int64 (fill 0), little-endian
    bytes, no compression, regular chunks, default chunk keys.  Its chunk files are read
    without zarr (:class:`_RawArray`); anything else goes through zarr."""
    grid = meta.get("chunk_grid") or {}
    dt = _DTYPES.get(str(meta.get("data_type")))
    return (
        meta.get("zarr_format") == 3
        and meta.get("node_type") == "array"
        and dt is not None
        and meta.get("fill_value") == dt[1]
        and meta.get("codecs") == _PLAIN_CODECS
        and meta.get("chunk_key_encoding") == _PLAIN_KEYS
        and not meta.get("storage_transformers")
        and grid.get("name") == "regular"
        and len(grid["configuration"]["chunk_shape"]) == len(meta["shape"]) in (1, 2)
        and (len(meta["shape"]) == 1 or grid["configuration"]["chunk_shape"][1] == meta["shape"][1])
    )


def _root_attrs(path: str) -> dict[str, Any] | None:
    """The attributes of the zarr v3 group at ``path`` read from its zarr.json, or None."""
    try:
        meta = json.loads((Path(path) / "zarr.json").read_text())
    except (OSError, ValueError):
        return None
    ok = isinstance(meta, dict) and meta.get("zarr_format") == 3
    ok = ok and meta.get("node_type") == "group" and isinstance(meta.get("attributes"), dict)
    return dict(meta["attributes"]) if ok else None


class _RawArray:
    """A plain zarr v3 array (:func:`_plain`) read chunk by chunk with numpy: a chunk file is
    exactly ``prod(chunk_shape)`` little-endian values (edge chunks padded); a missing one
    reads as the fill value (NaN: never data), a file of another size is damaged."""

    def __init__(self, base: str, rel: str, meta: dict[str, Any]) -> None:
        self.path = rel
        self.shape = tuple(int(x) for x in meta["shape"])
        self.chunks = tuple(int(x) for x in meta["chunk_grid"]["configuration"]["chunk_shape"])
        dt, fill = _DTYPES[meta["data_type"]]
        self.dtype, self.fill = np.dtype(dt), (np.nan if fill == "NaN" else 0)
        self._dir = os.path.join(base, rel, "c")
        self.nchunks = -(-self.shape[0] // max(self.chunks[0], 1))

    def _read(self, c: int) -> np.ndarray:
        rel = [str(c)] + (["0"] if len(self.shape) == 2 else [])
        f = os.path.join(self._dir, *rel)
        want = int(np.prod(self.chunks)) * 8
        try:
            fd = os.open(f, os.O_RDONLY | os.O_NOFOLLOW)
        except FileNotFoundError:
            return np.full(self.chunks, self.fill, dtype=self.dtype)
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(want + 1)
        if len(data) != want:
            raise ValueError(f"{f} has {len(data)} bytes, not {want}")
        return np.frombuffer(data, dtype=self.dtype).reshape(self.chunks)

    def __getitem__(self, k: slice) -> np.ndarray:
        start, stop, step = k.indices(self.shape[0])
        if step != 1:
            raise ValueError("a step is not supported")
        ch = self.chunks[0]
        parts = [self._read(c) for c in range(start // ch, -(-stop // ch))]
        if not parts:
            return np.empty((0, *self.shape[1:]), dtype=self.dtype)
        out = np.concatenate(parts)
        off = (start // ch) * ch
        return out[start - off : stop - off]


class Store:
    """A store opened for reading (:func:`open_store`)."""

    def __repr__(self) -> str:
        return one_line("Store", [self.path, f"{len(self.tables):,} agents", repr(self.spec)])

    def __init__(self, path: str, trust: bool = False) -> None:
        self.path = path
        check_tree(Path(path))  # no symlink, FIFO or device is ever opened
        self._root: Any = None
        attrs = _root_attrs(path)
        if attrs is None:  # not a plain zarr v3 group: let zarr read it
            attrs = dict(self.root.attrs)
        if attrs.get("format") != FORMAT:
            raise SpecError("--store", path, f"not a symabs store (format {FORMAT!r} expected)")
        if attrs.get("digest") != _digest(attrs):
            raise SpecError("--store", path, "its attributes were changed after the build")
        key = user_key()
        self.signed = hmac.compare_digest(
            str(attrs.get("signature")), attrs_tag(key, attrs["digest"])
        )
        if not self.signed and not trust:
            mine, theirs = key_id(key), attrs.get("key_id")
            why = (
                f"it was signed with another key ({theirs}; this user's is {mine}): built by "
                "another user or on another machine, or re-signed by someone else"
                if isinstance(theirs, str) and theirs != mine
                else "changed after the build, or damaged"
            )
            raise SpecError(
                "--store",
                f"{path}/zarr.json",
                f"its signature does not verify with this user's key: {why}; its data are "
                "not used (a store built elsewhere: --trust-store checks it and signs it, "
                "docs/cluster.md)",
            )
        self.key = key if self.signed else None  # None: trusted on sha256 and samples only
        self.recomputed = 0  # rows recomputed by spot_check
        self.attrs = attrs
        arrays = None
        if os.path.isdir(os.path.join(path, "network")):
            arrays = tuple(np.asarray(self.array(f"network/{k}")[:]) for k in ("indptr", "indices"))
        if spec_digest(attrs["spec_text"], arrays) != attrs["spec_sha256"]:
            raise SpecError("--store", path, "the stored spec does not match its sha256")
        self.spec = parse_spec(attrs["spec_text"], source=f"{path} (stored)", network_arrays=arrays)
        self.design = design(self.spec)
        if _design_json(self.design) != attrs["design"]:
            raise SpecError("--store", path, "the stored design differs from the spec's design")
        self.tables = {a: t for t in attrs["tables"] for a in t["agents"]}

    @property
    def root(self) -> Any:
        """The zarr group (opened on first use: reading a plain store needs no zarr)."""
        if self._root is None:
            self._root = _zarr().open_group(self.path, mode="r")
        return self._root

    def array(self, rel: str) -> Any:
        """The array at ``rel``: read directly when it is stored plain (:func:`_plain`: what
        :func:`symabs.engine.store.build_store` writes), else through zarr."""
        try:
            meta = json.loads((Path(self.path) / rel / "zarr.json").read_text())
        except (OSError, ValueError):
            meta = None
        if isinstance(meta, dict) and _plain(meta):
            return _RawArray(self.path, rel, meta)
        return self.root[rel]

    def check_spec_file(self, path: str | Path) -> None:
        """Refuse a store built from another spec than the file ``path``: a file whose text
        is the stored text (same sha256, a spec without network arrays) needs no parsing;
        any other is parsed (:func:`symabs.spec.parse.load_spec`) and compared."""
        from ..spec.parse import load_spec

        try:
            text = Path(path).read_bytes().decode("utf-8")
        except (OSError, UnicodeDecodeError, ValueError):
            text = None
        if text is not None and spec_digest(text) == self.attrs["spec_sha256"]:
            if self.spec.network is None:
                return
        self.check_spec(load_spec(path))

    def check_spec(self, spec: Spec) -> None:
        """Refuse a store built from another spec (another text, or a Spec object whose
        sections are not what its text says: :func:`~symabs.engine.store_files.spec_sections`)."""
        if spec_digest(spec.text, _arrays(spec)) != self.attrs["spec_sha256"]:
            raise SpecError("--store", self.path, "the store was built from another spec")
        if spec_sections(spec) != spec_sections(self.spec):
            raise SpecError(
                "--store",
                self.path,
                "the given Spec's sections are not what its text (the stored text) says",
            )

    def table_info(self, agent: str) -> dict[str, Any]:
        if agent not in self.tables:
            why = self.attrs.get("refused", {}).get(agent, "not built")
            raise SpecError("--agent", agent, f"not in the store ({why})")
        return self.tables[agent]

    def abstraction(self, agent: str, spot: int = 0) -> AgentAbstraction:
        """TS_i of ``agent`` whose endpoints and margins are read from the store (a store
        not signed by this user, opened with ``trust``: ``spot`` rows recomputed first,
        default :data:`TRUST_SPOT_CHECKS`)."""
        spot = spot or TRUST_SPOT_CHECKS
        t = self.table_info(agent)
        if self.spec.network is None:  # the whole design: the closed loop reads every agent
            ab = AgentAbstraction(self.design, agent)
        else:
            ab = local_abstraction(self.spec, self.design, agent)
        rows = self._rows(t, ab.grid.dimension)
        vname = "delta" if t["kind"] == "patterns" else "center"
        if self.key is None:  # not signed by this user: recompute a sample first
            self.recomputed += spot_check(ab, t, rows[vname], rows["eps"], self.path, spot)
        elif self.attrs.get("trusted"):  # trusted by sampling: the rows read are checked too
            rows["eps"].check = _ReadCheck(self, agent, t, rows[vname], rows["eps"])
        if t["kind"] == "patterns":
            spans, shift = tuple(t["spans"]), np.array(t["shift"], dtype=np.int64)
            oi = ab.integrator
            assert oi is not None  # a pattern table: translation-invariant dynamics
            # rows read on demand: indexed like the in-memory arrays the table holds
            delta, eps_ = cast(np.ndarray, rows["delta"]), cast(np.ndarray, rows["eps"])
            table = PatternTable(oi, ab.rule, delta, eps_, spans, shift)
            ab.use_table(table)
        else:
            center, eps = rows["center"], rows["eps"]
            counts = (ab.grid.n_cells,) * ab.n_members

            def endpoints(configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                flat = ab.grid.ravel(np.asarray(configs, dtype=np.int64))
                idx = np.ravel_multi_index(tuple(flat.T), counts)
                return center[idx], eps[idx]

            ab.use_endpoints(endpoints)
        return ab

    def check_every_chunk(self) -> int:
        """Every chunk of every table read against its sha256 (and, when the store is
        signed by this user, its signature; :class:`_Rows`), nothing kept; their number
        (:func:`trust_store`)."""
        chunks = 0
        for t in self.attrs["tables"]:
            for r in self._rows(t, int(t["dimension"])).values():
                for c in range(len(r.sums)):
                    r.check_chunk(c)
                chunks += len(r.sums)
        return chunks

    def _rows(self, t: dict[str, Any], n: int) -> dict[str, _Rows]:
        """The checked readers of table ``t``'s two arrays (rows of dimension ``n``)."""
        vname = "delta" if t["kind"] == "patterns" else "center"
        try:
            g = {
                a: self.array(f"tables/{t['table']}/{a}")
                for a in (vname, "eps")
                if os.path.isdir(os.path.join(self.path, "tables", t["table"], a))
            }
            vec = g[vname]
            ok = vec.shape == (t["rows"], n) and g["eps"].shape == (t["rows"],)
            ok = ok and vec.dtype == np.float64 and g["eps"].dtype == np.float64
        except Exception as exc:
            why = f"table {t['table']} is damaged ({exc})"
            raise SpecError("--store", self.path, why) from None
        if not ok:
            raise SpecError("--store", self.path, f"table {t['table']}: arrays of the wrong shape")
        key, sums = table_key(self.attrs["spec_sha256"], t), t.get("sha256") or {}
        tags = t.get("hmac") or {}
        if set(sums) != {vname, "eps"} or vec.chunks[0] != t.get("chunk"):
            raise SpecError(
                "--store",
                self.path,
                f"table {t['table']}: no chunk checksums (an older or edited store: rebuild it)",
            )
        if self.key is not None and set(tags) != set(sums):
            raise SpecError("--store", self.path, f"table {t['table']}: no chunk signatures")
        signed = {a: None if self.key is None else (self.key, tags[a]) for a in (vname, "eps")}
        return {a: _Rows(g[a], key, a, sums[a], self.path, signed[a]) for a in (vname, "eps")}

    def abstractions(self) -> dict[str, AgentAbstraction]:
        return {a: self.abstraction(a) for a in self.tables}

    def to_json(self) -> dict[str, Any]:
        return {
            "store": self.path,
            "format": FORMAT,
            "spec_sha256": self.attrs["spec_sha256"],
            "design": self.attrs["design"],
            "tables": [
                {k: v for k, v in t.items() if k not in ("spans", "shift")}
                for t in self.attrs["tables"]
            ],
            "refused": self.attrs.get("refused", {}),
        }


TRUST_SPOT_CHECKS = 64  #: rows of a table recomputed from the stored spec to trust a store


def spot_check(
    ab: AgentAbstraction,
    t: dict[str, Any],
    vec: Any,
    eps: Any,
    path: str,
    k: int = TRUST_SPOT_CHECKS,
) -> int:
    """Recompute ``k`` rows of a stored table, drawn at random (unpredictable to whoever
    wrote the store), from the stored spec with ``ab`` (not yet reading the store), and
    refuse the store unless every recomputed row equals the stored row bit for bit, centre
    (or offset) and eps: a build is deterministic (every path runs the same floating-point
    operations, docs/cluster.md), so an honest row is reproduced exactly, and then the stored
    ball is the fresh proven one, which contains the exact chi_i(dt)
    (``lemma:zero:deviation`` / Definition 3.4 of the paper's reference IVP).  A sample can
    refute a forgery of the sampled rows only: rows not drawn are not checked."""
    from .offset_patterns import pattern_offsets, realizable

    rng = np.random.default_rng(int.from_bytes(os.urandom(8), "little"))
    rows = int(t["rows"])
    if t["kind"] == "patterns":
        keys = rng.integers(0, rows, size=16 * k)
        spans, shift = tuple(t["spans"]), np.array(t["shift"], dtype=np.int64)
        rel = pattern_offsets(keys, spans, shift, ab.n_members, ab.grid.dimension)
        keep = np.flatnonzero(realizable(rel, ab.grid.counts))[:k]
        if not len(keep):
            return 0
        keys = keys[keep]
        fresh, fresh_eps = ab.offsets(rel[keep])
    else:
        keys = rng.integers(0, rows, size=k)
        fresh, fresh_eps = ab.endpoints(ab.configurations(keys))
    bad = _unequal_rows(vec[keys], eps[keys], fresh, fresh_eps)
    if len(bad) and (why := integration_mismatch(t, ab)) is not None:
        j = int(bad[0])
        raise SpecError(
            "--store",
            path,
            f"table {t['table']} (agent {ab.agent}): row {int(keys[j])} differs from the row "
            f"recomputed from the stored spec, and {why}",
        )
    if len(bad):
        j = int(bad[0])
        raise SpecError(
            "--store",
            path,
            f"table {t['table']} (agent {ab.agent}): row {int(keys[j])} differs from the row "
            f"recomputed from the stored spec (stored eps {float(eps[keys][j])!r}, recomputed "
            f"{float(fresh_eps[j])!r}; a build is deterministic, so an honest row is equal "
            f"bit for bit): not this spec's table, refused (a sample of {len(keys)} rows can "
            "refute a forgery of the sampled rows only)",
        )
    return len(keys)


def _unequal_rows(stored: Any, stored_eps: Any, fresh: Any, fresh_eps: Any) -> np.ndarray:
    """Indices of the rows whose stored (vector, eps) differ from the fresh ones in any bit
    (a NaN never equals; -0.0 and 0.0 differ: bits, not values, are compared)."""
    a = np.ascontiguousarray(stored, dtype="<f8").view("<u8")
    b = np.ascontiguousarray(fresh, dtype="<f8").view("<u8")
    ea = np.ascontiguousarray(stored_eps, dtype="<f8").view("<u8")
    eb = np.ascontiguousarray(fresh_eps, dtype="<f8").view("<u8")
    same = (a == b).reshape(len(ea), -1).all(axis=1) & (ea == eb)
    return np.flatnonzero(~same)


TRUST_READ_CHECKS = 4096  #: rows read from a store trusted by sampling recomputed, per table


class _ReadCheck:
    """For a store trusted by sampling (``--trust-store``: its ``trusted`` attribute): the
    first :data:`TRUST_READ_CHECKS` distinct rows each table is read at are recomputed from the
    stored spec with an abstraction that does not read the store, and must equal the stored
    rows bit for bit (so the stored ball is the fresh proven one: chi_i(dt) in B(c_s, eps_s));
    ``post`` reads a few rows, all of them checked.  Rows without a proven ball (eps = inf,
    patterns no configuration has) are never read as data."""

    def __init__(self, st: Store, agent: str, t: dict[str, Any], vec: Any, eps: Any) -> None:
        self.st, self.agent, self.t, self.vec, self.eps = st, agent, t, vec, eps
        self.seen: set[int] = set()
        self._fresh: AgentAbstraction | None = None

    def __call__(self, rows: np.ndarray) -> None:
        room = TRUST_READ_CHECKS - len(self.seen)
        new = [int(r) for r in np.unique(rows).tolist() if int(r) not in self.seen][: max(room, 0)]
        if not new:
            return
        self.seen.update(new)
        keys = np.array(new, dtype=np.int64)
        if self._fresh is None:
            spec, D = self.st.spec, self.st.design
            net = spec.network is not None
            self._fresh = (
                local_abstraction(spec, D, self.agent) if net else AgentAbstraction(D, self.agent)
            )
        ab, t = self._fresh, self.t
        check, self.eps.check = self.eps.check, None  # the reads below are not checked again
        try:
            stored, stored_eps = self.vec[keys], self.eps[keys]
        finally:
            self.eps.check = check
        if t["kind"] == "patterns":
            from .offset_patterns import pattern_offsets, realizable

            spans, shift = tuple(t["spans"]), np.array(t["shift"], dtype=np.int64)
            rel = pattern_offsets(keys, spans, shift, ab.n_members, ab.grid.dimension)
            ok = np.flatnonzero(realizable(rel, ab.grid.counts))
            keys, stored, stored_eps = keys[ok], stored[ok], stored_eps[ok]
            fresh, fresh_eps = ab.offsets(rel[ok]) if len(ok) else (stored, stored_eps)
        else:
            fresh, fresh_eps = ab.endpoints(ab.configurations(keys))
        bad = _unequal_rows(stored, stored_eps, fresh, fresh_eps)
        if len(bad) and (why := integration_mismatch(t, ab)) is not None:
            raise SpecError(
                "--store",
                self.st.path,
                f"table {t['table']} (agent {self.agent}): row {int(keys[int(bad[0])])} "
                f"differs from the row recomputed from the stored spec, and {why}",
            )
        if len(bad):
            j = int(bad[0])
            raise SpecError(
                "--store",
                self.st.path,
                f"table {t['table']} (agent {self.agent}): row {int(keys[j])}, read from a "
                "store trusted by sampling, differs from the row recomputed from the stored "
                "spec: its values are not used (the store is forged or damaged; rebuild it)",
            )


def open_store(path: str | Path, trust: bool = False) -> Store:
    """Open a store written by :func:`build_store`; a damaged, hand-edited or foreign-signed
    one is refused (:class:`~symabs.core.errors.SpecError` naming ``--store``).  With
    ``trust``, a store not signed by this user is checked and signed (:func:`trust_store`)."""
    p = Path(path)
    if trust:
        trust_store(p)
    return _opened(p, lambda: Store(str(p)))


def _opened(path: Path, make: Any) -> Any:
    """``make()`` on the store at ``path``: a path that is not a store (missing, an empty
    directory, a plain file) or a damaged one is a :class:`SpecError` naming ``--store``
    (exit 2), never an internal error."""
    if not (path / "zarr.json").is_file():
        raise SpecError("--store", str(path), "no zarr store there (zarr.json missing)")
    try:
        return make()
    except SymabsError:
        raise
    except Exception as exc:
        why = f"damaged store ({type(exc).__name__}: {exc})"
        raise SpecError("--store", str(path), why) from None


@dataclasses.dataclass
class TrustReport:
    """What :func:`trust_store` checked: the store, whether its signature already verified,
    the chunks read against their sha256, the rows recomputed, and whether it was signed."""

    path: str
    already_signed: bool
    chunks: int
    rows_recomputed: int
    signed: bool

    def __repr__(self) -> str:
        return one_line("TrustReport", [self.path, self.message()])

    def message(self) -> str:
        if self.already_signed:
            return (
                f"its signature verifies with this user's key, and its {self.chunks:,} "
                "chunks were read against their sha256 and signatures; nothing to trust"
            )
        return (
            f"trusted a store built elsewhere: {self.chunks:,} chunks read against their "
            f"sha256 and {self.rows_recomputed:,} rows recomputed from the stored spec, "
            f"each equal bit for bit to the stored row (a sample can refute a forgery of "
            f"the sampled rows only: the other rows are trusted on their checksums); "
            f"signed with this user's key"
        )


def trust_store(path: str | Path) -> TrustReport:
    """Trust a store built by another user or machine: check what can be checked without its
    builder's key and sign it with this user's (:mod:`symabs.engine.store_files`).

    Every chunk of every table is read against its sha256 (and for finite values, eps >= 0),
    :data:`TRUST_SPOT_CHECKS` random rows per table are recomputed from the stored spec and
    must equal the stored rows bit for bit (:func:`spot_check`), then every chunk and the
    attributes are signed with this user's key (the store is written: it must be writable).

    A store whose signature already verifies is left as it is, and every chunk is read
    against its sha256 and its signature: a chunk changed, truncated or removed since the
    build is refused now, not at the read that would meet it.  It costs one read of the
    store (the same reads as a foreign store's, without its recomputed rows: the
    signatures are this user's, so the rows are the build's); checking the signatures
    alone would read nothing, since the tags sign the checksums the attributes hold.
    """
    st = _opened(Path(path), lambda: Store(str(path), trust=True))
    if st.signed:
        return TrustReport(str(path), True, st.check_every_chunk(), 0, True)
    for t in st.attrs["tables"]:
        st.abstraction(t["agents"][0], TRUST_SPOT_CHECKS)  # recomputes the sample
    chunks = st.check_every_chunk()
    rows = st.recomputed
    attrs = {k: v for k, v in st.attrs.items() if k not in ("digest", "signature", "key_id")}
    attrs["trusted"] = {
        "by": "sampling",
        "rows_recomputed": rows,
        "builder": st.attrs.get("key_id"),
    }
    try:
        root = _zarr().open_group(str(path), mode="r+")
        _sign_into(root, attrs, user_key())
    except OSError as exc:
        why = f"checked, but it cannot be signed here ({exc}): copy it to a directory of yours"
        raise SpecError("--store", str(path), why) from None
    return TrustReport(str(path), False, chunks, rows, True)
