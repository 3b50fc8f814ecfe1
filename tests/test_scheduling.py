"""Where work runs (symabs.scheduling): the forked Background of ``symabs run`` gives what the
work gives in process, raises the child's error once, never outlives its caller and stays
in process where a child is not allowed."""

from __future__ import annotations

import multiprocessing
import time
from pathlib import Path

import pytest

from symabs.errors import SpecError
from symabs.scheduling import Background, cores

TWO = pytest.mark.skipif(cores() < 2, reason="the child runs only with a second core")


def _square(x: int) -> int:
    return x * x


def _fail_once(path: str) -> None:
    with open(path, "a") as f:
        f.write("ran\n")
    raise ValueError("the work itself fails")


def _spec_error(_: object) -> None:
    raise SpecError("design.dt", "1/0", "not a number")


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _inside_a_pool(_: object) -> tuple[bool, int]:
    bg = Background(_square, 3)
    return bg.forked, bg.result()


@TWO
def test_the_child_gives_the_in_process_result():
    bg = Background(_square, 7)
    assert bg.forked and bg.result() == 49
    serial = Background(_square, 7, parallel=False)
    assert not serial.forked and serial.result() == 49


@TWO
def test_the_childs_error_is_raised_once(tmp_path: Path):
    log = tmp_path / "calls"
    with pytest.raises(ValueError, match="the work itself fails"):
        Background(_fail_once, str(log)).result()
    assert log.read_text() == "ran\n"  # not redone in process


@TWO
def test_a_library_error_reaches_the_caller():
    with pytest.raises(SpecError, match="design.dt"):
        Background(_spec_error, None).result()


@TWO
def test_cancel_ends_a_running_child():
    bg = Background(_sleep, 30.0)
    t0 = time.perf_counter()
    bg.cancel()
    assert time.perf_counter() - t0 < 10
    bg.cancel()  # twice is harmless


def test_a_daemonic_process_runs_the_work_itself():
    with multiprocessing.get_context("fork").Pool(1) as pool:
        forked, value = pool.apply(_inside_a_pool, (None,))
    assert (forked, value) == (False, 9)
