"""The master with Model Exchange components (hpdob_fmu/cosim/model_exchange.py) against the Co-Simulation loop.

- The plant alone, integrated by the master's RK4 at the plant's ``n_substeps``, is the Co-Simulation
  plant bit for bit: the step load inside a step and at a communication point, the encoder and the
  velocity noise on, FMI 2.0 and 3.0.
- The paper's HPDOb2 loop (models/) under Gauss-Seidel, with the plant as Model Exchange, and separately
  with the observer and the controller as Model Exchange: the Co-Simulation loop bit for bit; with the
  plant integrated by CVode: within the bounds of ``hpdob-fmu verify``'s rows.
- ``hpdob-fmu simulate`` chooses the interface per component from ``--interface`` or the SSP file's
  ``implementation``; what it cannot run is refused (exit 2 for the option, 1 for the file); an FMU's
  error under Model Exchange ends the run as under Co-Simulation, with the rows recorded before it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hpdob_fmu import cli
from hpdob_fmu.core.errors import CosimError, SystemDefinitionError
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.cosim.system import Component, System, read_ssd
from hpdob_fmu.loop import configurations as cfg
from hpdob_fmu.verification.matrix import CVODE_RTOL, CVODE_STATE_BOUND, CVODE_TORQUE_BOUND, JACOBI_JN

MODELS = Path(__file__).resolve().parents[2] / "models"
LOOP = "hpdob2_g0.15"
VERSION_IDS = {"ids": lambda v: f"fmi{v}"}
SENSOR = dict(encoder_counts=4096, velocity_noise=0.002, seed=11)
PLANT_CASES = {  # the plant's parameters beyond the paper's disturbance terms
    "step-load-inside-a-step": dict(step_load=0.5, step_time=0.01234567, **SENSOR),
    "step-load-at-a-grid-point": dict(step_load=-0.4, step_time=0.0123, **SENSOR),
    "three-substeps": dict(step_load=0.5, step_time=0.0200005, n_substeps=3, **SENSOR),
}


def _loop(fmu_dir: Path, **start) -> tuple:
    """The paper's HPDOb2 loop with ``fmu_dir``'s FMUs, the step load at 0.3 s (inside the short runs)."""
    return read_ssd(MODELS / f"{LOOP}.ssd", fmu_dir=fmu_dir), dict({"plant.step_time": 0.3}, **start)


def _assert_same_rows(got: np.ndarray, expected: np.ndarray) -> None:
    assert got.dtype.names == expected.dtype.names and len(got) == len(expected)
    for column in expected.dtype.names:
        np.testing.assert_array_equal(got[column], expected[column], err_msg=column)


@pytest.mark.parametrize("version", (2, 3), **VERSION_IDS)
@pytest.mark.parametrize("case", list(PLANT_CASES))
def test_the_plant_integrated_by_the_masters_rk4_is_the_co_simulation_plant_bit_for_bit(native_dirs, version, case):
    plant = native_dirs[version] / "ServoPlant.fmu"
    parameters = dict(cfg.PLANT, q0=0.05, qd0=-0.3, u=0.8, tau_in=0.1, **PLANT_CASES[case])
    system = System("plant", (Component("plant", plant, parameters),), (), cfg.TS, stop_time=0.03)
    co_simulation = Master(system).run()
    model_exchange = Master(system, interfaces={"plant": "me"})
    assert model_exchange.model_exchange_components == ["plant"]
    got = model_exchange.run()
    assert len(got) == 301 and np.ptp(got["plant.tau_d"]) > 0.3  # the step load is inside the run
    assert np.any(got["plant.qd"] != got["plant.qd_true"])  # the noise is on (and the same draws)
    _assert_same_rows(got, co_simulation)


def test_an_me_plant_samples_at_the_system_step_unless_given_a_sensor_period(native_dirs):
    plant = native_dirs[2] / "ServoPlant.fmu"
    parameters = dict(cfg.PLANT, u=0.8, tau_in=0.0, step_load=0.5, step_time=0.0101, **SENSOR)
    system = System("plant", (Component("plant", plant, parameters),), (), 2.5e-4, stop_time=0.02)  # not 1e-4
    _assert_same_rows(Master(system, interfaces={"plant": "me"}).run(), Master(system).run())
    given = Master(system, interfaces={"plant": "me"}, start_values={"plant.sensor_period": 1e-4}).run()
    assert np.any(given["plant.q_true"] != Master(system).run()["plant.q_true"])  # integrated between its samples


def test_reused_me_instances_give_the_rows_of_a_fresh_run(native_dirs):
    from hpdob_fmu.cosim.instances import Instances

    system, start = _loop(native_dirs[3])
    interfaces = {"plant": "me", "observer": "me"}
    fresh = Master(system, start_values=start, interfaces=interfaces).run(stop_time=0.05)
    with Instances() as pool:
        for _ in range(2):  # the second run resets the instances (fmi3Reset) instead of loading them
            _assert_same_rows(Master(system, start_values=start, interfaces=interfaces).run(stop_time=0.05,
                                                                                             instances=pool), fresh)


@pytest.fixture(scope="module")
def co_simulation_loops(native_dirs):
    """``{fmi version: the CS loop's rows}``: the paper's HPDOb2 loop for 0.5 s, Gauss-Seidel."""
    rows = {}
    for version, fmu_dir in native_dirs.items():
        system, start = _loop(fmu_dir)
        rows[version] = Master(system, start_values=start).run(stop_time=0.5)
    return rows


ME_LOOPS = {"plant": {"plant": "me"}, "observer-and-controller": {"observer": "me", "controller": "me"},
            "all-three": {"observer": "me", "controller": "me", "plant": "me"}}


@pytest.mark.parametrize("version", (2, 3), **VERSION_IDS)
@pytest.mark.parametrize("interfaces", list(ME_LOOPS))
def test_the_hpdob2_loop_with_me_components_is_the_co_simulation_loop_bit_for_bit(native_dirs, co_simulation_loops,
                                                                                  version, interfaces):
    system, start = _loop(native_dirs[version])
    got = Master(system, "gauss-seidel", start_values=start, interfaces=ME_LOOPS[interfaces]).run(stop_time=0.5)
    assert np.ptp(got["observer.tau_hat"]) > 0.3  # the loop is disturbed (the step load at 0.3 s)
    _assert_same_rows(got, co_simulation_loops[version])


def test_row_0_of_sampled_me_components_is_their_initial_event_output(native_dirs):
    """Every row equal to the CS loop's but row 0 of the controller's u (docs/design.md section 4): sample 0
    at the inputs' start values, where the CS controller gives 0 before its first step."""
    system, start = _loop(native_dirs[2], **{"controller.q_set": 0.3, "observer.tau_hat_start": 0.05})
    expected = Master(system, start_values=start).run(stop_time=0.05)
    got = Master(system, start_values=start, interfaces=ME_LOOPS["observer-and-controller"]).run(stop_time=0.05)
    assert got["observer.tau_hat"][0] == expected["observer.tau_hat"][0] == 0.05
    assert expected["controller.u"][0] == 0.0 and got["controller.u"][0] == pytest.approx(0.5625 * 100.0 * 0.3)
    got["controller.u"][0] = expected["controller.u"][0]
    _assert_same_rows(got, expected)


@pytest.mark.parametrize("interfaces", ["plant", "observer-and-controller"])
def test_the_jacobi_loop_with_me_components_is_the_co_simulation_loop_bit_for_bit(native_dirs, interfaces):
    system, start = _loop(native_dirs[2], **{"observer.Jn": JACOBI_JN, "controller.Jn": JACOBI_JN})
    expected = Master(system, "jacobi", start_values=start).run(stop_time=0.4)
    got = Master(system, "jacobi", start_values=start, interfaces=ME_LOOPS[interfaces]).run(stop_time=0.4)
    assert np.ptp(got["observer.tau_hat"]) > 0.3
    _assert_same_rows(got, expected)


def _cvode_deviations(got: np.ndarray, expected: np.ndarray) -> tuple:
    """(worst torque deviation relative to its component's peak torque, worst absolute q/qd deviation)."""
    torques = {"observer": ("tau_hat", "tau_hat_p", "delta_hat"), "controller": ("u",), "plant": ("u_applied", "tau_d")}
    relative = 0.0
    for component, names in torques.items():
        peak = max(float(np.max(np.abs(expected[f"{component}.{n}"]))) for n in names)
        relative = max(relative, *(float(np.max(np.abs(got[f"{component}.{n}"] - expected[f"{component}.{n}"]))) / peak
                                   for n in names))
    states = max(float(np.max(np.abs(got[c] - expected[c]))) for c in ("plant.q", "plant.qd", "plant.q_true",
                                                                         "plant.qd_true"))
    return relative, states


def _cvode_loop(fmu_dir: Path, stop_time: float) -> tuple:
    system, start = _loop(fmu_dir, **({"plant.step_time": 1.0} if stop_time > 1 else {}))
    expected = Master(system, start_values=start).run(stop_time=stop_time)
    got = Master(system, start_values=start, interfaces={"plant": "me"}, integrator="cvode",
                 rtol=CVODE_RTOL).run(stop_time=stop_time)
    assert np.any(got["plant.q"] != expected["plant.q"])  # another integrator: not the same bits
    return _cvode_deviations(got, expected)


def test_the_hpdob2_loop_with_the_plant_integrated_by_cvode_is_within_the_stated_bounds(native_dirs):
    relative, states = _cvode_loop(native_dirs[2], 0.35)
    assert relative <= CVODE_TORQUE_BOUND and states <= CVODE_STATE_BOUND, (relative, states)


@pytest.mark.slow
@pytest.mark.parametrize("version", (2, 3), **VERSION_IDS)
def test_the_hpdob2_loop_with_the_plant_integrated_by_cvode_is_within_the_stated_bounds_over_2_s(native_dirs, version):
    relative, states = _cvode_loop(native_dirs[version], 2.0)
    assert relative <= CVODE_TORQUE_BOUND and states <= CVODE_STATE_BOUND, (relative, states)


@pytest.mark.slow
@pytest.mark.parametrize("version", (2, 3), **VERSION_IDS)
def test_the_hpdob2_loop_all_me_is_the_co_simulation_loop_over_2_s(native_dirs, version):
    system, start = _loop(native_dirs[version], **{"plant.step_time": 1.0})
    expected = Master(system, start_values=start).run(stop_time=2.0)
    got = Master(system, start_values=start, interfaces=ME_LOOPS["all-three"]).run(stop_time=2.0)
    _assert_same_rows(got, expected)


# -- the command line -------------------------------------------------------------------------------------


def _simulate(capsys, *words, stop_time: float = 0.05) -> tuple:
    """``(exit status, stderr)`` of ``hpdob-fmu simulate WORDS``, in-process."""
    try:
        code = cli.main(["simulate", *map(str, words), "--stop-time", str(stop_time), "--no-progress"])
    except SystemExit as exit_:  # argparse's refusal of a value at parsing
        code = exit_.code
    return code, capsys.readouterr().err


def _with_implementation(tmp_path: Path, implementation: str) -> Path:
    """models/<LOOP>.ssd with ``implementation`` on the plant's ssd:Component."""
    text = (MODELS / f"{LOOP}.ssd").read_text()
    marker = 'name="plant"'
    assert text.count(marker) == 1
    path = tmp_path / f"{LOOP}_{implementation}.ssd"
    path.write_text(text.replace(marker, f'{marker} implementation="{implementation}"'))
    return path


def test_simulate_runs_the_components_given_as_me_and_writes_the_co_simulation_file(native_dirs, tmp_path, capsys):
    ssd, folder = MODELS / f"{LOOP}.ssd", native_dirs[2]
    code, _ = _simulate(capsys, ssd, "--fmu-dir", folder, "--output-file", tmp_path / "cs.csv")
    assert code == 0
    code, err = _simulate(capsys, ssd, "--fmu-dir", folder, "--output-file", tmp_path / "me.csv",
                          "--interface", "plant=me", "observer=me")
    assert code == 0
    assert "Model Exchange: observer, plant" in err and "the loop runs in Python" in err, err
    assert (tmp_path / "me.csv").read_bytes() == (tmp_path / "cs.csv").read_bytes()
    from_file = _with_implementation(tmp_path, "ModelExchange")
    code, err = _simulate(capsys, from_file, "--fmu-dir", folder, "--output-file", tmp_path / "file.csv")
    assert code == 0 and "Model Exchange: plant" in err, err
    assert (tmp_path / "file.csv").read_bytes() == (tmp_path / "cs.csv").read_bytes()
    code, err = _simulate(capsys, from_file, "--fmu-dir", folder, "--output-file", tmp_path / "over.csv",
                          "--interface", "plant=cs")
    assert code == 0 and "Model Exchange" not in err, err  # the option overrides the file


def test_simulate_with_cvode_stays_within_the_bounds(native_dirs, tmp_path, capsys):
    ssd, folder = MODELS / f"{LOOP}.ssd", native_dirs[3]
    assert _simulate(capsys, ssd, "--fmu-dir", folder, "--output-file", tmp_path / "cs.csv")[0] == 0
    code, err = _simulate(capsys, ssd, "--fmu-dir", folder, "--output-file", tmp_path / "cvode.csv",
                          "--interface", "plant=me", "--integrator", "cvode", "--rtol", "1e-10")
    assert code == 0 and "CVode, rtol 1e-10" in err, err
    rows = {}
    for name in ("cs", "cvode"):
        with open(tmp_path / f"{name}.csv", newline="") as f:
            table = list(csv.reader(f))
        rows[name] = np.array(table[1:], dtype=float)
    header = table[0]
    assert rows["cs"].shape == rows["cvode"].shape == (501, len(header))
    u = header.index("controller.u")
    peak = np.max(np.abs(rows["cs"][:, u]))
    assert 0 < np.max(np.abs(rows["cvode"][:, u] - rows["cs"][:, u])) <= CVODE_TORQUE_BOUND * peak


BAD_OPTIONS = {
    "unknown-component": (["--interface", "plnt=me"], "unknown component 'plnt'"),
    "component-twice": (["--interface", "plant=me", "plant=cs"], "given twice"),
    "bad-interface": (["--interface", "plant=model-exchange"], "INTERFACE one of cs, me"),
    "rtol-without-cvode": (["--rtol", "1e-6"], "give --integrator cvode"),
    "rtol-out-of-range": (["--integrator", "cvode", "--rtol", "1"], "0 < value < 1"),
    "me-under-a-clocked-schedule": (["--schedule", "scheduled", "--interface", "plant=me"],
                                    "the scheduled schedule drives no Model Exchange components"),
}


@pytest.mark.parametrize("case", list(BAD_OPTIONS))
def test_simulate_refuses_a_bad_interface_option_with_exit_2_and_one_line(native_dirs, tmp_path, capsys, case):
    words, expected = BAD_OPTIONS[case]
    code, err = _simulate(capsys, MODELS / f"{LOOP}.ssd", "--fmu-dir", native_dirs[2], "--output-file",
                          tmp_path / "out.csv", *words)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "out.csv").exists()


