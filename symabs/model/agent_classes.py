"""Equivalence classes of agents whose per-agent obligations are identical (Section 5).

The per-agent obligations of ``verify`` -- alpha_i (alpha:dfn), the control bound
(controler:consistency), the tube and endpoint claims and the planning claim of
Theorem 5.1 / 5.5 -- depend on the agent only through

* the zero-deviation case of Lemma 3.7 (lemma:zero:deviation): N_i^{m+1} and N_l^{m+1}
  empty for l in N_i, which sets the slope of alpha_i to 0 and so c_i, zeta_i and r_i;
* the dynamics f_i up to renaming of the agents, through the premises ``bounds.<i>.*``
  (dynamics:bound, dynamics:bound1, dynamics:bound2);

the other terms (N_max of (Nmax), dt, d_max, the lambdas, v_max, the zeta rule) are the same
for every agent.  Agents with equal keys are checked once per class
(:func:`symabs.network_verify.verify_network`).  The key compares the dynamics by their text
with the agent renamed ``s`` and its neighbours ``n1 .. nd`` in the order of N_i (a
syntactic test: two texts that differ only in spacing make two classes, which costs time,
never soundness).

Examples
--------
Section 6: agents 1, 3 and 4 read ``sat(x_j - x_i, rho)`` of one neighbour, agent 2 is
static; Theorem 5.5 applies (every agent is in the zero-deviation case).

>>> from symabs.spec.parse import load_spec
>>> c = agent_classes(load_spec("examples/paper_section6.toml"))
>>> [c.members(k) for k in range(c.n_classes)]
[['1', '3', '4'], ['2']]
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.display import one_line
from ..spec.model import Spec

__all__ = [
    "AgentClasses",
    "agent_classes",
    "csr_of",
    "zero_deviation_vector",
    "local_spec",
    "reference_signature",
]

_POS = re.compile(r"\bx([A-Za-z0-9_]+)\b")


def csr_of(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """The neighbour lists (CSR, 0-based in the order of ``spec.agents``) of any spec.

    For an explicit spec the lists are built once per spec object and kept (read-only) for
    the last few specs: a store build asks for them once per agent (1,000 agents: 15 s
    of rebuilding them)."""
    if spec.network is not None:
        return spec.network.indptr, spec.network.indices
    for held, csr in _CSR:
        if held is spec:
            return csr
    index = {a: k for k, a in enumerate(spec.agents)}
    rows = [[index[j] for j in ag.neighbors] for ag in spec.agents.values()]
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    flat = np.array([j for r in rows for j in r], dtype=np.int64)
    indptr.flags.writeable = flat.flags.writeable = False
    _CSR.insert(0, (spec, (indptr, flat)))
    del _CSR[4:]
    return indptr, flat


_CSR: list[tuple[Spec, tuple[np.ndarray, np.ndarray]]] = []  # csr_of's last specs


def zero_deviation_vector(indptr: np.ndarray, indices: np.ndarray, m: int) -> np.ndarray:
    """Per agent, the hypotheses of Lemma 3.7 (lemma:zero:deviation): N_i^{m+1} empty and
    N_l^{m+1} empty for every l in N_i.  Vectorised over all agents.

    N_i^{m+1} is empty iff every agent i reaches along N lies within m hops.  Agent i
    reaches at least its component in the graph of mutual edges
    (:func:`_mutual_components`) and at most :func:`_ball_bound` agents lie within m hops,
    so a component larger than the bound decides "nonempty" without a search; only the
    agents it leaves undecided (small components, or a bound near N) are searched exactly
    (:func:`_far_exact`, in blocks of bounded memory).  For a 1,000,000-agent random
    geometric graph this is about a second, where the search from every agent took 20 s
    and 3 GiB.

    Examples
    --------
    A path 0 - 1 - 2 - 3 (mutual edges): at m = 1 every agent sees an agent 2 hops away
    or has a neighbour that does; at m = 3 nobody does.

    >>> indptr, indices = np.array([0, 1, 3, 5, 6]), np.array([1, 0, 2, 1, 3, 2])
    >>> zero_deviation_vector(indptr, indices, 1).tolist()
    [False, False, False, False]
    >>> zero_deviation_vector(indptr, indices, 3).tolist()
    [True, True, True, True]
    """
    indptr = np.asarray(indptr, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    n = len(indptr) - 1
    far = _far(indptr, indices, m)
    row = np.repeat(np.arange(n), np.diff(indptr))
    bad_nb = np.zeros(n, dtype=bool)
    np.logical_or.at(bad_nb, row, far[indices])
    return ~(far | bad_nb)


#: (source, agent) pairs of one block of :func:`_far_exact` (about 48 bytes each at peak)
BLOCK_PAIRS = 4_000_000


def _far(indptr: np.ndarray, indices: np.ndarray, m: int) -> np.ndarray:
    """Per agent, whether N_i^{m+1} is nonempty (see :func:`zero_deviation_vector`)."""
    n = len(indptr) - 1
    label = _mutual_components(n, indptr, indices)
    reach = np.bincount(label, minlength=n)[label]  # agents i surely reaches (itself included)
    far = reach > _ball_bound(indptr, indices, m)  # more than fit within m hops
    open_ = np.flatnonzero(~far)
    if len(open_):
        far[open_] = _far_exact(indptr, indices, open_, m)
    return far


def _mutual_components(n: int, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Component label of every agent in the graph of *mutual* edges (j in N_i and
    i in N_j).  Mutually linked agents reach each other, so agent i reaches every agent of
    its label.  Min-label hooking with full pointer jumping, vectorised."""
    row = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    fwd = row * n + indices  # the edges i -> j, as keys (sorted when each N_i is)
    if len(fwd) > 1 and not bool((fwd[1:] >= fwd[:-1]).all()):
        fwd = np.sort(fwd)
    back = np.sort(indices * n + row)  # the reversed edges (sorted queries search fast)
    if len(fwd):
        pos = np.minimum(np.searchsorted(fwd, back), len(fwd) - 1)
        both = back[fwd[pos] == back]
    else:
        both = fwd
    u, v = both // n, both % n
    keep = u < v  # each mutual pair once, no self loop
    u, v = u[keep], v[keep]
    label = np.arange(n, dtype=np.int64)
    while len(u):
        lu, lv = label[u], label[v]
        differ = lu != lv
        if not differ.any():
            break
        u, v, lu, lv = u[differ], v[differ], lu[differ], lv[differ]
        np.minimum.at(label, np.maximum(lu, lv), np.minimum(lu, lv))  # hook a root lower
        while True:  # full pointer jumping: every label is a root again
            nxt = label[label]
            if np.array_equal(nxt, label):
                break
            label = nxt
    return label


