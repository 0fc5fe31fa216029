"""Servo plant of the paper's simulations: dynamics, disturbance model and sensor.

The true plant is the servo of eq. (1) with the corrected sign of ``A_C`` (docs/design.md section 1)::

    J q'' + b q' = u - tau_d(t, q, q'),
    tau_d = coulomb * tanh(q' / coulomb_velocity) + gravity * sin(q)
          + periodic_amplitude * sin(2 pi periodic_frequency t + periodic_phase)
          + step_load * [t >= step_time] + tau_in,

where ``tau_in`` is an extra external load (an input of the ``ServoPlant`` FMU).  Every term of
``tau_d`` is switched off by a zero amplitude.

Integration
-----------
:func:`advance` holds ``u`` and ``tau_in`` over ``[t0, t0 + h]`` (zero-order hold, as the digital
controller does) and takes ``n_substeps`` classical fourth-order Runge-Kutta sub-steps; the time
of sub-step ``i`` is ``t0 + i * h / n_substeps`` (never accumulated).  The step load is a
discontinuity in time, so a step whose interval contains ``step_time`` is split there and the load
is exactly on from ``step_time`` on.

Measured error (``python -m tests.unit.test_plant`` from the repository root): J = 0.125, b = 0.045,
h = Ts = 1e-4 s, 20 000 steps (2 s), maximum absolute error over the run, IEEE doubles.  "all terms"
is coulomb 0.1 (coulomb_velocity 0.01), gravity 0.3, periodic 0.2 N.m at 2 Hz, step 0.1 N.m at
0.5 s, u = 0.05 sin(3t), against the same integrator with 64 sub-steps.

========================================  =================  =================  =================
case (reference); q [rad] / q' [rad/s]    n_substeps = 1     n_substeps = 2     n_substeps = 4
========================================  =================  =================  =================
u = 1, load 0.3 (closed form)             5.7e-14 / 3.8e-14  3.7e-14 / 3.5e-14  1.1e-13 / 3.8e-14
periodic 0.5 N.m, 5 Hz (closed form)      2.9e-14 / 2.2e-14  1.2e-14 / 1.4e-14  4.0e-14 / 2.4e-14
all terms (64 sub-steps)                  6.6e-14 / 4.7e-13  5.8e-15 / 3.0e-14  3.8e-15 / 8.7e-15
all terms, coulomb_velocity 1e-3 (64)     8.3e-11 / 5.2e-10  5.5e-12 / 3.4e-11  3.5e-13 / 2.1e-12
========================================  =================  =================  =================

Without friction (b = 0, q' ramping to 11 rad/s) the accumulated rounding reaches 2e-12 absolute
(2e-13 relative).  ``tests/unit/test_plant.py`` asserts ``|error| <= 1e-12`` for the first three
rows (``1e-12 (1 + |x|)`` for the constant-force cases, which include b = 0).

The local truncation error of RK4 is of relative order ``(h lambda)^5``, with ``lambda`` = b/J
= 0.36 1/s or the Coulomb slope ``coulomb / (J coulomb_velocity)`` (80 1/s above, 800 1/s in the
last row).  With the smooth terms alone it is below the rounding of the state at h = 1e-4 s; only
a sharp Coulomb zero crossing makes sub-steps pay.  The default ``n_substeps = 2`` (5-8 us per call here) keeps the
error at rounding level for ``coulomb_velocity`` down to ~0.01 rad/s and below 1e-10 down to
1e-3; raise it for longer communication steps or sharper friction.
"""

from __future__ import annotations

import math
import random
from typing import NamedTuple

from .errors import NonFiniteError, ParameterError, StepError
from .parameters import DEFAULTS, SMALLEST, check

STEP_TIME_TOLERANCE = 1e-9
"""A time within ``1e-9 * max(1, |step_time|)`` s of ``step_time`` counts as reaching it: masters
that add up their time (ecos) reach a communication point on the step time a few 1e-13 s early, and
must see the load switch at the same point as masters that compute ``t0 + k h``."""

DEFAULT_N_SUBSTEPS = DEFAULTS["n_substeps"]
"""RK4 sub-steps per :func:`advance` call (2); exact to rounding at h = 1e-4 s (module docstring).
At most :data:`~.parameters.N_SUBSTEPS_MAX`, which bounds the time of one step."""

_TWO_PI = 2.0 * math.pi


