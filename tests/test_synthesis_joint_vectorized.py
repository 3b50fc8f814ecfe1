"""The vectorised joint search (symabs.synthesis.joint, issue 25 item 3) against the
per-state search it replaced, kept here verbatim as the independent oracle (a Python loop per
joint state, itertools.product per state): on the joint tests' specs and on hypothesis cases
(random goal and band boxes, task kinds, horizons and budgets), every call of
``plan_joint`` / ``plan_joint_lasso`` that synthesis makes is repeated with the oracle, and
the status (found / infeasible / budget / unsupported), the plans (cells, automaton states,
lassos), the layer sizes and the product's size must agree.  Plus the product order of
``_Space.product`` against itertools.product, and the early refusal's reason (the estimate)."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from symabs.certify.verify import verify
from symabs.engine.transys import AgentAbstraction
from symabs.model.cells import Grid
from symabs.spec.parse import parse_spec
from symabs.spec.tasks import SynthesisMode, parse_tasks
from symabs.synthesis import joint, run
from symabs.synthesis.cooperative import Known, Labeler
from symabs.synthesis.joint import JointPlan, joint_estimate
from symabs.synthesis.lasso import Clock, Lasso, find_lasso
from symabs.synthesis.objectives import Acceptance, TaskAutomaton
from symabs.synthesis.synthesize import synthesize
from tests.test_synthesis_joint import SPEC, TRIPLE

# -- the oracle: the per-state joint search (symabs/synthesis/joint.py before issue 25 item 3)

JOINT_ACCEPTANCE = (Acceptance.REACH, Acceptance.SAFE)
JointState = tuple[tuple[int, ...], tuple[int, ...], tuple[bool, ...]]
_Post = tuple[tuple[int, ...], tuple[bool, ...]]


def oracle_plan_joint(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, list[int]],
    start: Mapping[str, Sequence[int]],
    known: Known,
    K: int,
    budget: int = 200_000,
) -> JointPlan:
    """The joint plan of the component ``members`` (module docstring).  ``labelers[a](t,
    flat own cell)`` gives (labels, allowed) of task agent a with its members' cells read
    from ``current`` (which this function fills for each joint state)."""
    bad = [a for a, aut in automata.items() if aut.acceptance not in JOINT_ACCEPTANCE]
    if bad:
        return JointPlan(
            "unsupported", {}, {}, [], f"joint plans take reach and safe tasks only: {bad}"
        )
    grid = abs_[members[0]].grid
    tasks = list(automata)
    s0 = (
        tuple(int(grid.ravel(np.asarray(start[a]))) for a in members),
        tuple(automata[a].initial for a in tasks),
        tuple(False for _ in tasks),
    )
    frontier: dict[JointState, JointState | None] = {s0: None}  # state -> its parent
    layers: list[dict[JointState, tuple[JointState | None, _Post]]] = []
    for t in range(K + 1):
        alive: dict[JointState, tuple[JointState | None, _Post]] = {}
        for state, parent in frontier.items():
            nxt = _check(state, t, members, tasks, automata, labelers, current, grid)
            if nxt is not None:
                alive[state] = (parent, nxt)
        layers.append(alive)
        if t == K:
            break
        succ = _successors(abs_, members, alive, known, t, grid)
        layer = _next_layer(alive, succ, t, budget, [len(x) for x in layers])
        if isinstance(layer, JointPlan):
            return layer  # refused on the budget
        frontier = layer
    return _extract(layers, K, members, automata, grid)


def _next_layer(
    alive: Mapping[JointState, tuple[JointState | None, _Post]],
    succ: Mapping[JointState, Sequence[Sequence[int]]],
    t: int,
    budget: int,
    sizes: list[int],
) -> dict[JointState, JointState | None] | JointPlan:
    """The joint states of step t + 1 (each with its first parent), or the refusal when
    the layer would exceed ``budget`` (its size estimated before the products are listed)."""
    count = sum(int(np.prod([len(p) for p in per], dtype=np.float64)) for per in succ.values())
    if count > budget:
        why = f"about {count:,} joint successors at step {t + 1}, above {budget:,}"
        return JointPlan("budget", {}, {}, sizes, why)
    new: dict[JointState, JointState | None] = {}
    for state, (_parent, (qs, done)) in alive.items():
        for cells in itertools.product(*succ[state]):
            new.setdefault((cells, qs, done), state)
        if len(new) > budget:
            why = f"a layer of more than {budget:,} joint states at step {t + 1}"
            return JointPlan("budget", {}, {}, sizes, why)
    return new


def _extract(
    layers: Sequence[Mapping[JointState, tuple[JointState | None, _Post]]],
    K: int,
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    grid: Grid,
) -> JointPlan:
    """The least accepting joint state of step K and its path back (found), or infeasible
    when no joint state of step K accomplishes every reach task (exhaustive)."""
    tasks = list(automata)
    sizes = [len(x) for x in layers]
    final = [
        s
        for s, (_, (_, done)) in layers[K].items()
        if all(
            d or automata[a].acceptance is Acceptance.SAFE for a, d in zip(tasks, done, strict=True)
        )
    ]
    if len(layers) < K + 1 or not final:
        return JointPlan(
            "infeasible", {}, {}, sizes, "no joint path within the horizon (exhaustive)"
        )
    path = [min(final)]
    for t in range(K, 0, -1):
        parent = layers[t][path[-1]][0]
        assert parent is not None  # only the initial state (t = 0) has none
        path.append(parent)
    path.reverse()
    planned = {
        a: [grid.unravel(np.array(s[0][k])).tolist() for s in path] for k, a in enumerate(members)
    }
    states = {a: [s[1][k] for s in path] for k, a in enumerate(tasks)}
    return JointPlan("found", planned, states, sizes)


def _check(state, t, members, tasks, automata, labelers, current, grid):
    """(post automaton states, accomplished flags) of a joint state, or None when a
    configuration is not allowed or a safe task fails."""
    cells, qs, done = state
    for k, a in enumerate(members):
        current[a] = grid.unravel(np.array(cells[k])).tolist()
    out_q, out_d = [], []
    for k, a in enumerate(tasks):
        own = cells[members.index(a)]
        lab, ok = labelers[a](t, np.array([own]))
        if not ok[0]:
            return None
        aut = automata[a]
        p = int(aut.delta[qs[k], int(lab[0])])
        acc = p in aut.accepting
        if aut.acceptance is Acceptance.SAFE and not acc:
            return None
        out_q.append(p)
        out_d.append(done[k] or acc)
    return tuple(out_q), tuple(out_d)


def _successors(abs_, members, alive, known, t, grid):
    """Per joint state, each agent's next cells (the joint successors are their product)."""
    states = list(alive)
    per_agent = []
    for a in members:
        ab = abs_[a]
        cfg = np.empty((len(states), ab.n_members, grid.dimension), dtype=np.int64)
        for r, (cells, _, _) in enumerate(states):
            for m, b in enumerate(ab.order):
                flat = cells[members.index(b)] if b in members else None
                cfg[r, m] = grid.unravel(np.array(flat)) if flat is not None else known[b][t]
        posts = ab.posts(cfg)[0] if len(states) else []
        per_agent.append([[int(grid.ravel(np.asarray(c))) for c in p] for p in posts])
    return {s: [per_agent[k][r] for k in range(len(members))] for r, s in enumerate(states)}


