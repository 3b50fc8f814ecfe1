"""Issue 12, hardening: every bad input exits 2 with ONE line naming the field or flag, the
value and the rule broken; every request whose cost grows with an input is bounded.

Every reproducer of ``tests/specs`` (``tb_*.toml``, ``oom_m_1e9.toml``,
``hang_M_huge_exponent.toml``) is run through the CLI in-process (:func:`symabs.cli.main.main`), a
few through a subprocess with a ``timeout=`` as a hang guard.  No wall-time assertions.
"""

from __future__ import annotations

import json
import subprocess
import sys
from decimal import Decimal
from fractions import Fraction as F
from pathlib import Path

import pytest
from inprocess import cli

from symabs.certify.workspace_check import NUMPY_FOR_RUN
from symabs.core.errors import ResourceRefusal, SpecError
from symabs.core.exact import to_fraction
from symabs.spec.parse import parse_spec

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "tests" / "specs"
SECTION6 = str(ROOT / "examples" / "paper_section6.toml")
BASE = (SPECS / "tb_dt_zero.toml").read_text().replace("dt = 0\n", 'dt = "3/14"\n')


def assert_one_line_error(code: int, out: str, err: str, cmd: str, name: str) -> str:
    """Exit 2, nothing on stdout, one stderr line ``symabs <cmd>: error: <name>: ...; got``."""
    assert "Traceback" not in err
    assert code == 2, (code, err)
    assert out == "", out[:300]
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"symabs {cmd}: error: {name}: "), lines[0]
    assert "; got " in lines[0], lines[0]
    return lines[0]


def diagnostics(err: str) -> list[str]:
    """stderr's lines but the one progress line a cold numba cache gives under verify's
    budget (the kernels not compiled yet: the numpy path, same results); CI's fresh clone
    runs some of these tests before any kernel is compiled."""
    cold = f"[symabs] {NUMPY_FOR_RUN}"
    return [line for line in err.splitlines() if line != cold]


def statuses(stdout: str) -> dict[str, str]:
    return {o["id"]: o["status"] for o in json.loads(stdout)["obligations"]}


# -- the reproducers ------------------------------------------------------------------------
BAD_INPUT = [  # file, field named, fragment of the rule
    ("tb_M_1e100000.toml", "bounds.M", "1e300"),
    ("hang_M_huge_exponent.toml", "bounds.M", "1e300"),
    ("tb_param_1e400.toml", "parameters.rho", "1e300"),
    ("tb_dmax_zero.toml", "design.dmax", "positive"),
    ("tb_dt_zero.toml", "design.dt", "positive"),
    ("tb_expr_1e400.toml", "agents.1.dynamics", "1e300"),
    ("tb_expr_deep_unary.toml", "agents.1.dynamics", "nested too deeply"),
    ("tb_expr_div0.toml", "agents.1.dynamics", "division"),
    ("tb_latin1.toml", "spec", "UTF-8"),
]


@pytest.mark.parametrize("name,field,fragment", BAD_INPUT, ids=[b[0] for b in BAD_INPUT])
def test_reproducer_is_bad_input(name, field, fragment):
    code, out, err = cli("verify", "--json", "--no-falsify", str(SPECS / name))
    line = assert_one_line_error(code, out, err, "verify", field)
    assert fragment in line
    assert len(line) < 700


def test_grid_refusal_is_a_resource_refusal_with_estimate_and_limit(tmp_path):
    from symabs.model.cells import Grid
    from symabs.spec.parse import load_spec
    from symabs.theory.design import design

    spec = load_spec(SPECS / "tb_dmax_tiny.toml")
    with pytest.raises(ResourceRefusal) as exc:
        Grid.from_dmax(spec.system.workspace, spec.design.dmax)
    msg = str(exc.value)
    assert msg.startswith("design.dmax: ") and "8.00e+102 cells" in msg and "1.00e+12" in msg
    assert design(spec).grid is None  # verify decides what needs no grid
    code, out, err = cli("verify", "--json", "--no-falsify", str(SPECS / "tb_dmax_tiny.toml"))
    assert code == 3 and statuses(out)["cells.reference_points"] == "unknown"
    assert len(err.splitlines()) == 1 and "1.00e+12 cells" in err
    for argv in (
        ["post", "--agent", "1", "--cells", "0,0", "0,0"],
        ["table", "--agent", "1"],
        ["run", "--out", str(tmp_path / "out")],
    ):
        code, out, err = cli(argv[0], str(SPECS / "tb_dmax_tiny.toml"), *argv[1:])
        assert "1.00e+12 cells" in assert_one_line_error(code, out, err, argv[0], "design.dmax")
    assert not (tmp_path / "out").exists()


