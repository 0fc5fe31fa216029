"""The servo's ``J``, ``b``, Coulomb friction, a constant offset (and gravity) from recorded logs.

The plant of docs/design.md section 1.1 with the disturbance of a real drive,

    J q'' + b q' = u - tau_d,    tau_d = coulomb sgn(q') + offset [+ gravity sin(q)],

sampled with the torque ``u(k)`` held over ``[t_k, t_(k+1)]``, has the exact zero-order-hold
velocity recursion of eq. (3) (the second row of ``A_D``, ``B_D``; design.md section 1.3)

    qd(k+1) = e^-y qd(k) + beta (u(k) - tau_d(k)),    y = b Ts / J,    beta = Ts phi1(y) / J,

exact for the linear part and for every term of ``tau_d`` that is constant over the step: the
Coulomb term away from zero velocity and the offset; gravity enters by the trapezoidal mean of
``sin q`` at both ends of the step (second order in ``Ts``).  The recursion is linear in

    theta = [alpha, beta, -beta coulomb, -beta offset, -beta gravity],    alpha = e^-y - 1,

so ``qd(k+1) - qd(k) = theta' x(k)`` with ``x(k) = [qd(k), u(k), sgn qd(k), 1, (sin q(k) + sin q(k+1))/2]``
is a linear regression, and the physical values follow (:func:`physical_values`):
``b = -alpha / beta``, ``J = Ts alpha / (beta log(1 + alpha))``, each load ``= -theta_i / beta``.

Two things a plain least-squares fit would get wrong, and what is done instead:

* **The measured velocity is on both sides.**  Noise ``n`` on ``qd`` enters the regressor
  ``qd(k)`` and the target ``n(k+1) - n(k)``, correlated with each other, and in a closed loop the
  torque ``u(k)`` is computed from ``qd(k)`` too: ordinary least squares is biased.  The fit is
  instrumental-variable least squares: ``qd`` and ``u`` are instrumented by their values
  :data:`INSTRUMENT_LAG` samples earlier (uncorrelated with the noise of the step for white noise and
  for the once-correlated noise of a differentiated position), the other regressors by themselves.
  Without noise this is the exact solution, like least squares.
* **Its residual is correlated from step to step**: it holds ``n(k+1) - a n(k)`` of the velocity
  noise (:func:`_noise_model`), whose sum over the log telescopes, so the usual formulas misjudge
  the estimate's variance.  The covariance is ``(Z'X)^-1 S (X'Z)^-1`` with ``S`` written from that
  structure: ``sigma^2 sum_j c_j c_j'`` (``c_j`` collecting the instruments that multiply the noise of
  sample ``j``) plus ``var(w) Z'Z`` for a white equation error ``w`` (process noise), both variances
  from the residual's autocovariances (:func:`_noise_variances`); the standard errors of the
  physical values follow by the delta method.

Rows near zero velocity are left out: there the Coulomb term changes inside the step (and a real
drive's stiction is not ``sgn``); a row is used when the velocity two and three samples before its
step is at least ``min_speed`` and of one sign (samples the noise of the step does not reach, so
the choice of rows is no selection on the noise; ``sgn`` is taken there too).  The identifiability of the log is the condition number of the
regressor matrix with unit-norm columns; above :data:`WARN_CONDITION` the fit warns and names the
parameters of the near-null direction (e.g. ``J`` and ``b`` when the log has no acceleration),
above :data:`FAIL_CONDITION` (or when a column is constant zero) it refuses.
"""

from __future__ import annotations

import math
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import HpdobError, ParameterError, require_nonnegative, require_positive

INSTRUMENT_LAG = 2
"""Samples between the velocity and torque regressors and their instruments."""
PROCESS_NOISE_Z = 2.0
"""An equation error (process noise) enters the covariance when its variance exceeds this many of its standard errors."""
WARN_CONDITION = 1e4
"""Condition number (unit-norm columns) above which the fit warns that the log cannot separate some parameters."""
FAIL_CONDITION = 1e10
"""Condition number above which the fit refuses: the named parameters are not determined at all."""
MIN_ROWS_PER_PARAMETER = 20
"""The fit needs at least this many usable steps per parameter."""
Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""
DIRECTION_SHARE = 0.2
"""A parameter is named in a near-null direction when its share of that (unit) vector exceeds this."""

NAMES = ("J", "b", "coulomb", "offset", "gravity")
UNITS = {"J": "kg.m2", "b": "N.m.s/rad", "coulomb": "N.m", "offset": "N.m", "gravity": "N.m"}
# the physical parameter each regressor column mostly carries (for the warning)
_COLUMN_NAMES = ("b", "J", "coulomb", "offset", "gravity")


class IdentificationError(HpdobError, ValueError):
    """A log cannot give the parameters (too short, no motion, a direction it cannot separate)."""


