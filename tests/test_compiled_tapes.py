"""The straight-line kernels of symabs.rigorous.compiled.tapes equal the interpreter of
symabs.rigorous.compiled.kernels bit for bit (reference:trajectories, Definition 3.4: the validated
reference endpoints of the pattern tables).

The interpreter (itself equal to the numpy path, tests/test_compiled_rk4.py) is the oracle:
one evaluation along random boxes (values, first and second derivative intervals,
smoothness) and of the float field, on fixed tapes covering every opcode, and whole
validated runs of Section 6's agent 4 with every tier.  Each tape's module compiles once per
machine (numba's cache), so the tapes are fixed and the inputs are drawn.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from symabs.rigorous.compiled import rk4 as compiled_rk4
from symabs.rigorous.compiled import tapes as compiled_tapes
from symabs.rigorous.integrate import expression_field
from symabs.spec.expressions import parse_expression

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

#: every opcode: sat with a constant and a state-dependent radius (tangents on r), norm,
#: dot, division by a scalar and a vector, components, vector literals, unary minus, mul
KITCHEN = [
    "sat(x2 - x1, 1 + norm(x1))",
    "dot(x1, x2)*[x2[0], -x1[1]]/(2 + norm(x3))",
    "sat(x3 - x2, 2) - x1",
]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, NaN for NaN: which NaN (its sign bit) an operation on NaN operands
    keeps depends on the order the compiler puts them in; a NaN is a NaN to every reader."""
    na, nb = np.isnan(a), np.isnan(b)
    return bool(
        np.array_equal(na, nb) and np.array_equal(a[~na].view(np.uint64), b[~nb].view(np.uint64))
    )


def _program(texts: list[str | None]):
    ids = {"1", "2", "3"}
    exs = [None if t is None else parse_expression(t, 2, {"rho": Fraction(10)}, ids) for t in texts]
    reads = [{"1": 0, "2": 1, "3": 2} if e is not None else {} for e in exs]
    return expression_field(exs, reads).program


@pytest.fixture(scope="module", autouse=True)
def _kernel() -> None:
    if not compiled_rk4.ready():
        pytest.skip("the compiled kernels do not load here")
    compiled_rk4.warm_up()  # every validated_rk4 call below runs compiled


@pytest.fixture(scope="module")
def tapes():
    prog = _program(KITCHEN)  # one tape: each costs a numba compilation (about 25 s)
    mod = compiled_tapes.load(prog)
    assert prog is not None and mod is not None
    return prog, mod


_ends = st.one_of(
    st.floats(-30, 30, allow_nan=False),
    st.sampled_from([0.0, -0.0, 1e-300, 10.0, 9.999999999999998, np.inf, -np.inf, np.nan]),
)


@settings(max_examples=300, deadline=None)
@given(
    top=st.sampled_from([2, 4]),
    ends=st.lists(_ends, min_size=18, max_size=18),
    widths=st.sampled_from([0.0, 1e-9, 0.5, 8]),
    seed=st.integers(0, 2**32 - 1),
)
def test_along_bit_for_bit(tapes, top, ends, widths, seed) -> None:
    """``_along`` on boxes (6, 3, 2): value, first and second derivative (lo, hi)."""
    from symabs.rigorous.compiled import kernels as K

    prog, mod = tapes
    rng = np.random.default_rng(seed)
    base = np.array(ends, dtype=float).reshape(3, 3, 2)  # lower ends of x, x', x''
    cur = np.empty((6, 3, 2))
    cur[0::2] = base
    cur[1::2] = base + rng.uniform(0, widths, size=base.shape)
    if rng.random() < 0.2:  # some inverted or NaN boxes too
        cur[1::2] = base - 1.0
    n = prog.n
    pj = (prog.op, prog.a, prog.b, prog.k, prog.vargs, prog.cj, prog.cok, prog.roots, prog.rows, n)
    rows = len(prog.op)
    ws = (
        np.zeros((rows, 6, 4)),
        prog.has_t.copy(),
        np.ones(rows, dtype=np.bool_),
        prog.width.copy(),
    )
    g1, g2 = np.full((6, 3, 2), 7.0), np.full((6, 3, 2), 7.0)
    ok1 = K._along(pj, *ws, cur, g1, top)
    ok2 = mod._along(pj, *ws, cur, g2, top)
    assert ok1 == ok2
    assert _same(g1, g2)