def oracle_plan_joint_lasso(
    abs_: Mapping[str, AgentAbstraction],
    members: Sequence[str],
    automata: Mapping[str, TaskAutomaton],
    labelers: Mapping[str, Labeler],
    current: dict[str, list[int]],
    start: Mapping[str, Sequence[int]],
    outside: Mapping[str, Lasso],
    K: int,
    budget: int = 200_000,
) -> JointPlan:
    """A joint lasso of the component ``members`` (module docstring); ``outside`` the lassos
    of the agents outside it that its members see, ``labelers`` read them at the phase."""
    clock = Clock.of(list(outside.values()))
    grid = abs_[members[0]].grid
    tasks = list(automata)
    s0 = (
        tuple(int(grid.ravel(np.asarray(start[a]))) for a in members),
        tuple(automata[a].initial for a in tasks),
        tuple(False for _ in tasks),
    )
    index: dict[tuple[int, JointState], int] = {(0, s0): 0}
    posts: dict[int, _Post | None] = {}
    succ: dict[int, list[int]] = {}
    pending: dict[int, list[JointState]] = {0: [s0]}
    while pending:
        p = min(pending)
        batch = pending.pop(p)
        alive = {}
        for state in batch:
            got = _check(state, p, members, tasks, automata, labelers, current, grid)
            posts[index[(p, state)]] = got
            if got is not None:
                alive[state] = (None, got)
        nxt = _successors(abs_, members, alive, outside, p, grid)
        q = clock.next(p)
        for state, (_, (qs, done)) in alive.items():
            out = []
            for cells in itertools.product(*nxt[state]):
                key = (q, (cells, qs, done))
                if key not in index:
                    index[key] = len(index)
                    pending.setdefault(q, []).append(key[1])
                    if len(index) > budget:
                        bound = grid.n_cells ** len(members) * clock.n_phases
                        why = (
                            f"more than {budget:,} joint states (at most {bound:,} joint cells "
                            f"x phases, times the automaton states)"
                        )
                        return JointPlan("budget", {}, {}, [len(index)], why)
                out.append(index[key])
            succ[index[(p, state)]] = out
    return _joint_lasso(index, posts, succ, members, automata, grid, clock, K)


