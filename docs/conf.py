"""Sphinx configuration: the guides (Markdown, through myst-parser), the API reference (numpydoc
docstrings) and the gallery (figures of the examples drawn at build time: docs/gallery.py)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

project = "symabs"
author = "the symabs developers"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "api/generated"]
myst_heading_anchors = 3  # `[text](spec.md#numbers)` links between the guides
myst_enable_extensions = ["dollarmath"]
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_typehints = "none"
html_theme = "alabaster"
suppress_warnings = ["ref.python"]


def _escape_bars(app, what, name, obj, options, lines):  # noqa: ANN001, ARG001
    """The docstrings write |x| for norms, which reStructuredText reads as substitutions:
    escape the bars outside doctest blocks (after numpydoc's own processing)."""
    in_doctest = False
    for k, line in enumerate(lines):
        s = line.lstrip()
        if s.startswith(">>>"):
            in_doctest = True
            continue
        if in_doctest:
            if not s:
                in_doctest = False
            continue
        lines[k] = line.replace("|", r"\|")


def _gallery(app):  # noqa: ANN001
    """Draw the gallery's figures (docs/gallery.py) before any page is read."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import gallery

    gallery.build()


def setup(app):  # noqa: ANN001, ANN201
    app.connect("autodoc-process-docstring", _escape_bars, priority=600)
    app.connect("builder-inited", _gallery)
    return {"parallel_read_safe": True}
