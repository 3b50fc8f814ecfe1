"""Exact numbers: rationals from user input and the quadratic field Q(sqrt(N)).

The bounds of the paper involve ``sqrt(N_max)`` (Nmax).  Every comparison that
decides a proof is made here, in exact arithmetic on numbers ``a + b*sqrt(n)``
with rational ``a, b``, never with floats.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - mpmath loads where an interval is made (25 ms)
    import mpmath

__all__ = [
    "count_text",
    "exact_box",
    "to_fraction",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "MAX_SIGNIFICANT_DIGITS",
    "fraction_str",
    "Surd",
    "isqrt_exact",
    "decimal_str",
    "dec_floor",
    "dec_ceil",
    "iv_frac",
    "frac_of_mpf",
    "ivdps",
]


#: Limits of the numbers :func:`to_fraction` accepts (documented in docs/spec.md "Numbers"):
#: what the exact layer carries cheaply and the float layer of the engine without overflow.
MAX_MAGNITUDE = 10**300  #: |x| <= 1e300
MIN_MAGNITUDE = Fraction(1, 10**300)  #: x = 0 or |x| >= 1e-300
MAX_SIGNIFICANT_DIGITS = 1000  #: of a decimal, or of each part of "p/q"
MAX_NUMBER_TEXT = 2 * MAX_SIGNIFICANT_DIGITS + 100  #: characters of a number string
_LIMITS = "numbers must satisfy x = 0 or 1e-300 <= |x| <= 1e300"
_KINDS = "expected a number (int, decimal or 'p/q' string)"


def _number_error(field: str, value: object, problem: str):
    from .errors import SpecError

    shown = value
    if isinstance(value, str | Decimal) and len(str(value)) > 60:
        shown = f"{str(value)[:40]}... ({len(str(value))} characters)"
    elif isinstance(value, int) and value.bit_length() > 200:
        shown = f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    elif (
        isinstance(value, Fraction)
        and max(value.numerator.bit_length(), value.denominator.bit_length()) > 200
    ):
        bits = max(abs(value.numerator).bit_length(), value.denominator.bit_length())
        shown = f"a rational with about {int(bits * 0.30103) + 1} digits"
    return SpecError(field, shown, problem)


def _check_magnitude(q: Fraction, field: str, value: object) -> Fraction:
    """``q`` if ``q = 0`` or ``1e-300 <= |q| <= 1e300``, else a SpecError naming ``field``."""
    a = abs(q)
    if a > MAX_MAGNITUDE:
        raise _number_error(field, value, f"too large: {_LIMITS}")
    if q != 0 and a < MIN_MAGNITUDE:
        raise _number_error(field, value, f"too small: {_LIMITS}")
    return q


def _from_decimal(d: Decimal, field: str, value: object) -> Fraction:
    """An exact Fraction of a finite Decimal within the limits, checked BEFORE converting
    (``Fraction(Decimal("1e999999999"))`` would build a billion-digit integer)."""
    if not d.is_finite():
        raise _number_error(field, value, f"expected a finite number; {_LIMITS}")
    if d.is_zero():
        return Fraction(0)
    digits = len(bytes(d.as_tuple().digits).rstrip(b"\x00"))  # significant: no trailing 0s
    if digits > MAX_SIGNIFICANT_DIGITS:
        raise _number_error(
            field, value, f"more than {MAX_SIGNIFICANT_DIGITS} significant digits ({digits})"
        )
    if d.adjusted() > 300:
        raise _number_error(field, value, f"too large: {_LIMITS}")
    if d.adjusted() < -301:
        raise _number_error(field, value, f"too small: {_LIMITS}")
    return _check_magnitude(Fraction(d), field, value)


def _decimal_text(text: str, field: str, value: object) -> Decimal:
    from decimal import InvalidOperation

    try:
        return Decimal(text.strip())
    except (InvalidOperation, ValueError):
        raise _number_error(field, value, _KINDS) from None


def to_fraction(value: object, field: str = "value") -> Fraction:
    """Convert user input to an exact :class:`~fractions.Fraction`, within the limits.

    Accepts ints, :class:`~decimal.Decimal` (how TOML decimals are read, so
    ``0.4`` means 2/5), Fractions and strings ``"p/q"`` or ``"0.4"``.  Refused with a
    :class:`~symabs.core.errors.SpecError` naming ``field``: anything else, non-finite numbers,
    ``|x| > 1e300``, ``0 < |x| < 1e-300`` (:data:`MAX_MAGNITUDE`, :data:`MIN_MAGNITUDE`), more
    than :data:`MAX_SIGNIFICANT_DIGITS` significant digits, a zero denominator.  Every check
    runs before the exact conversion, so huge exponents cost nothing.

    Examples
    --------
    >>> to_fraction("2/5"), to_fraction(Decimal("0.4")), to_fraction(3)
    (Fraction(2, 5), Fraction(2, 5), Fraction(3, 1))
    >>> try:
    ...     to_fraction("1e999999999", "bounds.M")
    ... except ValueError as exc:
    ...     print(exc.field, "|", exc.problem)
    bounds.M | too large: numbers must satisfy x = 0 or 1e-300 <= |x| <= 1e300
    """
    if isinstance(value, bool):
        raise _number_error(field, value, _KINDS)
    if isinstance(value, Fraction):
        return _check_magnitude(value, field, value)
    if isinstance(value, int):
        if value.bit_length() > 1100:  # above 1e300 by far; no digit conversion needed
            raise _number_error(field, value, f"too large: {_LIMITS}")
        return _check_magnitude(Fraction(value), field, value)
    if isinstance(value, Decimal):
        return _from_decimal(value, field, str(value))
    if isinstance(value, float):
        # Only reached when a caller bypasses the exact TOML reader.
        if not math.isfinite(value):
            raise _number_error(field, value, f"expected a finite number; {_LIMITS}")
        return _from_decimal(Decimal(repr(value)), field, value)
    if isinstance(value, str):
        if len(value) > MAX_NUMBER_TEXT:
            raise _number_error(field, value, f"longer than {MAX_NUMBER_TEXT} characters")
        if "/" not in value:
            return _from_decimal(_decimal_text(value, field, value), field, value)
        p, q = value.split("/", 1)
        parts = []
        for part, name in ((p, "numerator"), (q, "denominator")):
            try:
                parts.append(_from_decimal(_decimal_text(part, field, value), field, value))
            except ValueError as exc:  # (a SpecError) say which part: the quotient may be fine
                why = f"in p/q, the {name}: {getattr(exc, 'problem', exc)}"
                raise _number_error(field, value, why) from None
        num, den = parts
        if den == 0:
            raise _number_error(field, value, "division by zero")
        return _check_magnitude(num / den, field, value)
    raise _number_error(field, value, _KINDS)


def fraction_str(q: Fraction) -> str:
    """``"p/q"`` (or ``"p"``) for an exact rational."""
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def decimal_str(x: float | Fraction, digits: int = 17) -> str:
    """A decimal string for reports (not used in decisions)."""
    return f"{float(x):.{digits}g}"


@contextmanager
def ivdps(dps: int) -> Iterator[None]:
    """Temporarily set the precision (decimal digits) of mpmath's interval context."""
    from mpmath import iv

    old = iv.prec
    iv.dps = dps
    try:
        yield
    finally:
        iv.prec = old