def _joint_lasso(index, posts, succ, members, automata, grid, clock, K) -> JointPlan:
    """The lasso search on the built joint product, and the members' cells from it."""
    tasks = list(automata)
    n = len(index)
    nodes: list[tuple[int, JointState]] = list(index)  # in insertion order: node k at k
    deg = np.array([len(succ.get(k, ())) for k in range(n)], dtype=np.int64)
    indptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    idx = np.array([w for k in range(n) for w in succ.get(k, ())], dtype=np.int64)
    base = np.array([posts.get(k) is not None for k in range(n)], dtype=bool)
    core = base.copy()
    buchi = []
    for j, a in enumerate(tasks):
        aut = automata[a]
        acc = np.zeros(n, dtype=bool)
        for k in range(n):
            got = posts.get(k)
            if got is not None:
                acc[k] = got[0][j] in aut.accepting
        if aut.acceptance is Acceptance.CO_BUCHI:
            core &= acc
        elif aut.acceptance is Acceptance.REACH:
            core &= np.array([bool(posts.get(k) and posts[k][1][j]) for k in range(n)])
        elif aut.acceptance is Acceptance.BUCHI:
            buchi.append(acc)
    found = find_lasso(indptr, idx, base, core, buchi, 0)
    if found is None:
        why = f"no joint lasso satisfies every task on the product of {n:,} states (exhaustive)"
        return JointPlan("infeasible", {}, {}, [n], why, None, (n, len(idx)))
    prefix, cycle = found
    run = [nodes[k] for k in prefix + cycle]
    assert all(p == clock.phase(t) for t, (p, _) in enumerate(run))  # time-consistent
    lassos = {}
    for m, a in enumerate(members):
        cells = [tuple(int(v) for v in grid.unravel(np.array(s[0][m]))) for _, s in run]
        lassos[a] = Lasso(tuple(cells[: len(prefix)]), tuple(cells[len(prefix) :]))
    planned = {a: x.unrolled(K) for a, x in lassos.items()}
    states = {a: [s[1][j] for _, s in run] for j, a in enumerate(tasks)}
    return JointPlan("found", planned, states, [n], "", lassos, (n, len(idx)))


# -- the comparison: every joint call of a synthesis run, made twice -------------------------


def _same(new: JointPlan, old: JointPlan) -> None:
    assert new.status == old.status, (new.reason, old.reason)
    if new.status in ("found", "infeasible"):
        assert new.layers == old.layers
        assert new.product == old.product
    assert new.cells == old.cells
    assert new.automaton_states == old.automaton_states
    assert new.lassos == old.lassos


@pytest.fixture
def twice(monkeypatch):
    """Run synthesis with both searches on every joint call; the calls' statuses."""
    seen: list[str] = []

    def wrap(new, old):
        def both(*args, **kw):
            got = new(*args, **kw)
            _same(got, old(*args, **kw))
            seen.append(got.status)
            return got

        return both

    monkeypatch.setattr(run, "plan_joint", wrap(joint.plan_joint, oracle_plan_joint))
    monkeypatch.setattr(
        run, "plan_joint_lasso", wrap(joint.plan_joint_lasso, oracle_plan_joint_lasso)
    )
    return seen


