"""``hpdob-fmu paper``: run the paper's simulations, then write metrics, figures and the report.

:func:`make_paper` is the whole pipeline: build the FMUs (unless given), write the systems
``models/*.ssd`` from :mod:`hpdob_fmu.loop.configurations` into the destination, run every
variant (:mod:`.run`), write each run's recorded columns as CSV, compute the metrics
(:mod:`.metrics`) and the stability margins (:mod:`.scenario`), draw the figures (:mod:`.figures`)
and write ``metrics.json``, ``scenario.json`` and ``report.md``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Optional

import numpy as np

from ..analysis.transfer import noise_tf, rms_gain
from ..core.errors import SystemDefinitionError
from ..core.fmu_variables import FMU_NAMES
from ..core.parameters import DEFAULTS
from ..cosim.results import write_result
from ..cosim.ssd_writer import write_models
from ..fmus import flavours
from ..loop.configurations import BY_KEY
from .figures import write_figures
from .markdown import report_text
from .plane import PlaneRun, plane_figure, plane_section, run_plane
from .metrics import Aligned, align_scenario, claims, error_metrics, quadrature_check
from .run import Run, run_all
from .scenario import (
    INERTIA_RATIO,
    LOAD_STEP_EXCLUSION,
    NOMINAL,
    PLANT,
    REFERENCE,
    SENSOR_ON,
    SETTLING_FRACTION,
    STOP_TIME,
    TS,
    estimation_windows,
    loop_config,
    stability_margins,
    tracking_windows,
)

QUADRATURE_INTERVALS = 400
"""Intervals of the dob_g0.15 run whose average is cross-checked by quadrature: evenly spread, plus
the :data:`QUADRATURE_SHARPEST` with the largest ``|average - sampled|`` (velocity reversals)."""
QUADRATURE_SHARPEST = 40


class PaperOutput(NamedTuple):
    """What :func:`make_paper` wrote and computed."""

    report: Path
    metrics_json: Path
    files: List[Path]
    metrics: Dict[str, Dict]
    seconds: float


def _clean(value):
    """JSON-safe copy: tuples -> lists, inf/nan -> None."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def margins_dict(key: str) -> Dict[str, object]:
    """Stability margins of configuration ``key`` as plain values (critical ratio None: stable to 100)."""
    m = stability_margins(BY_KEY[key])
    return {
        "spectral_radius": m.spectral_radius, "fast_mode_radius": m.fast_mode_radius,
        "least_damping_ratio": m.least_damping_ratio,
        "least_damped_pole": {"modulus": m.least_damped_pole[0], "angle_deg": m.least_damped_pole[1]},
        "critical_ratio": m.critical_ratio, "ratio_margin": m.ratio_margin,
    }


def noise_gain(key: str) -> Optional[float]:
    """Open-loop RMS gain from white ``qd`` noise to ``tau_hat`` [N.m per rad/s] (analysis.transfer)."""
    observer = loop_config(BY_KEY[key]).observer
    return None if observer is None else rms_gain(noise_tf(observer, "qd"))


def compute_metrics(runs: List[Run], stop_time: float) -> tuple:
    """``(metrics, aligned sensor off, aligned sensor on)`` keyed by configuration."""
    aligned: Dict[str, Aligned] = {}
    aligned_on: Dict[str, Aligned] = {}
    metrics: Dict[str, Dict] = {}
    for run in runs:
        key = run.variant.configuration.key
        al = align_scenario(run.result)
        m = error_metrics(al, stop_time)
        info = {"steps": run.steps, "seconds": run.seconds, "backend": run.backend,
                "max_difference_to_reference": run.reference_difference, "true_state": run.true_state_source}
        if run.variant.sensor:
            aligned_on[key] = al
            metrics[key]["sensor_on"] = {k: m[k] for k in ("rms_estimation_error", "max_estimation_error",
                                                           "rms_tracking_error", "max_tracking_error",
                                                           "interval_average", "load_step")}
            metrics[key]["run"]["sensor_on"] = info
        else:
            aligned[key] = al
            est, trk = estimation_windows(stop_time)["main"], tracking_windows(stop_time)["main"]
            metrics[key] = {"description": run.variant.configuration.description,
                            "estimation_reference": "sampled nominal disturbance tau_dn(k Ts), eq. (2)",
                            "estimation_window": est.describe(), "tracking_window": trk.describe(),
                            **m, "sensor_on": None, "stability": margins_dict(key),
                            "noise_rms_gain_qd": noise_gain(key), "run": info}
    return metrics, aligned, aligned_on


def quadrature_samples(al: Aligned) -> List[int]:
    """The intervals of :data:`QUADRATURE_INTERVALS` (sorted, distinct)."""
    n = len(al.t)
    even = np.linspace(0, n - 1, min(QUADRATURE_INTERVALS, n)).astype(int)
    sharpest = np.argsort(np.abs(al.tau_dn_average - al.tau_dn))[-QUADRATURE_SHARPEST:]
    return sorted(set(even.tolist()) | set(sharpest.tolist()))


