"""The one RK4 integrator and the proved integration margin of the reference trajectories
(Definition 3.4, reference:trajectories; reference:IVP1, reference:IVP2).

Every margin ``eps`` is checked against exact solutions: closed forms evaluated in
mpmath (linear dynamics, radial saturation), and a piecewise mpmath Taylor
integration with located switching times for the saturated chain of Section 6.
"""

from __future__ import annotations

import math
from fractions import Fraction
from types import SimpleNamespace

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.model.cells import Grid
from symabs.model.trajectories import ReferenceSystem
from symabs.rigorous.enclosures import enclose_along, enclose_expression
from symabs.rigorous.integrate import (
    expression_field,
    lipschitz_bound,
    reference_field,
    reference_margin,
    rk4,
    validated_error,
    validated_rk4,
)
from symabs.rigorous.interval_arithmetic import enclose_fraction, iadd, idiv, imul, isub
from symabs.rigorous.lattice import fraction_points, lattice_error
from symabs.spec.expressions import parse_expression
from symabs.spec.parse import parse_spec

DT = Fraction(3, 14)
R = 10


def two_agents(f1: str, f2: str = "0", m: int = 1) -> ReferenceSystem:
    spec = parse_spec(
        f"""
[system]
dimension = 2
[parameters]
rho = {R}
[agents]
1 = {{ neighbors = [2], dynamics = "{f1}" }}
2 = {{ neighbors = [], dynamics = "{f2}" }}
"""
    )
    return ReferenceSystem.build(spec, "1", m)


# --------------------------------------------------------------------------- exact solutions
def radial_exact(x2, x1, t, r=R):
    """x1(t) for x1' = sat(x2 - x1, r), x2 fixed: |x2 - x1| falls at speed r until it is r,
    then decays like e^-t (in mpmath, 40 digits)."""
    with mp.workdps(40):
        v = [mp.mpf(a) - mp.mpf(b) for a, b in zip(x2, x1, strict=True)]
        s0 = mp.sqrt(sum(c * c for c in v))
        t = mp.mpf(t.numerator) / t.denominator if isinstance(t, Fraction) else mp.mpf(t)
        if s0 == 0:
            return [mp.mpf(b) for b in x1]
        ts = max((s0 - r) / r, 0)
        s = s0 - r * t if t <= ts else min(s0, r) * mp.exp(-(t - ts))
        return [mp.mpf(a) - c / s0 * s for a, c in zip(x2, v, strict=True)]


def mp_err(X, exact):
    """max over agents of the Euclidean distance, in mpmath."""
    with mp.workdps(40):
        return max(
            mp.sqrt(sum((mp.mpf(float(x)) - e) ** 2 for x, e in zip(row, ex, strict=True)))
            for row, ex in zip(X, exact, strict=True)
        )


def chain_exact(x2, x3, x4, T, r=R, samples=160):
    """(x4, x3, x2)(T) for x3' = sat(x2 - x3, r), x4' = sat(x3 - x4, r), x2 fixed: x3 in
    closed form, x4 by mpmath's Taylor integrator on pieces where both saturations keep
    their branch, the switching times located by bisection."""
    with mp.workdps(30):
        x2m = [mp.mpf(a) for a in x2]
        v0 = [a - mp.mpf(b) for a, b in zip(x2m, x3, strict=True)]
        s0 = mp.sqrt(sum(c * c for c in v0))
        ts = (s0 - r) / r if s0 > r else mp.mpf(0)

        def x3t(t):
            s = s0 - r * t if t <= ts else min(s0, r) * mp.exp(-(t - ts))
            return [a - c / s0 * s for a, c in zip(x2m, v0, strict=True)]

        def rhs(outside):
            def F(t, y):
                d = [a - b for a, b in zip(x3t(t), y, strict=True)]
                nd = mp.sqrt(sum(c * c for c in d))
                return [r * c / nd for c in d] if outside else d

            return F

        def gap(t, y):
            return sum((a - b) ** 2 for a, b in zip(x3t(t), y, strict=True)) - r * r

        T = mp.mpf(T.numerator) / T.denominator
        cuts = sorted({mp.mpf(0), T, *([ts] if 0 < ts < T else [])})
        y, t0 = [mp.mpf(b) for b in x4], cuts[0]
        outside = gap(t0, y) > 0
        for t1 in cuts[1:]:
            while t0 < t1:
                sol = mp.odefun(rhs(outside), t0, y)
                grid = [t0 + (t1 - t0) * k / samples for k in range(1, samples + 1)]
                wrong = [t for t in grid if (gap(t, sol(t)) > 0) != outside]
                if not wrong:
                    y, t0 = sol(t1), t1
                    continue
                hi = wrong[0]
                lo = max(t0, hi - (t1 - t0) / samples)
                for _ in range(100):  # bisection for the switching time
                    mid = (lo + hi) / 2
                    if (gap(mid, sol(mid)) > 0) == outside:
                        lo = mid
                    else:
                        hi = mid
                y, t0, outside = sol(hi), hi, not outside
        return [y, x3t(T), x2m]


