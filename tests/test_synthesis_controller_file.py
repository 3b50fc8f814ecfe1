"""Controller files (symabs.synthesis.controller) are validated before a replay: a
truncated or mistyped rank array, a missing ``agents`` table or a controller for another
task is bad input (exit 2) naming the file and the key, never an internal error or a silent
pass; ``table --format scs-game`` on a spec without ``[tasks]`` says what it exports."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from inprocess import cli

EX = Path(__file__).resolve().parent.parent / "examples"
SPEC = str(EX / "synthesis_1d_safe.toml")


@pytest.fixture(scope="module")
def controller(tmp_path_factory):
    out = tmp_path_factory.mktemp("ctrl")
    code, _, err = cli("synthesize", SPEC, "--out", str(out), "--no-falsify", "--no-simulate")
    assert code == 0, err
    with np.load(out / "controller.npz") as z:
        return {k: z[k] for k in z.files}


def _write(tmp_path, arrays):
    d = tmp_path / "tampered"
    d.mkdir(exist_ok=True)
    with open(d / "controller.npz", "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return d


def _header(arrays):
    return json.loads(bytes(arrays["header"]).decode())


def _with_header(arrays, head):
    return {**arrays, "header": np.frombuffer(json.dumps(head).encode(), dtype=np.uint8)}


def _tampered(arrays, how):
    if how == "short rank":
        return {**arrays, "rank_1": arrays["rank_1"][:, :-5]}
    if how == "float rank":
        return {**arrays, "rank_1": arrays["rank_1"].astype(np.float64)}
    if how == "no labels":
        return {k: v for k, v in arrays.items() if k != "labels_1"}
    head = _header(arrays)
    if how == "no agents":
        del head["agents"]
    elif how == "bad mode":
        head["agents"]["1"]["mode"] = "magic"
    return _with_header(arrays, head)


@pytest.mark.parametrize(
    "how, key",
    [
        ("short rank", "rank_1"),
        ("float rank", "rank_1"),
        ("no labels", "labels_1"),
        ("no agents", "agents"),
        ("bad mode", "agents.1.mode"),
    ],
)
def test_a_tampered_controller_is_bad_input(tmp_path, controller, how, key):
    d = _write(tmp_path, _tampered(controller, how))
    code, out, err = cli("simulate", SPEC, "--controller", str(d), "--no-falsify", "--steps", "3")
    assert code == 2, (out, err)
    assert "controller.npz" in err and key in err


def test_the_untampered_controller_replays(tmp_path, controller):
    d = _write(tmp_path, controller)
    code, out, err = cli("simulate", SPEC, "--controller", str(d), "--no-falsify", "--steps", "3")
    assert code == 0, err


def test_scs_game_without_tasks_names_what_it_exports(tmp_path):
    code, out, err = cli(
        "table",
        str(EX / "paper_section6.toml"),
        "--agent",
        "1",
        "--export",
        str(tmp_path / "g"),
        "--format",
        "scs-game",
    )
    assert code == 2
    assert "--format scs-game exports agent 1's robust game" in err
    assert "no [tasks] section" in err and not (tmp_path / "g").exists()


# -- review of issue 25, finding 3: violations, not bad input; keys named -------------------
PATROL = str(EX / "synthesis_patrol.toml")


@pytest.fixture(scope="module")
def patrol(tmp_path_factory):
    out = tmp_path_factory.mktemp("patrol")
    code, _, err = cli("synthesize", PATROL, "--out", str(out), "--no-falsify", "--no-simulate")
    assert code == 0, err
    with np.load(out / "controller.npz") as z:
        return {k: z[k] for k in z.files}


def _write_both(tmp_path, arrays, head):
    """A consistently tampered pair: controller.npz and its copy controller.json."""
    d = _write(tmp_path, _with_header(arrays, head))
    (d / "controller.json").write_text(json.dumps(head, indent=1, sort_keys=True) + "\n")
    return d


def _simulate(d, spec=PATROL, steps="30"):
    return cli("simulate", spec, "--controller", str(d), "--no-falsify", "--steps", steps)


def test_a_lasso_cell_outside_post_is_a_counted_violation(tmp_path, patrol):
    head = _header(patrol)
    cyc = head["agents"]["1"]["lasso"]["cycle"]
    cyc[len(cyc) // 2] = [300]  # inside the grid, not a successor of its step
    code, out, err = _simulate(_write_both(tmp_path, patrol, head))
    assert code == 1, (out, err)
    assert "not in their Post" in out and "targets" not in err


@pytest.mark.parametrize(
    "where, cell, key",
    [("cycle", [9999], "agents.1.lasso.cycle[0]"), ("cycle", [182, 0], "agents.1.lasso.cycle[0]")],
)
def test_a_cell_off_the_grid_is_bad_input_naming_the_key(tmp_path, patrol, where, cell, key):
    head = _header(patrol)
    head["agents"]["1"]["lasso"][where][0] = cell
    code, out, err = _simulate(_write_both(tmp_path, patrol, head))
    assert code == 2, (out, err)
    assert key in err


def test_a_lasso_that_does_not_start_in_the_initial_cell_is_bad_input(tmp_path, patrol):
    head = _header(patrol)
    head["agents"]["1"]["lasso"]["prefix"][0] = [100]
    code, out, err = _simulate(_write_both(tmp_path, patrol, head))
    assert code == 2, (out, err)
    assert "agents.1.lasso" in err and "initial cell" in err


def test_labels_out_of_range_are_bad_input(tmp_path, controller):
    d = _write(tmp_path, {**controller, "labels_1": np.full_like(controller["labels_1"], 200)})
    code, out, err = cli("simulate", SPEC, "--controller", str(d), "--no-falsify", "--steps", "3")
    assert code == 2, (out, err)
    assert "labels_1" in err and "internal error" not in err


def test_controller_json_must_match_the_npz_header(tmp_path, patrol):
    head = _header(patrol)
    d = _write_both(tmp_path, patrol, head)
    assert _simulate(d)[0] == 0
    (d / "controller.json").write_text(json.dumps({**head, "horizon_steps": 99}))
    code, out, err = _simulate(d, steps="3")
    assert code == 2 and "controller.json differs" in err and "horizon_steps" in err
    (d / "controller.npz").unlink()
    code, out, err = _simulate(d, steps="3")
    assert code == 2 and "controller.npz is required" in err
