"""One home per fact and tests that can fail (issue 23 items 3 and 6): the version, the
constant labels, the hypotheses, and the test modules' own imports."""

from __future__ import annotations

import ast
import tomllib
from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st
from support import ROOT

import symabs
from symabs.core.exact import Surd
from symabs.spec.hypotheses import HYPOTHESES
from symabs.spec.model import CONSTANT_LABELS


def test_version_comes_from_the_project_metadata():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert symabs.__version__ == project["version"]
    assert project["version"] not in (ROOT / "symabs" / "__init__.py").read_text()  # one home


def test_the_constant_labels_are_the_papers():
    assert CONSTANT_LABELS == {
        "M": "dynamics:bound",
        "L1": "dynamics:bound1",
        "L2": "dynamics:bound2",
    }
    for path in (ROOT / "symabs").rglob("*.py"):
        if path.name != "model.py" or path.parent.name != "spec":
            assert '"L1": "dynamics:bound1"' not in path.read_text(), path


def test_each_hypothesis_refutes_its_boundary():
    """Each hypothesis holds just inside and fails on its boundary, exactly."""
    ok = {
        "vmax": Fraction(5),
        "M": Fraction(10),
        "lambda_low": Fraction(2, 5),
        "lambda_high": Fraction(9, 10),
        "cbar": Fraction(1, 2),
        "m": 2,
        "dt": Fraction(3, 14),
        "dmax": Fraction(9, 14),
    }
    edge = {
        "hyp.vmax_lt_M": {"vmax": Fraction(10)},
        "hyp.lambdas": {"lambda_high": Fraction(1)},
        "hyp.cbar": {"cbar": Fraction(1)},
        "hyp.m": {"m": 0},
        "hyp.dt": {"dt": Fraction(0)},
        "hyp.dmax": {"dmax": Fraction(0)},
    }
    assert {h.id for h in HYPOTHESES} == set(edge)
    for h in HYPOTHESES:
        assert h.decide(ok)[0] is True and h.violation(ok) is None
        bad = ok | edge[h.id]
        holds, margin = h.decide(bad)
        assert holds is False and margin <= 0, h.id
        err = h.violation(bad)
        assert err is not None and err.label == h.label and h.label in str(err)
        assert h.decide({k: v for k, v in ok.items() if k not in h.reads}) is None


@given(
    st.fractions(max_denominator=10**6),
    st.fractions(max_denominator=10**6),
    st.integers(0, 200),
)
def test_surd_floor_is_the_floor(a, b, n):
    x = Surd(a, b, n)
    f = x.floor()
    assert Surd.of(f, x.n) <= x < Surd.of(f + 1, x.n)


def test_no_test_imports_conftest():
    for path in sorted((ROOT / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.module != "conftest", path.name
            elif isinstance(node, ast.Import):
                assert all(a.name != "conftest" for a in node.names), path.name


def test_required_sections_name_the_missing_one(section6):
    """The typed accessors of optional sections raise the input error naming the section
    (the CLI's exit 2), never an AttributeError on None."""
    import dataclasses

    import pytest

    from symabs.core.errors import SpecError
    from symabs.theory.design import design

    assert section6.required_design is section6.design
    assert section6.required_bounds.vmax == Fraction(5)
    bare = dataclasses.replace(section6, design=None, scenario=None)
    with pytest.raises(SpecError, match=r"\[design\]"):
        bare.required_design  # noqa: B018
    with pytest.raises(SpecError, match=r"\[scenario\]"):
        bare.required_scenario  # noqa: B018
    D = design(section6)
    assert D.required_grid() is D.grid and D.grid.counts == (44, 44)
    no_ws = design(
        dataclasses.replace(section6, system=dataclasses.replace(section6.system, workspace=None))
    )
    with pytest.raises(SpecError, match="system.workspace"):
        no_ws.required_grid()
