"""``symabs formulas --constraints`` (issue 13, wiring): the derived constraints of Theorems
5.1, 5.5 and Corollaries 5.3, 5.6, with a spec's numbers, as ``verify`` reports them."""

from __future__ import annotations

import json
from decimal import Decimal
from fractions import Fraction as F
from pathlib import Path

import pytest
from inprocess import cli

ROOT = Path(__file__).resolve().parent.parent
SECTION6 = str(ROOT / "examples" / "paper_section6.toml")


@pytest.fixture(scope="module")
def section6_json():
    code, out, err = cli("formulas", "--constraints", "--json", SECTION6)
    assert code == 0, err
    return json.loads(out)


def _inside(enclosure: list[str], q: F) -> bool:
    lo, hi = (F(Decimal(x)) for x in enclosure)
    return lo <= q <= hi


def test_section6_numbers_exact_and_equal_to_verify(section6_json):
    sc = section6_json["spec"]
    assert sc["theorem"] == "5.5" and sc["dt"] == "3/14" and sc["dmax"] == "9/14"
    assert sc["dt_sup"] == "6/13" and sc["dmax_sup"] == "135/196" and sc["admissible"]
    code, out, _ = cli("verify", "--json", "--no-falsify", "--time-budget", "0", SECTION6)
    js = json.loads(out)
    assert code == 0 and js["theorem"] == sc["theorem"]
    assert _inside(js["dt_sup"], F(6, 13)) and _inside(js["dmax_sup"], F(135, 196))


def test_verdicts_and_exit_code(section6_json):
    v = section6_json["verdicts"]
    assert v["5.1"] == v["5.5"] == "agrees"
    assert "docs/errata.md #4" in v["5.3"] and "docs/errata.md #4" in v["5.6"]
    fams = section6_json["families"]
    assert [f["theorem"] for f in fams] == ["5.1", "5.5", "5.3", "5.6"]
    assert all(c["verdict"] == "agrees" or c["erratum"] for f in fams for c in f["comparisons"])


def test_table_and_latex_and_one_theorem():
    from symabs.theory.derivations import TABLE_HEADER

    code, out, _ = cli("formulas", "--constraints", SECTION6)
    assert code == 0
    assert out.splitlines()[0].split() == list(TABLE_HEADER)
    assert (
        "135/196" in out and "6/13" in out and "5.6: disagrees (xi:dfn, docs/errata.md #4)" in out
    )
    code, out, _ = cli("formulas", "--constraints", "--theorem", "5.5", "--latex")
    assert code == 0 and r"\subsection*{Theorem 5.5" in out and "Corollary" not in out
    code, out, _ = cli("formulas", "--constraints", "--theorem", "5.1", "--json")
    d = json.loads(out)
    assert code == 0 and [f["theorem"] for f in d["families"]] == ["5.1"] and d["spec"] is None


def test_exit_code_follows_the_comparisons():
    from types import SimpleNamespace as NS

    from symabs.cli.commands import _constraints_exit

    def rep(*cs):
        return NS(families=[NS(comparisons=[NS(verdict=v, erratum=e) for v, e in cs])])

    assert _constraints_exit(rep(("agrees", None), ("disagrees", "docs/errata.md #4"))) == 0
    assert _constraints_exit(rep(("agrees", None), ("disagrees", None))) == 1
    assert _constraints_exit(rep(("undecided", None))) == 3
    assert _constraints_exit(rep(("undecided", None), ("disagrees", None))) == 1
    assert _constraints_exit(rep(("undecided", "docs/errata.md #4"))) == 0


def test_plot_region(tmp_path, saved_figures):
    seen = saved_figures
    p = tmp_path / "region.png"
    code, out, err = cli(
        "formulas", "--constraints", "--theorem", "5.5", SECTION6, "--plot", str(p)
    )
    assert code == 0, err
    assert p.read_bytes()[:4] == b"\x89PNG"
    ((ax,),) = [f.axes for f in seen]  # the drawn artists, not the file size
    assert any(ln.get_label().startswith("design (3/14, 9/14)") for ln in ax.lines)
    assert ax.get_xlabel().startswith("dt") and ax.get_ylabel().startswith("d_max")


def test_m_mode_unchanged_and_exclusive():
    code, out, _ = cli("formulas", "--m", "3", "--json")
    d = json.loads(out)
    assert code == 0 and d["ok"] and [f["k"] for f in d["formulas"]] == [1, 2, 3]
    code, out, err = cli("formulas", "--m", "3", "--constraints")
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and "--constraints" in err
    code, out, err = cli("formulas")
    assert code == 2 and len(err.splitlines()) == 1
