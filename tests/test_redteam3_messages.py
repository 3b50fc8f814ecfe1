"""Red team 3 (issue 24 item 6), ``redteam3/repro_messages.sh``: messages that named the
wrong thing (random bytes as "pickled data", a BOM as "Invalid statement", ``--cells -1,0``
as "got nothing", M = p/q with long p and q as "too large" for a value of 3.33) and
``--neighbours`` values that ended in a traceback or were rounded silently
(``[3.5, true]`` exported as cell ``[3, 1]``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from inprocess import cli

SPECS = Path(__file__).parent / "specs" / "redteam3"
S6 = str(SPECS / "section6.toml")


def _networkx_export(out: Path, neighbours: str) -> tuple[int, str, str]:
    """``symabs table S6 --agent 1 --export OUT --format networkx --neighbours JSON``."""
    return cli(
        "table",
        S6,
        "--agent",
        "1",
        "--export",
        str(out),
        "--format",
        "networkx",
        "--neighbours",
        neighbours,
        "--quiet",
    )


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("[1,2]", "expected a list of 1 cells"),
        ('{"2": [1e999, 3]}', "integer indices (no floats or bools)"),
        ('{"2": [3.5, true]}', "integer indices (no floats or bools)"),
        ('{"2": [3]}', "a cell is a list of 2 integer indices"),
        ('{"2": "3,4"}', "a cell is a list of 2 integer indices"),
    ],
)
def test_neighbours_values_are_validated_never_rounded(tmp_path, value, why) -> None:
    out = tmp_path / "a.json"
    code, _, err = _networkx_export(out, value)
    assert code == 2 and err.startswith("symabs table: error: --neighbours: "), err
    assert why in err and not out.exists()


def test_integer_neighbours_still_export(tmp_path) -> None:
    out = tmp_path / "b.json"
    code, _, err = _networkx_export(out, '{"2": [3, 4]}')
    assert code == 0, err
    j = json.loads(out.read_text())
    assert (j.get("edges") or j.get("links"))[0]["configuration"] == {"2": [3, 4]}


def test_a_bom_is_named(tmp_path) -> None:
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + (SPECS / "section6.toml").read_bytes())
    code, _, err = cli("verify", str(p))
    assert code == 2 and "byte-order mark" in err and "Invalid statement" not in err


def test_a_long_rational_names_its_part(tmp_path) -> None:
    q = "1" * 301 + "/" + "3" * 300  # = 3.33...: the numerator alone is beyond 1e300
    p = tmp_path / "m.toml"
    p.write_text((SPECS / "section6.toml").read_text().replace("M = 10", f'M = "{q}"'))
    code, _, err = cli("verify", str(p))
    assert code == 2 and "bounds.M: in p/q, the numerator: too large" in err


@pytest.mark.parametrize("cells", [["-1,0", "30,30"], ["30,30", "-1,0"]])
def test_negative_cells_are_named(cells) -> None:
    code, _, err = cli("table", S6, "--agent", "1", "--cells", *cells)
    assert code == 2 and "got nothing" not in err
    assert "non-negative" in err and "'-1,0'" in err


def test_random_bytes_are_not_called_pickled_data(tmp_path) -> None:
    import os

    (tmp_path / "x.npz").write_bytes(os.urandom(1000))
    p = tmp_path / "x.toml"
    p.write_text((SPECS / "npz_crc.toml").read_text().replace("npz_crc.npz", "x.npz"))
    code, _, err = cli("verify", str(p))
    assert code == 2 and "pickle" not in err and "network.neighbors" in err and "x.npz" in err


def test_horizon_zero_names_the_flag(tmp_path) -> None:
    code, _, err = cli(
        "plan", str(SPECS / "plan_section6.toml"), "--out", str(tmp_path), "--horizon", "0"
    )
    assert code == 2 and err.startswith("symabs plan: error: --horizon: ")


def test_a_store_of_agents_with_200_neighbours_refuses_with_readable_estimates(tmp_path):
    """`table --store` on the degrees 0..200 network: agents whose pattern counts exceed a
    float's range are refused with an order of magnitude (it was an internal error, exit 4:
    OverflowError in the estimate and in the GiB of the message)."""
    from symabs.core.errors import ResourceRefusal, _gib
    from symabs.engine.offset_patterns import pattern_seconds

    assert pattern_seconds(10**400, 8, 2) == float("inf")
    assert _gib(10**400) == "10^391 GiB"
    assert "10^391 GiB" in str(ResourceRefusal("x", 10**400, 2**33))