# --------------------------------------------------------------------------- RK4
def legacy_integrate(rhs, X0, dt, steps):
    """The loop of ``ReferenceSystem.integrate`` before :func:`rk4` replaced it (verbatim)."""
    X = np.array(X0, dtype=float)
    h = float(dt) / steps
    traj = [X.copy()]
    for _ in range(steps):
        k1 = rhs(X)
        k2 = rhs(X + 0.5 * h * k1)
        k3 = rhs(X + 0.5 * h * k2)
        k4 = rhs(X + h * k3)
        traj.append(X + h * (5 * k1 + 4 * k2 + 4 * k3 - k4) / 24)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        traj.append(X.copy())
    return X, np.stack(traj)


@pytest.mark.parametrize("agent", ["1", "3", "4"])
def test_rk4_reproduces_the_legacy_integrator_bit_for_bit(section6, agent):
    ref = ReferenceSystem.build(section6, agent, 2)
    rng = np.random.default_rng(1)
    X0 = rng.uniform(-10, 10, size=(50, len(ref.order), 2))
    X_old, traj_old = legacy_integrate(ref.rhs, X0, DT, 37)
    X_new, traj_new = rk4(lambda t, X: ref.rhs(X), X0, DT, 37, dense=True)
    assert np.array_equal(X_old, X_new) and np.array_equal(traj_old, traj_new)
    assert np.array_equal(X_old, rk4(lambda t, X: ref.rhs(X), X0, DT, 37))


def test_rk4_is_exact_on_cubics_and_passes_time():
    X, traj = rk4(lambda t, x: np.full_like(x, 3 * t * t), np.zeros(3), 2.0, 3, t0=1.0, dense=True)
    assert np.allclose(X, 3**3 - 1) and traj.shape == (7, 3)  # x = t^3 - 1 from t = 1
    with pytest.raises(ValueError):
        rk4(lambda t, x: x, np.zeros(1), 1.0, 0)


def test_plain_validation_is_plain_rk4_bit_for_bit(section6):
    ref = ReferenceSystem.build(section6, "4", 2)
    X0 = np.random.default_rng(2).uniform(-10, 10, size=(40, 3, 2))
    plain = validated_rk4(reference_field(ref), X0, DT, 24, 2, max_depth=0)
    assert np.array_equal(plain.X, rk4(lambda t, X: ref.rhs(X), X0, DT, 24))
    adaptive = validated_rk4(reference_field(ref), X0, DT, 24, 2)
    same = adaptive.steps == 24  # never refined: the very same RK4 steps
    assert same.any() and np.array_equal(adaptive.X[same], plain.X[same])


