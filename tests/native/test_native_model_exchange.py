"""The Model Exchange interface of the native FMUs, FMI 2.0 and 3.0 (fmu_src/native/fmi/README.md):
the initial event, the samples as time events, the plant's states, derivatives and time events, the
refusals and their messages, FMU state.

The oracles are the Co-Simulation interface of the same binary (a sample at the time event t_k equals
the doStep from t_k; the plant's derivatives equal the equation of motion written out here) and the
FMI standard's state machine."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from native_helpers import DRIVERS, FMI_ERROR, FMI_OK, ME_DRIVERS, VERSIONS

from hpdob_fmu.core.parameters import DEFAULTS

TS = DEFAULTS["Ts"]
SAMPLED = ("ConventionalDOb", "HPDOb1", "HPDOb2", "PDController")
INPUTS = {"ConventionalDOb": ("q", "qd", "u"), "HPDOb1": ("q", "qd", "u"), "HPDOb2": ("q", "qd", "u"),
          "PDController": ("q", "qd", "tau_hat")}
PLANT_TERMS = {"coulomb": 0.3, "gravity": 0.4, "periodic_amplitude": 0.2, "periodic_frequency": 7.0,
               "periodic_phase": 0.3, "step_load": 0.5, "step_time": 0.00237, "q0": 0.1, "qd0": -0.2}


@pytest.fixture
def me(native_unpacked):
    opened = []

    def make(version, name, **parameters):
        instance = ME_DRIVERS[version](name, native_unpacked[version])
        opened.append(instance)
        if parameters.pop("initialize", True):
            assert instance.initialize(**parameters) == FMI_OK, instance.messages()
        return instance
    yield make
    for instance in opened:
        instance.free()


@pytest.fixture
def cs(native_unpacked):
    opened = []

    def make(version, name, **parameters):
        instance = DRIVERS[version](name, native_unpacked[version])
        opened.append(instance)
        assert instance.initialize(**parameters) == FMI_OK, instance.messages()
        return instance
    yield make
    for instance in opened:
        instance.free()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", SAMPLED)
def test_a_sample_at_its_time_event_is_the_doStep_from_there(me, cs, version, name):
    """Seeded inputs, 60 samples: the outputs after the event at t_k are the doStep(t_k)'s, bit for bit,
    and the FMU announces t_(k+1) as its next event."""
    m, c = me(version, name), cs(version, name)
    rng = np.random.default_rng(7)
    for k in range(60):
        inputs = {n: float(x) for n, x in zip(INPUTS[name], rng.normal(size=3))}
        if k == 0:  # the initial event: Event Mode after ExitInitializationMode
            m.set(**inputs)
            status, next_time = m.update()
            assert status == FMI_OK and m.call("enterContinuousTimeMode") == FMI_OK, m.messages()
        else:
            status, next_time = m.event(k * TS, **inputs)
            assert status == FMI_OK, m.messages()
        assert c.step(k * TS, TS, **inputs) == FMI_OK, c.messages()
        assert m.outputs() == c.outputs(), k
        assert next_time == (k + 1) * TS


@pytest.mark.parametrize("version", VERSIONS)
def test_an_event_iteration_takes_the_sample_once_and_a_get_in_event_mode_takes_it_first(me, version):
    m = me(version, "HPDOb1")
    status, _ = m.update()
    assert status == FMI_OK and m.call("enterContinuousTimeMode") == FMI_OK
    assert m.call("setTime", TS) == FMI_OK and m.call("enterEventMode") == FMI_OK
    m.set(q=0.5, qd=1.0, u=2.0)
    preview = m.outputs()  # direct feedthrough: sample 1 from the inputs as they are
    status, next_time = m.update()
    assert status == FMI_OK and m.outputs() == preview and next_time == 2 * TS
    m.set(q=9.0)  # the sample is taken: a second pass at this instant changes nothing
    status, again = m.update()
    assert status == FMI_OK and m.outputs() == preview and again == 2 * TS


@pytest.mark.parametrize("version", VERSIONS)
def test_a_skipped_time_event_and_a_missing_event_update_are_refused_with_the_reason(me, version):
    m = me(version, "ConventionalDOb")
    assert m.call("enterContinuousTimeMode") == FMI_ERROR
    assert "events of this instant are not handled yet" in m.messages()
    m = me(version, "ConventionalDOb")
    m.update()
    m.call("enterContinuousTimeMode")
    assert m.call("setTime", 2.5 * TS) == FMI_OK  # past t_1 without its event
    assert m.call("enterEventMode") == FMI_ERROR
    assert "the time event at t = 0.0001 s (sample 1" in m.messages() and "was skipped" in m.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_functions_of_the_other_interface_are_refused(me, cs, version):
    m = me(version, "HPDOb2")
    do_step = m.fmu.dll[f"fmi{version}DoStep"]  # fmpy binds no doStep for a Model Exchange instance
    do_step.restype = ctypes.c_int
    tail = (ctypes.c_int(1),) if version == 2 else (ctypes.c_bool(True),) + tuple(
        ctypes.byref(x) for x in (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()))
    assert do_step(ctypes.c_void_p(m.fmu.component), ctypes.c_double(0.0), ctypes.c_double(TS), *tail) == FMI_ERROR
    assert ("is a Co-Simulation function" if version == 2 else "is not a Model Exchange function") in m.messages()
    c = cs(version, "HPDOb2")
    set_time = c.fmu.dll[f"fmi{version}SetTime"]  # fmpy binds no setTime for a Co-Simulation instance
    set_time.restype = ctypes.c_int
    assert set_time(ctypes.c_void_p(c.fmu.component), ctypes.c_double(0.0)) == FMI_ERROR
    assert "a Model Exchange function" in c.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_states_nominals_and_derivatives_are_the_equation_of_motion(me, version):
    p = dict(PLANT_TERMS, J=0.2, b=0.07, coulomb_velocity=0.05, sensor_period=1.0)  # no sensor event here
    m = me(version, "ServoPlant", **p)
    assert m.update()[0] == FMI_OK and m.call("enterContinuousTimeMode") == FMI_OK
    assert m.states() == [p["q0"], p["qd0"]] and m.nominals() == [1.0, 1.0]
    for t, q, qd, u, tau_in in ((0.001, 0.3, -1.5, 2.0, 0.1), (0.004, -2.0, 0.7, -1.0, 0.0)):
        assert m.call("setTime", t) == FMI_OK and m.set_states([q, qd]) == FMI_OK
        m.set(u=u, tau_in=tau_in)
        load = p["step_load"] if t > p["step_time"] else 0.0  # switched on by its time event, below
        tau = (p["coulomb"] * math.tanh(qd / p["coulomb_velocity"]) + p["gravity"] * math.sin(q)
               + p["periodic_amplitude"] * math.sin(2 * math.pi * p["periodic_frequency"] * t + p["periodic_phase"]))
        dq, dqd = m.derivatives()
        assert dq == qd and dqd == pytest.approx((u - tau_in - load - p["b"] * qd - tau) / p["J"], rel=1e-13)
        assert m.get("der(q_true)", "der(qd_true)") == [dq, dqd] and m.get("q_true", "qd_true") == [q, qd]
        if t < p["step_time"]:  # the step load's time event; then the next one is the sensor's first sample
            status, next_time = m.event(p["step_time"])
            assert status == FMI_OK and next_time == 1.0, m.messages()
    assert m.set_states([math.nan, 0.0]) == FMI_ERROR and "continuous state q_true = nan must be finite" in m.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_time_events_are_the_sensor_samples_and_the_step_load(me, version):
    m = me(version, "ServoPlant", step_load=0.5, step_time=2.5 * TS, velocity_noise=0.01, sensor_period=TS)
    status, next_time = m.update()
    assert status == FMI_OK and next_time == TS and m.call("enterContinuousTimeMode") == FMI_OK
    times = []
    for _ in range(4):
        status, next_time = m.event(next_time)
        assert status == FMI_OK, m.messages()
        times.append(next_time)
    assert times == [2 * TS, 2.5 * TS, 3 * TS, 4 * TS]
    status, _ = m.event(5.5 * TS)  # past the sensor's sample at 4 Ts
    assert status == FMI_ERROR and "sensor's time event at t = 0.0004 s (sample 4" in m.messages()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name, parameter, value, message", [
    ("ServoPlant", "sensor_period", 0.0, "sensor_period = 0.0 must be > 0"),
    ("HPDOb2", "g_o", 2.0, "g_o = 2.0 must satisfy 0 < g_o < 2"),
])
def test_bad_parameters_are_refused_with_the_message(me, version, name, parameter, value, message):
    m = me(version, name, initialize=False)
    assert m.initialize(**{parameter: value}) == FMI_ERROR
    assert message in m.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_local_derivatives_cannot_be_set(me, version):
    m = me(version, "ServoPlant")
    vr = m.variables["der(qd_true)"].valueReference
    assert m.call("setReal" if version == 2 else "setFloat64", [vr], [1.0]) == FMI_ERROR
    assert "der(qd_true) (local) cannot be set now" in m.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_of_a_model_exchange_instance_rewinds_it_and_is_refused_by_co_simulation(me, cs, version):
    m = me(version, "ServoPlant", velocity_noise=0.02, seed=3)
    m.update()
    m.call("enterContinuousTimeMode")
    m.set_states([0.2, 0.3])
    state = m.fmu.getFMUState() if version == 3 else m.fmu.getFMUstate()
    first = [m.event(TS)[0], m.outputs(), m.states()]
    m.event(2 * TS)
    (m.fmu.setFMUState if version == 3 else m.fmu.setFMUstate)(state)
    assert m.set_states([0.2, 0.3]) == FMI_OK
    assert [m.event(TS)[0], m.outputs(), m.states()] == first  # the noise draw too
    c = cs(version, "ServoPlant")
    assert c.call("setFMUState" if version == 3 else "setFMUstate", state) == FMI_ERROR
    assert "was saved by a Model Exchange instance" in c.messages()