def _ball_bound(indptr: np.ndarray, indices: np.ndarray, m: int) -> np.ndarray:
    """An upper bound of |{i} u N_i^1 u .. u N_i^m| per agent: B_0 = 1 and
    B_k(i) = min(n, 1 + sum_{j in N_i} B_{k-1}(j)) (the ball of radius k lies in {i} and
    the balls of radius k - 1 of the neighbours)."""
    n = len(indptr) - 1
    row = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    b = np.ones(n, dtype=np.int64)
    for _ in range(m):
        s = np.bincount(row, weights=b[indices].astype(np.float64), minlength=n)
        b = np.minimum(1 + s, n).astype(np.int64)  # exact below 2^53 > n
    return b


def _far_exact(indptr: np.ndarray, indices: np.ndarray, sources: np.ndarray, m: int) -> np.ndarray:
    """For each of ``sources``, whether its layer N^{m+1} is nonempty: one breadth-first
    search on (source, agent) pairs from a block of sources at once, the blocks cut so
    that a block's pairs (at most the ball bound of radius m + 1) stay near
    :data:`BLOCK_PAIRS`.  The pairs of the blocks done so far, extrapolated to all
    sources, above :data:`symabs.model.neighbors.MAX_LAYER_BYTES` / 48 (the limit of the
    search from every agent) is refused with that estimate."""
    from ..core.errors import ResourceRefusal
    from .neighbors import MAX_LAYER_BYTES

    n = len(indptr) - 1
    cost = np.cumsum(_ball_bound(indptr, indices, m + 1)[sources])
    cuts = np.searchsorted(cost, np.arange(BLOCK_PAIRS, int(cost[-1]), BLOCK_PAIRS))
    out = np.zeros(len(sources), dtype=bool)
    pairs = 0
    for a, b in zip([0, *cuts.tolist()], [*cuts.tolist(), len(sources)], strict=True):
        if b > a:
            out[a:b], got = _far_block(indptr, indices, sources[a:b], m, n)
            pairs += got
            est = pairs * len(sources) // b
            if est * 48 > MAX_LAYER_BYTES:
                raise ResourceRefusal(
                    f"the layers N^{m + 1} of {len(sources):,} of {n:,} agents (about "
                    f"{est:,} (agent, agent) pairs, extrapolated from {b:,}; "
                    f"breadth-first search to depth {m + 1})",
                    est * 48,
                    MAX_LAYER_BYTES,
                )
    return out


def _sorted_unique(a: np.ndarray) -> np.ndarray:
    """``np.unique`` of a 1-D integer array (sorted, each value once), without numpy 2's
    masked-array check, whose first use imports ``numpy.ma`` (17 ms of ``symabs verify``'s
    0.5 s; issue 27 item 2).

    Examples
    --------
    >>> _sorted_unique(np.array([3, 1, 3, 2, 1])).tolist()
    [1, 2, 3]
    >>> _sorted_unique(np.array([], dtype=np.int64)).tolist()
    []
    """
    a = np.sort(a)
    return a[np.concatenate(([True], a[1:] != a[:-1]))] if len(a) else a


