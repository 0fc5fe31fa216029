"""Plant, sensor, controller and sampled plant of the C model library against the Python core, bit for bit."""

from __future__ import annotations

import ctypes
import math
import random

import numpy as np
import pytest

from hpdob_fmu.core import controller, plant, sampled_plant

from . import model_lib as cm

D = ctypes.c_double
ALL_TERMS = dict(coulomb=0.1, coulomb_velocity=0.01, gravity=0.3, periodic_amplitude=0.2,
                 periodic_frequency=2.0, periodic_phase=0.4, step_load=0.15, step_time=0.05037)






def c_plant(lib, J, b, disturbance: dict, n_substeps) -> cm.PlantParams:
    d = cm.DisturbanceParams(*(disturbance.get(f, getattr(plant.DisturbanceParams(), f)) for f in cm.DISTURBANCE_FIELDS))
    p, why = cm.PlantParams(), cm.Reason()
    assert lib.hpdob_make_plant_params(J, b, ctypes.byref(d), n_substeps, ctypes.byref(p), ctypes.byref(why)) == 0
    return p


def c_sensor(lib, counts, noise, seed) -> cm.SensorParams:
    s = cm.SensorParams()
    assert lib.hpdob_make_sensor_params(counts, noise, seed, ctypes.byref(s), None) == 0
    return s


def sample_bits(s) -> list[bytes]:
    return [cm.bits(getattr(s, f)) for f in cm.PLANT_SAMPLE_FIELDS]


STEP_TIMES = {"inside a step": 0.05037, "on a point": 0.05, "within tolerance of a point": 0.05 + 1e-12,
              "just outside the tolerance": 0.05 + 1e-8, "at the start": 0.0}


@pytest.mark.parametrize("n_substeps", [1, 2, 4])
@pytest.mark.parametrize("h", [1e-4, 1e-3])
@pytest.mark.parametrize("step_time", list(STEP_TIMES.values()), ids=list(STEP_TIMES))
def test_sampled_plant_run_equals_python(model_lib, n_substeps, h, step_time):
    """Every disturbance term, the sensor on, steps crossing step_time; u and tau_in vary."""
    disturbance = dict(ALL_TERMS, step_time=step_time)
    p = c_plant(model_lib, 0.125, 0.045, disturbance, n_substeps)
    sensor = c_sensor(model_lib, 4096, 0.01, 7)
    rng = cm.Rng()
    model_lib.hpdob_make_rng(ctypes.byref(sensor), ctypes.byref(rng))
    py_p = plant.make_plant_params(0.125, 0.045, plant.DisturbanceParams(**disturbance), n_substeps)
    py_sensor = plant.make_sensor_params(4096, 0.01, 7)
    py_rng = plant.make_rng(py_sensor)
    s, why = cm.PlantSample(), cm.Reason()
    assert model_lib.hpdob_plant_start(ctypes.byref(p), ctypes.byref(sensor), ctypes.byref(rng), 0.0, 0.2, -0.5,
                                       0.01, ctypes.byref(s), ctypes.byref(why)) == 0
    py_s = sampled_plant.plant_start(py_p, py_sensor, py_rng, 0.0, 0.2, -0.5, 0.01)
    assert sample_bits(s) == sample_bits(py_s)
    inputs = np.random.default_rng(3).normal(0.0, 1.0, (2, 200)).tolist()
    mismatches = []
    for k in range(200):
        t = k * h
        u, tau_in = 2.0 * inputs[0][k], 0.05 * inputs[1][k]
        status = model_lib.hpdob_plant_step(ctypes.byref(p), ctypes.byref(sensor), ctypes.byref(rng), ctypes.byref(s),
                                            t, h, u, tau_in, ctypes.byref(s), ctypes.byref(why))
        assert status == 0, cm.text(why)
        py_s = sampled_plant.plant_step(py_p, py_sensor, py_rng, py_s, t, h, u, tau_in)
        if sample_bits(s) != sample_bits(py_s):
            mismatches.append(k)
    assert mismatches == []
    assert cm.rng_to_python(rng) == py_rng.getstate()