def iv_frac(q: Fraction):
    """A rigorous interval enclosing the rational ``q`` (at the current iv precision)."""
    from mpmath import iv

    q = Fraction(q)
    return iv.mpf(q.numerator) / iv.mpf(q.denominator)


def frac_of_mpf(x: mpmath.mpf) -> Fraction:
    """The exact rational value of a finite binary mpf (or of a thin interval), sign included.

    Examples
    --------
    >>> from mpmath import mpf
    >>> frac_of_mpf(mpf(-3)), frac_of_mpf(mpf("0.5")), frac_of_mpf(mpf(0))
    (Fraction(-3, 1), Fraction(1, 2), Fraction(0, 1))
    """
    import mpmath

    if hasattr(x, "_mpi_"):  # a thin mpmath interval (an endpoint)
        a, b = x._mpi_
        if a != b:
            raise ValueError("frac_of_mpf needs a point, got a proper interval")
        x = mpmath.mp.make_mpf(a)
    elif not isinstance(x, mpmath.mpf):
        x = mpmath.mpf(x)
    if not mpmath.isfinite(x):
        raise ValueError(f"frac_of_mpf needs a finite number; got {x}")
    sign, man, exp, _ = x._mpf_  # man_exp drops the sign: use the raw tuple
    q = Fraction(int(man)) * (Fraction(2) ** int(exp))
    return -q if sign else q


def dec_floor(q: Fraction, digits: int) -> str:
    """Decimal string ``<= q`` with ``digits`` significant digits."""
    return _dec(q, digits, floor=True)


def dec_ceil(q: Fraction, digits: int) -> str:
    """Decimal string ``>= q`` with ``digits`` significant digits."""
    return _dec(q, digits, floor=False)


