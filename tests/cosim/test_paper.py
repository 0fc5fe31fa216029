"""``hpdob-fmu paper``: every file on a short horizon, metrics = an independent computation from the
CSVs, the co-simulation = the reference, and the report's qualitative claims on the full horizon.

The full-horizon claims use the monolithic reference backend (the same numbers as the FMUs: the
short FMU run checks that bit for bit) so that the test stays well under a minute.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.loop.configurations import CONFIGURATIONS, INERTIA_RATIO, NOMINAL, PLANT, STOP_TIME, TS
from hpdob_fmu.paper.metrics import claims
from hpdob_fmu.paper.report import compute_metrics
from hpdob_fmu.paper.run import run_all, variants
from hpdob_fmu.paper.scenario import LOAD_STEP_EXCLUSION, SENSOR_ON, loop_config, stability_margins
from hpdob_fmu.loop.monolithic import MASTER_COLUMNS, simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from figure_checks import assert_clean, saved_figures  # noqa: E402

SHORT = 1.1  # s: regulation with the load step at 1 s and its 20 ms window
KEYS = [c.key for c in CONFIGURATIONS]
OBSERVER_KEYS = [c.key for c in CONFIGURATIONS if c.observer_order is not None]
FIGURES = ["fig1_pd.png", "fig2_dob.png", "fig3_hpdob1.png", "fig4_hpdob2.png", "fig5_estimation_errors.png",
           "fig6_sensor.png"]
REQUIRED = ("rms_estimation_error", "max_estimation_error", "rms_tracking_error", "max_tracking_error")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """``hpdob-fmu paper`` through the FMUs (built by the command, of the default flavour) on a 1.1 s horizon."""
    dest = tmp_path_factory.mktemp("paper")
    with pytest.MonkeyPatch.context() as patch, saved_figures(patch) as found:
        assert main(["paper", "--dest", str(dest), "--stop-time", str(SHORT), "--no-progress", "--no-plane"]) == 0
    FIGURE_PROBLEMS.update(found)
    return dest


FIGURE_PROBLEMS: dict = {}
"""``{figure: problems}`` of the short run's figures (``figure_checks.layout_problems``)."""


def test_figures_are_readable(short_run):
    """Units on every axis, no clipped text, a legend entry for every kind of mark."""
    assert_clean(FIGURE_PROBLEMS, FIGURES)


@pytest.fixture(scope="module")
def full_metrics():
    """Metrics and margins of the full scenario, computed with the monolithic reference backend."""
    runs = run_all(None, STOP_TIME, backend="reference", log=lambda line: None)
    metrics, _, _ = compute_metrics(runs, STOP_TIME)
    return metrics, {k: metrics[k]["stability"] for k in metrics}


def _csv(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="", dtype=float)


def _independent(data: np.ndarray, sensor: bool) -> dict:
    """The four metrics and the interval-average ones, from the CSV columns and the paper's formulas."""
    J, b, Jn, bn = PLANT["J"], PLANT["b"], NOMINAL["Jn"], NOMINAL["bn"]
    q = data["plant.q_true"] if sensor else data["plant.q"]
    qd = data["plant.qd_true"] if sensor else data["plant.qd"]
    t = data["time"][:-1]
    u_held = data["plant.u_applied"][1:]  # torque over [t_k, t_k+1]
    out = {}
    error = data["controller.q_ref"][1:] - q[:-1]  # q_ref(t_k) is in row k+1
    out["rms_tracking_error"] = math.sqrt(np.mean(error**2))
    out["max_tracking_error"] = np.max(np.abs(error))
    if "observer.tau_hat" in data.dtype.names:
        tau_dn = (Jn / J) * (data["plant.tau_d"][:-1] + b * qd[:-1] - u_held) + u_held - bn * qd[:-1]
        average = u_held - (Jn * (qd[1:] - qd[:-1]) + bn * (q[1:] - q[:-1])) / TS
        tau_hat = data["observer.tau_hat"][1:]  # tau_hat(k) is in row k+1
        keep = ~((t >= PLANT["step_time"]) & (t < PLANT["step_time"] + LOAD_STEP_EXCLUSION))
        for name, reference in (("", tau_dn), ("average_", average)):
            e = (reference - tau_hat)[keep]
            out[f"{name}rms_estimation_error"] = math.sqrt(np.mean(e**2))
            out[f"{name}max_estimation_error"] = np.max(np.abs(e))
    return out


def test_paper_command_writes_every_file(short_run):
    expected = ["report.md", "metrics.json", "scenario.json", *FIGURES]
    expected += [f"csv/{v.name}.csv" for v in variants()]
    expected += [f"models/{k}.ssd" for k in KEYS]
    expected += [f"fmus/{n}.fmu" for n in ("ConventionalDOb", "HPDOb1", "HPDOb2", "ServoPlant", "PDController")]
    missing = [name for name in expected if not (short_run / name).is_file()]
    assert not missing
    assert all((short_run / f).stat().st_size > 20_000 for f in FIGURES)
    report = (short_run / "report.md").read_text()
    for name in FIGURES + KEYS:
        assert name in report


