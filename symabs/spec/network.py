"""The ``[network]`` section of a spec: many agents, one dynamics template, neighbour lists
in a file (Section 2, general:feedback:law).

A spec for a network of 10^5 agents cannot list them in ``[agents]`` (the TOML would be
tens of MiB and each expression parsed at load).  Instead::

    [network]
    agents = 100000                       # the agents are "1" .. "100000"
    neighbors = "rgg_100000.npz"          # beside the spec: CSR arrays indptr, indices
    dynamics = "sat(mean_j(x_j - x_i), rho)"

``neighbors`` is a NumPy ``.npz`` file (read with ``allow_pickle=False``: data only) holding
``indptr`` (N+1 integers) and ``indices``: the neighbours N_i of agent ``k + 1`` are the
agents ``indices[indptr[k]:indptr[k+1]] + 1`` (0-based indices, in this order).  Validated
vectorised: 0 <= indices < N, no self-loop (N_i is a subset of N minus {i}, Section 2), no
duplicate within a row.  ``dynamics`` is a template (:mod:`symabs.spec.templates`); an agent's
expression is expanded and parsed only when asked for (:class:`LazyAgents`), so commands
that work per equivalence class (``verify``) parse one representative per class.

``symabs generate rgg`` writes such a spec and its file (``examples/generate.py`` too).
"""

from __future__ import annotations

import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import ExpressionError, SpecError
from .expressions import parse_expression
from .templates import PLACEHOLDER_SELF, DynamicsTemplate, placeholder_ids

__all__ = [
    "Network",
    "LazyAgents",
    "parse_network",
    "expansion_limit",
    "MAX_NETWORK_AGENTS",
    "MAX_EDGES_BYTES",
    "MAX_DEGREE",
    "NETWORK_FIELDS",
]

MAX_NETWORK_AGENTS = 10_000_000  #: network.agents
MAX_EDGES_BYTES = 2**30  #: the neighbour file, and each of its arrays decompressed, <= 1 GiB
MAX_DEGREE = 1000  #: neighbours of one agent of a [network] spec
NETWORK_FIELDS = ("agents", "neighbors", "dynamics")  #: the fields of ``[network]``


@dataclass(frozen=True, eq=False)
class Network:
    """N agents ``"1" .. "N"``, their neighbour lists (CSR, 0-based) and the template."""

    n: int
    indptr: np.ndarray
    indices: np.ndarray
    template: DynamicsTemplate
    path: str
    dimension: int
    parameters: dict[str, Fraction] = field(default_factory=dict)

    def __repr__(self) -> str:
        return one_line(
            "Network",
            [f"{self.n:,} agents", f"{len(self.indices):,} edges", repr(self.template.text)],
        )

    @property
    def degrees(self) -> np.ndarray:
        return np.diff(self.indptr)

    def ids(self) -> list[str]:
        return [str(k + 1) for k in range(self.n)]

    def neighbours(self, k: int) -> tuple[str, ...]:
        """N_i of the agent of index k (0-based), as ids, in file order."""
        row = self.indices[self.indptr[k] : self.indptr[k + 1]]
        return tuple(str(int(j) + 1) for j in row)

    def canonical(self, degree: int) -> str:
        """The expansion of the template for ``degree`` neighbours with placeholder ids."""
        return self.template.canonical(degree)

    def parse_canonical(self, degree: int):
        """The expression of a (placeholder) agent with ``degree`` neighbours."""
        nb = placeholder_ids(degree)
        return parse_expression(
            self.canonical(degree),
            self.dimension,
            self.parameters,
            {PLACEHOLDER_SELF, *nb},
            max_length=expansion_limit(degree),
        )


def expansion_limit(degree: int) -> int:
    """Characters an expansion may have: the language's 4000 plus room for each neighbour
    (the template itself is held to 4000)."""
    return 4000 + 400 * int(degree)


