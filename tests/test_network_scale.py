"""Network scale: [network] specs, dynamics templates, the vectorised Lemma 3.7 test
(lemma:zero:deviation), equivalence classes of agents and verify by class (issue 11).

Oracles are written here: networkx's per-agent BFS for Lemma 3.7's hypotheses, an O(N^2)
distance matrix for the random geometric graph, the per-agent verify for the class verify,
numpy means for the template expansion.
"""

from __future__ import annotations

from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from inprocess import cli

from symabs.certify.verify import verify
from symabs.core.errors import SpecError
from symabs.model.agent_classes import agent_classes, local_spec, zero_deviation_vector
from symabs.model.neighbors import neighborhood, network, zero_deviation_applies
from symabs.spec.generate import random_geometric, rgg_edges, ring, write_network
from symabs.spec.parse import load_spec, parse_spec
from symabs.spec.templates import DynamicsTemplate


def _write(tmp_path, n, m=2, seed=3, degree=4.0, name="net.toml"):
    text, arrays = random_geometric(n, degree=degree, m=m, seed=seed)
    write_network(tmp_path / name, text, arrays)
    return tmp_path / name


# -- templates ----------------------------------------------------------------------
@given(st.integers(0, 7), st.integers(0, 2**31 - 1))
def test_template_expansion_is_the_mean(degree: int, seed: int) -> None:
    """sat(mean_j(x_j - x_i), rho) expands to an expression whose value is the numpy mean."""
    from symabs.spec.expressions import parse_expression

    t = DynamicsTemplate.parse("sat(mean_j(x_j - x_i), rho)")
    nb = tuple(str(k) for k in range(2, degree + 2))
    expr = parse_expression(t.expand("1", nb), 2, {"rho": Fraction(10)}, {"1", *nb})
    rng = np.random.default_rng(seed)
    pos = {a: rng.normal(scale=3.0, size=(5, 2)) for a in ("1", *nb)}
    mean = np.mean([pos[j] - pos["1"] for j in nb], axis=0) if nb else np.zeros((5, 2))
    norm = np.linalg.norm(mean, axis=-1, keepdims=True)
    want = np.where(norm < 10, mean, 10 * mean / np.maximum(norm, 1e-300))
    assert np.allclose(expr.evaluate(pos), want, atol=1e-12)
    assert expr.translation_invariant


@pytest.mark.parametrize(
    "text, why",
    [
        ("x_j - x_i", "outside sum_j"),
        ("sum_j(sum_j(x_j))", "inside another"),
        ("x3 - x_i", "reads x3"),
        ("sum_j(x_j, x_i)", "one argument"),
        ("__import__('os').system('id')", "attribute"),
        ("mean_j(x_j - x_i) + nope", "unknown name"),
    ],
)
def test_bad_templates_name_the_field(tmp_path, text: str, why: str) -> None:
    p = _write(tmp_path, 30)
    src = p.read_text().replace('"sat(mean_j(x_j - x_i), rho)"', "'''" + text + "'''")
    with pytest.raises(SpecError) as exc:
        parse_spec(src, base=tmp_path)
    assert exc.value.field == "network.dynamics"
    assert why in str(exc.value)


@pytest.mark.parametrize(
    "indptr, indices, why",
    [
        ([0, 1, 2, 3], [0, 2, 0], "self-loop"),
        ([0, 2, 2, 3], [1, 1, 0], "duplicate"),
        ([0, 1, 2, 3], [1, 5, 0], "lie in"),
        ([0, 1, 2], [1, 0], "N+1"),
        ([0, 2, 1, 3], [1, 2, 0], "non-decreasing"),
    ],
)
def test_bad_neighbour_files(tmp_path, indptr, indices, why) -> None:
    np.savez(tmp_path / "e.npz", indptr=np.array(indptr), indices=np.array(indices))
    text = (
        '[system]\ndimension = 2\n[network]\nagents = 3\nneighbors = "e.npz"\n'
        'dynamics = "sum_j(x_j - x_i)"\n'
    )
    with pytest.raises(SpecError) as exc:
        parse_spec(text, base=tmp_path)
    assert exc.value.field == "network.neighbors"
    assert why in str(exc.value)


def test_network_and_agents_are_exclusive(tmp_path) -> None:
    p = _write(tmp_path, 20)
    with pytest.raises(SpecError, match="either"):
        parse_spec(p.read_text() + '\n[agents]\n1 = { dynamics = "0" }\n', base=tmp_path)


