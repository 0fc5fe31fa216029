"""The adapter from FMU parameter values to core records, and the core run of one FMU.

The expected records are built here by calling the ``make_*`` validators with the values spelled
out, so a swapped or forgotten field in :func:`params_from_values` shows (it is the one mapping the
slaves, the reference loop and the tests share).
"""

import math

import pytest

from hpdob_fmu.core import controller, observers, plant
from hpdob_fmu.core.errors import NonFiniteError, ParameterError
from hpdob_fmu.core.fmu_records import parameter_values, params_from_values, run_core
from hpdob_fmu.core.parameters import DEFAULTS


def test_observer_records_take_each_gain_from_its_own_parameter():
    dob = params_from_values("ConventionalDOb", {"Jn": 0.3, "bn": 0.01, "Ts": 2e-4, "g": 0.4})
    assert dob == observers.make_observer_params(0.3, 0.01, 2e-4, g_o=0.4)
    hpdob = params_from_values("HPDOb2", {"Jn": 0.3, "bn": 0.01, "Ts": 2e-4, "g_p": 0.4, "g_o": 0.2})
    assert hpdob == observers.make_observer_params(0.3, 0.01, 2e-4, g_o=0.2, g_p=0.4, order=2)
    assert (hpdob.order, hpdob.g_o, hpdob.g_p) == (2, 0.2, 0.4)


def test_plant_record_and_sensor_take_every_field():
    values = {"J": 0.2, "b": 0.03, "n_substeps": 5, "coulomb": 0.1, "coulomb_velocity": 0.02, "gravity": 0.3,
              "periodic_amplitude": 0.4, "periodic_frequency": 2.5, "periodic_phase": 0.6, "step_load": 0.7,
              "step_time": 0.8, "encoder_counts": 4096, "velocity_noise": 1e-3, "seed": 9}
    got = params_from_values("ServoPlant", values)
    disturbance = plant.DisturbanceParams(coulomb=0.1, coulomb_velocity=0.02, gravity=0.3, periodic_amplitude=0.4,
                                          periodic_frequency=2.5, periodic_phase=0.6, step_load=0.7, step_time=0.8)
    assert got == (plant.make_plant_params(0.2, 0.03, disturbance, 5), plant.make_sensor_params(4096, 1e-3, 9))


def test_controller_record_takes_every_field():
    values = {"Kp": 50.0, "Kd": 7.0, "Jn": 0.3, "bn": 0.01, "Ts": 2e-4, "use_dob": False, "q_set": 0.2,
              "t_track": 0.5, "track_amplitude": 0.3, "track_frequency": 4.0, "blend_time": 0.25}
    reference = controller.ReferenceParams(q_set=0.2, t_track=0.5, track_amplitude=0.3, track_frequency=4.0,
                                           blend_time=0.25)
    assert params_from_values("PDController", values) == controller.make_controller_params(
        50.0, 7.0, 0.3, 0.01, 2e-4, False, reference)


def test_missing_values_are_the_declared_defaults_and_unknown_names_are_refused():
    values = parameter_values("HPDOb1", {"g_o": 0.3, "q": 1.0})  # an input is ignored, as in a parameter set
    assert values == {"Jn": DEFAULTS["Jn"], "bn": DEFAULTS["bn"], "Ts": DEFAULTS["Ts"], "g_p": DEFAULTS["g_p"],
                      "g_o": 0.3, "tau_hat_start": DEFAULTS["tau_hat_start"]}
    with pytest.raises(ParameterError, match="ConventionalDOb has no parameter 'g_o'"):
        params_from_values("ConventionalDOb", {"g_o": 0.3})


def test_values_that_overflow_the_coefficients_are_refused():
    with pytest.raises(ParameterError, match=r"give non-finite coefficients .*: their magnitudes overflow"):
        params_from_values("ConventionalDOb", {"Ts": 1e300})
    with pytest.raises(ParameterError, match=r"coulomb_velocity = 5e-324 must be >= .*: its inverse would overflow"):
        params_from_values("ServoPlant", {"coulomb_velocity": 5e-324})


def test_observer_start_refuses_a_state_that_overflows():
    p = params_from_values("HPDOb1", {})
    with pytest.raises(NonFiniteError, match=r"sample 0: the observer state is not finite .* q = 1e\+308"):
        observers.start(p, 1e308, 0.0)
    assert math.isfinite(observers.start(p, 1e300, 0.0).z)


def test_run_core_rows_follow_the_fmu_timing():
    inputs = {"q": [0.0, 1e-4, 3e-4], "qd": [0.0, 1.0, 2.0], "u": [0.0, 0.5, 0.5]}
    run = run_core("HPDOb1", {"tau_hat_start": 0.25}, inputs)
    assert len(run.outputs["tau_hat"]) == 4  # after initialisation, then one row per doStep
    assert run.outputs["tau_hat"][0] == run.outputs["tau_hat"][1] == 0.25  # the preview is sample 0
    assert run.state.k == 2 and run.outputs["tau_hat"][-1] == run.state.tau_hat
    plant_run = run_core("ServoPlant", {}, {"u": [0.0, 0.0], "tau_in": [0.125, 0.25]}, step_size=1e-3)
    assert plant_run.outputs["tau_d"] == [0.125, 0.125, 0.25]  # tau_in of row k is held over step k
    assert plant_run.outputs["u_applied"] == [0.0, 0.0, 0.0]
    with pytest.raises(ParameterError, match="step_size"):
        run_core("ServoPlant", {}, {"u": [0.0]})
    pd = run_core("PDController", {"use_dob": False}, {"q": [0.0], "qd": [0.0], "tau_hat": [5.0]})
    assert pd.outputs["u"] == [0.0, DEFAULTS["Jn"] * DEFAULTS["Kp"] * DEFAULTS["q_set"]]
