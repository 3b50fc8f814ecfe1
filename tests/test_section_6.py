"""Section 6: the paper's numbers, the example spec verified, Post and the main job."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import pytest
from support import run_main

from proofs import run_module


def test_claims():
    for c in run_module("section_6"):
        assert c.as_expected, c.to_json()


def test_verify_proves_every_obligation():
    r = run_main("verify", "examples/paper_section6.toml", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["ok"] and d["theorem"] == "5.5" and d["dt"] == "3/14" and d["dmax"] == "9/14"
    assert all(o["status"] in ("proved", "passed") for o in d["obligations"])
    assert d["agents"]["1"]["r"] == ["3/7", "3/7"] and d["agents"]["1"]["zero_deviation"]
    assert {"t_star", "t_bar", "dt_sup", "dmax_sup", "obligations"} <= d.keys()
    assert Fraction(d["dt"]) < Fraction(d["dt_sup"][0])


def _floor_rational(x: Fraction, max_den: int) -> Fraction:
    """The largest p/q <= x with q <= max_den, by trying every q (the oracle)."""
    return max(Fraction(math.floor(x * q), q) for q in range(1, max_den + 1))


def test_verify_chooses_dt_and_dmax_when_omitted(section6):
    """A copy of the Section 6 spec without dt and dmax: the tool chooses them by the rule of
    docs/spec.md (Theorem 5.5, deltat:interval2, dmax:interval2), and verify proves the design.

    The oracle, by hand: v = 5, lambda_low = 2/5, lambda_high = 9/10, K = L2 = 1, c M = 0, so
    Q = K lambda_high v + lambda_low L2 v = 13/2 and sup dt = (1 - lambda_low) v / Q = 6/13; the
    right bound 2(1 - lambda_low) v dt - 2 Q dt^2 peaks at dt = 3/13 with 9/13, below the left
    bound 2(1 - lambda_low) v dt/(1 + 2 dt) = 18/19 there; d_max is the largest rational with
    denominator <= 10^4 not above 999/1000 of 9/13."""
    import dataclasses

    from symabs.certify.verify import verify

    omitted = dataclasses.replace(
        section6, design=dataclasses.replace(section6.design, dt=None, dmax=None)
    )
    cert = verify(omitted, samples=16, steps=16)
    d = cert.to_json()
    assert d["dt"] == "3/13"
    dmax = _floor_rational(Fraction(999, 1000) * Fraction(9, 13), 10**4)
    assert d["dmax"] == str(dmax) == "1460/2111"
    assert cert.ok and all(o["status"] in ("proved", "passed") for o in d["obligations"])


def test_lambda_high_one_is_reported():
    text = (
        open("examples/paper_section6.toml")
        .read()
        .replace('lambda_high = "9/10"', "lambda_high = 1")
    )
    import pathlib
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "s.toml"
        p.write_text(text)
        r = run_main("verify", str(p), "--json")
    assert r.returncode == 1
    obl = {o["id"]: o for o in json.loads(r.stdout)["obligations"]}
    assert (
        obl["hyp.lambdas"]["status"] == "refuted"
        and obl["hyp.lambdas"]["label"] == "zeta:and:lambdas"
    )


def test_post_json_shape():
    r = run_main(
        "post",
        "examples/paper_section6.toml",
        "--agent",
        "1",
        "--cells",
        "41,30",
        "30,30",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["successors"] and all(len(c) == 2 for c in d["successors"])
    assert len(d["center"]) == 2 and float(d["radius"]) < 3 / 7


def test_post_bad_cells_exit_2():
    r = run_main(
        "post", "examples/paper_section6.toml", "--agent", "1", "--cells", "41,30", "--json"
    )
    assert r.returncode == 2 and "--cells" in r.stderr
    r = run_main("post", "examples/paper_section6.toml", "--agent", "1", "--cells", "99,30", "1,1")
    assert r.returncode == 2 and "outside the grid" in r.stderr


@pytest.mark.slow
def test_main_job(tmp_path):
    out = tmp_path / "out"
    r = run_main("run", "examples/paper_section6.toml", "--out", str(out), "--no-compare")
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert rep["verify"]["ok"]
    assert rep["closed_loop"]["all_landed"] and rep["closed_loop"]["all_within_vmax"]
    assert set(rep["reachable_cells"]) == {"1", "3", "4"}
    # the drawn artists of figure.png are checked in tests/test_figures.py
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
    # agents 1 and 3 follow the leader 2 with the same dynamics (Section 6): one table
    assert rep["shared_pattern_tables"] == [["1", "3"]]
    assert rep["abstractions"]["3"]["shares_pattern_table_with"] == ["1", "3"]
    assert rep["abstractions"]["4"]["shares_pattern_table_with"] is None
    assert "agents sharing one pattern table: [['1', '3']]" in r.stdout