def _far_block(
    indptr: np.ndarray, indices: np.ndarray, sources: np.ndarray, m: int, n: int
) -> tuple[np.ndarray, int]:
    """Whether N^{m+1} of each of ``sources`` is nonempty, and the (source, agent) pairs
    the search visited."""
    s = len(sources)
    deg = np.diff(indptr)
    src = np.arange(s, dtype=np.int64)
    node = np.asarray(sources, dtype=np.int64)
    visited = np.sort(src * n + node)
    for k in range(m + 1):
        reps = deg[node]
        total = int(reps.sum())
        s2 = np.repeat(src, reps)
        start = np.repeat(indptr[node], reps)
        within = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(reps) - reps, reps)
        key = _sorted_unique(s2 * n + indices[start + within])
        pos = np.minimum(np.searchsorted(visited, key), max(len(visited) - 1, 0))
        new = key[visited[pos] != key]
        if k == m:  # layer m + 1: nonempty or not
            out = np.zeros(s, dtype=bool)
            out[new // n] = True
            return out, len(visited) + len(new)
        visited = np.sort(np.concatenate([visited, new]))
        src, node = new // n, new % n
    raise AssertionError("unreachable")  # pragma: no cover


def _canonical_text(spec: Spec, agent: str) -> str:
    ag = spec.agents[agent]
    if ag.dynamics is None:
        return "<no dynamics>"
    pos = {agent: "s", **{j: f"n{k + 1}" for k, j in enumerate(ag.neighbors)}}
    return _POS.sub(lambda mt: "x" + pos.get(mt.group(1), "?" + mt.group(1)), ag.dynamics.text)


@dataclass(frozen=True)
class AgentClasses:
    """``labels[k]`` is the class of the k-th agent (spec order); class c has the key
    ``keys[c]`` and its first member as representative."""

    ids: Any  # a sequence of agent ids in spec order (a list, or range-like for networks)
    labels: np.ndarray
    keys: list[dict[str, Any]]
    first: np.ndarray  # index of each class's first member

    def __repr__(self) -> str:
        return one_line(
            "AgentClasses", [f"{len(self.ids):,} agents", f"{self.n_classes:,} classes"]
        )

    @property
    def n_classes(self) -> int:
        return len(self.keys)

    def representative(self, c: int) -> str:
        return self.ids[int(self.first[c])]

    def size(self, c: int) -> int:
        return int(np.count_nonzero(self.labels == c))

    def members(self, c: int) -> list[str]:
        return [self.ids[int(k)] for k in np.nonzero(self.labels == c)[0]]

    def class_of(self, agent: str) -> int:
        return int(self.labels[self.ids.index(agent)])

    def to_json(self, member_limit: int | None = None) -> list[dict[str, Any]]:
        """One entry per class: key, size, representative and members (all, or the first
        ``member_limit`` with ``members_truncated``)."""
        out = []
        for c in range(self.n_classes):
            idx = np.nonzero(self.labels == c)[0]
            shown = idx if member_limit is None else idx[:member_limit]
            entry = {
                "class": c,
                "size": int(len(idx)),
                "representative": self.representative(c),
                "key": self.keys[c],
                "members": [self.ids[int(k)] for k in shown],
            }
            if len(shown) < len(idx):
                entry["members_truncated"] = True
            out.append(entry)
        return out


class _NetworkIds:
    """The ids "1" .. "N" of a network spec without a list of N strings."""

    def __init__(self, n: int) -> None:
        self.n = n

    def __getitem__(self, k: int) -> str:
        return str(int(k) + 1)

    def __len__(self) -> int:
        return self.n

    def index(self, agent: str) -> int:
        if not agent.isdigit() or not 1 <= int(agent) <= self.n:
            raise ValueError(agent)
        return int(agent) - 1


def agent_classes(spec: Spec, zero_dev: np.ndarray | None = None) -> AgentClasses:
    """The classes of the spec's agents under the design's m (see the module docstring)."""
    m = spec.design.m if spec.design is not None else 1
    indptr, indices = csr_of(spec)
    if zero_dev is None:
        zero_dev = zero_deviation_vector(indptr, indices, m)
    if spec.network is not None:
        deg = np.diff(indptr)
        code = deg * 2 + zero_dev.astype(np.int64)
        uniq, first, labels = np.unique(code, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")  # classes numbered by first member
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        keys = [
            {
                "zero_deviation": bool(uniq[c] % 2),
                "neighbours": int(uniq[c] // 2),
                "dynamics": spec.network.canonical(int(uniq[c] // 2)),
            }
            for c in order
        ]
        return AgentClasses(_NetworkIds(spec.network.n), rank[labels], keys, first[order])
    ids = list(spec.agents)
    seen: dict[tuple, int] = {}
    labels = np.empty(len(ids), dtype=np.int64)
    found: list[dict[str, Any]] = []
    firsts: list[int] = []
    for k, a in enumerate(ids):
        key = (bool(zero_dev[k]), len(spec.agents[a].neighbors), _canonical_text(spec, a))
        if key not in seen:
            seen[key] = len(found)
            found.append({"zero_deviation": key[0], "neighbours": key[1], "dynamics": key[2]})
            firsts.append(k)
        labels[k] = seen[key]
    return AgentClasses(ids, labels, found, np.array(firsts, dtype=np.int64))


def local_spec(spec: Spec, agent: str, radius: int) -> Spec:
    """The sub-network that agent ``agent``'s abstraction reads: the agents within
    ``radius`` hops along N (breadth-first over neighbours), as an explicit spec.

    Agents closer than ``radius`` keep their neighbours and dynamics; those at distance
    exactly ``radius`` keep the neighbours inside the ball and the dynamics ``0``.  With
    ``radius = m + 1`` the layers N_i^0 .. N_i^{m+1} of ``agent`` are those of the whole
    network (Definition 3.3 only follows neighbour lists of agents at distance <= m), hence
    the same m-neighbour set, ordering and case of Definition 3.4; every f_l read by the
    reference IVP of ``agent`` (l within distance m - 1 or m) is the network's own.  The
    design (N_max, dt, d_max, zeta_i) must come from the whole network, never from this
    sub-spec."""
    import dataclasses

    from ..spec.expressions import parse_expression
    from ..spec.model import Agent

    indptr, indices = csr_of(spec)
    ids = _NetworkIds(spec.network.n) if spec.network is not None else list(spec.agents)
    start = ids.index(agent)
    depth = {start: 0}
    frontier = [start]
    for k in range(radius):
        nxt = []
        for a in frontier:
            for b in indices[indptr[a] : indptr[a + 1]].tolist():
                if b not in depth:
                    depth[b] = k + 1
                    nxt.append(b)
        frontier = nxt
    dim = spec.system.dimension if spec.system is not None else 1
    agents: dict[str, Any] = {}
    inside = {ids[b] for b in depth}
    for b, dd in depth.items():
        aid = ids[b]
        if dd < radius:
            agents[aid] = spec.agents[aid]
        else:
            nb = (
                tuple(j for j in spec.agents[aid].neighbors if j in inside)
                if (spec.network is None)
                else tuple(
                    ids[j] for j in indices[indptr[b] : indptr[b + 1]].tolist() if j in depth
                )
            )
            zero = parse_expression("0*x" + aid, dim, {}, {aid})
            agents[aid] = Agent(aid, nb, zero, ())
    return dataclasses.replace(spec, agents=agents, network=None)


def reference_signature(spec: Spec, agent: str, m: int) -> tuple[tuple, Spec]:
    """The reference IVP of ``agent`` (Definition 3.4) up to renaming, and the sub-network
    :func:`local_spec` (radius m + 1) it was read from.

    The signature lists, per member in the order of the m-neighbour set
    (mneighbor:set:ordering), whether it moves (its f_l enters the IVP) and, for a moving
    member, its dynamics text with every agent replaced by its position in the order and
    its neighbours' positions.  Two agents with equal signatures (and equal
    :func:`agent_classes` keys) integrate the same IVP from the same offsets, hence the
    same chi_i(dt) and margins on every configuration: the falsifier and the workspace
    check (``agent.i.falsifier``, ``agent.i.workspace``) give them the same verdict.

    Examples
    --------
    >>> from symabs.spec.parse import load_spec
    >>> spec = load_spec("examples/paper_section6.toml")
    >>> reference_signature(spec, "1", 2)[0] == reference_signature(spec, "3", 2)[0]
    True
    >>> reference_signature(spec, "1", 2)[0] == reference_signature(spec, "4", 2)[0]
    False
    """
    from .trajectories import ReferenceSystem

    sub = local_spec(spec, agent, m + 1)
    ref = ReferenceSystem.build(sub, agent, m)
    pos = {a: k for k, a in enumerate(ref.order)}

    def canon(a: str) -> str:
        e = ref.dyn.exprs[a]
        text = e.text if e is not None else "<no dynamics>"
        return _POS.sub(lambda mt: f"x@{pos.get(mt.group(1), '?' + mt.group(1))}", text)

    members = tuple(
        (canon(a), tuple(pos.get(j, -1) for j in ref.dyn.neighbors[a])) if mv else ("frozen",)
        for a, mv in zip(ref.order, ref.moving, strict=True)
    )
    return members, sub