# --------------------------------------------------------------------------- exact solutions
@settings(max_examples=20)
@given(
    st.lists(st.integers(-12, 12), min_size=4, max_size=4),
    st.lists(st.floats(-10, 10), min_size=4, max_size=4),
    st.sampled_from([4, 9, 16]),
)
def test_linear_dynamics_margin_bounds_the_exact_error(A4, x, steps):
    """f_1 = A (x2 - x1) with x2 fixed: x1(t) = x2 - expm(-A t) (x2 - x1(0))."""
    a, b, c, d = (k / 4 for k in A4)
    ref = two_agents(
        f"[{a}*(x2[0]-x1[0]) + {b}*(x2[1]-x1[1]), {c}*(x2[0]-x1[0]) + {d}*(x2[1]-x1[1])]"
    )
    LF = 2 * math.nextafter(math.sqrt(a * a + b * b + c * c + d * d), math.inf)  # 2 |A|_F
    X0 = np.array([[[x[0], x[1]], [x[2], x[3]]]])
    field = reference_field(ref)
    with mp.workdps(40):
        E = mp.expm(-mp.matrix([[a, b], [c, d]]) * (mp.mpf(3) / 14))
        v = mp.matrix([x[2] - x[0], x[3] - x[1]])
        w = E * v
        exact = [[mp.mpf(x[2]) - w[0], mp.mpf(x[3]) - w[1]], [mp.mpf(x[2]), mp.mpf(x[3])]]
    eps = validated_error(field, X0, DT, steps, LF)
    X = rk4(lambda t, X: ref.rhs(X), X0, DT, steps)
    assert mp_err(X[0], exact) <= eps[0] < math.inf
    r = validated_rk4(field, X0, DT, steps, LF, tol=5e-7)
    assert mp_err(r.X[0], exact) <= r.eps[0] <= 1.01 * math.exp(LF * 3 / 14) * 5e-7


def radial_configurations(rng, k):
    """Initial pairs (x1, x2) with |x2 - x1| spread over [0, 28], many near the kink
    (|v| = 10 is reached within dt when |v0| is in [10, 12.15])."""
    s = np.concatenate([rng.uniform(0, 28, k), rng.uniform(9.9, 12.3, k), [10.0, 12.142857]])
    th = rng.uniform(0, 2 * np.pi, len(s))
    x2 = rng.uniform(-10, 10, (len(s), 2))
    x1 = x2 - s[:, None] * np.stack([np.cos(th), np.sin(th)], -1)
    return np.stack([x1, x2], 1)


def test_saturation_margin_bounds_the_exact_error_and_reaches_1e_minus_6():
    ref = two_agents("sat(x2 - x1, rho)")
    X0 = radial_configurations(np.random.default_rng(3), 60)
    X, eps = reference_margin(ref, X0, DT, 16, L_F=2)
    assert np.all(eps <= 1e-6)
    for c in range(len(X0)):
        assert mp_err(X[c, :1], [radial_exact(X0[c, 1], X0[c, 0], DT)]) <= eps[c]
    # the engine's present uniform 536-step RK4 is certified too, and is less accurate
    eps536 = validated_error(reference_field(ref), X0, DT, 536, 2)
    X536 = rk4(lambda t, X: ref.rhs(X), X0, DT, 536)
    for c in range(0, len(X0), 7):
        assert mp_err(X536[c, :1], [radial_exact(X0[c, 1], X0[c, 0], DT)]) <= eps536[c]


def test_ill_conditioned_saturation_is_bounded_soundly():
    """Same mathematics as sat(x2 - x1, rho), written with cancellation: the float field is
    wrong by ~0.1 per evaluation and the margin must cover the true error."""
    ref = two_agents("sat((x2 + [1e15, 1e15]) - (x1 + [1e15, 1e15]), rho)")
    X0 = radial_configurations(np.random.default_rng(4), 40)
    X, eps = reference_margin(ref, X0, DT, 16, L_F=2)
    errs = [mp_err(X[c, :1], [radial_exact(X0[c, 1], X0[c, 0], DT)]) for c in range(len(X0))]
    assert all(e <= b for e, b in zip(errs, eps, strict=True))
    assert max(errs) > 1e-3 and np.all(np.isfinite(eps))


