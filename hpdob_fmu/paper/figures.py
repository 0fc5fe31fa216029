"""Figures equivalent to the paper's Figs. 1-4, plus the comparisons of the estimation errors.

Each function takes the aligned runs (:class:`~hpdob_fmu.analysis.alignment.Aligned`, keyed by configuration) and
writes one PNG with matplotlib's Agg backend.  Time axes are ``t_k``; the estimation error is the
paper's (against the sampled ``tau_dn(k Ts)``) unless a panel says "interval average".
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..analysis.alignment import Aligned
from ..plotting import pyplot
from .scenario import LOAD_STEP_EXCLUSION, PLANT, REFERENCE

COLORS = {
    "pd": "tab:gray", "pd_x10": "tab:brown",
    "dob_g0.15": "tab:blue", "dob_g0.25": "tab:orange", "dob_g0.35": "tab:green",
    "hpdob1_g0.15": "tab:red", "hpdob2_g0.15": "tab:purple",
}
LABELS = {
    "pd": "PD", "pd_x10": "PD, 10x gains",
    "dob_g0.15": "DOb g = 0.15", "dob_g0.25": "DOb g = 0.25", "dob_g0.35": "DOb g = 0.35",
    "hpdob1_g0.15": "HPDOb1 g = 0.15", "hpdob2_g0.15": "HPDOb2 g = 0.15",
}
DOBS = ("dob_g0.15", "dob_g0.25", "dob_g0.35")
OBSERVERS = DOBS + ("hpdob1_g0.15", "hpdob2_g0.15")
LINE = dict(linewidth=0.8)


def _finish(fig, axes, path: Path, title: str) -> Path:
    for ax in np.ravel(axes):
        ax.grid(True, alpha=0.3)
        if ax.get_legend() is None and ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=7, ncol=2)  # where it covers the fewest points
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return Path(path)


def _panel_letter(ax, letter: str, text: str) -> None:
    ax.set_title(f"{letter}) {text}", fontsize=9, loc="left")


def _step_zoom(runs: Mapping[str, Aligned], keys: Sequence[str], ax, duration: float = 0.003,
               average: bool = False) -> bool:
    """Estimation error per sample in the first ``duration`` s after the load step; False if absent."""
    step_time = float(PLANT["step_time"])
    shown = False
    for key in keys:
        al = runs[key]
        w = (al.t >= step_time - 2e-4) & (al.t < step_time + duration)
        if np.count_nonzero(w) < 3:
            continue
        e = al.estimation_error_average if average else al.estimation_error
        ax.plot(1e3 * (al.t[w] - step_time), e[w], ".-", color=COLORS[key], label=LABELS[key], markersize=3, **LINE)
        shown = True
    ax.set_xlabel(f"t - {step_time:g} s [ms]")
    ax.set_ylabel("error [N.m]")
    return shown


def _tracking(runs: Mapping[str, Aligned], keys: Sequence[str], ax, grey: Sequence[str] = ()) -> None:
    for key in grey:
        ax.plot(runs[key].t, 1e3 * runs[key].tracking_error, color="0.7", label=LABELS[key], **LINE)
    for key in keys:
        ax.plot(runs[key].t, 1e3 * runs[key].tracking_error, color=COLORS[key], label=LABELS[key], **LINE)
    ax.set_ylabel("q_ref - q [mrad]")


def _estimate(runs: Mapping[str, Aligned], keys: Sequence[str], ax) -> None:
    first = runs[keys[0]]
    ax.plot(first.t, first.tau_dn, color="k", label="tau_dn (sampled)", linewidth=1.6)
    for key in keys:
        ax.plot(runs[key].t, runs[key].tau_hat, color=COLORS[key], label=f"tau_hat, {LABELS[key]}", **LINE)
    ax.set_ylabel("torque [N.m]")


def _error(runs: Mapping[str, Aligned], keys: Sequence[str], ax, grey: Sequence[str] = (),
           average: bool = False) -> None:
    for key in list(grey) + list(keys):
        al = runs[key]
        e = al.estimation_error_average if average else al.estimation_error
        color = "0.7" if key in grey else COLORS[key]
        ax.plot(al.t, e, color=color, label=LABELS[key], **LINE)
    ax.set_ylabel("tau_dn - tau_hat [N.m]")
    _clip_to_smooth_part(ax, [runs[k] for k in list(grey) + list(keys)], average)


def _clip_to_smooth_part(ax, runs: Sequence[Aligned], average: bool) -> None:
    """y-limits from the samples outside the load-step transient (that one is in its own panel)."""
    step_time = float(PLANT["step_time"])
    peaks = []
    for al in runs:
        e = al.estimation_error_average if average else al.estimation_error
        keep = ~((al.t >= step_time) & (al.t < step_time + LOAD_STEP_EXCLUSION))
        if np.any(keep):
            peaks.append(np.max(np.abs(e[keep])))
    if peaks and max(peaks) > 0:
        ax.set_ylim(-1.1 * max(peaks), 1.1 * max(peaks))


def figure1(runs: Mapping[str, Aligned], path: Path) -> Path:
    """Fig. 1: PD control alone and with 10x gains: tracking and the external disturbance."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    pd = runs["pd"]
    axes[0].plot(pd.t, pd.q_ref, color="k", label="q_ref", linewidth=1.6)
    for key in ("pd", "pd_x10"):
        axes[0].plot(runs[key].t, runs[key].q, color=COLORS[key], label=f"q, {LABELS[key]}", **LINE)
    axes[0].set_ylabel("position [rad]")
    _panel_letter(axes[0], "a", "regulation (t < %g s) and trajectory tracking" % REFERENCE["t_track"])
    _tracking(runs, ("pd", "pd_x10"), axes[1])
    _panel_letter(axes[1], "a'", "tracking error")
    for key, style in (("pd", "-"), ("pd_x10", "--")):
        axes[2].plot(runs[key].t, runs[key].tau_d, style, color=COLORS[key], label=f"tau_d, {LABELS[key]}", **LINE)
    axes[2].set_ylabel("tau_d [N.m]")
    axes[2].set_xlabel("t [s]")
    _panel_letter(axes[2], "b", "external disturbance on the servo (Coulomb + gravity + periodic + step)")
    return _finish(fig, axes, path, "Fig. 1: conventional PD position control (Kp = 100, Kd = 10, and x10)")


