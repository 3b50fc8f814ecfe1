"""m-neighbour sets (Section 2, Definition 2.1, Lemma 3.2, Definition 3.3, Lemma 3.9).

The network is the digraph G = (N, E) with an edge (l, i) for every neighbour
l of i (l in N_i).  N_i^k is the set of agents from which i is reachable by a
path of length k and by no shorter one (i itself excluded), N_i^0 = {i}, and
the m-neighbour set is the union of N_i^0, ..., N_i^m.  Layers beyond the number of agents
N are empty (:func:`effective_m`): the spec reads ``design.m > N`` as N, ``symabs neighbors``
reads ``--m > N`` as N, and listing more than :data:`MAX_EMPTY_LAYERS` empty layers is refused
rather than allocated.

Examples
--------
Example 2.2 of the paper:

>>> from symabs.spec.parse import load_spec
>>> g = network(load_spec("examples/paper_example22.toml"))
>>> nb = neighborhood(g, "1", 3, preference=["1", "6", "2", "5", "3", "7", "4", "8"])
>>> nb.layers
(('1',), ('6', '2'), ('5', '3', '7'), ('4', '8'))
>>> neighborhood(g, "5", 3).layers
(('5',), ('3',), ('2', '4'), ())
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - networkx loads only for Digraph.to_networkx (0.1-0.2 s)
    from typing import TypeAlias

    import networkx as nx

    Graph: TypeAlias = "Digraph | nx.DiGraph"  # what the functions below accept

from ..core.errors import HypothesisViolation, SpecError, UnknownAgent

__all__ = [
    "Digraph",
    "network",
    "natural_key",
    "layers",
    "neighbor_set",
    "ordering",
    "Neighborhood",
    "neighborhood",
    "project",
    "consistent",
    "reference_case",
    "theorem_5_5_applies",
    "zero_deviation_applies",
    "n_max",
    "AllLayers",
    "all_layers",
    "effective_m",
    "MAX_EMPTY_LAYERS",
]


def natural_key(x: Hashable) -> tuple[int, int, str]:
    """Sort agent ids numerically when they are digits, else as strings."""
    s = str(x)
    return (0, int(s), "") if s.isdigit() else (1, 0, s)


class Digraph:
    """The digraph G = (N, E) of Section 2 without networkx (whose import costs 0.1-0.2 s of
    every ``symabs verify``): the part of :class:`networkx.DiGraph`'s interface the functions
    of this module read (``predecessors``, ``successors``, ``in_degree``, ``nodes[i]``,
    ``number_of_nodes``, ``i in g``, iteration in insertion order), so a networkx graph may be
    passed to them as well; :meth:`to_networkx` converts.

    Examples
    --------
    >>> g = Digraph()
    >>> g.add_node("1", order=()); g.add_edge("2", "1")
    >>> sorted(g), list(g.predecessors("1")), g.in_degree("1"), g.nodes["2"]
    (['1', '2'], ['2'], 1, {})
    >>> sorted(g.to_networkx().edges)
    [('2', '1')]
    """

    def __init__(self) -> None:
        self.nodes: dict[str, dict[str, Any]] = {}
        self._pred: dict[str, dict[str, None]] = {}  # insertion-ordered sets
        self._succ: dict[str, dict[str, None]] = {}

    def add_node(self, i: str, **attrs: Any) -> None:
        """Add ``i`` (or update its attributes)."""
        if i not in self.nodes:
            self.nodes[i], self._pred[i], self._succ[i] = {}, {}, {}
        self.nodes[i].update(attrs)

    def add_edge(self, u: str, v: str) -> None:
        """Add the edge (u, v), adding the nodes not yet there."""
        for x in (u, v):
            if x not in self.nodes:
                self.add_node(x)
        self._succ[u][v] = None
        self._pred[v][u] = None

    def predecessors(self, i: str) -> Iterable[str]:
        """The l with an edge (l, i): for ``network``, N_i."""
        return iter(self._pred[i])

    def successors(self, i: str) -> Iterable[str]:
        """The j with an edge (i, j)."""
        return iter(self._succ[i])

    def in_degree(self, i: str) -> int:
        return len(self._pred[i])

    def number_of_nodes(self) -> int:
        return len(self.nodes)

    def __contains__(self, i: object) -> bool:
        return i in self.nodes

    def __iter__(self) -> Iterator[str]:
        return iter(self.nodes)

    def __len__(self) -> int:
        return len(self.nodes)

    def __repr__(self) -> str:
        edges = sum(len(p) for p in self._pred.values())
        return f"Digraph({len(self.nodes):,} nodes, {edges:,} edges)"

    def to_networkx(self) -> nx.DiGraph:
        """The same graph as a :class:`networkx.DiGraph` (node attributes kept)."""
        import networkx as nx

        g = nx.DiGraph()
        g.add_nodes_from(self.nodes.items())
        g.add_edges_from((u, v) for v, p in self._pred.items() for u in p)
        return g


def network(spec_or_map: Any) -> Digraph:
    """The digraph G of Section 2: nodes are agent ids, edges (l, i) for l in N_i.

    Accepts a :class:`~symabs.spec.model.Spec` or a mapping ``id -> neighbours``.
    Each node carries ``neighbors`` (N_i in spec order) and ``order`` (the
    spec's ordering preference, possibly empty).  The graph is a :class:`Digraph`
    (``.to_networkx()`` for networkx's algorithms).
    """
    g = Digraph()
    if hasattr(spec_or_map, "agents"):
        for aid, ag in spec_or_map.agents.items():
            g.add_node(aid, neighbors=tuple(ag.neighbors), order=tuple(ag.order))
        for aid, ag in spec_or_map.agents.items():
            for nb in ag.neighbors:
                g.add_edge(nb, aid)
        return g
    for aid, nbs in spec_or_map.items():
        g.add_node(str(aid), neighbors=tuple(str(x) for x in nbs), order=())
    for aid, nbs in spec_or_map.items():
        for nb in nbs:
            if str(nb) == str(aid):
                raise SpecError(
                    f"agents.{aid}.neighbors", nb, "self-loop: N_i excludes i (Section 2)"
                )
            g.add_edge(str(nb), str(aid))
    return g


def _neighbors_of(g: Graph, i: str) -> Iterable[str]:
    return g.predecessors(i)


#: At most this many trailing empty layers are listed (m far above the number of agents N).
MAX_EMPTY_LAYERS = 10_000


def effective_m(g: Graph, m: int) -> int:
    """``min(m, N)``: a shortest path visits each of the N agents at most once, so N_i^k is
    empty for k >= N and every m >= N gives the same m-neighbour sets and Definition 3.4
    case as m = N (``design.m`` and ``symabs neighbors --m`` are read this way)."""
    return min(m, max(g.number_of_nodes(), 1))


def _bfs(g: Graph, i: str, m: int) -> list[set[str]]:
    """N_i^0 .. N_i^k for k <= m, stopping after the first empty layer (the rest are empty)."""
    if i not in g:
        raise UnknownAgent("agent", i, sorted(map(str, g.nodes))[:20])
    seen = {i}
    out = [{i}]
    frontier = [i]
    for _ in range(m):
        nxt: set[str] = set()
        for v in frontier:
            for u in _neighbors_of(g, v):
                if u not in seen:
                    seen.add(u)
                    nxt.add(u)
        out.append(nxt)
        if not nxt:
            break
        frontier = list(nxt)
    return out


def _raw_layers(g: Graph, i: str, m: int) -> list[set[str]]:
    """N_i^0 .. N_i^m; refused when more than MAX_EMPTY_LAYERS of them would be empty."""
    out = _bfs(g, i, m)
    missing = m + 1 - len(out)
    if missing > MAX_EMPTY_LAYERS:
        from ..spec.model import budget_refusal

        n = effective_m(g, m)
        raise budget_refusal(
            "design.m",
            m,
            f"listing the layers N_i^0 .. N_i^m of agent {i}",
            missing,
            MAX_EMPTY_LAYERS,
            "empty layers",
            hint=f"every m >= N = {n} gives the same layers: use m = {n}",
        )
    return out + [set() for _ in range(missing)]


def _layer(g: Graph, i: str, k: int) -> set[str]:
    """N_i^k, without listing empty layers (k may exceed the number of agents)."""
    ls = _bfs(g, i, k)
    return ls[k] if k < len(ls) else set()


def _sort_layer(layer: Iterable[str], pref: Sequence[str]) -> tuple[str, ...]:
    pos = {str(a): k for k, a in enumerate(pref)}
    return tuple(sorted(layer, key=lambda a: (pos.get(a, len(pos)), natural_key(a))))


def layers(
    g: Graph, i: str, m: int, preference: Sequence[str] | None = None
) -> tuple[tuple[str, ...], ...]:
    """The layers N_i^0, ..., N_i^m, each ordered (Definition 2.1).

    Inside a layer agents follow ``preference`` (default: the node's ``order``
    attribute from the spec), then natural id order.
    """
    if m < 0:
        raise HypothesisViolation(
            f"layers need m >= 0; got m={m}", label="mneighbor:set:ordering", field="m"
        )
    pref = preference if preference is not None else g.nodes[i].get("order", ()) if i in g else ()
    return tuple(_sort_layer(layer, pref) for layer in _raw_layers(g, i, m))


def neighbor_set(g: Graph, i: str, m: int) -> frozenset[str]:
    """The m-neighbour set, the union of N_i^0 .. N_i^m (Section 2)."""
    return frozenset().union(*_bfs(g, i, m))


def ordering(g: Graph, i: str, m: int, preference: Sequence[str] | None = None) -> tuple[str, ...]:
    """A strict total order of the m-neighbour set satisfying Definition 2.1
    (mneighbor:set:ordering): agents of a lower layer come first."""
    return tuple(a for layer in layers(g, i, m, preference) for a in layer)


@dataclass(frozen=True)
class Neighborhood:
    """The m-neighbourhood of one agent.

    Attributes
    ----------
    agent, m : the agent and the degree of decentralization.
    layers : N_i^0, ..., N_i^m, ordered.
    order : the total order of Definition 2.1 (the layers concatenated); this
        is the order of ``pr_i`` and of ``symabs post --cells``.
    next_layer : N_i^{m+1}; empty means Case (i) of Definition 3.4.
    """

    agent: str
    m: int
    layers: tuple[tuple[str, ...], ...]
    next_layer: tuple[str, ...]

    @property
    def order(self) -> tuple[str, ...]:
        return tuple(a for layer in self.layers for a in layer)

    @property
    def case(self) -> str:
        """``"i"`` when N_i^{m+1} is empty (reference:IVP1), else ``"ii"`` (reference:IVP2)."""
        return "i" if not self.next_layer else "ii"

    @property
    def frozen(self) -> tuple[str, ...]:
        """Agents frozen at their reference points (reference:IVP2:constant:terms)."""
        return self.layers[-1] if self.case == "ii" and self.m >= 1 else ()

    def to_json(self) -> dict[str, Any]:
        return {
            "agent": self.agent,
            "m": self.m,
            "layers": [list(layer) for layer in self.layers],
            "order": list(self.order),
            "next_layer": list(self.next_layer),
            "case": self.case,
            "frozen": list(self.frozen),
        }


def neighborhood(g: Graph, i: str, m: int, preference: Sequence[str] | None = None) -> Neighborhood:
    """Layers, order and Definition 3.4 case of agent ``i`` for degree ``m``."""
    if m < 1:
        raise HypothesisViolation(
            f"the degree of decentralization must be m >= 1 (Section 3); got m={m}",
            label="mneighbor:set:ordering",
            field="design.m",
        )
    if m > MAX_EMPTY_LAYERS:
        _raw_layers(g, i, m)  # refuses (naming this m) when too many layers would be empty
    ls = layers(g, i, m + 1, preference)
    return Neighborhood(agent=i, m=m, layers=ls[: m + 1], next_layer=ls[m + 1])


def project(config: Mapping[str, Any], order: Sequence[str]) -> tuple[Any, ...]:
    """pr_i: the entries of a full configuration for the agents of ``order`` (Section 2)."""
    return tuple(config[a] for a in order)


def consistent(li: Mapping[str, Any], ll: Mapping[str, Any]) -> bool:
    """Definition 3.3 (consistent:configurations): the configurations agree on common agents."""
    return all(li[k] == ll[k] for k in li.keys() & ll.keys())


def reference_case(g: Graph, i: str, m: int) -> str:
    """Case ``"i"`` or ``"ii"`` of Definition 3.4 (reference:trajectories)."""
    return neighborhood(g, i, m).case


def theorem_5_5_applies(g: Graph, m: int) -> bool:
    """Theorem 5.5 (discretizations:for:planning:zero:dev) needs N_i^{m+1} empty for all i."""
    return all(not _layer(g, i, m + 1) for i in g)


def zero_deviation_applies(g: Graph, i: str, m: int) -> bool:
    """Hypotheses of Lemma 3.7 (lemma:zero:deviation) for i and all its neighbours:
    N_i^{m+1} and N_l^{m+1} empty for every l in N_i; then alpha_i = 0 may be used."""
    if _layer(g, i, m + 1):
        return False
    return all(not _layer(g, l, m + 1) for l in g.predecessors(i))


def n_max(g: Graph) -> int:
    """N_max of (Nmax): the largest number of neighbours."""
    return max((g.in_degree(i) for i in g), default=0)


@dataclass(frozen=True)
class AllLayers:
    """The layers of every agent at once, in CSR form.

    ``members[k][offsets[k][a]:offsets[k][a+1]]`` is N_a^k (agent indices).
    """

    n: int
    offsets: tuple[np.ndarray, ...]
    members: tuple[np.ndarray, ...]

    def layer(self, a: int, k: int) -> np.ndarray:
        o = self.offsets[k]
        return self.members[k][o[a] : o[a + 1]]

    def sizes(self) -> np.ndarray:
        """Array (n, m+1) of |N_a^k|."""
        return np.stack([np.diff(o) for o in self.offsets], axis=1)


#: the breadth-first search of :func:`all_layers` refuses a layer needing more than this
MAX_LAYER_BYTES = 2 * 2**30


def all_layers(n: int, in_indptr: np.ndarray, in_indices: np.ndarray, m: int) -> AllLayers:
    """Layers N_a^0..N_a^m of all ``n`` agents, vectorised (no Python loop over agents).

    ``in_indices[in_indptr[a]:in_indptr[a+1]]`` are the neighbours N_a.  The
    breadth-first search runs on all sources at once on (source, node) pairs.
    """
    indptr = np.asarray(in_indptr, dtype=np.int64)
    indices = np.asarray(in_indices, dtype=np.int64)
    deg = np.diff(indptr)
    src = np.arange(n, dtype=np.int64)
    node = src.copy()
    visited = np.sort(src * n + node)
    offsets = [np.arange(n + 1, dtype=np.int64)]
    members = [node.copy()]
    for k in range(m):
        if len(node) == 0:  # every later layer is empty too (m may be as large as N)
            offsets += [np.zeros(n + 1, dtype=np.int64)] * (m - k)
            members += [node] * (m - k)
            break
        reps = deg[node]
        total = int(reps.sum())
        if (total + len(visited)) * 48 > MAX_LAYER_BYTES:  # pairs kept and sorted per layer
            from ..core.errors import ResourceRefusal

            raise ResourceRefusal(
                f"the layers N^{k + 1} of all {n:,} agents ({total + len(visited):,} (agent, "
                f"neighbour) pairs; breadth-first search to depth {m})",
                (total + len(visited)) * 48,
                MAX_LAYER_BYTES,
            )
        s2 = np.repeat(src, reps)
        start = np.repeat(indptr[node], reps)
        within = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(reps) - reps, reps)
        nb = indices[start + within]
        key = np.sort(s2 * n + nb)  # sort-based dedup (np.unique's hash path is slow here)
        if len(key):
            key = key[np.concatenate([[True], key[1:] != key[:-1]])]
        pos = np.searchsorted(visited, key)
        pos = np.minimum(pos, len(visited) - 1)
        new = key[visited[pos] != key]
        if k + 1 < m:  # the last layer is never looked up again
            visited = np.sort(np.concatenate([visited, new]))
        src, node = new // n, new % n
        counts = np.bincount(src, minlength=n)
        offsets.append(np.concatenate([[0], np.cumsum(counts)]).astype(np.int64))
        members.append(node)
    return AllLayers(n=n, offsets=tuple(offsets), members=tuple(members))