def test_dt_above_sup_with_dmax_omitted_refutes_dt_interval():
    code, out, err = cli(
        "verify", "--json", "--no-falsify", str(SPECS / "tb_dt_above_sup_auto_dmax.toml")
    )
    assert code == 1 and diagnostics(err) == []
    js = json.loads(out)
    assert js["dmax"] == "1/100" and "admits no d_max > 0" in js["chosen"]
    assert statuses(out)["dt.interval"] == "refuted"


def test_huge_L2_refutes_honestly_without_the_integrator():
    # L_F dt = (1e6 + 1) 3/14: the validated integration's factor e^(L_F dt) overflows, so the
    # grid-based obligations are skipped (a note) and the exact ones refute dt
    code, out, err = cli(
        "verify", "--json", "--samples", "4", "--steps", "4", str(SPECS / "tb_L2_huge.toml")
    )
    assert code == 1 and "Traceback" not in err
    st = statuses(out)
    assert st["dt.interval"] == "refuted" and st["cells.reference_points"] == "unknown"
    assert len(err.splitlines()) == 1 and "L_F dt" in err and "skipped" in err


def test_no_workspace_verifies_what_needs_no_grid():
    code, out, err = cli(
        "verify", "--json", "--samples", "4", "--steps", "4", str(SPECS / "tb_no_workspace.toml")
    )
    assert code == 3, err
    st = statuses(out)
    assert st["cells.reference_points"] == "unknown" and "refuted" not in st.values()
    assert not any(k.endswith((".falsifier", ".workspace")) for k in st)
    assert len(err.splitlines()) == 1 and "no [system] workspace" in err and "skipped" in err
    assert json.loads(out)["grid"] is None


def test_m_1e9_is_read_as_the_number_of_agents():
    code, out, err = cli("verify", "--json", "--no-falsify", str(SPECS / "oom_m_1e9.toml"))
    assert code == 0, err
    js = json.loads(out)
    assert js["theorem"] == "5.5" and statuses(out)["hyp.m"] == "proved"
    code, out, err = cli(
        "neighbors", str(SPECS / "oom_m_1e9.toml"), "--agent", "1", "--m", "1000000000", "--json"
    )
    assert code == 0 and err == ""
    nb = json.loads(out)
    assert nb["m"] == 2 and nb["requested_m"] == 10**9 and nb["layers"] == [["1"], ["2"], []]
    code, out, _ = cli("neighbors", str(SPECS / "oom_m_1e9.toml"), "--agent", "1", "--m", "10**9")
    assert code == 2


def test_library_refuses_to_list_a_billion_empty_layers():
    from symabs.model.neighbors import layers, network, theorem_5_5_applies

    g = network({"1": ["2"], "2": []})
    assert theorem_5_5_applies(g, 10**9)  # no layer is listed
    assert layers(g, "1", 4) == (("1",), ("2",), (), (), ())
    with pytest.raises(ResourceRefusal, match="design.m: .*use m = 2"):
        layers(g, "1", 10**9)


@pytest.mark.parametrize("name", ["hang_M_huge_exponent.toml", "tb_latin1.toml", "oom_m_1e9.toml"])
def test_reproducer_subprocess(name):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "symabs.cli.main",
            "verify",
            "--json",
            "--no-falsify",
            str(SPECS / name),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert "Traceback" not in r.stderr
    assert r.returncode in (0, 2), r.stderr
    assert len(diagnostics(r.stderr)) == (0 if r.returncode == 0 else 1)