@pytest.mark.parametrize("n_substeps", [1, 3])
def test_advance_with_the_split_equals_python_and_the_load_acts(model_lib, n_substeps):
    """A step containing step_time is split there; the load changes the result (the split is exercised)."""
    p = c_plant(model_lib, 0.125, 0.0, ALL_TERMS, n_substeps)
    py_p = plant.make_plant_params(0.125, 0.0, plant.DisturbanceParams(**ALL_TERMS), n_substeps)
    q1, qd1 = D(), D()
    for t0 in (0.0495, 0.05, 0.05036, 0.050369999, 0.0504):
        assert model_lib.hpdob_advance(ctypes.byref(p), t0, 1e-3, 0.3, 1.0, 0.5, 0.02, ctypes.byref(q1),
                                       ctypes.byref(qd1), None) == 0
        expected = plant.advance(py_p, t0, 1e-3, 0.3, 1.0, 0.5, 0.02)
        assert (cm.bits(q1.value), cm.bits(qd1.value)) == tuple(cm.bits(x) for x in expected)
    no_load = plant.make_plant_params(0.125, 0.0, plant.DisturbanceParams(**dict(ALL_TERMS, step_load=0.0)), n_substeps)
    assert plant.advance(no_load, 0.05, 1e-3, 0.3, 1.0, 0.5, 0.02) != plant.advance(py_p, 0.05, 1e-3, 0.3, 1.0, 0.5, 0.02)


def test_disturbance_torque_and_nominal_disturbance_equal_python(model_lib):
    d = cm.DisturbanceParams(*(ALL_TERMS[f] for f in cm.DISTURBANCE_FIELDS))
    py_d = plant.DisturbanceParams(**ALL_TERMS)
    rng = random.Random(11)
    out = D()
    for _ in range(5_000):
        t, q, qd, tau_in = rng.uniform(0.0, 0.1), rng.uniform(-4.0, 4.0), rng.uniform(-0.05, 0.05), rng.gauss(0, 0.1)
        assert model_lib.hpdob_disturbance_torque(ctypes.byref(d), t, q, qd, tau_in, ctypes.byref(out), None) == 0
        assert cm.bits(out.value) == cm.bits(plant.disturbance_torque(py_d, t, q, qd, tau_in))
        args = (0.125, 0.045, rng.uniform(0.05, 0.2), rng.uniform(0.0, 0.1), qd * 100, rng.gauss(0, 1), out.value)
        assert cm.bits(model_lib.hpdob_nominal_disturbance(*args)) == cm.bits(plant.nominal_disturbance(*args))


@pytest.mark.parametrize("value", [-1.0, 0.0, -0.0, math.nan, math.inf, -math.inf], ids=repr)
@pytest.mark.parametrize("field", ["J", "b", *cm.DISTURBANCE_FIELDS])
def test_plant_parameter_refusals_equal_python(model_lib, field, value):
    values = dict(ALL_TERMS, J=0.125, b=0.045)
    values[field] = value
    disturbance = {f: values[f] for f in cm.DISTURBANCE_FIELDS}
    d = cm.DisturbanceParams(*(disturbance[f] for f in cm.DISTURBANCE_FIELDS))
    why = cm.Reason()
    status = model_lib.hpdob_make_plant_params(values["J"], values["b"], ctypes.byref(d), 2,
                                               ctypes.byref(cm.PlantParams()), ctypes.byref(why))
    expected = cm.python_refusal(plant.make_plant_params, values["J"], values["b"],
                              plant.DisturbanceParams(**disturbance), 2)
    assert cm.c_refusal(status, why) == expected


@pytest.mark.parametrize("counts, noise, seed, n_substeps", [
    (-1, 0.0, 0, 1), (0, -0.1, 0, 1), (0, math.nan, 0, 1), (0, math.inf, 0, 1), (0, 0.0, -5, 1),
    (0, 0.0, 0, 0), (0, 0.0, 0, -3), (2**40, 0.0, 2**40, 7)])
def test_integer_and_sensor_refusals_equal_python(model_lib, counts, noise, seed, n_substeps):
    why = cm.Reason()
    status = model_lib.hpdob_make_sensor_params(counts, noise, seed, ctypes.byref(cm.SensorParams()), ctypes.byref(why))
    assert cm.c_refusal(status, why) == cm.python_refusal(plant.make_sensor_params, counts, noise, seed)
    d = cm.DisturbanceParams(*(getattr(plant.DisturbanceParams(), f) for f in cm.DISTURBANCE_FIELDS))
    status = model_lib.hpdob_make_plant_params(0.125, 0.045, ctypes.byref(d), n_substeps,
                                               ctypes.byref(cm.PlantParams()), ctypes.byref(why))
    assert cm.c_refusal(status, why) == cm.python_refusal(plant.make_plant_params, 0.125, 0.045, plant.DisturbanceParams(),
                                                   n_substeps)


