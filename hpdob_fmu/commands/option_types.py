"""Types of the options of ``identify`` and ``tune``: a bad value ends the command with exit status 2
and one line naming the option, the value and the bound (argparse's ``type=`` errors)."""

from __future__ import annotations

import argparse
import math
from typing import Callable

from ..core.parameters import BOUNDS, bound_text, check


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def fraction(text: str) -> float:
    """A number in ``[0, 1)``."""
    value = _number(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must satisfy 0 <= value < 1")
    return value


def parameter(name: str) -> Callable[[str], float]:
    """A Real FMU parameter ``name`` inside its declared bound."""
    def convert(text: str) -> float:
        value = _number(text)
        if name in BOUNDS:
            try:
                check(name, value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} must be {bound_text(name)}") from None
        return value

    return convert


class OrderedPair(argparse.Action):
    """Two positive numbers ``MIN MAX`` with ``MIN <= MAX``."""

    def __call__(self, parser, namespace, values, option_string=None):
        low, high = values
        if not low <= high:
            parser.error(f"argument {option_string}: {low!r} {high!r} must satisfy MIN <= MAX")
        setattr(namespace, self.dest, (low, high))
