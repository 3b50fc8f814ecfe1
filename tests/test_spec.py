"""Spec validation: a table of inputs that must load and a table that must fail, with the
field and the offending value named; the CLI exits 2 and writes nothing."""

from __future__ import annotations

from fractions import Fraction

import pytest

from symabs.core.errors import ExpressionError, HypothesisViolation, SpecError
from symabs.spec.parse import parse_spec

BASE = """
[system]
dimension = 2
workspace = [[-10, 10], [-10, 10]]
[parameters]
rho = 10
[agents]
1 = { neighbors = [2], dynamics = "sat(x2 - x1, rho)" }
2 = { neighbors = [], dynamics = "0" }
[bounds]
M = 10
L1 = 1
L2 = 1
vmax = 5
[design]
m = 1
lambda_low = 0.4
lambda_high = "9/10"
cbar = "1/2"
"""

GOOD = [
    ("decimal read exactly", BASE, lambda s: s.design.lambda_low == Fraction(2, 5)),
    (
        "graph only",
        "[agents]\n1 = { neighbors = [2] }\n2 = { neighbors = [] }",
        lambda s: s.design is None and s.agents["1"].dynamics is None,
    ),
    (
        "string ids",
        "[agents]\na = { neighbors = ['b'] }\nb = { neighbors = [] }",
        lambda s: s.agents["a"].neighbors == ("b",),
    ),
    (
        "components and vectors",
        BASE.replace('"sat(x2 - x1, rho)"', '"[x2[0] - x1[0], 0]"'),
        lambda s: s.agents["1"].dynamics.translation_invariant,
    ),
    (
        "p/q strings",
        BASE.replace("vmax = 5", 'vmax = "9/2"'),
        lambda s: s.bounds.vmax == Fraction(9, 2),
    ),
]

BAD = [
    (
        "unknown neighbour",
        BASE.replace("neighbors = [2]", "neighbors = [7]"),
        "agents.1.neighbors",
        "7",
    ),
    (
        "self-loop",
        BASE.replace("neighbors = [2]", "neighbors = [1]"),
        "agents.1.neighbors",
        "self-loop",
    ),
    (
        "duplicate id",
        BASE.replace(
            '2 = { neighbors = [], dynamics = "0" }',
            "2 = { neighbors = [] }\n2 = { neighbors = [] }",
        ),
        "spec",
        "TOML",
    ),
    (
        "duplicate neighbour",
        BASE.replace("neighbors = [2]", "neighbors = [2, 2]"),
        "agents.1.neighbors",
        "duplicate",
    ),
    ("non-number", BASE.replace("M = 10", 'M = "ten"'), "bounds.M", "ten"),
    ("zero bound", BASE.replace("L1 = 1", "L1 = 0"), "bounds.L1", "positive"),
    (
        "dimension mismatch workspace",
        BASE.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-10, 10]]"),
        "system.workspace",
        "dimension",
    ),
    (
        "dimension mismatch dynamics",
        BASE.replace('"sat(x2 - x1, rho)"', '"norm(x2 - x1)"'),
        "agents.1.dynamics",
        "dimension mismatch",
    ),
    (
        "unknown name",
        BASE.replace('"sat(x2 - x1, rho)"', '"sat(x2 - x1, sigma)"'),
        "agents.1.dynamics",
        "sigma",
    ),
    (
        "code injection",
        BASE.replace(
            '"sat(x2 - x1, rho)"', "\"__import__('os').system('touch /tmp/symabs_pwned')\""
        ),
        "agents.1.dynamics",
        "not allowed",
    ),
    (
        "non-neighbour read",
        BASE.replace(
            '2 = { neighbors = [], dynamics = "0" }', '2 = { neighbors = [], dynamics = "x1 - x2" }'
        ),
        "agents.2.dynamics",
        "not a neighbour",
    ),
    ("bad m", BASE.replace("m = 1", "m = 0"), "design.m", "0"),
    ("bad zeta", BASE + 'zeta = "whatever"\n', "design.zeta", "whatever"),
    ("unknown section", BASE + "[extra]\nx = 1\n", "extra", "unknown section"),
    (
        "initial state outside the workspace",
        BASE + "[scenario]\ninitial = { 1 = [11, 0], 2 = [0, 0] }\n",
        "scenario.initial.1",
        "outside",
    ),
    ("lambda missing", BASE.replace('lambda_high = "9/10"', ""), "design.lambda_high", "missing"),
]


@pytest.mark.parametrize("name,text,check", GOOD, ids=[g[0] for g in GOOD])
def test_good_specs_load(name, text, check):
    assert check(parse_spec(text))


@pytest.mark.parametrize("name,text,field,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_specs_name_field_and_value(name, text, field, fragment):
    with pytest.raises(SpecError) as exc:
        parse_spec(text)
    msg = str(exc.value)
    assert msg.startswith(field), msg
    assert fragment in msg, msg


def test_injection_never_runs(tmp_path):
    marker = tmp_path / "pwned"
    text = BASE.replace('"sat(x2 - x1, rho)"', f"\"__import__('os').system('touch {marker}')\"")
    with pytest.raises(SpecError):
        parse_spec(text)
    assert not marker.exists()


@pytest.mark.parametrize(
    "expr",
    [
        "x1.__class__",
        "lambda: 1",
        "[i for i in x1]",
        "open('f')",
        "sat(v=x1, r=1)",
        "x1 if 1 else x2",
        "eval('1')",
    ],
)
def test_restricted_parser_rejects(expr):
    from symabs.spec.expressions import parse_expression

    with pytest.raises(ExpressionError):
        parse_expression(expr, 2, {}, {"1", "2"})


def test_hypothesis_violation_names_label():
    s = parse_spec(BASE.replace('lambda_high = "9/10"', "lambda_high = 1"))
    with pytest.raises(HypothesisViolation) as exc:
        s.check_hypotheses()
    assert "zeta:and:lambdas" in str(exc.value) and "lambda_high=1" in str(exc.value)
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize("name,text,field,fragment", BAD[:4], ids=[b[0] for b in BAD[:4]])
def test_cli_exits_2_and_writes_nothing(tmp_path, name, text, field, fragment):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    from support import run_main

    r = run_main("run", str(spec), "--out", str(out))
    assert r.returncode == 2
    assert field in r.stderr
    assert not out.exists()
