"""Open-loop replay: each native FMU, FMI 2.0 and 3.0, driven through fmpy gives what the Python
core computes, bit for bit (the C library mirrors the core operation for operation; Python's math
and the C code call the same libm)."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from native_helpers import VERSIONS, fmu_helpers
from hpdob_fmu.core import controller, fmu_variables

TS = fmu_helpers.TS
PARAMETERS = {
    "ConventionalDOb": {"g": 0.3, "tau_hat_start": 0.05},
    "HPDOb1": {"g_p": 0.4, "g_o": 0.2, "tau_hat_start": 0.05},
    "HPDOb2": {"g_p": 0.25, "g_o": 0.35, "tau_hat_start": -0.02},
}
PLANT = {"coulomb": 0.1, "gravity": 0.4, "step_load": 0.2, "step_time": 0.05, "q0": 0.2, "periodic_amplitude": 0.3,
         "periodic_frequency": 5.0, "encoder_counts": 4096, "velocity_noise": 0.01, "seed": 7}


def bits(values) -> bytes:
    return np.asarray(values, dtype=float).tobytes()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", fmu_helpers.OBSERVERS)
def test_observer_step_by_step_equals_core_bit_for_bit(open_native, version, name):
    seq = fmu_helpers.recorded_sequence()
    expected = fmu_helpers.core_observer(name, seq, **PARAMETERS[name])
    fmu = open_native(version, name)
    assert fmu.initialize(**PARAMETERS[name], q=seq["q"][0], qd=seq["qd"][0]) == 0, fmu.messages()
    before = dict(zip(expected, fmu.get(*expected)))
    got = {o: [] for o in expected}
    for k in range(len(seq["q"])):
        assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], u=seq["u"][k]) == 0, fmu.messages()
        for o, value in zip(expected, fmu.get(*expected)):
            got[o].append(value)
    for o in expected:
        assert bits(got[o]) == bits(expected[o]), o
        assert before[o] == expected[o][0]  # before the first step: the preview of sample 0
    assert np.ptp(expected["tau_hat"]) > 0.1


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_step_by_step_with_every_disturbance_and_the_sensor_equals_core(open_native, version):
    h, steps = 2.5e-3, 80
    expected = fmu_helpers.core_plant(steps, h, u=0.3, tau_in=0.05, **PLANT)
    fmu = open_native(version, "ServoPlant")
    assert fmu.initialize(tau_in=0.05, **PLANT) == 0, fmu.messages()
    rows = [fmu.get("q", "qd", "u_applied", "tau_d")]
    for k in range(steps):
        assert fmu.step(k * h, h, u=0.3) == 0, fmu.messages()
        rows.append(fmu.get("q", "qd", "u_applied", "tau_d"))
    assert bits(rows) == bits(expected)
    assert np.ptp(expected[:, 1]) > 0.01  # noise and motion on


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("use_dob", [True, False], ids=["use_dob", "no_dob"])
def test_controller_equals_core(open_native, version, use_dob):
    parameters = {"Kp": 80.0, "Kd": 12.0, "use_dob": use_dob, "t_track": 0.01, "blend_time": 0.02,
                  "track_frequency": 20.0}
    values = {v.name: v.start for v in fmu_variables.FMUS["PDController"].variables if v.causality == "parameter"}
    values.update(parameters)
    reference = controller.ReferenceParams(**{f: values[f] for f in controller.ReferenceParams._fields})
    c = controller.make_controller_params(values["Kp"], values["Kd"], values["Jn"], values["bn"], values["Ts"],
                                          use_dob, reference)
    seq = fmu_helpers.recorded_sequence(n=400)
    fmu = open_native(version, "PDController")
    assert fmu.initialize(**parameters) == 0
    assert fmu.get("u", "q_ref", "qd_ref") == [0.0, *controller.reference(reference, 0.0)[:2]]
    got, expected = [], []
    for k in range(len(seq["q"])):
        tau_hat = 0.01 * k
        assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], tau_hat=tau_hat) == 0
        got.append(fmu.get("u", "q_ref", "qd_ref"))
        expected.append(controller.control(c, k, seq["q"][k], seq["qd"][k], tau_hat))
    assert bits(got) == bits(expected)


@pytest.mark.parametrize("name", fmu_helpers.OBSERVERS + ("PDController",))
def test_simulate_fmu_gives_the_same_bits_for_both_versions_and_the_pythonfmu_flavour(native_paths, python_fmu_dir,
                                                                                      name):
    inputs = [v.name for v in fmu_variables.FMUS[name].variables if v.causality == "input"]
    t = np.arange(301) * TS
    signals = np.zeros(len(t), dtype=[("time", float)] + [(i, float) for i in inputs])
    signals["time"] = t
    for j, i in enumerate(inputs):
        signals[i] = 0.2 * (j + 1) * np.sin(2 * np.pi * 50 * t + j)
    results = [simulate_fmu(str(path), input=signals, stop_time=t[-1], output_interval=TS)
               for path in (native_paths[2][name], native_paths[3][name], python_fmu_dir / f"{name}.fmu")]
    names = results[2].dtype.names
    for result in results[:2]:
        assert all(result[n].tobytes() == results[2][n].tobytes() for n in names)
