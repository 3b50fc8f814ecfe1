"""Declared bounds M (dynamics:bound), L1, L2 (dynamics:bound1/2) checked against the dynamics."""

from __future__ import annotations

import pytest
from conftest import run_cli

from symabs.dynamics import check_bounds
from symabs.errors import HypothesisViolation
from symabs.spec import parse_spec


def test_section6_bounds_hold(section6):
    res = check_bounds(section6)
    assert res.ok and res.max_norm <= 10 + 1e-9 and res.max_L1_ratio <= 1 + 1e-6


def test_violated_bound_is_an_error(tmp_path):
    text = open("examples/paper_section6.toml").read().replace("L2 = 1", 'L2 = "1/2"')
    res = check_bounds(parse_spec(text))
    assert not res.ok and res.violations[0]["bound"] == "L2"
    with pytest.raises(HypothesisViolation) as exc:
        res.raise_if_violated()
    assert "dynamics:bound2" in str(exc.value)
    p = tmp_path / "s.toml"
    p.write_text(text)
    r = run_cli("run", str(p), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "bounds.L2" in r.stderr
    assert not (tmp_path / "out").exists()


def test_vectorised_evaluation_shapes(section6):
    import numpy as np

    from symabs.dynamics import Dynamics

    dyn = Dynamics(section6)
    x = np.random.default_rng(0).normal(size=(5, 7, 2)) * 20
    f = dyn.f("1", {"1": x, "2": -x})
    assert f.shape == (5, 7, 2) and np.all(np.linalg.norm(f, axis=-1) <= 10 + 1e-12)
    assert dyn.f("2", {"2": x}).shape == (5, 7, 2)