# -- numbers --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "value,fragment",
    [
        ("1e301", "too large"),
        (Decimal("-2e300"), "too large"),
        (Decimal("1E+999999999"), "too large"),
        ("1e-301", "too small"),
        (Decimal("1e-999999999"), "too small"),
        ("1" * 1001, "significant digits"),
        ("1/0", "division by zero"),
        ("1e300/1e-300", "too large"),
        ("nan", "finite"),
        (Decimal("Infinity"), "finite"),
        (10**400, "too large"),
        (float("inf"), "finite"),
        (True, "expected a number"),
        ("x" * 5000, "characters"),
        ([1], "expected a number"),
    ],
)
def test_to_fraction_refuses_outside_the_limits(value, fragment):
    with pytest.raises(SpecError) as exc:
        to_fraction(value, "bounds.M")
    assert exc.value.field == "bounds.M" and fragment in exc.value.problem
    assert len(str(exc.value)) < 300


@pytest.mark.parametrize(
    "value,expected",
    [
        ("1e300", F(10**300)),
        ("1e-300", F(1, 10**300)),
        (Decimal("0E+999999"), F(0)),
        ("-3/7", F(-3, 7)),
        (10**300, F(10**300)),
        ("0." + "1" * 999, None),
    ],
)
def test_to_fraction_accepts_the_limits(value, expected):
    q = to_fraction(value, "x")
    assert expected is None or q == expected


def test_toml_integer_of_5000_digits_is_bad_input():
    with pytest.raises(SpecError, match="^spec: not valid TOML"):
        parse_spec(BASE.replace("M = 10", "M = " + "1" * 5000))


# -- spec rules -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["sin", "exp", "abs", "atan", "sat", "norm", "min", "pi", "e"])
def test_parameter_named_like_a_function_is_refused(name):
    with pytest.raises(SpecError) as exc:
        parse_spec(BASE.replace("rho = 10", f"{name} = 10"))
    assert exc.value.field == f"parameters.{name}" and "reserved" in exc.value.problem


def test_dimension_limit():
    text = BASE.replace("dimension = 2", "dimension = 5")
    with pytest.raises(SpecError, match=r"^system.dimension: expected an integer in \[1, 4\]"):
        parse_spec(text)


SCENARIO = "[scenario]\ninitial = { 1 = [1, 1], 2 = [0, 0] }\n"


def test_every_agent_exogenous_is_bad_input(tmp_path):
    text = BASE + SCENARIO + "exogenous = { 1 = [0, 0], 2 = [0, 1] }\n"
    with pytest.raises(SpecError, match="^scenario.exogenous: every agent is exogenous"):
        parse_spec(text)
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    code, so, err = cli("run", str(spec), "--out", str(out))
    assert_one_line_error(code, so, err, "run", "scenario.exogenous")
    assert not out.exists()


def test_exogenous_plan_agent_is_bad_input():
    text = BASE + SCENARIO + 'exogenous = { 2 = [0, 1] }\nplan_agent = "2"\n'
    with pytest.raises(SpecError, match="^scenario.plan_agent: the plan agent is exogenous"):
        parse_spec(text)


# -- reading files --------------------------------------------------------------------------
def test_only_regular_files_of_at_most_1_mib_are_read(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (2**20) + "\n")
    for path, fragment in (
        ("/dev/zero", "not a regular file"),
        (str(tmp_path), "a directory"),
        (str(big), "above the limit"),
        (str(tmp_path / "no.toml"), "cannot read"),
    ):
        code, out, err = cli("verify", path)
        assert fragment in assert_one_line_error(code, out, err, "verify", "spec")


# -- output paths, checked before any work --------------------------------------------------
@pytest.mark.parametrize(
    "argv,flag",
    [
        (["verify", SECTION6, "--plot", "nodir/x.png"], "--plot"),
        (["verify", SECTION6, "--plot", "x.xyz"], "--plot"),
        (["verify", SECTION6, "--plot", "adir"], "--plot"),
        (["verify", SECTION6, "--plot", "x"], "--plot"),
        (["table", SECTION6, "--agent", "1", "--export", "adir"], "--export"),
        (["table", SECTION6, "--agent", "1", "--dot", "nodir/f"], "--dot"),
        (["table", SECTION6, "--agent", "1", "--dot", "afile/f"], "--dot"),
        (["table", SECTION6, "--agent", "1", "--limit", "1000000"], "--limit"),
        (["table", SECTION6, "--agent", "1", "--neighbours", "{bad"], "--neighbours"),
        (["run", SECTION6, "--out", "afile/sub"], "--out"),
        (["run", SECTION6, "--out", ""], "--out"),
        (["formulas", "--constraints", SECTION6, "--plot", "adir"], "--plot"),
        (["formulas", "--constraints", "--plot", "r.png"], "--plot"),
        (["verify", SECTION6, "--seed", "-1"], "--seed"),
        (["verify", SECTION6, "--seed", str(2**64)], "--seed"),
        (["verify", SECTION6, "--samples", "abc"], "--samples"),
        (["verify", SECTION6, "--budget", "0"], "--budget"),
        (["formulas", "--m", "0"], "--m"),
        (["formulas", "--m", "3", "--theorem", "5.1"], "--theorem"),
        (["neighbors", SECTION6, "--agent", "9", "--m", "1"], "--agent"),
    ],
)
def test_bad_flags_one_line_nothing_written(tmp_path, monkeypatch, argv, flag):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code, out, err = cli(*argv)
    assert_one_line_error(code, out, err, argv[0], flag)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


