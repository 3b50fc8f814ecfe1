"""Spec files (TOML): loading, exact numbers and validation.

The format is documented in ``docs/spec.md``; the dataclasses are in
:mod:`symabs.spec.model`.  Numbers are read exactly: TOML decimals through
:class:`decimal.Decimal` (``0.4`` is 2/5), ints, and ``"p/q"`` strings.  Malformed input raises
:class:`~symabs.core.errors.SpecError` naming the field and the value; the CLI exits 2 and
writes nothing.

Examples
--------
>>> spec = load_spec("examples/paper_section6.toml")
>>> spec.design.dt, spec.design.dmax, spec.design.lambda_low
(Fraction(3, 14), Fraction(9, 14), Fraction(2, 5))
"""

from __future__ import annotations

import stat
import tomllib
from decimal import Decimal
from pathlib import Path
from typing import Any

from ..core.errors import SpecError
from .model import MAX_SPEC_BYTES, Spec, from_raw

__all__ = ["load_spec", "parse_spec"]


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file: a regular file of at most 1 MiB of UTF-8 text."""
    p = Path(path)
    try:
        st = p.stat()
    except (OSError, ValueError) as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({_reason(exc)})") from None
    if not stat.S_ISREG(st.st_mode):
        what = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise SpecError("spec", str(path), f"{what}; expected a TOML file")
    if st.st_size > MAX_SPEC_BYTES:
        raise SpecError(
            "spec",
            str(path),
            f"the file has {st.st_size:,} bytes, above the limit of {MAX_SPEC_BYTES:,} (1 MiB)",
        )
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError("spec", str(path), f"cannot read the file ({_reason(exc)})") from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError("spec", str(path), f"more than {MAX_SPEC_BYTES:,} bytes (1 MiB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise SpecError(
            "spec",
            str(path),
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start} (line {line}); TOML files are UTF-8",
        ) from None
    return parse_spec(text, source=str(path), base=p.resolve().parent)


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or type(exc).__name__


def parse_spec(
    text: str, source: str = "<string>", *, base: Path | None = None, network_arrays: Any = None
) -> Spec:
    """Validate a spec given as TOML text (at most 1 MiB).

    ``base`` is the directory relative file names (``network.neighbors``) are read from;
    ``network_arrays`` = (indptr, indices) replaces that file (remote builds)."""
    if len(text) > MAX_SPEC_BYTES:
        raise SpecError("spec", source, f"more than {MAX_SPEC_BYTES:,} characters (1 MiB)")
    if text.startswith("\ufeff"):  # tomllib's word for it is "Invalid statement"
        why = "starts with a byte-order mark (U+FEFF): save it as UTF-8 without a BOM"
        raise SpecError("spec", source, why)
    try:
        raw = tomllib.loads(text, parse_float=Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("spec", source, f"not valid TOML ({exc})") from None
    except RecursionError:
        raise SpecError("spec", source, "not valid TOML (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise SpecError("spec", source, f"not valid TOML ({str(exc).split(';')[0]})") from None
    return from_raw(raw, source, text=text, base=base, network_arrays=network_arrays)
