"""Every verify bounded in time, every obligation listed (issue 24 item 5, review round 3).

* A run whose budget ends early lists *every* obligation id a full run lists, the ones it
  did not reach unknown with the reason "time budget of X s" (per agent: the same id set;
  by class: every id of the full run resolves through ``Certificate.obligation``).  A
  budget only weakens: a status is the full run's, or unknown, or passed where the full run
  proved (the workspace check samples what it could not count); never another refutation.
* The design's derivation runs under the same clock (:func:`symabs.theory.design.constants`):
  the certificates stop when it is spent; a declared constant's ``bounds.<i>.*`` become
  unknown, an omitted one ends verify with exit 3 (:class:`DesignOutOfTime`).
* The clock counts CPU time (docs/spec.md "Time budget"): sleeping spends nothing.

No timed assertion: budgets here are spent (or not) by construction.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.certify import budget
from symabs.certify.budget import Clock
from symabs.certify.verify import agent_kinds, verify
from symabs.core.status import Status
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import DesignOutOfTime, constants, design

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ["line1d.toml", "paper_section6.toml", "example22_sat.toml"]
#: by class: two explicit examples and a [network] spec (refuted for agents 2, 7, 12, 17)
BY_CLASS = [*EXAMPLES[:2], "../tests/specs/by_class/repulsion20_network.toml"]
SPENT_RE = "time budget of"

_FULL: dict[tuple[str, bool], dict[str, Status]] = {}


def _statuses(cert) -> dict[str, Status]:
    return {o.id: o.status for o in cert.obligations}


def _full(name: str, by_class: bool) -> dict[str, Status]:
    """The statuses of a run without a budget (computed once per example and mode)."""
    key = (name, by_class)
    if key not in _FULL:
        spec = load_spec(ROOT / "examples" / name)
        cert = verify(spec, by_class=by_class, samples=4, steps=4, time_budget=None)
        _FULL[key] = _statuses(cert)
    return _FULL[key]


def _weaker_or_equal(got: Status, full: Status) -> bool:
    """A budget may leave an obligation unknown, or passed (sampled) where counting proved
    it; it never changes a refutation or makes one."""
    if got is full or got is Status.UNKNOWN:
        return True
    return got is Status.PASSED and full is Status.PROVED


@pytest.mark.slow
@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    name=st.sampled_from(EXAMPLES),
    seconds=st.one_of(st.just(1e-300), st.floats(1e-6, 0.4)),
)
def test_a_budget_lists_every_obligation_per_agent(name: str, seconds: float) -> None:
    """Per agent: the same ids as the full run, each as strong or weaker."""
    full = _full(name, False)
    spec = load_spec(ROOT / "examples" / name)
    cert = verify(spec, by_class=False, samples=4, steps=4, time_budget=seconds)
    got = _statuses(cert)
    assert set(got) == set(full), (set(full) - set(got), set(got) - set(full))
    for oid, st_ in got.items():
        assert _weaker_or_equal(st_, full[oid]), (oid, st_, full[oid])
    for o in cert.obligations:
        if o.method == "budget":
            assert o.status is Status.UNKNOWN and SPENT_RE in o.detail, o
            assert o.budget == f"{seconds:g} s total"


@pytest.mark.slow
@settings(max_examples=9, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(BY_CLASS), seconds=st.one_of(st.just(1e-300), st.floats(1e-6, 0.3)))
def test_a_budget_lists_every_obligation_by_class(name: str, seconds: float) -> None:
    """By class: every id of the full run is answered (its class's obligation, or
    ``network.unchecked`` for agents not compared in time), as strong or weaker."""
    full = _full(name, True)
    spec = load_spec(ROOT / "examples" / name)
    cert = verify(spec, by_class=True, samples=4, steps=4, time_budget=seconds)
    for oid, st_ in full.items():
        o = cert.obligation(oid)
        assert _weaker_or_equal(o.status, st_), (oid, o.status, st_)


@pytest.mark.parametrize("zeta", ["theorem", "corollary", "corollary-paper", "optimal"])
def test_the_spent_per_agent_ids_are_the_checked_ones(zeta: str) -> None:
    """agent_kinds (the one list) names exactly what a checked agent states, in order, for
    every planning profile (zeta:selection, zeta:selection:2, the optimal one)."""
    text = (ROOT / "examples" / "paper_section6.toml").read_text()
    text = text.replace('zeta = "theorem"', f'zeta = "{zeta}"', 1)
    cert = verify(parse_spec(text), falsify=False, by_class=False)
    D = cert.design
    for i in D.agents:
        stated = [o.id for o in cert.obligations if o.agent == i and o.id.startswith("agent.")]
        stated = [s for s in stated if not s.endswith((".workspace", ".falsifier"))]
        assert stated == [k for k, _ in agent_kinds(D, i)]
        labels = {o.id: o.label for o in cert.obligations}
        assert all(labels[k] == lab for k, lab in agent_kinds(D, i))


def test_line1d_spent_lists_58_like_the_full_run() -> None:
    """The reviewer's case: ``--time-budget 1e-300 --json`` listed 38 of the 58 ids."""
    path = str(ROOT / "examples" / "line1d.toml")
    code, out, _ = cli("verify", path, "--time-budget", "1e-300", "--json", "--quiet")
    assert code == 3
    spent = {o["id"]: o for o in json.loads(out)["obligations"]}
    code, out, _ = cli("verify", path, "--time-budget", "0", "--json", "--quiet")
    assert code in (0, 1, 3)
    assert set(spent) == {o["id"] for o in json.loads(out)["obligations"]}
    assert len(spent) == 58
    assert spent["agent.3.tube"]["status"] == "unknown"
    assert "time budget of 1e-300 s" in spent["agent.3.tube"]["detail"]


