"""The largest observer gain that is robust over a range of ``Jn/J`` and quiet enough: ``hpdob-fmu tune``.

The paper's trade-off (section IV) in one decision: a larger gain tracks a changing disturbance
faster (bandwidth), amplifies the velocity noise more, and destabilises the loop at a smaller
``Jn/J``.  For one observer (DOb, HPDOb1, HPDOb2, with ``g_p = g_o = g`` as in
:mod:`.stability`) and a nominal model ``(Jn, bn)``, a gain is *admissible* when, for every
ratio of a grid spanning ``[ratio_min, ratio_max]`` (real plant ``J = Jn / ratio``, ``b``):

* the loop of :func:`~.closed_loop.closed_loop_matrix` (PD controller with the same nominal
  values; Gauss-Seidel, and Jacobi when asked) is stable, spectral radius ``< 1``, and its fast
  (observer) modes, those farther than :data:`~.stability.SLOW_DISTANCE` from ``z = 1``, have a
  radius of at most ``1 - margin`` (the PD poles sit near ``z = 1`` and fix the spectral radius
  near 0.9995 for every stable loop of the paper, so the margin is stated on the fast modes;
  :func:`slow_distance` widens the slow band for a slower sampling or a faster PD loop);
* the standard deviation of ``tau_hat`` predicted for white velocity noise ``qd_noise`` (the H2
  norm of :func:`~.transfer.noise_tf`, as the ``estimate`` report predicts it) is within
  ``noise_budget``, if one is given.

:func:`largest_gain` scans the gains and bisects the last admissible-to-inadmissible change;
:func:`admissible` is the test itself (the brute-force check calls it on a dense grid).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import ParameterError, require_nonnegative, require_positive
from ..core.observers import make_observer_params
from .stability import G_MAX, G_MIN, SLOW_DISTANCE, radius_maps
from .transfer import estimate_tf, frequency_response, noise_tf, rms_gain

OBSERVERS = (("ConventionalDOb", 0), ("HPDOb1", 1), ("HPDOb2", 2))
DEFAULT_MARGIN = 0.05
"""Default stability margin: every fast mode within ``|z| <= 1 - margin`` over the whole range."""
PD_FACTOR = 3.0
"""Modes within this many times the PD loop's ``|z - 1|`` of ``z = 1`` are the PD's (:func:`slow_distance`)."""
DEFAULT_RATIOS = 9
"""Ratios ``Jn/J`` checked, geometrically spaced over the range, both ends included."""


class TuneSetup(NamedTuple):
    """The nominal model, the controller and the robustness and noise requirements."""

    Jn: float
    bn: float
    Ts: float
    Kp: float
    Kd: float
    ratio_min: float
    ratio_max: float
    b: Optional[float] = None  # real viscous friction of the range (default: bn)
    qd_noise: float = 0.0  # standard deviation of the velocity noise [rad/s]
    noise_budget: Optional[float] = None  # largest standard deviation of tau_hat [N.m]
    margin: float = DEFAULT_MARGIN
    schedules: Tuple[str, ...] = ("gauss-seidel",)
    n_ratios: int = DEFAULT_RATIOS

    def ratios(self) -> np.ndarray:
        """The ratios ``Jn/J`` of the check (both ends included)."""
        if self.ratio_min == self.ratio_max:
            return np.array([self.ratio_min])
        return np.geomspace(self.ratio_min, self.ratio_max, int(self.n_ratios))


def check_setup(s: TuneSetup) -> TuneSetup:
    """Validate ``s``; each message names the value and its bound."""
    require_positive("Jn", s.Jn)
    require_nonnegative("bn", s.bn)
    require_positive("Ts", s.Ts)
    require_positive("Kp", s.Kp)
    require_positive("Kd", s.Kd)
    require_positive("ratio_min", s.ratio_min)
    require_positive("ratio_max", s.ratio_max)
    if not s.ratio_min <= s.ratio_max:
        raise ParameterError(f"ratio_max = {s.ratio_max!r} must be >= ratio_min = {s.ratio_min!r}")
    require_nonnegative("qd_noise", s.qd_noise)
    if s.noise_budget is not None:
        require_positive("noise_budget", s.noise_budget)
    if not 0.0 <= s.margin < 1.0:
        raise ParameterError(f"margin = {s.margin!r} must satisfy 0 <= margin < 1")
    if s.b is not None:
        require_nonnegative("b", s.b)
    if int(s.n_ratios) < 2:
        raise ParameterError(f"n_ratios = {s.n_ratios!r} must be >= 2")
    return s


class GainCheck(NamedTuple):
    """What the analysis predicts for one observer and gain over the whole range."""

    g: float
    spectral_radius: float  # worst over ratios and schedules
    fast_radius: float  # worst fast-mode radius
    worst_ratio: float  # where the fast radius is worst
    noise_std: float  # predicted std of tau_hat [N.m]
    bandwidth_hz: float  # -3 dB frequency of the estimate's response to the disturbance
    admissible: bool


def predicted_noise(order: int, g: float, s: TuneSetup) -> float:
    """Standard deviation of ``tau_hat`` for white noise ``qd_noise`` on ``qd`` (H2 norm of the noise transfer)."""
    return rms_gain(noise_tf(make_observer_params(s.Jn, s.bn, s.Ts, g, g, order), "qd")) * s.qd_noise


def bandwidth_hz(order: int, g: float, Ts: float) -> float:
    """-3 dB frequency of ``T_hat/T`` on the nominal plant (:func:`~.transfer.estimate_tf`), in Hz.

    The estimate's response ``1 - E/T`` starts at 1 (a constant disturbance is estimated exactly)
    and falls towards Nyquist; the HPDOb's peaks above 1 first.  This is the first frequency where
    its magnitude drops below ``1/sqrt(2)``, on a fine logarithmic grid (Nyquist if it never does).
    """
    tf = estimate_tf(make_observer_params(1.0, 0.0, Ts, g, g, order))  # independent of Jn, bn (eq. 9, 20)
    f = np.geomspace(1e-4 / Ts, 0.5 / Ts, 4000)
    below = np.flatnonzero(np.abs(frequency_response(tf, f)) < 1.0 / math.sqrt(2.0))
    return float(f[below[0]]) if below.size else 0.5 / Ts


def slow_distance(s: TuneSetup) -> float:
    """``|z - 1|`` below which a mode counts as a PD pole, not an observer mode.

    :data:`~.stability.SLOW_DISTANCE`, or three times the PD loop's own ``|z - 1|``
    (``max(sqrt(Kp), Kd) Ts``) when that is larger (slower sampling, faster PD).
    """
    return max(SLOW_DISTANCE, PD_FACTOR * max(math.sqrt(s.Kp), s.Kd) * s.Ts)


def radii(order: int, gains: Sequence[float], s: TuneSetup) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Worst spectral radius, worst fast radius (over ratios and schedules) and the ratio of the latter, per gain."""
    # radius_maps puts Jn = ratio * J: with the plant's J = Jn / ratio the nominal Jn is the given one
    ratios = s.ratios()
    worst = np.full(len(gains), -np.inf)
    worst_fast = np.full(len(gains), -np.inf)
    at = np.zeros(len(gains))
    for schedule in s.schedules:
        for ratio in ratios:
            maps = radius_maps(order, gains, [ratio], J=s.Jn / ratio, b=s.bn if s.b is None else s.b, bn=s.bn,
                               Ts=s.Ts, Kp=s.Kp, Kd=s.Kd, schedule=schedule, slow_distance=slow_distance(s))
            radius, fast = maps.radius[0], maps.fast_radius[0]
            worst = np.maximum(worst, radius)
            at = np.where(fast > worst_fast, ratio, at)
            worst_fast = np.maximum(worst_fast, fast)
    return worst, worst_fast, at


