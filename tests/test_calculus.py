"""The certified bound-and-Lipschitz calculus (dynamics:bound, dynamics:bound1,
dynamics:bound2) and the adversarial refutation of declared constants."""

from __future__ import annotations

from fractions import Fraction as F

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.core.exact import Surd, frac_of_mpf
from symabs.rigorous.calculus import CertifiedBounds, certify_bounds, search_violations
from symabs.rigorous.rational_intervals import Undefined, evaluate_interval
from symabs.spec.expressions import CONSTANT_ENCLOSURES, parse_expression
from symabs.spec.model import CONSTANT_LABELS as LABELS

PARAMS = {"rho": F(10)}
AGENTS = {"1", "2", "3", "4"}


def parse(text: str, dim: int = 2):
    return parse_expression(text, dim, PARAMS, AGENTS)


def cert(text: str, nbs=("2",), dim: int = 2) -> CertifiedBounds:
    return certify_bounds(parse(text, dim), "1", list(nbs))


# -- Task A: known values, exact -----------------------------------------------------
@pytest.mark.parametrize(
    "text,nbs,M,L1,L2",
    [
        ("sat(x2 - x1, rho)", ("2",), F(10), F(1), F(1)),  # Section 6
        ("3*sat(x2 - x1, rho)", ("2",), F(30), F(3), F(3)),
        ("sat((x2 + x4)/2 - x1, rho)", ("2", "4"), F(10), Surd(0, 1, 2) / 2, F(1)),
        ("0", ("2",), F(0), F(0), F(0)),
        ("1.01*sat(x2 - x1, 10)", ("2",), F(101, 10), F(101, 100), F(101, 100)),
        ("sat(x2 - x1, rho)/4 - sat(x3 - x1, 2)", ("2", "3"), F(9, 2), Surd(0, 1, 17) / 4, F(5, 4)),
        ("[x1[1], -x1[0]]*0 + tanh(x2 - x1)", ("2",), Surd(0, 1, 2), F(1), F(1)),
        ("sat(x2 - x1, 1)**3", ("2",), F(1), F(3), F(3)),
        ("5", (), Surd(0, 5, 2), F(0), F(0)),  # a scalar broadcast to R^2
    ],
)
def test_known_certified_values_are_exact(text, nbs, M, L1, L2):
    b = cert(text, nbs)
    assert (b.M, b.L1, b.L2) == (M, L1, L2), b
    assert b.reasons == {}
    assert all(type(v) in (F, Surd) for v in (b.M, b.L1, b.L2))


def test_section6_values_are_fractions():
    b = cert("sat(x2 - x1, rho)")
    assert (b.M, b.L1, b.L2) == (F(10), F(1), F(1))
    assert all(isinstance(v, F) for v in (b.M, b.L1, b.L2))
    assert "sat" in b.rules and "affine" in b.rules


def test_affine_rotation_has_exact_operator_norm():
    b = cert("sat([x1[1], -x1[0]] + x2, 3)")
    assert (b.L1, b.L2) == (F(1), F(1))  # A^T A = I: not the Frobenius sqrt(2)
    assert cert("sat([x1[0], 2*x1[1]], 3)").L2 == Surd(0, 1, 5)  # Frobenius


def test_huge_constant_gives_exact_lipschitz_and_unbounded_M():
    b = cert("(x2 - x1) * 1e300")
    assert b.M is None and "unbounded" in b.reasons["M"]
    assert b.L1 == F(10) ** 300 and b.L2 == F(10) ** 300


def test_square_is_unknown():
    b = cert("x1**2", nbs=(), dim=1)
    assert b.M is None and b.L2 is None
    assert "x1**2 is not globally Lipschitz" in b.reasons["L2"]
    assert b.L1 == 0  # f does not depend on any neighbour


def test_nan_dynamics_get_no_bound():
    b = cert("sat(x2 - x1, rho) + 0*sqrt(x1 - 1000)")
    assert (b.M, b.L1, b.L2) == (None, None, None)
    assert all("sqrt" in b.reasons[k] for k in LABELS)
    for text in ("x1/norm(x2)", "log(abs(x1) + 1)", "tan(x1)", "x1**-1", "x1**0.5", "x1/tan(pi/2)"):
        b = cert(text)
        assert (b.M, b.L1, b.L2) == (None, None, None), text


