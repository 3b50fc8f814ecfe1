"""Output helpers of the CLI: JSON for machines, aligned tables for people."""

from __future__ import annotations

import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "print_json",
    "json_text",
    "table",
    "fit_table",
    "clip",
    "terminal_width",
    "root_cause_lines",
    "obligation_table",
    "obligation_summary",
    "SUMMARY_ROWS",
    "say",
    "Progress",
    "MARK",
    "replace_file",
    "write_file",
    "budget_factor",
    "check_out_dir",
    "try_writing",
]

MARK = "..."  #: the end of a cell or line cut to fit the terminal (``--wide``: never cut)
_MIN_COLUMN = 8  #: a column is cut to no fewer characters (its marker included)
_MAX_ROOTS = 20  #: root causes listed on the terminal (``--json`` has them all)
#: above this many obligations verify's table groups the per-agent ones (``--wide``: every row)
SUMMARY_ROWS = 60
_PER_AGENT = re.compile(r"(agent|bounds)\.([^.]+)\.(.+)")
_RANK = {"refuted": 0, "unknown": 1, "passed": 2, "proved": 3}


def budget_factor(text: str) -> float:
    """``--budget F``: a number in (0, 10^6] that multiplies every default budget (here, a
    leaf of the CLI, so that every command module can use it)."""
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not 0 < v <= 1e6:
        raise argparse.ArgumentTypeError(f"must be in (0, 1e6]; got {text}")
    return v


def check_out_dir(text: str, flag: str = "--out", files: Sequence[str] = ()) -> Path:
    """The directory an output flag names (``--out`` of ``run``, ``plan``, ``synthesize``,
    ``simulate``; ``table --export D --format scs``), checked before any work: a directory
    or creatable as one, writable, and each name of ``files`` in it a file if it exists.

    Every path component is looked at without following a final symlink: a symlink to
    nothing (at the path or above it) is refused, as is a file on the way.  Writability is
    tried, not only asked (``os.access`` says yes to root even in ``/proc``): a private
    file is created in the directory (or a private directory in its nearest existing
    ancestor) and removed at once.  Raises :class:`~symabs.core.errors.BadArgument` naming
    ``flag``; nothing is left behind.

    Examples
    --------
    >>> import tempfile, os
    >>> d = Path(tempfile.mkdtemp())
    >>> check_out_dir(str(d / "new" / "out")) == d / "new" / "out", os.listdir(d)
    (True, [])
    >>> os.symlink(d / "nowhere", d / "dangling")
    >>> check_out_dir(str(d / "dangling"))
    Traceback (most recent call last):
    ...
    symabs.core.errors.BadArgument: --out: is a symlink to nothing ...
    """
    from ..core.errors import BadArgument

    if not text.strip():
        raise BadArgument(flag, text, "expected a directory path (use . for here)")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise BadArgument(flag, text, "exists and is not a directory")
    above = out
    while not os.path.lexists(above):
        above = above.parent
    if not above.exists():  # a symlink whose target is missing: mkdir would fail on it
        where = "is" if above == out else f"lies under {str(above)!r}, which is"
        raise BadArgument(flag, text, f"{where} a symlink to nothing ({os.readlink(above)!r})")
    if not above.is_dir():
        raise BadArgument(flag, text, f"{str(above)!r} is not a directory")
    try_writing(flag, text, above, exists=above == out)
    for name in files:
        if os.path.lexists(out / name) and not (out / name).is_file():
            raise BadArgument(flag, text, f"{str(out / name)!r} exists and is not a file")
    return out


def try_writing(flag: str, text: str, where: Path, *, exists: bool = True) -> None:
    """A private file in the directory ``where`` (``exists``: the output goes there), else
    a private directory in it, created and removed at once: a
    :class:`~symabs.core.errors.BadArgument` naming ``flag`` when that fails."""
    from ..core.errors import BadArgument

    if not os.access(where, os.W_OK | os.X_OK):
        raise BadArgument(flag, text, f"{str(where)!r} is not writable")
    try:
        if exists:
            fd, probe = tempfile.mkstemp(dir=where, prefix=".symabs-probe-")
            os.close(fd)
            os.unlink(probe)
        else:
            os.rmdir(tempfile.mkdtemp(dir=where, prefix=".symabs-probe-"))
    except OSError as exc:
        what, why = "file" if exists else "directory", exc.strerror or str(exc)
        raise BadArgument(
            flag, text, f"a {what} cannot be created in {str(where)!r} ({why})"
        ) from None


