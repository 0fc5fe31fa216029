"""Stability maps and boundaries of the robust loop in the (g, Jn/J) plane.

Built on :func:`~.closed_loop.closed_loop_matrix`: the real plant keeps ``J`` and ``b``; the
observer and the controller use ``Jn = ratio * J`` and ``bn``.  Spectral radii of whole grids are
computed with one vectorised :func:`numpy.linalg.eigvals` call per map; boundaries are found by
scanning for the first stable-to-unstable change and bisecting it.

The discrete DOb's inner loop alone gives ``tau_hat(k) ~ (1 - g Jn/J) tau_hat(k-1)`` (eq. 9 with the
mismatch of eq. 2), hence the Gauss-Seidel boundary ``g ~ 2 J/Jn``: stability deteriorates as the
observer gain and the nominal inertia grow (paper section IV, refs. [38, 39]).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from ..core.errors import ParameterError, require_open_interval, require_positive
from .closed_loop import closed_loop_matrix, spectral_radii

SLOW_DISTANCE = 0.005  # |z - 1| below this: modes slower than ~50 rad/s at Ts = 1e-4 (the PD poles)

G_MIN, G_MAX = 0.01, 1.99


def _radius_function(
    observer_order: Optional[int], J: float, b: float, bn: float, Ts: float, Kp: float, Kd: float, schedule: str
) -> Callable[[float, float], float]:
    def radius(g: float, ratio: float) -> float:
        m = closed_loop_matrix(observer_order, J, b, ratio * J, bn, Ts, g, Kp, Kd, schedule)
        return float(spectral_radii(m))

    return radius


class RadiusMaps(NamedTuple):
    """Spectral radius and fast-mode radius on a ``ratios x gains`` grid."""

    radius: np.ndarray
    fast_radius: np.ndarray


def radius_maps(
    observer_order: Optional[int],
    gains: Sequence[float],
    ratios: Sequence[float],
    *,
    J: float,
    b: float,
    bn: float,
    Ts: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
    slow_distance: float = SLOW_DISTANCE,
) -> RadiusMaps:
    """Spectral radius and the radius of the modes with ``|z - 1| > slow_distance`` on the grid.

    Shapes ``(len(ratios), len(gains))``; see :func:`~.closed_loop.fast_mode_radius`.
    """
    gains = np.asarray(gains, dtype=float)
    ratios = np.asarray(ratios, dtype=float)
    stack = np.array(
        [
            [closed_loop_matrix(observer_order, J, b, r * J, bn, Ts, g, Kp, Kd, schedule) for g in gains]
            for r in ratios
        ]
    )
    eig = np.linalg.eigvals(stack)
    modulus = np.abs(eig)
    fast = np.where(np.abs(eig - 1.0) > slow_distance, modulus, 0.0)
    return RadiusMaps(np.max(modulus, axis=-1), np.max(fast, axis=-1))


def stability_map(
    observer_order: Optional[int],
    gains: Sequence[float],
    ratios: Sequence[float],
    *,
    J: float,
    b: float,
    bn: float,
    Ts: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
) -> np.ndarray:
    """Spectral radius of the loop on the grid ``ratios x gains`` (shape ``(len(ratios), len(gains))``).

    ``gains`` are ``g`` of eq. (21) (``g_p = g_o = g`` for the HPDOb), ``ratios`` are ``Jn/J``.
    """
    return radius_maps(
        observer_order, gains, ratios, J=J, b=b, bn=bn, Ts=Ts, Kp=Kp, Kd=Kd, schedule=schedule
    ).radius


def _bisect(radius_of: Callable[[float], float], stable: float, unstable: float, rtol: float) -> float:
    """Point between ``stable`` (radius < 1) and ``unstable`` (radius >= 1) where the radius is 1."""
    while abs(unstable - stable) > rtol * abs(unstable):
        middle = 0.5 * (stable + unstable)
        if radius_of(middle) < 1.0:
            stable = middle
        else:
            unstable = middle
    return 0.5 * (stable + unstable)


def critical_gain(
    observer_order: int,
    ratio: float,
    *,
    J: float,
    b: float,
    bn: float,
    Ts: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
    g_min: float = G_MIN,
    g_max: float = G_MAX,
    n_scan: int = 40,
    rtol: float = 1e-9,
) -> float:
    """Smallest observer gain ``g`` in ``[g_min, g_max]`` at which the loop becomes unstable.

    Scans ``n_scan`` gains for the first radius ``>= 1`` and bisects the bracket to ``rtol``.

    Returns
    -------
    float
        The boundary gain; ``inf`` if the loop is stable on the whole scan, ``nan`` if it is
        already unstable at ``g_min``.
    """
    require_positive("ratio", ratio)
    g_min = require_open_interval("g_min", g_min, 0.0, 2.0)
    g_max = require_open_interval("g_max", g_max, g_min, 2.0)
    gains = np.linspace(g_min, g_max, int(n_scan))
    radii = stability_map(observer_order, gains, [ratio], J=J, b=b, bn=bn, Ts=Ts, Kp=Kp, Kd=Kd, schedule=schedule)[0]
    unstable = np.flatnonzero(radii >= 1.0)
    if unstable.size == 0:
        return math.inf
    if unstable[0] == 0:
        return math.nan
    radius = _radius_function(observer_order, J, b, bn, Ts, Kp, Kd, schedule)
    i = int(unstable[0])
    return _bisect(lambda g: radius(g, ratio), float(gains[i - 1]), float(gains[i]), rtol)


def critical_ratio(
    observer_order: Optional[int],
    g: float,
    *,
    J: float,
    b: float,
    bn: float,
    Ts: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
    ratio_min: float = 0.1,
    ratio_max: float = 100.0,
    n_scan: int = 60,
    rtol: float = 1e-9,
) -> float:
    """Smallest nominal-to-real inertia ratio ``Jn/J`` in ``[ratio_min, ratio_max]`` that destabilises.

    Scans ``n_scan`` logarithmically spaced ratios and bisects the first stable-to-unstable change.

    Returns
    -------
    float
        The boundary ratio; ``inf`` if stable on the whole scan, ``nan`` if unstable at ``ratio_min``.
    """
    ratio_min = require_positive("ratio_min", ratio_min)
    ratio_max = require_positive("ratio_max", ratio_max)
    if not ratio_min < ratio_max:
        raise ParameterError(f"ratio_max = {ratio_max!r} must be > ratio_min = {ratio_min!r}")
    ratios = np.geomspace(ratio_min, ratio_max, int(n_scan))
    radii = stability_map(observer_order, [g], ratios, J=J, b=b, bn=bn, Ts=Ts, Kp=Kp, Kd=Kd, schedule=schedule)[:, 0]
    unstable = np.flatnonzero(radii >= 1.0)
    if unstable.size == 0:
        return math.inf
    if unstable[0] == 0:
        return math.nan
    radius = _radius_function(observer_order, J, b, bn, Ts, Kp, Kd, schedule)
    i = int(unstable[0])
    return _bisect(lambda r: radius(g, r), float(ratios[i - 1]), float(ratios[i]), rtol)


def stability_boundary(
    observer_order: int,
    ratios: Sequence[float],
    *,
    J: float,
    b: float,
    bn: float,
    Ts: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
    g_min: float = G_MIN,
    g_max: float = G_MAX,
    n_scan: int = 40,
    rtol: float = 1e-9,
) -> np.ndarray:
    """Boundary curve ``g_crit(Jn/J)`` of :func:`critical_gain` for each ratio (same sentinels)."""
    return np.array(
        [
            critical_gain(
                observer_order, r, J=J, b=b, bn=bn, Ts=Ts, Kp=Kp, Kd=Kd, schedule=schedule,
                g_min=g_min, g_max=g_max, n_scan=n_scan, rtol=rtol,
            )
            for r in ratios
        ]
    )