def _dec(q: Fraction, digits: int, floor: bool) -> str:
    if q == 0:
        return "0"
    neg = q < 0
    a = -q if neg else q
    e = (
        len(str(a.numerator // a.denominator))
        if a >= 1
        else -len(str(a.denominator // max(a.numerator, 1))) + 1
    )
    shift = digits - e
    scaled = a * Fraction(10) ** shift
    down = floor != neg  # round magnitude down?
    n = scaled.numerator // scaled.denominator
    if not down and n * scaled.denominator != scaled.numerator:
        n += 1
    s = str(n)
    if shift > 0:
        s = s.rjust(shift + 1, "0")
        s = s[:-shift] + "." + s[-shift:]
        s = s.rstrip("0").rstrip(".")
    else:
        s = s + "0" * (-shift)
    return ("-" if neg else "") + s


def isqrt_exact(n: int) -> int | None:
    """The integer square root of ``n`` if ``n`` is a perfect square, else None."""
    r = math.isqrt(n)
    return r if r * r == n else None


@dataclass(frozen=True)
class Surd:
    """The exact number ``a + b*sqrt(n)`` with rational ``a, b`` and integer ``n >= 0``.

    Arithmetic is closed for numbers over the same ``n``; :meth:`sign` is exact.

    Examples
    --------
    >>> s = Surd(0, 1, 2)            # sqrt(2)
    >>> (s * s).rational()
    Fraction(2, 1)
    >>> (Surd(Fraction(7, 5), 0, 2) - s).sign()   # 7/5 < sqrt(2)
    -1
    """

    a: Fraction
    b: Fraction
    n: int

    def __post_init__(self) -> None:
        a, b = Fraction(self.a), Fraction(self.b)
        n = int(self.n)
        r = isqrt_exact(n)
        if r is not None:  # sqrt(n) rational: fold it into a
            a, b = a + b * r, Fraction(0)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "n", n)

    @staticmethod
    def of(x: object, n: int) -> Surd:
        if isinstance(x, Surd):
            if x.b != 0 and x.n != n:
                raise ValueError("mixing different square roots")
            return Surd(x.a, x.b, n)
        return Surd(Fraction(x), Fraction(0), n)  # type: ignore[call-overload]

    def _n(self, other: object) -> int:
        if isinstance(other, Surd) and other.b != 0:
            if self.b != 0 and other.n != self.n:
                raise ValueError("mixing different square roots")
            return other.n
        return self.n

    def __add__(self, o: object) -> Surd:
        n = self._n(o)
        o = Surd.of(o, n)
        return Surd(self.a + o.a, self.b + o.b, n)

    __radd__ = __add__

    def __neg__(self) -> Surd:
        return Surd(-self.a, -self.b, self.n)

    def __sub__(self, o: object) -> Surd:
        return self + (-Surd.of(o, self._n(o)))

    def __rsub__(self, o: object) -> Surd:
        return Surd.of(o, self._n(o)) - self

    def __mul__(self, o: object) -> Surd:
        n = self._n(o)
        o = Surd.of(o, n)
        s = Surd(self.a, self.b, n)
        return Surd(s.a * o.a + s.b * o.b * n, s.a * o.b + s.b * o.a, n)

    __rmul__ = __mul__

    def conj(self) -> Surd:
        return Surd(self.a, -self.b, self.n)

    def norm(self) -> Fraction:
        return self.a * self.a - self.b * self.b * self.n

    def __truediv__(self, o: object) -> Surd:
        n = self._n(o)
        o = Surd.of(o, n)
        den = o.norm()
        if den == 0:
            raise ZeroDivisionError("division by zero in Q(sqrt(n))")
        num = Surd(self.a, self.b, n) * o.conj()
        return Surd(num.a / den, num.b / den, n)

    def __rtruediv__(self, o: object) -> Surd:
        return Surd.of(o, self._n(o)) / self

    def sign(self) -> int:
        """Exact sign of ``a + b*sqrt(n)``."""
        sa = (self.a > 0) - (self.a < 0)
        sb = (self.b > 0) - (self.b < 0)
        if sb == 0 or self.n == 0:
            return sa
        if sa == 0:
            return sb
        if sa == sb:
            return sa
        # opposite signs: compare a^2 with b^2 n
        d = self.a * self.a - self.b * self.b * self.n
        return sa if d > 0 else (0 if d == 0 else sb)

    def __lt__(self, o: object) -> bool:
        return (self - o).sign() < 0

    def __le__(self, o: object) -> bool:
        return (self - o).sign() <= 0

    def __gt__(self, o: object) -> bool:
        return (self - o).sign() > 0

    def __ge__(self, o: object) -> bool:
        return (self - o).sign() >= 0

    def __eq__(self, o: object) -> bool:
        try:
            return (self - o).sign() == 0
        except (TypeError, ValueError):
            return NotImplemented

    def __hash__(self) -> int:
        return hash((self.a, self.b, self.n if self.b else 0))

    def is_rational(self) -> bool:
        return self.b == 0

    def rational(self) -> Fraction:
        if self.b != 0:
            raise ValueError(f"{self} is irrational")
        return self.a

    def __float__(self) -> float:
        return float(self.a) + float(self.b) * math.sqrt(self.n)

    def interval(self, dps: int = 30):
        """A rigorous mpmath interval enclosure."""
        from mpmath import iv

        with ivdps(dps):
            x = iv.mpf(self.a.numerator) / self.a.denominator
            if self.b:
                x = x + iv.mpf(self.b.numerator) / self.b.denominator * iv.sqrt(iv.mpf(self.n))
            return x

    def sympy(self):
        import sympy as sp

        return sp.Rational(self.a.numerator, self.a.denominator) + sp.Rational(
            self.b.numerator, self.b.denominator
        ) * sp.sqrt(self.n)

    def __str__(self) -> str:
        if self.b == 0:
            return fraction_str(self.a)
        return f"{fraction_str(self.a)} + {fraction_str(self.b)}*sqrt({self.n})"

    __repr__ = __str__

    def floor(self) -> int:
        """The exact floor of ``a + b*sqrt(n)``, in integer arithmetic (any magnitude).

        Examples
        --------
        >>> Surd(0, 1, 2).floor(), Surd(Fraction(-1, 2), 0, 1).floor(), Surd(0, -10**30, 2).floor()
        (1, -1, -1414213562373095048801688724210)
        """
        if self.b == 0 or self.n == 0:
            return math.floor(self.a)
        # a + b sqrt(n) = (N + y)/q with N = a_num b_den, y = r sqrt(n), r = b_num a_den and
        # q = a_den b_den.  sqrt(n) is irrational (a rational root is folded into a), so
        # floor(y) = isqrt(r^2 n) for r > 0 and -isqrt(r^2 n) - 1 for r < 0, and no integer
        # lies in (N + floor(y), N + y]: floor((N + y)/q) = (N + floor(y)) // q exactly.
        q = self.a.denominator * self.b.denominator
        r = self.b.numerator * self.a.denominator
        s = math.isqrt(r * r * self.n)
        return (self.a.numerator * self.b.denominator + (s if r > 0 else -s - 1)) // q

    def floor_rational(self, max_den: int = 10**6) -> Fraction:
        """The largest rational ``q <= self`` with denominator ``<= max_den`` (exact).

        A Stern-Brocot walk between consecutive integers with accelerated steps, each
        decided by exact floors in Q(sqrt(n)).

        Examples
        --------
        >>> Surd(0, 1, 2).floor_rational(10), Surd(0, 1, 3).floor_rational(1000)
        (Fraction(7, 5), Fraction(989, 571))
        """
        x, D = self, int(max_den)
        if D < 1:
            raise ValueError(f"max_den must be >= 1; got {max_den}")
        a, b = x.floor(), 1
        c, d = a + 1, 1  # a/b <= x < c/d, neighbours in the Stern-Brocot tree
        while True:
            if x * b == a:
                return Fraction(a, b)
            # lower bound moves towards c/d: largest k with (a + k c)/(b + k d) <= x
            k = ((x * b - a) / (c - x * d)).floor()
            k = min(k, (D - b) // d)
            if k > 0:
                a, b = a + k * c, b + k * d
                continue
            # upper bound moves towards a/b: largest k with (c + k a)/(d + k b) > x
            k2 = -((-(c - x * d) / (x * b - a)).floor()) - 1  # ceil(...) - 1
            k2 = min(k2, (D - d) // b)
            if k2 <= 0:
                return Fraction(a, b)
            c, d = c + k2 * a, d + k2 * b


def exact_box(
    pairs: list, field: str, *, strict: bool = True
) -> tuple[tuple[Fraction, Fraction], ...]:
    """A box of exact [lo, hi] pairs (lo < hi, or lo <= hi when not ``strict``); each bad
    pair raises :class:`~symabs.core.errors.SpecError` naming ``field[j]``."""
    from .errors import SpecError

    box = []
    for j, pair in enumerate(pairs):
        if not isinstance(pair, list) or len(pair) != 2:
            raise SpecError(f"{field}[{j}]", pair, "expected a pair [lo, hi]")
        lo = to_fraction(pair[0], f"{field}[{j}][0]")
        hi = to_fraction(pair[1], f"{field}[{j}][1]")
        if not (lo < hi if strict else lo <= hi):
            need = "expected lo < hi" if strict else "expected lo <= hi"
            raise SpecError(f"{field}[{j}]", pair, need)
        box.append((lo, hi))
    return tuple(box)


def count_text(n: int) -> str:
    """A count as people read it: ``12,345``, or its order of magnitude when it has more than
    30 digits (Python refuses to print integers beyond 4,300 digits).

    Examples
    --------
    >>> count_text(7569), count_text(3**1000)
    ('7,569', 'about 10^477')
    """
    if n < 10**30:
        return f"{n:,}"
    digits = len(str(n)) if n.bit_length() < 10_000 else int(n.bit_length() * math.log10(2)) + 1
    return f"about 10^{digits - 1}"
