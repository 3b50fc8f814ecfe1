"""Hypothesis strategies shared by the tests."""

from __future__ import annotations

from hypothesis import strategies as st


@st.composite
def digraphs(draw, max_agents: int = 8):  # noqa: ANN001, ANN201
    n = draw(st.integers(1, max_agents))
    pred = {}
    for i in range(n):
        others = [j for j in range(n) if j != i]
        pred[i] = sorted(
            draw(st.sets(st.sampled_from(others), max_size=len(others))) if others else []
        )
    return pred
