"""A chunked on-disk store (zarr) of every agent's transition system TS_i, built in process
or as Dask tasks (Definitions 3.4 and 3.16: per-agent abstractions over m-neighbour sets).

Layout of a store ``DIR`` (a zarr v3 group; every array chunked, read a chunk at a time)::

    DIR/                       attrs: format, symabs version, the spec text and its sha256,
                               the design (theorem, dt, d_max, grid), per table its agents,
                               members, spans, counts (transitions, dropped, blocking), eps_max
      network/indptr, indices  the neighbour lists of a [network] spec (CSR, int64)
      tables/<k>/delta, eps    translation-invariant agents: chi_i(dt) - x_{l_i,G} (P, n) and
                               its proven margin (P,) per offset pattern (mixed-radix key)
      tables/<k>/center, eps   other agents: chi_i(dt) (C, n) and margin (C,) per
                               configuration (lexicographic in the members' flat cells)

Agents with the same reference IVP up to renaming share one table
(:func:`symabs.engine.transys.shared_groups`).  Each table (or, for the general engine, each chunk
of configurations) is one task; a task carries the spec *text* (and the CSR arrays of a
``[network]`` spec), parses it on the worker with the restricted parser and writes its
arrays into the store itself: no closure or parsed expression is pickled.  The scheduler is
the caller's choice: in process (default), Dask's local process pool (``workers=N``), or a
running ``distributed`` cluster (``scheduler=ADDRESS``; the store must be on a file system
the workers share).  Every path computes the same floating-point operations, so the stored
arrays are equal bit for bit (tested with a ``distributed.LocalCluster``).

:class:`Store` answers Post_i of any configuration from the store
(:meth:`Store.abstraction` is a :class:`~symabs.engine.transys.AgentAbstraction` whose endpoints
come from the stored rows), so ``post``, ``table``, reachability and the planner read it
without loading it whole.

Integrity (:mod:`symabs.engine.store_files`): each table records a sha256 per chunk and
array, bound to the spec, the table and its agents, verified on every read; a reader opens
no symlink, FIFO or device; a build writes into a new directory beside ``DIR`` under a lock
and swaps it in, and refuses a ``DIR`` holding files it did not write.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..core.display import one_line
from ..core.errors import ResourceRefusal, SpecError, SymabsError
from ..core.scheduling import Runner
from ..model.agent_classes import local_spec
from ..spec.model import Spec
from ..spec.parse import parse_spec
from ..theory.design import Design, design
from .offset_patterns import offset_spans, pattern_seconds, realizable_patterns
from .pattern_table import (
    MEMORY_LIMIT,
    TIME_LIMIT_S,
    PatternTable,
)
from .store_files import (
    FORMAT,
    build_lock,
    check_target,
    check_tree,
    chunk_sha256,
    is_store,
    swap_in,
    table_key,
)
from .transys import AgentAbstraction, shared_groups

__all__ = [
    "build_store",
    "open_store",
    "is_store",
    "Store",
    "StoreBuild",
    "FORMAT",
    "CHUNK",
]

CHUNK = 65_536  #: rows per zarr chunk (and per task of the general engine)
CACHED_CHUNKS = 8  #: chunks kept per stored array when reading (<= 8 MiB for n = 2)


def _zarr():
    try:
        import zarr
    except ImportError as exc:  # pragma: no cover - zarr is in the test and dist extras
        raise SpecError("--store", None, "the store needs zarr: pip install symabs[dist]") from exc
    return zarr


def spec_digest(text: str, arrays: Any = None) -> str:
    """sha256 of the spec text (and of the CSR arrays of a [network] spec)."""
    h = hashlib.sha256(text.encode())
    for a in arrays or ():
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _arrays(spec: Spec) -> tuple[np.ndarray, np.ndarray] | None:
    return None if spec.network is None else (spec.network.indptr, spec.network.indices)


# -- the work of one task (runs in process or on any Dask worker) -------------------------
_WORKER: dict[str, tuple[Spec, Design]] = {}


def _load(text: str, arrays: Any) -> tuple[Spec, Design]:
    """Parse and design once per process (a worker keeps it for its later tasks)."""
    key = spec_digest(text, arrays)
    if key not in _WORKER:
        spec = parse_spec(text, source="<store>", network_arrays=arrays)
        _WORKER.clear()
        _WORKER[key] = (spec, design(spec))
    return _WORKER[key]


def local_abstraction(spec: Spec, D: Design, agent: str) -> AgentAbstraction:
    """TS_i of ``agent`` built on its sub-network (radius m + 1,
    :func:`symabs.model.agent_classes.local_spec`) with the whole network's design."""
    sub = local_spec(spec, agent, D.parameters.m + 1)
    return AgentAbstraction(dataclasses.replace(D, spec=sub), agent)


