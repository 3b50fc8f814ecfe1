"""Hypothesis strategies shared by the tests."""

from __future__ import annotations

from hypothesis import strategies as st


@st.composite
def digraphs(draw, max_agents: int = 8):
    n = draw(st.integers(1, max_agents))
    pred = {}
    for i in range(n):
        others = [j for j in range(n) if j != i]
        pred[i] = sorted(
            draw(st.sets(st.sampled_from(others), max_size=len(others))) if others else []
        )
    return pred


@st.composite
def exprs(draw, depth=3):
    leaves = [
        "x1",
        "x2",
        "x3",
        "(x2 - x1)",
        "[x1[1], x1[0]]",
        "[x1[1] - x1[0], 0]",
        "[x2[0] - x1[0], x2[1] - x1[1]]",
        "[x1[0] - x3[0], x2[1]]",
        "[1, 2]",
        "(x3 - x2)",
        "[x2[1] - x1[1], x3[0] - x2[0]]",
    ]
    if depth == 0:
        return draw(st.sampled_from(leaves))
    v = lambda: draw(exprs(depth - 1))
    c = draw(st.sampled_from(["2", "0.5", "-1", "0", "pi", "1/3"]))
    return draw(
        st.sampled_from(
            [
                lambda: f"sat({v()}, 3)",
                lambda: f"tanh({v()})",
                lambda: f"({v()}) + ({v()})",
                lambda: f"({v()}) - ({v()})",
                lambda: f"{c}*({v()})",
                lambda: f"({v()})/3",
                lambda: f"norm({v()})*sat({v()}, 1)",
                lambda: f"[({v()})[0], ({v()})[1] - ({v()})[0]]",
                lambda: f"dot({v()}, {v()})*[1, 0]",
                lambda: f"abs({v()})",
                lambda: f"({v()})**2",
            ]
        )
    )()
