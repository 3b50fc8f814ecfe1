"""The joint choice of a planning step: one successor per controlled agent, in its order of
preference, keeping the exact box-to-box distance between the chosen cells (and to the
exogenous agents' next cells) >= min_distance (:func:`joint_choice`, a priority search with
backtracking; :func:`far_apart`, exact in rationals)."""

from __future__ import annotations

from fractions import Fraction

__all__ = ["far_apart", "joint_choice"]


def far_apart(grid, dmin2: Fraction | None, a, b, cache: dict) -> bool:
    """Exact: the closed cells a, b are at box-to-box distance >= min_distance."""
    if dmin2 is None:
        return True
    key = tuple(abs(int(x) - int(y)) for x, y in zip(a, b, strict=True))
    if key not in cache:
        cache[key] = (
            sum((max(0, g - 1) * h) ** 2 for g, h in zip(key, grid.h, strict=True)) >= dmin2
        )
    return cache[key]


def joint_choice(grid, order, cands, fixed, dmin2, budget: int):
    """Priority search with backtracking: one candidate per agent (in its preference order)
    keeping min_distance to the agents chosen before and to the fixed (exogenous) cells.
    Returns (choice or None, search exhausted within the budget, agents failing most)."""
    cache: dict = {}
    fails, count = dict.fromkeys(order, 0), [0]
    chosen: dict[str, tuple[int, ...]] = {}

    def go(k: int) -> bool:
        if k == len(order):
            return True
        i = order[k]
        for c in cands[i]:
            count[0] += 1
            if count[0] > budget:
                return False
            if all(
                far_apart(grid, dmin2, c, o, cache) for o in [*chosen.values(), *fixed.values()]
            ):
                chosen[i] = c
                if go(k + 1):
                    return True
                del chosen[i]
        fails[i] += 1
        return False

    found = go(0)
    worst = max(fails.values(), default=0)
    blocked = [i for i, v in fails.items() if v == worst and v > 0]
    return (dict(chosen) if found else None), count[0] <= budget, blocked
