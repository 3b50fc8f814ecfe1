"""Helpers for the proofs: digraphs by definition, and specs built programmatically."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator
from fractions import Fraction
from typing import Any

import numpy as np

from symabs.spec.model import Spec
from symabs.spec.parse import parse_spec

Pred = dict[int, list[int]]  # i -> N_i


def all_digraphs(n: int) -> Iterator[Pred]:
    """Every digraph on agents 0..n-1 without self-loops (as neighbour lists)."""
    pairs = [(a, b) for a in range(n) for b in range(n) if a != b]
    for mask in range(1 << len(pairs)):
        pred: Pred = {i: [] for i in range(n)}
        for k, (a, b) in enumerate(pairs):
            if mask >> k & 1:
                pred[b].append(a)  # edge (a, b): a is a neighbour of b
        yield pred


def random_digraph(n: int, p: float, rng: np.random.Generator) -> Pred:
    pred: Pred = {i: [] for i in range(n)}
    for a, b in itertools.permutations(range(n), 2):
        if rng.random() < p:
            pred[b].append(a)
    return pred


def distances_to(pred: Pred, i: int) -> dict[int, int]:
    """Shortest path lengths d(j -> i) by Bellman-Ford style relaxation (a definition-level
    computation independent of symabs.model.neighbors)."""
    INF = 10**9
    d = {j: INF for j in pred}
    d[i] = 0
    for _ in range(len(pred)):
        for b, nbs in pred.items():
            for a in nbs:  # edge a -> b
                if d[b] + 1 < d[a]:
                    d[a] = d[b] + 1
    return d


def layer(pred: Pred, i: int, k: int) -> set[int]:
    """N_i^k by definition: agents whose shortest path to i has length exactly k."""
    if k == 0:
        return {i}
    return {j for j, dj in distances_to(pred, i).items() if dj == k and j != i}


def closed(pred: Pred, i: int, m: int) -> set[int]:
    return set().union(*(layer(pred, i, k) for k in range(m + 1)))


def spec_from(
    pred: Pred,
    *,
    rho: int = 10,
    workspace: int = 10,
    m: int = 2,
    lam: str = "2/5",
    lam_high: str = "9/10",
    cbar: str = "1/2",
    dt: str | None = None,
    dmax: str | None = None,
    zeta: str = "theorem",
    vmax: str = "5",
) -> Spec:
    """A spec of averaging saturated agents f_i = sat(mean_j x_j - x_i, rho): M = rho,
    L1 = L2 = 1 (the saturation is a projection, hence 1-Lipschitz; the mean is
    (1/sqrt(N_i))-Lipschitz in the stacked norm)."""
    lines = [
        "[system]",
        "dimension = 2",
        f"workspace = [[-{workspace}, {workspace}], [-{workspace}, {workspace}]]",
        "[parameters]",
        f"rho = {rho}",
        "[agents]",
    ]
    for i, nbs in pred.items():
        if nbs:
            mean = "(" + " + ".join(f"x{j + 1}" for j in nbs) + f") / {len(nbs)}"
            dyn = f"sat({mean} - x{i + 1}, rho)"
        else:
            dyn = "0"
        lines.append(
            f"{i + 1} = {{ neighbors = [{', '.join(str(j + 1) for j in nbs)}], "
            f'dynamics = "{dyn}" }}'
        )
    lines += [
        "[bounds]",
        f"M = {rho}",
        "L1 = 1",
        "L2 = 1",
        f'vmax = "{vmax}"',
        "[design]",
        f"m = {m}",
        f'lambda_low = "{lam}"',
        f'lambda_high = "{lam_high}"',
        f'cbar = "{cbar}"',
        f'zeta = "{zeta}"',
    ]
    if dt:
        lines.append(f'dt = "{dt}"')
    if dmax:
        lines.append(f'dmax = "{dmax}"')
    return parse_spec("\n".join(lines))


def reference(
    spec: Spec, i: str, m: int, xg: dict[str, np.ndarray], T: float, steps: int
) -> tuple[dict[str, np.ndarray], np.ndarray, float]:
    """chi^[i] of Definition 3.4 from reference points ``xg`` on [0, T] at half steps."""
    from symabs.model.trajectories import ReferenceSystem

    ref = ReferenceSystem.build(spec, i, m)
    X0 = np.stack([xg[a] for a in ref.order])[None]
    _, eps, traj = ref.integrate_validated(X0, Fraction(T), steps)  # nodes, proven error eps
    t = np.linspace(0, T, steps + 1)
    return {a: traj[:, 0, k, :] for k, a in enumerate(ref.order)}, t, float(eps[0])


def random_instance(rng: np.random.Generator, n_max_agents: int = 6):
    """A random graph, its averaging-saturation spec, a degree m and reference points."""
    n = int(rng.integers(2, n_max_agents + 1))
    pred = random_digraph(n, float(rng.uniform(0.2, 0.6)), rng)
    m = int(rng.integers(1, 4))
    rho = int(rng.integers(1, 6))
    spec = spec_from(pred, rho=rho, m=m)
    xg = {str(k + 1): rng.uniform(-3 * rho, 3 * rho, size=2) for k in range(n)}
    return pred, spec, m, xg


def deviation_trials(seed: int, trials: int, excess):
    """Random instances; for each agent i and neighbour l, ``excess(g, m, M, t, chi_i, chi_l)``
    returns the (deviation - bound) arrays to check.  Returns (worst, bad, checked) where bad
    lists the instances whose excess beats the two integration error bounds."""
    from fractions import Fraction

    from symabs.model.neighbors import n_max, network
    from symabs.theory.times import t_star

    rng = np.random.default_rng(seed)
    worst, bad, checked = -np.inf, [], 0
    for _ in range(trials):
        pred, spec, m, xg = random_instance(rng)
        g = network(spec)
        N = n_max(g)
        if N == 0:
            continue
        ts = float(t_star(Fraction(1), Fraction(1), N).lo)
        M = float(spec.bounds.M)
        refs = {a: reference(spec, a, m, xg, ts, 60) for a in spec.agents}
        for i in spec.agents:
            for l in spec.agents[i].neighbors:
                ci, t, e1 = refs[i]
                cl, _, e2 = refs[l]
                for dev in excess(g, m, M, t, ci, cl, l, N):
                    checked += 1
                    worst = max(worst, float(dev.max()))
                    if dev.max() > e1 + e2:
                        bad.append(
                            {"pred": pred, "m": m, "i": i, "l": l, "excess": float(dev.max())}
                        )
    return worst, bad, checked


def exhaustive(check, n_ex: int, m_of):
    """Run ``check(pred, m)`` on every digraph with <= n_ex agents, m in ``m_of(n)``;
    returns (failures, count)."""
    bad, count = [], 0
    for n in range(1, n_ex + 1):
        for pred in all_digraphs(n):
            for m in m_of(n):
                count += 1
                b = check(pred, m)
                if b:
                    bad.append((pred, m, b))
    return bad, count


def random_graphs(seed: int, trials: int, m_lo: int, m_hi: int):
    """``trials`` random (digraph, m) pairs with 2..8 agents and m_lo <= m < m_hi."""
    rng = np.random.default_rng(seed)
    for _ in range(trials):
        n = int(rng.integers(2, 9))
        pred = random_digraph(n, float(rng.uniform(0.1, 0.5)), rng)
        yield pred, int(rng.integers(m_lo, m_hi))


def vanishes(expr: Any) -> bool | None:
    """Whether the sympy expression ``expr`` is identically 0, as a fuzzy boolean: True when
    ``sympy.simplify`` reduces it to 0 or sympy's assumptions prove it zero; False when it is
    proved nonzero (sympy decides ``is_zero`` False, or it is nonzero at an exact rational point
    in (0, 1), a counterexample for symbols that are positive reals); None when neither is
    decided, which a claim reports as *unknown*, never as refuted (``Status.from_fuzzy``).

    Examples
    --------
    >>> import sympy as sp
    >>> x = sp.symbols("x", positive=True)
    >>> vanishes(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1), vanishes(x**2 - x)
    (True, False)
    """
    import sympy as sp

    e = sp.simplify(expr)
    if e == 0:
        return True
    z = e.is_zero
    if z is not None:
        return bool(z)
    syms = sorted(e.free_symbols, key=str)
    if any(s.is_integer or s.is_positive is not True for s in syms):
        return None  # a rational point in (0, 1) might lie outside the symbols' domain
    point = {s: sp.Rational(2 * k + 1, 2 * k + 5) for k, s in enumerate(syms)}
    return False if e.subs(point).is_zero is False else None


def fuzzy_all(values: Iterable[bool | None]) -> bool | None:
    """Three-valued conjunction: False if one is False, else None if one is None, else True."""
    out: bool | None = True
    for v in values:
        if v is False:
            return False
        if v is None:
            out = None
    return out
