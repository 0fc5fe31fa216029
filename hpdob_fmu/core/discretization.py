"""Exact zero-order-hold discretisation of the servo model, paper eq. (1)-(4).

The nominal servo ``Jn q'' + bn q' = u - tau_dn`` has, with the sign erratum of docs/design.md section 1,

    A_C = [[0, 1], [0, -b/J]],   B_C = D_C = [0, 1/J]^T.

With ``a = b/J`` and ``x = a Ts`` the zero-order hold is, in closed form,

    A_D = [[1, Ts phi1(x)], [0, exp(-x)]],
    B_D = D_D = (1/J) [Ts^2 phi2(x), Ts phi1(x)]^T,

where ``phi1(x) = (1 - e^-x)/x`` and ``phi2(x) = (x - 1 + e^-x)/x^2`` (both -> 1 and 1/2 as x -> 0).
``phi1`` uses ``expm1`` and is accurate for every ``x >= 0``; ``phi2`` suffers cancellation for small
``x`` (relative error about ``2 eps / x``), so below ``_SERIES_BELOW`` it is summed from its Taylor
series ``sum_n (-x)^n / (n + 2)!``, whose truncation error there is below 1e-17.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import require_nonnegative, require_positive

_SERIES_BELOW = 0.05
_SERIES_TERMS = 12  # (0.05)^12 / 14! < 1e-26


class DiscreteServo(NamedTuple):
    """Zero-order-hold model ``x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k)`` with ``D_D = B_D``.

    Attributes are the entries of ``A_D`` (row-major) and of ``B_D``; ``a21`` is always 0.
    """

    a11: float
    a12: float
    a21: float
    a22: float
    b1: float
    b2: float


def _phi1(x: float) -> float:
    """``(1 - e^-x) / x``, accurate for all ``x >= 0`` (1 at ``x = 0``)."""
    if x == 0.0:
        return 1.0
    return -math.expm1(-x) / x


def _phi2(x: float) -> float:
    """``(x - 1 + e^-x) / x^2``, accurate for all ``x >= 0`` (1/2 at ``x = 0``)."""
    if x < _SERIES_BELOW:
        total = 0.0
        term = 0.5  # n = 0: 1/2!
        for n in range(_SERIES_TERMS):
            total += term
            term *= -x / (n + 3)
        return total
    return (x + math.expm1(-x)) / (x * x)


def zoh_servo(J: float, b: float, Ts: float) -> DiscreteServo:
    """Exact zero-order hold of the servo model, eq. (3)-(4) with the corrected ``-b/J`` sign.

    Parameters
    ----------
    J : float
        Inertia in kg.m2, ``> 0``.
    b : float
        Viscous friction in N.m.s/rad, ``>= 0``.
    Ts : float
        Sampling period in s, ``> 0``.

    Returns
    -------
    DiscreteServo
        ``A_D = e^{A_C Ts}`` and ``B_D = D_D = int_0^Ts e^{A_C s} B_C ds``.

    Examples
    --------
    >>> m = zoh_servo(0.125, 0.0, 1e-3)
    >>> m.a12, m.b1, m.b2
    (0.001, 4e-06, 0.008)
    """
    J = require_positive("J", J)
    b = require_nonnegative("b", b)
    Ts = require_positive("Ts", Ts)
    x = (b / J) * Ts
    phi1 = _phi1(x)
    return DiscreteServo(
        a11=1.0,
        a12=Ts * phi1,
        a21=0.0,
        a22=math.exp(-x),
        b1=Ts * Ts * _phi2(x) / J,
        b2=Ts * phi1 / J,
    )
