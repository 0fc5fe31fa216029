"""``fmpy simulate`` from the command line (a subprocess), with the options a user would type."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmu_helpers import OBSERVERS, TS, core_observer, core_plant, recorded_sequence
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from hpdob_fmu.core import controller, fmu_variables



def fmpy(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "fmpy", *map(str, args)], capture_output=True, text=True,
                            timeout=120)
    if check:
        assert result.returncode == 0, result.stdout[-1500:] + result.stderr[-1500:]
    return result


def read_csv(path: Path) -> dict:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_bare_simulate_runs_at_the_default_step(name, fmu_paths, tmp_path):
    out = tmp_path / "out.csv"
    fmpy("simulate", fmu_paths[name], "--output-file", out)
    result = read_csv(out)
    declaration = fmu_variables.FMUS[name]
    n = round(declaration.stop_time / declaration.step_size)
    assert len(result["time"]) == n + 1
    np.testing.assert_allclose(np.diff(result["time"]), declaration.step_size, rtol=1e-9)
    if name == "PDController":  # u = 0 before the first step, then Jn Kp q_set (regulation, zero inputs)
        c = controller.make_controller_params()
        expected = [0.0] + [controller.control(c, k, 0.0, 0.0, 0.0)[0] for k in range(n)]
        np.testing.assert_allclose(result["u"], expected, rtol=1e-12)
    else:  # all defaults and zero inputs: everything stays at rest
        for column, values in result.items():
            if column != "time":
                assert np.all(values == 0.0), column


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_with_input_file_and_start_values(name, fmu_paths, tmp_path):
    seq = recorded_sequence(n=150)
    n = len(seq["q"])
    with open(tmp_path / "in.csv", "w") as f:
        f.write('"time","q","qd","u"\n')
        for k in range(n):
            f.write(",".join(repr(float(x)) for x in (k * TS, seq["q"][k], seq["qd"][k], seq["u"][k])) + "\n")
    gains = ["g", "0.25"] if name == "ConventionalDOb" else ["g_p", "0.3", "g_o", "0.2"]
    fmpy("simulate", fmu_paths[name], "--input-file", tmp_path / "in.csv", "--start-values", *gains,
         "tau_hat_start", "0.01", "--stop-time", (n - 1) * TS, "--output-interval", TS,
         "--output-file", tmp_path / "out.csv")
    result = read_csv(tmp_path / "out.csv")
    parameters = dict(zip(gains[::2], map(float, gains[1::2])), tau_hat_start=0.01)
    expected = core_observer(name, seq, **parameters)
    for column in expected:  # the row at t_(k+1) holds sample k
        np.testing.assert_allclose(result[column][1:], expected[column][:-1], rtol=1e-12, atol=1e-15)


def test_plant_with_start_values(fmu_paths, tmp_path):
    fmpy("simulate", fmu_paths["ServoPlant"], "--start-values", "gravity", "0.5", "step_load", "0.2",
         "step_time", "0.1", "q0", "0.3", "--stop-time", "0.5", "--output-interval", "0.005",
         "--output-file", tmp_path / "out.csv")
    result = read_csv(tmp_path / "out.csv")
    expected = core_plant(100, 0.005, u=0.0, gravity=0.5, step_load=0.2, step_time=0.1, q0=0.3)
    got = np.column_stack([result[c] for c in ("q", "qd", "u_applied", "tau_d")])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_controller_with_boolean_start_value(fmu_paths, tmp_path):
    fmpy("simulate", fmu_paths["PDController"], "--start-values", "use_dob", "false", "Kp", "50",
         "--stop-time", "0.01", "--output-interval", TS, "--output-file", tmp_path / "out.csv")
    result = read_csv(tmp_path / "out.csv")
    assert result["u"][0] == 0.0 and np.all(result["u"][1:] == 0.125 * 50.0)


def test_wrong_output_interval_is_explained(fmu_paths, tmp_path):
    result = fmpy("simulate", fmu_paths["HPDOb1"], "--output-interval", "0.001", "--debug-logging",
                  "--output-file", tmp_path / "out.csv")
    assert "[ERROR]" in result.stdout and f"--output-interval {TS!r}" in result.stdout  # FMI logger
    assert f"--output-interval {TS!r}" in result.stderr  # Python logging, also without --debug-logging
    assert read_csv(tmp_path / "out.csv")["time"].max() == 0.0  # nothing was simulated


def test_bad_start_value_fails_with_the_bound(fmu_paths, tmp_path):
    result = fmpy("simulate", fmu_paths["HPDOb2"], "--start-values", "g_o", "2.5", check=False)
    assert result.returncode != 0
    assert "g_o = 2.5 must satisfy 0 < g_o < 2" in result.stderr
