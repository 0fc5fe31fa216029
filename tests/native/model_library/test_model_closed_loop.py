"""Every configuration in models/ as a closed loop of C model calls against the Python reference, bit for bit.

``hpdob_test_closed_loop`` (tests/native/model_library/model_entry.c) makes the calls of
``hpdob_fmu.loop.monolithic.simulate`` with the C library: plant + sensor, observer, PD controller, under
both schedules.  Every recorded field (measured and true q, qd, u_applied, tau_d, tau_hat,
tau_hat_p, delta_hat, u, q_ref, qd_ref) must be equal to the last bit.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np
import pytest

from hpdob_fmu.loop import monolithic
from hpdob_fmu.core import controller, errors, observers
from hpdob_fmu.core.schedules import SCHEDULES
from hpdob_fmu.paper import scenario

from . import model_lib as cm

N_STEPS = 35_000  # 3.5 s at 1e-4 s: the load step at 1 s, tracking from 2 s, the blend ends at 3 s
SENSOR = dict(encoder_counts=4096, velocity_noise=0.01, seed=11)
CONFIGURATIONS = {c.key: c for c in scenario.CONFIGURATIONS}


def test_every_model_file_has_a_configuration():
    assert sorted(p.stem for p in (cm.REPO / "models").glob("*.ssd")) == sorted(CONFIGURATIONS)


@functools.lru_cache(maxsize=None)
def python_rows(key: str, schedule: str):
    """The Python reference of configuration ``key`` with the sensor on (shared by the gcc and zig
    tests), or the (class, message) of its refusal."""
    try:
        return monolithic.simulate(scenario.loop_config(CONFIGURATIONS[key], sensor=SENSOR), N_STEPS, schedule)
    except errors.HpdobError as exc:
        return type(exc).__name__, str(exc)


def c_structs(lib, config: monolithic.LoopConfig):
    """The C parameters of a Python LoopConfig, built (and checked) by the C make_* functions."""
    why = cm.Reason()
    pl, c, r = config.plant, config.controller, config.controller.reference
    d = cm.DisturbanceParams(*pl.disturbance)
    plant = cm.PlantParams()
    assert lib.hpdob_make_plant_params(pl.J, pl.b, ctypes.byref(d), pl.n_substeps, ctypes.byref(plant), None) == 0
    sensor = cm.SensorParams()
    assert lib.hpdob_make_sensor_params(*config.sensor, ctypes.byref(sensor), None) == 0
    pd = cm.ControllerParams()
    assert lib.hpdob_make_controller_params(c.Kp, c.Kd, c.Jn, c.bn, c.Ts, int(c.use_dob), ctypes.byref(cm.ReferenceParams(*r)),
                                            ctypes.byref(pd), ctypes.byref(why)) == 0, cm.text(why)
    observer = None
    if config.observer is not None:
        o = config.observer
        observer = cm.ObserverParams()
        assert lib.hpdob_make_observer_params(o.Jn, o.bn, o.Ts, o.g_o, o.g_p, o.order, ctypes.byref(observer),
                                              ctypes.byref(why)) == 0, cm.text(why)
    return plant, sensor, pd, observer


def c_simulate(lib, config: monolithic.LoopConfig, n_steps: int, schedule: str):
    plant, sensor, controller, observer = c_structs(lib, config)
    rows = np.zeros(n_steps + 1, dtype=[(f, float) for f in monolithic.FIELDS])
    why = cm.Reason()
    status = lib.hpdob_test_closed_loop(
        ctypes.byref(plant), ctypes.byref(sensor), ctypes.byref(controller),
        ctypes.byref(observer) if observer is not None else None, config.q0, config.qd0, config.tau_in,
        config.tau_hat_start, n_steps, schedule == "gauss-seidel",
        rows.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), ctypes.byref(why))
    return rows, cm.c_refusal(status, why)


@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("key", sorted(CONFIGURATIONS))
def test_closed_loop_of_every_configuration_equals_the_python_reference(model_lib, key, schedule):
    rows, refused = c_simulate(model_lib, scenario.loop_config(CONFIGURATIONS[key], sensor=SENSOR), N_STEPS, schedule)
    expected = python_rows(key, schedule)
    if isinstance(expected, tuple):  # a loop that diverges must be refused at the same point, alike
        assert refused == expected
        return
    assert refused == (None, None)
    differing = [f for f in monolithic.FIELDS if rows[f].tobytes() != expected[f].tobytes()]
    assert differing == []
    assert np.ptp(expected["q_ref"]) > 0.5 and np.ptp(expected["tau_d"]) > 0.1  # every phase is reached


@pytest.mark.parametrize("key", [k for k, c in sorted(CONFIGURATIONS.items()) if c.observer_order is not None])
def test_stable_jacobi_loop_with_an_observer_equals_the_python_reference(model_lib, key):
    """Jn / J = 2, where the Jacobi loop with its extra delays is stable (the benchmarks' setting)."""
    config = scenario.loop_config(CONFIGURATIONS[key], sensor=SENSOR)
    c, o = config.controller, config.observer
    config = config._replace(
        controller=controller.make_controller_params(c.Kp, c.Kd, 0.25, c.bn, c.Ts, c.use_dob, c.reference),
        observer=observers.make_observer_params(0.25, o.bn, o.Ts, o.g_o, o.g_p, o.order))
    rows, refused = c_simulate(model_lib, config, N_STEPS, "jacobi")
    expected = monolithic.simulate(config, N_STEPS, "jacobi")
    assert refused == (None, None)
    assert [f for f in monolithic.FIELDS if rows[f].tobytes() != expected[f].tobytes()] == []


@pytest.fixture(scope="module")
def zig_model_lib(tmp_path_factory):
    """The same library built by ``python -m ziglang cc`` (clang), the toolchain where there is no cc."""
    zig = cm.zig_cc()
    if zig is None:
        pytest.skip("the ziglang package is not installed")
    return cm.build_and_load(zig, tmp_path_factory.mktemp("native_model_zig"))


@pytest.mark.parametrize("key", sorted(CONFIGURATIONS))
def test_the_zig_built_library_gives_the_same_bits(zig_model_lib, key):
    rows, refused = c_simulate(zig_model_lib, scenario.loop_config(CONFIGURATIONS[key], sensor=SENSOR), N_STEPS,
                               "gauss-seidel")
    expected = python_rows(key, "gauss-seidel")
    assert refused == (None, None)
    assert [f for f in monolithic.FIELDS if rows[f].tobytes() != expected[f].tobytes()] == []
