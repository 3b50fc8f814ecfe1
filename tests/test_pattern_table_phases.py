"""The phases of a pattern table's build (Definition 3.15 individual:ts; issue 27 item 1):
the integration runs its chunks two at a time (:data:`symabs.engine.pattern_table.DRIVERS`),
and the table is the same bit for bit as one chunk after another -- every pattern's
endpoint offset and margin, the tiers' patterns, trial steps and kept counts, the
largest margin -- with progress reported in order from the calling thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import symabs.engine.pattern_table as pattern_table
from symabs.engine.transys import AgentAbstraction
from symabs.rigorous.compiled import rk4 as compiled_rk4
from symabs.spec.parse import parse_spec
from symabs.theory.design import design


def _design():
    text = open("examples/paper_section6.toml").read().split("[scenario]")[0]
    text = text.replace("workspace = [[-10, 10], [-10, 10]]", "workspace = [[-2, 2], [-2, 2]]")
    return design(parse_spec(text))


def _build(monkeypatch, drivers: int):
    monkeypatch.setattr(pattern_table, "DRIVERS", drivers)
    monkeypatch.setattr(pattern_table, "PATTERN_CHUNK", 499)  # 5,995 orbits: 13 chunks
    seen: list = []

    def progress(x: float) -> None:
        seen.append((x, threading.current_thread() is threading.main_thread()))

    ab = AgentAbstraction(_design(), "4")
    return ab.patterns(progress), seen


def test_two_drivers_build_the_same_table(monkeypatch) -> None:
    compiled_rk4.warm_up()
    one, _ = _build(monkeypatch, 1)
    two, seen = _build(monkeypatch, 2)
    assert one.orbits is not None and two.orbits is not None
    assert len(one.orbits[0]) > 12 * 499
    assert np.array_equal(one.delta, two.delta) and np.array_equal(one.eps, two.eps)
    assert np.array_equal(one.orbits[0], two.orbits[0])
    assert np.array_equal(one.orbits[1], two.orbits[1])
    assert one.eps_max == two.eps_max
    key = [(t.steps, t.subintervals, t.depth, t.patterns, t.trials, t.kept) for t in one.tiers]
    assert key == [
        (t.steps, t.subintervals, t.depth, t.patterns, t.trials, t.kept) for t in two.tiers
    ]
    xs = [x for x, _ in seen]
    assert all(main for _, main in seen) and xs == sorted(xs) and xs[-1] == 0.5


def test_unrealizable_patterns_have_no_bound(monkeypatch) -> None:
    """The margins are filled with inf in a background thread (pattern_table._Fill) while
    the first chunks integrate: every pattern that no configuration has keeps eps = inf and
    delta = 0, every realizable one a finite margin (the oracle: offset_patterns.realizable,
    exact integers)."""
    from symabs.engine.offset_patterns import realizable

    compiled_rk4.warm_up()
    monkeypatch.setattr(pattern_table._Fill, "INLINE", 0)  # in the background thread
    monkeypatch.setattr(pattern_table._Fill, "BLOCK", 1000)  # many blocks, slow to finish
    pt, _ = _build(monkeypatch, 2)
    oi = pt.integrator
    live = realizable(oi.patterns_of(np.arange(len(pt.eps))), oi.grid.counts)
    assert 0 < live.sum() < len(live)
    assert np.isinf(pt.eps[~live]).all() and not pt.delta[~live].any()
    assert np.isfinite(pt.eps[live]).all()


def test_a_late_fill_is_waited_for(monkeypatch) -> None:
    """A fill that ends after the chunks have integrated (delayed on purpose) gives the
    table of an inline fill bit for bit: every chunk waits for it before it writes."""
    compiled_rk4.warm_up()
    inline, _ = _build(monkeypatch, 2)
    real = pattern_table._Fill.run

    def late(self, out, value, step):
        threading.Event().wait(0.5)
        real(self, out, value, step)

    monkeypatch.setattr(pattern_table._Fill, "INLINE", 0)
    monkeypatch.setattr(pattern_table._Fill, "run", late)
    late_pt, _ = _build(monkeypatch, 2)
    assert np.array_equal(inline.eps, late_pt.eps) and np.array_equal(inline.delta, late_pt.delta)


def test_the_build_error_is_raised_when_the_fill_fails_too(monkeypatch) -> None:
    """A chunk's error, not the fill's, is what the build raises when both fail."""
    from symabs.engine.offset_integrator import OffsetIntegrator

    def broken_fill(self, out, value, step):
        threading.Event().wait(0.2)
        self._error = MemoryError("the fill")

    def failing(self, rel, *a, **k):
        raise RuntimeError("the chunk")

    monkeypatch.setattr(pattern_table._Fill, "INLINE", 0)
    monkeypatch.setattr(pattern_table._Fill, "run", broken_fill)
    monkeypatch.setattr(OffsetIntegrator, "integrate", failing)
    with pytest.raises(RuntimeError, match="the chunk"):
        _build(monkeypatch, 2)


@settings(max_examples=30, deadline=None)
@given(
    size=st.integers(0, 5000),
    block=st.integers(1, 700),
    value=st.floats(allow_nan=False),
    inline=st.sampled_from([0, 2500, 1 << 20]),
)
def test_fill_writes_every_entry(size, block, value, inline) -> None:
    """_Fill writes value into every entry, whatever the block size, in the background
    or inline (fewer than INLINE entries); wait() may be called again; an error of the
    fill (a read-only array) is raised by wait(), not by the constructor."""
    with pytest.MonkeyPatch.context() as m:
        m.setattr(pattern_table._Fill, "INLINE", inline)
        out = np.full(size, np.nan)
        fill = pattern_table._Fill(out, value, block)
        fill.wait()
        fill.wait()
        assert (out == value).all()
        ro = np.zeros(size + 1)
        ro.flags.writeable = False
        bad = pattern_table._Fill(ro, value)
        with pytest.raises(ValueError, match="read-only"):
            bad.wait()


def test_an_error_in_a_chunk_is_raised(monkeypatch) -> None:
    """A chunk that fails raises its error from the build; the chunks not started are not
    run."""
    from symabs.engine.offset_integrator import OffsetIntegrator

    real, calls = OffsetIntegrator.integrate, []

    def failing(self, rel, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("chunk 3")
        return real(self, rel, *a, **k)

    monkeypatch.setattr(OffsetIntegrator, "integrate", failing)
    with pytest.raises(RuntimeError, match="chunk 3"):
        _build(monkeypatch, 2)
    assert len(calls) < 13


def test_counts_in_two_drivers_are_the_same(monkeypatch) -> None:
    """The counts, chunk by chunk in two threads, are those of one chunk after another
    (small chunks: 13 of them)."""
    compiled_rk4.warm_up()
    pt, _ = _build(monkeypatch, 1)
    monkeypatch.setattr(pattern_table, "CHUNK", 461)
    one = pt.counts()
    monkeypatch.setattr(pattern_table, "DRIVERS", 2)
    seen: list = []
    two = pt.counts(lambda x: seen.append(x))
    assert one[:2] == two[:2] and one[2] == two[2] and one[0] > 0
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) == -(-len(pt.orbits[0]) // 461)


@settings(max_examples=60, deadline=None)
@given(
    counts=st.lists(st.integers(1, 9), min_size=1, max_size=3),
    members=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
)
def test_pattern_offsets_are_the_mixed_radix_digits(counts, members, seed) -> None:
    """pattern_offsets (digits by divmod) against numpy's unravel_index (the oracle) and
    pattern_keys (its inverse); keys outside the radix are refused as unravel_index refuses
    them."""
    from symabs.engine.offset_patterns import offset_spans, pattern_keys, pattern_offsets

    spans, shift = offset_spans(tuple(counts), members)
    n, P = len(counts), int(np.prod(spans)) if spans else 1
    keys = np.random.default_rng(seed).integers(0, P, 50)
    got = pattern_offsets(keys, tuple(spans), np.array(shift), members, n)
    assert got.shape == (50, members, n) and not got[:, 0].any()
    if members > 1:
        want = np.stack(np.unravel_index(keys, spans), axis=1) - shift
        assert np.array_equal(got[:, 1:].reshape(50, -1), want)
        assert np.array_equal(pattern_keys(got, tuple(spans), np.array(shift)), keys)
        for bad in (-1, P):
            with pytest.raises(ValueError, match="out of bounds"):
                pattern_offsets(np.array([bad]), tuple(spans), np.array(shift), members, n)
