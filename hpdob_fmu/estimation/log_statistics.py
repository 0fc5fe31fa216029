"""Noise, steady windows and steps of the estimates over a log, for :mod:`.noise_report`.

The disturbance in a log may be constant, stepped, periodic or a ramp; the report's numbers must
hold for each or say that they do not apply.  Three measurements, each with its assumption:

* **Noise** from differences.  The ``m``-th difference of a disturbance that is smooth at the
  sample scale (a ramp, a sinusoid far below Nyquist) is nearly zero; that of white noise of
  standard deviation ``s`` has ``s sqrt(C(2m, m))``.  Steps add a few large differences, which a
  median-based spread (:func:`robust_std`) ignores.  So the sensor's noise is measured from its
  own differences anywhere in the log, and the noise on an estimate ``N(z) n`` from the estimate's
  second differences through ``||N||_2 / ||(1 - z^-1)^2 N||_2`` (:func:`estimate_noise_std`).
* **Steady windows**: runs of blocks whose spread is the estimate's noise (within
  ``STEADY_RATIO``) and whose mean does not move; a periodic or ramping disturbance has none.
* **Steps** from the jump between the means just before and just after each sample, the
  observer's settling time apart (from the analysis's step response); a ramp's constant jump is
  the median and does not count, nor a slow oscillation within the jumps' own spread
  (:func:`find_steps`).  The change is measured between straight lines fitted before and after.
"""

from __future__ import annotations

import math
from typing import List, NamedTuple, Optional, Sequence

import numpy as np
import scipy.ndimage
import scipy.signal

from ..analysis.transfer import DiscreteTF, rms_gain

MAD_TO_STD = 1.482602218505602
"""Standard deviation of a normal variable per median absolute deviation."""
BLOCK_SAMPLES = 100
MIN_BLOCKS = 8
"""Samples per block of the steady-window search and line fits, and at least this many blocks per log."""
MIN_WINDOW_BLOCKS = 3
"""A steady window spans at least this many blocks."""
STEADY_RATIO = 1.5
"""A block is steady when its spread is at most this many noise standard deviations of the estimate and
its mean within that many of the previous block's; a window when its whole spread is."""
ROUND_OFF = 1e-12
"""Relative floor of every noise figure (a noise-free log still has round-off)."""
STEP_NOISE_RATIO = 8.0
"""A jump between the line fits is a step when it exceeds this many of its own spreads over the log."""
MIN_STEP_FRACTION = 0.01
"""Nor is a jump below this fraction of the estimate's range over the log (the tail of its start-up)."""
ONSET_NOISE_RATIO = 4.0
ONSET_FRACTION = 0.05
"""A step's onset: the first sample that leaves the line before it by this many noise standard
deviations or this fraction of the change, whichever is larger."""
SETTLED = 1e-3
"""The observer has settled after a step when its step response stays within this fraction of the change."""


