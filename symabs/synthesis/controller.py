"""Controllers out of synthesis: the maximal permissive controller of a robust game, or the
plan of a cooperative one, and their files.

A robust controller maps a product state ``(q, l)`` (automaton state, configuration) to the
successors it allows (:func:`allowed_successors`, the rule of
:mod:`symabs.synthesis.fixed_points`) with their worst rank over the members' envelope moves;
every allowed successor keeps the run winning and the rank makes progress (reach, patrol) or
never increases (reach and stay).  A cooperative controller is the planned cell sequence.

Files: ``controller.npz`` holds a JSON header (array ``header``: the spec's sha256, the
design, per agent the mode, the automaton, the envelopes, the winning domain's size and the
plan; a lasso plan's ``lasso``: prefix and cycle, replayed for any number of steps) and per
robust agent ``rank_<agent>`` (n_q, S) int32 (-1: losing) and ``labels_<agent>`` (S,);
``controller.json`` is the same header.  Both are written to a temporary name and renamed.

Examples
--------
>>> import numpy as np
>>> from symabs.synthesis.objectives import Acceptance
>>> rank = np.array([[2, 1, 0, -1]])
>>> allowed_successors(Acceptance.REACH, rank, 0, 2, [(1, [1]), (3, [3])], False)
[(1, 1)]
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.display import one_line
from ..core.errors import SpecError
from .objectives import Acceptance

__all__ = [
    "AgentController",
    "allowed_successors",
    "save_controllers",
    "load_controllers",
    "atomic_write",
]

_LOST = np.iinfo(np.int32).max


def allowed_successors(
    acceptance: Acceptance,
    rank: np.ndarray,
    p: int,
    r_now: int,
    moves: Sequence[tuple[int, Sequence[int]]],
    in_g: bool,
) -> list[tuple[int, int]]:
    """The successors a controller allows at a winning state of rank ``r_now``: ``moves``
    are (own successor's state, the states of every envelope move, -1 losing); ``p`` the
    post automaton state; ``in_g`` the state is accepting (co-Buchi).  Returns
    (successor, worst rank) sorted by worst rank (a reach task at rank 0 is accomplished:
    every successor that stays winning, i.e. keeps the obstacles and kept predicates; when
    none does, e.g. an exogenous member is about to leave the workspace, there was nothing
    to keep -- with obstacles the rank-0 states lie in their safe set, where some successor
    always stays -- and every successor is allowed)."""
    out, lost = [], []
    for t, lands in moves:
        worst = max(
            (_LOST if s < 0 or rank[p, s] < 0 else int(rank[p, s]) for s in lands), default=_LOST
        )
        if worst == _LOST:
            lost.append((t, worst))
            continue
        if acceptance is Acceptance.SAFE:
            ok = True
        elif acceptance is Acceptance.CO_BUCHI:
            ok = worst < r_now or (in_g and worst <= r_now)
        else:  # reach (rank 0: done) and Buchi (rank 0: stay winning)
            ok = r_now == 0 or worst < r_now
        if ok:
            out.append((t, worst))
    if not out and acceptance is Acceptance.REACH and r_now == 0:
        out = lost
    return sorted(out, key=lambda x: (x[1], x[0]))


@dataclass
class AgentController:
    """One agent's controller (robust: ranks over the product; cooperative: a plan)."""

    agent: str
    mode: str
    header: dict[str, Any]
    rank: np.ndarray | None = None
    labels: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        won = self.winning_states
        parts = [f"agent {self.agent}", self.mode]
        if won is not None:
            parts.append(f"{won:,} winning states")
        return one_line("AgentController", parts)

    @property
    def winning_states(self) -> int | None:
        return None if self.rank is None else int(np.count_nonzero(self.rank >= 0))


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` to a temporary name beside ``path``, then renamed onto it (removed
    when ``write`` raises: no half-written file under the name)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def save_controllers(
    out: Path, header: dict[str, Any], ctrls: dict[str, AgentController]
) -> list[Path]:
    """Write controller.npz and controller.json into ``out`` (temporary names, renamed)."""
    head = {**header, "agents": {a: c.header for a, c in ctrls.items()}}
    text = json.dumps(head, indent=1, sort_keys=True)
    arrays: dict[str, np.ndarray] = {"header": np.frombuffer(text.encode(), dtype=np.uint8)}
    for a, c in ctrls.items():
        if c.rank is not None and c.labels is not None:  # a robust controller has both
            arrays[f"rank_{a}"] = c.rank
            if c.labels is not None:
                arrays[f"labels_{a}"] = c.labels

    def npz(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, allow_pickle=False, **arrays)

    atomic_write(out / "controller.npz", npz)
    atomic_write(out / "controller.json", lambda tmp: tmp.write_text(text + "\n"))
    return [out / "controller.npz", out / "controller.json"]


def load_controllers(directory: str | Path, spec_sha256: str | None = None):
    """``(header, {agent: AgentController})`` of a controller directory; the spec's sha256
    must match when given (a controller is for one spec)."""
    path = Path(directory) / "controller.npz"
    if not path.exists() and (Path(directory) / "controller.json").exists():
        raise SpecError(
            "--controller",
            str(directory),
            "controller.npz is required (controller.json is only a readable copy of its "
            "header, without the robust agents' rank and labels)",
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            head = json.loads(bytes(z["header"]).decode())
            arrays = {k: z[k] for k in z.files if k != "header"}
    except (OSError, ValueError, KeyError) as exc:
        raise SpecError(
            "--controller", str(directory), f"cannot read {path.name} ({exc})"
        ) from None
    if spec_sha256 is not None and head.get("spec_sha256") != spec_sha256:
        raise SpecError(
            "--controller",
            str(directory),
            "the controller was synthesised for another spec (sha256 differs)",
        )
    agents = _checked_header(path, head)
    ctrls = {}
    for a, h in agents.items():
        rank, labels = arrays.get(f"rank_{a}"), arrays.get(f"labels_{a}")
        if h["mode"] == "robust":
            _check_robust(path, a, h, rank, labels)
        ctrls[a] = AgentController(a, h["mode"], h, rank, labels)
    _check_json_copy(path, head)  # after the npz's own checks (they name the key)
    return head, ctrls


def _check_json_copy(path: Path, head: Any) -> None:
    """controller.json beside controller.npz is a copy of the npz header (informational):
    when present it must be the same JSON, else bad input naming the first key that
    differs (one of the two was edited)."""
    copy = path.with_name("controller.json")
    if not copy.exists():
        return
    try:
        other = json.loads(copy.read_text())
    except (OSError, ValueError) as exc:
        raise _bad(copy, "header", f"cannot read the copy of the header ({exc})") from None
    if other != head:
        keys = sorted(set(other) | set(head)) if isinstance(other, dict) else ["header"]
        if isinstance(head, dict) and isinstance(other, dict):
            keys = [k for k in keys if other.get(k) != head.get(k)]
        raise _bad(
            copy,
            str(keys[0]) if keys else "header",
            "controller.json differs from the header of controller.npz (the file simulate "
            "replays); one of them was edited",
        )


def _bad(path: Path, key: str, problem: str) -> SpecError:
    """The key first: a long path is shortened in the message, the key never is."""
    return SpecError("--controller", f"{key} of {path}", f"a tampered controller file: {problem}")


def _checked_header(path: Path, head: Any) -> dict[str, dict[str, Any]]:
    """The header's ``agents`` (a non-empty table of per-agent headers with a known mode)."""
    if not isinstance(head, dict):
        raise _bad(path, "header", "expected a JSON object")
    agents = head.get("agents")
    if not isinstance(agents, dict) or not agents:
        raise _bad(path, "agents", "expected a non-empty table of the synthesised agents")
    counts = _grid_counts(path, head)
    for a, h in agents.items():
        if not isinstance(h, dict) or h.get("mode") not in ("robust", "cooperative"):
            raise _bad(path, f"agents.{a}.mode", "expected 'robust' or 'cooperative'")
        for key in ("order", "automaton"):
            if key not in h:
                raise _bad(path, f"agents.{a}.{key}", "missing")
        if h["mode"] == "cooperative" and not isinstance(h.get("plan"), list):
            raise _bad(path, f"agents.{a}.plan", "expected the planned cells (a list)")
        if h["mode"] == "cooperative":
            _check_cells(path, f"agents.{a}.plan", h["plan"], counts)
        if h["mode"] == "cooperative" and "lasso" in h:
            _check_lasso(path, f"agents.{a}.lasso", h["lasso"], counts)
    lassos = head.get("free_lassos", {})
    if not isinstance(lassos, dict):
        raise _bad(path, "free_lassos", "expected a table of lassos by agent")
    for a, raw in lassos.items():
        _check_lasso(path, f"free_lassos.{a}", raw, counts)
    return agents


def _grid_counts(path: Path, head: dict[str, Any]) -> tuple[int, ...] | None:
    """The header's grid counts (``design.grid``), None when absent (the spec's check)."""
    raw = head.get("design", {}).get("grid") if isinstance(head.get("design"), dict) else None
    if raw is None:
        return None
    if not isinstance(raw, list) or not all(isinstance(c, int) and c > 0 for c in raw):
        raise _bad(path, "design.grid", "expected the grid's cell counts (positive integers)")
    return tuple(raw)


def _check_cells(path: Path, key: str, cells: Any, counts: tuple[int, ...] | None) -> None:
    """Every cell a list of len(counts) integers 0 <= c_k < counts[k]."""
    if counts is None or cells is None:
        return
    for t, c in enumerate(cells):
        ok = isinstance(c, list) and len(c) == len(counts)
        if not (
            ok and all(isinstance(v, int) and 0 <= v < n for v, n in zip(c, counts, strict=True))
        ):
            raise _bad(path, f"{key}[{t}]", f"expected a cell of the grid {list(counts)}, got {c}")


def _check_lasso(path: Path, key: str, raw: Any, counts: tuple[int, ...] | None = None) -> None:
    """A lasso plan: ``{"prefix": cells, "cycle": non-empty cells}``, cells of the grid."""
    from .lasso import Lasso

    try:
        Lasso.from_json(raw)
    except ValueError as exc:
        raise _bad(path, key, str(exc)) from None
    _check_cells(path, f"{key}.prefix", raw.get("prefix"), counts)
    _check_cells(path, f"{key}.cycle", raw.get("cycle"), counts)


def _check_robust(path: Path, a: str, h: dict[str, Any], rank, labels) -> None:
    """rank_<a> (n_q, S) int32 and labels_<a> (S,) integer, S from the header's counts and
    order, n_q the header automaton's states."""
    try:
        counts = [int(c) for c in h["counts"]]
        n_q = len(h["automaton"]["delta"])
        S = int(np.prod(counts, dtype=np.int64)) ** len(h["order"])
    except (KeyError, TypeError, ValueError):
        raise _bad(
            path, f"agents.{a}.counts", "expected the grid counts and the automaton"
        ) from None
    if rank is None or rank.dtype != np.int32 or rank.shape != (n_q, S):
        got = None if rank is None else f"{rank.dtype} {rank.shape}"
        raise _bad(path, f"rank_{a}", f"expected int32 of shape {(n_q, S)}, got {got}")
    if labels is None or labels.dtype.kind not in "iu" or labels.shape != (S,):
        got = None if labels is None else f"{labels.dtype} {labels.shape}"
        raise _bad(path, f"labels_{a}", f"expected integers of shape {(S,)}, got {got}")
    n_labels = len(h["automaton"]["delta"][0]) if n_q else 0
    if S and (int(labels.min()) < 0 or int(labels.max()) >= n_labels):
        raise _bad(
            path,
            f"labels_{a}",
            f"expected labels in [0, {n_labels}) (the automaton's letters), got "
            f"[{int(labels.min())}, {int(labels.max())}]",
        )
