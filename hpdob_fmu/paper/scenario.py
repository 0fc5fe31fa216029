"""The scenario of the paper's section IV as this project runs it, and the margins of each run.

The paper gives ``J = 0.125``, ``b = 0.045``, ``Ts = 0.1 ms``, ``Kp = 100``, ``Kd = 10`` and the
observer gains, and shows "regulation and trajectory tracking" under "external nonlinear
disturbances" without giving them.  The values chosen here are declared once, in
:mod:`hpdob_fmu.loop.configurations` (``models/*.ssd`` are generated from it); this module adds
what only the paper run needs: the sensor model of the "sensor on" runs, the metric windows and
the stability margins of each configuration
(:mod:`hpdob_fmu.analysis.closed_loop`, zero-delay Gauss-Seidel loop, docs/design.md section 4).

Why ``Jn/J = 4.5``
------------------
With a mismatched nominal inertia the DOb's inner loop has the pole ``1 - g Jn/J`` (eq. 9 with the
mismatch of eq. 2).  Above ``Jn/J = 1/g = 2.86`` the DOb at ``g = 0.35`` over-corrects (a negative
real pole, a sample-to-sample alternation); above ``Jn/J ~ 4.0`` its fast mode is farther from the
origin than the one of ``g = 0.15`` (radius 0.403 vs 0.397 at 4.0): raising the gain now costs
damping although it still lowers the estimation error.  The HPDOb2 at 0.15 becomes unstable at
``Jn/J = 5.00`` (HPDOb1: 7.16, DOb 0.35: 5.70).  4.5 sits in the middle of ``(4.0, 5.0)``; at 4.5 the
DOb 0.35 fast radius is 0.578 (g = 0.15: 0.322) and both HPDObs keep the fast radius they have at
``Jn/J = 1`` to 4 (0.923 / 0.926).
"""

from __future__ import annotations

import math
from typing import Dict, NamedTuple, Optional, Tuple

import numpy as np

from ..analysis.closed_loop import closed_loop_matrix
from ..analysis.stability import SLOW_DISTANCE, critical_ratio
from ..loop.configurations import (
    BY_KEY,
    CONFIGURATIONS,
    INERTIA_RATIO,
    NOMINAL,
    PLANT,
    REFERENCE,
    STOP_TIME,
    TS,
    Configuration,
    loop_config,
)

__all__ = [
    "BY_KEY", "CONFIGURATIONS", "INERTIA_RATIO", "NOMINAL", "PLANT", "REFERENCE", "STOP_TIME", "TS",
    "SENSOR_ON", "LOAD_STEP_EXCLUSION", "SETTLING_FRACTION", "Margins", "Window", "estimation_windows",
    "tracking_windows", "loop_config", "stability_margins", "sensor_start_values",
]

SENSOR_ON: Dict[str, float] = {"encoder_counts": 2**20, "velocity_noise": 1e-6, "seed": 1}
"""ServoPlant sensor parameters of the "sensor on" runs: a 20-bit encoder (resolution
``2 pi / 2**20 = 6.0e-6 rad``) and white velocity noise of ``1e-6 rad/s`` (one seed for every run,
so all observers see the same noise).  The noise level is chosen so that, at ``g = 0.15``, the
noise-induced part of the estimation error is of the order of the disturbance-induced part."""

LOAD_STEP_EXCLUSION = 0.02
"""Seconds after the step load's switch-on left out of the estimation-error window: the first
estimate after the step misses the whole jump ``(Jn/J) step_load`` whatever the observer, which
would swamp the maximum; the step response is reported separately (:func:`~.metrics.load_step_response`)."""

SETTLING_FRACTION = 0.02
"""The load-step estimate has settled when ``|error|`` stays below this fraction of the jump."""


class Window(NamedTuple):
    """Samples ``k`` with ``start <= t_k < end`` and not ``exclude[0] <= t_k < exclude[1]``."""

    name: str
    start: float
    end: float
    exclude: Optional[Tuple[float, float]] = None

    def mask(self, t: np.ndarray) -> np.ndarray:
        """Boolean mask of the samples of ``t`` inside the window."""
        inside = (t >= self.start) & (t < self.end)
        if self.exclude is not None:
            inside &= ~((t >= self.exclude[0]) & (t < self.exclude[1]))
        return inside

    def describe(self) -> str:
        """``"[0, 8) s without [1, 1.02) s"``."""
        text = f"[{self.start:g}, {self.end:g}) s"
        return text if self.exclude is None else f"{text} without [{self.exclude[0]:g}, {self.exclude[1]:g}) s"