def admissible(order: int, gains: Sequence[float], s: TuneSetup) -> np.ndarray:
    """Whether each gain meets the stability margin over the range and the noise budget (module docstring)."""
    gains = np.asarray(gains, dtype=float)
    worst, worst_fast, _ = radii(order, gains, s)
    ok = (worst < 1.0) & (worst_fast <= 1.0 - s.margin)
    if s.noise_budget is not None:
        ok &= np.array([predicted_noise(order, g, s) <= s.noise_budget for g in gains])
    return ok


def check_gain(order: int, g: float, s: TuneSetup) -> GainCheck:
    """The analysis' numbers for one gain."""
    worst, worst_fast, at = radii(order, [g], s)
    noise = predicted_noise(order, g, s)
    ok = bool(worst[0] < 1.0 and worst_fast[0] <= 1.0 - s.margin
              and (s.noise_budget is None or noise <= s.noise_budget))
    return GainCheck(float(g), float(worst[0]), float(worst_fast[0]), float(at[0]), noise,
                     bandwidth_hz(order, g, s.Ts), ok)


def largest_gain(order: int, s: TuneSetup, n_scan: int = 40, rtol: float = 1e-6,
                 g_min: float = G_MIN, g_max: float = G_MAX) -> float:
    """Largest admissible gain in ``[g_min, g_max]``: scan ``n_scan`` gains, bisect the last change.

    Returns ``nan`` when no scanned gain is admissible (the range or the budget is too demanding
    for this observer).
    """
    check_setup(s)
    gains = np.linspace(g_min, g_max, int(n_scan))
    ok = admissible(order, gains, s)
    if not ok.any():
        return math.nan
    i = int(np.flatnonzero(ok)[-1])
    if i == gains.size - 1:
        return float(gains[-1])
    good, bad = float(gains[i]), float(gains[i + 1])
    while bad - good > rtol * bad:
        middle = 0.5 * (good + bad)
        if admissible(order, [middle], s)[0]:
            good = middle
        else:
            bad = middle
    return good
