"""The analysis report behind ``hpdob-fmu analyze``: numbers (JSON, CSV) and figures (PNG).

:func:`compute_report` gathers, for the paper's configurations (section IV), the error and noise
gains of the observers (:mod:`.transfer`), the spectral radii of the robust loop at a few inertia
ratios, the critical ratios ``Jn/J`` and the stability boundary ``g_crit(Jn/J)``
(:mod:`.stability`); :func:`write_report` writes them with the figures of :mod:`.plots`.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from ..core.errors import ParameterError
from ..core.observers import make_observer_params
from ..core.parameters import DEFAULTS, check
from .closed_loop import SCHEDULES, LoopSpec, closed_loop_matrix, fast_mode_radius, paper_configurations, spectral_radii
from .plots import magnitude_figure, noise_figure, stability_map_figure
from .stability import G_MAX, G_MIN, critical_ratio, radius_maps, stability_boundary
from .transfer import (
    NOISE_CHANNELS,
    error_tf,
    frequency_grid,
    frequency_response,
    noise_tf,
    nyquist_gain,
    peak_gain,
    rms_gain,
)

REPORT_RATIOS = (0.5, 1.0, 2.0, 4.0, 5.0, 6.0, 8.0)
ERROR_FREQUENCIES_HZ = (1.0, 10.0, 100.0, 1000.0)
RATIO_MAX = 100.0
FILES = ("stability_map.png", "error_magnitude.png", "noise_gain.png", "analysis.json", "stability_boundary.csv")


class AnalysisSetup(NamedTuple):
    """Real plant, nominal friction and controller of the analysis (defaults: paper section IV)."""

    J: float = DEFAULTS["J"]
    b: float = DEFAULTS["b"]
    bn: float = DEFAULTS["bn"]
    Ts: float = DEFAULTS["Ts"]
    Kp: float = DEFAULTS["Kp"]
    Kd: float = DEFAULTS["Kd"]


def _quiet(line: str) -> None:
    """The default ``log``: say nothing."""

def _observer_specs(setup: AnalysisSetup) -> tuple[LoopSpec, ...]:
    return tuple(s for s in paper_configurations(setup.Kp, setup.Kd) if s.order is not None)


def _plant_kwargs(setup: AnalysisSetup) -> dict:
    """The setup as keyword arguments, each checked against its bound (:data:`~hpdob_fmu.core.parameters.BOUNDS`)."""
    return {name: check(name, value) for name, value in setup._asdict().items()}


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def _status(x: float) -> str:
    """Sentinels of :mod:`.stability`: ``inf`` = stable on the whole range, ``nan`` = unstable on it."""
    if math.isnan(x):
        return "unstable throughout"
    return "boundary" if math.isfinite(x) else "stable throughout"


def observer_gains(setup: AnalysisSetup) -> dict:
    """Error gains ``|E/T|`` (eq. 9/20) and noise gains of each paper observer, on the nominal plant."""
    out = {"error_gain": {}, "noise_gain_nyquist": {}, "noise_peak_gain": {}, "noise_rms_gain": {}}
    for spec in _observer_specs(setup):
        p = make_observer_params(setup.J, setup.bn, setup.Ts, spec.g, spec.g, order=spec.order)
        e = error_tf(p)
        gains = {f"{f:g} Hz": float(abs(frequency_response(e, [f])[0])) for f in ERROR_FREQUENCIES_HZ}
        gains["nyquist"] = nyquist_gain(e)
        out["error_gain"][spec.name] = gains
        out["noise_gain_nyquist"][spec.name] = {c: nyquist_gain(noise_tf(p, c)) for c in NOISE_CHANNELS}
        out["noise_peak_gain"][spec.name] = {
            c: dict(zip(("gain", "frequency_hz"), peak_gain(noise_tf(p, c)))) for c in NOISE_CHANNELS
        }
        out["noise_rms_gain"][spec.name] = {c: rms_gain(noise_tf(p, c)) for c in NOISE_CHANNELS}
    return out


def loop_margins(setup: AnalysisSetup, ratios=REPORT_RATIOS) -> dict:
    """Spectral radius, fast-mode radius and critical ratio of the seven paper loops, per schedule."""
    radius, fast, critical = {}, {}, {}
    for schedule in SCHEDULES:
        radius[schedule], fast[schedule], critical[schedule] = {}, {}, {}
        for spec in paper_configurations(setup.Kp, setup.Kd):
            ms = [
                closed_loop_matrix(spec.order, setup.J, setup.b, r * setup.J, setup.bn, setup.Ts, spec.g,
                                   spec.Kp, spec.Kd, schedule)
                for r in ratios
            ]
            radius[schedule][spec.name] = {f"{r:g}": float(x) for r, x in zip(ratios, spectral_radii(np.array(ms)))}
            fast[schedule][spec.name] = {f"{r:g}": fast_mode_radius(m) for r, m in zip(ratios, ms)}
            kwargs = _plant_kwargs(setup) | dict(Kp=spec.Kp, Kd=spec.Kd)
            critical[schedule][spec.name] = _finite_or_none(
                critical_ratio(spec.order, spec.g, schedule=schedule, ratio_max=RATIO_MAX, **kwargs)
            )
    return {"spectral_radius": radius, "fast_mode_radius": fast, "critical_ratio": critical}


def ratio_window(critical: dict) -> dict:
    """Per schedule: the ratios at which DOb g=0.35 is unstable but g=0.15 stable, and the HPDObs there."""
    out = {}
    for schedule, by_name in critical.items():
        low, high = by_name["DOb g=0.35"], by_name["DOb g=0.15"]
        entry = {"DOb g=0.35 unstable from": low, "DOb g=0.15 unstable from": high}
        for name in ("HPDOb1 g=0.15", "HPDOb2 g=0.15"):
            crit = by_name[name]
            entry[f"{name} stable below"] = crit
            entry[f"{name} stable at DOb g=0.35 boundary"] = None if low is None else (crit is None or crit > low)
        out[schedule] = entry
    return out


def compute_report(setup: AnalysisSetup = AnalysisSetup(), resolution: int = 80,
                   log: Callable[[str], None] = _quiet) -> dict:
    """All numbers and arrays of the report; ``resolution`` = number of gains in the map (>= 4).

    ``log`` receives one line per stage (the whole takes 10-60 s at the default resolution).
    """
    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 4:
        raise ParameterError(f"resolution = {resolution!r} must be an integer >= 4")
    kwargs = _plant_kwargs(setup)
    gains = np.linspace(G_MIN, G_MAX, resolution)
    ratios = np.geomspace(0.1, 10.0, max(4, (3 * resolution) // 4))
    boundary_ratios = np.geomspace(0.1, 10.0, max(4, resolution // 2))
    orders = (0, 1, 2)
    log(f"stability maps: {gains.size} gains x {ratios.size} ratios Jn/J, {len(orders)} observers x "
        f"{len(SCHEDULES)} schedules")
    maps = {s: {o: radius_maps(o, gains, ratios, schedule=s, **kwargs) for o in orders} for s in SCHEDULES}
    log(f"stability boundaries: critical gains at {boundary_ratios.size} ratios by bisection")
    bounds = {s: {o: stability_boundary(o, boundary_ratios, schedule=s, **kwargs) for o in orders} for s in SCHEDULES}
    log("margins and critical ratios of the paper's five observers")
    numbers = {"parameters": setup._asdict()} | observer_gains(setup) | loop_margins(setup)
    numbers["inertia_ratio_window"] = ratio_window(numbers["critical_ratio"])
    names = {0: "DOb", 1: "HPDOb1", 2: "HPDOb2"}
    numbers["stability_boundary"] = {
        s: {
            names[o]: [
                {"Jn_over_J": float(r), "g_critical": _finite_or_none(g), "status": _status(g)}
                for r, g in zip(boundary_ratios, bounds[s][o])
            ]
            for o in orders
        }
        for s in SCHEDULES
    }
    numbers["ranges"] = {"g": [G_MIN, G_MAX], "critical_ratio_Jn_over_J": [0.1, RATIO_MAX]}
    return {"numbers": numbers, "gains": gains, "ratios": ratios, "maps": maps,
            "boundary_ratios": boundary_ratios, "boundaries": bounds}


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=120)


def write_report(dest: Path, setup: AnalysisSetup = AnalysisSetup(), resolution: int = 80,
                 log: Callable[[str], None] = _quiet) -> list[Path]:
    """Compute the report and write :data:`FILES` into ``dest`` (created if needed); return the paths.

    ``log`` receives one line per stage (:func:`compute_report`'s, then the figures').
    """
    _plant_kwargs(setup)  # a bad value refused before the folder is made or a stage is announced
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    report = compute_report(setup, resolution, log)
    log("figures and files")
    numbers = report["numbers"]
    maps = report["maps"]
    radii = {s: {o: m.radius for o, m in by_order.items()} for s, by_order in maps.items()}
    fast = {s: {o: m.fast_radius for o, m in by_order.items()} for s, by_order in maps.items()}
    _save(stability_map_figure(report["gains"], report["ratios"], radii, fast, report["boundaries"],
                               report["boundary_ratios"]), dest / "stability_map.png")
    freqs = frequency_grid(setup.Ts, 400, 0.1)
    specs = _observer_specs(setup)
    params = {s.name: make_observer_params(setup.J, setup.bn, setup.Ts, s.g, s.g, order=s.order) for s in specs}
    errors = {name: frequency_response(error_tf(p), freqs) for name, p in params.items()}
    _save(magnitude_figure(freqs, errors, "Estimation error on the nominal plant, eq. (9)/(20)",
                           "|E / T| [dB]"), dest / "error_magnitude.png")
    noise = {c: {name: frequency_response(noise_tf(p, c), freqs) for name, p in params.items()} for c in NOISE_CHANNELS}
    _save(noise_figure(freqs, noise), dest / "noise_gain.png")
    (dest / "analysis.json").write_text(json.dumps(numbers, indent=2, allow_nan=False) + "\n")
    with open(dest / "stability_boundary.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["schedule", "observer", "Jn_over_J", "g_critical", "status"])
        for schedule, by_observer in numbers["stability_boundary"].items():
            for observer, points in by_observer.items():
                for point in points:
                    g = point["g_critical"]
                    writer.writerow([schedule, observer, repr(point["Jn_over_J"]), "" if g is None else repr(g),
                                     point["status"]])
    return [dest / name for name in FILES]