class DisturbanceParams(NamedTuple):
    """External disturbance ``tau_d`` acting on the servo of eq. (1); field names are FMU names.

    Each term is off when its amplitude is 0 (the default).
    """

    coulomb: float = DEFAULTS["coulomb"]
    """Coulomb friction level [N.m], smooth sign ``coulomb * tanh(qd / coulomb_velocity)``."""
    coulomb_velocity: float = DEFAULTS["coulomb_velocity"]
    """Width of the smooth zero crossing of the Coulomb friction [rad/s] (> 0)."""
    gravity: float = DEFAULTS["gravity"]
    """Position-dependent load ``gravity * sin(q)`` [N.m]."""
    periodic_amplitude: float = DEFAULTS["periodic_amplitude"]
    """Periodic load ``periodic_amplitude * sin(2 pi periodic_frequency t + periodic_phase)`` [N.m]."""
    periodic_frequency: float = DEFAULTS["periodic_frequency"]
    """Frequency of the periodic load [Hz] (>= 0)."""
    periodic_phase: float = DEFAULTS["periodic_phase"]
    """Phase of the periodic load [rad]."""
    step_load: float = DEFAULTS["step_load"]
    """Constant load applied for ``t >= step_time`` [N.m]."""
    step_time: float = DEFAULTS["step_time"]
    """Switch-on time of the step load [s]."""


class PlantParams(NamedTuple):
    """Parameters of the true servo ``J q'' + b q' = u - tau_d``; build with :func:`make_plant_params`."""

    J: float
    """Inertia [kg.m2] (> 0)."""
    b: float
    """Viscous friction coefficient [N.m.s/rad] (>= 0)."""
    disturbance: DisturbanceParams = DisturbanceParams()
    """External disturbance model (default: none)."""
    n_substeps: int = DEFAULT_N_SUBSTEPS
    """RK4 sub-steps per communication step (1 to ``N_SUBSTEPS_MAX``)."""


class SensorParams(NamedTuple):
    """Encoder and velocity-sensor model of :func:`measure`; build with :func:`make_sensor_params`."""

    encoder_counts: int = DEFAULTS["encoder_counts"]
    """Encoder counts per revolution; 0 = no quantisation."""
    velocity_noise: float = DEFAULTS["velocity_noise"]
    """Standard deviation of the additive Gaussian velocity noise [rad/s]; 0 = none."""
    seed: int = DEFAULTS["seed"]
    """Seed of the noise generator (:func:`make_rng`)."""


def check_disturbance_params(d: DisturbanceParams) -> DisturbanceParams:
    """Validate a disturbance model and return it with every field a ``float``.

    Raises
    ------
    ParameterError
        If a value is not finite, ``coulomb < 0``, ``coulomb_velocity <= 0`` (or so small that its
        inverse overflows) or ``periodic_frequency < 0``; the message names the parameter, its value
        and the bound.
    """
    checked = DisturbanceParams(*(check(name, value) for name, value in zip(DisturbanceParams._fields, d)))
    if math.isinf(1.0 / checked.coulomb_velocity):  # tanh(qd / coulomb_velocity) would be nan at rest
        raise ParameterError(f"coulomb_velocity = {checked.coulomb_velocity!r} must be >= "
                             f"{SMALLEST['coulomb_velocity']!r}: its inverse would overflow")
    return checked


def make_plant_params(
    J: float,
    b: float,
    disturbance: DisturbanceParams = DisturbanceParams(),
    n_substeps: int = DEFAULT_N_SUBSTEPS,
) -> PlantParams:
    """Validate and build the true servo of eq. (1) (``A_C`` with ``-b/J``, docs/design.md section 1).

    Parameters
    ----------
    J : float
        Inertia [kg.m2], ``> 0``.
    b : float
        Viscous friction [N.m.s/rad], ``>= 0``.
    disturbance : DisturbanceParams
        External disturbance model (checked by :func:`check_disturbance_params`).
    n_substeps : int
        RK4 sub-steps per :func:`advance` call, ``1 <= n_substeps <= N_SUBSTEPS_MAX`` (which bounds
        the time of one call, :data:`~.parameters.N_SUBSTEPS_MAX`).

    Raises
    ------
    ParameterError
        If a value is out of bounds or not finite; the message names parameter, value and bound.

    Examples
    --------
    >>> p = make_plant_params(0.125, 0.045, DisturbanceParams(coulomb=0.1))
    >>> p.n_substeps
    2
    """
    return PlantParams(
        J=check("J", J),
        b=check("b", b),
        disturbance=check_disturbance_params(disturbance),
        n_substeps=check("n_substeps", n_substeps),
    )


