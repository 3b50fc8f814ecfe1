"""Results you can read (issue 26 item 2): one-line reprs, HTML summaries, pandas tables.

Every result and model object's ``repr`` is one line of at most 200 characters that starts
with its class name (not the default ``<... object at 0x...>`` nor a dataclass dump of every
field: ``repr(certificate)`` was 33,706 characters); ``_repr_html_`` is an HTML table;
``to_pandas()`` has one row per obligation / study row, or says which extra installs pandas.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from symabs.apps.main_job import JobReport
from symabs.apps.planner import load_plan_spec, plan
from symabs.apps.reach import run_scenario
from symabs.apps.study import study
from symabs.certify.verify import verify
from symabs.core.display import MAX_REPR, count_str, one_line
from symabs.engine.store import StoreBuild
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import parse_spec

ROOT = Path(__file__).resolve().parent.parent

# 4 agents on a line, tanh coupling, 1-D (the reproducer plan_1d_crash.toml), planned for agent 2
LINE_TEXT = (
    (Path(__file__).resolve().parent / "specs" / "plan_1d_crash.toml")
    .read_text()
    .replace("horizon = 1\n", 'horizon = 1\nplan_agent = "2"\n', 1)
)


def _synthesis():
    """The synthesis of the 1-D safe-forever example (about a second)."""
    import symabs
    from symabs.apps.synthesis_loop import simulate

    spec, tasks = load_plan_spec(ROOT / "examples" / "synthesis_1d_safe.toml")
    cert = verify(spec, falsify=False)
    res = symabs.synthesize(cert, tasks)
    formula = symabs.parse_ltl("F a & G !b & (a U c)", ["a", "b", "c"])
    return {
        "SynthesisResult": res,
        "AgentSynthesis": next(iter(res.agents.values())),
        "AgentController": next(iter(res.controllers.values())),
        "SimulationResult": simulate(cert, tasks, res.header, res.controllers),
        "Formula": formula,
        "DFA": symabs.to_dfa(formula),
    }


def _network(where):
    """A [network] spec of 2,000 agents (a random geometric graph by ``symabs generate``)."""
    from inprocess import cli

    from symabs.spec.parse import load_spec

    out = where / "rgg.toml"
    code, _, err = cli("generate", "rgg", "--agents", "2000", "--out", str(out))
    assert code == 0, err
    return load_spec(out).network


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    path = tmp_path_factory.mktemp("reprs") / "line.toml"
    path.write_text(LINE_TEXT)
    spec, tasks = load_plan_spec(path)
    cert = verify(spec, falsify=False)
    ab = AgentAbstraction(cert.design, "1")
    post = ab.post([[3], [5]])
    tt = ab.table()
    pr = plan(cert, tasks)
    sc = run_scenario(cert.design, {i: AgentAbstraction(cert.design, i) for i in spec.agents})
    wrong = verify(parse_spec(LINE_TEXT.replace('L1 = "3/2"', 'L1 = "1/2"')), falsify=False)
    return {
        "Spec": spec,
        "Certificate": cert,
        "Certificate (refuted)": wrong,
        "Obligation": cert.obligations[0],
        "Design": cert.design,
        "AgentDesign": cert.design.agents["1"],
        "AgentAbstraction": ab,
        "PostResult": post,
        "TransitionTable": tt,
        "PlanResult": pr,
        "AgentOutcome": next(iter(pr.agents.values())),
        "StepResult": pr.steps[0].result,
        "ScenarioResult": sc,
        "Reach": next(iter({**sc.reach, **sc.dependent}.values())),
        "Study": study(spec, [1, 2], build=False),
        "JobReport": JobReport({"ok": cert.ok}, cert),
        "PatternTable": tt.patterns,
        "Expression": spec.agents["2"].dynamics,
        "Agent": spec.agents["2"],
        "Scenario": spec.scenario,
        "Tasks": tasks,
        "AgentClasses": cert.design.classes(),
        "ReferenceSystem": ab.ref,
        "Dynamics": ab.ref.dyn,
        "TheoremBounds": cert.design.bounds,
        "Constants": cert.design.constants,
        "Zeta": cert.design.agents["1"].zeta,
        "Network": _network(tmp_path_factory.mktemp("net")),
        **_synthesis(),
        "StoreBuild": StoreBuild("line.zarr", [{"agents": ["1", "4"]}], 1.5, "threads"),
    }


NAMES = [
    "Spec",
    "Certificate",
    "Certificate (refuted)",
    "Obligation",
    "Design",
    "AgentDesign",
    "AgentAbstraction",
    "PostResult",
    "TransitionTable",
    "PlanResult",
    "AgentOutcome",
    "StepResult",
    "ScenarioResult",
    "Reach",
    "Study",
    "JobReport",
    "PatternTable",
    "StoreBuild",
    "Expression",
    "Agent",
    "Scenario",
    "Tasks",
    "AgentClasses",
    "ReferenceSystem",
    "Dynamics",
    "TheoremBounds",
    "Constants",
    "Zeta",
    "Network",
    "SynthesisResult",
    "AgentSynthesis",
    "AgentController",
    "SimulationResult",
    "Formula",
    "DFA",
]


@pytest.mark.parametrize("name", NAMES)
def test_every_repr_is_one_line_of_at_most_200(objects, name):
    r = repr(objects[name])
    assert "\n" not in r and len(r) <= MAX_REPR, r
    assert r.startswith(type(objects[name]).__name__ + "("), r
    assert " object at 0x" not in r


def test_reprs_say_what_matters(objects):
    assert "theorem 5.1" in repr(objects["Certificate"])
    assert "root causes bounds.1.L1" in repr(objects["Certificate (refuted)"])
    assert "(own proved)" in repr(objects["Certificate (refuted)"].obligation("agent.1.tube"))
    assert "149,769 configurations" in repr(objects["AgentAbstraction"])  # 387^2
    t = objects["TransitionTable"]
    assert f"{t.transitions:,} transitions" in repr(t)
    pr = objects["PlanResult"]
    assert repr(pr).startswith("PlanResult(") and "4 agents: " in repr(pr)
    assert f"{len(pr.steps)} of {pr.horizon} steps" in repr(pr)


@pytest.mark.parametrize(
    "name",
    ["Spec", "Certificate", "Design", "AgentAbstraction", "PostResult", "TransitionTable"]
    + ["PlanResult", "Study"],
)
def test_html_summaries(objects, name):
    h = objects[name]._repr_html_()
    assert h.startswith("<table><caption>") and h.endswith("</table>")
    assert "<script" not in h


def test_html_is_escaped():
    from symabs.core.display import html_summary

    assert "&lt;b&gt;" in html_summary("t", [("k", "<b>")])


def test_to_pandas(objects):
    pd = pytest.importorskip("pandas")
    cert = objects["Certificate (refuted)"]
    df = cert.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == len(cert.obligations)
    assert {"id", "status", "own_status", "margin"} <= set(df.columns)
    rows = objects["Study"].to_pandas()
    assert list(rows["m"]) == [1, 2]


def test_to_pandas_without_pandas_says_which_extra(objects, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` raises ImportError
    for obj in (objects["Certificate"], objects["Study"]):
        with pytest.raises(ModuleNotFoundError, match=r"symabs\[pandas\]"):
            obj.to_pandas()


@given(st.text(max_size=600), st.lists(st.text(max_size=80), max_size=10))
def test_one_line_is_one_line(name, parts):
    r = one_line(name[:50], parts)
    assert "\n" not in r.replace(name[:50], "") or "\n" in name[:50]
    assert len(r) <= MAX_REPR or len(name[:50]) + 6 > MAX_REPR


def test_huge_counts_do_not_overflow():
    assert count_str(387**80).startswith("~")
    assert count_str(149_769) == "149,769"
