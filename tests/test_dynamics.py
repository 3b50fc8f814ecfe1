"""The dynamics f_i (general:feedback:law) evaluated vectorised; declared constants that the
dynamics break make `symabs run` stop after verify (exit 1, report with the refutation)."""

from __future__ import annotations

import json

import pytest
from support import run_cli


@pytest.mark.slow
def test_violated_bound_stops_the_main_job(tmp_path):
    text = open("examples/paper_section6.toml").read().replace("L2 = 1", 'L2 = "1/2"')
    p = tmp_path / "s.toml"
    p.write_text(text)
    r = run_cli("run", str(p), "--out", str(tmp_path / "out"))
    assert r.returncode == 1, r.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    obl = {o["id"]: o for o in rep["verify"]["obligations"]}
    assert obl["bounds.1.L2"]["status"] == "refuted" and obl["bounds.1.L2"]["counterexample"]
    assert "simulation" not in rep and not (tmp_path / "out" / "figure.png").exists()


def test_vectorised_evaluation_shapes(section6):
    import numpy as np

    from symabs.model.dynamics import Dynamics

    dyn = Dynamics(section6)
    x = np.random.default_rng(0).normal(size=(5, 7, 2)) * 20
    f = dyn.f("1", {"1": x, "2": -x})
    assert f.shape == (5, 7, 2) and np.all(np.linalg.norm(f, axis=-1) <= 10 + 1e-12)
    assert dyn.f("2", {"2": x}).shape == (5, 7, 2)
