"""scaled_points never bounds an index it changed (issue 27 review of round 6, finding 1:
these tests failed before the fix).

``symabs.rigorous.lattice.scaled_points(step, idx)`` claims ``err = lattice_error(X0, 0,
step, idx)``, "the same floats", a proven bound of the distance of ``X0`` to the exact points
``idx * step`` (the premise ``x0_err`` of validated_rk4, Definition 3.4
reference:trajectories).  It converts ``idx`` with ``np.asarray(idx, dtype=np.int64)``, which
truncates a non-integer index silently: for ``idx = 0.5`` it returns ``X0 = 0`` with a bound
of about 1e-154, while the exact point is ``step / 2``.  ``lattice_error`` itself takes such
indices as floats and bounds the true distance.  The engine passes integer offsets only, so
no table was affected; scaled_points now hands any index that is not a signed integer to
lattice_error.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from symabs.rigorous.lattice import lattice_error, scaled_points


def test_scaled_points_never_bounds_a_truncated_index() -> None:
    step = (Fraction(5, 11),)
    idx = np.array([[[0.5]], [[-1.5]]])
    try:
        X0, err = scaled_points(step, idx)
    except (ValueError, TypeError):
        return  # refusing a non-integer index is fine
    exact = [Fraction(1, 2) * step[0], Fraction(-3, 2) * step[0]]
    for c in range(2):
        assert abs(Fraction(float(X0[c, 0, 0])) - exact[c]) <= Fraction(float(err[c]))
    # and the same floats as lattice_error, as documented
    assert np.array_equal(err, lattice_error(X0, [0], step, idx))


@pytest.mark.parametrize("idx", [np.array([[[0.5]]]), np.array([[[np.nan]]])])
def test_lattice_error_is_the_documented_oracle(idx) -> None:
    """The oracle the claim names does bound (or refuse) these inputs."""
    step = (Fraction(5, 11),)
    X0 = np.zeros_like(idx)
    if np.isnan(idx).any():
        err = lattice_error(X0, [0], step, idx)
        assert not np.isfinite(err).all() or np.isnan(err).all()
        return
    err = lattice_error(X0, [0], step, idx)
    assert Fraction(float(err[0])) >= Fraction(5, 22)


def test_scaled_points_refuses_what_lattice_error_refuses() -> None:
    """An unsigned index of 2**64 - 1 wraps to -1 in the int64 conversion: scaled_points
    returns the point -step with a tiny bound, where lattice_error (the claimed equal)
    refuses indices of 2**53 or more."""
    step = [Fraction(5, 11)]
    idx = np.array([[[2**64 - 1]]], dtype=np.uint64)
    with pytest.raises(ValueError, match="2\\*\\*53"):
        lattice_error(np.zeros((1, 1, 1)), [0], step, idx)
    with pytest.raises(ValueError, match="2\\*\\*53"):
        scaled_points(step, idx)
