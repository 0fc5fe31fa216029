"""Open-loop replay: each FMU driven through fmpy gives what the core computes (docs/design.md section 5, item 2).

Observers get recorded measurement sequences ``q(k)``, ``qd(k)``, ``u(k-1)`` step by step and through
``fmpy.simulate_fmu`` with an input signal; the plant and the controller are compared likewise.
"""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv, write_csv

from fmu_helpers import OBSERVERS, TS, core_observer, core_plant, recorded_sequence
from hpdob_fmu.core.fmu_records import run_core
from hpdob_fmu.verification.matrix import REPLAY_PARAMETERS

PARAMETERS = REPLAY_PARAMETERS  # non-default gains and start, as in hpdob-fmu verify


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_step_by_step_matches_core(name, open_fmu):
    seq = recorded_sequence()
    expected = core_observer(name, seq, **PARAMETERS[name])
    fmu = open_fmu(name)
    assert fmu.initialize(**PARAMETERS[name]) == 0
    outputs = list(expected)
    got = {o: [] for o in outputs}
    for k in range(len(seq["q"])):
        assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], u=seq["u"][k]) == 0, fmu.messages()
        for o, value in zip(outputs, fmu.get(*outputs)):
            got[o].append(value)
    for o in outputs:
        np.testing.assert_allclose(got[o], expected[o], rtol=1e-12, atol=1e-15, err_msg=o)
    assert np.ptp(expected["tau_hat"]) > 0.1  # a sequence that exercises the observer


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_outputs_before_first_step_are_the_start_values(name, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize(tau_hat_start=0.25, q=0.3, qd=-1.0) == 0
    expected = {"tau_hat": 0.25, "tau_hat_p": 0.25, "delta_hat": 0.0}
    names = [unknown.variable.name for unknown in fmu.description.outputs]
    assert fmu.get(*names) == [expected[n] for n in names]


@pytest.mark.parametrize("name", OBSERVERS)
def test_observer_through_simulate_fmu_with_input_file_matches_core(name, fmu_paths, tmp_path):
    seq = recorded_sequence(n=200)
    expected = core_observer(name, seq, **PARAMETERS[name])
    n = len(seq["q"])
    signals = np.zeros(n, dtype=[("time", float), ("q", float), ("qd", float), ("u", float)])
    signals["time"] = np.arange(n) * TS
    for column in ("q", "qd", "u"):
        signals[column] = seq[column]
    write_csv(tmp_path / "input.csv", signals)
    result = simulate_fmu(str(fmu_paths[name]), start_values=PARAMETERS[name], input=read_csv(tmp_path / "input.csv"),
                          stop_time=(n - 1) * TS, output_interval=TS)
    # the row at t_(k+1) holds the outputs of the doStep at t_k, i.e. sample k
    np.testing.assert_allclose(result["time"], np.arange(n) * TS, rtol=1e-12)
    for o in expected:
        np.testing.assert_allclose(result[o][1:], expected[o][:-1], rtol=1e-12, atol=1e-15, err_msg=o)


def test_plant_step_by_step_matches_core(open_fmu):
    parameters = {"coulomb": 0.1, "gravity": 0.4, "step_load": 0.2, "step_time": 0.05, "q0": 0.2,
                  "periodic_amplitude": 0.3, "periodic_frequency": 5.0, "encoder_counts": 4096,
                  "velocity_noise": 0.01, "seed": 7}
    h, steps = 2.5e-3, 80
    expected = core_plant(steps, h, u=0.3, tau_in=0.05, **parameters)
    fmu = open_fmu("ServoPlant")
    assert fmu.initialize(tau_in=0.05, **parameters) == 0
    rows = [fmu.get("q", "qd", "u_applied", "tau_d")]
    for k in range(steps):
        assert fmu.step(k * h, h, u=0.3) == 0, fmu.messages()
        rows.append(fmu.get("q", "qd", "u_applied", "tau_d"))
    np.testing.assert_allclose(np.array(rows), expected, rtol=1e-12, atol=1e-15)


def test_plant_accepts_variable_steps(open_fmu):
    fmu = open_fmu("ServoPlant")
    assert fmu.initialize() == 0
    t = 0.0
    for h in (1e-4, 3e-3, 0.01, 2e-5):
        assert fmu.step(t, h, u=1.0) == 0, fmu.messages()
        t += h
    q, qd, u_applied, _ = fmu.get("q", "qd", "u_applied", "tau_d")
    assert q > 0 and qd > 0 and u_applied == 1.0


@pytest.mark.parametrize("use_dob", [True, False], ids=["use_dob", "no_dob"])
def test_controller_matches_core(use_dob, open_fmu):
    parameters = {"Kp": 80.0, "Kd": 12.0, "use_dob": use_dob, "t_track": 0.01, "blend_time": 0.02,
                  "track_frequency": 20.0}
    seq = recorded_sequence(n=400)
    tau_hat = [0.01 * k for k in range(len(seq["q"]))]
    expected = run_core("PDController", parameters, {"q": seq["q"], "qd": seq["qd"], "tau_hat": tau_hat}).outputs
    fmu = open_fmu("PDController")
    assert fmu.initialize(**parameters) == 0
    for k in range(len(seq["q"])):
        assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], tau_hat=tau_hat[k]) == 0
        outputs = ("u", "q_ref", "qd_ref")
        np.testing.assert_allclose(fmu.get(*outputs), [expected[o][k + 1] for o in outputs], rtol=1e-12)
