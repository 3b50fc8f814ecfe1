"""Python values in the shape of a spec's TOML, for :meth:`symabs.spec.model.Spec.from_dict`.

A plain copy: tuples become lists, integer keys strings (``{1: {...}}`` is agent ``"1"``),
numbers stay as given (ints, Fractions, Decimals, floats, strings: the validation reads them
exactly), a sympy Rational becomes a Fraction and a sympy expression at a ``dynamics`` key the
text of the restricted language (:func:`symabs.spec.sympy_text.expression_text`); anything else
is a :class:`~symabs.core.errors.SpecError` naming where it is.  Nesting deeper than
:data:`MAX_NESTING` (a cycle, say) is refused.
"""

from __future__ import annotations

from decimal import Decimal
from fractions import Fraction
from typing import Any

from ..core.errors import ExpressionError, SpecError
from .sympy_text import expression_text, is_sympy

__all__ = ["plain_copy", "MAX_NESTING"]

MAX_NESTING = 40  #: levels of a Python spec dict (TOML specs nest at most 5)


def plain_copy(v: Any, where: str = "", depth: int = 0) -> Any:
    """A copy of Python input in the TOML's shape (see :meth:`symabs.spec.model.Spec.from_dict`).

    Examples
    --------
    >>> plain_copy({1: {"neighbors": (2,)}, "bounds": {"vmax": 0.5}})
    {'1': {'neighbors': [2]}, 'bounds': {'vmax': 0.5}}
    """
    if depth > MAX_NESTING:
        raise SpecError(where or "spec", "...", f"nested more than {MAX_NESTING} levels deep")
    if isinstance(v, dict):
        out: dict[str, Any] = {}
        for k, x in v.items():
            at = f"{where}.{k}" if where else str(k)
            if isinstance(k, bool) or not isinstance(k, str | int):
                raise SpecError(at, k, "a key must be a string (or an integer id)")
            out[str(k)] = plain_copy(x, at, depth + 1)
        return out
    if where.endswith(".dynamics") and v is not None and not isinstance(v, str):
        try:  # a sympy expression, or a list / Matrix of them (a vector)
            return expression_text(v)
        except ExpressionError as exc:
            raise SpecError(where, str(v)[:80], str(exc)) from None
    if isinstance(v, list | tuple):
        return [plain_copy(x, f"{where}[{j}]", depth + 1) for j, x in enumerate(v)]
    if isinstance(v, str | int | Fraction | float | Decimal) or v is None:
        return v
    if is_sympy(v):
        if getattr(v, "is_Rational", False):
            return Fraction(int(v.p), int(v.q))
        raise SpecError(where, str(v)[:80], "a sympy value here must be a Rational")
    item = getattr(v, "item", None)  # a numpy scalar
    if type(v).__module__ == "numpy" and callable(item):
        return plain_copy(item(), where, depth)
    raise SpecError(where or "spec", repr(v)[:80], f"not a value of a spec ({type(v).__name__})")
