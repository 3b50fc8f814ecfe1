"""``symabs table --format scs-game``: the robust game in SCOTS v0.2's files.  The files are
re-read with the project's SCOTS reader (symabs.apps.scots), their arrays' invariants
checked, and the winning domain of SCOTS's games -- reachability and invariance, written
here from the arrays as SCOTS's solve_reachability_game / solve_invariance_game compute
them -- compared with symabs synthesize's fixed points."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

from symabs.apps.planner import load_plan_spec
from symabs.apps.scots import read_scots_transitions
from symabs.synthesis.fixed_points import solve
from symabs.synthesis.problem import robust_game
from symabs.theory.design import design

EX = Path(__file__).resolve().parent.parent / "examples"


def _posts(tf):
    """posts[(state, input)] from the PRE arrays (SCOTS stores pre lists per post)."""
    out: dict[tuple[int, int], list[int]] = {}
    M = tf.no_inputs
    for k in range(tf.no_states):
        for j in range(M):
            for i in tf.pre(k, j):
                out.setdefault((i, j), []).append(k)
    return out


def _check_arrays(tf):
    M = tf.no_inputs
    assert tf.no_pre.sum() == tf.no_trans == tf.no_post.sum() == len(tf.pre_list)
    assert np.array_equal(tf.pre_ptr, np.concatenate([[0], np.cumsum(tf.no_pre)[:-1]]))
    assert tf.pre_list.min(initial=0) >= 0 and tf.pre_list.max(initial=0) < tf.no_states
    posts = _posts(tf)
    for (i, j), ks in posts.items():
        assert len(ks) == tf.no_post[i * M + j]
    return posts


def _scots_reach(N, posts, target):
    """Least fixed point: a state wins when some input has posts, all winning."""
    win = np.zeros(N, dtype=bool)
    win[list(target)] = True
    changed = True
    while changed:
        changed = False
        for (i, _j), ks in posts.items():
            if not win[i] and all(win[k] for k in ks):
                win[i] = changed = True
    return win


def _scots_invariance(N, posts, safe):
    win = np.zeros(N, dtype=bool)
    win[list(safe)] = True
    changed = True
    while changed:
        changed = False
        good = np.zeros(N, dtype=bool)
        for (i, _j), ks in posts.items():
            if win[i] and all(win[k] for k in ks):
                good[i] = True
        if not np.array_equal(good, win):
            win, changed = good, True
    return win


def _library(name):
    spec, tasks = load_plan_spec(EX / f"{name}.toml")
    game = robust_game(design(spec), tasks, "1")
    aut = game.automaton
    sol = solve(game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance)
    return sol.win.reshape(-1)


def _export(tmp_path, name):
    out = tmp_path / name
    code, stdout, err = cli(
        "table",
        str(EX / f"{name}.toml"),
        "--agent",
        "1",
        "--export",
        str(out),
        "--format",
        "scs-game",
    )
    assert code == 0, err
    tf = read_scots_transitions(out / "tf.scs")
    meta = json.loads((out / "game.json").read_text())
    return tf, meta


@pytest.mark.slow  # issue 27 item 5: 5-12 s on the loaded 2-core machine
def test_scs_game_invariance_matches_synthesize(tmp_path):
    tf, meta = _export(tmp_path, "synthesis_1d_safe")
    posts = _check_arrays(tf)
    assert meta["solver"] == "solve_invariance_game" and meta["sink"] == tf.no_states - 1
    win = _scots_invariance(tf.no_states, posts, meta["safe"])
    assert not win[meta["sink"]]
    assert np.array_equal(win[:-1], _library("synthesis_1d_safe"))


def test_scs_game_reachability_matches_synthesize(tmp_path):
    tf, meta = _export(tmp_path, "synthesis_1d_unreachable")
    posts = _check_arrays(tf)
    assert meta["solver"] == "solve_reachability_game"
    win = _scots_reach(tf.no_states, posts, meta["target"])
    assert np.array_equal(win[:-1], _library("synthesis_1d_unreachable"))


def test_scs_game_refuses_buchi(tmp_path):
    spec = (
        (EX / "synthesis_1d_safe.toml")
        .read_text()
        .replace('safe = "band"', 'patrol = ["band", "band"]')
    )
    path = tmp_path / "patrol.toml"
    path.write_text(spec)
    code, stdout, err = cli(
        "table", str(path), "--agent", "1", "--export", str(tmp_path / "g"), "--format", "scs-game"
    )
    assert code == 2 and "SCOTS solves reachability and invariance games only" in err
    assert not (tmp_path / "g").exists()


def test_scs_game_reach_with_obstacles_matches_synthesize(tmp_path):
    """The obstacles hold after the goal too: the target is the goal inside the safe set."""
    text = (EX / "synthesis_1d_safe.toml").read_text()
    text = text.replace('safe = "band"', 'reach = "goal"')
    text = text.replace(
        "[tasks.regions]",
        "[tasks]\nobstacles = [{ box = [[0, 6]] }, { box = [[14, 20]] }]\n\n[tasks.regions]\n"
        "goal = { box = [[9, 10]] }",
    )
    path = tmp_path / "reach_obstacles.toml"
    path.write_text(text)
    out = tmp_path / "g"
    code, _, err = cli(
        "table", str(path), "--agent", "1", "--export", str(out), "--format", "scs-game"
    )
    assert code == 0, err
    tf = read_scots_transitions(out / "tf.scs")
    meta = json.loads((out / "game.json").read_text())
    win = _scots_reach(tf.no_states, _check_arrays(tf), meta["target"])
    spec, tasks = load_plan_spec(path)
    game = robust_game(design(spec), tasks, "1")
    aut = game.automaton
    sol = solve(game, game.labels, game.allowed, aut.delta, aut.accepting_mask(), aut.acceptance)
    assert not game.allowed.all() and sol.win.any()
    assert np.array_equal(win[:-1], sol.win.reshape(-1))


def test_scs_game_blocks_give_the_transitions_of_the_game(tmp_path, monkeypatch):
    """Written in many small blocks (two passes: counts, then each pre state placed in its
    (post, input) group), the file holds exactly the game's transitions, enumerated here
    from RobustGame.moves (another code path: per state, its own successors and every
    envelope move), with SCOTS's invariants (PRE ascending within each group)."""
    from symabs.synthesis import scs_game

    monkeypatch.setattr(scs_game, "_BLOCK_ENTRIES", 64)
    text = (
        (EX / "synthesis_1d_safe.toml")
        .read_text()
        .replace("[[0, 20]]", "[[0, 6]]")
        .replace("1 = [8], 2 = [10]", "1 = [2], 2 = [3]")
        .replace("[[6, 14]]", "[[1, 5]]")
    )
    small, controlled = tmp_path / "small.toml", tmp_path / "controlled.toml"
    small.write_text(text)
    controlled.write_text(
        text.replace("exogenous = { 2 = [0] }", "").replace(
            '2 = { neighbors = [],  dynamics = "0" }', '2 = { neighbors = [1], dynamics = "0" }'
        )
    )
    for p in (small, controlled):
        spec, tasks = load_plan_spec(p)
        game = robust_game(design(spec), tasks, "1")
        assert len(scs_game._blocks(game)) > 4 * game.automaton.n_states  # many blocks per q
        scs_game.write_scs_game(tmp_path / p.stem, game)
        tf = read_scots_transitions(tmp_path / p.stem / "tf.scs")
        meta = json.loads((tmp_path / p.stem / "game.json").read_text())
        posts = _check_arrays(tf)
        for k in range(tf.no_states):
            for j in range(tf.no_inputs):
                got = tf.pre(k, j)
                assert list(got) == sorted(got)
        S, aut = game.n_states, game.automaton
        inputs = {tuple(o): j for j, o in enumerate(meta["inputs"])}
        want: dict[tuple[int, int], list[int]] = {}
        R = S // game.grid.n_cells
        for s in range(S):
            if not game.allowed[s]:
                continue
            own = game.grid.unravel(np.array([s // R]))[0]
            for q in range(aut.n_states):
                p_ = int(aut.delta[q, int(game.labels[s])])
                for t, lands in game.moves(s):
                    off = tuple((game.grid.unravel(np.array([t // R]))[0] - own).tolist())
                    dest = {meta["sink"] if x < 0 else p_ * S + x for x in lands}
                    want[(q * S + s, inputs[off])] = sorted(dest)
        assert {k: sorted(v) for k, v in posts.items()} == want


def test_scs_game_refused_with_its_estimate_only_when_it_does_not_fit(tmp_path):
    """No fixed transition limit: the export's bytes and seconds are estimated from the
    counts and compared with the games' memory budget and the tables' time budget."""
    from symabs.core.errors import ResourceRefusal
    from symabs.synthesis.scs_game import export_estimate, write_scs_game

    spec, tasks = load_plan_spec(EX / "synthesis_1d_safe.toml")
    game = robust_game(design(spec), tasks, "1")
    est = export_estimate(game)
    assert est.bytes > 0 and est.seconds > 0 and est.lines > est.transitions > 0
    with pytest.raises(ResourceRefusal) as exc:
        write_scs_game(tmp_path / "a", game, memory_limit=est.bytes - 1)
    assert "needs about" in str(exc.value) and "bytes" in str(exc.value)
    with pytest.raises(ResourceRefusal) as exc:
        write_scs_game(tmp_path / "b", game, time_limit_s=est.seconds / 2)
    assert "seconds" in str(exc.value)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    write_scs_game(tmp_path / "c", game, memory_limit=est.bytes)
    code, _, err = cli(
        "table",
        str(EX / "synthesis_1d_safe.toml"),
        "--agent",
        "1",
        "--export",
        str(tmp_path / "d"),
        "--format",
        "scs-game",
        "--budget",
        "1e-9",
    )
    assert code == 2 and "scs-game export" in err and "needs about" in err
