"""Closed loop of a real servo, a DOb/HPDOb and the PD controller, as ``x_cl(k+1) = M x_cl(k)``.

The real plant has inertia ``J`` and friction ``b`` (exact ZOH, eq. 3); observer and controller use
the nominal ``Jn``, ``bn``.  The loop regulates to zero with no external disturbance, so every
signal is linear in the initial state and the per-sample map is a matrix ``M``.  It is built by
probing that map with unit vectors, where the map itself runs the core observer
(:func:`hpdob_fmu.core.observers.step`, eq. 7-8, 12, 17-19), the controller law of docs/design.md section 3

    u(k) = Jn (Kp (0 - q(k)) + Kd (0 - qd(k))) + bn qd(k) + tau_hat          (tau_hat = 0 for PD)

and the exact plant ``x(k+1) = A_D x(k) + B_D u_applied(k)``.  Two schedules (docs/design.md section 4):

``"gauss-seidel"``
    at ``t_k`` the observer gets ``x(k)``, ``u(k-1)`` and gives ``tau_hat(k)``; the controller gives
    ``u(k)`` from ``x(k)`` and ``tau_hat(k)``; the plant applies ``u(k)`` over ``[t_k, t_{k+1}]``.
    State ``[q, qd, observer state after k-1, u(k-1)]``.
``"jacobi"``
    every block reads the outputs of ``t_k`` and then steps: the controller uses ``tau_hat(k-1)``,
    the plant applies the controller output of ``t_{k-1}``, the observer gets the torque
    ``u_applied`` the plant actually applied over ``[t_{k-1}, t_k]``.
    State ``[q, qd, observer state after k-1, u_applied(k), controller output u_c(k-1)]``.

The loop is stable iff the spectral radius of ``M`` is below 1.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np

from ..core.discretization import DiscreteServo, zoh_servo
from ..core.errors import ParameterError, require_nonnegative, require_positive
from ..core.observers import ObserverParams, ObserverState, make_observer_params, step
from ..core.parameters import DEFAULTS
from ..loop.configurations import CONFIGURATIONS
from ..core.schedules import SCHEDULES


class LoopSpec(NamedTuple):
    """A controller configuration: PD gains and an optional observer.

    ``order`` is ``None`` for the plain PD controller (``use_dob`` false), 0 for the DOb, 1/2 for
    HPDOb1/HPDOb2 (with ``g_p = g_o = g``).
    """

    name: str
    order: Optional[int]
    g: float
    Kp: float
    Kd: float


def paper_configurations(Kp: float = DEFAULTS["Kp"], Kd: float = DEFAULTS["Kd"]) -> tuple[LoopSpec, ...]:
    """The seven controllers of the paper's section IV (Fig. 1-4), from
    :data:`~hpdob_fmu.loop.configurations.CONFIGURATIONS`, with PD gains scaled to ``Kp``, ``Kd``
    (the "PD x10" loop keeps ten times them)."""
    return tuple(
        LoopSpec(c.label, c.observer_order, c.observer_gain or 0.0, Kp * (c.Kp / DEFAULTS["Kp"]),
                 Kd * (c.Kd / DEFAULTS["Kd"]))
        for c in CONFIGURATIONS
    )


def _check_schedule(schedule: str) -> str:
    if schedule not in SCHEDULES:
        raise ParameterError(f"schedule = {schedule!r} must be one of {SCHEDULES}")
    return schedule


def _observer_size(p: Optional[ObserverParams]) -> int:
    return 0 if p is None else 7 + p.order


def _unpack(p: ObserverParams, v: np.ndarray) -> ObserverState:
    """Layout ``[z, z_p, tau_hat, tau_hat_p, delta_hat, history..., q, qd]``."""
    n = p.order
    return ObserverState(0, v[0], v[1], v[2], v[3], v[4], tuple(v[5 : 5 + n]), v[5 + n], v[6 + n])


def _pack(s: ObserverState) -> list[float]:
    return [s.z, s.z_p, s.tau_hat, s.tau_hat_p, s.delta_hat, *s.history, s.q, s.qd]


def _sample_map(
    plant: DiscreteServo,
    p: Optional[ObserverParams],
    kq: float,
    kqd: float,
    schedule: str,
    v: np.ndarray,
) -> np.ndarray:
    """One sample of the loop, ``x_cl(k) -> x_cl(k+1)``, using the core observer step."""
    q, qd = float(v[0]), float(v[1])
    n_obs = _observer_size(p)
    obs = v[2 : 2 + n_obs].tolist()
    tail = v[2 + n_obs :].tolist()
    pd_law = -kq * q - kqd * qd  # Jn (Kp (0 - q) + Kd (0 - qd)) + bn qd
    if schedule == "gauss-seidel":
        (u_prev,) = tail
        if p is None:
            new_obs, u = [], pd_law
        else:
            s = step(p, _unpack(p, obs), q, qd, u_prev)
            new_obs, u = _pack(s), pd_law + s.tau_hat
        u_plant, new_tail = u, [u]
    else:
        u_applied, u_ctrl = tail
        if p is None:
            new_obs, u = [], pd_law
        else:
            old = _unpack(p, obs)
            new_obs, u = _pack(step(p, old, q, qd, u_applied)), pd_law + old.tau_hat
        u_plant, new_tail = u_ctrl, [u_ctrl, u]
    q_next = plant.a11 * q + plant.a12 * qd + plant.b1 * u_plant
    qd_next = plant.a21 * q + plant.a22 * qd + plant.b2 * u_plant
    return np.array([q_next, qd_next, *new_obs, *new_tail])


def closed_loop_matrix(
    observer_order: Optional[int],
    J: float,
    b: float,
    Jn: float,
    bn: float,
    Ts: float,
    g: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
    *,
    g_p: Optional[float] = None,
    controller_Jn: Optional[float] = None,
    controller_bn: Optional[float] = None,
) -> np.ndarray:
    """Matrix ``M`` of the closed loop ``x_cl(k+1) = M x_cl(k)`` (module docstring).

    Parameters
    ----------
    observer_order : int or None
        ``None`` for the PD controller alone, 0 for the DOb (eq. 7-8), 1/2 for HPDOb1/HPDOb2
        (eq. 17 with eq. 18 / corrected eq. 19) with ``g_p = g_o = g``.
    J, b : float
        Real inertia and friction of the plant.
    Jn, bn : float
        Nominal values used by the observer and the controller.
    Ts : float
        Sampling period.
    g : float
        Observer gain of eq. (21), ``0 < g < 2`` (``g_o`` of the HPDOb; ignored for the PD controller).
    Kp, Kd : float
        PD gains of the controller law (docs/design.md section 3).
    schedule : {"gauss-seidel", "jacobi"}
        Co-simulation schedule, docs/design.md section 4.
    g_p : float, optional
        Predictor gain of the HPDOb when it differs from ``g`` (default ``g_p = g``).
    controller_Jn, controller_bn : float, optional
        Nominal values of the controller when they differ from the observer's ``Jn``, ``bn``.

    Returns
    -------
    numpy.ndarray
        Square matrix; size ``3 + 7 + order`` (Gauss-Seidel) or one more (Jacobi), ``3``/``4`` for PD.

    Raises
    ------
    ParameterError
        For an invalid parameter (named, with its value and bound).
    """
    schedule = _check_schedule(schedule)
    plant = zoh_servo(J, b, Ts)
    Jn, bn = require_positive("Jn", Jn), require_nonnegative("bn", bn)
    p = None if observer_order is None else make_observer_params(
        Jn, bn, Ts, g, g if g_p is None else g_p, order=observer_order)
    cJn = Jn if controller_Jn is None else require_positive("controller Jn", controller_Jn)
    cbn = bn if controller_bn is None else require_nonnegative("controller bn", controller_bn)
    kq, kqd = cJn * float(Kp), cJn * float(Kd) - float(cbn)
    n = 2 + _observer_size(p) + (1 if schedule == "gauss-seidel" else 2)
    columns = [_sample_map(plant, p, kq, kqd, schedule, unit) for unit in np.eye(n)]
    return np.column_stack(columns)


def spectral_radius(
    observer_order: Optional[int],
    J: float,
    b: float,
    Jn: float,
    bn: float,
    Ts: float,
    g: float,
    Kp: float,
    Kd: float,
    schedule: str = "gauss-seidel",
) -> float:
    """``max |eig(M)|`` of :func:`closed_loop_matrix`; the loop is stable iff it is ``< 1``."""
    m = closed_loop_matrix(observer_order, J, b, Jn, bn, Ts, g, Kp, Kd, schedule)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def spectral_radii(matrices: np.ndarray) -> np.ndarray:
    """Spectral radii of a stack of square matrices (shape ``(..., n, n)``), vectorised."""
    return np.max(np.abs(np.linalg.eigvals(np.asarray(matrices, dtype=float))), axis=-1)


def fast_mode_radius(matrix: np.ndarray, slow_distance: float = 0.005) -> float:
    """Largest ``|eig(M)|`` among the modes farther than ``slow_distance`` from ``z = 1``.

    The PD poles of the paper's loop sit at ``|z - 1| ~ Kd Ts = 1e-3`` and fix the spectral radius
    near ``0.9995`` for every stable configuration; the observer-loop modes are the fast ones
    (``|z - 1| ~ g``, so ``g`` well above ``slow_distance``), and this radius shows how close they
    are to instability.  0 if there is none.
    """
    eig = np.linalg.eigvals(np.asarray(matrix, dtype=float))
    fast = eig[np.abs(eig - 1.0) > slow_distance]
    return float(np.max(np.abs(fast))) if fast.size else 0.0
