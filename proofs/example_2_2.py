"""Example 2.2 (example): the layers and orders of agents 1 and 5 for m = 1, 2, 3, and the
Definition 3.4 cases claimed by Example 3.6 for m = 3."""

from __future__ import annotations

from pathlib import Path

from proofs import Claim
from symabs.core.status import Status
from symabs.model.neighbors import neighborhood, network
from symabs.spec.parse import load_spec

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "paper_example22.toml"

PAPER = {  # (agent, m): (m-neighbour set, N_i^m, order), as printed in Example 2.2
    ("1", 1): ({1, 2, 6}, {2, 6}, "1 6 2"),
    ("1", 2): ({1, 2, 3, 5, 6, 7}, {3, 5, 7}, "1 6 2 5 3 7"),
    ("1", 3): ({1, 2, 3, 4, 5, 6, 7, 8}, {4, 8}, "1 6 2 5 3 7 4 8"),
    ("5", 1): ({3, 5}, {3}, "5 3"),
    ("5", 2): ({2, 3, 4, 5}, {2, 4}, "5 3 2 4"),
    ("5", 3): ({2, 3, 4, 5}, set(), "5 3 2 4"),
}


def obligations(quick: bool = True) -> list[Claim]:
    g = network(load_spec(EXAMPLE))
    bad = []
    for (i, m), (nbar, layer_m, order) in PAPER.items():
        nb = neighborhood(g, i, m)
        if (
            {int(a) for a in nb.order} != nbar
            or {int(a) for a in nb.layers[m]} != layer_m
            or " ".join(nb.order) != order
        ):
            bad.append((i, m, nb.to_json()))
    out = [
        Claim(
            "Example 2.2",
            "example",
            "the m-neighbour sets, layers and orders of agents 1 "
            "and 5 (m = 1, 2, 3) of the graph of Figure fig:graph",
            "exact",
            Status.from_fuzzy(not bad),
            "decoded from the TikZ arrows",
            counterexample=bad or None,
        )
    ]
    case1 = neighborhood(g, "1", 3).case
    out.append(
        Claim(
            "Example 3.6 (agent 1, m = 3)",
            "reference:IVP2",
            "the IVP of agent 1 for m = 3 is Case (ii), with agents 4 and 8 frozen",
            "exact",
            Status.from_fuzzy(case1 == "ii"),
            f"N_1^4 is empty (N_1^3 holds all 8 agents), so Definition 3.4 gives Case "
            f"({case1}); see docs/errata.md",
            expected=Status.REFUTED,
            counterexample={"N_1^4": list(neighborhood(g, "1", 3).next_layer)},
        )
    )
    case5 = neighborhood(g, "5", 3).case
    out.append(
        Claim(
            "Example 3.6 (agent 5, m = 3)",
            "reference:IVP1",
            "the IVP of agent 5 for m = 3 is Case (i)",
            "exact",
            Status.from_fuzzy(case5 == "i"),
        )
    )
    return out
