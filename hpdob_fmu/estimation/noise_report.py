"""Accuracy against noise of observers run over a log: steady windows, noise predicted by the analysis, lag at steps.

The choice between the DOb and an HPDOb (paper section IV) is a trade of tracking against noise:
the HPDOb follows a changing disturbance with less lag, and its estimate is noisier.  For the
estimates of one pass over a log (:func:`hpdob_fmu.estimation.logs.estimate_log` with a :class:`Collector`)
:func:`write_report` writes ``report.md`` (and ``report.json``) with, per observer:

* over each *steady window* (given, or found by :func:`steady_windows`) the mean and standard
  deviation of ``tau_hat``;
* the standard deviation the analysis predicts from the measured velocity noise: white noise of
  standard deviation ``s_qd`` on ``qd`` gives ``rms_gain(noise_tf(p, "qd")) * s_qd`` on ``tau_hat``
  (:mod:`hpdob_fmu.analysis.transfer`, H2 norm).  ``s_qd`` is measured in the steady windows as
  the standard deviation of the second difference ``qd(k) - 2 qd(k-1) + qd(k-2)`` over ``sqrt(6)``,
  which is ``s_qd`` for white noise and free of motion at constant acceleration (the first
  difference is not: a slowly changing acceleration under a constant load adds to it).  With
  ``qd`` differentiated from ``q`` the noise is that of ``q`` (third difference over ``sqrt(20)``)
  through ``noise_tf(p, "q") + noise_tf(p, "qd") (z - 1) / (Ts z)``;
* at each *step* (the mean changes between consecutive steady windows by more than
  ``STEP_NOISE_RATIO`` noise standard deviations) the time from its onset to 50 % and 90 % of the
  change;

and the figures ``estimates.png`` (the whole log) and ``zoom.png`` (around the largest step).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import List, NamedTuple, Optional, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..analysis.transfer import DiscreteTF, noise_tf, rms_gain
from ..core.errors import ParameterError
from ..core.observers import ObserverParams

# Samples per block of the automatic steady-window search, and at least this many blocks.
BLOCK_SAMPLES = 100
MIN_BLOCKS = 8
# A block is steady when every estimate's standard deviation in it is at most this many times its
# quietest blocks' (10th percentile), and its mean within that many of the previous block's.
STEADY_RATIO = 2.0
FLOOR_PERCENTILE = 10
# A change between steady windows is a step when it exceeds this many noise standard deviations;
# its onset is the first sample where an estimate leaves the window's mean by ONSET_NOISE_RATIO
# standard deviations or ONSET_FRACTION of the change, whichever is larger.
STEP_NOISE_RATIO = 5.0
ONSET_NOISE_RATIO = 4.0
ONSET_FRACTION = 0.05
# Points drawn per curve of the whole-log figure (min/max envelope beyond).
PLOT_POINTS = 4000


class Collector:
    """An :func:`~hpdob_fmu.estimation.logs.estimate_log` sink that keeps time, q, qd and the estimates.

    Holds ``8 * (3 + n_observers)`` bytes per row: the report needs the whole log.
    """

    def __init__(self):
        self._parts: List[list] = []
        self.Ts: Optional[float] = None

    def __call__(self, chunk, tau_hats: Sequence[np.ndarray]) -> None:
        self.Ts = chunk.Ts
        self._parts.append([chunk.time, chunk.q, chunk.qd, *tau_hats])

    def arrays(self) -> List[np.ndarray]:
        """``[time, q, qd, tau_hat_1, ...]`` over the whole log."""
        return [np.concatenate(column) for column in zip(*self._parts)]


class Window(NamedTuple):
    """Samples ``start`` to ``stop - 1``."""

    start: int
    stop: int


def steady_windows(estimates: Sequence[np.ndarray], block: Optional[int] = None) -> List[Window]:
    """Runs of blocks where every estimate is as quiet as its quietest blocks and does not jump.

    ``block`` samples per block (default ``BLOCK_SAMPLES``, fewer for short logs so that there are
    ``MIN_BLOCKS``); a trailing partial block is ignored.
    """
    n = estimates[0].size
    block = block or min(BLOCK_SAMPLES, n // MIN_BLOCKS)
    if block < 2:
        return []
    n_blocks = n // block
    steady = np.ones(n_blocks, dtype=bool)
    jump = np.zeros(n_blocks, dtype=bool)
    for e in estimates:
        blocks = e[: n_blocks * block].reshape(n_blocks, block)
        std, mean = blocks.std(axis=1), blocks.mean(axis=1)
        floor = np.percentile(std, FLOOR_PERCENTILE)
        steady &= std <= STEADY_RATIO * floor
        jump[1:] |= np.abs(np.diff(mean)) > STEADY_RATIO * floor
    windows, start = [], None
    for b in range(n_blocks + 1):
        if start is not None and (b == n_blocks or not steady[b] or jump[b]):
            windows.append(Window(start * block, b * block))
            start = None
        if b < n_blocks and steady[b] and start is None:
            start = b
    return windows


def parse_window_times(items: Sequence[str]) -> List[tuple]:
    """``["0.5:1.0", ...]`` -> ``[(0.5, 1.0), ...]`` (seconds of the log's time)."""
    times = []
    for item in items:
        first, sep, last = item.partition(":")
        try:
            times.append((float(first), float(last)))
        except ValueError:
            raise ParameterError(f"steady window {item!r} must be START:STOP in seconds") from None
    return times


def parse_windows(items: Sequence[str], time: np.ndarray) -> List[Window]:
    """``["0.5:1.0", ...]`` (seconds of the log's time) -> sample windows."""
    t0, Ts, n = float(time[0]), float(time[1] - time[0]), time.size
    windows = []
    for item, (t_a, t_b) in zip(items, parse_window_times(items)):
        start = max(0, math.ceil((t_a - t0) / Ts - 1e-9))
        stop = min(n, math.floor((t_b - t0) / Ts + 1e-9) + 1)
        if stop - start < 2:
            raise ParameterError(
                f"steady window {item!r} must be START:STOP with at least 2 samples of the log, which spans "
                f"{t0!r} to {float(time[-1])!r} s"
            )
        windows.append(Window(start, stop))
    return sorted(windows)


def white_noise_std(x: np.ndarray, order: int = 1) -> float:
    """Standard deviation of white noise on ``x`` from its ``order``-th differences (slow motion cancels).

    The ``m``-th difference of white noise of variance ``s^2`` has the variance ``C(2m, m) s^2``.
    """
    d = np.diff(x, n=order)
    return float(np.std(d) / math.sqrt(math.comb(2 * order, order)))


def differentiated_noise_tf(p: ObserverParams) -> DiscreteTF:
    """Noise on ``q`` to ``tau_hat`` when ``qd`` is its backward difference: ``N_q + N_qd (z - 1)/(Ts z)``."""
    n_q, n_qd = noise_tf(p, "q"), noise_tf(p, "qd")
    num = np.polyadd(np.polymul(np.polymul(n_q.num, n_qd.den), [p.Ts, 0.0]),
                     np.polymul(np.polymul(n_qd.num, n_q.den), [1.0, -1.0]))
    return DiscreteTF(num, np.polymul(np.polymul(n_q.den, n_qd.den), [p.Ts, 0.0]), p.Ts)


def predicted_noise_std(p: ObserverParams, sensor_std: float, qd_from_q: bool) -> float:
    """``tau_hat``'s standard deviation for white sensor noise (on ``qd``, or on ``q`` if ``qd_from_q``)."""
    tf = differentiated_noise_tf(p) if qd_from_q else noise_tf(p, "qd")
    return rms_gain(tf) * sensor_std


def _pooled(values: Sequence[float], weights: Sequence[int]) -> float:
    return float(math.sqrt(np.average(np.square(values), weights=weights)))


class Step(NamedTuple):
    onset: int  # sample
    change: List[float]  # per estimate
    lag50: List[Optional[float]]  # s from the onset
    lag90: List[Optional[float]]


def find_steps(estimates: Sequence[np.ndarray], windows: Sequence[Window], Ts: float) -> List[Step]:
    """Steps between consecutive steady windows and each estimate's lag to 50 % and 90 % of them."""
    steps = []
    for a, b in zip(windows, windows[1:]):
        stats = [(e[a.start:a.stop].mean(), e[a.start:a.stop].std(), e[b.start:b.stop].mean(),
                  e[b.start:b.stop].std()) for e in estimates]
        changes = [m_b - m_a for m_a, _, m_b, _ in stats]
        if not all(abs(c) > STEP_NOISE_RATIO * max(s_a, s_b) for c, (_, s_a, _, s_b) in zip(changes, stats)):
            continue
        onsets = []
        for e, c, (m_a, s_a, _, _) in zip(estimates, changes, stats):
            left = np.flatnonzero(np.abs(e[a.stop:b.stop] - m_a) > max(ONSET_NOISE_RATIO * s_a, ONSET_FRACTION * abs(c)))
            onsets.append(a.stop + int(left[0]) if left.size else b.stop)
        onset = min(onsets)
        lags = {0.5: [], 0.9: []}
        for e, c, (m_a, *_) in zip(estimates, changes, stats):
            progress = (e[onset:b.stop] - m_a) / c
            for fraction, out in lags.items():
                reached = np.flatnonzero(progress >= fraction)
                out.append(float(reached[0] * Ts) if reached.size else None)
        steps.append(Step(onset, changes, lags[0.5], lags[0.9]))
    return steps


def _figure(time, estimates, labels, path: Path, title: str, span=None) -> None:
    fig = Figure(figsize=(9, 3.6))
    ax = fig.add_subplot()
    i0, i1 = span or (0, time.size)
    for e, label in zip(estimates, labels):
        t, y = time[i0:i1], e[i0:i1]
        stride = max(1, t.size // PLOT_POINTS)
        if stride > 1:  # min/max envelope of each bucket: no peak hidden by the decimation
            m = t.size // stride * stride
            buckets = y[:m].reshape(-1, stride)
            line = ax.plot(t[:m:stride], buckets.mean(axis=1), linewidth=0.8, label=label)[0]
            ax.fill_between(t[:m:stride], buckets.min(axis=1), buckets.max(axis=1), alpha=0.25,
                            color=line.get_color(), linewidth=0)
        else:
            ax.plot(t, y, linewidth=0.9, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tau_hat [N.m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _fmt(value: Optional[float], scale: float = 1.0) -> str:
    return "-" if value is None else f"{value * scale:.3g}"


def write_report(
    dest: Path,
    arrays: Sequence[np.ndarray],
    labels: Sequence[str],
    params: Sequence[ObserverParams],
    qd_from_q: bool = False,
    windows: Optional[Sequence[Window]] = None,
    log_name: str = "the log",
) -> Path:
    """Write ``report.md``, ``report.json``, ``estimates.png`` and ``zoom.png`` to ``dest``; return ``report.md``.

    ``arrays`` is :meth:`Collector.arrays`; ``labels`` and ``params`` name and describe each estimate.
    """
    time, q, qd, *estimates = arrays
    Ts = params[0].Ts
    found = windows is None
    windows = steady_windows(estimates) if found else list(windows)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    sizes = [w.stop - w.start for w in windows]
    sensor = "q" if qd_from_q else "qd"
    if windows:
        signal = q if qd_from_q else qd
        sensor_std = _pooled([white_noise_std(signal[w.start:w.stop], 3 if qd_from_q else 2) for w in windows], sizes)
    else:
        sensor_std = None
    steps = find_steps(estimates, windows, Ts)
    observers = []
    for label, p, e in zip(labels, params, estimates):
        rows = [dict(start=float(time[w.start]), stop=float(time[w.stop - 1]), mean=float(e[w.start:w.stop].mean()),
                     std=float(e[w.start:w.stop].std())) for w in windows]
        observers.append(dict(
            label=label, order=p.order,
            windows=rows,
            std=_pooled([r["std"] for r in rows], sizes) if rows else None,
            predicted_std=None if sensor_std is None else predicted_noise_std(p, sensor_std, qd_from_q),
            noise_gain=rms_gain(differentiated_noise_tf(p) if qd_from_q else noise_tf(p, "qd")),
        ))
    step_rows = [dict(time=float(time[s.onset]), change=s.change, lag50=s.lag50, lag90=s.lag90) for s in steps]
    summary = dict(log=log_name, Ts=Ts, rows=int(time.size), windows_found=found, sensor=sensor,
                   sensor_noise_std=sensor_std, observers=observers, steps=step_rows)
    (dest / "report.json").write_text(json.dumps(summary, indent=2) + "\n")

    _figure(time, estimates, labels, dest / "estimates.png", f"estimates over {log_name}")
    if steps:
        largest = max(steps, key=lambda s: abs(s.change[0]))
        slowest = max([lag for lag in largest.lag90 if lag is not None], default=20 * Ts)
        span = (max(0, largest.onset - int(2 * slowest / Ts) - 10), min(time.size, largest.onset + int(4 * slowest / Ts) + 10))
        zoom_title = f"largest step, at t = {float(time[largest.onset]):.6g} s"
    else:
        centre = int(np.argmax(np.abs(np.diff(estimates[0])))) if time.size > 1 else 0
        span = (max(0, centre - 5 * BLOCK_SAMPLES), min(time.size, centre + 5 * BLOCK_SAMPLES))
        zoom_title = f"largest sample-to-sample change, at t = {float(time[centre]):.6g} s (no step found)"
    _figure(time, estimates, labels, dest / "zoom.png", zoom_title, span)

    lines = [f"# Disturbance estimates over {log_name}", "",
             f"{time.size} rows, Ts = {Ts!r} s. Figures: [estimates.png](estimates.png), [zoom.png](zoom.png).", ""]
    how = "found automatically: runs of quiet blocks of the estimates" if found else "given"
    if windows:
        lines += [f"Steady windows ({how}): " + ", ".join(f"{float(time[w.start]):.6g}-{float(time[w.stop - 1]):.6g} s"
                                                        for w in windows) + ".",
                  f"White noise on {sensor} measured there: standard deviation {sensor_std:.3g} "
                  f"({'rad' if qd_from_q else 'rad/s'}; {'q' if qd_from_q else 'qd'} from its "
                  f"{'third' if qd_from_q else 'second'} differences).", ""]
    else:
        lines += [f"No steady window ({how}): no means, noise or lags.", ""]
    lines += ["| observer | std over steady windows [N.m] | predicted std [N.m] | noise gain (H2) | "
              "lag 50 % at the largest step [ms] | lag 90 % [ms] |", "|---|---|---|---|---|---|"]
    for j, o in enumerate(observers):
        big = max(steps, key=lambda s: abs(s.change[0])) if steps else None
        lines.append(f"| {o['label']} | {_fmt(o['std'])} | {_fmt(o['predicted_std'])} | {o['noise_gain']:.4g} | "
                     f"{_fmt(big and big.lag50[j], 1e3)} | {_fmt(big and big.lag90[j], 1e3)} |")
    lines.append("")
    for j, o in enumerate(observers):
        lines += [f"## {o['label']}", "", "| window [s] | mean [N.m] | std [N.m] | predicted std [N.m] |",
                  "|---|---|---|---|"]
        lines += [f"| {r['start']:.6g}-{r['stop']:.6g} | {r['mean']:.4g} | {r['std']:.3g} | {_fmt(o['predicted_std'])} |"
                  for r in o["windows"]]
        if steps:
            lines += ["", "| step onset [s] | change [N.m] | lag 50 % [ms] | lag 90 % [ms] |", "|---|---|---|---|"]
            lines += [f"| {float(time[s.onset]):.6g} | {s.change[j]:.4g} | {_fmt(s.lag50[j], 1e3)} | "
                      f"{_fmt(s.lag90[j], 1e3)} |" for s in steps]
        lines.append("")
    lines += ["Predicted std: the analysis's noise gain (H2 norm of the noise-to-estimate transfer function, "
              "hpdob_fmu.analysis.transfer) times the measured white sensor noise. Lags run from the step's "
              "onset, the first sample where any estimate leaves the previous window's mean.", ""]
    report = dest / "report.md"
    report.write_text("\n".join(lines))
    return report
