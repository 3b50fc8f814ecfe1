"""``symabs run``'s figures drawn by a forked child (issue 27 item 3, symabs.cli.run._Drawer).

The child imports matplotlib while the job runs, draws control.png from the certificate
(controler:consistency, Definition 3.14) and figure.png from the panels (Section 6); the
job's own process never loads matplotlib.  What is written is what the in-process drawing
writes: report.json, figure.png and control.png, or nothing at all when drawing fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from inprocess import cli

from symabs.core.scheduling import cores

ROOT = Path(__file__).resolve().parent.parent
LINE = str(ROOT / "examples" / "line1d.toml")
TWO = pytest.mark.skipif(cores() < 2, reason="the figure process needs a second core")

_PROBE = """
import contextlib, io, json, sys
from symabs.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "matplotlib": "matplotlib" in sys.modules}))
"""


@TWO
def test_run_draws_both_figures_without_loading_matplotlib(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run(
        [sys.executable, "-c", _PROBE, "run", LINE, "--out", str(out), "--no-compare"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    assert json.loads(r.stdout.splitlines()[-1]) == {"rc": 0, "matplotlib": False}, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["control.png", "figure.png", "report.json"]
    for name in ("control.png", "figure.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow  # a whole run each (2-3 s quiet, 8-11 s at load 9)
@TWO
def test_a_matplotlib_that_does_not_import_is_bad_input(tmp_path, monkeypatch):
    import symabs.plot

    def broken(**kw):
        raise ImportError("libpng is missing")

    monkeypatch.setattr(symabs.plot, "new_figure", broken)  # the forked child inherits it
    out = tmp_path / "o"
    code, _, err = cli("run", LINE, "--out", str(out), "--no-compare")
    assert code == 2, err
    assert "matplotlib does not import (libpng is missing)" in err
    assert not out.exists()


@pytest.mark.slow  # a whole run each (2-3 s quiet, 8-11 s at load 9)
@TWO
def test_a_failed_drawing_leaves_no_file(tmp_path, monkeypatch):
    import tempfile

    from symabs.plot.section6 import Section6Figure

    def broken(self, path=None):  # figure.png's last step, in the child and in process
        Path(path).write_bytes(b"half a png")
        raise OSError("disk full")

    monkeypatch.setattr(Section6Figure, "save", broken)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # the child's directory goes here
    out = tmp_path / "o"
    out.mkdir()
    (out / "figure.png").write_bytes(b"an earlier figure")
    code, _, err = cli("run", LINE, "--out", str(out), "--no-compare")
    assert code == 4 and "disk full" in err
    assert sorted(p.name for p in out.iterdir()) == ["figure.png"]  # untouched, no report
    assert (out / "figure.png").read_bytes() == b"an earlier figure"
    assert not list(tmp_path.glob("symabs-run-figures-*"))  # the child's directory is gone


def _lost(job):
    """A figure process that dies without a word (as if killed)."""
    import os

    if os.getpid() != job[2]:
        os._exit(0)


@pytest.mark.slow  # a whole run each (2-3 s quiet, 8-11 s at load 9)
@TWO
def test_a_lost_figure_process_is_redone_in_process(tmp_path, monkeypatch):
    import symabs.cli.run

    monkeypatch.setattr(symabs.cli.run, "_draw_when_sent", _lost)
    out = tmp_path / "o"
    code, _, err = cli("run", LINE, "--out", str(out), "--no-compare")
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["control.png", "figure.png", "report.json"]
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