@settings(max_examples=6)
@given(st.integers(0, 2**32 - 1))
def test_saturated_chain_margin_bounds_the_exact_error(seed):
    """Section 6, agent 4 (x4 <- x3 <- x2): exact solution by piecewise Taylor series."""
    from symabs.spec.parse import load_spec

    ref = ReferenceSystem.build(load_spec("examples/paper_section6.toml"), "4", 2)
    rng = np.random.default_rng(seed)
    x2 = rng.uniform(-10, 10, 2)
    x3 = x2 + rng.uniform(8, 13) * np.array([1.0, 0.3]) / math.hypot(1, 0.3)
    x4 = x3 + rng.uniform(7, 14) * np.array([math.cos(seed), math.sin(seed)])
    X0 = np.array([[x4, x3, x2]])
    X, eps = reference_margin(ref, X0, DT, 16)
    assert eps[0] <= 1e-6
    assert mp_err(X[0], chain_exact(x2, x3, x4, DT)) <= eps[0]


def test_case_ii_frozen_agent(section6):
    """Agent 4 with m = 1: N_4^2 is not empty, so agent 3 is frozen at its reference point
    (reference:IVP2:constant:terms) and x4 moves radially towards it."""
    ref = ReferenceSystem.build(section6, "4", 1)
    assert ref.order == ("4", "3") and not ref.moving[1]
    X0 = radial_configurations(np.random.default_rng(5), 20)
    F = reference_field(ref)
    assert np.all(F.f(X0)[:, 1] == 0)
    X, eps = reference_margin(ref, X0, DT, 16)
    assert np.array_equal(X[:, 1], X0[:, 1]) and np.all(eps <= 1e-6)
    for c in range(len(X0)):
        assert mp_err(X[c, :1], [radial_exact(X0[c, 1], X0[c, 0], DT)]) <= eps[c]


# --------------------------------------------------------------------------- Section 6
@pytest.mark.parametrize("agent", ["1", "4"])
def test_section6_margins_from_grid_centres(section6, agent):
    ref = ReferenceSystem.build(section6, agent, 2)
    grid = Grid.from_dmax(section6.system.workspace, Fraction(9, 14))
    rng = np.random.default_rng(6)
    idx = rng.integers(0, 44, size=(400, len(ref.order), 2))
    idx[:100, 1] = np.clip(idx[:100, 0] + rng.integers(-27, 28, size=(100, 2)), 0, 43)
    X0 = grid.centers(idx)
    off = [a + h / 2 for a, h in zip(grid.lo, grid.h, strict=True)]
    x0_err = lattice_error(X0, off, grid.h, idx)
    X, eps = reference_margin(ref, X0, section6.design.dt, 16, x0_err=x0_err)
    assert np.all(eps <= 1e-6)
    # consistent with the engine's 536-step RK4 and its own proved margin
    X536 = rk4(lambda t, X: ref.rhs(X), X0, section6.design.dt, 536)
    e536 = validated_error(reference_field(ref), X0, section6.design.dt, 536, lipschitz_bound(ref))
    gap = np.max(np.linalg.norm(X - X536, axis=-1), axis=-1)
    assert np.all(gap <= eps + e536)


# --------------------------------------------------------------------------- no bound
@pytest.mark.parametrize("f1", ["0*sqrt(x1 - 1000)", "(x2 - x1)*1e300", "x1/(norm(x2) - norm(x2))"])
def test_nan_or_overflow_gives_an_infinite_margin(f1):
    ref = two_agents(f1)
    X0 = np.random.default_rng(7).uniform(-10, 10, size=(5, 2, 2))
    with np.errstate(all="ignore"):
        _, eps = reference_margin(ref, X0, DT, 16, L_F=1)
        eps0 = validated_error(reference_field(ref), X0, DT, 16, 1)
    assert np.all(np.isinf(eps)) and np.all(np.isinf(eps0))


def test_nan_initial_state_gives_an_infinite_margin():
    ref = two_agents("sat(x2 - x1, rho)")
    X0 = np.zeros((2, 2, 2))
    X0[1, 0, 0] = np.nan
    _, eps = reference_margin(ref, X0, DT, 4, L_F=2)
    assert eps[0] < 1e-12 and np.isinf(eps[1])


