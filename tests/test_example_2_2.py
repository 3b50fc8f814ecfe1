"""Example 2.2 (example) and the Definition 3.4 cases of Example 3.6."""

from __future__ import annotations

import json

from proofs import run_module
from symabs.model.neighbors import neighborhood, network


def test_layers_of_example(example22):
    g = network(example22)
    nb = neighborhood(g, "1", 3)
    assert [list(x) for x in nb.layers] == [["1"], ["6", "2"], ["5", "3", "7"], ["4", "8"]]
    assert nb.order == ("1", "6", "2", "5", "3", "7", "4", "8")
    assert [list(x) for x in neighborhood(g, "5", 2).layers] == [["5"], ["3"], ["2", "4"]]
    assert neighborhood(g, "5", 3).layers[3] == ()


def test_cli_json(tmp_path):
    from support import run_main

    r = run_main("neighbors", "examples/paper_example22.toml", "--agent", "1", "--m", "3", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["agent"] == "1" and d["m"] == 3
    assert d["layers"] == [["1"], ["6", "2"], ["5", "3", "7"], ["4", "8"]]


def test_paper_claims():
    for c in run_module("example_2_2"):
        assert c.as_expected, c