def test_lazy_agents_match_an_explicit_spec(tmp_path) -> None:
    spec = load_spec(_write(tmp_path, 60))
    assert len(spec.agents) == 60 and "60" in spec.agents and "61" not in spec.agents
    assert "007" not in spec.agents and 7 not in spec.agents
    net = spec.network
    for k in (0, 17, 59):
        a = spec.agents[str(k + 1)]
        row = net.indices[net.indptr[k] : net.indptr[k + 1]]
        assert a.neighbors == tuple(str(j + 1) for j in row)


# -- the graph layer ------------------------------------------------------------------
def test_rgg_edges_against_all_pairs() -> None:
    rng = np.random.default_rng(5)
    pts = rng.random((300, 2))
    r = 0.09
    indptr, indices = rgg_edges(pts, r)
    d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
    want = (d2 <= r * r) & ~np.eye(300, dtype=bool)
    got = np.zeros_like(want)
    for k in range(300):
        got[k, indices[indptr[k] : indptr[k + 1]]] = True
    assert (got == want).all()


@given(st.integers(2, 12), st.integers(0, 10**6), st.integers(1, 4))
def test_zero_deviation_vector_against_networkx(n: int, seed: int, m: int) -> None:
    """Lemma 3.7's hypotheses, vectorised, equal networkx's BFS per agent."""
    rng = np.random.default_rng(seed)
    adj = (rng.random((n, n)) < rng.uniform(0.05, 0.4)) & ~np.eye(n, dtype=bool)
    rows = [np.nonzero(adj[k])[0] for k in range(n)]
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])])
    indices = np.concatenate(rows) if n else np.zeros(0, dtype=int)
    got = zero_deviation_vector(indptr, indices.astype(np.int64), m)
    g = nx.DiGraph()
    g.add_nodes_from(str(k) for k in range(n))
    g.add_edges_from((str(j), str(k)) for k in range(n) for j in rows[k])
    want = [zero_deviation_applies(g, str(k), m) for k in range(n)]
    assert got.tolist() == want


@given(
    st.integers(1, 70),
    st.integers(0, 10**6),
    st.integers(1, 5),
    st.sampled_from(["directed", "mutual", "mixed"]),
    st.integers(1, 4),
)
def test_zero_deviation_shortcut_against_the_search_from_every_agent(
    n: int, seed: int, m: int, kind: str, blocks: int
) -> None:
    """The component shortcut of :func:`zero_deviation_vector` (issue 27 item 4) decides
    Lemma 3.7's hypotheses (lemma:zero:deviation) as the breadth-first search from every
    agent does (the oracle, written here on networkx), on sparse graphs of several
    components (where the shortcut decides most agents) and with the exact search cut into
    blocks of a few pairs."""
    import symabs.model.agent_classes as ac

    rng = np.random.default_rng(seed)
    adj = (rng.random((n, n)) < rng.uniform(0.0, 4.0 / n)) & ~np.eye(n, dtype=bool)
    if kind == "mutual":
        adj |= adj.T
    elif kind == "mixed":
        adj |= adj.T & (rng.random((n, n)) < 0.5)
    rows = [np.nonzero(adj[k])[0] for k in range(n)]
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    indices = np.concatenate(rows).astype(np.int64)
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from((k, j) for k in range(n) for j in rows[k])
    far = [
        max(nx.single_source_shortest_path_length(g, k).values(), default=0) > m for k in range(n)
    ]
    want = [not (far[k] or any(far[j] for j in rows[k])) for k in range(n)]
    old = ac.BLOCK_PAIRS
    ac.BLOCK_PAIRS = [4_000_000, 50, 7, 1][blocks - 1]
    try:
        got = zero_deviation_vector(indptr, indices, m)
    finally:
        ac.BLOCK_PAIRS = old
    assert got.tolist() == want


@pytest.mark.parametrize("agent", ["1", "9", "33"])
def test_local_spec_keeps_the_neighbourhood(tmp_path, agent: str) -> None:
    spec = load_spec(_write(tmp_path, 80, m=2, degree=5.0))
    m = spec.design.m
    sub = local_spec(spec, agent, m + 1)
    whole = neighborhood(network(spec), agent, m)
    part = neighborhood(network(sub), agent, m)
    assert whole.order == part.order and whole.case == part.case and whole.frozen == part.frozen


# -- classes and verify by class ---------------------------------------------------------
def test_section6_classes() -> None:
    c = agent_classes(load_spec("examples/paper_section6.toml"))
    assert [c.members(k) for k in range(c.n_classes)] == [["1", "3", "4"], ["2"]]


