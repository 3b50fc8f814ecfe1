"""A spec from a graph and a dynamics template: :func:`spec_from_graph` (Section 2).

The agents are the graph's nodes (in its order, ids ``str(node)``) and the neighbour set N_i
of agent i is ``G.neighbors(i)`` -- for a directed graph its successors: an edge i -> j says
that f_i reads x_j (general:feedback:law).  The dynamics are a template of the ``[network]``
language (:mod:`symabs.spec.templates`: ``x_i``, ``x_j``, ``sum_j``, ``mean_j``), given as a
string or as a sympy expression in the symbols ``x_i``, ``x_j`` and undefined functions
``sum_j``/``mean_j`` (converted by :func:`symabs.spec.sympy_text.expression_text`, never
``sympify``); or a mapping ``id -> dynamics`` (strings or sympy) for agents that differ.
Each agent's expansion goes through :meth:`symabs.spec.model.Spec.from_dict`, so the result
is validated exactly as a TOML file with the same ``[agents]`` table would be.

The graph is read through ``G.nodes`` and ``G.neighbors`` only (a networkx ``Graph`` or
``DiGraph``; networkx is not imported here).

Examples
--------
>>> import networkx as nx
>>> s = spec_from_graph(nx.path_graph([1, 2, 3]), dynamics="sum_j(tanh(x_j - x_i))",
...                     workspace=[[-2, 2]], bounds={"vmax": "1/2"})
>>> s.agents["2"].neighbors, s.agents["2"].dynamics.text
(('1', '3'), 'tanh(x1 - x2) + tanh(x3 - x2)')
>>> s.system.dimension
1
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..core.errors import ExpressionError, SpecError
from .model import Spec
from .sympy_text import expression_text
from .templates import DynamicsTemplate

__all__ = ["spec_from_graph"]


def spec_from_graph(
    G: Any,
    *,
    dynamics: Any,
    workspace: Any = None,
    design: Mapping[str, Any] | None = None,
    bounds: Mapping[str, Any] | None = None,
    parameters: Mapping[str, Any] | None = None,
    scenario: Mapping[str, Any] | None = None,
    tasks: Mapping[str, Any] | None = None,
    dimension: int | None = None,
    source: str = "<graph>",
) -> Spec:
    """A validated :class:`~symabs.spec.model.Spec` of the agents of a graph.

    Parameters
    ----------
    G : networkx.Graph or networkx.DiGraph
        Nodes are agents (ids ``str(node)``: letters, digits or ``_``); N_i is
        ``G.neighbors(i)`` in the graph's order (successors for a directed graph).
    dynamics : str, sympy expression or mapping
        A ``[network]`` template (one f for every agent), or ``{node: dynamics}``, each an
        expression of the restricted language in the agents' own ids (``x2 - x1``).
    workspace : list of [lo, hi], optional
        ``system.workspace``; its length is the dimension n unless ``dimension`` is given.
    design, bounds, parameters, scenario, tasks : mapping, optional
        The sections of the same name, in the TOML's shape (docs/spec.md).
    dimension : int, optional
        ``system.dimension`` (default: the workspace's length, else 1).

    Raises
    ------
    SpecError
        Any field the TOML validation refuses, named as in a file (``agents.3.dynamics``),
        or ``dynamics`` when the template itself is not valid.
    """
    nodes = list(G.nodes)
    ids = [str(v) for v in nodes]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise SpecError("graph.nodes", dup, "two nodes have the same id str(node)")
    agents: dict[str, Any] = {}
    texts = _dynamics_texts(dynamics, nodes, G)
    for v, aid in zip(nodes, ids, strict=True):
        agents[aid] = {"neighbors": [str(u) for u in G.neighbors(v)], "dynamics": texts[aid]}
    raw: dict[str, Any] = {}
    if workspace is not None or dimension is not None:
        dim = dimension if dimension is not None else len(workspace)
        raw["system"] = {"dimension": dim}
        if workspace is not None:
            raw["system"]["workspace"] = workspace
    if parameters:
        raw["parameters"] = dict(parameters)
    raw["agents"] = agents
    for name, section in (
        ("bounds", bounds),
        ("design", design),
        ("scenario", scenario),
        ("tasks", tasks),
    ):
        if section is not None:
            raw[name] = dict(section)
    return Spec.from_dict(raw, source=source)


def _dynamics_texts(dynamics: Any, nodes: list[Any], G: Any) -> dict[str, str]:
    """The expression text of every agent: a template expanded, or the mapping's entries."""
    if isinstance(dynamics, Mapping):
        by_id = {str(k): v for k, v in dynamics.items()}
        missing = [str(v) for v in nodes if str(v) not in by_id]
        if missing:
            raise SpecError(f"dynamics.{missing[0]}", None, "every agent needs its dynamics f_i")
        extra = sorted(set(by_id) - {str(v) for v in nodes})
        if extra:
            raise SpecError(f"dynamics.{extra[0]}", by_id[extra[0]], "not a node of the graph")
        return {k: _text(v, f"dynamics.{k}") for k, v in by_id.items()}
    text = _text(dynamics, "dynamics")
    try:
        template = DynamicsTemplate.parse(text)
    except ExpressionError as exc:
        raise SpecError("dynamics", text, str(exc)) from None
    return {str(v): template.expand(str(v), tuple(str(u) for u in G.neighbors(v))) for v in nodes}


def _text(dyn: Any, where: str) -> str:
    try:
        return expression_text(dyn)
    except ExpressionError as exc:
        raise SpecError(where, str(dyn)[:80], str(exc)) from None