def robust_std(x: np.ndarray) -> float:
    """Standard deviation from the median absolute deviation (a few outliers do not move it)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    return float(MAD_TO_STD * np.median(np.abs(x - np.median(x))))


def white_noise_std(x: np.ndarray, order: int = 1) -> float:
    """Standard deviation of white noise on ``x`` from its ``order``-th differences (slow motion cancels).

    The ``m``-th difference of white noise of variance ``s^2`` has the variance ``C(2m, m) s^2``.
    """
    return robust_std(np.diff(x, n=order)) / math.sqrt(math.comb(2 * order, order))


def looks_white(x: np.ndarray, order: int) -> bool:
    """Whether the ``order``-th differences of ``x`` correlate with their neighbours as white noise's do.

    Those of white noise have the lag-1 correlation ``-C(2m, m+1) / C(2m, m)`` (-2/3 for ``m = 2``);
    those of a smooth motion without noise, close to +1.  The differences beyond five robust
    standard deviations (a step) are left out.  True when the correlation is nearer the white value.
    """
    d = np.diff(np.asarray(x, dtype=float), n=order)
    spread = robust_std(d)
    if not spread > 0:
        return False
    keep = np.abs(d - np.median(d)) <= 5 * spread
    pairs = keep[1:] & keep[:-1]
    a, b = d[1:][pairs], d[:-1][pairs]
    if a.size < 10:
        return False
    white = -math.comb(2 * order, order + 1) / math.comb(2 * order, order)
    correlation = float(np.corrcoef(a, b)[0, 1])
    return abs(correlation - white) < abs(correlation - 1.0)


def differenced(tf: DiscreteTF, order: int) -> DiscreteTF:
    """``(1 - z^-1)^order tf``."""
    num, den = np.asarray(tf.num, float), np.asarray(tf.den, float)
    for _ in range(order):
        num, den = np.polymul(num, [1.0, -1.0]), np.polymul(den, [1.0, 0.0])
    return DiscreteTF(num, den, tf.Ts)


def estimate_noise_std(estimate: np.ndarray, noise_tf: DiscreteTF, order: int = 2) -> float:
    """The standard deviation of the noise ``N(z) n`` on ``estimate``, from its ``order``-th differences."""
    return robust_std(np.diff(estimate, n=order)) * rms_gain(noise_tf) / rms_gain(differenced(noise_tf, order))


def step_response(tf: DiscreteTF, n: int) -> np.ndarray:
    """The first ``n`` samples of the response of ``tf`` to a unit step at sample 0."""
    num, den = np.asarray(tf.num, float), np.asarray(tf.den, float)
    num = np.concatenate([np.zeros(den.size - num.size), num])
    return scipy.signal.lfilter(num, den, np.ones(n))


def settling_samples(tf: DiscreteTF, limit: int) -> int:
    """Samples until the step response of ``tf`` stays within :data:`SETTLED` of 1 (at most ``limit``)."""
    y = step_response(tf, limit)
    outside = np.flatnonzero(np.abs(y - 1.0) > SETTLED)
    return int(outside[-1]) + 1 if outside.size else 0


def response_lags(tf: DiscreteTF, n: int = 20000) -> tuple:
    """``(lag50, lag90)`` in samples of the step response of ``tf``, from the first sample past
    :data:`ONSET_FRACTION` (the report's onset rule on a noise-free log); None if never reached."""
    y = step_response(tf, n)
    started = np.flatnonzero(y > ONSET_FRACTION)
    if not started.size:
        return None, None
    lags = []
    for fraction in (0.5, 0.9):
        reached = np.flatnonzero(y[started[0]:] >= fraction)
        lags.append(int(reached[0]) if reached.size else None)
    return tuple(lags)


class Window(NamedTuple):
    """Samples ``start`` to ``stop - 1``."""

    start: int
    stop: int


def block_size(n: int) -> int:
    """Samples per block for a log of ``n`` rows (``BLOCK_SAMPLES``, fewer so that there are ``MIN_BLOCKS``)."""
    return min(BLOCK_SAMPLES, n // MIN_BLOCKS)


def noise_floor(estimate: np.ndarray, noise_std: float) -> float:
    """``noise_std``, at least the round-off of the estimate's size."""
    return max(float(noise_std), ROUND_OFF * float(np.max(np.abs(estimate), initial=0.0)), 1e-300)


def steady_windows(estimates: Sequence[np.ndarray], noise_stds: Sequence[float],
                   block: Optional[int] = None) -> List[Window]:
    """Runs of at least :data:`MIN_WINDOW_BLOCKS` blocks where every estimate is constant to its noise.

    A block is steady when its spread is at most ``STEADY_RATIO`` times the estimate's noise and its
    mean within as much of the previous block's; a run of them is kept when its whole spread is too
    (a slow drift of steady-looking blocks is not a steady window).  A trailing partial block is ignored.
    """
    n = estimates[0].size
    block = block or block_size(n)
    if block < 2:
        return []
    n_blocks = n // block
    steady = np.ones(n_blocks, dtype=bool)
    jump = np.zeros(n_blocks, dtype=bool)
    floors = [noise_floor(e, s) for e, s in zip(estimates, noise_stds)]
    for e, floor in zip(estimates, floors):
        blocks = e[: n_blocks * block].reshape(n_blocks, block)
        steady &= blocks.std(axis=1) <= STEADY_RATIO * floor
        jump[1:] |= np.abs(np.diff(blocks.mean(axis=1))) > STEADY_RATIO * floor
    runs, start = [], None
    for b in range(n_blocks + 1):
        if start is not None and (b == n_blocks or not steady[b] or jump[b]):
            runs.append(Window(start * block, b * block))
            start = None
        if b < n_blocks and steady[b] and start is None:
            start = b
    return [w for w in runs if w.stop - w.start >= MIN_WINDOW_BLOCKS * block and
            all(e[w.start:w.stop].std() <= STEADY_RATIO * floor for e, floor in zip(estimates, floors))]


class Step(NamedTuple):
    onset: int  # sample
    change: List[float]  # per estimate
    lag50: List[Optional[float]]  # s from the onset
    lag90: List[Optional[float]]


def local_slope(estimate: np.ndarray, span: int) -> np.ndarray:
    """Per sample, the slope of a smooth disturbance: the median of the least-squares slopes of the five
    ``span``-sample blocks around it (a step moves one block's slope; noise averages out in each)."""
    n_blocks = max(1, estimate.size // span)
    blocks = estimate[: n_blocks * span].reshape(n_blocks, span)
    i = np.arange(span) - (span - 1) / 2
    slopes = blocks @ i / np.sum(i * i)
    smooth = scipy.ndimage.median_filter(slopes, size=5, mode="nearest")
    slope = np.repeat(smooth, span)
    return np.concatenate([slope, np.full(estimate.size - slope.size, smooth[-1])])


def mean_jumps(estimate: np.ndarray, width: int, gap: int, skip: int = 0) -> np.ndarray:
    """``J[k]``: the mean over ``[k + gap, k + gap + width)`` minus the one over ``[k - width, k)``, less what
    the local slope (:func:`local_slope`) adds over that distance; NaN where a window leaves the log and
    over the first ``skip`` samples (the observer's start)."""
    kernel = np.concatenate([-np.ones(width), np.zeros(gap), np.ones(width)]) / width
    jumps = np.full(estimate.size, np.nan)
    valid = np.correlate(estimate, kernel, mode="valid")
    jumps[width:width + valid.size] = valid
    jumps -= (gap + width) * local_slope(estimate, gap + 2 * width)
    jumps[:width + skip] = np.nan
    return jumps


def _line(e: np.ndarray, window: slice):
    """The least-squares line through ``e[window]`` as a function of the sample index."""
    k = np.arange(window.start, window.stop)
    slope, intercept = np.polyfit(k - window.start, e[window], 1)
    return lambda j: intercept + slope * (np.asarray(j) - window.start)


def find_steps(estimates: Sequence[np.ndarray], settle: int, Ts: float, width: Optional[int] = None) -> List[Step]:
    """Steps of the estimates and each one's lag to 50 % and 90 % of its change (module docstring).

    ``settle``: samples an estimate needs after a step (:func:`settling_samples`, the slowest
    observer's); the line after a sample starts that many samples later.
    """
    n = estimates[0].size
    gap = settle + 5
    width = width or max(3, gap // 2)
    fit = max(width, block_size(n))  # samples of the lines before and after a step
    if n < 2 * width + gap + 2:
        return []
    jumps = [mean_jumps(e, width, gap, skip=settle + gap + 2 * width) for e in estimates]  # past the start-up
    significant = np.zeros(n, dtype=bool)
    thresholds = []
    for e, j in zip(estimates, jumps):
        finite = j[np.isfinite(j)]
        if not finite.size:
            return []
        thresholds.append(STEP_NOISE_RATIO * max(robust_std(finite), MIN_STEP_FRACTION * float(np.ptp(e)) / STEP_NOISE_RATIO))
        with np.errstate(invalid="ignore"):
            significant |= np.abs(j - np.median(finite)) > thresholds[-1]  # a ramp's jump is the median
    candidates = np.flatnonzero(significant)
    groups = np.split(candidates, np.flatnonzero(np.diff(candidates) > gap) + 1) if candidates.size else []
    steps = []
    for group in groups:
        if group.size == 0:
            continue
        rising = []  # per estimate: where its jump first nears its largest (the windows then clear the step)
        for j in jumps:
            size = np.abs(j[group] - np.median(j[np.isfinite(j)]))
            rising.append(int(group[np.flatnonzero(size >= 0.9 * size.max())[0]]))
        first = min(rising)
        before = slice(max(0, first - fit), first)
        if before.stop - before.start < 3:
            continue
        lines = [_line(e, before) for e in estimates]
        rough = [float(j[k]) for j, k in zip(jumps, rising)]
        end = min(n, first + 2 * gap + width)
        onsets = []
        for e, line, c in zip(estimates, lines, rough):
            noise = np.std(e[before] - line(np.arange(before.start, before.stop)))
            left = np.flatnonzero(np.abs(e[first:end] - line(np.arange(first, end))) >
                                  max(ONSET_NOISE_RATIO * noise, ONSET_FRACTION * abs(c)))
            onsets.append(first + int(left[0]) if left.size else end)
        onset = min(onsets)
        after = slice(onset + gap, min(n, onset + gap + fit))
        if after.stop - after.start < 3:
            continue
        changes = [float(_line(e, after)(onset) - line(onset)) for e, line in zip(estimates, lines)]
        if not any(abs(c) > threshold for c, threshold in zip(changes, thresholds)):
            continue  # the jump was a fast change of the disturbance's slope, not a step of its value
        lags = {0.5: [], 0.9: []}
        for e, line, c in zip(estimates, lines, changes):
            progress = (e[onset:after.stop] - line(np.arange(onset, after.stop))) / c
            for fraction, out in lags.items():
                reached = np.flatnonzero(progress >= fraction)
                out.append(float(reached[0] * Ts) if reached.size else None)
        if None in lags[0.5]:
            continue  # an estimate never got half-way: a bend of the disturbance, not a step the estimates follow
        steps.append(Step(onset, changes, lags[0.5], lags[0.9]))
    return steps