def figure2(runs: Mapping[str, Aligned], path: Path) -> Path:
    """Fig. 2: the conventional DOb at g = 0.15 / 0.25 / 0.35, plus a zoom on the load step."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 11))
    _tracking(runs, DOBS, axes[0])
    _panel_letter(axes[0], "a", "regulation and trajectory tracking: error")
    _estimate(runs, DOBS, axes[1])
    _panel_letter(axes[1], "b", "nominal disturbance variable and its estimation")
    _error(runs, DOBS, axes[2])
    _panel_letter(axes[2], "c", "disturbance estimation error (y-range without the load step)")
    for ax in axes[1:3]:
        ax.sharex(axes[0])
    axes[2].set_xlabel("t [s]")
    if _step_zoom(runs, DOBS, axes[3]):
        _panel_letter(axes[3], "d", "estimation error per sample after the load step: g = 0.35 alternates")
    else:
        axes[3].set_visible(False)
    return _finish(fig, axes, path, "Fig. 2: PD + conventional DOb (Kp = 100, Kd = 10)")


def figure3(runs: Mapping[str, Aligned], path: Path) -> Path:
    """Fig. 3: first-order HPDOb, g_p = g_o = 0.15 (DOb at 0.15 in grey)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    _tracking(runs, ("hpdob1_g0.15",), axes[0], grey=("dob_g0.15",))
    _panel_letter(axes[0], "a", "regulation and trajectory tracking: error")
    _estimate(runs, ("hpdob1_g0.15",), axes[1])
    _panel_letter(axes[1], "b", "nominal disturbance variable and its estimation")
    _error(runs, ("hpdob1_g0.15",), axes[2], grey=("dob_g0.15",))
    _panel_letter(axes[2], "c", "disturbance estimation error (y-range without the load step)")
    axes[2].set_xlabel("t [s]")
    return _finish(fig, axes, path, "Fig. 3: PD + first-order HPDOb, g_p = g_o = 0.15")