@pytest.mark.parametrize("kernel", ["numpy", "default"])
def test_no_configurations_give_empty_results(monkeypatch, kernel):
    """An empty batch (C = 0) is answered with empty arrays on both paths (it used to
    fail reshaping the empty state)."""
    if kernel == "numpy":
        monkeypatch.setenv("SYMABS_KERNEL", "numpy")
    ref = two_agents("sat(x2 - x1, rho)")
    X, eps = reference_margin(ref, np.zeros((0, 2, 2)), DT, 4, L_F=2)
    assert X.shape == (0, 2, 2) and eps.shape == (0,)


# --------------------------------------------------------------------------- initial points
def test_initial_point_errors_are_bounds():
    grid = Grid.from_dmax(((Fraction(-10), Fraction(10)),) * 2, Fraction(9, 14))
    idx = np.random.default_rng(8).integers(0, 44, size=(30, 3, 2))
    X0 = grid.centers(idx)
    off = [a + h / 2 for a, h in zip(grid.lo, grid.h, strict=True)]
    err = lattice_error(X0, off, grid.h, idx)
    exact = [[[Fraction(float(x)) for x in grid.center(row)] for row in cfg] for cfg in idx]
    for c, cfg in enumerate(idx):
        for a, row in enumerate(cfg):
            d2 = sum((Fraction(float(X0[c, a, j])) - grid.center(row)[j]) ** 2 for j in range(2))
            assert d2 <= Fraction(float(err[c])) ** 2
    Xf, errf = fraction_points([[[Fraction(1, 3), Fraction(2, 7)]], [[Fraction(1), Fraction(0)]]])
    assert errf[1] < 1e-150 and 0 < errf[0] < 1e-15 and Xf.shape == (2, 1, 2)
    assert len(exact) == 30


def test_lipschitz_bound_is_an_upper_bound(section6, example22):
    ref = ReferenceSystem.build(section6, "4", 2)
    assert lipschitz_bound(ref) >= 2
    spec = parse_spec(open("examples/paper_section6.toml").read().replace("L1 = 1", 'L1 = "1/3"'))
    ref = ReferenceSystem.build(spec, "4", 2)
    assert Fraction(lipschitz_bound(ref)) >= Fraction(4, 3)


# --------------------------------------------------------------------------- interval arithmetic
finite = st.floats(-1e30, 1e30, allow_nan=False, allow_infinity=False)


@given(finite, finite, finite, finite)
def test_interval_operations_enclose_the_exact_results(a, b, c, d):
    x = (np.array(min(a, b)), np.array(max(a, b)))
    y = (np.array(min(c, d)), np.array(max(c, d)))
    F = Fraction
    for xa in (min(a, b), max(a, b)):
        for yb in (min(c, d), max(c, d)):
            for op, exact in ((iadd, F(xa) + F(yb)), (isub, F(xa) - F(yb)), (imul, F(xa) * F(yb))):
                lo, hi = op(x, y)
                assert _encloses(lo, hi, exact)
            if not y[0] <= 0 <= y[1]:
                lo, hi = idiv(x, y)
                assert _encloses(lo, hi, F(xa) / F(yb))


