"""Python-first specs (issue 26 item 1): Spec.from_dict, Spec.to_toml, spec_from_graph, sympy.

The round trip ``Spec.from_dict(spec_dict).to_toml()`` is checked on every bundled example
(``examples/**/*.toml``): the TOML written re-parses to the same spec, compared field by field
by the dataclasses' own equality (an Expression compares its text and its tree).  The sympy
conversion is checked against the string version by evaluating both (an independent oracle:
numpy on the parsed trees, not the converter's text).
"""

from __future__ import annotations

import dataclasses
import tomllib
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import symabs
from symabs.core.errors import SpecError
from symabs.spec.model import Spec
from symabs.spec.parse import load_spec, parse_spec

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").rglob("*.toml"))


def _same(a: Spec, b: Spec) -> bool:
    """Equal up to where the spec came from (source, text); a network by its arrays."""
    if (a.network is None) != (b.network is None):
        return False
    if a.network is not None:
        na, nb = a.network, b.network
        if not (
            na.n == nb.n
            and na.template.text == nb.template.text
            and np.array_equal(na.indptr, nb.indptr)
            and np.array_equal(na.indices, nb.indices)
        ):
            return False
        a, b = dataclasses.replace(a, agents={}), dataclasses.replace(b, agents={})
    strip = {"source": "", "text": "", "network": None}
    return dataclasses.replace(a, **strip) == dataclasses.replace(b, **strip)


def test_there_are_bundled_examples():
    assert len(EXAMPLES) >= 8


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: str(p.relative_to(ROOT)))
def test_round_trip_of_every_bundled_example(path):
    spec_dict = tomllib.loads(path.read_text(), parse_float=Decimal)
    from_file = load_spec(path)
    built = Spec.from_dict(spec_dict, base=path.parent)
    assert _same(built, from_file)
    again = parse_spec(built.to_toml(), base=path.parent)
    assert _same(again, from_file)
    assert again.to_toml() == built.to_toml()  # the writer is a fixed point
    assert built.text == built.to_toml()  # stores and remote builds keep this text
    assert _same(Spec.from_dict(built.to_dict(), base=path.parent), from_file)


def test_section_6_numbers_survive_exactly():
    s = Spec.from_dict(load_spec(ROOT / "examples/paper_section6.toml").to_dict())
    assert (s.design.dt, s.design.dmax, s.design.lambda_low) == (
        Fraction(3, 14),
        Fraction(9, 14),
        Fraction(2, 5),
    )


LINE = {
    "system": {"dimension": 1, "workspace": [[-4, 4]]},
    "agents": {
        1: {"neighbors": [2], "dynamics": "tanh(x2 - x1)"},
        2: {"neighbors": (1, 3), "dynamics": "tanh(x1 - x2) + tanh(x3 - x2)"},
        3: {"neighbors": [2], "dynamics": "tanh(x2 - x3)"},
    },
    "bounds": {"vmax": 0.1, "M": Fraction(5, 2)},
    "design": {"m": 1, "lambda_low": "1/5", "lambda_high": sp.Rational(9, 10)},
}


def test_python_values_are_read_exactly():
    s = Spec.from_dict(LINE)
    assert s.ids == ["1", "2", "3"]
    assert s.agents["2"].neighbors == ("1", "3")
    assert s.bounds.vmax == Fraction(1, 10)  # a float is its shortest decimal
    assert s.bounds.M == Fraction(5, 2)
    assert s.design.lambda_high == Fraction(9, 10)
    assert s.source == "<dict>"


def test_from_dict_does_not_change_its_input():
    before = repr(LINE)
    Spec.from_dict(LINE)
    assert repr(LINE) == before


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"bounds": {"vmax": float("nan")}}, "bounds.vmax"),
        ({"bounds": {"vmax": {1, 2}}}, "bounds.vmax"),
        ({"bounds": {"vmax": 1, "L9": 2}}, "bounds.L9"),
        ({"agents": {1: {"dynamics": "__import__('os')"}}}, "agents.1.dynamics"),
        ({"agents": {1: {"dynamics": sp.Float(0.1) * sp.Symbol("x1")}}}, "agents.1.dynamics"),
        ({"agents": {1: {"dynamics": sp.gamma(sp.Symbol("x1"))}}}, "agents.1.dynamics"),
        ({"agents": {(1, 2): {}}}, "agents.(1, 2)"),
    ],
)
def test_bad_python_input_names_the_field(patch, field):
    with pytest.raises(SpecError) as exc:
        Spec.from_dict({"agents": {1: {"dynamics": "0"}}, **patch})
    assert exc.value.field == field


