"""Accuracy against noise of observers run over a log: noise measured and predicted, steady windows, lag at steps.

The choice between the DOb and an HPDOb (paper section IV) is a trade of tracking against noise:
the HPDOb follows a changing disturbance with less lag, and its estimate is noisier.  For the
estimates of one pass over a log (:func:`hpdob_fmu.estimation.logs.estimate_log` with a :class:`Collector`)
:func:`write_report` writes ``report.md`` (and ``report.json``) with, per observer:

* the white noise on the sensor (``qd``, or ``q`` with ``qd`` differentiated from it), measured
  from its second (third) differences over the log or the given windows, and the standard
  deviation of ``tau_hat`` the analysis predicts from it: ``rms_gain(N) * s`` with ``N`` the
  noise-to-estimate transfer function (:mod:`hpdob_fmu.analysis.transfer`, H2 norm; with ``qd``
  from ``q``: ``noise_tf(p, "q") + noise_tf(p, "qd") (z - 1) / (Ts z)``);
* the noise standard deviation measured on ``tau_hat`` itself, from its second differences
  (:func:`.log_statistics.estimate_noise_std`): valid for constant, stepped, periodic and ramping
  disturbances alike; "not applicable" where the differences follow the disturbance rather than
  noise (a noise-free log);
* over each *steady window* (given, or found by :func:`.log_statistics.steady_windows`) the mean
  and standard deviation of ``tau_hat``: "no steady window" where the disturbance never stays
  constant (periodic, ramp);
* at each *step* (:func:`.log_statistics.find_steps`) the time from its onset to 50 % and 90 % of
  the change, beside the lags of the analysis's step response (``estimate_tf``);

and the figures ``estimates.png`` (the whole log) and ``zoom.png`` (around the largest step).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

from ..analysis.transfer import DiscreteTF, estimate_tf, noise_tf, rms_gain
from ..core.errors import ParameterError
from ..core.formatting import seconds, value
from ..core.observers import ObserverParams
from .log_statistics import (BLOCK_SAMPLES, Window, estimate_noise_std, find_steps, response_lags,
                             looks_white, settling_samples, steady_windows, white_noise_std)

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
                f"{seconds(t0)} to {seconds(time[-1])}"
            )
        windows.append(Window(start, stop))
    return sorted(windows)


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


def _figure(time, estimates, labels, path: Path, title: str, span=None, onsets: Sequence[float] = ()) -> None:
    """The estimates over ``span`` (all: min/max-enveloped), noisiest first so the smoother stay visible."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.6))
    ax = fig.add_subplot()
    i0, i1 = span or (0, time.size)
    shaded = False
    colours = {label: f"C{j}" for j, label in enumerate(labels)}  # the legend keeps the observers' order
    order = sorted(range(len(estimates)), key=lambda j: -float(np.std(np.diff(estimates[j][i0:i1]))))
    for e, label in [(estimates[j], labels[j]) for j in order]:
        t, y = time[i0:i1], e[i0:i1]
        stride = max(1, t.size // PLOT_POINTS)
        if stride > 1:  # min/max envelope of each bucket: no peak hidden by the decimation
            m = t.size // stride * stride
            buckets = y[:m].reshape(-1, stride)
            line = ax.plot(t[:m:stride], buckets.mean(axis=1), linewidth=0.8, label=label, color=colours[label])[0]
            ax.fill_between(t[:m:stride], buckets.min(axis=1), buckets.max(axis=1), alpha=0.25,
                            color=line.get_color(), linewidth=0,
                            label=None if shaded else "shaded: smallest to largest sample behind each point")
            shaded = True
        else:
            ax.plot(t, y, linewidth=0.9, label=label, color=colours[label])
    shown = [t for t in onsets if time[i0] <= t <= time[i1 - 1]]
    for k, t in enumerate(shown):
        ax.axvline(t, color="k", linestyle=":", linewidth=0.9, label=None if k else "step onset found")
    handles, names = ax.get_legend_handles_labels()
    ranked = sorted(zip(handles, names), key=lambda hn: labels.index(hn[1]) if hn[1] in labels else len(labels))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("estimate tau_hat [N.m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend([h for h, _ in ranked], [n for _, n in ranked], loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _fmt(x: Optional[float], scale: float = 1.0) -> str:
    return "-" if x is None else f"{x * scale:.3g}"


NOT_APPLICABLE_RATIO = 3.0
"""The noise measured on an estimate is "not applicable" when it is this many times off the prediction
from the sensor's noise (or there is none): its differences then follow the disturbance, not noise."""


def _noise_tf(p: ObserverParams, qd_from_q: bool) -> DiscreteTF:
    return differentiated_noise_tf(p) if qd_from_q else noise_tf(p, "qd")


def analyse(arrays: Sequence[np.ndarray], params: Sequence[ObserverParams], qd_from_q: bool = False,
            windows: Optional[Sequence[Window]] = None) -> dict:
    """The report's numbers (module docstring) as a dict; ``windows`` None: found automatically.

    Keys: ``sensor``, ``sensor_noise_std``, ``windows_found``, ``windows`` (sample windows),
    ``observers`` (per estimate: ``noise_std`` measured, ``noise_applicable``, ``predicted_std``,
    ``noise_gain``, ``windows``, ``std``, ``lag50_analysis``/``lag90_analysis`` in s), ``steps``.
    """
    time, q, qd, *estimates = arrays
    Ts = params[0].Ts
    found = windows is None
    tfs = [_noise_tf(p, qd_from_q) for p in params]
    signal, order = (q, 3) if qd_from_q else (qd, 2)
    if windows:  # given: the sensor's noise where the user says the motion is steady
        sizes = [w.stop - w.start for w in windows]
        sensor_std = _pooled([white_noise_std(signal[w.start:w.stop], order) for w in windows], sizes)
        white = all(looks_white(signal[w.start:w.stop], order) for w in windows)
    else:
        sensor_std, white = white_noise_std(signal, order), looks_white(signal, order)
    if not white:  # the differences are the motion's: no noise to measure or to predict from
        sensor_std = None
    noise = [estimate_noise_std(e, tf) for e, tf in zip(estimates, tfs)]
    predicted = [None if sensor_std is None else rms_gain(tf) * sensor_std for tf in tfs]
    applicable = [pr is not None and pr / NOT_APPLICABLE_RATIO <= m <= NOT_APPLICABLE_RATIO * pr
                  for m, pr in zip(noise, predicted)]
    if found:
        windows = steady_windows(estimates, [m if ok else 0.0 for m, ok in zip(noise, applicable)])
    windows = list(windows)
    sizes = [w.stop - w.start for w in windows]
    settle = max(settling_samples(estimate_tf(p), max(10, time.size // 4)) for p in params)
    observers = []
    for p, e, tf, m, ok, pr in zip(params, estimates, tfs, noise, applicable, predicted):
        rows = [dict(start=float(time[w.start]), stop=float(time[w.stop - 1]), mean=float(e[w.start:w.stop].mean()),
                     std=float(e[w.start:w.stop].std())) for w in windows]
        lag50, lag90 = response_lags(estimate_tf(p))
        observers.append(dict(
            order=p.order, noise_std=m, noise_applicable=ok, predicted_std=pr, noise_gain=rms_gain(tf), windows=rows,
            std=_pooled([r["std"] for r in rows], sizes) if rows else None,
            lag50_analysis=None if lag50 is None else lag50 * Ts, lag90_analysis=None if lag90 is None else lag90 * Ts,
        ))
    return dict(sensor="q" if qd_from_q else "qd", sensor_noise_std=sensor_std, windows_found=found,
                windows=windows, observers=observers, steps=find_steps(estimates, settle, Ts))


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
    numbers = analyse(arrays, params, qd_from_q, windows)
    windows, steps, observers = numbers["windows"], numbers["steps"], numbers["observers"]
    found, sensor, sensor_std = numbers["windows_found"], numbers["sensor"], numbers["sensor_noise_std"]
    for label, o in zip(labels, observers):
        o["label"] = label
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    step_rows = [dict(time=float(time[s.onset]), change=s.change, lag50=s.lag50, lag90=s.lag90) for s in steps]
    summary = dict(log=log_name, Ts=Ts, rows=int(time.size), windows_found=found, sensor=sensor,
                   sensor_noise_std=sensor_std, observers=[{"label": o["label"], **{k: v for k, v in o.items() if k != "label"}}
                                                           for o in observers], steps=step_rows)
    (dest / "report.json").write_text(json.dumps(summary, indent=2) + "\n")

    onsets = [float(time[s.onset]) for s in steps]
    _figure(time, estimates, labels, dest / "estimates.png", f"Disturbance estimates over {log_name}", onsets=onsets)
    largest = max(steps, key=lambda s: abs(s.change[0])) if steps else None
    if largest is not None:
        slowest = max([lag for lag in largest.lag90 if lag is not None], default=20 * Ts)
        span = (max(0, largest.onset - int(2 * slowest / Ts) - 10), min(time.size, largest.onset + int(4 * slowest / Ts) + 10))
        zoom_title = f"Largest step, onset at t = {seconds(time[largest.onset])}"
    else:
        centre = int(np.argmax(np.abs(np.diff(estimates[0])))) if time.size > 1 else 0
        span = (max(0, centre - 5 * BLOCK_SAMPLES), min(time.size, centre + 5 * BLOCK_SAMPLES))
        zoom_title = f"Largest sample-to-sample change, at t = {seconds(time[centre])} (no step found)"
    _figure(time, estimates, labels, dest / "zoom.png", zoom_title, span, onsets)

    unit = "rad" if qd_from_q else "rad/s"
    lines = [f"# Disturbance estimates over {log_name}", "",
             f"{time.size} rows, Ts = {seconds(Ts)}. Figures: [estimates.png](estimates.png), [zoom.png](zoom.png).", "",
             (f"White noise on {sensor} measured from its {'third' if qd_from_q else 'second'} differences "
              f"({'over the given windows' if not found and windows else 'over the whole log'}): standard deviation "
              f"{_fmt(sensor_std)} {unit}." if sensor_std is not None else
              f"White noise on {sensor}: not measurable (its {'third' if qd_from_q else 'second'} differences follow "
              "the motion, not white noise: a noise-free log?), so no predicted std."), ""]
    how = "found automatically: runs of blocks constant to the estimates' noise" if found else "given"
    if windows:
        lines += [f"Steady windows ({how}): " + ", ".join(f"{value(float(time[w.start]))}-{value(float(time[w.stop - 1]))} s"
                                                        for w in windows) + ".", ""]
    else:
        lines += [f"No steady window ({how}): the disturbance does not stay constant long enough anywhere "
                  "(periodic, ramping?), so there are no window means or spreads.", ""]
    lines += ["| observer | std over steady windows [N.m] | noise std measured on the estimate [N.m] | "
              "predicted std [N.m] | noise gain (H2) | lag 50 % at the largest step [ms] (analysis) | "
              "lag 90 % [ms] (analysis) |", "|---|---|---|---|---|---|---|"]
    for j, o in enumerate(observers):
        spread = _fmt(o["std"]) if windows else "no steady window"
        measured = _fmt(o["noise_std"]) if o["noise_applicable"] else "not applicable"
        lag50 = f"{_fmt(largest.lag50[j], 1e3)} ({_fmt(o['lag50_analysis'], 1e3)})" if largest else \
            f"no step ({_fmt(o['lag50_analysis'], 1e3)})"
        lag90 = f"{_fmt(largest.lag90[j], 1e3)} ({_fmt(o['lag90_analysis'], 1e3)})" if largest else \
            f"no step ({_fmt(o['lag90_analysis'], 1e3)})"
        lines.append(f"| {o['label']} | {spread} | {measured} | {_fmt(o['predicted_std'])} | {o['noise_gain']:.4g} | "
                     f"{lag50} | {lag90} |")
    lines.append("")
    for j, o in enumerate(observers):
        lines += [f"## {o['label']}", ""]
        if o["windows"]:
            lines += ["| window [s] | mean [N.m] | std [N.m] | predicted std [N.m] |", "|---|---|---|---|"]
            lines += [f"| {value(r['start'])}-{value(r['stop'])} | {r['mean']:.4g} | {r['std']:.3g} | "
                      f"{_fmt(o['predicted_std'])} |" for r in o["windows"]]
        else:
            lines.append("No steady window.")
        if steps:
            lines += ["", "| step onset [s] | change [N.m] | lag 50 % [ms] | lag 90 % [ms] |", "|---|---|---|---|"]
            lines += [f"| {value(float(time[s.onset]))} | {s.change[j]:.4g} | {_fmt(s.lag50[j], 1e3)} | "
                      f"{_fmt(s.lag90[j], 1e3)} |" for s in steps]
        lines.append("")
    lines += ["Predicted std: the analysis's noise gain (H2 norm of the noise-to-estimate transfer function, "
              "hpdob_fmu.analysis.transfer) times the measured white sensor noise. Noise measured on the estimate: "
              "from its second differences through the same transfer function's shape (valid under a constant, "
              "stepped, periodic or ramping disturbance; \"not applicable\" when there is no prediction or it is "
              f"more than {NOT_APPLICABLE_RATIO:g} times off: the differences then follow the disturbance, not noise). Lags run "
              "from the step's onset, the first sample where an estimate leaves the straight line before it; "
              "in brackets the analysis's, from the step response of the estimate's transfer function.", ""]
    report = dest / "report.md"
    report.write_text("\n".join(lines))
    return report
