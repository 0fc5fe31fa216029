"""Exception hierarchy of hpdob-fmu.

All errors derive from :class:`HpdobError` and also from the matching builtin, so callers can catch
either ``HpdobError`` or, say, ``ValueError``.  Messages name the thing, its value and what was
expected.
"""

from __future__ import annotations

import math


class HpdobError(Exception):
    """Root of every error raised by hpdob-fmu."""


class ParameterError(HpdobError, ValueError):
    """A parameter is out of its bounds or not finite."""


class StepError(HpdobError, ValueError):
    """A communication step does not fit a fixed-step discrete FMU (wrong size, skipped sample)."""


class NonFiniteError(HpdobError, ArithmeticError):
    """An input or a computed value is NaN or infinite."""


class UsageError(HpdobError, RuntimeError):
    """An object is used out of order (e.g. stepped before it was started)."""


def format_number(x: float) -> str:
    """A bound as messages print it: ``2.0`` -> ``'2'``, ``0.01`` -> ``'0.01'``."""
    return str(int(x)) if isinstance(x, float) and x.is_integer() else str(x)


def require_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` if it is not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(number):
        raise ParameterError(f"{name} = {number!r} must be finite")
    return number


def require_positive(name: str, value: float) -> float:
    """Return ``value`` if it is finite and ``> 0``, else raise :class:`ParameterError`."""
    number = require_finite(name, value)
    if not number > 0.0:
        raise ParameterError(f"{name} = {number!r} must be > 0")
    return number


def require_nonnegative(name: str, value: float) -> float:
    """Return ``value`` if it is finite and ``>= 0``, else raise :class:`ParameterError`."""
    number = require_finite(name, value)
    if not number >= 0.0:
        raise ParameterError(f"{name} = {number!r} must be >= 0")
    return number


def require_open_interval(name: str, value: float, low: float, high: float) -> float:
    """Return ``value`` if ``low < value < high``, else raise :class:`ParameterError`."""
    number = require_finite(name, value)
    if not low < number < high:
        raise ParameterError(f"{name} = {number!r} must satisfy {format_number(low)} < {name} < {format_number(high)}")
    return number


class SystemDefinitionError(HpdobError, ValueError):
    """A co-simulation system (SSD file, FMU reference, connection, parameter) is inconsistent."""


class CosimError(HpdobError, RuntimeError):
    """An FMU failed during a co-simulation; carries what was recorded up to the failure.

    Attributes
    ----------
    component : str or None
        Name of the failing component.
    time : float or None
        Communication point at which it failed.
    result : numpy.ndarray or None
        The rows recorded before the failure.
    """

    def __init__(self, message: str, component=None, time=None, result=None) -> None:
        super().__init__(message)
        self.component = component
        self.time = time
        self.result = result