@pytest.mark.parametrize(
    "text,key,fragment",
    [
        ("exp(x1)", "M", "exp of an unbounded argument"),
        ("exp(x1)", "L2", "exp of an unbounded argument"),
        ("sat(x2 - x1, x1[0])", "M", "non-constant"),
        ("sat(x2 - x1, -1)", "L1", "not provably positive"),
        ("x1*tanh(x2[0])", "L1", "unbounded"),
    ],
)
def test_unknown_has_a_reason(text, key, fragment):
    b = cert(text)
    assert getattr(b, key) is None
    assert fragment in b.reasons[key]


def test_transcendental_rules_are_rational_upper_bounds():
    b = cert("atan(x2 - x1)")
    assert b.L1 == 1 and b.L2 == 1
    assert F(22214, 10000) < b.upper("M") < F(22215, 10000)  # sqrt(2) pi/2 = 2.22144...
    with mpmath.workdps(60):
        for name, c in (("pi", mpmath.pi), ("e", mpmath.e)):
            lo, hi = CONSTANT_ENCLOSURES[name]
            assert (
                mpmath.mpf(lo.numerator) / lo.denominator
                < c
                < mpmath.mpf(hi.numerator) / hi.denominator
            )
    e = cert("exp(sin(x2[0]))*sat(x2 - x1, 1)", nbs=("2",))
    assert F(2718281828, 10**9) < e.upper("M") < F(2718281829, 10**9)
    assert e.upper("L1") < F(5436563657, 10**9)  # e*1 + 1*e


def test_to_json_and_proves():
    b = cert("sat((x2 + x4)/2 - x1, rho)", nbs=("2", "4"))
    js = b.to_json()
    assert js["M"] == "10" and js["L2"] == "1" and js["L1_label"] == "dynamics:bound1"
    assert js["L1_decimal_upper"].startswith("0.7071067811865")
    assert b.proves("L1", F(7072, 10000)) and not b.proves("L1", F(7071, 10000))
    assert b.proves("M", 10) and not b.proves("M", "9.999")
    assert not cert("x1**2").proves("L2", 10**9)


def test_reading_a_non_neighbour_is_refused():
    with pytest.raises(ValueError, match="neither agent"):
        certify_bounds(parse("sat(x3 - x1, 1)"), "1", ["2"])
    with pytest.raises(ValueError, match="not a neighbour"):
        search_violations(parse("sat(x3 - x1, 1)"), "1", ["2"], 1, 1, 1)
    with pytest.raises(ValueError, match="dimension"):
        search_violations(parse("sat(x2 - x1, 1)"), "1", ["2"], 1, 1, 1, dimension=3)


# -- interval evaluation ---------------------------------------------------------------
def test_evaluate_interval_is_rigorous_and_exact_on_rationals():
    ex = parse("sat(x2 - x1, rho)")
    out = evaluate_interval(ex, {"1": [F(0), F(0)], "2": [F(30), F(40)]})
    assert [(float(v.a), float(v.b)) for v in out] == [(6.0, 6.0), (8.0, 8.0)]
    ex = parse("0.1*x1")  # the exact decimal 1/10, not the double
    (v, _) = evaluate_interval(ex, {"1": [F(3), F(0)]})
    lo, hi = frac_of_mpf(v.a), frac_of_mpf(v.b)
    assert lo <= F(3, 10) <= hi and hi - lo < F(1, 10**35)
    assert not lo <= 3 * F(0.1) <= hi  # the double 0.1 is not what is enclosed


def test_evaluate_interval_flags_undefined_values():
    ex = parse("sat(x2 - x1, rho) + 0*sqrt(x1 - 1000)")
    with pytest.raises(Undefined) as exc:
        evaluate_interval(ex, {"1": [F(0), F(0)], "2": [F(1), F(1)]})
    assert exc.value.certain and "sqrt" in str(exc.value)
    with pytest.raises(Undefined):
        evaluate_interval(parse("x1/norm(x2)"), {"1": [1, 1], "2": [0, 0]})
    with pytest.raises(Undefined):
        evaluate_interval(parse("x1**-1"), {"1": [0, 1]})


# -- Task B: refutation ------------------------------------------------------------------
def _by_bound(found):
    return {c["bound"]: c for c in found}


