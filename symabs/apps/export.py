"""Exports of the per-agent transition systems TS_i (Definition 3.15, individual:ts).

* networkx node-link JSON of a :class:`networkx.DiGraph` for a FIXED neighbour configuration
  (the other members of the m-neighbour set in given cells): nodes are cells by their flat
  index (:meth:`symabs.model.cells.Grid.ravel`, row-major) with attributes ``cell`` (multi-index)
  and ``center``; an edge l -> l' for every l' in Post_i(l; configuration), carrying the
  neighbour configuration as ``label`` (a string, e.g. ``"2=30,30"``) and ``configuration``
  (agent -> cell).  This is the shape of P_MAS_TG's ``MotionFts`` and TuLiP's FTS (states,
  labelled transitions).
* SCOTS v0.2 ``.scs`` files: ``grid.scs`` (``#TYPE:UNIFORMGRID``: ETA = the cell widths,
  LOWER_LEFT / UPPER_RIGHT = the first and last cell centres), ``tf.scs``
  (``#TYPE:TRANSITIONFUNCTION``; the neighbour configurations are SCOTS's inputs) and
  ``inputs.json`` (input id -> configuration).  SCOTS numbers a cell
  ``sum_k idx_k NN[k]`` with the first coordinate fastest (NN[0] = 1,
  NN[k] = NN[k-1] counts[k-1]); the inputs of the default export (every configuration)
  run the other way, the last member and within a cell the last coordinate fastest
  (:data:`INPUT_ID_ORDER`, the ``input_id`` key of ``inputs.json``); ``NO_PRE[k M + j]``
  and ``PRE_PTR[k M + j]`` index the pre states of post state k under input j in
  ``PRE``, ``NO_POST[i M + j]`` counts the posts of state i under input j (SCOTS's
  ``TransitionFunction``).

Successors are the engine's (:meth:`symabs.engine.transys.AgentAbstraction.posts`, or
:meth:`symabs.engine.transys.TransitionTable.successors` for a table): the cells inside the
workspace; the ones dropped outside are counted in the metadata.  Readers for both formats
give the relation back for round trips.  Requests that do not fit raise
:class:`~symabs.core.errors.ResourceRefusal` with the estimate.

Examples
--------
>>> from symabs.theory.design import design
>>> from symabs.spec.parse import load_spec
>>> from symabs.engine.transys import AgentAbstraction
>>> ab = AgentAbstraction(design(load_spec("examples/paper_section6.toml")), "1")
>>> g = to_networkx(ab, {"2": [30, 30]})
>>> src = int(ab.grid.ravel([41, 30]))
>>> g.number_of_nodes(), src, sorted(g.successors(src))[:2]
(1936, 1834, [1701, 1702])
>>> g.nodes[1701]["cell"], g.edges[src, 1701]["label"]
([38, 29], '2=30,30')
>>> post = ab.post([[41, 30], [30, 30]]).successors
>>> [g.nodes[s]["cell"] for s in sorted(g.successors(src))] == post
True
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import SpecError
from .bulk_io import complete_files
from .frozen_posts import (
    EXPORT_LIMIT,
    Progress,
    Source,
    check_export_size,
    configuration_label,
    export_bytes,
    frozen_posts,
    neighbour_cells,
    split_source,
)
from .scots import write_scots

__all__ = ["to_networkx", "write_networkx", "read_networkx", "export"]


def to_networkx(
    source: Source, neighbours: Mapping[str, Any] | Sequence[Any], limit_bytes: int = EXPORT_LIMIT
):
    """The DiGraph of TS_i for a fixed neighbour configuration (see the module doc)."""
    import networkx as nx

    ab, _ = split_source(source)
    grid = ab.grid
    others = neighbour_cells(ab, neighbours)
    check_export_size(
        f"the graph of agent {ab.agent} ({grid.n_cells:,} cells)",
        export_bytes(ab, 1, 160, 200),
        limit_bytes,
    )
    lens, flat = frozen_posts(source, others)
    label = configuration_label(ab, others)
    conf = {a: c for a, c in zip(ab.order[1:], others, strict=False)}
    g = nx.DiGraph(
        agent=ab.agent,
        order=list(ab.order),
        neighbours=conf,
        counts=list(grid.counts),
        rule="Post_i (planning:condition), the engine's rule",
    )
    cells = grid.unravel(np.arange(grid.n_cells))
    centers = grid.centers(cells)
    for k in range(grid.n_cells):
        g.add_node(k, cell=cells[k].tolist(), center=centers[k].tolist())
    src = np.repeat(np.arange(grid.n_cells), lens)
    g.add_edges_from(
        (int(a), int(b), {"label": label, "configuration": conf})
        for a, b in zip(src, flat, strict=False)
    )
    return g


def write_networkx(
    path: str | Path,
    source: Source,
    neighbours: Mapping[str, Any] | Sequence[Any],
    limit_bytes: int = EXPORT_LIMIT,
) -> Path:
    """Node-link JSON (``networkx.node_link_data``, key ``edges``) of :func:`to_networkx`."""
    import networkx as nx

    g = to_networkx(source, neighbours, limit_bytes)
    out = Path(path)
    with complete_files(out) as (tmp,):
        tmp.write_text(json.dumps(nx.node_link_data(g, edges="edges")) + "\n")
    return out


def read_networkx(path: str | Path):
    """The DiGraph back from node-link JSON written by :func:`write_networkx`."""
    import networkx as nx

    return nx.node_link_graph(json.loads(Path(path).read_text()), directed=True, edges="edges")


def export(
    source: Source,
    path: str | Path,
    fmt: str,
    *,
    neighbours: Mapping[str, Any] | Sequence[Any] | None = None,
    inputs: Sequence[Any] | None = None,
    limit_bytes: int = EXPORT_LIMIT,
    progress: Progress | None = None,
) -> list[Path]:
    """One entry point for ``symabs table --export PATH --format networkx|scs``: networkx
    needs ``neighbours``; scs writes into the directory ``path`` (``inputs`` default all)."""
    if fmt == "networkx":
        if neighbours is None:
            raise SpecError(
                "neighbours", None, "the networkx export needs a fixed neighbour configuration"
            )
        return [write_networkx(path, source, neighbours, limit_bytes)]
    if fmt == "scs":
        return list(write_scots(path, source, inputs, limit_bytes, progress).values())
    raise SpecError("format", fmt, "expected 'networkx' or 'scs'")