def _encloses(lo, hi, exact) -> bool:
    """A finite enclosure must contain the exact value; an endpoint that overflowed to inf or
    NaN means "no bound" (callers turn it into an infinite margin), which is always sound."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return not (np.isfinite(lo) and np.isfinite(hi))
    return Fraction(float(lo)) <= exact <= Fraction(float(hi))


@given(st.fractions(min_value=-1000, max_value=1000, max_denominator=10**9))
def test_enclose_fraction_is_tight_and_sound(q):
    lo, hi = enclose_fraction(q)
    assert Fraction(lo) <= q <= Fraction(hi) and math.nextafter(lo, math.inf) >= hi


EXPRS = [
    "sat(x2 - x1, rho)",
    "norm(x2 - x1) * x1",
    "[sin(x1[0]), cos(x2[1])] + x1 / (1 + dot(x1, x1))",
    "max(x1[0], x2[1]) * [1, 2] - [min(x1[1], 0.5), abs(x2[0])]",
    "(x2 - x1) ** 3 + exp(-norm(x1)) * x2",
    "sat(x2 - x1, 2 + norm(x1))",
    "[tanh(x2[0]) * atan(x1[1]), sqrt(1 + dot(x2, x2))]",
    "log(1 + dot(x1, x1)) * x2 - 3",
]


def _boxes(rng, B, w):
    c = {a: rng.normal(size=(B, 2)) * 6 for a in "12"}
    return c, {a: (c[a] - w, c[a] + w) for a in "12"}


@settings(max_examples=16)
@given(st.sampled_from(EXPRS), st.integers(0, 10**6), st.floats(1e-6, 0.3))
def test_expression_enclosure_and_clarke_jacobian(text, seed, w):
    ex = parse_expression(text, 2, {"rho": Fraction(10)}, {"1", "2"})
    rng = np.random.default_rng(seed)
    c, boxes = _boxes(rng, 64, w)
    enc = enclose_expression(ex, boxes)
    hs = 1e-6
    for _ in range(4):
        p = {a: c[a] + rng.uniform(-w, w, c[a].shape) for a in "12"}
        f = ex.evaluate(p)
        slack = 1e-12 * (1 + np.abs(f))
        assert np.all((enc.lo - slack <= f) & (f <= enc.hi + slack))
        for a in enc.d:
            for j in range(2):
                up, dn = dict(p), dict(p)
                up[a], dn[a] = p[a].copy(), p[a].copy()
                up[a][:, j] += hs
                dn[a][:, j] -= hs
                fd = (ex.evaluate(up) - ex.evaluate(dn)) / (2 * hs)
                tol = 1e-4 * (1 + np.abs(fd))
                lo, hi = enc.d[a][0][..., j], enc.d[a][1][..., j]
                near_kink = (hi - lo) > 1e-3  # a non-smooth point may lie within hs
                assert np.all(near_kink | ((lo - tol <= fd) & (fd <= hi + tol)))


@settings(max_examples=16)
@given(st.sampled_from(EXPRS), st.integers(0, 10**6), st.floats(1e-3, 0.05))
def test_enclosure_along_a_curve(text, seed, w):
    """g(t) = f(c + t p + t^2 q / 2) on |t| <= w: g, g', g'' against finite differences."""
    ex = parse_expression(text, 2, {"rho": Fraction(10)}, {"1", "2"})
    rng = np.random.default_rng(seed)
    B = 64
    c, p, q = ({a: rng.normal(size=(B, 2)) * k for a in "12"} for k in (6, 3, 3))
    rad = {a: (np.abs(p[a]) * w + np.abs(q[a]) * w * w / 2, np.abs(q[a]) * w) for a in "12"}
    curve = {
        a: (
            (c[a] - rad[a][0], c[a] + rad[a][0]),
            (p[a] - rad[a][1], p[a] + rad[a][1]),
            (q[a], q[a]),
        )
        for a in "12"
    }
    g, g1, g2, smooth = enclose_along(ex, curve, 2)
    for t in rng.uniform(-w, w, 3):
        x = lambda s: {a: c[a] + s * p[a] + s * s / 2 * q[a] for a in "12"}
        h = 1e-4
        f0, fp, fm = ex.evaluate(x(t)), ex.evaluate(x(t + h)), ex.evaluate(x(t - h))
        d1, d2 = (fp - fm) / (2 * h), (fp - 2 * f0 + fm) / (h * h)
        assert np.all((g[0] - 1e-12 <= f0) & (f0 <= g[1] + 1e-12))
        tol1 = 1e-5 * (1 + np.abs(d1))
        kink = (g1[1] - g1[0]) > 1e-2
        assert np.all(kink | ((g1[0] - tol1 <= d1) & (d1 <= g1[1] + tol1)))
        tol2 = 1e-3 * (1 + np.abs(d2)) + 1e-13 * np.abs(f0) / h**2
        ok = smooth[:, None] & ((g2[0] - tol2 <= d2) & (d2 <= g2[1] + tol2))
        assert np.all(ok | ~smooth[:, None])