def build_task(job: dict[str, Any]) -> dict[str, Any]:
    """Build one table (or one chunk of configurations) and write it into the store."""
    t0 = time.perf_counter()
    spec, D = _load(job["spec_text"], job["arrays"])
    ab = local_abstraction(spec, D, job["agent"])
    root = _zarr().open_group(job["store"], mode="r+")
    key = job["key"]
    if job["kind"] == "patterns":
        pt = ab.patterns(time_limit_s=TIME_LIMIT_S * job.get("budget", 1.0))
        _create_arrays(root, job["table"], "patterns", *job["shape"])
        g = root[f"tables/{job['table']}"]
        g["delta"][:] = pt.delta
        g["eps"][:] = pt.eps
        tr, dr, bl = pt.count_transitions()
        eps_max = pt.eps_max
        ch = _chunk_rows(job["shape"][0])
        sums = {
            name: {
                str(c): chunk_sha256(key, name, c, a[c * ch : (c + 1) * ch])
                for c in range(-(-len(a) // ch))
            }
            for name, a in (("delta", pt.delta), ("eps", pt.eps))
        }
    else:
        from ..model.cells import ball_cells

        g = root[f"tables/{job['table']}"]
        s, e = job["rows"]
        ctr, eps = ab.endpoints(ab.configurations(np.arange(s, e)))
        g["center"][s:e] = ctr
        g["eps"][s:e] = eps
        ins, out = ball_cells(ab.grid, ctr, ab.radius_for(eps)).totals()
        tr, dr, bl = int(ins.sum()), int(out.sum()), int(np.count_nonzero(ins == 0))
        eps_max = float(np.max(eps, initial=0.0))
        c = s // CHUNK  # a job is one chunk (_jobs)
        sums = {n: {str(c): chunk_sha256(key, n, c, a)} for n, a in (("center", ctr), ("eps", eps))}
    return {
        "sha256": sums,
        "table": job["table"],
        "transitions": int(tr),
        "dropped": int(dr),
        "blocking": int(bl),
        "eps_max": eps_max,
        "seconds": time.perf_counter() - t0,
    }


# -- planning the build -------------------------------------------------------------------
@dataclasses.dataclass
class StoreBuild:
    """What :func:`build_store` did: the tables, their agents and counts, and the time."""

    path: str
    tables: list[dict[str, Any]]
    seconds: float
    scheduler: str
    refused: dict[str, str] = dataclasses.field(default_factory=dict)

    def __repr__(self) -> str:
        agents = sum(len(t["agents"]) for t in self.tables)
        parts = [self.path, f"{len(self.tables)} tables", f"{agents:,} agents"]
        return one_line("StoreBuild", [*parts, f"{len(self.refused):,} refused"])

    def to_json(self) -> dict[str, Any]:
        return {
            "store": self.path,
            "scheduler": self.scheduler,
            "seconds": round(self.seconds, 3),
            "tables": len(self.tables),
            "agents": sum(len(t["agents"]) for t in self.tables),
            "transitions": sum(t["transitions"] for t in self.tables),
            "shared": [t["agents"] for t in self.tables if len(t["agents"]) > 1],
            "refused": self.refused,
            "details": self.tables,
        }


def _plan(
    spec: Spec, D: Design, agents: Sequence[str], skip_refused: bool, budget: float = 1.0
) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """One entry per distinct table (its agents, members, kind and size), and the agents
    whose table is refused (over the engine's limits, the time limit times ``budget``) when
    ``skip_refused``."""
    abs_ = {i: local_abstraction(spec, D, i) for i in agents}
    out: list[dict[str, Any]] = []
    refused: dict[str, str] = {}
    for group in shared_groups(abs_):
        ab = abs_[group[0]]
        n = ab.grid.dimension
        entry: dict[str, Any] = {
            "table": str(len(out)),
            "agents": group,
            "members": list(ab.order),
            "dimension": n,
            "kind": "patterns" if ab.use_patterns else "configurations",
        }
        if ab.use_patterns:
            spans, shift = offset_spans(ab.grid.counts, ab.n_members)
            entry["spans"], entry["rows"], entry["shift"] = spans, math.prod(spans), shift
            entry["realizable"] = realizable_patterns(ab.grid.counts, ab.n_members)
        else:
            entry["rows"] = ab.n_configurations()
        try:
            _refuse_early(entry, group, len(ab.symmetries), budget)
        except ResourceRefusal as exc:
            if not skip_refused:
                raise
            refused.update({a: str(exc.for_budget("--budget", budget)) for a in group})
            continue
        out.append(entry)
    return out, refused


def _refuse_early(
    entry: dict[str, Any], group: list[str], symmetries: int, budget: float = 1.0
) -> None:
    """The engine's own limits (:data:`symabs.engine.pattern_table.MEMORY_LIMIT`, ``TIME_LIMIT_S`` times
    ``budget`` at the estimate :func:`symabs.engine.offset_patterns.pattern_seconds`), checked before
    the store is created."""
    rows, n = int(entry["rows"]), entry["dimension"]
    what = f"the table of agent {group[0]} ({rows:,} {entry['kind']})"
    if rows * (n + 1) * 8 * 4 > MEMORY_LIMIT:
        raise ResourceRefusal(what, rows * (n + 1) * 8 * 4, MEMORY_LIMIT)
    est = pattern_seconds(rows, symmetries, n, entry.get("realizable"))
    if entry["kind"] == "patterns" and est > TIME_LIMIT_S * budget:
        raise ResourceRefusal.time(what, est, TIME_LIMIT_S * budget)


def _create(path: str, spec: Spec, D: Design, plan: list[dict[str, Any]]) -> Any:
    zarr = _zarr()
    root = zarr.open_group(path, mode="w")
    arrays = _arrays(spec)
    if arrays is not None:
        for name, a in zip(("indptr", "indices"), arrays, strict=True):
            root.create_array(f"network/{name}", data=np.asarray(a, dtype=np.int64))
    root.create_group("tables")
    for t in plan:  # a pattern table's task creates its own arrays (in parallel)
        if t["kind"] != "patterns":
            _create_arrays(root, t["table"], t["kind"], int(t["rows"]), t["dimension"])
    return root


def _create_arrays(root: Any, table: str, kind: str, rows: int, n: int) -> None:
    """A table's arrays, NaN-filled: a chunk never written never reads as data."""
    vec = "delta" if kind == "patterns" else "center"
    ch = _chunk_rows(rows)
    name = f"tables/{table}"
    root.create_array(
        f"{name}/{vec}", shape=(rows, n), chunks=(ch, n), dtype="f8", fill_value=np.nan
    )
    root.create_array(f"{name}/eps", shape=(rows,), chunks=(ch,), dtype="f8", fill_value=np.nan)


def _chunk_rows(rows: int) -> int:
    """Rows per chunk of a table of ``rows`` rows."""
    return min(CHUNK, max(int(rows), 1))


def _jobs(
    path: str, spec: Spec, plan: list[dict[str, Any]], budget: float = 1.0
) -> list[dict[str, Any]]:
    sha = spec_digest(spec.text, _arrays(spec))
    base = {"spec_text": spec.text, "arrays": _arrays(spec), "store": path, "budget": budget}
    jobs = []
    for t in plan:
        job = {
            **base,
            "key": table_key(sha, t),
            "agent": t["agents"][0],
            "table": t["table"],
            "kind": t["kind"],
            "shape": (int(t["rows"]), t["dimension"]),
        }
        if t["kind"] == "patterns":
            jobs.append(job)
        else:
            rows = t["rows"]
            jobs += [{**job, "rows": (s, min(s + CHUNK, rows))} for s in range(0, rows, CHUNK)]
    return jobs


def build_store(
    spec: Spec,
    path: str | Path,
    *,
    agents: Sequence[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
    budget: float = 1.0,
) -> StoreBuild:
    """Build TS_i of ``agents`` (default: every agent) into the zarr store at ``path``.

    With ``agents`` omitted, an agent whose table is over the engine's limits (the time
    limit multiplied by ``budget``, as ``table --budget F``) is left out and listed in
    ``refused`` with the estimate (Post_i stays available on the fly); a requested agent
    over the limits is refused (:class:`~symabs.core.errors.ResourceRefusal`).

    Examples
    --------
    Section 6 (m = 2): agents 1 and 3 share one pattern table of 87^2 = 7,569 offsets.

    >>> import tempfile, os
    >>> from symabs.spec.parse import load_spec
    >>> d = tempfile.mkdtemp()
    >>> b = build_store(load_spec("examples/paper_section6.toml"), os.path.join(d, "s6.zarr"),
    ...                 agents=["1", "3"])
    >>> b.to_json()["shared"], b.tables[0]["rows"]
    ([['1', '3']], 7569)
    """
    t0 = time.perf_counter()
    spec.require("bounds", "design")
    D = design(spec)
    if D.grid is None:
        raise SpecError("system.workspace", None, "a store of TS_i needs a workspace grid")
    every = agents is None
    agents = list(spec.agents) if agents is None else list(agents)
    final = Path(path).resolve()  # workers resolve it too: absolute
    plan, refused = _plan(spec, D, agents, skip_refused=every, budget=budget)
    with build_lock(final):
        check_target(final)
        runner = Runner(workers, scheduler)  # an unreachable scheduler fails before any output
        tmp = None
        try:  # built into a new directory beside it, then swapped in whole
            tmp = tempfile.mkdtemp(prefix=f".{final.name}.building-", dir=final.parent)
            root = _create(tmp, spec, D, plan)
            results = runner.run(build_task, _jobs(tmp, spec, plan, budget), progress)
            _check_complete(root, plan, str(final))
            _finish_attrs(root, spec, D, plan, refused, results)
            swap_in(Path(tmp), final)
        finally:  # only what this build wrote is removed
            runner.close()
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
    return StoreBuild(str(final), plan, time.perf_counter() - t0, runner.name, refused)


def _finish_attrs(root, spec, D, plan, refused, results) -> None:
    """The tables' counts and chunk checksums, then the attributes and their digest."""
    for t in plan:
        mine = [r for r in results if r["table"] == t["table"]]
        for k in ("transitions", "dropped", "blocking"):
            t[k] = sum(r[k] for r in mine)
        t["eps_max"] = max(r["eps_max"] for r in mine)
        t["seconds"] = round(sum(r["seconds"] for r in mine), 4)
        t["chunk"] = _chunk_rows(t["rows"])
        sums: dict[str, dict[str, str]] = {}
        for r in mine:
            for name, by in r["sha256"].items():
                sums.setdefault(name, {}).update(by)
        t["sha256"] = {n: [by[str(c)] for c in range(len(by))] for n, by in sums.items()}
    attrs = {
        "format": FORMAT,
        "spec_text": spec.text,
        "spec_sha256": spec_digest(spec.text, _arrays(spec)),
        "design": _design_json(D),
        "tables": plan,
        "refused": refused,
    }
    root.attrs.update({**attrs, "digest": _digest(attrs)})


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
    body = {k: attrs[k] for k in sorted(attrs) if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def _check_complete(root: Any, plan: list[dict[str, Any]], path: str) -> None:
    """Every chunk the tasks wrote is visible here (a store that is not on a file system
    shared with the workers has none of theirs)."""
    for t in plan:
        try:
            group = root[f"tables/{t['table']}"]
        except KeyError:
            group = None
        arrays = dict(group.arrays()) if group is not None else {}
        if len(arrays) != 2:
            raise SpecError(
                "--store",
                path,
                f"table {t['table']} missing after the build; is the store on "
                "a file system the workers share (docs/cluster.md)?",
            )
        for name, arr in arrays.items():
            if arr.nchunks_initialized < arr.nchunks:
                raise SpecError(
                    "--store",
                    path,
                    f"table {t['table']}/{name}: {arr.nchunks - arr.nchunks_initialized} of "
                    f"{arr.nchunks} chunks missing after the build; is the store on a file "
                    "system the workers share (docs/cluster.md)?",
                )


# -- reading ------------------------------------------------------------------------------
class _Rows:
    """Rows of a zarr array read on demand, a chunk at a time, with the last
    :data:`CACHED_CHUNKS` chunks kept (so that Post_i of one configuration after another is
    a numpy lookup, not a read; memory stays bounded by the cache)."""

    def __init__(self, arr: Any, key: str, name: str, sums: Sequence[str], store: str = "") -> None:
        self.arr, self.key, self.name, self.sums = arr, key, name, list(sums)
        self.where = f"{store}/{arr.path}" if store else str(arr.path)  # named in errors
        self.shape = arr.shape
        self.chunk = int(arr.chunks[0])
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        if len(self.sums) != -(-int(self.shape[0]) // self.chunk):
            why = f"{len(self.sums)} checksums for {arr.nchunks} chunks"
            raise SpecError("--store", self.where, f"damaged table ({why})")

    def __len__(self) -> int:
        return int(self.shape[0])

    def _chunk(self, c: int) -> np.ndarray:
        got = self._cache.get(c)
        if got is None:
            try:
                got = np.asarray(self.arr[c * self.chunk : (c + 1) * self.chunk])
            except Exception as exc:
                where = self.where
                raise SpecError("--store", where, f"damaged chunk {c} ({exc})") from None
            if np.isnan(got).any():  # never written (NaN fill) or damaged: never data
                raise SpecError("--store", self.where, f"chunk {c} is missing or incomplete")
            if chunk_sha256(self.key, self.name, c, got) != self.sums[c]:
                raise SpecError(
                    "--store",
                    self.where,
                    f"chunk {c} does not match its checksum (changed after the build, or "
                    "damaged): its values are not used",
                )
            # a build writes eps = +inf for a pattern without a proven ball (it blocks every
            # configuration: engine/pattern_table.py); nothing else is ever infinite
            bad = (got < 0).any() if self.name == "eps" else not np.isfinite(got).all()
            if bad:
                why = f"chunk {c} holds values no build writes (infinite, or a negative eps)"
                raise SpecError("--store", self.where, why)
            self._cache[c] = got
            if len(self._cache) > CACHED_CHUNKS:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(c)
        return got

    def __getitem__(self, k: Any) -> np.ndarray:
        k = np.asarray(k, dtype=np.int64)
        flat = k.reshape(-1)
        out = np.empty((len(flat),) + tuple(self.shape[1:]), dtype=self.arr.dtype)
        cid = flat // self.chunk
        for c in np.unique(cid).tolist():
            sel = cid == c
            out[sel] = self._chunk(c)[flat[sel] - c * self.chunk]
        return out.reshape(k.shape + tuple(self.shape[1:]))


class Store:
    """A store opened for reading (:func:`open_store`)."""

    def __repr__(self) -> str:
        return one_line("Store", [self.path, f"{len(self.tables):,} agents", repr(self.spec)])

    def __init__(self, path: str) -> None:
        zarr = _zarr()
        self.path = path
        check_tree(Path(path))  # no symlink, FIFO or device is ever opened
        self.root = zarr.open_group(path, mode="r")
        attrs = dict(self.root.attrs)
        if attrs.get("format") != FORMAT:
            raise SpecError("--store", path, f"not a symabs store (format {FORMAT!r} expected)")
        if attrs.get("digest") != _digest(attrs):
            raise SpecError("--store", path, "its attributes were changed after the build")
        self.attrs = attrs
        arrays = None
        if "network" in self.root:
            arrays = tuple(np.asarray(self.root[f"network/{k}"][:]) for k in ("indptr", "indices"))
        if spec_digest(attrs["spec_text"], arrays) != attrs["spec_sha256"]:
            raise SpecError("--store", path, "the stored spec does not match its sha256")
        self.spec = parse_spec(attrs["spec_text"], source=f"{path} (stored)", network_arrays=arrays)
        self.design = design(self.spec)
        if _design_json(self.design) != attrs["design"]:
            raise SpecError("--store", path, "the stored design differs from the spec's design")
        self.tables = {a: t for t in attrs["tables"] for a in t["agents"]}

    def check_spec(self, spec: Spec) -> None:
        """Refuse a store built from another spec."""
        if spec_digest(spec.text, _arrays(spec)) != self.attrs["spec_sha256"]:
            raise SpecError("--store", self.path, "the store was built from another spec")

    def table_info(self, agent: str) -> dict[str, Any]:
        if agent not in self.tables:
            why = self.attrs.get("refused", {}).get(agent, "not built")
            raise SpecError("--agent", agent, f"not in the store ({why})")
        return self.tables[agent]

    def abstraction(self, agent: str) -> AgentAbstraction:
        """TS_i of ``agent`` whose endpoints and margins are read from the store."""
        t = self.table_info(agent)
        if self.spec.network is None:  # the whole design: the closed loop reads every agent
            ab = AgentAbstraction(self.design, agent)
        else:
            ab = local_abstraction(self.spec, self.design, agent)
        try:
            g = self.root[f"tables/{t['table']}"]
            vec = g["delta" if t["kind"] == "patterns" else "center"]
            ok = vec.shape == (t["rows"], ab.grid.dimension) and g["eps"].shape == (t["rows"],)
            ok = ok and vec.dtype == np.float64 and g["eps"].dtype == np.float64
        except Exception as exc:
            why = f"table {t['table']} is damaged ({exc})"
            raise SpecError("--store", self.path, why) from None
        if not ok:
            raise SpecError("--store", self.path, f"table {t['table']}: arrays of the wrong shape")
        key, sums = table_key(self.attrs["spec_sha256"], t), t.get("sha256") or {}
        vname = "delta" if t["kind"] == "patterns" else "center"
        if set(sums) != {vname, "eps"} or vec.chunks[0] != t.get("chunk"):
            raise SpecError(
                "--store",
                self.path,
                f"table {t['table']}: no chunk checksums (an older or edited store: rebuild it)",
            )
        rows = {n: _Rows(g[n], key, n, sums[n], self.path) for n in (vname, "eps")}
        spot_check(ab, t, rows[vname], rows["eps"], self.path)  # before the rows replace it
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


SPOT_CHECKS = 8  #: rows of each table recomputed from the stored spec when it is opened


def spot_check(
    ab: AgentAbstraction, t: dict[str, Any], vec: Any, eps: Any, path: str, k: int = SPOT_CHECKS
) -> None:
    """Recompute ``k`` rows of a stored table, drawn at random (unpredictable to whoever
    wrote the store), from the stored spec with ``ab`` (not yet reading the store), and
    refuse the store when a stored row is farther from the fresh one than the sum of their
    proven margins: both bound their distance to the exact chi_i(dt), so an honest pair is
    within eps_stored + eps_fresh.  (A sample can refute a store, never prove it.)"""
    from .offset_patterns import pattern_offsets, realizable

    rng = np.random.default_rng(int.from_bytes(os.urandom(8), "little"))
    rows = int(t["rows"])
    if t["kind"] == "patterns":
        keys = rng.integers(0, rows, size=16 * k)
        spans, shift = tuple(t["spans"]), np.array(t["shift"], dtype=np.int64)
        rel = pattern_offsets(keys, spans, shift, ab.n_members, ab.grid.dimension)
        keep = np.flatnonzero(realizable(rel, ab.grid.counts))[:k]
        if not len(keep):
            return
        keys = keys[keep]
        fresh, fresh_eps = ab.offsets(rel[keep])
    else:
        keys = rng.integers(0, rows, size=k)
        fresh, fresh_eps = ab.endpoints(ab.configurations(keys))
    stored, stored_eps = vec[keys], eps[keys]
    dist = np.linalg.norm(np.asarray(stored) - np.asarray(fresh), axis=-1)
    allowed = (np.asarray(stored_eps) + np.asarray(fresh_eps)) * (1 + 1e-9) + 1e-300
    bad = ~(dist <= allowed)  # NaN is never within
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise SpecError(
            "--store",
            path,
            f"table {t['table']} (agent {ab.agent}): row {int(keys[j])} is {dist[j]:.3g} from "
            f"chi_i(dt) recomputed from the stored spec, beyond the margins "
            f"{float(stored_eps[j]):.3g} + {float(fresh_eps[j]):.3g}: not this spec's table",
        )


def open_store(path: str | Path) -> Store:
    """Open a store written by :func:`build_store`; a damaged or hand-edited one is refused
    (:class:`~symabs.core.errors.SpecError` naming ``--store``)."""
    p = Path(path)
    if not (p / "zarr.json").is_file():
        raise SpecError("--store", str(path), "no zarr store there (zarr.json missing)")
    try:
        return Store(str(p))
    except SymabsError:
        raise
    except Exception as exc:
        why = f"damaged store ({type(exc).__name__}: {exc})"
        raise SpecError("--store", str(path), why) from None