def figure4(runs: Mapping[str, Aligned], path: Path) -> Path:
    """Fig. 4: second-order HPDOb, g_p = g_o = 0.15 (DOb at 0.15 in grey)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    _tracking(runs, ("hpdob2_g0.15",), axes[0], grey=("dob_g0.15",))
    _panel_letter(axes[0], "a", "regulation and trajectory tracking: error")
    _error(runs, ("hpdob2_g0.15",), axes[1], grey=("dob_g0.15",))
    _panel_letter(axes[1], "b", "disturbance estimation error (y-range without the load step)")
    axes[1].set_xlabel("t [s]")
    return _finish(fig, axes, path, "Fig. 4: PD + second-order HPDOb (corrected eq. 19), g_p = g_o = 0.15")


def reversal_time(al: Aligned, after: float) -> Optional[float]:
    """First velocity zero crossing after ``after`` (a Coulomb reversal), or None."""
    idx = np.flatnonzero((al.t[1:] > after) & (np.sign(al.qd[1:]) != np.sign(al.qd[:-1])))
    return float(al.t[idx[0] + 1]) if idx.size else None


def _bars(ax, groups: Sequence[str], series: List[Tuple[str, Sequence[float]]]) -> None:
    width = 0.8 / len(series)
    x = np.arange(len(groups))
    for i, (label, values) in enumerate(series):
        ax.bar(x + (i - (len(series) - 1) / 2) * width, [np.nan if v is None else v for v in values], width,
               label=label)
    ax.set_xticks(x, [LABELS[g] for g in groups], fontsize=7)
    ax.set_yscale("log")
    ax.set_xlabel("configuration (observer and gain)")
    ax.legend(loc="upper left", fontsize=7, ncol=2, framealpha=0.9)
    ax.margins(y=0.25)
    ax.set_ylabel("RMS error [N.m]")


def comparison(runs: Mapping[str, Aligned], metrics: Mapping[str, Dict], path: Path) -> Path:
    """All observers: errors against the interval average, a Coulomb reversal, the load step, RMS bars."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 12))
    _error(runs, OBSERVERS, axes[0], average=True)
    axes[0].set_xlabel("t [s]")
    _panel_letter(axes[0], "a", "estimation error against the interval average (y-range without the load step)")
    t_rev = reversal_time(runs["dob_g0.15"], float(REFERENCE["t_track"]) + 0.05)
    if t_rev is not None:
        for key in OBSERVERS:
            al = runs[key]
            w = (al.t >= t_rev - 0.01) & (al.t < t_rev + 0.01)
            axes[1].plot(1e3 * (al.t[w] - t_rev), al.estimation_error_average[w], color=COLORS[key],
                         label=LABELS[key], **LINE)
        axes[1].set_xlabel(f"t - {t_rev:.4f} s [ms]")
        axes[1].set_ylabel("error [N.m]")
        _panel_letter(axes[1], "b", "around a velocity reversal (Coulomb friction switches), interval average")
    else:
        axes[1].set_visible(False)
    if _step_zoom(runs, OBSERVERS, axes[2], duration=0.006, average=True):
        _panel_letter(axes[2], "c", "after the load step, per sample, interval average")
    else:
        axes[2].set_visible(False)
    _bars(axes[3], OBSERVERS, [
        ("against sampled tau_dn(k Ts)", [metrics[k]["rms_estimation_error"] for k in OBSERVERS]),
        ("against interval average", [metrics[k]["interval_average"]["rms_estimation_error"] for k in OBSERVERS]),
    ])
    _panel_letter(axes[3], "d", "RMS estimation error, sensor off (window: whole run without the load step)")
    return _finish(fig, axes, path, "Estimation errors of all observers")


def sensor_comparison(runs_on: Mapping[str, Aligned], metrics: Mapping[str, Dict], path: Path) -> Path:
    """RMS errors with the sensor model off and on, and the noisy error traces."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    keys = [k for k in OBSERVERS if metrics[k].get("sensor_on")]
    _bars(axes[0], keys, [
        ("sensor off, sampled", [metrics[k]["rms_estimation_error"] for k in keys]),
        ("sensor off, interval average", [metrics[k]["interval_average"]["rms_estimation_error"] for k in keys]),
        ("sensor on, sampled", [metrics[k]["sensor_on"]["rms_estimation_error"] for k in keys]),
        ("sensor on, interval average",
         [metrics[k]["sensor_on"]["interval_average"]["rms_estimation_error"] for k in keys]),
    ])
    _panel_letter(axes[0], "a", "RMS estimation error (window: whole run without the load step)")
    start = max(0.0, float(PLANT["step_time"]) - 0.06)
    for key in ("hpdob2_g0.15", "dob_g0.35", "hpdob1_g0.15", "dob_g0.15"):
        if key in runs_on:
            al = runs_on[key]
            w = (al.t >= start) & (al.t < start + 0.05)
            axes[1].plot(al.t[w], al.estimation_error_average[w], color=COLORS[key], label=LABELS[key], **LINE)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("error [N.m]")
    _panel_letter(axes[1], "b", "sensor on: estimation error against the interval average, 50 ms of regulation")
    return _finish(fig, axes, path, "Sensor model on (20-bit encoder, velocity noise): the noise gains show")


def write_figures(dest: Path, runs: Mapping[str, Aligned], runs_on: Mapping[str, Aligned],
                  metrics: Mapping[str, Dict]) -> List[Path]:
    """Write every figure into ``dest``; returns the paths."""
    dest = Path(dest)
    paths = [
        figure1(runs, dest / "fig1_pd.png"),
        figure2(runs, dest / "fig2_dob.png"),
        figure3(runs, dest / "fig3_hpdob1.png"),
        figure4(runs, dest / "fig4_hpdob2.png"),
        comparison(runs, metrics, dest / "fig5_estimation_errors.png"),
    ]
    if runs_on:
        paths.append(sensor_comparison(runs_on, metrics, dest / "fig6_sensor.png"))
    return paths