@settings(max_examples=200, deadline=None)
@given(ends=st.lists(_ends, min_size=6, max_size=6))
def test_field_bit_for_bit(tapes, ends) -> None:
    """``_field`` (ReferenceSystem.rhs) at points (3, 2)."""
    from symabs.rigorous.compiled import kernels as K

    prog, mod = tapes
    X = np.array(ends, dtype=float).reshape(3, 2)
    pf = (
        prog.op,
        prog.a,
        prog.b,
        prog.k,
        prog.vargs,
        prog.cf,
        prog.width,
        prog.roots,
        prog.rows,
        prog.n,
    )
    F = np.zeros((len(prog.op), 4))
    o1, o2 = np.full((3, 2), 7.0), np.full((3, 2), 7.0)
    K._field(pf, F, X, o1)
    mod._field(pf, F, X, o2)
    assert _same(o1, o2)
    m1, m2 = np.zeros(len(prog.op), np.bool_), np.zeros(len(prog.op), np.bool_)
    K._branches(pf, F, X, o1, m1)  # the branch of every sat (event location)
    mod._branches(pf, F, X, o2, m2)
    assert np.array_equal(m1, m2) and _same(o1, o2)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1), events=st.sampled_from([2, 6]), depth=st.sampled_from([0, 2])
)
def test_whole_runs_with_events_bit_for_bit(tapes, seed, events, depth) -> None:
    """validated_rk4 with event location (rigorous.events) on the kitchen tape from random
    states near its kinks: the interpreter and the unrolled module give X, eps, the steps and
    the trials equal."""
    from symabs.rigorous.integrate import validated_rk4

    prog, mod = tapes
    ids = {"1", "2", "3"}
    exs = [parse_expression(t, 2, {}, ids) for t in KITCHEN]
    F = expression_field(exs, [{"1": 0, "2": 1, "3": 2}] * 3)
    X0 = np.random.default_rng(seed).normal(size=(300, 3, 2)) * 1.5
    kw = dict(tol=1e-8, max_depth=depth, events=events)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compiled_rk4, "_TAPES", {})
        ref = validated_rk4(F, X0, Fraction(1, 2), 2, 4, **kw)
        mp.setattr(compiled_rk4, "_TAPES", {id(F.program): (F.program, mod)})
        got = validated_rk4(F, X0, Fraction(1, 2), 2, 4, **kw)
    assert _same(ref.X, got.X) and _same(ref.eps, got.eps)
    assert np.array_equal(ref.steps, got.steps) and ref.trials == got.trials
    assert ref.trials > 600  # events were computed


def test_section6_agent4_tiers_bit_for_bit(monkeypatch) -> None:
    """Whole validated runs (the driver compiled beside the unrolled tape) of realizable
    offset patterns of Section 6's agent 4, every tier, with and without event location at
    the kink (rigorous.events): X, eps, steps and trials equal."""
    from symabs.engine.offset_integrator import COARSE, TIGHT_SUBINTERVALS, TIGHT_TOL
    from symabs.engine.offset_patterns import realizable
    from symabs.engine.transys import AgentAbstraction
    from symabs.rigorous.integrate import validated_rk4
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    D = design(load_spec("examples/paper_section6.toml"))
    ab = AgentAbstraction(D, "4")
    oi = ab.integrator
    P = int(np.prod(oi.spans))
    keys = np.sort(np.random.default_rng(3).choice(P, 3000, replace=False))
    rel = oi.patterns_of(keys)
    rel = rel[realizable(rel, D.grid.counts)][:600]
    X0, err = oi.start(rel)
    prog = oi.program
    mod = compiled_tapes.load(prog)
    calls = []
    real = mod.validated_range
    monkeypatch.setattr(mod, "validated_range", lambda *a: calls.append(1) or real(*a))
    tiers = [(*t, 0)[:4] for t in COARSE] + [(ab.steps, TIGHT_SUBINTERVALS, 20, 0)]
    tiers += [(2, 1, 0, 0), (2, 1, 0, 6), (4, 2, 0, 6), (16, 2, 3, 6)]  # events on and off
    for steps, m, depth, events in tiers:
        args = (oi.field, X0, D.dt, steps, ab.L_F)
        kw = dict(x0_err=err, tol=TIGHT_TOL, max_depth=depth, subintervals=m, events=events)
        monkeypatch.setattr(compiled_rk4, "_TAPES", {})
        ref = validated_rk4(*args, **kw)
        assert not calls and compiled_rk4.specialize(prog)
        got = validated_rk4(*args, **kw)
        assert calls  # the unrolled module ran (once per thread)
        calls.clear()
        assert _same(ref.X, got.X) and _same(ref.eps, got.eps)
        assert np.array_equal(ref.steps, got.steps) and ref.trials == got.trials
    assert compiled_tapes.cached(prog)


def test_switched_off_or_no_cache_dir(monkeypatch, tmp_path) -> None:
    """SYMABS_TAPES=0, or no writable cache directory: nothing is specialized (the
    interpreter runs, the same values)."""
    prog = _program(["sat(x2 - x1, 3)", None, None])
    monkeypatch.setattr(compiled_rk4, "_TAPES", {})
    monkeypatch.setenv("SYMABS_TAPES", "0")
    assert not compiled_rk4.specialize(prog)
    monkeypatch.delenv("SYMABS_TAPES")
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(blocker))
    monkeypatch.setattr(compiled_tapes, "_WARNED", set())
    with pytest.warns(UserWarning, match="SYMABS_CACHE_DIR=.*not a writable directory"):
        assert compiled_tapes.load(prog) is None
    assert not compiled_rk4.specialize(prog)
    assert not compiled_rk4.specialize_for(prog, 1e9) and not compiled_tapes.cached(prog)
    assert compiled_rk4._TAPES == {}


