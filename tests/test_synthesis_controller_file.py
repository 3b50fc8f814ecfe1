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
