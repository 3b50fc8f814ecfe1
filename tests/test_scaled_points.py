"""The initial points of offset patterns and their proven errors (Definition 3.15
individual:ts, Definition 3.4 reference:trajectories: the members start at cell centres,
rationals): :func:`symabs.rigorous.lattice.scaled_points` tabulates the per-member terms of
:func:`symabs.rigorous.lattice.lattice_error` and must give the same floats as it (the first
oracle) and bound the true distance (the second oracle: exact Fractions, written here)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symabs.rigorous import lattice
from symabs.rigorous.lattice import lattice_error, scaled_points

_steps = st.lists(
    st.fractions(min_value=Fraction(1, 997), max_value=Fraction(50), max_denominator=997),
    min_size=1,
    max_size=3,
)


@settings(max_examples=80, deadline=None)
@given(steps=_steps, C=st.integers(0, 40), A=st.integers(1, 4), span=st.integers(0, 60),
       seed=st.integers(0, 2**32 - 1), small=st.booleans())  # fmt: skip
def test_scaled_points_are_lattice_error(steps, C, A, span, seed, small) -> None:
    """X0 is idx * float(step) and err equals lattice_error on it bit for bit, through the
    table and through the fallback (TABLE_ROWS = 1); err bounds max_a |X0 - idx * step|
    exactly computed."""
    n = len(steps)
    idx = np.random.default_rng(seed).integers(-span, span + 1, size=(C, A, n))
    with pytest.MonkeyPatch.context() as m:
        if small:
            m.setattr(lattice, "TABLE_ROWS", 1)
        X0, err = scaled_points(steps, idx)
    assert X0.shape == idx.shape and err.shape == (C,)
    assert np.array_equal(X0, idx * np.array([float(s) for s in steps]))
    want = lattice_error(X0, [0] * n, steps, idx)
    assert np.array_equal(err, want)
    for c in range(min(C, 5)):
        worst = max(
            math.sqrt(sum((Fraction(X0[c, a, q]) - idx[c, a, q] * steps[q]) ** 2 for q in range(n)))
            for a in range(A)
        )
        assert worst <= err[c]


def test_section6_offsets() -> None:
    """The 44 x 44 grid of Section 6 (h = 5/11): agent 4's offsets, every coordinate in
    -43..43, one member at 0; the table's terms are positive (5/11 is not a float)."""
    rng = np.random.default_rng(3)
    idx = rng.integers(-43, 44, size=(5000, 3, 2))
    idx[:, 0] = 0
    h = [Fraction(5, 11)] * 2
    X0, err = scaled_points(h, idx)
    assert np.array_equal(err, lattice_error(X0, [0, 0], h, idx))
    assert (err > 0).all() and (err < 1e-13).all()


def test_huge_indices_are_refused() -> None:
    """Indices of 2**53 or more in magnitude are refused, as lattice_error refuses them."""
    with pytest.raises(ValueError, match="2\\*\\*53"):
        scaled_points([Fraction(1, 3)], np.array([[[2**53]]]))


def test_section6_offsets_equal_the_compiled_lattice_error() -> None:
    """The engine's own path: the compiled lattice_error kernel (what lattice_error runs
    on large batches) gives the same floats as the table of scaled_points."""
    from symabs.rigorous.compiled import rk4 as compiled_rk4
    from symabs.rigorous.interval_arithmetic import enclose_fraction

    if not compiled_rk4.ready():
        pytest.skip("the compiled kernels do not load here")
    from symabs.rigorous.compiled.kernels import lattice_error as kernel

    rng = np.random.default_rng(5)
    idx = rng.integers(-43, 44, size=(20000, 3, 2))
    idx[:, 0] = 0
    h = [Fraction(5, 11)] * 2
    X0, err = scaled_points(h, idx)
    s = [enclose_fraction(x) for x in h]
    zero = np.zeros(2)
    slo, shi = np.array([p[0] for p in s]), np.array([p[1] for p in s])
    out = np.empty(len(X0))
    kernel(np.ascontiguousarray(X0), idx.astype(float), zero, zero, slo, shi, out)
    assert np.array_equal(err, out)