def test_small_work_is_not_specialized(monkeypatch) -> None:
    """Below SPECIALIZE_SECONDS a tape not compiled before is left to the interpreter."""
    prog = _program(["sat(x2 - x1, 2.5) + x3", None, None])
    monkeypatch.setattr(compiled_rk4, "_TAPES", {})
    monkeypatch.setattr(compiled_tapes, "cached", lambda p: False)
    assert not compiled_rk4.specialize_for(prog, compiled_rk4.SPECIALIZE_SECONDS / 2)
    monkeypatch.setattr(compiled_tapes, "cached", lambda p: pytest.fail("looked for a cache"))
    assert not compiled_rk4.specialize_for(prog, 0.5)  # tiny work: not even looked up
    assert compiled_rk4._TAPES == {}


def test_a_module_that_does_not_compile_leaves_the_interpreter(monkeypatch) -> None:
    """specialize compiles the module at once; when numba fails there, the program is not
    registered and every later call runs the interpreter."""
    import types

    def broken(*args):
        raise RuntimeError("LLVM said no")

    prog = _program(["sat(x2 - x1, 3)", None, None])
    monkeypatch.setattr(compiled_rk4, "_TAPES", {})
    monkeypatch.setattr(
        compiled_tapes, "load", lambda p: types.SimpleNamespace(validated_range=broken)
    )
    assert not compiled_rk4.specialize(prog)
    assert compiled_rk4._TAPES == {}


def test_a_first_compilation_is_announced(monkeypatch) -> None:
    """A long build that compiles the tape says so first (symabs table shows it above its
    progress bar); one already compiled on this machine says nothing."""
    from symabs.cli.output import Progress

    prog = _program(["sat(x2 - x1, 4)", None, None])
    monkeypatch.setattr(compiled_rk4, "_TAPES", {})
    monkeypatch.setattr(compiled_rk4, "specialize", lambda p: True)
    said: list[str] = []
    monkeypatch.setattr(compiled_tapes, "cached", lambda p: False)
    assert compiled_rk4.specialize_for(prog, compiled_rk4.SPECIALIZE_SECONDS, said.append)
    assert len(said) == 1 and "once per machine" in said[0]
    monkeypatch.setattr(compiled_tapes, "cached", lambda p: True)
    assert compiled_rk4.specialize_for(prog, 1.0, said.append) and len(said) == 1
    import io

    log = io.StringIO()
    Progress("table of agent 4", stream=log).note(said[0])
    assert log.getvalue() == f"[symabs] {said[0]}\n"


def test_the_module_name_follows_the_kernels_source(monkeypatch, tmp_path) -> None:
    """The unrolled module imports the interpreter's helpers; a change to them (an upgrade, a
    second checkout sharing the cache) must give another module, never a stale compilation.
    A damaged cache file is rewritten."""
    import symabs.rigorous.compiled.kernels as K

    prog = _program(["sat(x2 - x1, 5)", None, None])
    name, src = compiled_tapes._name_and_source(prog)
    copy = tmp_path / "compiled_kernels.py"
    copy.write_text(open(K.__file__).read().replace("_C = 2.0**-52", "_C = 2.0**-40"))
    monkeypatch.setattr(K, "__file__", str(copy))
    other, src2 = compiled_tapes._name_and_source(prog)
    assert other != name and src2 == src
    monkeypatch.undo()
    monkeypatch.setenv("SYMABS_CACHE_DIR", str(tmp_path / "cache"))
    where = compiled_tapes._cache_dir()
    (where / f"{name}.py").write_bytes(b"\xff\xfe not python")
    mod = compiled_tapes.load(prog)
    assert mod is not None and (where / f"{name}.py").read_text() == src


def test_no_home_directory_is_no_cache(monkeypatch) -> None:
    """Without a home directory (an arbitrary uid in a container) there is no cache, and
    nothing raises; SYMABS_TAPES=0 does not touch the file system."""
    from pathlib import Path

    def no_home() -> Path:
        raise RuntimeError("Could not determine home directory.")

    prog = _program(["-sat(x1 - x2, 6)", None, None])  # a tape no other test loads
    monkeypatch.delenv("SYMABS_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert compiled_tapes._cache_dir() is None and not compiled_tapes.cached(prog)
    assert compiled_tapes.load(prog) is None
    monkeypatch.setattr(compiled_rk4, "_TAPES", {})
    assert not compiled_rk4.specialize_for(prog, 1e9)
    monkeypatch.setenv("SYMABS_TAPES", "0")
    monkeypatch.setattr(compiled_tapes, "cached", lambda p: pytest.fail("touched the cache"))
    assert not compiled_rk4.specialize_for(prog, 1e9)


def test_a_mistyped_switch_is_warned_about_once(monkeypatch) -> None:
    """SYMABS_TAPES=off (not 0 or 1) names the variable and the value, and keeps the default."""
    monkeypatch.setattr(compiled_rk4, "_WARNED", set())
    monkeypatch.setenv("SYMABS_TAPES", "off")
    with pytest.warns(UserWarning, match="SYMABS_TAPES must be 0 or 1.*'off'"):
        assert not compiled_rk4._tapes_off()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not compiled_rk4._tapes_off()  # once only
