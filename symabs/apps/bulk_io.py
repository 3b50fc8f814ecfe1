"""Bulk output of the exports (:mod:`symabs.apps.export`): integers as decimal text at
full speed (:func:`decimal_lines`) and files that appear under their names only when
complete (:func:`complete_files`)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..core.signals import signals_held

__all__ = ["BLOCK", "decimal_lines", "complete_files"]

_QUAD = np.frombuffer("".join(f"{k:04d}" for k in range(10_000)).encode(), dtype=np.uint32)
_NEWLINE = np.frombuffer(b"\n\0\0\0", dtype=np.uint32)[0]
BLOCK = 1 << 20  #: values formatted per block by :func:`decimal_lines`


def decimal_lines(values: np.ndarray, block: int = BLOCK) -> Iterator[bytes]:
    """Non-negative integers as decimal text, one per line (``"%d\\n"``), in blocks of
    ``block`` values, without a Python loop over values and without ``np.savetxt``: below
    65,536 each value's line is gathered from a table of the lines of 0 .. max (eight bytes
    each); larger values are written into four-digit groups from a table of the 10,000
    groups.  One boolean mask per block then cuts the padding (and leading zeros).

    Examples
    --------
    >>> b"".join(decimal_lines(np.array([0, 7, 10, 9999, 10000, 123456789012])))
    b'0\\n7\\n10\\n9999\\n10000\\n123456789012\\n'
    >>> b"".join(decimal_lines(np.array([3, 41, 0])))
    b'3\\n41\\n0\\n'
    """
    a = np.asarray(values).ravel()
    if a.size and int(a.min()) < 0:
        raise ValueError("decimal_lines writes non-negative integers")
    top = int(a.max()) if a.size else 0
    if top < 65_536:
        yield from _small_lines(a, top, block)
        return
    groups = -(-len(str(top)) // 4)
    width = 4 * groups
    cols = np.arange(4 * (groups + 1))
    tens = [10**d for d in range(1, len(str(top)))]
    for s in range(0, len(a), block):
        x = a[s : s + block].astype(np.int64)
        words = np.empty((len(x), groups + 1), dtype=np.uint32)
        words[:, groups] = _NEWLINE
        rest = x
        for g in range(groups - 1, -1, -1):
            words[:, g] = _QUAD[rest % 10_000]
            rest = rest // 10_000
        digits = np.ones(len(x), dtype=np.int64)
        for t in tens:
            digits += x >= t
        keep = (cols >= width - digits[:, None]) & (cols <= width)
        yield words.view(np.uint8).reshape(len(x), -1)[keep].tobytes()


_KEEP = np.arange(8)[None, :] < np.arange(9)[:, None]  # row L: the first L of 8 bytes


def _small_lines(a: np.ndarray, top: int, block: int) -> Iterator[bytes]:
    """:func:`decimal_lines` of values 0 .. top < 65,536: a gather of eight-byte lines."""
    text = [f"{v}\n".encode() for v in range(top + 1)]
    lengths = np.array([len(t) for t in text], dtype=np.uint8)
    lines = np.frombuffer(b"".join(t.ljust(8, b"\0") for t in text), dtype=np.uint64)
    for s in range(0, len(a), block):
        x = a[s : s + block]
        yield lines[x].view(np.uint8).reshape(len(x), 8)[_KEEP[lengths[x]]].tobytes()


@contextlib.contextmanager
def complete_files(*paths: Path) -> Iterator[list[Path]]:
    """Temporary names (``.STEM.partial.SUFFIX`` beside each path, the suffix kept for
    writers that read it) to write to, in their directories (made when missing, removed
    again when the block fails); all renamed onto their paths when the block ends normally
    (a SIGTERM or SIGINT then waits until the last rename), all removed when it raises: an
    interrupted export leaves no half-written file under its name, no mix of new and old
    files, and no directory it made.

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp())
    >>> with complete_files(d / "a.txt", d / "b.txt") as (a, b):
    ...     _ = a.write_text("A"), b.write_text("B")
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """
    tmp = [p.with_name(f".{p.stem}.partial{p.suffix}") for p in paths]
    made = _make_parents(paths)
    ok = False
    try:
        yield tmp
        with signals_held():  # all renamed or none: a SIGTERM/SIGINT waits for the renames
            for t, p in zip(tmp, paths, strict=True):
                os.replace(t, p)
        ok = True
    finally:
        for t in tmp:
            t.unlink(missing_ok=True)
        for d in [] if ok else reversed(made):  # the directories made here, if empty
            with contextlib.suppress(OSError):
                d.rmdir()


def _make_parents(paths: tuple[Path, ...]) -> list[Path]:
    """Create the missing directories above ``paths``; the ones created, outermost first."""
    made: list[Path] = []
    for parent in dict.fromkeys(p.parent for p in paths):
        missing = [d for d in (parent, *parent.parents) if not os.path.lexists(d)]
        parent.mkdir(parents=True, exist_ok=True)
        made += [d for d in reversed(missing) if d not in made]
    return made
