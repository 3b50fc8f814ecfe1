"""SCOTS v0.2 ``.scs`` files of TS_i (Definition 3.15): ``grid.scs``
(``#TYPE:UNIFORMGRID``: ETA = the cell widths, LOWER_LEFT / UPPER_RIGHT = the first and last
cell centres), ``tf.scs`` (``#TYPE:TRANSITIONFUNCTION``; the neighbour configurations are
SCOTS's inputs) and ``inputs.json`` (input id -> configuration), written
(:func:`write_scots`) and read back (:func:`read_scots_grid`,
:func:`read_scots_transitions`).  SCOTS numbers a cell ``sum_k idx_k NN[k]`` with the first
coordinate fastest (:func:`scots_ids`); the inputs of the default export (every
configuration) run the other way (:data:`INPUT_ID_ORDER`).  The format is described in
:mod:`symabs.apps.export`."""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError
from ..engine.transys import AgentAbstraction
from ..synthesis.scots_layout import (
    SCOTS_VERSION,
    TRANSITION_ARRAYS,
    pre_pointers,
    scots_arrays,
    scs_lines,
    write_transition_function,
)
from .bulk_io import BLOCK, complete_files, decimal_lines
from .frozen_posts import (
    EXPORT_LIMIT,
    Progress,
    Source,
    check_export_size,
    configuration_label,
    export_bytes,
    frozen_posts_many,
    neighbour_cells,
    split_source,
)

__all__ = [
    "SCOTS_FILES",
    "INPUT_ID_ORDER",
    "scots_ids",
    "check_scots_size",
    "write_scots",
    "read_scots_grid",
    "read_scots_transitions",
    "ScotsGrid",
    "ScotsTransitions",
]

#: How ``inputs.json`` numbers the inputs of the default export (every configuration of
#: the other members): NOT the SCOTS state order.  Written once, here; the file's
#: ``input_id`` key and docs/planning.md quote it.
INPUT_ID_ORDER = (
    "with every configuration (the default): j = sum_r f(c_r) n^(A-2-r) over the other "
    "members r = 0 .. A-2 in 'order' (after the agent), the LAST member fastest, where n is "
    "the number of cells and f(c) = row-major flat index of cell c (the LAST coordinate "
    "fastest: numpy's ravel_multi_index), the reverse of state_id's order; with given "
    "inputs: their order; either way 'inputs' lists id -> configuration"
)
#: The files of the SCOTS export (:func:`write_scots`), by role, in its directory.
SCOTS_FILES = {"grid": "grid.scs", "transitions": "tf.scs", "inputs": "inputs.json"}


