"""FMU state of the native FMUs: get/set and serialize/deserialize cover everything (the noise
generator mid-stream included); a foreign or truncated state is refused with a clear message;
instances are independent; fmi?Reset gives a fresh instance."""

import numpy as np
import pytest

from native_helpers import FMI_ERROR, FMI_OK, VERSIONS

H = 1e-3
NOISY = {"velocity_noise": 0.05, "seed": 11, "encoder_counts": 2048, "coulomb": 0.1}
API = {2: ("getFMUstate", "setFMUstate", "serializeFMUstate", "deSerializeFMUstate", "freeFMUstate"),
       3: ("getFMUState", "setFMUState", "serializeFMUState", "deserializeFMUState", "freeFMUState")}


def plant_run(fmu, start, n, u=0.4):
    rows = []
    for k in range(start, start + n):
        assert fmu.step(k * H, H, u=u + 0.01 * k) == FMI_OK, fmu.messages()
        rows.append(fmu.outputs())
    return np.array(rows)


@pytest.mark.parametrize("version", VERSIONS)
def test_state_restores_the_noise_generator_mid_stream(open_native, version):
    fmu = open_native(version, "ServoPlant")
    get, set_, serialize, deserialize, free = (getattr(fmu.fmu, m) for m in API[version])
    assert fmu.initialize(**NOISY) == FMI_OK
    plant_run(fmu, 0, 7)
    state = get()
    blob = serialize(state)
    first = plant_run(fmu, 7, 20)
    set_(state)
    assert (plant_run(fmu, 7, 20) == first).all()
    other = open_native(version, "ServoPlant")
    assert other.initialize() == FMI_OK  # different parameters: the state brings its own
    restored = deserialize(blob)
    getattr(other.fmu, API[version][1])(restored)
    assert plant_run(other, 7, 20).tobytes() == first.tobytes()
    assert np.ptp(first[:, 1]) > 0  # the measured velocity is noisy
    free(state)


@pytest.mark.parametrize("version", VERSIONS)
def test_state_of_an_observer_restores_its_history(open_native, version):
    fmu = open_native(version, "HPDOb2")
    get, set_ = (getattr(fmu.fmu, m) for m in API[version][:2])
    assert fmu.initialize() == FMI_OK
    ts = 1e-4
    for k in range(5):
        assert fmu.step(k * ts, ts, q=0.001 * k * k, qd=0.02 * k, u=0.3) == FMI_OK
    state = get()
    after = []
    for k in range(5, 9):
        assert fmu.step(k * ts, ts, q=0.001 * k * k, qd=0.02 * k, u=0.3) == FMI_OK
        after.append(fmu.outputs())
    set_(state)
    assert fmu.call("doStep", 9 * ts, ts) == FMI_ERROR  # the restored sample counter expects sample 5
    set_(state)
    again = []
    for k in range(5, 9):
        assert fmu.step(k * ts, ts, q=0.001 * k * k, qd=0.02 * k, u=0.3) == FMI_OK
        again.append(fmu.outputs())
    assert again == after


@pytest.mark.parametrize("version", VERSIONS)
def test_foreign_and_truncated_states_are_refused(open_native, version):
    _, _, serialize, deserialize, _ = API[version]
    one, two = open_native(version, "HPDOb1"), open_native(version, "HPDOb2")
    assert one.initialize() == FMI_OK and two.initialize() == FMI_OK
    blob = getattr(one.fmu, serialize)(getattr(one.fmu, API[version][0])())
    assert two.call(deserialize, blob) == FMI_ERROR
    assert "belongs to another FMU" in two.messages()
    assert one.call(deserialize, blob[:-8]) == FMI_ERROR
    assert "truncated or has the wrong size" in one.messages()
    assert one.call("reset") == FMI_OK
    assert one.call(deserialize, blob[:20]) == FMI_ERROR and "truncated" in one.messages()
    assert one.call("reset") == FMI_OK
    assert one.call(deserialize, b"x" * len(blob)) == FMI_ERROR and "not an hpdob-fmu FMU state" in one.messages()


@pytest.mark.parametrize("version", VERSIONS)
def test_two_instances_are_independent(open_native, version):
    a, b, fresh = (open_native(version, "ServoPlant", n) for n in ("a", "b", "fresh"))
    for fmu, seed in ((a, 1), (b, 2), (fresh, 1)):
        assert fmu.initialize(velocity_noise=0.1, seed=seed) == FMI_OK
    interleaved, sequential = [], []
    for k in range(15):
        assert a.step(k * H, H, u=1.0) == FMI_OK and b.step(k * H, H, u=-2.0) == FMI_OK
        interleaved.append(a.outputs())
    for k in range(15):
        assert fresh.step(k * H, H, u=1.0) == FMI_OK
        sequential.append(fresh.outputs())
    assert np.array(interleaved).tobytes() == np.array(sequential).tobytes()
    assert a.outputs() != b.outputs()


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_gives_a_fresh_instance(open_native, version):
    fmu = open_native(version, "ServoPlant")
    assert fmu.initialize(**NOISY) == FMI_OK
    first = plant_run(fmu, 0, 10)
    assert fmu.call("reset") == FMI_OK
    assert fmu.initialize() == FMI_OK  # start values back: no noise, no friction
    assert fmu.get("velocity_noise", "coulomb") == [0.0, 0.0]
    assert fmu.call("reset") == FMI_OK
    assert fmu.initialize(**NOISY) == FMI_OK
    assert plant_run(fmu, 0, 10).tobytes() == first.tobytes()