class LazyAgents(Mapping):
    """``Spec.agents`` of a network spec: an :class:`symabs.spec.model.Agent` is built (template
    expanded and parsed) when first asked for, then kept."""

    def __init__(self, net: Network, agent_type: type) -> None:
        self.net = net
        self._agent = agent_type
        self._cache: dict[str, Any] = {}

    def index(self, key: object) -> int | None:
        """0-based index of an id, or None if it is not an agent of the network."""
        if not isinstance(key, str) or not key.isdigit() or key.startswith("0"):
            return None
        k = int(key) - 1 if len(key) <= 12 else -1
        return k if 0 <= k < self.net.n else None

    def __contains__(self, key: object) -> bool:
        return self.index(key) is not None

    def __getitem__(self, key: str) -> Any:
        got = self._cache.get(key)
        if got is not None:
            return got
        k = self.index(key)
        if k is None:
            raise KeyError(key)
        nb = self.net.neighbours(k)
        text = self.net.template.expand(key, nb)
        try:
            expr = parse_expression(
                text,
                self.net.dimension,
                self.net.parameters,
                {key, *nb},
                max_length=expansion_limit(len(nb)),
            )
        except ExpressionError as exc:
            raise SpecError("network.dynamics", self.net.template.text, str(exc)) from None
        agent = self._agent(key, nb, expr, ())
        self._cache[key] = agent
        return agent

    def __iter__(self) -> Iterator[str]:
        return (str(k + 1) for k in range(self.net.n))

    def __len__(self) -> int:
        return self.net.n


def parse_network(
    raw: Any, dim: int, params: dict[str, Fraction], base: Path | None, arrays: Any = None
) -> Network:
    """Validate ``[network]``; ``arrays`` (indptr, indices) replaces the file when given
    (builds on remote workers ship the arrays with the spec text)."""
    if not isinstance(raw, dict):
        raise SpecError("network", raw, "expected a table")
    for key in raw:
        if key not in NETWORK_FIELDS:
            raise SpecError(f"network.{key}", raw[key], "unknown field")
    n = raw.get("agents")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_NETWORK_AGENTS:
        raise SpecError("network.agents", n, f"expected an integer in [1, {MAX_NETWORK_AGENTS:,}]")
    rel = raw.get("neighbors")
    if not isinstance(rel, str) or not rel:
        raise SpecError("network.neighbors", rel, "expected the path of an .npz file")
    if arrays is None:
        indptr, indices = _read_npz(rel, base)
    else:
        indptr, indices = (np.asarray(a) for a in arrays)
    try:
        indptr, indices = _check_csr(n, indptr, indices)
    except SpecError as exc:  # name the file, and where in it
        raise SpecError("network.neighbors", rel, f"{exc.value}: {exc.problem}") from None
    if "dynamics" not in raw:
        raise SpecError("network.dynamics", None, "the template of f_i is required")
    try:
        template = DynamicsTemplate.parse(raw["dynamics"])
    except ExpressionError as exc:
        raise SpecError("network.dynamics", raw["dynamics"], str(exc)) from None
    net = Network(n, indptr, indices, template, rel, dim, dict(params))
    degrees = np.unique(net.degrees)
    if len(degrees) and degrees[-1] > MAX_DEGREE:
        k = int(np.argmax(net.degrees))
        raise SpecError(
            "network.neighbors",
            f"agent {k + 1}",
            f"{int(degrees[-1]):,} neighbours; a "
            f"[network] agent has at most {MAX_DEGREE:,} (its expanded dynamics are parsed)",
        )
    for d in degrees.tolist():  # the language checks every expansion (one per degree)
        try:
            net.parse_canonical(int(d))
        except (ExpressionError, RecursionError) as exc:
            why = str(exc) if isinstance(exc, ExpressionError) else "nested too deeply"
            raise SpecError(
                "network.dynamics", template.text, f"expanded for {d} neighbours: {why}"
            ) from None
    return net