def _reverse_patterns(ab: AgentAbstraction, pt: Any):
    """The reverse patterns of :func:`_scots_transposed` as CSR over pattern keys:
    ``(tptr, u)``, the offsets u of T(q) in rows ``tptr[q] .. tptr[q + 1]``, each row in
    decreasing SCOTS weight ``u @ NN``."""
    grid = ab.grid
    n, A = grid.dimension, ab.n_members
    spans = np.array(pt.spans, dtype=np.int64).reshape(A - 1, n)
    P = int(np.prod(spans))
    keys = np.arange(P)
    digits = np.stack(np.unravel_index(keys, spans.ravel()), axis=1).reshape(P, A - 1, n)
    rc = pt.cells(keys)  # S(p): offsets from the own cell, columns x last-axis ranges
    cnt = np.maximum(rc.k1 - rc.k0 + 1, 0).ravel()
    pq = np.repeat(np.arange(rc.k0.size), cnt)
    first = np.repeat(np.cumsum(cnt) - cnt, cnt)
    last = np.repeat(rc.k0.ravel(), cnt) + np.arange(len(pq)) - first
    u = np.concatenate([rc.cols.reshape(rc.k0.size, n - 1)[pq], last[:, None]], axis=1)
    qd = digits[pq // max(rc.k0.shape[1], 1)] - u[:, None, :]  # q = p - u, as key digits
    ok = ((qd >= 0) & (qd < spans)).all(axis=(1, 2))
    qkey, u = (qd[ok] * _weights(spans)).sum(axis=(1, 2)), u[ok]
    lin = u @ np.cumprod([1, *grid.counts[:-1]]).astype(np.int64)
    order = np.lexsort((-lin, qkey))
    return np.searchsorted(qkey[order], np.arange(P + 1)), u[order]


def _weights(spans: np.ndarray) -> np.ndarray:
    """The mixed-radix weights of pattern-key digits (last digit fastest), shaped as spans."""
    flat = spans.ravel()
    return np.cumprod([1, *flat[::-1][:-1]])[::-1].reshape(spans.shape).astype(np.int64)


def _scots_transposed(ab: AgentAbstraction, pt: Any, progress: Progress | None):
    """The arrays of SCOTS's ``TransitionFunction`` over every neighbour configuration of
    a translation-invariant agent, built in SCOTS's order without a sort.

    Post_i(l; g) = l + S(g - l) for the successor offsets S(p) of offset pattern p (the
    pattern table, Definition 3.15 with the one rule), so l is a pre state of post state k
    under input g iff u = k - l lies in S(q + u) with q = g - k: the pre states of (k, g)
    are k - u over the "reverse pattern" T(q) = {u : u in S(q + u)}, inside the grid
    (:func:`_reverse_patterns`; listing T(g - k) in decreasing SCOTS weight of u gives the
    pre states ascending).  Inside-ness is one lookup: in a grid padded by R >= |u| per
    axis, the padded id of k - u maps to its SCOTS id or -1."""
    grid = ab.grid
    counts, A, N = np.array(grid.counts, dtype=np.int64), ab.n_members, grid.n_cells
    M = N ** (A - 1)
    tptr, u = _reverse_patterns(ab, pt)
    spans = np.array(pt.spans, dtype=np.int64).reshape(A - 1, grid.dimension)
    shift = np.array(pt.shift, dtype=np.int64).reshape(spans.shape)
    weight = _weights(spans)
    cells = grid.unravel(np.arange(N))
    gkey = np.zeros(M, dtype=np.int64)  # key(g - k) = gkey[j] - kkey[k] (q is in span)
    for i in range(A - 1):  # input j: the others' flat cells, row-major (itertools.product)
        gi = np.unravel_index(np.arange(M), (N,) * (A - 1))[i]
        gkey += (cells[gi] + shift[i]) @ weight[i]
    post = np.stack(np.unravel_index(np.arange(N), grid.counts, order="F"), axis=1)
    kkey = post @ weight.sum(axis=0)
    R = np.abs(u).max(axis=0, initial=0)
    wide = counts + 2 * R
    pw = np.cumprod([1, *wide[:-1]]).astype(np.int64)
    sid_of = np.full(int(np.prod(wide)), -1, dtype=np.int64)
    kpad = (post + R) @ pw
    sid_of[kpad] = np.arange(N)
    plin = u @ pw
    no_pre, no_post, parts = np.empty(N * M, dtype=np.int64), np.zeros(N * M, np.int64), []
    step = max(1, (1 << 18) // M)
    for k0 in range(0, N, step):
        ks = np.arange(k0, min(N, k0 + step))
        q = (gkey[None, :] - kkey[ks, None]).ravel()
        a, ln = tptr[q], tptr[q + 1] - tptr[q]
        ends = np.cumsum(ln)
        e = np.repeat(a - ends + ln, ln) + np.arange(int(ends[-1]))
        sid = sid_of[np.repeat(kpad[ks], ln.reshape(len(ks), M).sum(axis=1)) - plin[e]]
        bad = np.flatnonzero(sid < 0)  # outside the grid: few, near its faces
        no_pre[k0 * M : k0 * M + len(q)] = ln - np.bincount(
            np.searchsorted(ends, bad, side="right"), minlength=len(q)
        )
        j = np.repeat(np.tile(np.arange(M), len(ks)), ln)
        if len(bad):
            sid, j = np.delete(sid, bad), np.delete(j, bad)
        lo, hi = (int(sid.min()), int(sid.max()) + 1) if len(sid) else (0, 0)
        no_post[lo * M : hi * M] += np.bincount((sid - lo) * M + j, minlength=(hi - lo) * M)
        parts.append(sid.astype(np.int32 if N < 2**31 else np.int64))
        if progress:
            progress(0.8 * min(N, k0 + step) / N)
    return no_pre, no_post, parts


def _scots_sorted(source: Source, confs: list[list[list[int]]]):
    """SCOTS's arrays for the given neighbour configurations (any agent): the transitions
    listed per input and sorted into SCOTS's order (post state, input, pre state)."""
    ab, _ = split_source(source)
    grid = ab.grid
    N, M = grid.n_cells, len(confs)
    sid = scots_ids(grid.counts, grid.unravel(np.arange(N)))  # row-major flat -> SCOTS id
    parts: tuple[list, list, list] = ([], [], [])
    for j, (lens, flat) in enumerate(frozen_posts_many(source, confs)):
        parts[0].append(np.repeat(sid, lens))
        parts[1].append(np.full(int(lens.sum()), j, dtype=np.int64))
        parts[2].append(sid[flat])
    pre, inp, post = (np.concatenate(x) for x in parts)
    arrays = scots_arrays(pre, inp, post, N, M)
    return arrays["NO_PRE"], arrays["NO_POST"], [arrays["PRE"]]


# -- SCOTS v0.2 -------------------------------------------------------------------------------
def scots_ids(counts: Sequence[int], cells: np.ndarray) -> np.ndarray:
    """SCOTS cell ids sum_k idx_k NN[k], NN[0] = 1, NN[k] = NN[k-1] counts[k-1]."""
    nn = np.cumprod([1, *counts[:-1]]).astype(np.int64)
    return np.asarray(cells, dtype=np.int64) @ nn


def check_scots_size(ab: AgentAbstraction, limit_bytes: int = EXPORT_LIMIT) -> int:
    """The bytes of the SCOTS export of every neighbour configuration (:func:`write_scots`
    with ``inputs=None``), estimated from the counts alone (states x inputs x bytes per
    state and input, a sample of 16 Post sizes: no table is built); raises
    :class:`~symabs.core.errors.ResourceRefusal` with the estimate when over ``limit_bytes``.
    ``symabs table --export D --format scs`` calls it before the build.

    Examples
    --------
    >>> from symabs.theory.design import design
    >>> from symabs.spec.parse import load_spec
    >>> d = design(load_spec("examples/paper_section6.toml"))
    >>> check_scots_size(AgentAbstraction(d, "1")) < 2**30
    True
    >>> check_scots_size(AgentAbstraction(d, "4"))
    Traceback (most recent call last):
    ...
    symabs.core.errors.ResourceRefusal: refusing SCOTS export of agent 4: all 3,748,096
    neighbour configurations: it needs about 571... GiB, above the limit of 1.00 GiB
    """
    M = ab.grid.n_cells ** (ab.n_members - 1)
    need = export_bytes(ab, M, 8, 24)
    check_export_size(
        f"SCOTS export of agent {ab.agent}: all {M:,} neighbour configurations",
        need,
        limit_bytes,
    )
    return need


def _all_inputs(ab: AgentAbstraction, limit_bytes: int) -> list[list[list[int]]]:
    """Every configuration of the other members (refused when the export would not fit)."""
    grid = ab.grid
    check_scots_size(ab, limit_bytes)
    cells = grid.unravel(np.arange(grid.n_cells)).tolist()
    return [list(c) for c in itertools.product(cells, repeat=ab.n_members - 1)]


def write_scots(
    directory: str | Path,
    source: Source,
    inputs: Sequence[Mapping[str, Any] | Sequence[Any]] | None = None,
    limit_bytes: int = EXPORT_LIMIT,
    progress: Progress | None = None,
) -> dict[str, Path]:
    """Write ``grid.scs``, ``tf.scs`` and ``inputs.json`` into ``directory``.

    ``inputs`` are the neighbour configurations to export (SCOTS's input dimension; default:
    all configurations of the other members, refused with the estimate when too big).  All
    inputs of a translation-invariant agent take :func:`_scots_transposed` (no sort), others
    the sorted listing; the text is written in bulk (:func:`decimal_lines`), each file under
    a temporary name renamed when all three are complete (:func:`complete_files`).
    ``progress`` is called with the fraction done."""
    ab, tab = split_source(source)
    grid = ab.grid
    confs = (
        _all_inputs(ab, limit_bytes) if inputs is None else [neighbour_cells(ab, c) for c in inputs]
    )
    if not confs:
        raise SpecError("inputs", [], "expected at least one neighbour configuration")
    N, M = grid.n_cells, len(confs)
    check_export_size(
        f"SCOTS export of agent {ab.agent} ({N:,} states x {M:,} inputs)",
        export_bytes(ab, M, 8, 24),
        limit_bytes,
    )
    if inputs is None and ab.use_patterns and ab.n_members > 1:
        pt = tab.patterns if tab is not None and tab.patterns is not None else ab.patterns()
        no_pre, no_post, pre = _scots_transposed(ab, pt, progress)
    else:
        no_pre, no_post, pre = _scots_sorted(source, confs)
    T = sum(len(x) for x in pre)
    arrays = {
        "NO_PRE": [no_pre],
        "NO_POST": [no_post],
        "PRE_PTR": [pre_pointers(no_pre)],
        "PRE": pre,
    }
    names = {role: Path(directory) / name for role, name in SCOTS_FILES.items()}
    with complete_files(*names.values()) as (g, tf, js):
        _write_grid(g, grid)
        done, total = 0, 3 * N * M + T

        def encode(part: np.ndarray) -> Iterator[bytes]:  # decimal_lines, with progress
            nonlocal done
            for s, text in enumerate(decimal_lines(part)):
                yield text
                if progress:
                    done += min(BLOCK, len(part) - s * BLOCK)
                    progress(0.8 + 0.2 * done / total)

        with open(tf, "wb") as fh:
            write_transition_function(fh, N, M, arrays, encode)
        js.write_text(json.dumps(_inputs_json(ab, confs, T), indent=1) + "\n")
    return names


def _write_grid(path: Path, grid: Any) -> None:
    h = [float(x) for x in grid.h]
    first = grid.centers(np.zeros(grid.dimension, dtype=np.int64))
    last = grid.centers(np.array(grid.counts) - 1)
    lines = [SCOTS_VERSION, "#TYPE:UNIFORMGRID", "#MEMBER:DIM", str(grid.dimension)]
    lines += scs_lines("VECTOR", "ETA", [repr(x) for x in h])
    lines += scs_lines("VECTOR", "LOWER_LEFT", [repr(float(x)) for x in first])
    lines += scs_lines("VECTOR", "UPPER_RIGHT", [repr(float(x)) for x in last])
    path.write_text("\n".join(lines) + "\n")


def _inputs_json(ab: AgentAbstraction, confs: list[list[list[int]]], T: int) -> dict[str, Any]:
    return {
        "agent": ab.agent,
        "order": list(ab.order),
        "grid": ab.grid.to_json(),
        "state_id": "sum_k idx_k NN[k], NN[0] = 1, NN[k] = NN[k-1] * counts[k-1] "
        "(first coordinate fastest)",
        "input_id": INPUT_ID_ORDER,
        "transitions": T,
        "successors": "Post_i by the engine's rule (planning:condition), cells inside the "
        "workspace; each exported transition is well posed",
        "inputs": [
            {
                "id": j,
                "label": configuration_label(ab, c),
                "configuration": dict(zip(ab.order[1:], c, strict=False)),
            }
            for j, c in enumerate(confs)
        ],
    }


def _read_scs(path: str | Path) -> dict[str, Any]:
    """Members, vectors and arrays of a .scs file (names -> values)."""
    lines = Path(path).read_text().splitlines()
    if not lines or not lines[0].startswith("#SCOTS:"):
        raise SpecError("scots", str(path), "not a SCOTS file (expected #SCOTS:v0.2)")
    out: dict[str, Any] = {"VERSION": lines[0].split(":", 1)[1]}
    k = 1
    while k < len(lines):
        line = lines[k]
        if line.startswith("#TYPE:"):
            out.setdefault("TYPE", line.split(":", 1)[1])
            k += 1
        elif line.startswith("#MEMBER:"):
            out[line.split(":", 1)[1]] = lines[k + 1]
            k += 2
        elif line.startswith(("#VECTOR:", "#ARRAY:")):
            name = line.split(":", 1)[1]
            n = int(lines[k + 1].split(":", 1)[1])
            if lines[k + 2 + n] != "#END":
                raise SpecError("scots", str(path), f"{name}: expected #END after {n} values")
            out[name] = lines[k + 2 : k + 2 + n]
            k += n + 3
        else:
            k += 1
    return out


@dataclass(frozen=True)
class ScotsGrid:
    """A SCOTS ``UNIFORMGRID``: cell widths, first and last cell centres."""

    dim: int
    eta: np.ndarray
    lower_left: np.ndarray
    upper_right: np.ndarray

    @property
    def counts(self) -> tuple[int, ...]:
        return tuple(int(round(x)) + 1 for x in (self.upper_right - self.lower_left) / self.eta)

    def cell(self, ids: np.ndarray) -> np.ndarray:
        """Multi-indices of SCOTS ids (first coordinate fastest)."""
        ids = np.asarray(ids, dtype=np.int64)
        return np.stack(np.unravel_index(ids, self.counts, order="F"), axis=-1)


def read_scots_grid(path: str | Path) -> ScotsGrid:
    d = _read_scs(path)
    if d.get("TYPE") != "UNIFORMGRID":
        raise SpecError("scots", str(path), "expected #TYPE:UNIFORMGRID")
    vec = {k: np.array([float(x) for x in d[k]]) for k in ("ETA", "LOWER_LEFT", "UPPER_RIGHT")}
    return ScotsGrid(int(d["DIM"]), vec["ETA"], vec["LOWER_LEFT"], vec["UPPER_RIGHT"])


@dataclass(frozen=True)
class ScotsTransitions:
    """A SCOTS ``TRANSITIONFUNCTION`` (the arrays of SCOTS's ``TransitionFunction``)."""

    no_states: int
    no_inputs: int
    no_trans: int
    no_pre: np.ndarray
    no_post: np.ndarray
    pre_ptr: np.ndarray
    pre_list: np.ndarray

    def pre(self, k: int, j: int) -> list[int]:
        """The pre states of post state k under input j."""
        a = int(self.pre_ptr[k * self.no_inputs + j])
        return self.pre_list[a : a + int(self.no_pre[k * self.no_inputs + j])].tolist()

    def posts(self, j: int) -> list[list[int]]:
        """For input j, the sorted post states of every state (index: SCOTS id)."""
        out: list[list[int]] = [[] for _ in range(self.no_states)]
        for k in range(self.no_states):
            for i in self.pre(k, j):
                out[i].append(k)
        return out


def read_scots_transitions(path: str | Path) -> ScotsTransitions:
    d = _read_scs(path)
    if d.get("TYPE") != "TRANSITIONFUNCTION":
        raise SpecError("scots", str(path), "expected #TYPE:TRANSITIONFUNCTION")
    N, M, T = (int(d[k]) for k in ("NO_STATES", "NO_INPUTS", "NO_TRANS"))
    arr = {k: np.array(d.get(k, []), dtype=np.int64) for k in TRANSITION_ARRAYS}
    for k in ("NO_PRE", "NO_POST", "PRE_PTR"):
        if len(arr[k]) != N * M:
            raise SpecError("scots", str(path), f"{k}: expected {N * M} values")
    if len(arr["PRE"]) != T:
        raise SpecError("scots", str(path), f"PRE: expected {T} values")
    return ScotsTransitions(N, M, T, arr["NO_PRE"], arr["NO_POST"], arr["PRE_PTR"], arr["PRE"])