def scenario_dict(stop_time: float) -> Dict[str, object]:
    """The scenario and conventions, for ``scenario.json``."""
    return {
        "paper": {"J": PLANT["J"], "b": PLANT["b"], "Ts": TS, "Kp": DEFAULTS["Kp"], "Kd": DEFAULTS["Kd"]},
        "inertia_ratio": INERTIA_RATIO, "nominal": dict(NOMINAL),
        "plant": {k: v for k, v in PLANT.items() if k not in ("J", "b")},
        "reference": dict(REFERENCE), "stop_time": stop_time,
        "sensor_on": dict(SENSOR_ON),
        "estimation_window": estimation_windows(stop_time)["main"].describe(),
        "tracking_windows": {k: w.describe() for k, w in tracking_windows(stop_time).items()},
        "load_step_exclusion_s": LOAD_STEP_EXCLUSION, "settling_fraction": SETTLING_FRACTION,
        "schedule": "gauss-seidel (observer -> controller -> plant)",
    }


def make_paper(
    dest: Path,
    stop_time: float = STOP_TIME,
    fmu_dir: Optional[Path] = None,
    backend: str = "fmu",
    progress: bool = False,
    log: Callable[[str], None] = print,
    plane: bool = True,
    plane_workers: Optional[int] = None,
    flavour: Optional[str] = None,
) -> PaperOutput:
    """Run the whole pipeline into ``dest`` (module docstring) and return what it wrote.

    ``flavour``: of the FMUs to build when no ``fmu_dir`` is given (default:
    :func:`hpdob_fmu.fmus.flavours.default`); the first line logged says which and why, and every
    run's ``run`` entry in ``metrics.json`` records it (``null`` with the reference backend).  The numbers
    do not depend on it: every flavour gives the same bits.

    ``plane``: also co-simulate the reference plane (:mod:`.plane`, native FMUs, ``dest/sweeps``)
    and add its figure and section (only with the ``fmu`` backend); ``plane_workers``: the sweep's
    ``workers`` (default: a process per core; 0: in this process).
    """
    started = time.perf_counter()
    if backend == "fmu" and fmu_dir is not None:  # before anything is written into dest
        missing = [f"{name}.fmu" for name in FMU_NAMES if not (Path(fmu_dir) / f"{name}.fmu").is_file()]
        if missing:
            raise SystemDefinitionError(
                f"--fmu-dir {fmu_dir}: {', '.join(missing)} not found there; build them with "
                f"`hpdob-fmu build --dest {fmu_dir}`, or leave out --fmu-dir to build them into the destination")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    files: List[Path] = []
    models_dir = None
    used = None
    if backend == "fmu":
        if fmu_dir is None:
            used, line = flavours.choose(flavour)
            log(line)
            fmu_dir = dest / "fmus"
            log(f"building the {used} FMUs into {fmu_dir}")
            files += flavours.build_here(used, fmu_dir)
        else:
            used = flavours.detect(Path(fmu_dir))
            log(f"flavour: {used} (the FMUs in {fmu_dir})")
        models_dir = dest / "models"
        files += write_models(models_dir, fmu_dir)
    runs = run_all(models_dir, stop_time, backend=backend, progress=progress, log=log)
    csv_dir = dest / "csv"
    csv_dir.mkdir(exist_ok=True)
    log(f"writing {len(runs)} CSV files into {csv_dir}")
    for run in runs:
        files.append(write_result(csv_dir / f"{run.variant.name}.csv", run.result))
    metrics, aligned, aligned_on = compute_metrics(runs, stop_time)
    check_samples = quadrature_samples(aligned["dob_g0.15"])
    quadrature = quadrature_check(aligned["dob_g0.15"], loop_config(BY_KEY["dob_g0.15"]).plant, check_samples)
    margins = {k: metrics[k]["stability"] for k in metrics}
    found = claims(metrics, margins)
    log("writing figures")
    figures = write_figures(dest, aligned, aligned_on, metrics)
    files += figures
    plane_lines: List[str] = []
    if plane:
        if backend == "fmu":
            reference_plane = run_plane(dest / "sweeps", fmu_dir, stop_time=stop_time, workers=plane_workers, log=log)
        else:
            reference_plane = PlaneRun({}, 0, 0.0, "", plane_workers, "the reference backend runs no FMUs")
        figure = None if reference_plane.skipped else plane_figure(reference_plane, dest / "fig7_plane.png")
        files += [figure] if figure is not None else []
        plane_lines = plane_section(reference_plane, figure, dest)
    metrics_json = dest / "metrics.json"
    for values in metrics.values():  # beside the backend of each run
        values["run"]["flavour"] = used
    metrics_json.write_text(json.dumps(_clean(metrics), indent=2) + "\n")
    scenario = scenario_dict(stop_time)
    seconds = time.perf_counter() - started
    scenario.update(quadrature_check_max_difference=quadrature, quadrature_check_intervals=len(check_samples),
                    claims=[{"text": c.text, "holds": c.holds} for c in found], total_seconds=seconds,
                    backend=backend)
    scenario_json = dest / "scenario.json"
    scenario_json.write_text(json.dumps(_clean(scenario), indent=2) + "\n")
    report = dest / "report.md"
    report.write_text(report_text(metrics, scenario, found, runs, figures, dest, plane_lines))
    files += [metrics_json, scenario_json, report]
    return PaperOutput(report, metrics_json, files, metrics, seconds)
