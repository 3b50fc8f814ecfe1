"""Certified premises (dynamics:bound, dynamics:bound1, dynamics:bound2) and honest verdicts:
each reproducer of tests/specs/ with the behaviour the certification issue asks for."""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction
from pathlib import Path

import pytest
from support import run_cli

from symabs.certify.verify import verify
from symabs.core.status import ExitCode, Status
from symabs.spec.parse import load_spec, parse_spec

SPECS = Path(__file__).parent / "specs"


def _obl(cert):
    return {o.id: o for o in cert.obligations}


def test_wrong_constants_are_refuted_with_counterexamples():
    cert = verify(load_spec(SPECS / "wrongL.toml"), falsify=False)
    obl = _obl(cert)
    assert cert.exit_code is ExitCode.REFUTED
    for k in ("M", "L1", "L2"):
        o = obl[f"bounds.1.{k}"]
        assert o.status is Status.REFUTED and o.counterexample, o.to_json()
    # the conclusions rest on the constants: reported refuted through the premise
    assert obl["agent.1.planning"].status is Status.REFUTED
    assert "bounds" in obl["agent.1.planning"].weakened_by


def test_section6_constants_are_proved():
    cert = verify(load_spec("examples/paper_section6.toml"), falsify=False)
    obl = _obl(cert)
    for i in ("1", "3", "4"):
        for k, v in (("M", "10"), ("L1", "1"), ("L2", "1")):
            o = obl[f"bounds.{i}.{k}"]
            assert o.status is Status.PROVED and o.method == "calculus"
            assert o.margin == "0" and f"{k} = {v}" in o.claim
    assert cert.exit_code is ExitCode.OK


def test_milder_violation_is_caught():
    # |f| = 10.1 > M = 10: nothing but the certified premises objected before
    cert = verify(load_spec(SPECS / "bounds_not_checked_by_verify.toml"), falsify=False)
    o = _obl(cert)["bounds.1.M"]
    assert o.status is Status.REFUTED and cert.exit_code is ExitCode.REFUTED
    assert (
        Fraction(o.counterexample["lower_bound"]) > 10
        or float(o.counterexample["lower_bound"]) > 10
    )


def test_constants_derived_when_omitted():
    text = Path("examples/paper_section6.toml").read_text()
    text = text.replace("M = 10\nL1 = 1\nL2 = 1\n", "")
    assert "L1 = 1" not in text
    cert = verify(parse_spec(text), falsify=False)
    js = cert.to_json()
    assert {js["constants"][k]["source"] for k in ("M", "L1", "L2")} == {"certified"}
    assert js["constants"]["M"]["value"] == "10" and js["constants"]["L1"]["value"] == "1"
    assert cert.exit_code is ExitCode.OK


def test_looser_declared_constant_is_reported():
    spec = load_spec(SPECS / "bigM_empty_post.toml")  # M = 10^6, true M = 10
    cert = verify(spec, falsify=False)
    js = cert.to_json()
    assert js["constants"]["M"]["certified"] == "10" and js["constants"]["M"]["value"] == "1000000"
    assert cert.exit_code is ExitCode.OK  # a loose but true M proves, and the engine agrees:
    from symabs.engine.transys import AgentAbstraction

    res = AgentAbstraction(cert.design, "1").post([[41, 30], [30, 30]])
    assert res.successors and res.eps < 1e-6  # the margin no longer grows with the declared M


def test_lambda_low_zero_is_proved_with_zero_radius():
    cert = verify(load_spec(SPECS / "lam0.toml"))
    obl = _obl(cert)
    assert cert.exit_code is ExitCode.OK, [
        o.to_json() for o in cert.obligations if o.status != "proved"
    ]
    assert (
        obl["agent.1.endpoint"].status is Status.PROVED
        and "w_i = 0" in obl["agent.1.endpoint"].detail
    )
    assert cert.to_json()["agents"]["1"]["r"] == ["0", "0"]


def test_lambda_low_zero_falsifier_is_finite():
    cert = verify(load_spec(SPECS / "lambda_low_0_nan.toml"))
    text = json.dumps(cert.to_json(), allow_nan=False)  # no NaN anywhere
    assert "nan" not in text.lower().replace("nan_", "")
    for o in cert.obligations:
        if o.method == "simulation":
            assert o.status in (Status.PASSED, Status.UNKNOWN) and o.margin is not None


def test_lambdas_both_zero_without_coupling_is_refuted_not_bad_input():
    text = Path("examples/paper_section6.toml").read_text()
    text = text.replace('lambda_low = "2/5"', "lambda_low = 0").replace(
        'lambda_high = "9/10"', "lambda_high = 0"
    )  # Theorem 5.5 with no coupling term left in (deltat:interval2): no bound on dt
    cert = verify(parse_spec(text), falsify=False)
    o = _obl(cert)["agent.1.tube"]
    assert o.status is Status.REFUTED and "beta(dt)" in o.detail
    assert cert.exit_code is ExitCode.REFUTED