def estimation_windows(stop_time: float) -> Dict[str, Window]:
    """Windows of the estimation-error metrics: ``"main"`` is the whole run without the load step."""
    step_time = float(PLANT["step_time"])
    exclusion = (step_time, step_time + LOAD_STEP_EXCLUSION) if PLANT["step_load"] else None
    return {"main": Window("whole run without the load-step transient", 0.0, stop_time, exclusion)}


def tracking_windows(stop_time: float) -> Dict[str, Window]:
    """Windows of the tracking-error metrics: ``"main"`` (whole run), regulation and tracking phases."""
    t_track = min(float(REFERENCE["t_track"]), stop_time)
    return {
        "main": Window("whole run", 0.0, stop_time),
        "regulation": Window("regulation phase", 0.0, t_track),
        "tracking": Window("tracking phase", t_track, stop_time),
    }


def sensor_start_values(sensor: Dict[str, float]) -> Dict[str, float]:
    """``{"plant.<name>": value}`` overrides that switch the ServoPlant's sensor model on."""
    return {f"plant.{name}": value for name, value in sensor.items()}


class Margins(NamedTuple):
    """Stability margins of one run's linearised loop (no disturbance, Gauss-Seidel, docs/design.md section 4).

    ``fast_*`` are the modes farther than ``SLOW_DISTANCE`` from ``z = 1`` (the observer modes; the
    PD poles sit at ``|z - 1| ~ Kd Ts``); the damping ratio of a pole ``z`` is that of
    ``s = ln(z) / Ts``: 1 for a positive real pole, small for a lightly damped or alternating one.
    """

    spectral_radius: float
    fast_mode_radius: float
    least_damping_ratio: float
    least_damped_pole: Tuple[float, float]  # (|z|, angle in degrees)
    critical_ratio: float  # first unstable Jn/J (inf: stable up to the scan limit)
    ratio_margin: float  # critical_ratio / INERTIA_RATIO


CRITICAL_RATIO_LIMIT = 100.0
"""Upper end of the ``Jn/J`` scan of :func:`~hpdob_fmu.analysis.stability.critical_ratio`."""


def stability_margins(configuration: Configuration, ratio: float = INERTIA_RATIO) -> Margins:
    """Spectral radius, fast-mode radius and damping, and the critical ``Jn/J`` of ``configuration``."""
    J, b, bn = float(PLANT["J"]), float(PLANT["b"]), float(NOMINAL["bn"])
    order, g = configuration.observer_order, configuration.observer_gain or 0.0
    kwargs = dict(J=J, b=b, bn=bn, Ts=TS, Kp=configuration.Kp, Kd=configuration.Kd)
    m = closed_loop_matrix(order, J, b, ratio * J, bn, TS, g, configuration.Kp, configuration.Kd)
    eig = np.linalg.eigvals(m)
    fast = eig[(np.abs(eig - 1.0) > SLOW_DISTANCE) & (np.abs(eig) > 1e-9)]
    if fast.size:
        s = np.log(fast.astype(complex)) / TS
        zeta = -s.real / np.abs(s)
        i = int(np.argmin(zeta))
        least = (float(zeta[i]), (float(abs(fast[i])), float(np.degrees(abs(np.angle(fast[i]))))))
    else:
        least = (1.0, (0.0, 0.0))
    critical = critical_ratio(order, g, ratio_max=CRITICAL_RATIO_LIMIT, **kwargs)  # g is ignored for PD only
    return Margins(
        spectral_radius=float(np.max(np.abs(eig))),
        fast_mode_radius=float(np.max(np.abs(fast))) if fast.size else 0.0,
        least_damping_ratio=least[0],
        least_damped_pole=least[1],
        critical_ratio=critical,
        ratio_margin=critical / ratio if math.isfinite(critical) else math.inf,
    )