@pytest.fixture(scope="module")
def pair():
    spec = parse_spec(SPEC, "pair.toml")
    return spec, verify(spec, falsify=False)


def _tasks(spec, raw):
    return parse_tasks(raw, list(spec.agents), 1, spec.system.workspace)


@pytest.mark.parametrize(
    "raw, K",
    [
        ({"regions": {"g": {"box": [[9, 10]]}}, "1": {"reach": "g"}}, 8),
        ({"regions": {"g": {"box": [[2, 3]]}}, "1": {"reach": "g"}}, 8),  # found far away
        ({"regions": {"g": {"box": [[2, 3]]}}, "1": {"reach": "g"}}, 3),  # infeasible
        (
            {
                "regions": {"g": {"box": [[9, 10]]}, "h": {"box": [[11, 12]]}},
                "1": {"patrol": ["g", "h"]},
            },
            4,
        ),
        ({"regions": {"band": {"box": [[6, 14]]}}, "1": {"safe": "band"}}, 4),
        (
            {
                "regions": {"band": {"box": [[6, 14]]}},
                "1": {"safe": "band"},
                "2": {"reach_and_stay": "band"},
            },
            4,
        ),
    ],
)
@pytest.mark.parametrize("packed", [True, False])
def test_the_joint_tests_cases_agree_with_the_oracle(pair, twice, monkeypatch, raw, K, packed):
    """Packed int64 keys, and byte keys (the path of joint state spaces above 2^62)."""
    if not packed:
        monkeypatch.setattr(joint, "PACKED", 0)
    spec, cert = pair
    synthesize(cert, _tasks(spec, raw), horizon=K)
    assert twice  # the cycle {1, 2} was planned jointly


@pytest.mark.parametrize("packed", [True, False])
def test_a_joint_lasso_with_a_beacon_agrees_with_the_oracle(twice, monkeypatch, packed):
    """Also with byte keys (the path of joint state spaces above 2^62)."""
    if not packed:
        monkeypatch.setattr(joint, "PACKED", 0)
    spec = parse_spec(TRIPLE, "triple.toml")
    cert = verify(spec, falsify=False)
    raw = {
        "regions": {"band": {"box": [[6, 14]]}},
        "1": {"safe": "band"},
        "2": {"reach_and_stay": "band"},
    }
    synthesize(cert, _tasks(spec, raw))
    assert twice == ["found"]


KINDS = ("reach", "safe", "reach_and_stay", "patrol", "reach_avoid")


def _raw(kind: str, lo: int, w: int, lo2: int) -> dict:
    regions = {"g": {"box": [[lo, lo + w]]}, "h": {"box": [[lo2, lo2 + w]]}}
    task = {
        "reach": {"reach": "g"},
        "safe": {"safe": "g"},
        "reach_and_stay": {"reach_and_stay": "g"},
        "patrol": {"patrol": ["g", "h"]},
        "reach_avoid": {"reach": "g", "avoid": "h"},
    }[kind]
    return {"regions": regions, "1": task}


@pytest.mark.slow
@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@example(kind="reach", lo=9, w=1, lo2=11, K=8, budget=200_000, mode=SynthesisMode.AUTO)  # found
@example(
    kind="reach", lo=2, w=1, lo2=11, K=3, budget=200_000, mode=SynthesisMode.AUTO
)  # infeasible within K = 3
@example(
    kind="patrol", lo=9, w=1, lo2=11, K=4, budget=30, mode=SynthesisMode.AUTO
)  # a lasso above the budget
@example(kind="safe", lo=6, w=8, lo2=11, K=4, budget=30, mode=SynthesisMode.COOPERATIVE)
@given(
    kind=st.sampled_from(KINDS),
    lo=st.integers(2, 15),
    w=st.integers(1, 6),
    lo2=st.integers(2, 15),
    K=st.integers(1, 6),
    budget=st.sampled_from([30, 300, 200_000]),
    mode=st.sampled_from([SynthesisMode.AUTO, SynthesisMode.COOPERATIVE]),
)
def test_hypothesis_cases_agree_with_the_oracle(pair, twice, kind, lo, w, lo2, K, budget, mode):
    """Random boxes, task kinds, horizons and budgets (the budget in both searches)."""
    spec, cert = pair
    twice.clear()
    new_j, new_l = joint.plan_joint, joint.plan_joint_lasso
    try:
        joint.plan_joint.__defaults__ = (budget,)
        joint.plan_joint_lasso.__defaults__ = (budget,)
        oracle_plan_joint.__defaults__ = (budget,)
        oracle_plan_joint_lasso.__defaults__ = (budget,)
        try:
            tasks = _tasks(spec, _raw(kind, lo, w, lo2))
        except Exception:  # an avoid box meeting the start, etc.: not this test's subject
            return
        synthesize(cert, tasks, mode, horizon=K)
    finally:
        for f in (new_j, new_l, oracle_plan_joint, oracle_plan_joint_lasso):
            f.__defaults__ = (200_000,)
    assert twice
    SEEN.update(twice)