def test_model_exchange_of_a_pythonfmu_fmu_is_refused_saying_why(python_fmu_dir, tmp_path, capsys):
    ssd = MODELS / f"{LOOP}.ssd"
    code, err = _simulate(capsys, ssd, "--fmu-dir", python_fmu_dir, "--output-file", tmp_path / "out.csv",
                          "--interface", "plant=me")
    assert code == 2, err
    assert "argument --interface: plant=me" in err and "no Model Exchange interface" in err and "PythonFMU" in err, err
    code, err = _simulate(capsys, _with_implementation(tmp_path, "ModelExchange"), "--fmu-dir", python_fmu_dir,
                          "--output-file", tmp_path / "out.csv")
    assert code == 1 and "no Model Exchange interface" in err, err  # the system file's fault: a failed run
    assert not (tmp_path / "out.csv").exists()


def test_the_clocked_schedules_refuse_me_components(native_dirs):
    system, _ = _loop(native_dirs[3])
    with pytest.raises(SystemDefinitionError, match="run as Model Exchange, which the clocked schedules do not drive"):
        Master(system, "clocked", interfaces={"plant": "me"})


UNSTABLE = ["--start-values", "controller.Kp", "3e8", "plant.q0", "0.01"]  # the loop overflows after ~636 steps


@pytest.mark.parametrize("version", (2, 3), **VERSION_IDS)
def test_an_fmu_error_under_model_exchange_ends_the_run_as_under_co_simulation(native_dirs, tmp_path, capsys, version):
    ssd, folder = MODELS / f"{LOOP}.ssd", native_dirs[version]
    runs = {"cs": [], "plant-me": ["--interface", "plant=me"],
            "observer-controller-me": ["--interface", "observer=me", "controller=me"]}
    kept = {}
    for name, words in runs.items():
        out = tmp_path / f"{name}.csv"
        code, err = _simulate(capsys, ssd, "--fmu-dir", folder, "--output-file", out, *UNSTABLE, *words, stop_time=0.1)
        assert code == 1, err
        assert "error: component 'plant': " in err and "returned Error at t = 0.0635" in err, err
        assert "finite" in err and f"636 rows recorded before the failure are in {tmp_path / (name + '_failed.csv')}" in err
        kept[name] = (tmp_path / f"{name}_failed.csv").read_bytes()
    assert kept["plant-me"] == kept["cs"] and kept["observer-controller-me"] == kept["cs"]  # nothing computed lost
