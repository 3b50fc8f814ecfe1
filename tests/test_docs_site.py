"""The documentation site is whole (issue 26 item 6): guides, API reference, gallery.

``sphinx-build -W -q -b html docs OUT`` builds it (about 25 s: not run here); these checks are
the parts a new guide, module or example would silently miss: every Markdown guide is in the
toctree, every module of the package in ``docs/api.rst``, every bundled example with a design in
the gallery, and each gallery figure on its page.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def test_every_guide_is_in_the_toctree():
    index = (DOCS / "index.rst").read_text()
    listed = set(re.findall(r"^   ([\w-]+)$", index, re.M))
    guides = {p.stem for p in DOCS.glob("*.md")}
    assert guides - listed == set(), f"not in docs/index.rst: {sorted(guides - listed)}"
    assert "api" in listed


def test_every_module_is_in_the_api_reference():
    api = set(re.findall(r"automodule:: ([\w.]+)", (DOCS / "api.rst").read_text()))
    modules = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in (ROOT / "symabs").rglob("*.py")
        if p.name not in ("__init__.py", "__main__.py")
    }
    assert modules - api == set(), f"not in docs/api.rst: {sorted(modules - api)}"
    assert api - modules == set(), f"docs/api.rst names missing modules: {sorted(api - modules)}"


def test_markdown_guides_go_through_myst():
    conf = (DOCS / "conf.py").read_text()
    assert '"myst_parser"' in conf and '".md": "markdown"' in conf


def _gallery():
    sys.path.insert(0, str(DOCS))
    try:
        import gallery
    finally:
        sys.path.remove(str(DOCS))
    return gallery


def test_the_gallery_has_every_example_with_a_design():
    with_design = {
        p.name
        for p in (ROOT / "examples").glob("*.toml")
        if "bounds" in tomllib.loads(p.read_text())
    }
    shown = {name for name, _ in _gallery().EXAMPLES}
    assert shown == with_design
    page = (DOCS / "gallery.md").read_text()
    for name in shown:
        assert f"_build/gallery/{name.replace('.toml', '.png')}" in page, name
    for name in _gallery().PLANS:
        assert f"_build/gallery/{name.replace('.toml', '_plan.png')}" in page, name


@pytest.mark.slow
def test_the_gallery_draws_its_figures(tmp_path):
    import matplotlib.image as mpimg
    import numpy as np

    g = _gallery()
    paths = g.build(tmp_path)
    want = [n.replace(".toml", ".png") for n, _ in g.EXAMPLES]
    assert [p.name for p in paths] == want + [n.replace(".toml", "_plan.png") for n in g.PLANS]
    for p in paths:
        img = mpimg.imread(p)
        assert img.shape[0] > 200 and img.shape[1] > 200
        ink = np.asarray(img[..., :3]).std(axis=(0, 1))
        assert (ink > 0.05).all(), f"{p.name} looks blank"