def replace_file(path: Path, write: Callable[[Path], Any]) -> None:
    """Make ``path`` the file ``write`` produces: it writes a new private file beside it
    (created exclusively), which then replaces ``path`` in one rename.  A symlink planted at
    ``path`` is replaced, never followed, and a failure leaves ``path`` as it was.

    Examples
    --------
    >>> import tempfile, os
    >>> d = Path(tempfile.mkdtemp()); (d / "victim").write_text("ORIGINAL")
    8
    >>> os.symlink(d / "victim", d / "out.json")
    >>> write_file(d / "out.json", "{}")
    >>> (d / "victim").read_text(), (d / "out.json").is_symlink()
    ('ORIGINAL', False)
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(Path(tmp))
        mask = os.umask(0o022)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # as an ordinary new file (mkstemp's is 0600)
        os.replace(tmp, path)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


def write_file(path: Path, text: str) -> None:
    """``path`` holds ``text`` (:func:`replace_file`: never through a planted symlink)."""
    replace_file(path, lambda p: p.write_text(text))


def _clean(obj: Any) -> Any:
    """Replace non-finite floats by None so that the JSON is valid and never shows nan/inf."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def json_text(obj: Any, indent: int | None = 2) -> str:
    """``obj`` as valid JSON text (non-finite floats become null, never NaN or Infinity)."""
    return json.dumps(_clean(obj), indent=indent, default=str, allow_nan=False)


def print_json(obj: Any) -> None:
    """Write ``obj`` as indented JSON on stdout (non-finite floats become null)."""
    sys.stdout.write(json_text(obj) + "\n")


def table(rows: list[list[str]], header: list[str]) -> str:
    """An aligned plain-text table."""
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def terminal_width() -> int | None:
    """The columns output is cut to when stdout is a terminal: its width
    (``shutil.get_terminal_size``, which honours ``$COLUMNS``), at least 40.  None (nothing is
    cut) when stdout is a file or a pipe, so logs and scripts get every character."""
    import shutil

    isatty = getattr(sys.stdout, "isatty", None)
    if not (callable(isatty) and isatty()):
        return None
    return max(40, shutil.get_terminal_size().columns)