def test_report_lists_every_claim_with_its_verdict(short_run):
    """The claims section has one line per claim, each with the verdict the written metrics give
    (evaluated again here from metrics.json), in order, and nothing else."""
    metrics = json.loads((short_run / "metrics.json").read_text())
    expected = [(c.holds, c.text) for c in claims(metrics, {k: m["stability"] for k, m in metrics.items()})]
    section = (short_run / "report.md").read_text().split("## Claims, checked on the numbers above\n", 1)[1]
    lines = section.strip().split("\n## ", 1)[0].strip().splitlines()
    listed = []
    for line in lines:
        verdict, _, text = line.partition(": ")
        assert verdict in ("- **holds**", "- **DOES NOT HOLD**"), line
        listed.append((verdict == "- **holds**", text))
    assert len(expected) == 13  # eleven claims, two more with the sensor model on
    assert listed == expected
    scenario = json.loads((short_run / "scenario.json").read_text())
    assert [(c["holds"], c["text"]) for c in scenario["claims"]] == expected


def test_metrics_have_every_configuration_and_field(short_run):
    metrics = json.loads((short_run / "metrics.json").read_text())
    assert list(metrics) == KEYS
    for key, m in metrics.items():
        has_observer = key in OBSERVER_KEYS
        for field in REQUIRED:
            assert (m[field] is not None) == (has_observer or "tracking" in field), (key, field)
        assert "without [1, 1.02) s" in m["estimation_window"] and m["tracking_window"] == f"[0, {SHORT:g}) s"
        assert (m["sensor_on"] is not None) == has_observer


def test_the_numbers_and_csvs_are_the_same_bits_on_every_flavour(short_run, fmu_dir, tmp_path):
    """The default run (native2 here) against the same pipeline on the session's PythonFMU FMUs
    (runs, metrics, CSVs; no figures): metrics.json equal but for the recorded flavour and the run
    times, every CSV byte for byte."""
    from hpdob_fmu.cosim.results import write_result
    from hpdob_fmu.cosim.ssd_writer import write_models
    from hpdob_fmu.fmus import flavours
    from hpdob_fmu.paper.report import _clean

    default = flavours.default()[0]
    if default != "native2":
        pytest.skip(f"the default flavour is {default} here (no C compiler): nothing to compare it with")
    assert flavours.detect(short_run / "fmus") == "native2" and flavours.detect(fmu_dir) == "pythonfmu"
    write_models(tmp_path / "models", fmu_dir)
    runs = run_all(tmp_path / "models", SHORT, backend="fmu", log=lambda line: None)
    theirs = json.loads(json.dumps(_clean(compute_metrics(runs, SHORT)[0])))
    ours = json.loads((short_run / "metrics.json").read_text())
    assert {m["run"]["flavour"] for m in ours.values()} == {"native2"}
    assert _without(ours, ("flavour", "seconds")) == _without(theirs, ("flavour", "seconds"))  # the run times differ
    for run in runs:
        name = f"{run.variant.name}.csv"
        assert (short_run / "csv" / name).read_bytes() == write_result(tmp_path / name, run.result).read_bytes(), name


def _without(value, keys):
    """``value`` (JSON) without the dictionary entries named ``keys``, at any depth."""
    if isinstance(value, dict):
        return {k: _without(v, keys) for k, v in value.items() if k not in keys}
    return [_without(v, keys) for v in value] if isinstance(value, list) else value


@pytest.mark.parametrize("name", [v.name for v in variants()])
def test_metrics_agree_with_independent_computation_from_csv(short_run, name):
    metrics = json.loads((short_run / "metrics.json").read_text())
    sensor = name.endswith("_sensor")
    key = name.removesuffix("_sensor")
    written = metrics[key]["sensor_on"] if sensor else metrics[key]
    data = _csv(short_run / "csv" / f"{name}.csv")
    assert len(data) == round(SHORT / TS) + 1
    ours = _independent(data, sensor)
    for field in REQUIRED:
        if written[field] is None:
            assert field not in ours
        else:
            np.testing.assert_allclose(written[field], ours[field], rtol=1e-10, atol=0, err_msg=f"{name} {field}")
    if "average_rms_estimation_error" in ours:
        for field in ("rms_estimation_error", "max_estimation_error"):
            np.testing.assert_allclose(written["interval_average"][field], ours[f"average_{field}"], rtol=1e-10)


