"""Output helpers of the CLI: JSON for machines, aligned tables for people."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

__all__ = ["print_json", "json_text", "table", "say"]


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


def say(msg: str) -> None:
    """A progress line on stderr."""
    sys.stderr.write(f"[symabs] {msg}\n")
    sys.stderr.flush()