ADVANCE_CASES = {
    "h negative": (0.0, -1e-4, 0.1, 0.2, 0.5, 0.0), "h nan": (0.0, math.nan, 0.1, 0.2, 0.5, 0.0),
    "h zero keeps a nan state": (0.0, 0.0, math.nan, 0.2, 0.5, 0.0),
    "u inf": (0.0, 1e-4, 0.1, 0.2, math.inf, 0.0), "u nan": (0.0, 1e-4, 0.1, 0.2, math.nan, 0.0),
    "tau_in -inf": (0.0, 1e-4, 0.1, 0.2, 0.5, -math.inf), "q inf (math domain)": (0.0, 1e-4, math.inf, 0.2, 0.5, 0.0),
    "qd inf": (0.0, 1e-4, 0.1, math.inf, 0.5, 0.0), "huge step": (0.0, 1e300, 0.1, 0.2, 0.5, 0.0),
    "q huge": (0.0, 1e-4, 1.7e308, 1e308, 0.5, 0.0),
    "q overflows only in stage 4 (math domain, not inf)": (0.0, 2000.0, 1e308, 0.0, 1e300, 0.0), "t inf": (math.inf, 1e-4, 0.1, 0.2, 0.5, 0.0),
}


@pytest.mark.parametrize("args", list(ADVANCE_CASES.values()), ids=list(ADVANCE_CASES))
def test_advance_refusals_equal_python(model_lib, args):
    p = c_plant(model_lib, 0.125, 0.045, ALL_TERMS, 2)
    py_p = plant.make_plant_params(0.125, 0.045, plant.DisturbanceParams(**ALL_TERMS), 2)
    q1, qd1, why = D(7.0), D(7.0), cm.Reason()
    status = model_lib.hpdob_advance(ctypes.byref(p), *args, ctypes.byref(q1), ctypes.byref(qd1), ctypes.byref(why))
    expected = cm.python_refusal(plant.advance, py_p, *args)
    assert cm.c_refusal(status, why) == expected
    if expected[0] is None:
        assert (cm.bits(q1.value), cm.bits(qd1.value)) == tuple(cm.bits(x) for x in plant.advance(py_p, *args))
    else:
        assert (q1.value, qd1.value) == (7.0, 7.0)


def test_a_refused_plant_step_draws_nothing_and_keeps_the_sample(model_lib):
    p = c_plant(model_lib, 0.125, 0.045, ALL_TERMS, 2)
    sensor = c_sensor(model_lib, 0, 0.01, 1)
    rng, s, why = cm.Rng(), cm.PlantSample(), cm.Reason()
    model_lib.hpdob_make_rng(ctypes.byref(sensor), ctypes.byref(rng))
    model_lib.hpdob_plant_start(ctypes.byref(p), ctypes.byref(sensor), ctypes.byref(rng), 0.0, 0.1, 0.0, 0.0,
                                ctypes.byref(s), None)
    rng_before, s_before = bytes(rng), bytes(s)
    status = model_lib.hpdob_plant_step(ctypes.byref(p), ctypes.byref(sensor), ctypes.byref(rng), ctypes.byref(s),
                                        0.0, 1e-4, math.nan, 0.0, ctypes.byref(s), ctypes.byref(why))
    assert (status, bytes(rng), bytes(s)) == (2, rng_before, s_before)
    assert cm.text(why).startswith("plant state (q, qd) = (nan, nan) at t = 0.0001 is not finite")


def test_plant_start_at_an_infinite_position_is_refused_as_python(model_lib):
    p = c_plant(model_lib, 0.125, 0.045, {}, 2)
    sensor = c_sensor(model_lib, 0, 0.0, 0)
    why = cm.Reason()
    status = model_lib.hpdob_plant_start(ctypes.byref(p), ctypes.byref(sensor), None, 0.0, math.inf, 0.0, 0.0,
                                         ctypes.byref(cm.PlantSample()), ctypes.byref(why))
    py_p, py_sensor = plant.make_plant_params(0.125, 0.045), plant.make_sensor_params()
    expected = cm.python_refusal(sampled_plant.plant_start, py_p, py_sensor, plant.make_rng(py_sensor), 0.0, math.inf,
                              0.0, 0.0)
    assert cm.c_refusal(status, why) == expected == ("NonFiniteError", "math domain error")


# --- controller ---------------------------------------------------------------------------------

def c_controller(lib, Kp, Kd, Jn, bn, Ts, use_dob, reference: controller.ReferenceParams):
    r = cm.ReferenceParams(*reference)
    c, why = cm.ControllerParams(), cm.Reason()
    status = lib.hpdob_make_controller_params(Kp, Kd, Jn, bn, Ts, use_dob, ctypes.byref(r), ctypes.byref(c),
                                              ctypes.byref(why))
    return c, cm.c_refusal(status, why)