@pytest.mark.slow  # every agent's workspace check, twice (issue 24: none sampled away)
def test_verify_by_class_agrees_with_per_agent(tmp_path) -> None:
    """Every agent's per-agent status equals its class representative's (the oracle is the
    per-agent verify of the same spec)."""
    spec = load_spec(_write(tmp_path, 40, m=2, degree=3.0, seed=11))
    per_agent = verify(spec, falsify=False, by_class=False)
    by_class = verify(spec, falsify=False, by_class=True)
    assert by_class.by_class and not per_agent.by_class
    classes = by_class.classes
    st_pa = {o.id: o.status for o in per_agent.obligations}
    st_bc = {o.id: o.status for o in by_class.obligations}
    kinds = {o.id.split(".", 2)[2] for o in by_class.obligations if o.id.startswith("agent.")}
    kinds -= {"falsifier", "workspace"}
    for k, agent in enumerate(spec.agents):
        rep = classes.representative(int(classes.labels[k]))
        for kind in kinds:
            assert st_pa[f"agent.{agent}.{kind}"] == st_bc[f"agent.{rep}.{kind}"], (agent, kind)
    assert per_agent.exit_code == by_class.exit_code
    js = by_class.to_json()
    assert js["mode"] == "classes"
    assert sum(c["size"] for c in js["classes"]) == 40
    assert sorted(a for c in js["classes"] for a in c["members"]) == sorted(spec.agents)


@pytest.mark.slow  # issue 27 item 5: 4-5 s on the loaded 2-core machine
def test_wrong_constant_is_refuted_by_class(tmp_path) -> None:
    p = _write(tmp_path, 50, m=1, degree=4.0)
    text = p.read_text().replace('"sat(mean_j(x_j - x_i), rho)"', '"sat(sum_j(x_j - x_i), rho)"')
    spec = parse_spec(text, base=tmp_path)
    cert = verify(spec, falsify=False)
    assert cert.by_class
    refuted = {o.id for o in cert.obligations if o.status.value == "refuted"}
    assert any(i.startswith("bounds.") and i.endswith(".L1") for i in refuted), refuted
    assert int(cert.exit_code) == 1


def test_cli_generate_and_verify(tmp_path) -> None:
    out = tmp_path / "g.toml"
    code, so, err = cli("generate", "rgg", "--agents", "1500", "--m", "2", "--out", str(out))
    assert code == 0, err
    assert out.exists() and out.with_suffix(".npz").exists()
    code, so, err = cli("verify", str(out), "--json", "--time-budget", "3")
    assert code == 3, err  # 1,500 reference IVPs: what 3 s leave is network.unchecked
    import json

    js = json.loads(so)
    assert js["mode"] == "classes" and not js["ok"]
    assert [o["status"] for o in js["obligations"] if o["id"] == "network.unchecked"] == ["unknown"]
    assert js["reference_classes"]["agents_unchecked"] > 0
    code, so, err = cli("verify", str(out), "--per-agent")
    assert code == 2 and "--per-agent" in err


def test_ring_generator_is_heterogeneous() -> None:
    spec = parse_spec(ring(12))
    texts = {spec.agents[a].dynamics.text.split(",")[1] for a in spec.agents}
    assert len(texts) == 12  # no two agents share rho_k
    assert len(agent_classes(spec).keys) == 12


def test_high_degree_and_bad_files(tmp_path) -> None:
    """A star of degree 300 expands within the nesting limit (balanced sums); a plain .npy
    and an agent above MAX_DEGREE are one-line errors naming network.neighbors."""
    from symabs.spec.network import MAX_DEGREE

    def star(n: int, name: str) -> str:
        indptr = np.concatenate([[0], [n - 1], np.ones(n - 1, dtype=int)]).cumsum()
        indices = np.concatenate([np.arange(1, n), np.zeros(n - 1, dtype=int)])
        np.savez(tmp_path / name, indptr=indptr, indices=indices)
        return (
            "[system]\ndimension = 2\n[parameters]\nrho = 10\n[network]\n"
            f'agents = {n}\nneighbors = "{name}"\ndynamics = "sat(mean_j(x_j - x_i), rho)"\n'
        )

    spec = parse_spec(star(301, "s.npz"), base=tmp_path)
    assert len(spec.agents["1"].neighbors) == 300
    with pytest.raises(SpecError, match="at most") as exc:
        parse_spec(star(MAX_DEGREE + 2, "big.npz"), base=tmp_path)
    assert exc.value.field == "network.neighbors"
    np.save(tmp_path / "plain.npy", np.arange(3))
    text = star(3, "t.npz").replace('"t.npz"', '"plain.npy"')
    with pytest.raises(SpecError, match="not an .npz"):
        parse_spec(text, base=tmp_path)


def test_study_flags_checked_before_work() -> None:
    for argv in (["--lambda-low", "1,2"], ["--dmax", "0"], ["--lambda-high=-1/2"]):
        code, so, err = cli("study", "examples/paper_section6.toml", "--m", "1", *argv)
        assert code == 2 and so == "" and len(err.splitlines()) == 1, (argv, err)