def test_nan_dynamics_never_pass():
    cert = verify(load_spec(SPECS / "nan_dynamics.toml"))
    obl = _obl(cert)
    assert obl["bounds.1.M"].status in (Status.REFUTED, Status.UNKNOWN)
    assert obl["bounds.1.M"].status is not Status.PROVED
    assert cert.exit_code is not ExitCode.OK
    for o in cert.obligations:
        assert o.margin is None or "nan" not in o.margin.lower()


def test_overflow_is_not_a_pass():
    cert = verify(load_spec(SPECS / "overflow_passed.toml"))
    assert cert.exit_code is ExitCode.REFUTED
    for o in cert.obligations:
        if o.status in (Status.PROVED, Status.PASSED):
            assert o.margin is None or math.isfinite(float(Fraction(o.margin)))


def test_float_noise_does_not_refute():
    # dt = 1e-9: the tool-chosen d_max (6e-9) gives a grid of 2e19 cells, refused; verify still
    # decides everything that needs no grid, and float noise never refutes (the falsifier
    # confirms refutations by interval evaluation)
    spec = load_spec(SPECS / "falsifier_float_noise.toml")
    cert = verify(spec)
    assert "cells.reference_points" in _obl(cert) and cert.design.grid is None
    assert _obl(cert)["cells.reference_points"].status is Status.UNKNOWN
    assert cert.exit_code is ExitCode.UNKNOWN
    # on a workspace small enough for the grid, the falsifier runs and float noise (|v| above
    # v_max by 1e-7 in floats) does not refute the correct one-agent design
    text = Path(SPECS / "falsifier_float_noise.toml").read_text()
    small = parse_spec(text.replace("[[-10, 10], [-10, 10]]", '[[0, "1e-7"], [0, "1e-7"]]'))
    cert2 = verify(small)
    assert _obl(cert2)["agent.1.falsifier"].status in (Status.PASSED, Status.UNKNOWN)
    assert cert2.exit_code in (ExitCode.OK, ExitCode.UNKNOWN)
    assert not any(o.status is Status.REFUTED for o in cert2.obligations)


def test_drift_blocks_configurations():
    cert = verify(load_spec(SPECS / "drift.toml"), falsify=False)
    o = _obl(cert)["agent.1.workspace"]
    assert o.status is Status.REFUTED and o.counterexample["blocking"] > 0
    cfg = o.counterexample["configuration"]
    assert cfg[0][0] >= 40  # a cell near the right edge: f_1 = [9, 0] pushes it out


def test_translation_invariance_with_components():
    spec = load_spec(SPECS / "translation_invariance.toml")
    assert not spec.agents["1"].dynamics.translation_invariant


def test_optimal_profile_beats_the_paper_and_is_proved():
    spec = load_spec("examples/paper_section6.toml")
    spec = dataclasses.replace(spec, design=dataclasses.replace(spec.design, zeta="optimal"))
    cert = verify(spec)
    obl = _obl(cert)
    r = cert.to_json()["agents"]["1"]["r_by_profile"]
    assert Fraction(r["optimal"][0]) > Fraction(1, 2) > Fraction(r["corollary"][1])
    assert Fraction(r["theorem"][0]) == Fraction(3, 7)
    assert (
        obl["agent.1.control"].status is Status.PROVED
        and obl["agent.1.tube"].status is Status.PROVED
    )
    assert cert.exit_code is ExitCode.OK
    # never more than the primitives allow: the control bound at the greedy profile is <= v_max
    z = cert.design.agents["1"].zeta
    assert z.rule == "optimal"


@pytest.mark.slow
def test_slow_corollary_reports_its_budgets():
    # the branch-and-bound used to run for minutes here; every decision procedure now has a
    # budget, reported in its obligation (the time itself is measured in benchmarks/run.py)
    cert = verify(load_spec(SPECS / "slow_corollary.toml"))
    for o in cert.obligations:
        if o.status is Status.UNKNOWN and o.method == "interval":
            assert o.budget and "budget" in o.detail or o.weakened_by


@pytest.mark.slow
def test_run_reports_violated_vmax(tmp_path):
    r = run_cli(
        "run", str(SPECS / "run_ok_despite_vmax.toml"), "--out", str(tmp_path / "o"), "--no-compare"
    )
    assert r.returncode == 1, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["simulation"]["all_within_vmax"] is False
    assert (
        "VIOLATED" in r.stdout and "<= v_max" not in r.stdout.split("VIOLATED")[0].split("\n")[-1]
    )
