"""FMU capabilities users rely on: get/set/serialize FMU state (all internal state included:
observer history, sample counter, RNG), fmi2Reset, and independent instances in one process."""

import math

import numpy as np
import pytest

from fmu_helpers import FMI_FATAL, FMI_OK, OBSERVERS, TS, core_observer, recorded_sequence
from hpdob_fmu.fmus.pythonfmu import FMU_NAMES
from hpdob_fmu.core import fmu_variables

# parameters that make every piece of internal state matter (noise -> RNG state, history, counter)
PARAMETERS = {
    "ConventionalDOb": {"g": 0.4},
    "HPDOb1": {"g_p": 0.3, "g_o": 0.2},
    "HPDOb2": {"g_p": 0.3, "g_o": 0.2},
    "ServoPlant": {"coulomb": 0.1, "gravity": 0.3, "velocity_noise": 0.05, "seed": 11, "encoder_counts": 2048},
    "PDController": {"t_track": 0.002, "blend_time": 0.003, "track_frequency": 50.0},
}


def _inputs(name, k):
    wave = math.sin(0.37 * k) + 0.1 * k * TS
    return {v.name: wave * (i + 1) for i, v in
            enumerate(v for v in fmu_variables.FMUS[name].variables if v.causality == "input")}


def _run(fmu, k0, k1):
    rows = []
    for k in range(k0, k1):
        assert fmu.step(k * TS, TS, **_inputs(fmu.name, k)) == FMI_OK, fmu.messages()
        rows.append(fmu.outputs())
    return rows


@pytest.mark.parametrize("name", FMU_NAMES)
def test_rollback_and_replay_give_identical_outputs(name, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize(**PARAMETERS[name]) == FMI_OK
    _run(fmu, 0, 40)
    state = fmu.fmu.getFMUstate()
    first = _run(fmu, 40, 80)
    fmu.fmu.setFMUstate(state)
    assert _run(fmu, 40, 80) == first
    fmu.fmu.setFMUstate(state)  # a state can be restored more than once
    assert _run(fmu, 40, 80) == first
    fmu.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_serialized_state_restores_into_a_fresh_instance(name, open_fmu):
    fmu = open_fmu(name)
    assert fmu.initialize(**PARAMETERS[name]) == FMI_OK
    _run(fmu, 0, 25)
    state = fmu.fmu.getFMUstate()
    serialized = fmu.fmu.serializeFMUstate(state)
    fmu.fmu.freeFMUstate(state)
    expected = _run(fmu, 25, 60)

    fresh = open_fmu(name)
    assert fresh.initialize() == FMI_OK  # other (default) parameters: the state brings its own
    restored = fresh.fmu.deSerializeFMUstate(serialized)
    fresh.fmu.setFMUstate(restored)
    fresh.fmu.freeFMUstate(restored)
    assert fresh.get(*PARAMETERS[name]) == [float(v) for v in PARAMETERS[name].values()]
    assert _run(fresh, 25, 60) == expected


@pytest.mark.parametrize("name", OBSERVERS)
def test_restored_observer_continues_the_core_sequence(name, open_fmu):
    seq = recorded_sequence(n=120)
    expected = core_observer(name, seq)
    fmu = open_fmu(name)
    assert fmu.initialize() == FMI_OK

    def step(k):
        assert fmu.step(k * TS, TS, q=seq["q"][k], qd=seq["qd"][k], u=seq["u"][k]) == FMI_OK
        return fmu.get("tau_hat")[0]

    for k in range(60):
        step(k)
    serialized = fmu.fmu.serializeFMUstate(fmu.fmu.getFMUstate())
    for k in range(60, 90):
        step(k)
    fmu.fmu.setFMUstate(fmu.fmu.deSerializeFMUstate(serialized))
    got = [step(k) for k in range(60, 120)]
    np.testing.assert_allclose(got, expected["tau_hat"][60:], rtol=1e-12, atol=1e-15)


def test_state_of_another_fmu_is_refused(open_fmu):
    donor = open_fmu("HPDOb1")
    assert donor.initialize() == FMI_OK
    serialized = donor.fmu.serializeFMUstate(donor.fmu.getFMUstate())
    receiver = open_fmu("HPDOb2")
    assert receiver.initialize() == FMI_OK
    state = receiver.fmu.deSerializeFMUstate(serialized)
    assert receiver.call("setFMUstate", state) == FMI_FATAL
    assert "does not belong to this FMU" in receiver.messages()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_reset_returns_to_a_fresh_instance(name, open_fmu):
    fmu, fresh = open_fmu(name, "reset"), open_fmu(name, "fresh")
    assert fmu.initialize(**PARAMETERS[name]) == FMI_OK
    _run(fmu, 0, 30)
    assert fmu.call("reset") == FMI_OK
    assert fmu.initialize() == FMI_OK
    assert fresh.initialize() == FMI_OK
    assert fmu.outputs() == fresh.outputs()
    assert _run(fmu, 0, 30) == _run(fresh, 0, 30)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_two_instances_with_different_parameters_do_not_interfere(name, open_fmu):
    a, b = open_fmu(name, "a"), open_fmu(name, "b")
    alone_a, alone_b = open_fmu(name, "alone_a"), open_fmu(name, "alone_b")
    for fmu in (a, alone_a):
        assert fmu.initialize(**PARAMETERS[name]) == FMI_OK
    for fmu in (b, alone_b):
        assert fmu.initialize() == FMI_OK
    interleaved_a, interleaved_b = [], []
    for k in range(40):
        interleaved_a += _run(a, k, k + 1)
        interleaved_b += _run(b, k, k + 1)
    assert interleaved_a == _run(alone_a, 0, 40)
    assert interleaved_b == _run(alone_b, 0, 40)
    assert interleaved_a != interleaved_b


def test_all_five_fmus_live_in_one_process(open_fmu):
    instances = [open_fmu(name) for name in FMU_NAMES]
    for fmu in instances:
        assert fmu.initialize() == FMI_OK
    for k in range(5):
        for fmu in instances:
            assert fmu.step(k * TS, TS, **_inputs(fmu.name, k)) == FMI_OK
