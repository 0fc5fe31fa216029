"""docs/design.md section 5, items 3 and 4 (fmpy part): the co-simulation equals the monolithic reference.

Every output of every component, at every communication point, over one second with the
nonlinear disturbances on, bit for bit: the FMUs call the same core functions as the reference,
so any difference is a scheduling or plumbing error.
"""

import numpy as np
import pytest

from hpdob_fmu.loop.configurations import BY_KEY, CONFIGURATIONS, loop_config
from hpdob_fmu.cosim.master import Master
from hpdob_fmu.loop.monolithic import MASTER_COLUMNS, simulate

KEYS = [c.key for c in CONFIGURATIONS]
JACOBI_STABLE_JN = 0.25  # Jn/J = 2: every configuration is stable under Jacobi (analysis)


def _compare(result, reference):
    assert len(result) == len(reference)
    np.testing.assert_array_equal(result["time"], reference["time"])
    compared = 0
    for column, field in MASTER_COLUMNS.items():
        if column in result.dtype.names:
            np.testing.assert_array_equal(result[column], reference[field], err_msg=column)
            compared += 1
    assert compared >= 7
    assert np.all(np.isfinite(result["plant.q"]))


@pytest.mark.parametrize("key", KEYS)
def test_gauss_seidel_equals_zero_delay_reference(system, key):
    result = Master(system(key), schedule="gauss-seidel").run(stop_time=1.0)
    _compare(result, simulate(loop_config(BY_KEY[key]), 10_000, "gauss-seidel"))


@pytest.mark.parametrize("key", KEYS)
def test_jacobi_equals_delayed_reference(system, key):
    overrides = {"controller.Jn": JACOBI_STABLE_JN}
    if "observer" in [c.name for c in system(key).components]:
        overrides["observer.Jn"] = JACOBI_STABLE_JN
    result = Master(system(key), schedule="jacobi", start_values=overrides).run(stop_time=1.0)
    _compare(result, simulate(loop_config(BY_KEY[key], Jn=JACOBI_STABLE_JN), 10_000, "jacobi"))


def test_default_gauss_seidel_order_is_observer_controller_plant(system):
    order = [c.component.name for c in Master(system("hpdob1_g0.15")).plan.components]
    assert order == ["observer", "controller", "plant"]
    assert [c.component.name for c in Master(system("pd")).plan.components] == ["controller", "plant"]


def test_output_interval_decimates_and_record_selects(system):
    master = Master(system("dob_g0.15"))
    full = master.run(stop_time=0.05)
    some = master.run(stop_time=0.05, output_interval=1e-3, record=["plant.q", "observer.tau_hat"])
    assert some.dtype.names == ("time", "plant.q", "observer.tau_hat")
    np.testing.assert_array_equal(some["plant.q"], full["plant.q"][::10])
    np.testing.assert_allclose(some["time"], np.arange(51) * 1e-3, rtol=0, atol=1e-15)


def test_timing_option_with_the_masters_own_times_changes_nothing(system):
    master = Master(system("hpdob1_g0.15"))
    plain = master.run(stop_time=0.05)
    points = [k * 1e-4 for k in range(501)]
    timed = master.run(timing=(points, [1e-4] * 500))
    np.testing.assert_array_equal(timed, plain)


def test_timing_option_checks_its_lengths(system):
    from hpdob_fmu.core.errors import SystemDefinitionError

    with pytest.raises(SystemDefinitionError, match="3 points need 2 steps, got 3"):
        Master(system("pd")).run(timing=([0.0, 1e-4, 2e-4], [1e-4] * 3))