def test_a_cyclic_or_deep_dict_is_refused():
    d: dict = {"agents": {1: {"dynamics": "0"}}}
    d["parameters"] = d
    with pytest.raises(SpecError, match="nested more than"):
        Spec.from_dict(d)


def test_not_a_dict():
    with pytest.raises(SpecError, match="expected a table"):
        Spec.from_dict(["agents"])


def _values(expr, pos):
    return expr.evaluate({k: np.asarray(v, dtype=float) for k, v in pos.items()})


def test_sympy_dynamics_agree_with_the_string():
    x1, x2, rho = sp.symbols("x1 x2 rho")
    sat = sp.Function("sat")
    X1, X2 = sp.IndexedBase("x1"), sp.IndexedBase("x2")
    by_sympy = Spec.from_dict(
        {
            "system": {"dimension": 2},
            "parameters": {"rho": 3},
            "agents": {
                1: {"neighbors": [2], "dynamics": sat(x2 - x1, rho)},
                2: {"neighbors": [1], "dynamics": sp.Matrix([sp.tanh(X1[0] - X2[0]) / 2, 0])},
            },
        }
    )
    by_text = parse_spec(
        "[system]\ndimension = 2\n[parameters]\nrho = 3\n[agents]\n1 = { neighbors = [2], "
        'dynamics = "sat(x2 - x1, rho)" }\n2 = { neighbors = [1], dynamics = '
        '"[tanh(x1[0] - x2[0]) / 2, 0]" }\n'
    )
    rng = np.random.default_rng(0)
    pos = {"1": rng.normal(size=(50, 2)) * 3, "2": rng.normal(size=(50, 2)) * 3}
    for aid in ("1", "2"):
        got = _values(by_sympy.agents[aid].dynamics, pos)
        want = _values(by_text.agents[aid].dynamics, pos)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12)


def test_sympy_components_and_constants():
    x1 = sp.IndexedBase("x1")
    s = Spec.from_dict(
        {
            "system": {"dimension": 2},
            "agents": {1: {"dynamics": [sp.sin(x1[0]) * sp.pi, sp.sqrt(2) - sp.E]}},
        }
    )
    out = _values(s.agents["1"].dynamics, {"1": [[0.5, 0.0]]})
    assert np.allclose(out, [[np.sin(0.5) * np.pi, np.sqrt(2) - np.e]])


def _hand_written_line(dim: int) -> Spec:
    ws = ", ".join(["[-4, 4]"] * dim)
    return parse_spec(
        f"[system]\ndimension = {dim}\nworkspace = [{ws}]\n[agents]\n"
        '1 = { neighbors = [2], dynamics = "tanh(x2 - x1)" }\n'
        '2 = { neighbors = [1, 3], dynamics = "tanh(x1 - x2) + tanh(x3 - x2)" }\n'
        '3 = { neighbors = [2, 4], dynamics = "tanh(x2 - x3) + tanh(x4 - x3)" }\n'
        '4 = { neighbors = [3], dynamics = "tanh(x3 - x4)" }\n'
        "[bounds]\nvmax = 0.5\n[design]\nm = 1\nlambda_low = 0.2\nlambda_high = 0.9\n"
    )


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("how", ["string", "sympy"])
def test_spec_from_graph_is_the_hand_written_line(dim, how):
    xi, xj = sp.symbols("x_i x_j")
    template = (
        "sum_j(tanh(x_j - x_i))" if how == "string" else sp.Function("sum_j")(sp.tanh(xj - xi))
    )
    s = symabs.spec_from_graph(
        nx.path_graph([1, 2, 3, 4]),
        dynamics=template,
        workspace=[[-4, 4]] * dim,
        bounds={"vmax": "1/2"},
        design={"m": 1, "lambda_low": "1/5", "lambda_high": "9/10"},
    )
    want = _hand_written_line(dim)
    assert [s.agents[i].neighbors for i in s.ids] == [want.agents[i].neighbors for i in want.ids]
    assert (s.system, s.bounds, s.design) == (want.system, want.bounds, want.design)
    rng = np.random.default_rng(dim)
    pos = {i: rng.normal(size=(20, dim)) for i in want.ids}
    for i in want.ids:
        assert np.allclose(
            _values(s.agents[i].dynamics, pos), _values(want.agents[i].dynamics, pos)
        )
    assert _same(parse_spec(s.to_toml()), s)