@pytest.mark.parametrize("variant", variants(), ids=lambda v: v.name)
def test_cosimulation_is_bit_identical_to_the_reference(short_run, variant):
    """Every column of the CSV the FMU run wrote equals, bit for bit, a monolithic reference run
    made here (true-state columns the co-simulation did not record, and so took from the
    reference, excepted); the recorded difference agrees."""
    metrics = json.loads((short_run / "metrics.json").read_text())
    run = metrics[variant.configuration.key]["run"]
    run = run["sensor_on"] if variant.sensor else run
    data = _csv(short_run / "csv" / f"{variant.name}.csv")
    loop = loop_config(variant.configuration, sensor=SENSOR_ON if variant.sensor else None)
    reference = simulate(loop, len(data) - 1, "gauss-seidel")
    np.testing.assert_array_equal(data["time"], reference["time"])
    copied = ("plant.q_true", "plant.qd_true") if run["true_state"] == "reference" else ()
    compared = [c for c in data.dtype.names[1:] if c not in copied]
    for column in compared:
        np.testing.assert_array_equal(data[column], reference[MASTER_COLUMNS[column]], err_msg=column)
    assert len(compared) >= 5 + (variant.configuration.observer_order is not None)
    assert run["backend"] == "fmu" and run["max_difference_to_reference"] == 0.0


def test_interval_average_agrees_with_quadrature(short_run):
    scenario = json.loads((short_run / "scenario.json").read_text())
    assert scenario["quadrature_check_intervals"] >= 100
    assert scenario["quadrature_check_max_difference"] < 1e-7  # N.m; full run: ~9e-9 (RK4 error / Ts)


def test_estimate_alignment_is_row_k_plus_one(short_run):
    """tau_hat(k) of row k+1 matches the interval average far better than row k would (HPDOb1)."""
    data = _csv(short_run / "csv" / "hpdob1_g0.15.csv")
    q, qd, u = data["plant.q"], data["plant.qd"], data["plant.u_applied"][1:]
    average = u - (NOMINAL["Jn"] * np.diff(qd) + NOMINAL["bn"] * np.diff(q)) / TS
    regulation = data["time"][:-1] < PLANT["step_time"]
    aligned = np.sqrt(np.mean((average - data["observer.tau_hat"][1:])[regulation] ** 2))
    shifted = np.sqrt(np.mean((average - data["observer.tau_hat"][:-1])[regulation] ** 2))
    assert shifted > 5 * aligned


def test_chosen_inertia_ratio_shows_the_effect_with_stable_hpdobs():
    by_key = {c.key: c for c in CONFIGURATIONS}
    margins = {k: stability_margins(by_key[k]) for k in OBSERVER_KEYS}
    at_4 = {k: stability_margins(by_key[k], 4.0).fast_mode_radius for k in ("dob_g0.15", "dob_g0.35")}
    assert at_4["dob_g0.35"] > at_4["dob_g0.15"] and 4.0 < INERTIA_RATIO < margins["hpdob2_g0.15"].critical_ratio
    np.testing.assert_allclose([margins[k].critical_ratio for k in OBSERVER_KEYS],
                               [13.25, 7.97, 5.70, 7.16, 5.00], atol=0.01)  # analysis notes, critical Jn/J
    assert margins["dob_g0.35"].fast_mode_radius > margins["dob_g0.15"].fast_mode_radius
    assert all(m.fast_mode_radius < 1.0 and m.spectral_radius < 1.0 for m in margins.values())


def test_full_horizon_claims_hold(full_metrics):
    metrics, margins = full_metrics
    found = claims(metrics, margins)
    assert len(found) >= 12
    assert [c.text for c in found if not c.holds] == []


def test_full_horizon_numbers(full_metrics):
    """The central statements, spelled out on the numbers."""
    metrics, _ = full_metrics
    rms = {k: metrics[k]["rms_estimation_error"] for k in OBSERVER_KEYS}
    avg = {k: metrics[k]["interval_average"]["rms_estimation_error"] for k in OBSERVER_KEYS}
    track = {k: metrics[k]["rms_tracking_error"] for k in KEYS}
    for hp in ("hpdob1_g0.15", "hpdob2_g0.15"):
        assert rms[hp] < rms["dob_g0.15"] and avg[hp] < avg["dob_g0.15"]
    assert max(track, key=track.get) == "pd"
    assert track["pd_x10"] > max(track[k] for k in OBSERVER_KEYS)
    assert rms["dob_g0.15"] > rms["dob_g0.25"] > rms["dob_g0.35"]
    # tracking phase reached and load step inside the run
    assert metrics["dob_g0.15"]["phases"]["tracking"]["rms_tracking_error"] is not None
    assert metrics["dob_g0.35"]["load_step"]["sign_changes"] > metrics["dob_g0.15"]["load_step"]["sign_changes"]


def test_stop_time_must_be_whole_steps(tmp_path, capsys):
    assert main(["paper", "--dest", str(tmp_path), "--stop-time", "0.00015", "--backend", "reference"]) == 1
    assert "whole number" in capsys.readouterr().err