def make_sensor_params(
    encoder_counts: int = DEFAULTS["encoder_counts"], velocity_noise: float = DEFAULTS["velocity_noise"],
    seed: int = DEFAULTS["seed"],
) -> SensorParams:
    """Validate and build the sensor model of :func:`measure`.

    Raises
    ------
    ParameterError
        If ``encoder_counts`` is not an integer ``>= 0``, ``velocity_noise`` is negative or not
        finite, or ``seed`` is not an integer ``>= 0``.
    """
    return SensorParams(
        encoder_counts=check("encoder_counts", encoder_counts),
        velocity_noise=check("velocity_noise", velocity_noise),
        seed=check("seed", seed),
    )


def make_rng(s: SensorParams) -> random.Random:
    """Return the noise generator of :func:`measure`, seeded with ``s.seed``.

    Its full state (``getstate``/``setstate``, including the cached Gaussian) is what an FMU must
    save with its state.
    """
    return random.Random(s.seed)


def _smooth_terms(
    coulomb: float, inv_width: float, gravity: float, amplitude: float, omega: float, phase: float,
    t: float, q: float, qd: float,
) -> float:
    """Coulomb + gravity + periodic part of ``tau_d`` (the terms smooth in ``t``), unpacked for speed."""
    return (
        coulomb * math.tanh(qd * inv_width) + gravity * math.sin(q) + amplitude * math.sin(omega * t + phase)
    )


def disturbance_torque(
    d: DisturbanceParams, t: float, q: float, qd: float, tau_in: float = 0.0
) -> float:
    """True external disturbance ``tau_d(t, q, q')`` of eq. (1), including the input ``tau_in``.

    Parameters
    ----------
    d : DisturbanceParams
        Disturbance model.
    t, q, qd : float
        Time [s], position [rad] and velocity [rad/s].
    tau_in : float
        Extra external load [N.m] (the ``ServoPlant`` input).

    Returns
    -------
    float
        ``coulomb tanh(qd/coulomb_velocity) + gravity sin(q)
        + periodic_amplitude sin(2 pi periodic_frequency t + periodic_phase)
        + step_load [t >= step_time] + tau_in`` [N.m].

    Examples
    --------
    >>> disturbance_torque(DisturbanceParams(step_load=0.5, step_time=1.0), 1.0, 0.0, 0.0)
    0.5
    """
    smooth = _smooth_terms(
        d.coulomb, 1.0 / d.coulomb_velocity, d.gravity,
        d.periodic_amplitude, _TWO_PI * d.periodic_frequency, d.periodic_phase, t, q, qd,
    )
    return smooth + (d.step_load if _load_on(d, t) else 0.0) + tau_in


def _load_on(d: DisturbanceParams, t: float) -> bool:
    """Whether the step load acts at ``t``: ``t >= step_time`` within :data:`STEP_TIME_TOLERANCE`."""
    return t >= d.step_time - STEP_TIME_TOLERANCE * max(1.0, abs(d.step_time))


def _rk4(p: PlantParams, t0: float, h: float, q: float, qd: float, force: float) -> tuple[float, float]:
    """``n_substeps`` RK4 sub-steps of ``J q'' = force - b q' - tau_smooth(t, q, q')`` over ``[t0, t0+h]``."""
    d = p.disturbance
    c, w, g = d.coulomb, 1.0 / d.coulomb_velocity, d.gravity
    a, omega, phase = d.periodic_amplitude, _TWO_PI * d.periodic_frequency, d.periodic_phase
    inv_J = 1.0 / p.J
    b = p.b
    n = p.n_substeps
    dt = h / n
    half = 0.5 * dt
    sixth = dt / 6.0
    for i in range(n):
        t = t0 + i * dt  # sub-step start, never accumulated
        t_mid = t + half
        # q'' = (u - tau_in - step_load - b q' - tau_smooth(t, q, q')) / J at the four RK4 stages
        a1 = (force - b * qd - _smooth_terms(c, w, g, a, omega, phase, t, q, qd)) * inv_J
        q2 = q + half * qd
        v2 = qd + half * a1
        a2 = (force - b * v2 - _smooth_terms(c, w, g, a, omega, phase, t_mid, q2, v2)) * inv_J
        q3 = q + half * v2
        v3 = qd + half * a2
        a3 = (force - b * v3 - _smooth_terms(c, w, g, a, omega, phase, t_mid, q3, v3)) * inv_J
        q4 = q + dt * v3
        v4 = qd + dt * a3
        t_end = t0 + (i + 1) * dt
        a4 = (force - b * v4 - _smooth_terms(c, w, g, a, omega, phase, t_end, q4, v4)) * inv_J
        q = q + sixth * (qd + 2.0 * (v2 + v3) + v4)
        qd = qd + sixth * (a1 + 2.0 * (a2 + a3) + a4)
    return q, qd