def test_directed_graph_neighbours_are_successors():
    G = nx.DiGraph([("a", "b"), ("b", "c")])
    G.add_node("c")
    s = symabs.spec_from_graph(G, dynamics={"a": "xb - xa", "b": "xc - xb", "c": "0"})
    assert [s.agents[i].neighbors for i in s.ids] == [("b",), ("c",), ()]


def test_graph_errors_name_the_field():
    G = nx.path_graph(3)
    with pytest.raises(SpecError) as exc:
        symabs.spec_from_graph(G, dynamics={0: "x1 - x0", 1: "0"})
    assert exc.value.field == "dynamics.2"
    with pytest.raises(SpecError) as exc:
        symabs.spec_from_graph(G, dynamics="x_k")
    assert exc.value.field == "dynamics"
    with pytest.raises(SpecError) as exc:
        symabs.spec_from_graph(nx.Graph([(1, "1")]), dynamics="0 * x_i")
    assert exc.value.field == "graph.nodes"
    with pytest.raises(SpecError) as exc:  # a node reading a non-neighbour
        symabs.spec_from_graph(G, dynamics={0: "x2 - x0", 1: "0", 2: "0"})
    assert exc.value.field == "agents.0.dynamics"


_RATIONAL = st.fractions(min_value=Fraction(1, 1000), max_value=1000, max_denominator=1000)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 6),
    p=st.floats(0, 1),
    seed=st.integers(0, 10**6),
    vmax=_RATIONAL,
    lam=st.tuples(_RATIONAL, _RATIONAL),
    dim=st.integers(1, 3),
)
def test_round_trip_of_random_graph_specs(n, p, seed, vmax, lam, dim):
    G = nx.gnp_random_graph(n, p, seed=seed, directed=True)
    lo, hi = sorted(x / 1001 for x in lam)
    s = symabs.spec_from_graph(
        G,
        dynamics="mean_j(sat(x_j - x_i, r)) + 0 * x_i",
        parameters={"r": vmax},
        workspace=[[-vmax, vmax]] * dim,
        bounds={"vmax": vmax},
        design={"m": 2, "lambda_low": lo, "lambda_high": hi, "zeta": "optimal"},
    )
    assert _same(parse_spec(s.to_toml()), s)
    assert _same(Spec.from_dict(s.to_dict()), s)
    assert s.design.lambda_low == lo and s.bounds.vmax == vmax


_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True),
    st.text(max_size=8),
    st.fractions(max_denominator=50),
    st.sampled_from(["1/2", "x2 - x1", "0", "tanh(x1)", "theorem"]),
)
_VALUE = st.recursive(
    _LEAF,
    lambda c: st.one_of(
        st.lists(c, max_size=3),
        st.dictionaries(
            st.sampled_from(["1", "2", "box", "center", "radius", "goal"]), c, max_size=3
        ),
    ),
    max_leaves=10,
)
_FIELDS = {
    "system": ["dimension", "workspace"],
    "bounds": ["M", "L1", "L2", "vmax"],
    "design": ["m", "lambda_low", "lambda_high", "cbar", "dt", "dmax", "zeta"],
    "scenario": ["initial", "horizon", "exogenous", "plan_agent", "plan_goal", "goal", "colors"],
    "tasks": ["1", "2", "min_distance", "obstacles"],
    "agents": ["1", "2"],
}
_SECTION = st.sampled_from(sorted(_FIELDS)).flatmap(
    lambda s: st.tuples(
        st.just(s), st.dictionaries(st.sampled_from(_FIELDS[s]), _VALUE, max_size=4)
    )
)


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
@settings(max_examples=300, deadline=None)
@given(st.lists(_SECTION, max_size=4))
def test_any_python_value_is_a_spec_or_a_spec_error(sections):
    d = {"agents": {"1": {"neighbors": ["2"], "dynamics": "x2 - x1"}, "2": {"dynamics": "0"}}}
    d.update(dict(sections))
    try:
        s = Spec.from_dict(d)
    except SpecError:
        return
    assert _same(parse_spec(s.to_toml()), s)  # what is accepted round-trips