# -- the design's derivation under the clock -------------------------------------------------


class _After:
    """A clock whose budget is spent after ``n`` questions (deterministic, no timing)."""

    seconds = 1.0

    def __init__(self, n: int) -> None:
        self.n = n

    def expired(self) -> bool:
        self.n -= 1
        return self.n < 0

    def note(self, what: str) -> None:
        pass

    def describe(self) -> str:
        return "the verify time budget of 1 s"


def _degrees_spec(top: int, declared: bool = True) -> str:
    """An explicit spec where agent k has k neighbours (k = 0..top), m = 1: the reviewer's
    degrees 0..200 network in small."""
    n = top + 1
    rows = []
    for k in range(n):
        nb = [str(j + 1) for j in range(k)] if k else []
        dyn = f"sat(({' + '.join(f'x{j}' for j in nb)})/{k} - x{k + 1}, 10)" if k else "0"
        rows.append(f'{k + 1} = {{ neighbors = [{", ".join(nb)}], dynamics = "{dyn}" }}')
    bounds = "M = 10\nL1 = 1\nL2 = 1\nvmax = 5" if declared else "vmax = 5"
    return (
        "[system]\ndimension = 2\nworkspace = [[-10, 10], [-10, 10]]\n\n[agents]\n"
        + "\n".join(rows)
        + f'\n\n[bounds]\n{bounds}\n\n[design]\nm = 1\nlambda_low = "2/5"\n'
        'lambda_high = "9/10"\ncbar = "1/2"\n'
    )


def test_declared_constants_survive_a_spent_clock() -> None:
    spec = parse_spec(_degrees_spec(8))
    c = constants(spec, _After(3))
    assert len(c.certified) == 3 and c.unchecked == 6
    assert c.certified_max("M") is None  # no maximum over what was not certified
    assert c.M == 10 and c.source["M"] == "declared"
    assert constants(spec).unchecked == 0


def test_a_spent_design_leaves_the_bounds_unknown() -> None:
    spec = parse_spec(_degrees_spec(8))
    cert = verify(spec, falsify=False, by_class=False, clock=Clock(1e-300))
    assert int(cert.exit_code) == 3
    assert cert.design.constants.unchecked == 9  # every agent (agent 1: f = 0)
    for k in ("M", "L1", "L2"):
        o = cert.obligation(f"bounds.5.{k}")
        assert o.status is Status.UNKNOWN and o.method == "budget"