def test_search_refutes_all_three_for_three_sat():
    b = cert("3*sat(x2 - x1, rho)")
    assert (b.M, b.L1, b.L2) == (30, 3, 3)
    found = _by_bound(
        search_violations(parse("3*sat(x2 - x1, rho)"), "1", ["2"], 10, 1, 1, budget_s=1.5)
    )
    assert set(found) == {"M", "L1", "L2"}
    for name, c in found.items():
        assert c["label"] == LABELS[name] and c["exceeds"] is True
        assert F(c["lower_bound"]) > 1 if name != "M" else F(c["lower_bound"]) > 10
        _reconfirm(parse("3*sat(x2 - x1, rho)"), c)


def _mig2(v) -> F:
    lo, hi = frac_of_mpf(v.a), frac_of_mpf(v.b)
    return F(0) if lo <= 0 <= hi else min(abs(lo), abs(hi)) ** 2


def _reconfirm(ex, c):
    """The reported decimal points reproduce the violation in interval arithmetic."""
    x = {k: [F(s) for s in v] for k, v in c["points"]["x"].items()}
    fx = evaluate_interval(ex, x)
    if c["bound"] == "M":
        assert sum(_mig2(v) for v in fx) > F(c["declared"]) ** 2
        return
    y = {k: [F(s) for s in v] for k, v in c["points"]["y"].items()}
    fy = evaluate_interval(ex, y)
    num2 = sum(_mig2(q - p) for p, q in zip(fx, fy, strict=True))
    den2 = sum((q - p) ** 2 for k in x for p, q in zip(x[k], y[k], strict=True))
    assert num2 > F(c["declared"]) ** 2 * den2


def test_search_confirms_one_point_zero_one():
    assert cert("1.01*sat(x2 - x1, 10)").M == F(101, 10)
    found = _by_bound(
        search_violations(parse("1.01*sat(x2 - x1, 10)"), "1", ["2"], 10, None, None, budget_s=1.0)
    )
    assert set(found) == {"M"}
    assert found["M"]["kind"] == "value"
    assert F(10) < F(found["M"]["lower_bound"]) <= F(101, 10)


def test_search_reports_nan_dynamics_as_violations():
    ex = parse("sat(x2 - x1, rho) + 0*sqrt(x1 - 1000)")
    found = search_violations(ex, "1", ["2"], 10, 1, 1, budget_s=0.6)
    assert found and all(c["kind"] == "undefined" for c in found)
    assert "sqrt" in found[0]["reason"]


class FakeClock:
    """A deterministic clock: each reading advances it by ``step`` fake seconds."""

    def __init__(self, step: float) -> None:
        self.step, self.now, self.reads = step, 0.0, 0

    def __call__(self) -> float:
        self.now += self.step
        self.reads += 1
        return self.now


@pytest.mark.parametrize(
    "text,nbs,decl",
    [
        ("sat(x2 - x1, rho)", ["2"], (10, 1, 1)),
        ("sat((x2 + x4)/2 - x1, rho)", ["2", "4"], (10, Surd(0, 1, 2) / 2, 1)),
        ("0", ["2"], (0, 0, 0)),
    ],
)
def test_search_does_not_refute_true_bounds_and_respects_budget(text, nbs, decl):
    # the budget read from an injected clock (docs/spec.md "Time budget"): no measured time
    clock = FakeClock(step=0.002)
    found = search_violations(parse(text), "1", nbs, *decl, budget_s=0.6, clock=clock)
    assert found == [], (text, found)
    # the restarts run until half of each bound's share (no candidate beats a true bound) ...
    assert clock.now >= 0.5 * 0.75 * 0.6
    # ... and the search stops once the budget is spent: a few readings past it at most
    assert clock.now <= 0.6 + 40 * clock.step, clock.now


def test_search_stops_at_once_when_the_clock_jumps_past_the_budget():
    clock = FakeClock(step=100.0)  # every reading: the budget is long spent
    ex = parse("3*sat(x2 - x1, rho)")
    found = search_violations(ex, "1", ["2"], 10, 1, 1, budget_s=1.0, clock=clock)
    assert clock.reads <= 3 * 8, clock.reads  # per bound: deadlines and one ascent check each
    assert all(c["exceeds"] for c in found)  # whatever was confirmed is a true violation


def test_search_finds_near_misses_only_when_certified():
    # sat's float value may exceed 10 by rounding; the exact check must not report it.
    ex = parse("sat(x2 - x1, 10)")
    assert search_violations(ex, "1", ["2"], 10, None, None, budget_s=0.4) == []
    found = search_violations(ex, "1", ["2"], F(99999, 10000), None, None, budget_s=0.4)
    assert found and found[0]["bound"] == "M"


