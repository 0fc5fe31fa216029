"""``hpdob-fmu simulate`` end to end, as a user runs it (a subprocess)."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import MODELS


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hpdob_fmu", "simulate", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def _read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="", dtype=float)


def test_simulate_with_start_values_writes_fmpy_csv(tmp_path, fmu_dir):
    out = tmp_path / "run.csv"
    result = _run(MODELS / "dob_g0.15.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.2", "--output-interval", "0.001",
                  "--start-values", "observer.g", "0.3", "plant.step_load", "2.0", "plant.step_time", "0.1",
                  "--output-file", out, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"201 rows -> {out}" in result.stdout
    header = out.read_text().splitlines()[0]
    assert header.startswith('"time","observer.tau_hat","controller.u"')
    data = _read_csv(out)
    assert len(data) == 201
    np.testing.assert_allclose(data["time"], np.arange(201) * 1e-3, atol=1e-12)
    # the step load of 2 N.m appears in the true disturbance from t = 0.1 s on
    jump = data["plant.tau_d"][data["time"] > 0.1005] - data["plant.tau_d"][data["time"] < 0.0995][-1]
    assert np.all(jump > 1.5)
    # and the observer (g = 0.3) picks it up: its estimate rises by ~2 N.m within 0.1 s
    assert data["observer.tau_hat"][-1] - data["observer.tau_hat"][90] > 1.5


def test_simulate_jacobi_and_plot(tmp_path, fmu_dir):
    out, png = tmp_path / "j.csv", tmp_path / "j.png"
    result = _run(MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.05", "--schedule", "jacobi",
                  "--output-file", out, "--plot", png, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert png.stat().st_size > 10_000 and len(_read_csv(out)) == 501


@pytest.mark.parametrize(
    "args, message",
    [(["--start-values", "observer.g"], "--start-values takes NAME VALUE pairs"),
     (["--start-values", "observer.g", "5"], "g = 5.0 must satisfy 0 < g < 2"),
     (["--start-values", "nobody.g", "0.2"], "unknown component 'nobody'"),
     (["--stop-time", "0.00015"], "is not a whole number of steps")],
    ids=["odd-pairs", "bad-gain", "unknown-component", "bad-stop"],
)
def test_simulate_errors_are_one_line_without_traceback(tmp_path, fmu_dir, args, message):
    result = _run(MODELS / "dob_g0.15.ssd", "--fmu-dir", fmu_dir, *args, cwd=tmp_path)
    assert result.returncode == 1
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("hpdob-fmu simulate: error:")


def test_failure_mid_run_keeps_the_recorded_rows(tmp_path, fmu_dir):
    out = tmp_path / "f.csv"
    result = _run(MODELS / "pd.ssd", "--fmu-dir", fmu_dir, "--stop-time", "0.2", "--output-file", out,
                  "--start-values", "plant.step_load", "1e308", "plant.step_time", "0.05", cwd=tmp_path)
    assert result.returncode == 1
    assert "component 'plant'" in result.stderr and "t = 0.05" in result.stderr
    kept = tmp_path / "f_failed.csv"
    assert not out.exists() and kept.exists()
    assert 490 <= len(_read_csv(kept)) <= 501