def clip(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters, ending with :data:`MARK` when cut.

    Examples
    --------
    >>> clip("certified 1.41421", 12), clip("short", 12)
    ('certified...', 'short')
    """
    return text if len(text) <= width else text[: max(0, width - len(MARK))] + MARK


def fit_table(
    rows: list[list[str]], header: list[str], *, width: int | None = None, wide: bool = False
) -> str:
    """:func:`table` cut to ``width`` columns (default: the terminal's): the widest columns
    are narrowed first (to no fewer than 8 characters), every cut cell ends with :data:`MARK`;
    ``wide`` keeps the full table.

    Examples
    --------
    >>> print(fit_table([["refuted", "a long claim about L1"]], ["status", "claim"], width=22))
    status   claim
    -------  -------------
    refuted  a long cla...
    """
    width = terminal_width() if width is None else width
    if wide or width is None:
        return table(rows, header)
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    spare = width - (sum(widths) + 2 * (len(widths) - 1))
    while spare < 0:  # one character at a time off the widest (the rightmost of equals)
        k = max(range(len(widths)), key=lambda j: (widths[j], j))
        if widths[k] <= _MIN_COLUMN:
            break
        widths[k] -= 1
        spare += 1
    cut_rows = [[clip(str(c), w) for c, w in zip(r, widths, strict=True)] for r in rows]
    return table(cut_rows, [clip(h, w) for h, w in zip(header, widths, strict=True)])


def _floor6(text: str) -> str:
    """A decimal lower bound rounded down to 6 significant digits (still a lower bound).

    Examples
    --------
    >>> _floor6("2.9999999999999999999"), _floor6("-0.0012345678")
    ('2.99999', '-0.00123457')
    """
    from decimal import ROUND_FLOOR, Context, Decimal, InvalidOperation

    try:
        d = Decimal(text)
    except (InvalidOperation, TypeError, ValueError):
        return str(text)
    if not d.is_finite():
        return str(text)
    return str(Context(prec=6, rounding=ROUND_FLOOR).plus(d))


def _cause(o: dict[str, Any]) -> str:
    """What refuted an obligation by its own check: declared and certified values, the margin,
    the counterexample (compact JSON)."""
    cx = o.get("counterexample") or {}
    parts = []
    if "declared" in cx:
        parts.append(f"declared {cx['declared']}")
        if cx.get("certified") is not None:
            parts.append(f"certified {cx['certified']}")
        if cx.get("lower_bound") is not None:
            parts.append(f"witnessed >= {_floor6(cx['lower_bound'])}")
        cx = cx.get("points", cx)
    elif o.get("margin") is not None:
        parts.append(f"margin {o['margin']}")
    if cx:
        parts.append("counterexample " + json.dumps(cx, separators=(",", ":"), default=str))
    elif o.get("detail"):
        parts.append(o["detail"])
    return ", ".join(parts)


def root_cause_lines(
    js: dict[str, Any], *, width: int | None = None, wide: bool = False
) -> list[str]:
    """The root causes of a refuted ``verify`` report, first: the obligations refuted by their
    own check (``js["root_causes"]``, :func:`symabs.certify.obligations.root_causes`) with their
    cause, then how many obligations they weaken.  Empty when nothing is refuted."""
    roots = js.get("root_causes") or []
    if not roots:
        return []
    width = terminal_width() if width is None else width
    wide = wide or width is None
    by_id = {o["id"]: o for o in js["obligations"]}
    weakened = {w for r in roots for w in r["weakens"]}
    out = [f"ROOT CAUSES: {len(roots)} obligation(s) refuted by their own check:"]
    for r in roots[: len(roots) if wide else _MAX_ROOTS]:
        o = by_id[r["id"]]
        weakens = f"; weakens {len(r['weakens'])}" if r["weakens"] else ""
        line = f"  {o['id']} ({o['label']}, {o['method']}{weakens}): {_cause(o)}"
        out.append(line if wide or width is None else clip(line, width))
    if not wide and len(roots) > _MAX_ROOTS:
        out.append(f"  ... and {len(roots) - _MAX_ROOTS} more (--wide or --json lists them all)")
    if weakened:
        out.append(
            f"They weaken {len(weakened)} obligation(s) whose own check is not refuted: reported "
            "refuted because a premise is (column 'own' below)."
        )
    return out


def obligation_table(
    obls: list[dict[str, Any]], *, width: int | None = None, wide: bool = False
) -> str:
    """The obligations of a ``verify`` report: the reported status beside the own one."""
    rows = [
        [
            o["status"],
            o.get("own_status", o["status"]),
            o["id"],
            o["label"],
            o["method"],
            str(o["margin"] or ""),
            o["claim"],
        ]
        for o in obls
    ]
    header = ["status", "own", "obligation", "label", "method", "margin", "claim"]
    return fit_table(rows, header, width=width, wide=wide)


def _reason(o: dict[str, Any]) -> str:
    """Why a grouped obligation has its status, the same for every member of its group."""
    if o["method"] == "budget":
        return f"time budget of {(o.get('budget') or '?').removesuffix(' total')} spent"
    if o.get("weakened_by"):
        return "a premise is " + o["status"]
    return ""


def obligation_summary(
    obls: list[dict[str, Any]],
    *,
    width: int | None = None,
    wide: bool = False,
    examples: int = 3,
) -> str:
    """verify's obligations for people: every row (:func:`obligation_table`) up to
    :data:`SUMMARY_ROWS` obligations or with ``wide``; beyond, the obligations that name no
    agent one per row and the per-agent ones (``agent.<i>.*``, ``bounds.<i>.*``) one row per
    kind, status, method and reason, with their count and the first few ids (``--json``
    keeps every obligation).

    Examples
    --------
    >>> o = lambda i, st: {"id": f"agent.{i}.tube", "label": "tube",
    ...     "status": st, "own_status": st, "method": "budget" if st == "unknown" else "exact",
    ...     "margin": None, "claim": "", "budget": "6 s total"}
    >>> rows = [o(i, "proved" if i < 70 else "unknown") for i in range(100)]
    >>> print(obligation_summary(rows, width=None, examples=1))
    100 obligations, the per-agent ones grouped (--wide or --json lists each):
    status   own      obligation      count  label  method  reason / ids
    -------  -------  --------------  -----  -----  ------  ---------------...
    unknown  unknown  agent.<i>.tube  30     tube   budget  time budget of 6 s spent: agent.70.tube, ...
    proved   proved   agent.<i>.tube  70     tube   exact   agent.0.tube, ...
    """
    if wide or len(obls) <= SUMMARY_ROWS:
        return obligation_table(obls, width=width, wide=wide)
    single: list[dict[str, Any]] = []
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for o in obls:
        mt = _PER_AGENT.fullmatch(o["id"])
        if mt is None:
            single.append(o)
            continue
        kind = f"{mt.group(1)}.<i>.{mt.group(3)}"
        st, own = o["status"], o.get("own_status", o["status"])
        groups.setdefault((st, own, kind, o["label"], o["method"], _reason(o)), []).append(o)
    order = sorted(groups, key=lambda k: _RANK.get(k[0], 1))  # stable: first seen first
    rows = [_row(o, "1", o["id"]) for o in single]
    for key in order:
        members = groups[key]
        ids = ", ".join(m["id"] for m in members[:examples])
        ids += ", ..." if len(members) > examples else ""
        reason = f"{key[5]}: {ids}" if key[5] else ids
        rows.append([key[0], key[1], key[2], f"{len(members):,}", key[3], key[4], reason])
    header = ["status", "own", "obligation", "count", "label", "method", "reason / ids"]
    head = f"{len(obls):,} obligations, the per-agent ones grouped (--wide or --json lists each):"
    return head + "\n" + fit_table(rows, header, width=width, wide=wide)


def _row(o: dict[str, Any], count: str, what: str) -> list[str]:
    own = o.get("own_status", o["status"])
    return [o["status"], own, o["id"], count, o["label"], o["method"], o["claim"] or what]


def say(msg: str) -> None:
    """A progress line on stderr."""
    sys.stderr.write(f"[symabs] {msg}\n")
    sys.stderr.flush()


def _has_width(stream: Any) -> bool:
    """False when the terminal behind ``stream`` reports fewer than 20 columns or 0 rows
    (tqdm draws no bar there); True when it reports more, or no size at all."""
    import os

    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return True
    return size.columns >= 20 and size.lines >= 1


class Progress:
    """Progress of a long build on stderr: one updating bar on a terminal, a few plain lines
    (every 25 %) in a log file, nothing when ``quiet``.  Call it with a fraction in [0, 1].

    Examples
    --------
    >>> import io
    >>> log = io.StringIO()
    >>> p = Progress("table of agent 1", stream=log)
    >>> for f in (0.1, 0.3, 0.6, 1.0):
    ...     p(f)
    >>> print(log.getvalue().strip())
    [symabs] table of agent 1: 25%
    [symabs] table of agent 1: 50%
    [symabs] table of agent 1: 100%
    """

    def __init__(self, what: str, *, quiet: bool = False, stream: Any = None) -> None:
        self.what, self.quiet = what, quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) and _has_width(
            self.stream
        )  # a terminal that reports 0 columns gets the plain lines: a bar would not show
        self.last = -1
        self._bar: Any = None

    def __call__(self, frac: float) -> None:
        if self.quiet:
            return
        pct = max(0, min(100, int(frac * 100)))
        if self.tty:
            self._tty(pct)
        elif pct // 25 > self.last // 25 and pct >= 25:
            self.stream.write(f"[symabs] {self.what}: {pct // 25 * 25}%\n")
        self.last = pct

    def note(self, msg: str) -> None:
        """A line between the updates (above the bar on a terminal)."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.write(f"[symabs] {msg}", file=self.stream)
        else:
            self.stream.write(f"[symabs] {msg}\n")

    def _tty(self, pct: int) -> None:
        """One updating bar: tqdm's (a core dependency), with rate and time left."""
        if pct == self.last:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=100,
                desc=f"[symabs] {self.what}",
                file=self.stream,
                leave=True,
                dynamic_ncols=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]",
            )
        self._bar.update(pct - max(self.last, 0))
        if pct == 100:
            self._bar.close()