def test_search_huge_lipschitz_constant():
    ex = parse("(x2 - x1) * 1e300")
    found = _by_bound(
        search_violations(ex, "1", ["2"], 10**300, F(10) ** 300, F(9) * F(10) ** 299, budget_s=1.0)
    )
    assert "M" in found and "L2" in found and "L1" not in found


# -- property: certified bounds are never below sampled ratios --------------------------
CONST = st.sampled_from(["2", "0.5", "3", "1.5", "pi", "0.25", "e"])


@st.composite
def vec_exprs(draw, depth=3):
    leaves = [
        "(x2 - x1)",
        "(x3 - x1)",
        "x2",
        "[x1[1], -x1[0]]",
        "[x2[0] - x1[0], x3[1]]",
        "[1, -2]",
        "x1",
    ]
    if depth == 0:
        return draw(st.sampled_from(leaves))
    v = lambda: draw(vec_exprs(depth - 1))
    c = draw(CONST)
    kind = draw(st.integers(0, 11))
    return [
        lambda: f"sat({v()}, {c})",
        lambda: f"tanh({v()})",
        lambda: f"sin({v()}) + cos({v()})",
        lambda: f"atan({v()})",
        lambda: f"{c}*{v()}",
        lambda: f"({v()} - {v()})/{c}",
        lambda: f"({draw(scal_exprs(depth - 1))})*sat({v()}, {c})",
        lambda: f"sat({v()}, {c})**2",
        lambda: f"exp(sin({v()}))",
        lambda: f"abs(-{v()})",
        lambda: f"[{draw(scal_exprs(depth - 1))}, {draw(scal_exprs(depth - 1))}]",
        lambda: draw(st.sampled_from(leaves)),
    ][kind]()


@st.composite
def scal_exprs(draw, depth=2):
    if depth <= 0:
        return draw(st.sampled_from(["x1[0]", "x2[1] - x1[1]", "1"]))
    v = lambda: draw(vec_exprs(depth - 1))
    kind = draw(st.integers(0, 5))
    return [
        lambda: f"norm(sat({v()}, 2))",
        lambda: f"tanh(({v()})[0])",
        lambda: f"dot(sat({v()}, 1), tanh({v()}))",
        lambda: f"min({draw(scal_exprs(depth - 1))}, {draw(scal_exprs(depth - 1))})",
        lambda: f"max(sin(({v()})[1]), 0.5)",
        lambda: f"atan({draw(scal_exprs(depth - 1))})",
    ][kind]()


def _sampled_sup(ex, rng, S=300):
    blocks = ["1", "2", "3"]
    Z = rng.standard_normal((S, 6)) * 10.0 ** rng.uniform(-1, 2, (S, 1))
    f = lambda Z: ex.evaluate({k: Z[:, 2 * j : 2 * j + 2] for j, k in enumerate(blocks)})
    f0 = f(Z)
    out = {"M": np.linalg.norm(f0, axis=1).max()}
    for name, cols in (("L2", slice(0, 2)), ("L1", slice(2, 6))):
        D = rng.standard_normal((S, cols.stop - cols.start)) * 10.0 ** rng.uniform(-3, 1, (S, 1))
        Z2 = Z.copy()
        Z2[:, cols] += D
        den = np.linalg.norm(Z2[:, cols] - Z[:, cols], axis=1)
        out[name] = (np.linalg.norm(f(Z2) - f0, axis=1) / den).max()
    return out


@settings(max_examples=40)
@given(vec_exprs(), st.integers(0, 2**32 - 1))
def test_certified_bounds_dominate_sampled_ratios(text, seed):
    ex = parse_expression(text, 2, {}, {"1", "2", "3"})
    b = certify_bounds(ex, "1", ["2", "3"])
    with np.errstate(all="ignore"):
        sup = _sampled_sup(ex, np.random.default_rng(seed))
    for name in ("M", "L1", "L2"):
        up = b.upper(name)
        if up is None:
            assert name in b.reasons
            continue
        assert sup[name] <= float(up) * (1 + 1e-7) + 1e-9, (text, name, sup[name], up)


@settings(max_examples=15)
@given(vec_exprs(depth=2))
def test_search_never_refutes_certified_bounds(text):
    ex = parse_expression(text, 2, {}, {"1", "2", "3"})
    b = certify_bounds(ex, "1", ["2", "3"])
    found = search_violations(ex, "1", ["2", "3"], b.M, b.L1, b.L2, budget_s=0.15)
    assert found == [], (text, b, found)
