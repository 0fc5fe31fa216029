"""Timing policies of the FMUs: which communication step ``[t, t + h]`` a slave accepts.

Two policies, as pure functions of the step and the slave's bookkeeping (standard library only,
no FMI, no state): :func:`fixed_step_problem` for a sampled FMU (one doStep = one sample of period
``Ts`` on the grid ``t_start + k Ts``, samples counted as integers) and :func:`continuous_problem`
for a continuous-time FMU (any positive step, contiguous in time).  Each returns ``None`` for an
acceptable step, else the reason to refuse it; the slave (``plumbing``) turns a reason into a
refused ``fmi2DoStep``.

The tolerances are plain named constants here and nowhere else: documentation, tests and other
implementations of the FMUs read them from this module.
"""

from __future__ import annotations

import math
from typing import Optional

STEP_RTOL = 1e-6
"""Relative tolerance on a fixed-step FMU's step size.  fmpy's steps differ from Ts by ~1e-12,
libcosim's by up to ~2e-16 t/Ts (it forms h as a difference of integer-ns times); a wrong step is off
by far more."""

GRID_TOLERANCE = 1e-3
"""How far, in samples, a fixed-step FMU's communication point may lie from its sample grid
``t_start + k Ts``.  ecos adds up its time: at Ts = 1e-4 it drifts by 1e-9 Ts after 10^4 steps and
1e-7 Ts after 10^5 (measured; the drift grows like k^2), so a tolerance of 1e-9 Ts refused its step
10 570.  A skipped or repeated sample is a whole sample off, which the integer sample count catches."""

TIME_RTOL = 1e-12
"""Relative round-off of a communication time (a few thousand ulps).  A continuous FMU's ``t`` may
lie ``STEP_RTOL h + TIME_RTOL |t|`` from the end of its last step; the former ``STEP_RTOL |t|`` let
a master skip a whole 1e-4 s step unnoticed at t = 100 s."""


def fixed_step_problem(model: str, t: float, h: float, Ts: float, start_time: float, k: int,
                       stop_time: Optional[float]) -> Optional[str]:
    """Why a fixed-step FMU ``model`` refuses the step ``[t, t + h]`` as its sample ``k``, or ``None``.

    The step must be ``Ts`` (relative tolerance :data:`STEP_RTOL`), ``t`` must be the grid point
    ``start_time + k Ts`` (within :data:`GRID_TOLERANCE` samples, so that no sample is skipped or
    repeated), time must advance, and sample ``k + 1`` must not lie past ``stop_time`` (``None``:
    no stop time).
    """
    if not abs(h - Ts) <= STEP_RTOL * Ts:
        return (f"step size {h!r} s is not the sampling period Ts = {Ts!r} s; {model} is fixed-step (one "
                f"doStep = one sample): use communication step Ts (fmpy: --output-interval {Ts!r})")
    elapsed = t - start_time
    samples = elapsed / Ts
    n = round(samples) if math.isfinite(samples) else None
    if n != k or abs(elapsed - n * Ts) > GRID_TOLERANCE * Ts:
        expected = start_time + k * Ts
        return (f"communication point t = {t!r} s is not the next sample: expected sample {k} at "
                f"t = {expected!r} s (t_start = {start_time!r} s, Ts = {Ts!r} s); samples must not "
                f"be skipped or repeated (to repeat, restore an FMU state; fmpy: --output-interval {Ts!r})")
    if not t + h > t:
        return f"the step h = {h!r} s is below the resolution of t = {t!r} s: time would not advance"
    if stop_time is not None and k + 1 > (stop_time - start_time) / Ts + GRID_TOLERANCE:
        return (f"the step to t = {start_time + (k + 1) * Ts!r} s (sample {k + 1}) would pass the "
                f"stop time {stop_time!r} s given to fmi2SetupExperiment")
    return None


def continuous_problem(t: float, h: float, last_end: float, stop_time: Optional[float]) -> Optional[str]:
    """Why a continuous-time FMU refuses the step ``[t, t + h]``, or ``None``.

    ``h`` must be finite and positive, ``t`` must continue the last step, which ended at
    ``last_end`` (within ``STEP_RTOL h + TIME_RTOL |last_end|``), time must advance, and ``t + h``
    must not pass ``stop_time`` (``None``: no stop time) by more than
    ``GRID_TOLERANCE h + TIME_RTOL |stop_time|``.
    """
    if not (math.isfinite(h) and h > 0.0):
        return f"step size h = {h!r} s must be finite and > 0"
    if not abs(t - last_end) <= STEP_RTOL * h + TIME_RTOL * abs(last_end):
        return (f"communication point t = {t!r} s does not continue the last step, which ended at "
                f"t = {last_end!r} s (to go back, restore an FMU state)")
    if not t + h > t:
        return f"the step h = {h!r} s is below the resolution of t = {t!r} s: time would not advance"
    if stop_time is not None and t + h > stop_time + GRID_TOLERANCE * h + TIME_RTOL * abs(stop_time):
        return f"the step to t = {t + h!r} s would pass the stop time {stop_time!r} s given to fmi2SetupExperiment"
    return None
