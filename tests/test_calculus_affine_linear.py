"""The affine rule of the bound calculus (dynamics:bound1, dynamics:bound2) in linear time:
a sum recomputes the operator norm only of the agents both operands read.  The oracle below
is the former algorithm (every agent's operator norm recomputed at every addition, quadratic
in the degree), kept here verbatim as an independent second version."""

from __future__ import annotations

from fractions import Fraction as F

from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.rigorous import calculus
from symabs.rigorous.calculus import certify_bounds
from symabs.rigorous.upper_bounds import _Z, _min, _opnorm
from symabs.spec.expressions import parse_expression

AGENTS = ["1", "2", "3", "4", "5"]


class _QuadraticCalc(calculus._Calc):
    """The oracle: the affine rule and the sum rule before the linear-time change."""

    def affine(self, node, out, lin, only=None):
        if lin is None:
            return out
        self.use("affine")
        out.lin = lin
        for k in out.L:  # every agent, at every affine node
            A = lin.get(k)
            zero = A is None or all(x == 0 for r in A for x in r)
            out.L[k] = _Z if zero else _min(out.L[k], _opnorm(A))
        if out.B is None and any(x != 0 for A in lin.values() for r in A for x in r):
            out.why["B"] = f"{node.src} is affine and non-constant, hence unbounded"
        return out

    def r_add(self, node, sign=1):
        a, b = (self.walk(x) for x in node.args)
        self.use("sum")
        dim = max(a.dim, b.dim)
        for i in (a, b):
            if i.dim < dim:
                self.use("broadcast")
                i.B, i.dim = calculus._mul(i.B, calculus._sqrt(dim)), dim
        out = self.combine(dim, [a, b], calculus._add, calculus._add)
        if a.lin is None or b.lin is None:
            return out
        lin = dict(a.lin)
        for k, A in b.lin.items():
            lin[k] = calculus._addm(lin[k], A, sign) if k in lin else calculus._scale(A, sign)
        return self.affine(node, out, lin)

    def r_sub(self, node):
        return self.r_add(node, -1)


COEF = st.sampled_from(["2", "0.5", "3", "-1", "1/3", "0.25", "7"])


@st.composite
def affine_sums(draw, depth=4):
    """Random affine vector expressions (sums, differences, scalings, components) of x1..x5,
    sometimes under a nonlinear wrapper that ends the affine part."""
    if depth == 0:
        k = draw(st.sampled_from(AGENTS))
        return draw(
            st.sampled_from([f"x{k}", f"[x{k}[1], -x{k}[0]]", f"[x{k}[0], 0]", f"[1, x{k}[1]]"])
        )
    sub = lambda: draw(affine_sums(depth - 1))  # noqa: E731
    c = draw(COEF)
    return [
        lambda: f"({sub()} + {sub()})",
        lambda: f"({sub()} - {sub()})",
        lambda: f"{c}*{sub()}",
        lambda: f"{sub()}/{draw(st.sampled_from(['2', '5', '4']))}",
        lambda: f"-{sub()}",
        lambda: f"[({sub()})[0], ({sub()})[1]]",
        lambda: f"sat({sub()}, {draw(st.sampled_from(['1', '10']))})",
        lambda: sub(),
    ][draw(st.integers(0, 7))]()


def _same(a, b) -> None:
    assert (a.dim, a.B, a.partial, a.lin, a.why) == (b.dim, b.B, b.partial, b.lin, b.why)
    assert a.L == b.L and [type(v) for v in a.L.values()] == [type(v) for v in b.L.values()]


@settings(max_examples=200, deadline=None)
@given(affine_sums())
def test_linear_affine_rule_equals_the_quadratic_oracle(text):
    ex = parse_expression(text, 2, {}, set(AGENTS))
    new, old = calculus._Calc(2), _QuadraticCalc(2)
    _same(new.walk(ex.root), old.walk(ex.root))
    assert new.rules == old.rules


def _mean_of(d: int, sub: str = "x1") -> str:
    """``sum_j (x_j - x_1) / d`` as a balanced sum (the ``mean_j`` template's shape)."""
    terms = [f"(x{j} - {sub})" for j in range(2, d + 2)]
    while len(terms) > 1:
        pairs = [f"({a} + {b})" for a, b in zip(terms[::2], terms[1::2], strict=False)]
        terms = pairs + (terms[-1:] if len(terms) % 2 else [])
    return f"sat({terms[0]}/{d}, 10)"


def test_mean_of_many_neighbours_matches_the_oracle_and_the_paper_constants():
    # Section 6 averaged over N_i: L1 = sqrt(d)/d = 1/sqrt(d), L2 = 1 (dynamics:bound1/2)
    for d in (1, 2, 3, 7, 16, 33):
        ex = parse_expression(_mean_of(d), 2, {}, {str(k) for k in range(1, d + 2)})
        _same(calculus._Calc(2).walk(ex.root), _QuadraticCalc(2).walk(ex.root))
        b = certify_bounds(ex, "1", [str(k) for k in range(2, d + 2)])
        assert b.M == 10 and b.L2 == 1
        assert b.upper("L1") ** 2 * d >= 1 and b.proves("L1", F(1)) is True


def test_the_operator_norms_are_linear_in_the_degree(monkeypatch):
    calls = {"n": 0}
    real = calculus._opnorm

    def counting(A):
        calls["n"] += 1
        return real(A)

    monkeypatch.setattr(calculus, "_opnorm", counting)
    counts = {}
    for d in (16, 64):
        calls["n"] = 0
        ex = parse_expression(_mean_of(d), 2, {}, {str(k) for k in range(1, d + 2)})
        calculus._Calc(2).walk(ex.root)
        counts[d] = calls["n"]
    # the sums: one norm per addition (the shared x1); the division: one per agent
    assert counts[64] <= 3 * 64 and counts[64] <= 4.5 * counts[16], counts
