"""PD position controller with disturbance feedback and its reference trajectory (paper section IV).

The outer loop is the paper's PD controller (``Kp = 100``, ``Kd = 10``); the inner loop adds the
observer's estimate ``tau_hat`` of the nominal disturbance variable (eq. (2)), which cancels it
through the nominal model ``Jn q'' + bn q' = u - tau_dn`` (docs/design.md section 3, ``PDController``)::

    u(k) = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + use_dob * tau_hat(k).

Reference trajectory (the "regulation and trajectory tracking" of Figs. 1-4; the paper does not give
its formula, so this one is ours)::

    t < t_track:  q_ref = q_set                                  (regulation of a step from q0)
    t >= t_track: q_ref = q_set + track_amplitude * s(tau) * sin(2 pi track_frequency tau),
                  tau = t - t_track,

with the quintic blend ``s = 10 x^3 - 15 x^4 + 6 x^5``, ``x = min(tau / blend_time, 1)``.
Because ``s(0) = s'(0) = s''(0) = 0`` and ``s(1) = 1``, ``s'(1) = s''(1) = 0``, the motion starts
with zero velocity, acceleration and jerk, and ``q_ref``, ``qd_ref``, ``qdd_ref`` are continuous
everywhere (so rounding of ``k * Ts`` near ``t_track`` does not matter).  The jerk jumps once, at
the end of the blend.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .parameters import DEFAULTS, check

_TWO_PI = 2.0 * math.pi


class ReferenceParams(NamedTuple):
    """Reference trajectory: step regulation, then a smoothly started sinusoid; FMU parameter names."""

    q_set: float = DEFAULTS["q_set"]
    """Set point held for ``t < t_track`` [rad] (the plant starts at ``q0 = 0``: a step)."""
    t_track: float = DEFAULTS["t_track"]
    """Start of the tracking phase [s] (>= 0)."""
    track_amplitude: float = DEFAULTS["track_amplitude"]
    """Amplitude of the sinusoid about ``q_set`` [rad]."""
    track_frequency: float = DEFAULTS["track_frequency"]
    """Frequency of the sinusoid [Hz] (>= 0)."""
    blend_time: float = DEFAULTS["blend_time"]
    """Duration of the quintic fade-in of the sinusoid [s] (> 0)."""


class ControllerParams(NamedTuple):
    """PD + disturbance-feedback controller; build with :func:`make_controller_params`."""

    Kp: float = DEFAULTS["Kp"]
    """Proportional gain [1/s^2] (>= 0)."""
    Kd: float = DEFAULTS["Kd"]
    """Derivative gain [1/s] (>= 0)."""
    Jn: float = DEFAULTS["Jn"]
    """Nominal inertia [kg.m2] (> 0)."""
    bn: float = DEFAULTS["bn"]
    """Nominal viscous friction [N.m.s/rad] (>= 0)."""
    Ts: float = DEFAULTS["Ts"]
    """Sampling period [s] (> 0)."""
    use_dob: bool = DEFAULTS["use_dob"]
    """Feed the disturbance estimate ``tau_hat`` back (False: plain PD + model feed-forward)."""
    reference: ReferenceParams = ReferenceParams()
    """Reference trajectory."""


def check_reference_params(r: ReferenceParams) -> ReferenceParams:
    """Validate a reference trajectory and return it with every field a ``float``.

    Raises
    ------
    ParameterError
        If a value is not finite, ``t_track < 0``, ``track_frequency < 0`` or ``blend_time <= 0``;
        the message names the parameter, its value and the bound.
    """
    return ReferenceParams(*(check(name, value) for name, value in zip(ReferenceParams._fields, r)))


def make_controller_params(
    Kp: float = DEFAULTS["Kp"],
    Kd: float = DEFAULTS["Kd"],
    Jn: float = DEFAULTS["Jn"],
    bn: float = DEFAULTS["bn"],
    Ts: float = DEFAULTS["Ts"],
    use_dob: bool = DEFAULTS["use_dob"],
    reference: ReferenceParams = ReferenceParams(),
) -> ControllerParams:
    """Validate and build the controller of docs/design.md section 3 (defaults: paper section IV).

    Parameters
    ----------
    Kp, Kd : float
        PD gains, ``>= 0``.
    Jn, bn : float
        Nominal inertia (``> 0``) and viscous friction (``>= 0``) of eq. (1).
    Ts : float
        Sampling period [s], ``> 0``.
    use_dob : bool
        Whether ``tau_hat`` is fed back.
    reference : ReferenceParams
        Trajectory (checked by :func:`check_reference_params`).

    Raises
    ------
    ParameterError
        If a value is out of bounds or not finite, or ``use_dob`` is not a bool or 0/1.

    Examples
    --------
    >>> make_controller_params(use_dob=False).Kp
    100.0
    """
    return ControllerParams(
        Kp=check("Kp", Kp),
        Kd=check("Kd", Kd),
        Jn=check("Jn", Jn),
        bn=check("bn", bn),
        Ts=check("Ts", Ts),
        use_dob=check("use_dob", use_dob),  # also accepts 0 / 1 (FMI Boolean as int)
        reference=check_reference_params(reference),
    )


def reference(r: ReferenceParams, t: float) -> tuple[float, float, float]:
    """Reference position, velocity and acceleration ``(q_ref, qd_ref, qdd_ref)`` at time ``t``.

    Analytic derivatives of the trajectory in the module docstring (product rule on
    ``s(tau) sin(omega tau)``).

    Examples
    --------
    >>> reference(ReferenceParams(), 0.5)
    (1.0, 0.0, 0.0)
    """
    tau = t - r.t_track
    if tau <= 0.0:
        return r.q_set, 0.0, 0.0
    omega = _TWO_PI * r.track_frequency
    sin_wt = math.sin(omega * tau)
    cos_wt = math.cos(omega * tau)
    T = r.blend_time
    if tau < T:
        x = tau / T
        x2 = x * x
        # s = 10x^3 - 15x^4 + 6x^5 and its derivatives with respect to tau
        s = x2 * x * (10.0 + x * (-15.0 + 6.0 * x))
        ds = x2 * (30.0 + x * (-60.0 + 30.0 * x)) / T
        dds = x * (60.0 + x * (-180.0 + 120.0 * x)) / (T * T)
    else:
        s, ds, dds = 1.0, 0.0, 0.0
    A = r.track_amplitude
    q_ref = r.q_set + A * s * sin_wt
    qd_ref = A * (ds * sin_wt + s * omega * cos_wt)
    qdd_ref = A * (dds * sin_wt + 2.0 * ds * omega * cos_wt - s * omega * omega * sin_wt)
    return q_ref, qd_ref, qdd_ref


def control(c: ControllerParams, k: int, q: float, qd: float, tau_hat: float) -> tuple[float, float, float]:
    """Control torque of sample ``k`` and the reference it tracks: ``(u, q_ref, qd_ref)``.

    ``u = Jn (qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)) + bn qd + use_dob * tau_hat`` with the
    reference at ``t_k = k * Ts`` (integer sample count; docs/design.md section 3, ``PDController``).
    With ``tau_hat = tau_dn`` (eq. (2)) and continuous sampling the error obeys ``e'' + Kd e' + Kp e = 0``.

    Parameters
    ----------
    c : ControllerParams
        Controller.
    k : int
        Sample index (``t_k = k * Ts``).
    q, qd : float
        Measured position [rad] and velocity [rad/s] at ``t_k``.
    tau_hat : float
        Disturbance estimate ``tau_hat(k)`` [N.m]; ignored (even if NaN) when ``use_dob`` is False.

    Examples
    --------
    >>> control(make_controller_params(), 0, 0.0, 0.0, 0.0)
    (12.5, 1.0, 0.0)
    """
    q_ref, qd_ref, qdd_ref = reference(c.reference, k * c.Ts)
    # u = Jn (qdd_ref + Kp e + Kd e') + bn q' + tau_hat
    u = c.Jn * (qdd_ref + c.Kp * (q_ref - q) + c.Kd * (qd_ref - qd)) + c.bn * qd
    if c.use_dob:
        u += tau_hat
    return u, q_ref, qd_ref
