"""The ``ServoPlant`` as seen at communication points: what it outputs, and one step of it.

The FMU slave and the monolithic reference (:mod:`hpdob_fmu.loop.monolithic`) both call these two
functions, so the co-simulation and the reference make the same floating-point operations in the
same order and agree bit for bit.

Outputs at a communication point ``t`` (docs/design.md section 3): measured ``q``, ``qd`` (sensor model of
:func:`~.plant.measure`, one draw per communication point), ``u_applied``, the torque held over the
step that ended at ``t`` (0 before the first step), and ``tau_d``, the true external disturbance
at ``t`` evaluated with the ``tau_in`` held over that step (at the start: the ``tau_in`` set
before initialisation).
"""

from __future__ import annotations

import random
from typing import NamedTuple

from .plant import PlantParams, SensorParams, advance, disturbance_torque, measure


class PlantSample(NamedTuple):
    """State and outputs of the plant at one communication point."""

    q_true: float
    qd_true: float
    q: float  # measured
    qd: float  # measured
    u_applied: float
    tau_d: float


def plant_start(
    p: PlantParams, sensor: SensorParams, rng: random.Random, t0: float, q0: float, qd0: float, tau_in: float
) -> PlantSample:
    """Outputs at the start time ``t0`` (the FMU computes them at exit of initialisation)."""
    q_m, qd_m = measure(sensor, q0, qd0, rng)
    return PlantSample(q0, qd0, q_m, qd_m, 0.0, disturbance_torque(p.disturbance, t0, q0, qd0, tau_in))


def plant_step(
    p: PlantParams, sensor: SensorParams, rng: random.Random, s: PlantSample, t: float, h: float,
    u: float, tau_in: float,
) -> PlantSample:
    """One communication step from ``t`` to ``t + h`` with ``u`` and ``tau_in`` held (eq. 1).

    Raises :class:`~.errors.NonFiniteError` (from :func:`~.plant.advance`) before anything is
    drawn from ``rng``, so a refused step leaves the caller's state and generator untouched.
    """
    q, qd = advance(p, t, h, s.q_true, s.qd_true, u, tau_in)
    tau_d = disturbance_torque(p.disturbance, t + h, q, qd, tau_in)
    q_m, qd_m = measure(sensor, q, qd, rng)
    return PlantSample(q, qd, q_m, qd_m, u, tau_d)
