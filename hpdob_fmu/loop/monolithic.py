"""Monolithic reference simulation of the closed loop: plant + observer + PD controller.

It makes exactly the calls the co-simulation makes (the FMU slaves call the same core functions),
in one Python loop, with the two schedule semantics of docs/design.md section 4:

``gauss-seidel`` (observer -> controller -> plant, the paper's zero-delay digital controller)
    At ``t_k`` the observer gets the plant's ``q(k)``, ``qd(k)``, ``u_applied(k-1)`` and computes
    ``tau_hat(k)``; the controller gets ``q(k)``, ``qd(k)``, ``tau_hat(k)`` and computes ``u(k)``;
    the plant holds ``u(k)`` over ``[t_k, t_k+1]``.
``jacobi``
    Every component reads the outputs of ``t_k``, then all step: the controller uses
    ``tau_hat(k-1)`` and the plant holds the controller's ``u(k-1)``; each discrete component in
    the loop adds one sample of delay.

Row ``k`` of the result holds every output as read at the communication point ``t_k`` (after
the steps that ended there, or after initialisation for ``k = 0``), which is what an FMI master
records.  So under both schedules the observer's ``tau_hat(k)``, computed in the step from
``t_k``, appears in row ``k + 1``; under Gauss-Seidel the plant's ``u_applied`` in row ``k`` equals
the controller's ``u`` in the same row, under Jacobi the one of the row before.  The plant's true
state ``q_true``, ``qd_true`` is added for analysis.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..core.controller import ControllerParams, control, reference
from ..core.errors import ParameterError
from ..core.observers import ObserverParams, start, step
from ..core.plant import PlantParams, SensorParams, make_rng
from ..core.schedules import MASTER_SCHEDULES
from ..core.sampled_plant import plant_start, plant_step

MASTER_COLUMNS = {
    "plant.q": "q", "plant.qd": "qd", "plant.u_applied": "u_applied", "plant.tau_d": "tau_d",
    "plant.q_true": "q_true", "plant.qd_true": "qd_true",
    "controller.u": "u", "controller.q_ref": "q_ref", "controller.qd_ref": "qd_ref",
    "observer.tau_hat": "tau_hat", "observer.tau_hat_p": "tau_hat_p", "observer.delta_hat": "delta_hat",
}
"""Master column ``<component>.<variable>`` of the paper's systems -> field of :data:`FIELDS`."""

FIELDS = (
    "time", "q", "qd", "u_applied", "tau_d", "tau_hat", "tau_hat_p", "delta_hat",
    "u", "q_ref", "qd_ref", "q_true", "qd_true",
)


class LoopConfig(NamedTuple):
    """A closed loop: true plant, sensor, controller and (optionally) observer.

    ``observer = None`` is the PD-only loop (the controller's ``tau_hat`` input stays 0).
    """

    plant: PlantParams
    controller: ControllerParams
    observer: Optional[ObserverParams] = None
    sensor: SensorParams = SensorParams()
    q0: float = 0.0
    qd0: float = 0.0
    tau_in: float = 0.0
    tau_hat_start: float = 0.0


def simulate(config: LoopConfig, n_steps: int, schedule: str = "gauss-seidel", decimation: int = 1) -> np.ndarray:
    """Run ``n_steps`` macro steps of ``Ts`` and return a structured array (``time`` first).

    Parameters
    ----------
    config : LoopConfig
    n_steps : int
        Number of macro steps; the rows are the communication points ``k = 0, decimation,
        2 * decimation, ... <= n_steps``.
    schedule : {"gauss-seidel", "jacobi", "clocked", "scheduled"}
        ``clocked`` and ``scheduled`` are the zero-delay loop of ``gauss-seidel``.
    decimation : int
        Keep every ``decimation``-th communication point.

    Returns
    -------
    numpy.ndarray
        Structured array with the fields of :data:`FIELDS`.
    """
    if schedule not in MASTER_SCHEDULES:
        raise ParameterError(f"schedule = {schedule!r} must be one of {MASTER_SCHEDULES}")
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ParameterError(f"n_steps = {n_steps!r} must be an integer >= 1")
    if not isinstance(decimation, int) or decimation < 1:
        raise ParameterError(f"decimation = {decimation!r} must be an integer >= 1")
    c, obs, plant, sensor = config.controller, config.observer, config.plant, config.sensor
    Ts = c.Ts
    if obs is not None and obs.Ts != Ts:
        raise ParameterError(f"observer Ts = {obs.Ts!r} differs from the controller's Ts = {Ts!r}")
    gauss_seidel = schedule != "jacobi"  # gauss-seidel, clocked, scheduled: zero delay
    rng = make_rng(sensor)
    y = plant_start(plant, sensor, rng, 0.0, config.q0, config.qd0, config.tau_in)
    s = None
    estimate = (config.tau_hat_start, config.tau_hat_start if obs is not None and obs.order else 0.0, 0.0)
    q_ref0, qd_ref0, _ = reference(c.reference, 0.0)
    command = (0.0, q_ref0, qd_ref0)  # controller outputs before its first step
    rows = np.zeros(n_steps // decimation + 1, dtype=[(f, float) for f in FIELDS])

    def record(row: int, t: float) -> None:
        rows[row] = (t, y.q, y.qd, y.u_applied, y.tau_d, *estimate, *command, y.q_true, y.qd_true)

    record(0, 0.0)
    for k in range(n_steps):
        t = k * Ts
        if obs is not None:  # the observer reads the plant's outputs at t_k (both schedules)
            s = start(obs, y.q, y.qd, config.tau_hat_start) if s is None else step(obs, s, y.q, y.qd, y.u_applied)
            new_estimate = (s.tau_hat, s.tau_hat_p, s.delta_hat)
        else:
            new_estimate = estimate
        new_command = control(c, k, y.q, y.qd, (new_estimate if gauss_seidel else estimate)[0])
        u_held = (new_command if gauss_seidel else command)[0]
        y = plant_step(plant, sensor, rng, y, t, Ts, u_held, config.tau_in)
        estimate, command = new_estimate, new_command
        if (k + 1) % decimation == 0:
            record((k + 1) // decimation, (k + 1) * Ts)
    return rows