def advance(
    p: PlantParams, t0: float, h: float, q: float, qd: float, u: float, tau_in: float = 0.0
) -> tuple[float, float]:
    """Integrate the servo of eq. (1) from ``t0`` to ``t0 + h`` with ``u`` and ``tau_in`` held.

    Classical RK4 with ``p.n_substeps`` sub-steps at times ``t0 + i h / n_substeps``; a step that
    contains ``step_time`` in its interior is split there, so the step load acts from exactly
    ``step_time`` on.  Accuracy: see the module docstring.

    Parameters
    ----------
    p : PlantParams
        True plant.
    t0, h : float
        Start time and length [s] of the step; ``h = 0`` returns the state unchanged.
    q, qd : float
        State ``x(t0) = [q, q']``.
    u, tau_in : float
        Motor torque and extra external load [N.m], held over the step.

    Returns
    -------
    tuple of float
        ``(q, qd)`` at ``t0 + h``.

    Raises
    ------
    StepError
        If ``h`` is negative or NaN.
    NonFiniteError
        If the new state is not finite (non-finite input, or an unstable integration).
    """
    if not h > 0.0:
        if h == 0.0:
            return q, qd
        raise StepError(f"h = {h!r} must be >= 0")
    d = p.disturbance
    force = u - tau_in
    t_switch = d.step_time
    tolerance = STEP_TIME_TOLERANCE * max(1.0, abs(t_switch))
    try:
        if d.step_load and t0 + tolerance < t_switch < t0 + h - tolerance:
            q1, qd1 = _rk4(p, t0, t_switch - t0, q, qd, force)
            q1, qd1 = _rk4(p, t_switch, t0 + h - t_switch, q1, qd1, force - d.step_load)
        else:
            q1, qd1 = _rk4(p, t0, h, q, qd, force - d.step_load if _load_on(d, t0 + 0.5 * h) else force)
    except ValueError:  # math.sin of an infinite position
        q1 = qd1 = math.nan
    if not (math.isfinite(q1) and math.isfinite(qd1)):
        raise NonFiniteError(
            f"plant state (q, qd) = ({q1!r}, {qd1!r}) at t = {t0 + h!r} is not finite; it started "
            f"at ({q!r}, {qd!r}) with u = {u!r}, tau_in = {tau_in!r}, h = {h!r} "
            "(expected finite inputs and a step the integrator can resolve)"
        )
    return q1, qd1


def measure(s: SensorParams, q: float, qd: float, rng: random.Random) -> tuple[float, float]:
    """Measured position and velocity ``(q_m, qd_m)`` of the servo.

    ``q_m = round(q / res) * res`` with ``res = 2 pi / encoder_counts`` (skipped when
    ``encoder_counts == 0``); ``qd_m = qd + rng.gauss(0, velocity_noise)`` (skipped, and no random
    number drawn, when ``velocity_noise == 0``).

    Examples
    --------
    >>> measure(SensorParams(), 0.3, -1.0, make_rng(SensorParams()))
    (0.3, -1.0)
    """
    if s.encoder_counts:
        res = _TWO_PI / s.encoder_counts
        q = round(q / res, 0) * res  # float round: NaN/inf pass through instead of raising
    if s.velocity_noise:
        qd = qd + rng.gauss(0.0, s.velocity_noise)
    return q, qd


def nominal_disturbance(J: float, b: float, Jn: float, bn: float, qd: float, u: float, tau_d: float) -> float:
    """Nominal disturbance variable ``tau_dn`` of eq. (2), corrected (docs/design.md section 1).

    ``tau_dn = (Jn/J)(tau_d + b q' - u) + u - bn q'``: the torque that makes the nominal model
    ``Jn q'' + bn q' = u - tau_dn`` reproduce the acceleration of the true servo; this is what the
    observers estimate.

    Examples
    --------
    With the nominal model exact, ``tau_dn = tau_d``.  With ``Jn = 2 J`` the true acceleration
    ``(u - tau_d) / J = 4 rad/s^2`` takes all of ``u = 1`` in the nominal model, so ``tau_dn = 0``:

    >>> round(nominal_disturbance(0.125, 0.045, 0.125, 0.045, qd=2.0, u=1.0, tau_d=0.3), 12)
    0.3
    >>> nominal_disturbance(J=0.125, b=0.0, Jn=0.25, bn=0.0, qd=0.0, u=1.0, tau_d=0.5)
    0.0
    """
    return (Jn / J) * (tau_d + b * qd - u) + u - bn * qd
