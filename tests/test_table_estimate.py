"""The sampled time estimate of a pattern table (:mod:`symabs.engine.table_estimate`;
Definition 3.15 ``individual:ts``, the integration of Definition 3.4 ``reference:system``).

The formula (:func:`symabs.engine.offset_patterns.pattern_seconds`) assumes Section 6's
validated RK4 steps per pattern; a ring of 6 with dt = 10 on a wide grid
(``tests/specs/slow_dt10_ring6_wide.toml``) takes about 250 times as many, and was estimated
at 1.6 s.  The sample counts steps, not seconds, so these tests hold on every machine and
cache state: the trial steps are the same bit for bit on the numpy path and the compiled one.
The fixed case is agent 4's full table: 13,924,901 trial steps for its 4,031,380 orbits
(benchmarks/run.py --case table4full, the tiers' profile), 3.45 per orbit."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import symabs.engine.pattern_table as pattern_table
import symabs.engine.table_estimate as table_estimate
from symabs.core.errors import ResourceRefusal
from symabs.engine.offset_patterns import (
    offset_spans,
    pattern_offsets,
    pattern_seconds,
    realizable_patterns,
)
from symabs.engine.table_estimate import (
    PROBE_FROM_S,
    PROBE_STEPS,
    SAMPLE_FROM_S,
    SAMPLE_SIZES,
    SAMPLE_TRIALS,
    TableEstimate,
    estimate_table,
    sample_patterns,
)
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec, parse_spec
from symabs.theory.design import design

ROOT = Path(__file__).resolve().parent.parent
SECTION6 = ROOT / "examples/paper_section6.toml"
WIDE = ROOT / "tests/specs/slow_dt10_ring6_wide.toml"
MID = ROOT / "tests/specs/slow_dt10_ring6_mid.toml"
AGENT4_TRIALS, AGENT4_ORBITS = 13_924_901, 4_031_380


@pytest.fixture(scope="module")
def agent4():
    return AgentAbstraction(design(load_spec(SECTION6)), "4").integrator


@pytest.fixture(scope="module")
def wide():
    return AgentAbstraction(design(load_spec(WIDE)), "1")


def test_section6_agent4_sample_takes_the_full_tables_steps_per_orbit(agent4):
    formula = 127.7
    est = estimate_table(agent4, AGENT4_ORBITS, formula)
    assert est.sampled == sum(SAMPLE_SIZES) == 256
    full = AGENT4_TRIALS / AGENT4_ORBITS
    assert abs(est.trials_per_pattern - full) < 0.25 * full
    assert est.seconds == max(formula, est.sampled_s)
    assert est.work_s >= est.seconds
    assert est == estimate_table(agent4, AGENT4_ORBITS, formula)  # a fixed seed


def test_a_long_dt_is_seen_by_the_sample(wide):
    oi = wide.integrator
    orbits = -(-realizable_patterns(oi.grid.counts, 2) // len(oi.symmetries))
    formula = pattern_seconds(math.prod(oi.spans), len(oi.symmetries), 2)
    est = estimate_table(oi, orbits, formula)
    assert formula < 5  # the formula's blind spot: dt does not enter it
    assert est.trials_per_pattern > 100  # Section 6 takes 3.45
    assert est.sampled_s > 10 * formula and est.seconds == est.sampled_s
    assert est.sampled < sum(SAMPLE_SIZES)  # the sample's step budget stopped it
    assert est.sampled * est.trials_per_pattern >= SAMPLE_TRIALS


def test_refused_with_the_sample_before_the_integration(wide, monkeypatch):
    def never(*a, **k):
        raise AssertionError("integrated although its estimate is over the budget")

    monkeypatch.setattr(pattern_table.PatternTable, "_build_orbits", staticmethod(never))
    with pytest.raises(
        ResourceRefusal, match=r"[0-9]+ sampled patterns took [0-9,.]+ validated"
    ) as e:
        wide.patterns(time_limit_s=10)
    assert e.value.seconds > 10 and e.value.limit_s == 10


def test_a_table_the_formula_puts_under_a_second_is_probed(monkeypatch):
    """Review r8: the ring with dt = 10 on [-20, 20]^2 is 0.6 s by the formula and ran 60 s.
    Its probe of 8 patterns takes far more than Section 6's steps, so it gets the whole
    sample; a table of Section 6's dynamics in that range gets the probe alone."""
    ab = AgentAbstraction(design(load_spec(MID)), "1")
    oi = ab.integrator
    orbits = -(-realizable_patterns(oi.grid.counts, 2) // len(oi.symmetries))
    formula = pattern_seconds(math.prod(oi.spans), len(oi.symmetries), 2)
    assert PROBE_FROM_S <= formula < SAMPLE_FROM_S
    est = estimate_table(oi, orbits, formula)
    assert est.sampled > SAMPLE_SIZES[0] and est.trials_per_pattern > 100 * PROBE_STEPS / 7
    assert est.seconds > 10 * formula
    text = SECTION6.read_text().replace('dmax = "9/14"', 'dmax = "9/28"')
    fine = AgentAbstraction(design(parse_spec(text)), "1").integrator
    f2 = pattern_seconds(math.prod(fine.spans), len(fine.symmetries), 2)
    assert PROBE_FROM_S <= f2 < SAMPLE_FROM_S
    probe = estimate_table(fine, 4_000, f2)
    assert probe.sampled == SAMPLE_SIZES[0] and probe.trials_per_pattern <= PROBE_STEPS
    assert probe.seconds == f2  # the formula's, larger than the probe's


def test_the_estimate_reads_no_cache_and_follows_the_tapes_setting(wide, monkeypatch):
    """Review r8: the unrolled-or-interpreted choice read the numba cache, so a refusal
    depended on it; and SYMABS_TAPES=0 was not read."""
    from symabs.rigorous.compiled import tapes

    def no(*a, **k):
        raise AssertionError("the estimate read the numba cache")

    monkeypatch.setattr(tapes, "cached", no)
    oi = wide.integrator
    est = estimate_table(oi, 50_086, 1.55)
    assert est.sampled_s < est.interpreted_s  # long: the build unrolls its tape
    monkeypatch.setenv("SYMABS_TAPES", "0")
    off = estimate_table(oi, 50_086, 1.55)
    assert off.sampled_s == off.interpreted_s == est.interpreted_s


def test_small_tables_are_not_sampled(monkeypatch):
    ab = AgentAbstraction(design(load_spec(SECTION6)), "1")

    def never(*a, **k):
        raise AssertionError("sampled a table the formula estimates under PROBE_FROM_S")

    monkeypatch.setattr(table_estimate, "sample_patterns", never)
    assert estimate_table(ab.integrator, 990, PROBE_FROM_S / 2) == TableEstimate(PROBE_FROM_S / 2)
    assert estimate_table(ab.integrator, 990, math.nan).sampled == 0
    assert ab.patterns().integrated > 0  # agent 1's whole table: under a second, unsampled


def test_the_sample_does_not_change_the_table(monkeypatch):
    """Agent 1's table built with the sample forced (SAMPLE_FROM_S = 0) equals the one
    built without it, bit for bit (``integrate`` keeps no state)."""
    D = design(load_spec(SECTION6))
    plain = AgentAbstraction(D, "1").patterns()
    monkeypatch.setattr(table_estimate, "PROBE_FROM_S", 0.0)
    monkeypatch.setattr(table_estimate, "SAMPLE_FROM_S", 0.0)
    seen: list = []
    real = table_estimate.sample_patterns
    monkeypatch.setattr(table_estimate, "sample_patterns", lambda *a: seen.append(1) or real(*a))
    sampled = AgentAbstraction(D, "1").patterns()
    assert seen  # the sample ran
    assert np.array_equal(plain.delta, sampled.delta)
    assert np.array_equal(plain.eps, sampled.eps)


def _realizable_oracle(rel: np.ndarray, counts: tuple[int, ...]) -> bool:
    """Some own cell c has every member's cell c + offset in the grid (the definition of a
    pattern some configuration has), by enumerating the own cells."""
    for c in itertools.product(*(range(k) for k in counts)):
        cells = np.asarray(c) + rel
        if all((0 <= cells[:, j]).all() and (cells[:, j] < counts[j]).all() for j in range(len(c))):
            return True
    return False


class _Patterns:
    """The part of an OffsetIntegrator that sample_patterns reads."""

    def __init__(self, counts: tuple[int, ...], members: int) -> None:
        spans, shift = offset_spans(counts, members)
        self.spans, self.shift = tuple(spans), np.array(shift, dtype=np.int64)
        self.n_members = members

        class G:
            pass

        self.grid = G()
        self.grid.counts, self.grid.dimension = counts, len(counts)

    def patterns_of(self, keys):
        return pattern_offsets(keys, self.spans, self.shift, self.n_members, self.grid.dimension)


@settings(max_examples=25, deadline=None)
@given(
    counts=st.lists(st.integers(1, 5), min_size=1, max_size=2).map(tuple),
    members=st.integers(2, 3),
    seed=st.integers(0, 2**32 - 1),
)
def test_sampled_patterns_are_realizable_and_cover_them(counts, members, seed):
    oi = _Patterns(counts, members)
    rel = sample_patterns(oi, 400, np.random.default_rng(seed))
    assert rel.shape == (400, members, len(counts))
    assert (rel[:, 0] == 0).all()  # agent i's own offset
    assert all(_realizable_oracle(r, counts) for r in rel)
    every = {
        p.tobytes()
        for p in oi.patterns_of(np.arange(math.prod(oi.spans)))
        if _realizable_oracle(p, counts)
    }
    if len(every) <= 20:  # 400 uniform draws miss one of 20 with probability < 1e-7
        assert {r.tobytes() for r in rel} == every


def test_cli_refuses_with_the_sample_and_the_budget_flag():
    out = subprocess.run(
        [sys.executable, "-m", "symabs", "table", str(WIDE), "--agent", "1", "--budget", "0.01"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert out.returncode == 2, out.stderr
    assert out.stdout == ""
    lines = [ln for ln in out.stderr.splitlines() if "NUMPY_FOR_RUN" not in ln]
    assert len(lines) == 1 and "sampled patterns took" in lines[0] and "--budget" in lines[0]


def test_the_fingerprint_skips_what_is_never_imported(tmp_path):
    """Review r8: an editor's lock file (a dangling ``.#store.py`` link) made
    ``code_fingerprint`` raise FileNotFoundError (exit 4 of a store build)."""
    from symabs.core.version import source_fingerprint

    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    before = source_fingerprint(tmp_path)
    (tmp_path / "pkg" / ".#a.py").symlink_to(tmp_path / "nowhere")
    (tmp_path / ".hidden").mkdir()
    (tmp_path / ".hidden" / "b.py").write_text("y = 2\n")
    assert source_fingerprint(tmp_path) == before
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert source_fingerprint(tmp_path) != before
