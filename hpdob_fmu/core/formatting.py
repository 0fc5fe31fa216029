"""How messages print times and values: the digits that mean something, without float noise.

``326 * 1e-4`` is ``0.032600000000000004`` in binary floating point; ``repr`` prints every digit of
that, which tells a reader nothing.  Messages print times and values with :func:`value` (ten
significant digits, ``%.10g``), times in seconds with :func:`seconds`, and two numbers that must be
told apart (a time against the grid point it misses) with :func:`distinct`, which adds digits only
until they differ.

Examples
--------
>>> value(326 * 1e-4)
'0.0326'
>>> seconds(2.0)
'2 s'
>>> distinct(0.1 + 0.2, 0.3)
('0.30000000000000004', '0.3')
"""

from __future__ import annotations

import math

SIGNIFICANT_DIGITS = 10
"""Significant digits of a number in a message (``%.10g``): below the grid's round-off, above its noise."""


def value(x) -> str:
    """``x`` with :data:`SIGNIFICANT_DIGITS` significant digits (``%.10g``); non-floats as ``str``."""
    if isinstance(x, bool) or not isinstance(x, float) or not math.isfinite(x):
        return str(x)
    return f"{x:.{SIGNIFICANT_DIGITS}g}"


def seconds(t: float) -> str:
    """A time with its unit: ``0.032600000000000004`` -> ``'0.0326 s'``."""
    return f"{value(float(t))} s"


def distinct(a: float, b: float) -> tuple:
    """``a`` and ``b`` with the fewest digits (at least :data:`SIGNIFICANT_DIGITS`) that tell them apart."""
    a, b = float(a), float(b)
    for digits in range(SIGNIFICANT_DIGITS, 18):
        text_a, text_b = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if text_a != text_b or a == b:
            return _shorter(text_a, a), _shorter(text_b, b)
    return repr(a), repr(b)


def _shorter(text: str, x: float) -> str:
    """``text``, or ``repr(x)`` where that is shorter (it is exact: ``0.3``, not ``0.29999999999999999``)."""
    return repr(x) if len(repr(x)) < len(text) else text


def printable(text: str, limit: int = 0) -> str:
    """``text`` with control and other unprintable characters but line breaks and tabs escaped
    (``\\x00``), cut to ``limit`` characters.

    For anything a message quotes from a file: a binary header must not reach the terminal as raw
    bytes.  ``limit = 0`` keeps the whole text.

    >>> printable("\\x7fELF\\x02\\x01")
    '\\\\x7fELF\\\\x02\\\\x01'
    """
    escaped = "".join(c if c.isprintable() or c in "\n\t" else c.encode("unicode_escape").decode("ascii") for c in str(text))
    return escaped if not limit or len(escaped) <= limit else escaped[: limit - 3] + "..."
