"""The monolithic reference obeys the schedule semantics of docs/design.md section 4, row by row."""

import numpy as np
import pytest

from hpdob_fmu.core.controller import control, make_controller_params
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.core.observers import make_observer_params
from hpdob_fmu.core.plant import DisturbanceParams, SensorParams, make_plant_params
from hpdob_fmu.estimation.offline import estimate
from hpdob_fmu.loop.monolithic import LoopConfig, simulate

DISTURBANCE = DisturbanceParams(coulomb=0.3, gravity=0.5, periodic_amplitude=0.2, periodic_frequency=2.0,
                                step_load=0.5, step_time=0.05)
N = 1500


def _config(order, Jn=0.125, sensor=SensorParams()):
    plant = make_plant_params(0.125, 0.045, DISTURBANCE)
    controller = make_controller_params(100.0, 10.0, Jn, 0.045, 1e-4, use_dob=order is not None)
    observer = None if order is None else make_observer_params(Jn, 0.045, 1e-4, 0.15, 0.15, order)
    return LoopConfig(plant, controller, observer, sensor=sensor)


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("order", [0, 1, 2], ids=["dob", "hpdob1", "hpdob2"])
def test_observer_sees_only_plant_measurements(order, schedule):
    """Whatever the schedule, the estimate read at t_k+1 is the core's tau_hat(k) on the measurements."""
    config = _config(order, Jn=0.2)
    rows = simulate(config, N, schedule)
    est, _ = estimate(config.observer, rows["q"][:-1], rows["qd"][:-1], rows["u_applied"][:-1])
    for field in ("tau_hat", "tau_hat_p", "delta_hat"):
        expected = getattr(est, field)
        scale = max(np.max(np.abs(expected)), 1e-300)
        np.testing.assert_allclose(rows[field][1:], expected, rtol=0, atol=1e-12 * scale)


def test_rows_are_communication_points():
    rows = simulate(_config(1), N)
    assert len(rows) == N + 1
    np.testing.assert_array_equal(rows["time"], np.arange(N + 1) * 1e-4)


def test_gauss_seidel_plant_holds_the_torque_computed_at_the_same_point():
    rows = simulate(_config(2), N, "gauss-seidel")
    np.testing.assert_array_equal(rows["u_applied"], rows["u"])


def test_jacobi_plant_holds_the_torque_of_the_point_before():
    rows = simulate(_config(2), N, "jacobi")
    np.testing.assert_array_equal(rows["u_applied"][1:], rows["u"][:-1])
    assert rows["u_applied"][0] == 0.0 == rows["u"][0]


def test_gauss_seidel_controller_uses_this_samples_estimate():
    """u(k) = law(k, x(k), tau_hat(k)): zero delay; both outputs appear in row k+1."""
    config = _config(1)
    rows = simulate(config, N, "gauss-seidel")
    for k in (0, 1, 2, 700, N - 1):
        u, q_ref, _ = control(config.controller, k, rows["q"][k], rows["qd"][k], rows["tau_hat"][k + 1])
        assert rows["u"][k + 1] == u and rows["q_ref"][k + 1] == q_ref


def test_jacobi_adds_one_sample_per_discrete_component():
    """u(k) = law(k, x(k), tau_hat(k-1)) and the plant holds it over [t_k+1, t_k+2]."""
    config = _config(1)
    rows = simulate(config, N, "jacobi")
    for k in (0, 1, 2, 700, N - 1):
        u, _, _ = control(config.controller, k, rows["q"][k], rows["qd"][k], rows["tau_hat"][k])
        assert rows["u"][k + 1] == u


def test_pd_only_loop_has_no_estimate():
    rows = simulate(_config(None), N)
    assert not np.any(rows["tau_hat"]) and np.all(np.isfinite(rows["q"]))


def test_sensor_model_changes_only_the_measurements_seed_reproducible():
    sensor = SensorParams(encoder_counts=4096, velocity_noise=1e-3, seed=7)
    a = simulate(_config(2, sensor=sensor), N)
    b = simulate(_config(2, sensor=sensor), N)
    np.testing.assert_array_equal(a, b)
    resolution = 2 * np.pi / 4096
    np.testing.assert_allclose(np.round(a["q"] / resolution) * resolution, a["q"], atol=1e-15)
    assert np.max(np.abs(a["qd"] - a["qd_true"])) > 0


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
def test_decimation_keeps_every_nth_row(schedule):
    full = simulate(_config(2), N, schedule)
    np.testing.assert_array_equal(simulate(_config(2), N, schedule, decimation=7), full[::7])
    assert len(full[::7]) == N // 7 + 1


@pytest.mark.parametrize(
    "kwargs, fragment",
    [(dict(schedule="parallel"), "schedule = 'parallel'"), (dict(n_steps=0), "n_steps = 0"),
     (dict(decimation=0), "decimation = 0")],
    ids=["schedule", "n_steps", "decimation"],
)
def test_bad_arguments(kwargs, fragment):
    arguments = dict(n_steps=10)
    arguments.update(kwargs)
    with pytest.raises(ParameterError, match=fragment):
        simulate(_config(0), **arguments)