def _read_npz(rel: str, base: Path | None) -> tuple[np.ndarray, np.ndarray]:
    p = Path(rel)
    if not p.is_absolute() and base is not None:
        p = base / p
    try:
        st = p.stat()
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or type(exc).__name__
        raise SpecError("network.neighbors", rel, f"cannot read the file ({why})") from None
    if not stat.S_ISREG(st.st_mode):
        raise SpecError("network.neighbors", rel, "not a regular file")
    if st.st_size > MAX_EDGES_BYTES:
        raise SpecError("network.neighbors", rel, f"{st.st_size:,} bytes > 1 GiB")
    try:
        return _load_csr(p)
    except Exception as exc:  # an untrusted archive: any failure to read it is bad input
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        raise SpecError(
            "network.neighbors", rel, f"expected an .npz with arrays indptr, indices ({why})"
        ) from None


def _load_csr(p: Path) -> tuple[np.ndarray, np.ndarray]:
    """indptr and indices of the .npz at ``p``, its zip directory checked first: both
    present, at most 16 members (``generate`` adds positions and degree_mean), each stored or
    deflated (no other compression, no encryption) and at most :data:`MAX_EDGES_BYTES`
    decompressed; zip's CRC is checked as the two are read."""
    import zipfile

    methods = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated"}
    with open(p, "rb") as f:
        if f.read(6) == b"\x93NUMPY":
            raise ValueError("a single array (.npy), not an .npz archive")
    with zipfile.ZipFile(p) as zf:
        infos = zf.infolist()
        names = sorted(i.filename for i in infos)
        if not {"indices.npy", "indptr.npy"} <= set(names) or len(names) > 16:
            raise ValueError(f"members {names[:5]}; expected indices.npy and indptr.npy")
        for i in infos:
            if i.flag_bits & 0x1:
                raise ValueError(f"{i.filename} is encrypted")
            if i.compress_type not in methods:
                raise ValueError(f"{i.filename}: compression method {i.compress_type} unknown")
            if i.file_size > MAX_EDGES_BYTES:
                raise ValueError(f"{i.filename} decompresses to {i.file_size:,} bytes > 1 GiB")
    z = np.load(p, allow_pickle=False)
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise ValueError("a single array, not an .npz archive")
    with z:
        return z["indptr"], z["indices"]


def _check_csr(n: int, indptr: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = "network.neighbors"
    for name, a in (("indptr", indptr), ("indices", indices)):
        if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
            raise SpecError(f, name, f"{name} must be a 1-D integer array; got {a.dtype} {a.shape}")
    if len(indptr) != n + 1 or indptr[0] != 0 or indptr[-1] != len(indices):
        raise SpecError(
            f, "indptr", f"indptr must have N+1 = {n + 1} entries from 0 to len(indices)"
        )
    if len(indices) * 8 > MAX_EDGES_BYTES:  # before the int64 copies (an int8 file is 1/8)
        raise SpecError(
            f,
            "indices",
            f"{len(indices):,} neighbour entries need {len(indices) * 8:,} bytes as int64, "
            f"above the limit of {MAX_EDGES_BYTES:,}",
        )
    indptr = indptr.astype(np.int64)
    if np.any(np.diff(indptr) < 0):
        raise SpecError(f, "indptr", "indptr must be non-decreasing")
    indices = indices.astype(np.int64)
    if len(indices) and (indices.min() < 0 or indices.max() >= n):
        raise SpecError(f, "indices", f"neighbour indices must lie in [0, {n})")
    row = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    if np.any(row == indices):
        k = int(row[np.argmax(row == indices)])
        raise SpecError(
            f, f"agent {k + 1}", "self-loop: N_i is a subset of N minus {i} (Section 2)"
        )
    key = np.sort(row * n + indices)
    if len(key) > 1 and np.any(key[1:] == key[:-1]):
        k = int(key[1:][key[1:] == key[:-1]][0] // n)
        raise SpecError(f, f"agent {k + 1}", "duplicate neighbour id")
    return indptr, indices
