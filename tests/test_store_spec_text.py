"""A store keeps the spec's *text* (Definitions 3.4, 3.16: every TS_i it holds is built from
that text's design), so a :class:`~symabs.spec.model.Spec` object whose sections say something
else than its text (``dataclasses.replace``) is refused: by :func:`build_store` before any table
is written, naming the section, and by :meth:`Store.check_spec` when a reader passes one.

Found by the hostile review r7 (issue 27, round 7): after the client stopped deriving the
design, such a Spec gave a signed store of the text's design (dt = 1/9) that ``check_spec``
accepted for a caller whose object said dt = 1/20 (time:tbar); at 3730d66 it gave a signed
store that ``open_store`` refused, or a bare KeyError.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import pytest

from symabs.core.errors import SpecError
from symabs.engine.store import build_store, open_store
from symabs.engine.store_files import spec_sections
from symabs.spec.generate import ring
from symabs.spec.model import Spec
from symabs.spec.parse import parse_spec

pytest.importorskip("zarr")

TEXT = ring(6, half_width=2)  # dt omitted: the design chooses 1/9


def _dt_changed() -> Spec:
    spec = parse_spec(TEXT)
    return dataclasses.replace(spec, design=dataclasses.replace(spec.design, dt=Fraction(1, 20)))


def test_a_spec_whose_design_is_not_its_texts_is_refused(tmp_path) -> None:
    with pytest.raises(SpecError, match=r"^design: .*\[design\] differs from what its text says"):
        build_store(_dt_changed(), tmp_path / "s.zarr")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".s.zarr.lock"]  # no store


def test_agents_left_out_of_the_object_are_refused_not_dropped(tmp_path) -> None:
    spec = parse_spec(TEXT)
    part = dataclasses.replace(spec, agents={k: spec.agents[k] for k in ("1", "2", "3")})
    with pytest.raises(SpecError, match=r"^agents: .*\[agents\] differs"):
        build_store(part, tmp_path / "s.zarr")
    more = dataclasses.replace(spec, agents={**spec.agents, "7": spec.agents["1"]})
    with pytest.raises(SpecError, match=r"^agents: "):  # not a KeyError in a planning task
        build_store(more, tmp_path / "t.zarr")


def test_check_spec_refuses_an_object_that_is_not_its_text(tmp_path) -> None:
    spec = parse_spec(TEXT)
    st = build_store(spec, tmp_path / "s.zarr")
    store = open_store(st.path)
    store.check_spec(spec)  # the text's own Spec: accepted
    with pytest.raises(SpecError, match="sections are not what its text"):
        store.check_spec(_dt_changed())  # the stored text, another design


def test_sections_are_what_the_spec_says_not_how_it_is_written() -> None:
    """Independent of the text's layout (comments, spacing, from_dict), and of every section."""
    a = parse_spec(TEXT)
    b = Spec.from_dict(a.to_dict())
    assert spec_sections(a) == spec_sections(b) and b.text != a.text
    changed = spec_sections(_dt_changed())
    assert {k for k in changed if changed[k] != spec_sections(a)[k]} == {"design"}
    assert st_built_from_dict(b)


def st_built_from_dict(spec: Spec) -> bool:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        return len(build_store(spec, Path(d) / "d.zarr", agents=["1"]).tables) == 1


def test_a_process_that_has_the_text_cached_still_compares_the_object(tmp_path) -> None:
    """The tasks keep the parsed text per process: a second build of the same text from an
    object with one agent more is still refused naming [agents] (it was a ValueError)."""
    spec = parse_spec(TEXT)
    build_store(spec, tmp_path / "a.zarr", agents=["1"])  # the text's spec now cached here
    more = dataclasses.replace(spec, agents={**spec.agents, "7": spec.agents["1"]})
    with pytest.raises(SpecError, match=r"^agents: "):
        build_store(more, tmp_path / "b.zarr")
