"""Co-simulation checks a user writes for HPDOb2 in front of their own servo (the hpdob-fmu pytest plugin).

The plugin builds the FMUs once per session (or takes ``--hpdob-fmu-dir DIR``); ``hpdob_cosim``
runs a configuration or an SSP system with the FMPy master, ``hpdob_monolithic`` the monolithic
loop with the same parameter values.
"""

import numpy as np

from hpdob_fmu.cosim.results import write_result
from hpdob_fmu.testing import assert_matches, assert_within_band

MY_SERVO = {"plant.J": 0.2, "plant.b": 0.06, "controller.Jn": 0.9, "observer.Jn": 0.9}  # Jn/J = 4.5 as in the paper
STOP = 0.2  # s: 2000 steps of Ts = 0.1 ms


def test_hpdob2_cosimulation_equals_the_monolithic_loop(hpdob_cosim, hpdob_monolithic):
    result = hpdob_cosim("hpdob2_g0.15", start_values=MY_SERVO, stop_time=STOP)
    assert_matches(result, hpdob_monolithic("hpdob2_g0.15", start_values=MY_SERVO, stop_time=STOP))


def test_jacobi_schedule_within_a_tolerance_of_the_monolithic_loop(hpdob_cosim, hpdob_monolithic):
    result = hpdob_cosim("hpdob2_g0.15", start_values=MY_SERVO, schedule="jacobi", stop_time=STOP)
    expected = hpdob_monolithic("hpdob2_g0.15", start_values=MY_SERVO, schedule="jacobi", stop_time=STOP)
    assert_matches(result, expected, rtol=1e-12, atol=1e-15, columns=["plant.q", "observer.tau_hat", "controller.u"])


def test_cosimulation_stays_in_the_cross_check_band_of_a_recorded_result(hpdob_cosim, hpdob_monolithic, tmp_path):
    recorded = tmp_path / "recorded.csv"  # e.g. a result recorded from another tool, kept in the repository
    write_result(recorded, hpdob_monolithic("hpdob2_g0.15", start_values=MY_SERVO, stop_time=STOP))
    assert_within_band(hpdob_cosim("hpdob2_g0.15", start_values=MY_SERVO, stop_time=STOP), recorded)


def test_hpdob2_estimates_the_disturbance_of_my_servo_better_than_the_dob(hpdob_cosim):
    def late_error(key):  # after the observer's transient, relative to the disturbance's peak
        result = hpdob_cosim(key, start_values=MY_SERVO, stop_time=STOP)
        late = result["time"] > STOP / 2
        error = result["observer.tau_hat"][late] - result["plant.tau_d"][late]
        return np.max(np.abs(error)) / np.max(np.abs(result["plant.tau_d"]))

    hpdob2, dob = late_error("hpdob2_g0.15"), late_error("dob_g0.15")
    assert hpdob2 < 2e-3 and hpdob2 < dob / 4
