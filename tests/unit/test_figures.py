"""Every figure type rendered from a small run, checked for what a reader needs without the docs.

Each figure is caught as it is saved (``Figure.savefig`` wrapped) and checked: every text inside
the canvas (nothing clipped), units on every axis that carries data, and a legend entry for every
kind of mark (a line, marker or filled area without a label must be a declared decoration).  The
runs are short: the paper's seven configurations on the monolithic reference for 1.1 s (the load
step at 1 s), the analysis at the lowest resolution, a hand-written sweep table, a synthetic log.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from figure_checks import assert_clean, saved_figures
from hpdob_fmu.core import fmu_variables
from hpdob_fmu.core.observers import make_observer_params
from hpdob_fmu.loop.configurations import BY_KEY, loop_config
from hpdob_fmu.plotting import plot_result
from hpdob_fmu.loop.monolithic import simulate
from hpdob_fmu.estimation import noise_report
from hpdob_fmu.paper.plane import OBSERVER_FMUS, PlaneRun, plane_figure
from hpdob_fmu.sweep import maps

ROLES = {"plant": "ServoPlant", "controller": "PDController", "observer": "HPDOb2"}


@pytest.fixture
def saved(monkeypatch):
    with saved_figures(monkeypatch) as found:
        yield found


@pytest.fixture(autouse=True)
def fewer_boundary_points(monkeypatch):
    """The analytic boundary at 6 ratios instead of 40: the figure is the same kind, ten times faster."""
    monkeypatch.setattr(maps, "BOUNDARY_RATIOS", 6)


def test_simulate_plot_has_one_unit_per_panel(saved, tmp_path):
    bare = simulate(loop_config(BY_KEY["hpdob2_g0.15"]), 11000, decimation=10)  # 1.1 s: the load step at 1 s
    role_of = {}
    for role, fmu in ROLES.items():
        for v in fmu_variables.FMUS[fmu].variables:
            if v.causality == "output":
                role_of.setdefault(v.name, (role, v.unit))
    names = ["time"] + [f"{role_of[n][0]}.{n}" for n in bare.dtype.names[1:]]
    result = np.empty(len(bare), dtype=[(n, float) for n in names])
    for old, new in zip(bare.dtype.names, names):
        result[new] = bare[old]
    units = {f"{role}.{n}": unit for n, (role, unit) in role_of.items()}
    plot_result(result, tmp_path / "run.png", "a run", units=units)
    assert_clean(saved, ["run.png"])
    assert {units[n] for n in names[1:]} == {"N.m", "rad", "rad/s"}


J = 0.125


def sweep_table(gains, ratios, observer: str = "ConventionalDOb") -> dict:
    """A result table over ``gains x ratios`` with every verdict a map draws: diverged, failed, disagreeing."""
    rng = np.random.default_rng(7)
    rows = []
    for i, g in enumerate(gains):
        for j, r in enumerate(ratios):
            diverged = g > 0.4 and r > 2
            status = "failed" if (i, j) == (0, len(ratios) - 1) else "diverged" if diverged else "ok"
            rows.append({"cell_id": f"c{i}_{j}", "plant.J": J, "plant.b": 0.045, "observer.Jn": r * J,
                         "observer.bn": 0.045, "controller.Jn": r * J, "controller.bn": 0.045,
                         "controller.Ts": 1e-4, "controller.Kp": 100.0, "controller.Kd": 10.0,
                         "observer.g": g, "observer.g_p": g, "observer.g_o": g, "schedule": "gauss-seidel",
                         "status": status, "t_divergence": 2.0 / g if diverged else math.nan,
                         "eig_stable": not (g > 0.3 and r > 2), "eig_spectral_radius": 1.01 if g > 0.3 and r > 2 else 0.9995,
                         "eig_fast_radius": 0.5 + g, "observer_fmu": observer,
                         "rms_tracking_error": 1e-3 * (1 + g * r) * rng.uniform(0.9, 1.1),
                         "rms_estimation_error_mean": 1e-4 * (1 + g * r),
                         "rms_estimation_error_sampled": 2e-4 * (1 + g * r), "max_tracking_error": 3e-3 * (1 + r)})
    return {k: np.array([row[k] for row in rows]) for k in rows[0]}


@pytest.mark.parametrize("ratios, observer, metrics", [
    ((1.0, 2.0, 4.0, 8.0), "ConventionalDOb", maps.MAP_METRICS),
    ((0.5, 8.0), None, ("rms_tracking_error", "t_divergence")),
], ids=["four-ratios-analytic-boundary", "two-ratios-contour-boundary"])
def test_sweep_maps(saved, tmp_path, ratios, observer, metrics):
    table = sweep_table((0.1, 0.25, 0.45, 0.6), ratios, observer or "")
    maps.write_maps(table, tmp_path, ["gain", "Jn/J"], list(metrics), observer_fmu=observer)
    assert_clean(saved, [f"map_{m}.png" for m in metrics])


def test_sweep_map_range_stays_on_the_data():
    from matplotlib.figure import Figure as Canvas

    pl = maps.plane(sweep_table((0.1, 0.6), (0.5, 8.0)), "gain", "Jn/J", "rms_tracking_error")
    ax = Canvas().subplots()
    maps.draw(ax, pl, "rms_tracking_error", colorbar=False)
    low, high = ax.get_ylim()
    assert 0 < low < 0.5 and 8.0 < high <= 12.0


def test_paper_plane_figure(saved, tmp_path):
    tables = {name: sweep_table((0.1, 0.25, 0.45), (1.0, 3.0, 8.0), fmu) for name, fmu in OBSERVER_FMUS.items()}
    plane_figure(PlaneRun(tables, 27, 1.0, "native", 0, None), tmp_path / "fig7_plane.png")
    assert_clean(saved, ["fig7_plane.png"])


def test_noise_report_figures(saved, tmp_path):
    Ts, n = 1e-4, 20000
    t = np.arange(n) * Ts
    rng = np.random.default_rng(3)
    qd = 1e-3 * rng.standard_normal(n)
    estimate = np.where(t >= 1.0, 0.5, 0.0) + 1e-3 * rng.standard_normal(n)
    p = make_observer_params(J, 0.045, Ts, 0.15, 0.15, order=0)
    noise_report.write_report(tmp_path, [t, np.zeros(n), qd, estimate], ["DOb"], [p])
    assert_clean(saved, ["estimates.png", "zoom.png"])