def test_what_the_design_certified_is_used_after_the_budget() -> None:
    """The design's certificates decide ``bounds.<i>.*`` for free, also once the budget is
    spent; the agents it did not reach stay unknown."""
    spec = parse_spec(_degrees_spec(8))
    D = design(spec, clock=_After(4))  # agents 1..4 certified
    cert = verify(spec, falsify=False, by_class=False, derived=D, clock=Clock(1e-300))
    for i in ("1", "4"):
        o = cert.obligation(f"bounds.{i}.L1")
        assert o.status is Status.PROVED and o.method == "calculus", o
    for i in ("5", "9"):
        assert cert.obligation(f"bounds.{i}.L1").method == "budget"
    assert cert.obligation("bounds").status is Status.UNKNOWN


def test_an_omitted_constant_out_of_time_is_exit_3() -> None:
    text = _degrees_spec(6, declared=False)
    with pytest.raises(DesignOutOfTime) as err:
        design(parse_spec(text), clock=_After(2))
    assert err.value.field == "bounds.M" and err.value.label == "dynamics:bound"
    assert (err.value.done, err.value.total) == (2, 7)
    assert design(parse_spec(text)).constants.source["M"] == "certified"


def test_cli_an_omitted_constant_out_of_time(tmp_path) -> None:
    p = tmp_path / "omitted.toml"
    p.write_text(_degrees_spec(6, declared=False))
    code, out, err = cli("verify", str(p), "--time-budget", "1e-300", "--json", "--quiet")
    assert code == 3, err
    js = json.loads(out)
    assert not js["ok"] and js["time_budget_s"] == 1e-300
    (o,) = js["obligations"]
    assert o["id"] == "bounds.M" and o["status"] == "unknown" and "time budget" in o["detail"]
    code, out, err = cli("verify", str(p), "--time-budget", "1e-300", "--quiet")
    assert code == 3 and "bounds.M" in out and "raise --time-budget" in out


# -- the text report groups many rows ---------------------------------------------------------


def test_the_text_report_groups_what_the_json_lists(tmp_path) -> None:
    ring = tmp_path / "ring.toml"
    code, _, err = cli("generate", "ring", "--agents", "40", "--out", str(ring))
    assert code == 0, err
    args = ("verify", str(ring), "--time-budget", "1e-300", "--quiet", "--no-falsify", "--by-class")
    code, out, _ = cli(*args, "--json")
    assert code == 3
    every = json.loads(out)["obligations"]
    assert len(every) > 200  # 40 classes, 9 obligations each and more
    code, out, _ = cli(*args)
    assert code == 3
    lines = out.splitlines()
    assert len(lines) < 80, len(lines)
    row = next(x for x in lines if "agent.<i>.planning" in x)
    assert " 40 " in row and "time budget of 1e-300 s spent" in row and "agent.1.planning" in row
    assert any("smaller classes (--wide or --json lists them all)" in x for x in lines)
    code, out, _ = cli(*args, "--wide")
    assert sum("planning:condition" in x for x in out.splitlines()) == 40


# -- the clock: CPU time of this process, a wall-time stop for starved runs --------------------


class _FakeTime:
    """Stands for :mod:`time` in symabs.certify.budget: CPU and wall seconds set by the test."""

    def __init__(self) -> None:
        self.cpu, self.wallclock = 0.0, 0.0

    def process_time(self) -> float:
        return self.cpu

    def perf_counter(self) -> float:
        return self.wallclock


def test_the_clock_counts_cpu_time_not_sleep(monkeypatch) -> None:
    fake = _FakeTime()
    monkeypatch.setattr(budget, "time", fake)
    c = Clock(0.05)
    fake.wallclock += 0.15  # a sleep: wall time passes, no CPU spent, so the budget is not
    assert not c.expired() and c.wall() == 0.15 and c.elapsed() == 0.0
    fake.cpu += 0.05
    assert c.expired() and c.remaining() == 0.0


def test_the_clock_stops_a_starved_run(monkeypatch) -> None:
    fake = _FakeTime()
    monkeypatch.setattr(budget, "time", fake)
    monkeypatch.setattr(budget, "WALL_FACTOR", 1.0)
    c = Clock(0.05)
    fake.wallclock += 0.1
    assert c.expired() and c.remaining() == 0.0