# -- budgets --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv,name",
    [
        (["verify", SECTION6, "--samples", "1000000000"], "--samples"),
        (["verify", SECTION6, "--steps", "1000000000"], "--steps"),
        (["formulas", "--m", "1000000"], "--m"),
    ],
)
def test_unbounded_flags_are_refused_with_estimate_and_limit(argv, name):
    code, out, err = cli(*argv)
    line = assert_one_line_error(code, out, err, argv[0], name)
    assert "needs about" in line and "above the limit of" in line and "--budget" in line


def test_budget_flag_raises_the_limits():
    from symabs.cli.commands import _check_falsifier, check_budget_m
    from symabs.spec.parse import load_spec

    with pytest.raises(ResourceRefusal):
        check_budget_m(61, 1.0)
    check_budget_m(61, 2.0)
    spec = load_spec(SECTION6)
    with pytest.raises(ResourceRefusal):
        _check_falsifier(spec, 20_000, 16, 1.0)
    _check_falsifier(spec, 20_000, 16, 2.0)


def test_run_horizon_1e6_is_refused_before_any_work(tmp_path):
    text = Path(SECTION6).read_text().replace("horizon = 2", "horizon = 1e6")
    spec = tmp_path / "h.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    code, so, err = cli("run", str(spec), "--out", str(out))
    line = assert_one_line_error(code, so, err, "run", "scenario.horizon")
    assert "steps" in line and "400" in line
    assert not out.exists()


def test_many_agents_are_refused_for_verify(tmp_path):
    lines = [
        "[system]",
        "dimension = 1",
        "workspace = [[-10, 10]]",
        "[agents]",
        '1 = { neighbors = [], dynamics = "0" }',
    ]
    lines += [
        f'{i} = {{ neighbors = [{i - 1}], dynamics = "x{i - 1} - x{i}" }}' for i in range(2, 601)
    ]
    lines += [
        "[bounds]",
        "vmax = 1",
        "M = 10",
        "L1 = 1",
        "L2 = 1",
        "[design]",
        "m = 1",
        'lambda_low = "2/5"',
        'lambda_high = "9/10"',
        'cbar = "1/2"',
    ]
    spec = tmp_path / "chain.toml"
    spec.write_text("\n".join(lines) + "\n")
    code, out, err = cli("verify", str(spec), "--no-falsify")
    line = assert_one_line_error(code, out, err, "verify", "agents")
    assert "600 agents" in line and "above the limit of 500" in line


# -- the tool's choice of dt and d_max (docs/spec.md "When dt or dmax are omitted") ---------
def _bounds(**kw):
    from symabs.theory.bounds import TheoremBounds

    args = dict(
        M=F(10),
        L1=F(1),
        L2=F(1),
        vmax=F(5),
        nmax=1,
        m=2,
        lam_low=F(2, 5),
        lam_high=F(9, 10),
        cbar=None,
    )
    args.update(kw)
    return TheoremBounds.build(*args.values(), zero_dev=True)


