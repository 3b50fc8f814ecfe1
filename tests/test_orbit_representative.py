"""The orbit representative of an offset pattern (``OffsetIntegrator.canonical``, the
proved symmetries of Definition 3.4's reference IVP, ``reference:trajectories``): the image
of least mixed-radix key, and the same image by the lexicographic order of the other
members' offsets where the keys would not fit in int64 (an agent of many members:
``symabs run examples/example22_sat.toml`` was an internal error, review rvr)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from support import EXAMPLES

from symabs.engine import offset_integrator as O
from symabs.engine.transys import AgentAbstraction
from symabs.spec.parse import load_spec
from symabs.theory.design import design

_AGENT4 = AgentAbstraction(design(load_spec(EXAMPLES / "paper_section6.toml")), "4").integrator


def _oracle(rel: np.ndarray, qs: list) -> np.ndarray:
    """Written here: the first symmetry whose image's other members' offsets, as a tuple,
    are least (Python's tuple order)."""
    out = []
    for p in rel:
        images = [tuple(q.apply(p[None])[0, 1:, :].ravel().tolist()) for q in qs]
        out.append(images.index(min(images)))
    return np.array(out)


@given(st.integers(0, 2**32 - 1), st.integers(1, 40))
def test_least_key_and_lexicographic_order_agree(seed, count) -> None:
    oi = _AGENT4
    assert len(oi.symmetries) > 1
    rng = np.random.default_rng(seed)
    rel = oi.patterns_of(rng.integers(0, int(np.prod(oi.spans)), count))
    rel[rng.random(count) < 0.3] = rel[0]  # repeated patterns, and symmetric ones below
    rel[:3, 1:, :] = 0
    by_keys = O._least_image(rel, oi.symmetries, oi.spans, oi.shift)
    huge = tuple(2**40 for _ in oi.spans)  # the keys would overflow: lexicographic order
    by_order = O._least_image(rel, oi.symmetries, huge, oi.shift)
    assert np.array_equal(by_keys, by_order)
    assert np.array_equal(by_keys, _oracle(rel, oi.symmetries))


def test_a_shared_table_of_many_members_has_representatives() -> None:
    """example22_sat's agent 6 (5 members) has a key space beyond int64."""
    d = design(load_spec(EXAMPLES / "example22_sat.toml"))
    oi = AgentAbstraction(d, "6").integrator
    assert np.prod([float(s) for s in oi.spans]) >= 2.0**63
    rel = np.zeros((2, oi.n_members, oi.grid.dimension), dtype=np.int64)
    rel[1, 1:, 0] = np.arange(1, oi.n_members)
    rep, which = oi.canonical(rel)
    assert np.array_equal(which, _oracle(rel, oi.symmetries))
    for r, p, w in zip(rep, rel, which, strict=True):
        assert np.array_equal(r, oi.symmetries[w].apply(p[None])[0])
