"""Every claim of ``proofs/`` goes through :meth:`symabs.core.status.Status.from_fuzzy`: a sympy
check that returns None or fails to simplify is *unknown*, not refuted (issue 23 item 4)."""

from __future__ import annotations

import re
from pathlib import Path

import sympy as sp

from proofs import Claim
from proofs._util import fuzzy_all, vanishes
from symabs.core.status import Status

PROOFS = Path(__file__).resolve().parent.parent / "proofs"


def test_vanishes_is_three_valued():
    x, y = sp.symbols("x y", positive=True)
    f = sp.Function("f")
    assert vanishes(sp.exp(x + y) - sp.exp(x) * sp.exp(y)) is True
    assert vanishes((x + 1) ** 2 - x**2 - 2 * x) is False  # = 1, proved nonzero
    assert vanishes(x * y - x) is False  # nonzero at x = 1/5, y = 3/7: a counterexample
    assert vanishes(f(x) - f(x).diff(x)) is None  # an arbitrary function: undecided
    r = sp.symbols("r", real=True)  # a point in (0, 1) is no counterexample off the positives
    assert vanishes(r**2 - r) is None


def test_an_undecided_check_is_unknown_not_refuted():
    f = sp.Function("f")
    x = sp.symbols("x", positive=True)
    assert Status.from_fuzzy(vanishes(f(x) - f(x).diff(x))) is Status.UNKNOWN
    assert fuzzy_all([True, None, True]) is None and fuzzy_all([None, False]) is False
    assert fuzzy_all([]) is True


def test_a_sampled_claim_is_at_most_passed():
    c = Claim("c", "l", "s", "random", Status.from_fuzzy(True, sampled=True))
    assert c.status is Status.PASSED
    c = Claim("c", "l", "s", "simulation", Status.PROVED)  # Claim caps sampling methods too
    assert c.status is Status.PASSED


def test_no_claim_maps_a_boolean_to_refuted_by_hand():
    pattern = re.compile(r'"(proved|passed)" if .* else "refuted"|"refuted" if .* else "proved"')
    for p in sorted(PROOFS.glob("*.py")):
        text = p.read_text()
        assert not pattern.search(text), p.name
        assert "sp.simplify(" not in text or p.name == "_util.py", p.name  # via vanishes