@pytest.mark.parametrize("use_dob", [1, 0])
@pytest.mark.parametrize("reference", [controller.ReferenceParams(),
                                       controller.ReferenceParams(0.3, 0.01, -0.7, 3.0, 0.0137)],
                         ids=["default", "short blend"])
def test_control_over_a_trajectory_crossing_t_track_and_the_blend_end_equals_python(model_lib, use_dob, reference):
    Ts = 1e-4
    c, refused = c_controller(model_lib, 100.0, 10.0, 0.125, 0.045, Ts, use_dob, reference)
    assert refused == (None, None)
    py_c = controller.make_controller_params(100.0, 10.0, 0.125, 0.045, Ts, bool(use_dob), reference)
    start, end = round(reference.t_track / Ts), round((reference.t_track + reference.blend_time) / Ts)
    ks = sorted(set(range(0, end + 5000, 37)) | set(range(start - 3, start + 4)) | set(range(end - 3, end + 4)))
    rng = random.Random(5)
    u, q_ref, qd_ref, why = D(), D(), D(), cm.Reason()
    phases = set()
    for k in ks:
        q, qd, tau_hat = rng.uniform(-1, 2), rng.uniform(-3, 3), rng.gauss(0, 0.5)
        assert model_lib.hpdob_control(ctypes.byref(c), k, q, qd, tau_hat, ctypes.byref(u), ctypes.byref(q_ref),
                                       ctypes.byref(qd_ref), ctypes.byref(why)) == 0
        expected = controller.control(py_c, k, q, qd, tau_hat)
        assert [cm.bits(x.value) for x in (u, q_ref, qd_ref)] == [cm.bits(x) for x in expected], k
        tau = k * Ts - reference.t_track
        phases.add("hold" if tau <= 0 else "blend" if tau < reference.blend_time else "track")
    assert phases == {"hold", "blend", "track"}


def test_reference_acceleration_equals_python(model_lib):
    r = controller.ReferenceParams(0.3, 0.01, -0.7, 3.0, 0.5)
    c_r = cm.ReferenceParams(*r)
    out = [D(), D(), D()]
    for t in np.linspace(0.0, 1.0, 2001).tolist():
        assert model_lib.hpdob_reference(ctypes.byref(c_r), t, *map(ctypes.byref, out), None) == 0
        assert [cm.bits(x.value) for x in out] == [cm.bits(x) for x in controller.reference(r, t)]


@pytest.mark.parametrize("t, blend_time", [(math.inf, 1.0), (2.0 + 1e-201, 1e-200), (math.nan, 1.0)],
                         ids=["t inf: math domain", "blend squared underflows", "t nan passes"])
def test_reference_refusals_equal_python(model_lib, t, blend_time):
    r = controller.ReferenceParams(blend_time=blend_time)
    c_r, why = cm.ReferenceParams(*r), cm.Reason()
    out = [D(), D(), D()]
    status = model_lib.hpdob_reference(ctypes.byref(c_r), t, *map(ctypes.byref, out), ctypes.byref(why))
    expected = cm.python_refusal(controller.reference, r, t)
    assert cm.c_refusal(status, why) == expected
    if expected[0] is None:
        assert [cm.bits(x.value) for x in out] == [cm.bits(x) for x in controller.reference(r, t)]


@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf], ids=repr)
@pytest.mark.parametrize("field", ["Kp", "Kd", "Jn", "bn", "Ts", *cm.REFERENCE_FIELDS])
def test_controller_refusals_equal_python(model_lib, field, value):
    gains = dict(Kp=100.0, Kd=10.0, Jn=0.125, bn=0.045, Ts=1e-4)
    reference = controller.ReferenceParams()
    if field in gains:
        gains[field] = value
    else:
        reference = reference._replace(**{field: value})
    _, refused = c_controller(model_lib, *gains.values(), 1, reference)
    assert refused == cm.python_refusal(controller.make_controller_params, *gains.values(), True, reference)


@pytest.mark.parametrize("use_dob", [2, -1])
def test_use_dob_must_be_0_or_1_as_python(model_lib, use_dob):
    _, refused = c_controller(model_lib, 100.0, 10.0, 0.125, 0.045, 1e-4, use_dob, controller.ReferenceParams())
    assert refused == cm.python_refusal(controller.make_controller_params, 100.0, 10.0, 0.125, 0.045, 1e-4, use_dob)