def test_chosen_dt_and_dmax_follow_the_documented_rule():
    from symabs.core.exact import Surd

    tb = _bounds(lam_high=F(1))
    dt, dmax, rule = tb.choose(None, None)
    target = tb.optimal_dt()
    assert dt == F(3, 14) == target.floor_rational(1000)  # the paper's dt
    assert Surd.of(dt, 1) <= target and dt.denominator <= 1000
    sup = tb.dmax_sup(dt)
    assert dmax == (sup * F(999, 1000)).floor_rational(10**4) and dmax.denominator <= 10**4
    assert Surd.of(dmax, 1) <= sup * F(999, 1000) < sup
    assert "denominator <= 1000" in rule and "999/1000" in rule
    doc = (ROOT / "docs" / "spec.md").read_text()
    assert "999/1000 of the sup of (dmax:interval)" in doc and "denominator <= 1000" in doc


def test_chosen_dt_below_1_over_1000_uses_a_larger_denominator():
    tb = _bounds(L2=F(10**4), L1=F(10**4), M=F(10**5))
    dt, dmax, rule = tb.choose(None, None)
    target = tb.optimal_dt()
    assert target.floor_rational(1000) == 0 and dt > 0 and dmax > 0
    den = int(rule.split("denominator <= ")[1].split()[0])
    assert den > 1000 and dt == target.floor_rational(den)
    assert target.floor_rational(den // 1000) == 0


def test_no_admissible_dt_or_dmax_takes_1_over_100():
    tb = _bounds(lam_low=F(1), lam_high=F(1))  # (deltat:interval) admits no dt > 0
    dt, dmax, rule = tb.choose(None, None)
    assert (dt, dmax) == (F(1, 100), F(1, 100)) and "admits no dt > 0" in rule


def test_choose_is_exact_for_a_target_next_to_a_huge_rational():
    """Regression (fuzz): a target within 1e-300 of 1/49950 made Surd.floor walk from a float
    one unit at a time inside floor_rational; choose's own walk floors in integers."""
    from symabs.core.exact import Surd

    tb = _bounds(M=F(10**50), L1=F(1, 10**300), L2=F(5), lam_low=F(999, 1000))
    dt, dmax, rule = tb.choose(None, None)
    assert dt == F(100, 999001) and "denominator <= 1000000 " in rule
    assert Surd.of(dt, 1) <= tb.optimal_dt() < Surd.of(F(101, 999001), 1)
    assert dmax > 0


def test_huge_dt_skips_the_integrator_in_verify_and_is_refused_by_post(tmp_path):
    text = Path(SECTION6).read_text().replace('dt = "3/14"', "dt = 16471")
    spec = tmp_path / "dt.toml"
    spec.write_text(text)
    code, out, err = cli("verify", "--json", "--no-falsify", str(spec))
    assert code == 1 and statuses(out)["dt.interval"] == "refuted" and "L_F dt" in err
    code, out, err = cli("post", str(spec), "--agent", "1", "--cells", "0,0", "0,0")
    line = assert_one_line_error(code, out, err, "post", "design.dt")
    assert "L_F dt" in line and "above the limit of 700" in line


def _random_pred(seed: int, n: int):
    import numpy as np

    sys.path.insert(0, str(ROOT))
    from proofs._util import random_digraph

    return random_digraph(n, 0.5, np.random.default_rng(seed))


CORNERS = [  # (graph, spec_from keywords): the first was unknown (exit 3) at d_max = sup
    ({0: [1], 1: [0]}, dict(m=1, lam="3/10", lam_high="2/5", vmax="8", rho=11)),
    ({0: [], 1: [0, 3], 2: [0], 3: [0]}, dict(m=2)),
    ({0: [2], 1: [], 2: [0, 1]}, dict(m=2, lam="1/5", lam_high="2/5", vmax="6", rho=14)),
    (_random_pred(7, 3), dict(m=1, lam="1/5", lam_high="1/2", vmax="8", rho=12)),
    (_random_pred(11, 4), dict(m=2, lam="1/10", lam_high="4/5", vmax="6", rho=18)),
]


@pytest.mark.parametrize("pred,kw", CORNERS)
def test_tool_chosen_corollary_design_is_proved(pred, kw):
    sys.path.insert(0, str(ROOT))
    from proofs._util import spec_from
    from symabs.certify.verify import verify

    cert = verify(spec_from(pred, zeta="corollary", **kw), falsify=False)
    bad = {o.id: o.status.value for o in cert.obligations if o.status.value != "proved"}
    assert cert.exit_code == 0, bad


def test_table_budget_refusal_names_the_flag_with_and_without_a_store(tmp_path):
    """``--budget`` bounds ``table`` with ``--store`` too: agent 4 of Section 6 (57,289,761
    offset patterns) under a hundredth of the default budget is refused before any work,
    naming --budget, the factor that would allow it and the value; no store is left."""
    store = tmp_path / "s.zarr"
    for extra in ((), ("--store", str(store))):
        code, out, err = cli("table", SECTION6, "--agent", "4", "--budget", "0.01", *extra)
        line = assert_one_line_error(code, out, err, "table", "--budget")
        assert "would allow it; got 0.01" in line and "57,289,761" in line, line
        need = float(line.split("; --budget ")[1].split()[0])
        assert 0.01 < need <= 1.0  # the default budget builds it (docs/spec.md)
    assert not store.exists()


def test_table_cells_and_limit_are_checked_before_the_build():
    """``table --cells`` (Post from the built table) is checked before the build; --limit
    is a budget of the exports only, so a tiny --budget without --dot/--export builds."""
    code, out, err = cli("table", SECTION6, "--agent", "1", "--cells", "3,4")
    assert_one_line_error(code, out, err, "table", "--cells")
    code, out, err = cli("table", SECTION6, "--agent", "1", "--cells", "3,4", "99,0")
    assert "outside the grid" in assert_one_line_error(code, out, err, "table", "--cells")
    code, out, err = cli("table", SECTION6, "--agent", "1", "--cells", "3,4", "5,6", "--store", "x")
    assert_one_line_error(code, out, err, "table", "--cells")
    code, out, _ = cli("table", SECTION6, "--agent", "1", "--budget", "0.001", "--quiet")
    assert code == 0 and "27,879,200 transitions" in out


@pytest.mark.parametrize(
    "args, name, fragment",
    [
        (("--m", "3..1"), "--m", "the range 3..1 is empty"),
        (("--m", ""), "--m", "expected a range like 1..4"),
        (("--m", "1,,2"), "--m", "expected a range like 1..4"),
        (("--m", "2,2"), "--m", "m = 2 is given twice"),
        (("--m", "0"), "--m", "each m must be in 1..16"),
        (("--dmax", "-1/2"), "--dmax", "is written --dmax=-1/2"),
        (("--budget", "-inf"), "--budget", "is written --budget=-inf"),
        (("--budget=nan",), "--budget", "must be in (0, 1e6]"),
        (("--plot", "/nonexistent-dir/x.png"), "--plot", "does not exist"),
        (("--dmax", "2/5,,1/2"), "--dmax", "comma-separated values"),
        (("--dmax", ","), "--dmax", "comma-separated values"),
        (("--lambda-low", "2/5,2/5"), "--lambda-low", "2/5 is given twice"),
        (("--plot", "."), "--plot", "is a directory"),
    ],
)
def test_study_bad_flags(args, name, fragment):
    code, out, err = cli("study", SECTION6, "--no-build", *args)
    assert fragment in assert_one_line_error(code, out, err, "study", name)


def test_study_plot_into_a_directory_named_png_writes_nothing(tmp_path):
    d = tmp_path / "d.png"
    d.mkdir()
    code, out, err = cli("study", SECTION6, "--no-build", "--json", "--plot", str(d))
    assert_one_line_error(code, out, err, "study", "--plot")
    assert list(d.iterdir()) == []


@pytest.mark.parametrize(
    "seconds, limit_s, factor, need",
    [
        (130.0, 600.0, 1.0, "0.22"),
        (130.0, 6.0, 0.01, "0.22"),
        (0.01, 6e-4, 1e-6, "1.7e-05"),
        (600.0, 600.0, 1.0, "1"),
    ],
)
def test_time_refusal_names_the_least_sufficient_factor(seconds, limit_s, factor, need):
    """The factor a time refusal suggests is the estimate over the unscaled budget, rounded
    up to two digits: never below what the build needs."""
    exc = ResourceRefusal.time("the table", seconds, limit_s).for_budget("--budget", factor)
    msg = str(exc)
    assert f"--budget {need} would allow it; got {factor:g}" in msg, msg
    assert float(need) * limit_s / factor >= seconds * (1 - 1e-12)
    assert " 0.0 min" not in msg  # short durations in seconds
