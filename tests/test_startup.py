"""Start-up of the CLI (issue 27 item 2): ``symabs verify`` loads only what it uses.

``symabs verify examples/paper_section6.toml`` needs numpy, mpmath and z3 (the control
obligations, controler:consistency); it must not load networkx (the m-neighbour sets of
Section 2 are computed on :class:`symabs.model.neighbors.Digraph`), sympy, numba, matplotlib
or importlib.metadata (read only for ``--version``); ``import symabs.cli.main`` alone (``--help``,
usage errors) loads none of numpy, mpmath and z3 either.  The Digraph is checked against
networkx's BFS (an independent oracle: shortest-path lengths define the layers N_i^k of
Definition 2.1, mneighbor:set:ordering).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import networkx as nx
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.model.neighbors import (
    Digraph,
    layers,
    n_max,
    neighbor_set,
    network,
    theorem_5_5_applies,
    zero_deviation_applies,
)

ROOT = Path(__file__).resolve().parent.parent
NOT_NEEDED = ("networkx", "sympy", "numba", "matplotlib", "importlib.metadata", "scipy")

_PROBE = """
import contextlib, io, json, sys
from symabs.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "loaded": sorted(m for m in %r if m in sys.modules)}))
"""


def _loaded(*args: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE % (NOT_NEEDED,), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    return json.loads(out.stdout.splitlines()[-1])


def test_verify_loads_only_what_it_uses():
    got = _loaded(
        "verify", "examples/paper_section6.toml", "--json", "--quiet", "--time-budget", "0"
    )
    assert got == {"rc": 0, "loaded": []}


def test_the_cli_module_alone_loads_no_numerics():
    """``symabs --help`` and a usage error load none of the numerical libraries."""
    heavy = ("importlib.metadata", "mpmath", "numpy", "z3", *NOT_NEEDED)
    code = f"import symabs.cli.main, sys; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.split() == ["[]"], out.stdout + out.stderr


def test_version_is_read_when_asked():
    from importlib.metadata import version

    import symabs

    out = subprocess.run(
        [sys.executable, "-m", "symabs.cli.main", "--version"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 0
    assert out.stdout.strip() == f"symabs {version('symabs')}" == f"symabs {symabs.__version__}"


_graphs = st.integers(1, 9).flatmap(
    lambda n: st.dictionaries(
        st.sampled_from([str(i) for i in range(n)]),
        st.sets(st.sampled_from([str(i) for i in range(n)]), max_size=3),
        min_size=n,
        max_size=n,
    )
)


@settings(max_examples=60, deadline=None)
@given(_graphs, st.integers(1, 4))
def test_digraph_layers_equal_networkx_bfs(pred, m):
    """N_i^k = the agents at distance exactly k to i in G (edges l -> i for l in N_i),
    by networkx's shortest paths on the reversed graph, for the Digraph and for networkx."""
    pred = {i: sorted(nb - {i}) for i, nb in pred.items()}
    g = network(pred)
    assert isinstance(g, Digraph)
    h = g.to_networkx()
    assert sorted(h.edges) == sorted((l, i) for i, nb in pred.items() for l in nb)
    rev = h.reverse()
    for i in pred:
        dist = nx.single_source_shortest_path_length(rev, i, cutoff=m)
        want = [{a for a, d in dist.items() if d == k} for k in range(m + 1)]
        assert [set(layer) for layer in layers(g, i, m)] == want
        assert layers(g, i, m) == layers(h, i, m)
        assert neighbor_set(g, i, m) == frozenset(dist)
        assert zero_deviation_applies(g, i, m) == zero_deviation_applies(h, i, m)
    assert n_max(g) == max(d for _, d in h.in_degree) == n_max(h)
    assert theorem_5_5_applies(g, m) == theorem_5_5_applies(h, m)