class ServoLog(NamedTuple):
    """One recorded log: sample time and the measured rows; ``u[k]`` is the torque over ``[t_k, t_(k+1)]``."""

    name: str
    Ts: float
    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray


class Estimate(NamedTuple):
    """One identified parameter with its standard error and 95 % confidence interval."""

    name: str
    value: float
    std_error: float
    low: float
    high: float
    unit: str


class Identification(NamedTuple):
    """The result of :func:`identify`."""

    estimates: Tuple[Estimate, ...]
    Ts: float
    rows_used: int
    rows_total: int
    residual_rms: float  # of the one-step velocity prediction [rad/s]
    condition_number: float
    warnings: Tuple[str, ...]
    theta: np.ndarray
    covariance: np.ndarray  # of theta
    gravity: bool
    min_speed: float

    def value(self, name: str) -> float:
        """The estimate of parameter ``name``."""
        return next(e.value for e in self.estimates if e.name == name)

    def values(self) -> Dict[str, float]:
        """``{name: value}`` of every identified parameter."""
        return {e.name: e.value for e in self.estimates}


class _Rows(NamedTuple):
    y: np.ndarray
    x: np.ndarray
    z: np.ndarray


def _regression(log: ServoLog, gravity: bool, min_speed: float) -> Tuple[_Rows, np.ndarray]:
    """Target, regressors and instruments of one log, over every step ``k -> k+1`` (and its mask of used rows)."""
    qd, q, u = log.qd, log.q, log.u
    n = qd.size - 1  # steps
    lag = INSTRUMENT_LAG
    y = qd[1:] - qd[:-1]
    # the sign of the velocity and the choice of rows come from samples the step's noise does not reach:
    # chosen on qd(k) itself, the rows kept would depend on the noise in the residual (a selection bias)
    earlier = np.concatenate((qd[:lag], qd[: n - lag]))
    before = np.concatenate((qd[: lag + 1], qd[: n - lag - 1]))
    sign = np.sign(earlier)
    columns = [qd[:-1], u[:n], sign, np.ones(n)]
    if gravity:
        s = np.sin(q)
        columns.append(0.5 * (s[:-1] + s[1:]))  # trapezoidal mean of sin q over the step
    x = np.column_stack(columns)
    z = x.copy()
    z[lag:, 0] = qd[: n - lag]
    z[lag:, 1] = u[: n - lag]
    used = (np.abs(earlier) >= min_speed) & (np.abs(before) >= min_speed) & (sign == np.sign(before))
    used[: lag + 1] = False
    return _Rows(y, x, z), used


def _near_null_names(x: np.ndarray, names: Sequence[str]) -> Tuple[float, List[str]]:
    """Condition number of ``x`` with unit-norm columns and the parameters of its weak directions.

    The weak directions are the right singular vectors whose singular value is below the largest
    over :data:`WARN_CONDITION` (the weakest alone if none); a parameter is named when its share of
    them exceeds :data:`DIRECTION_SHARE`.
    """
    norms = np.linalg.norm(x, axis=0)
    dead = [names[i] for i in np.flatnonzero(norms == 0.0)]
    if dead:
        return math.inf, dead
    _, s, vt = np.linalg.svd(x / norms, full_matrices=False)
    weak = vt[(s * WARN_CONDITION < s[0]) | (np.arange(s.size) == s.size - 1)]
    share = np.sum(weak ** 2, axis=0)
    condition = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    return condition, [names[i] for i in np.flatnonzero(share > DIRECTION_SHARE)]


def _noise_model(a: float, qd_from_q: bool) -> np.ndarray:
    """Taps ``h`` of the residual's measurement-noise part ``sum_i h_i eps(k+1-i)`` for white ``eps``.

    The residual of step ``k`` holds ``n(k+1) - a n(k)`` of the velocity noise ``n``; ``n = eps``
    for white noise on ``qd``, ``n(k) = eps(k) - eps(k-1)`` (over ``Ts``, absorbed in ``eps``) for a
    velocity differentiated from a noisy position.
    """
    taps = np.array([1.0, -a])
    return np.convolve(taps, [1.0, -1.0]) if qd_from_q else taps


