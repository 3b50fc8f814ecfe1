"""Red team 3 (issue 24 item 6), ``redteam3/repro_generate.sh``: ``generate`` checked its
seed after the work (a traceback), overflowed on a tiny degree, ran out of memory or time
inside the documented ranges, wrote a ring of one agent its own verify refuses, put the
output name unescaped into the TOML, and wrote through a planted symlink."""

from __future__ import annotations

import os
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from inprocess import cli

from symabs.spec.generate import rgg_edges, toml_string
from symabs.spec.parse import load_spec


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["rgg", "--agents", "10", "--seed", "-1"], "--seed"),
        (["rgg", "--agents", "10", "--degree", "1e-300"], "--degree"),
        (["rgg", "--agents", "10", "--degree", "nan"], "--degree"),
        (["rgg", "--agents", "10", "--degree", "inf"], "--degree"),
        (["rgg", "--agents", "2000000", "--degree", "100"], "--agents"),  # was a MemoryError
        (["rgg", "--agents", "500000", "--degree", "100"], "--agents"),  # was > 90 s
        (["ring", "--agents", "1"], "--agents"),  # a self-loop its verify refused
    ],
)
def test_generate_flags_are_checked_before_any_work(tmp_path, argv, flag) -> None:
    out = tmp_path / "a.toml"
    code, _, err = cli("generate", *argv, "--out", str(out))
    assert code == 2 and err.startswith(f"symabs generate: error: {flag}: "), err
    assert not out.exists() and not out.with_suffix(".npz").exists()


def test_the_budget_flag_raises_the_limit(tmp_path) -> None:
    code, _, err = cli(
        "generate",
        "rgg",
        "--agents",
        "300",
        "--degree",
        "100",
        "--budget",
        "0.001",
        "--out",
        str(tmp_path / "a.toml"),
    )
    assert code == 2 and "--budget" in err


def test_a_tiny_degree_is_fast_and_right(tmp_path) -> None:
    """The buckets are capped at about N (a radius of 1e-6 once asked for 1e12 of them);
    the edges equal the brute-force oracle's."""
    rng = np.random.default_rng(0)
    pts = rng.random((400, 2))
    for radius in (1e-9, 0.01, 0.08, 0.5, 2.0):
        indptr, indices = rgg_edges(pts, radius)
        d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
        want = (d2 <= radius**2) & ~np.eye(len(pts), dtype=bool)
        got = np.zeros_like(want)
        rows = np.repeat(np.arange(len(pts)), np.diff(indptr))
        got[rows, indices] = True
        assert np.array_equal(got, want), radius


def test_the_output_name_is_escaped_in_the_toml(tmp_path) -> None:
    out = tmp_path / 'q" # x.toml'
    code, _, err = cli("generate", "rgg", "--agents", "50", "--out", str(out))
    assert code == 0, err
    doc = tomllib.loads(out.read_text())
    assert doc["network"]["neighbors"] == 'q" # x.npz'
    assert len(load_spec(out).agents) == 50


@pytest.mark.parametrize("name", ['a"b', "a\\b", "tab\there", "é", "#", "x\ny"])
def test_toml_string_round_trips(name) -> None:
    """The oracle is tomllib: the string reads back as the name."""
    assert tomllib.loads(f"k = {toml_string(name)}")["k"] == name


def test_generate_never_writes_through_a_planted_symlink(tmp_path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("victim")
    os.symlink(victim, tmp_path / "sym.npz")
    os.symlink(victim, tmp_path / "sym2.toml")
    for name in ("sym.toml", "sym2.toml"):
        code, _, err = cli("generate", "rgg", "--agents", "20", "--out", str(tmp_path / name))
        assert code == 0, err
    assert victim.read_text() == "victim"
    assert not (tmp_path / "sym.npz").is_symlink() and not (tmp_path / "sym2.toml").is_symlink()
    assert len(load_spec(tmp_path / "sym.toml").agents) == 20
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".partial")]


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=40))
def test_toml_string_round_trips_any_text(name) -> None:
    """Any valid Unicode text reads back through tomllib (the independent oracle)."""
    assert tomllib.loads(f"k = {toml_string(name)}\n")["k"] == name


def test_toml_string_refuses_lone_surrogates() -> None:
    with pytest.raises(ValueError, match="not valid Unicode"):
        toml_string("a\udcffb")