def test_saturation_on_its_kink_has_the_clarke_hull():
    ex = parse_expression("sat(x2 - x1, rho)", 2, {"rho": Fraction(10)}, {"1", "2"})
    z, v = np.zeros(2), np.array([6.0, 8.0])  # |v| = 10 = rho exactly
    enc = enclose_expression(ex, {"1": (z, z), "2": (v, v)})
    lo, hi = enc.d["2"]
    u = v / 10
    for J in (np.eye(2), np.eye(2) - np.outer(u, u)):  # the two one-sided Jacobians
        assert np.all((lo <= J + 1e-12) & (J - 1e-12 <= hi))
    _, _, _, smooth = enclose_along(
        ex, {"1": ((z, z), (z, z), (z, z)), "2": ((v, v), (z, z), (z, z))}
    )
    assert not smooth.any()


def test_domain_exits_are_nan_and_exact_constants_are_used():
    ex = parse_expression("sqrt(x1[0]) * [1, 1]", 2, {}, {"1"})
    enc = enclose_expression(ex, {"1": (np.array([-1.0, 0.0]), np.array([1.0, 1.0]))})
    assert np.isnan(enc.lo).all()
    tenth = SimpleNamespace(op="num", args=(0.1,), shape="s", const=True)
    tenth.exact = (Fraction(1, 10), Fraction(1, 10))
    fake = SimpleNamespace(dimension=1, agents=frozenset(), root=tenth)
    enc = enclose_expression(fake, {})
    assert Fraction(float(enc.lo[0])) <= Fraction(1, 10) <= Fraction(float(enc.hi[0]))
    assert enc.lo[0] < 0.1  # float(0.1) > 1/10: the exact value, not the float, is enclosed
    del tenth.exact
    assert enclose_expression(fake, {}).lo[0] == 0.1


def test_libm_functions_enclose_high_precision_values():
    rng = np.random.default_rng(9)
    x = rng.uniform(-30, 30, 200)
    box = {"1": (x[:, None], x[:, None])}
    cases = {"sin": mp.sin, "cos": mp.cos, "exp": mp.exp, "tanh": mp.tanh, "atan": mp.atan}
    for name, ref in cases.items():
        ex = parse_expression(f"{name}(x1)", 1, {}, {"1"})
        enc = enclose_expression(ex, box)
        with mp.workdps(40):
            for k in range(len(x)):
                v = ref(mp.mpf(x[k]))
                assert mp.mpf(enc.lo[k, 0]) <= v <= mp.mpf(enc.hi[k, 0])
    field = expression_field([None], [{}])
    assert np.all(field.f(np.ones((2, 1, 1))) == 0)


def test_refinement_budget_bounds_the_work_and_keeps_the_bound() -> None:
    """An unreachable tol (1e-300) used to halve every step 20 times (steps * 2^20 trial
    steps); the budget stops refining after TRIALS_PER_STEP * steps trials per
    configuration and the error bound stays a proven bound (x1' = sat(3 - x1, 1) = 1 on
    [0, 1], so x1(1) = 1 exactly; x1' = 0.5 - x1 for the second: x1(1) = 0.5 (1 - e^-1))."""
    import math

    from symabs.rigorous.integrate import TRIALS_PER_STEP

    ex = parse_expression("sat(x2 - x1, 1)", 1, {}, {"1", "2"})
    F = expression_field([ex, None], [{"1": 0, "2": 1}, {}])
    X0 = np.array([[[0.0], [3.0]], [[0.0], [0.5]]])
    r = validated_rk4(F, X0, 1, 8, 1, tol=1e-300)
    assert r.trials <= 2 * (TRIALS_PER_STEP * 8 + 8 * 21)
    exact = np.array([1.0, 0.5 * (1 - math.exp(-1))])
    assert np.all(np.isfinite(r.eps))
    assert np.all(np.abs(r.X[:, 0, 0] - exact) <= r.eps)