def _noise_variances(residuals, noise: np.ndarray) -> Tuple[float, float]:
    """Variances of the white measurement noise and of a white equation error (process noise) in the residuals.

    The residual is ``h * eps + w`` (:func:`_noise_model`): its lag-1 autocovariance is
    ``sigma^2 sum h_i h_(i+1)`` and its variance ``sigma^2 sum h_i^2 + var(w)``.  ``var(w)`` is
    kept only when it exceeds :data:`PROCESS_NOISE_Z` of its own standard errors: in a log whose
    only noise is the velocity sensor's (white), the equation error telescopes and the estimate's
    variance is far below what ``sigma^2`` alone suggests, so an insignificant ``var(w)`` would
    swamp it.
    """
    lag0 = sum(float(np.sum(e[m] ** 2)) for e, m in residuals)
    n0 = sum(int(m.sum()) for _, m in residuals)
    pairs = [(e[1:] * e[:-1])[m[1:] & m[:-1]] for e, m in residuals]
    n1 = sum(p.size for p in pairs)
    gamma0, gamma1 = lag0 / n0, (sum(float(p.sum()) for p in pairs) / n1 if n1 else 0.0)
    h0, h1 = float(noise @ noise), float(noise[1:] @ noise[:-1])
    sigma2 = max(gamma1 / h1, 0.0)
    process2 = gamma0 - sigma2 * h0
    # standard error of gamma0 - (h0/h1) gamma1 from its terms v_k (correlated over the filter's length)
    v = [(e ** 2 - (h0 / h1) * np.concatenate(([0.0], e[1:] * e[:-1])))[m] for e, m in residuals]
    v_all = np.concatenate(v) - process2
    var = float(v_all @ v_all)
    for lag in range(1, noise.size + 1):
        var += 2.0 * float(v_all[lag:] @ v_all[:-lag])
    se = math.sqrt(max(var, 0.0)) / n0
    return sigma2, (process2 if process2 > PROCESS_NOISE_Z * se else 0.0)


def _h(alpha: float) -> Tuple[float, float]:
    """``alpha / log(1 + alpha)`` and its derivative (series near 0, where both forms cancel)."""
    if abs(alpha) < 1e-3:
        return (1 + alpha / 2 - alpha ** 2 / 12 + alpha ** 3 / 24,
                0.5 - alpha / 6 + alpha ** 2 / 8)
    log = math.log1p(alpha)
    return alpha / log, (log - alpha / (1 + alpha)) / log ** 2


def physical_values(theta: np.ndarray, Ts: float) -> Tuple[np.ndarray, np.ndarray]:
    """``[J, b, coulomb, offset(, gravity)]`` from ``theta`` (module docstring) and their Jacobian."""
    alpha, beta, *loads = (float(v) for v in theta)
    if not beta > 0.0:
        raise IdentificationError(f"the fitted torque-to-velocity gain is {beta!r}, not > 0: the torque column does not "
                                  "drive the velocity (wrong column, sign or scale?)")
    if not alpha > -1.0:
        raise IdentificationError(f"the fitted velocity pole is {1 + alpha!r}, not > 0: the log does not follow the "
                                  "servo model")
    h, dh = _h(alpha)
    values = [Ts * h / beta, -alpha / beta] + [-c / beta for c in loads]
    jac = np.zeros((len(values), len(theta)))
    jac[0, 0], jac[0, 1] = Ts * dh / beta, -values[0] / beta
    jac[1, 0], jac[1, 1] = -1.0 / beta, alpha / beta ** 2
    for i, c in enumerate(loads):
        jac[2 + i, 1], jac[2 + i, 2 + i] = c / beta ** 2, -1.0 / beta
    return np.array(values), jac