SEEN: set[str] = set()


def test_the_hypothesis_cases_met_every_status():
    """Runs after the hypothesis cases (file order): they found, proved infeasible and
    refused on the budget, so the comparison covered each."""
    if SEEN:  # run alone (-k) it has nothing to check
        assert {"found", "infeasible", "budget"} <= SEEN, SEEN


def test_the_product_is_itertools_product_order():
    rng = np.random.default_rng(7)
    for _ in range(100):
        R, k = int(rng.integers(0, 6)), int(rng.integers(1, 4))
        per, lists = [], []
        for _a in range(k):
            c = rng.integers(0, 4, R)
            f = rng.integers(0, 100, int(c.sum()))
            s = np.cumsum(c) - c
            per.append((c, s, f))
            lists.append([f[s[r] : s[r] + c[r]].tolist() for r in range(R)])
        src, out = joint._Space.product(per)
        want = [(r, p) for r in range(R) for p in itertools.product(*[x[r] for x in lists])]
        assert [(int(a), tuple(map(int, b))) for a, b in zip(src, out, strict=True)] == want
        if R > 1:
            for r0, r1 in joint._Space.chunks(per, size=3):
                s2, o2 = joint._Space.product(per, (r0, r1))
                got = [(int(a) + r0, tuple(map(int, b))) for a, b in zip(s2, o2, strict=True)]
                assert got == [x for x in want if r0 <= x[0] < r1]


def test_the_estimate_is_the_product_of_the_state_spaces():
    g = Grid([0], [1], [7])
    assert joint_estimate(g, ["1", "2", "3"], {}, phases=2) == 7**3 * 2


def test_a_refused_joint_lasso_names_the_estimate(pair):
    """Above the budget the refusal is certain (the reachable states enumerated exceed it)
    and its reason gives the enumerated count and the upper bound."""
    spec, cert = pair
    raw = _raw("patrol", 9, 1, 11)
    old = joint.plan_joint_lasso.__defaults__
    joint.plan_joint_lasso.__defaults__ = (10,)
    try:
        res = synthesize(cert, _tasks(spec, raw), horizon=4)
    finally:
        joint.plan_joint_lasso.__defaults__ = old
    why = res.agents["1"].why
    n = cert.design.grid.n_cells
    assert "more than 10 joint states" in why and "reachable ones enumerated" in why
    assert f"{n**2 * 1 * 3:,}" in why or f"= {n:,}^2" in why


def test_one_state_with_more_successors_than_the_budget_is_refused_before_any_product(
    pair, monkeypatch
):
    """The successors of one joint state are distinct joint states, so a state with more of
    them than the budget is a certain refusal, decided before a product array is built (the
    20-agent formation's ring: 9^20 successors of its first state took 24 GB before)."""
    spec, cert = pair
    raw = _raw("patrol", 9, 1, 11)

    def no_product(*a, **k):
        raise AssertionError("a product array was built")

    monkeypatch.setattr(joint._Keys, "successors", no_product)
    old = joint.plan_joint_lasso.__defaults__
    joint.plan_joint_lasso.__defaults__ = (1,)
    try:
        res = synthesize(cert, _tasks(spec, raw), horizon=4)
    finally:
        joint.plan_joint_lasso.__defaults__ = old
    why = res.agents["1"].why
    assert "more than 1 joint states" in why and "one state's successors alone" in why