def identify(logs: Sequence[ServoLog], gravity: bool = False, min_speed: float = 0.1,
             qd_from_q: bool = False) -> Identification:
    """Fit ``J``, ``b``, ``coulomb``, ``offset`` (and ``gravity``) to one or several logs (module docstring).

    Parameters
    ----------
    logs : sequence of ServoLog
        Recorded logs of one servo with one sample time; each contributes its own steps (the
        recursion never crosses from one log to the next).
    gravity : bool
        Fit a load ``gravity sin(q)`` too.
    min_speed : float
        Steps with a speed below this at either end, or a change of sign, are left out [rad/s].
    qd_from_q : bool
        The velocity is the backward difference of the position: its noise is that of ``q``,
        differentiated (the noise model of the intervals).

    Raises
    ------
    IdentificationError
        Too few usable steps, a parameter the logs cannot determine at all (named), or a fit whose
        gains make no physical sense.
    """
    if not logs:
        raise ParameterError("identify needs at least one log")
    min_speed = require_nonnegative("min_speed", min_speed)
    Ts = require_positive("Ts", logs[0].Ts)
    for log in logs[1:]:
        if not math.isclose(log.Ts, Ts, rel_tol=1e-9):
            raise IdentificationError(f"{log.name}: Ts = {log.Ts!r} s but {logs[0].name} has Ts = {Ts!r} s; the logs of "
                                      "one fit must share their sample time")
    n_par = 5 if gravity else 4
    names = _COLUMN_NAMES[:n_par]
    parts, total = [], 0
    for log in logs:
        if log.qd.size < INSTRUMENT_LAG + 2:
            raise IdentificationError(f"{log.name}: {log.qd.size} rows; at least {INSTRUMENT_LAG + 2} are needed")
        rows, used = _regression(log, gravity, min_speed)
        parts.append((rows, used))
        total += used.size
    x = np.concatenate([r.x[m] for r, m in parts])
    needed = MIN_ROWS_PER_PARAMETER * n_par
    if x.shape[0] < needed:
        raise IdentificationError(
            f"{x.shape[0]} usable steps (speed >= min_speed = {min_speed!r} rad/s at both ends, one sign) of {total}; "
            f"at least {needed} are needed ({MIN_ROWS_PER_PARAMETER} per parameter): the log is too short or too slow")
    z = np.concatenate([r.z[m] for r, m in parts])
    y = np.concatenate([r.y[m] for r, m in parts])
    condition, weak = _near_null_names(x, names)
    pretty = ", ".join(weak)
    if not condition <= FAIL_CONDITION:
        raise IdentificationError(
            f"the log cannot separate {pretty} (condition number {condition:.3g} > {FAIL_CONDITION:g}): "
            f"{_advice(weak)}")
    warnings = []
    if condition > WARN_CONDITION:
        warnings.append(f"the log hardly separates {pretty} (condition number {condition:.3g} > {WARN_CONDITION:g}); "
                        f"their values and intervals are unreliable: {_advice(weak)}")
    zx = z.T @ x
    theta = np.linalg.solve(zx, z.T @ y)
    a = 1.0 + float(theta[0])
    residuals = [np.where(used, rows.y - rows.x @ theta, 0.0) for rows, used in parts]
    noise = _noise_model(a, qd_from_q)
    sigma2, process2 = _noise_variances([(e, used) for e, (_, used) in zip(residuals, parts)], noise)
    s = np.zeros((n_par, n_par))
    for e, (rows, used) in zip(residuals, parts):
        zm = rows.z * used[:, None]
        # sum_k z_k e_k = sum_j eps_j c_j + sum_k z_k w_k: c_j collects the noise filter's taps over the used steps
        c = np.zeros((zm.shape[0] + noise.size, n_par))
        for i, tap in enumerate(noise):
            c[i : i + zm.shape[0]] += tap * zm
        s += sigma2 * (c.T @ c) + process2 * (zm.T @ zm)
    inverse = np.linalg.inv(zx)
    covariance = inverse @ s @ inverse.T
    values, jac = physical_values(theta, Ts)
    cov_values = jac @ covariance @ jac.T
    estimates = []
    for name, value, var in zip(NAMES, values, np.diag(cov_values)):
        se = math.sqrt(max(float(var), 0.0))
        estimates.append(Estimate(name, float(value), se, float(value) - Z95 * se, float(value) + Z95 * se, UNITS[name]))
    if values[1] < 0:
        warnings.append(f"b = {values[1]:.4g} N.m.s/rad is negative: the log does not show the viscous friction "
                        "(b is set to 0 where the FMUs need it)")
    residual = np.concatenate([e[used] for e, (_, used) in zip(residuals, parts)])
    return Identification(tuple(estimates), Ts, int(x.shape[0]), total, float(math.sqrt(np.mean(residual ** 2))),
                          condition, tuple(warnings), theta, covariance, gravity, min_speed)


def _advice(weak: Sequence[str]) -> str:
    if {"J", "b"} <= set(weak) and "offset" not in weak:
        return "the velocity barely changes (give a log with acceleration)"
    if {"coulomb", "offset"} <= set(weak) and "J" not in weak:
        return "the velocity keeps one sign (give a log that moves both ways)"
    return "the log barely excites the servo (give a log with varying torque, acceleration and both directions)"


def predict(result: Identification, log: ServoLog) -> Tuple[np.ndarray, np.ndarray]:
    """The identified model over ``log``: one-step predictions and a free run from ``qd(0)``.

    The one-step prediction at ``k+1`` starts from the measured ``qd(k)``; the free run uses the
    measured torque only (and the measured ``q`` for gravity), so it shows drift the one-step
    residual hides.  Both arrays have the log's length (element 0 is the measured ``qd(0)``).
    """
    theta = result.theta
    rows, _ = _regression(log, result.gravity, 0.0)
    one_step = np.concatenate(([log.qd[0]], log.qd[:-1] + rows.x @ theta))
    a = 1.0 + theta[0]
    forcing = rows.x[:, 1:] @ theta[1:]  # the torque terms, with the measured sign of qd replaced below
    free = np.empty_like(log.qd)
    free[0] = log.qd[0]
    coulomb_term = theta[2]
    for k in range(log.qd.size - 1):
        f = forcing[k] + coulomb_term * (np.sign(free[k]) - rows.x[k, 2])
        free[k + 1] = a * free[k] + f
    return one_step, free
