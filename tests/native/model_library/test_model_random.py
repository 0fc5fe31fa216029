"""The C noise generator against CPython's random.Random, draw for draw and state for state."""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import random

import pytest

from hpdob_fmu.core import plant

from . import model_lib as cm

SEEDS = [0, 1, 42, 2**31 - 1, 2**32 - 1, 2**32, 2**32 + 5, 2**63 - 1, 2**64 - 1]


def seeded(lib, seed: int) -> cm.Rng:
    rng = cm.Rng()
    lib.hpdob_rng_seed(ctypes.byref(rng), seed)
    return rng


@pytest.mark.parametrize("seed", SEEDS)
def test_seeding_gives_the_python_state(model_lib, seed):
    assert cm.rng_to_python(seeded(model_lib, seed)) == random.Random(seed).getstate()


def test_state_mapping_round_trips_a_python_state():
    py = random.Random(7)
    py.gauss(0.0, 1.0)  # leaves a cached second value
    state = py.getstate()
    assert state[2] is not None
    assert cm.rng_to_python(cm.rng_from_python(state)) == state


@pytest.mark.parametrize("seed", [0, 12345, 2**40 + 3])
def test_words_and_random_equal_python_for_100k_draws(model_lib, seed):
    c, py = seeded(model_lib, seed), random.Random(seed)
    words = [model_lib.hpdob_rng_genrand_uint32(ctypes.byref(c)) for _ in range(10_000)]
    assert words == [py.getrandbits(32) for _ in range(10_000)]
    draws = [model_lib.hpdob_rng_random(ctypes.byref(c)) for _ in range(100_000)]
    assert [cm.bits(x) for x in draws] == [cm.bits(py.random()) for _ in range(100_000)]
    assert cm.rng_to_python(c) == py.getstate()


@pytest.mark.parametrize("seed", [0, 3, 2**33])
def test_gauss_equals_python_for_100k_draws_with_the_cached_value(model_lib, seed):
    c, py = seeded(model_lib, seed), random.Random(seed)
    sigmas = [0.001, 0.5, 2.0]
    c_draws = [model_lib.hpdob_rng_gauss(ctypes.byref(c), 0.25, sigmas[i % 3]) for i in range(100_000)]
    py_draws = [py.gauss(0.25, sigmas[i % 3]) for i in range(100_000)]
    assert [cm.bits(x) for x in c_draws] == [cm.bits(x) for x in py_draws]
    assert cm.rng_to_python(c) == py.getstate()


@pytest.mark.parametrize("draws_before", [0, 1, 2, 311, 623, 624, 625, 1000])
def test_a_mid_stream_python_state_continues_identically_in_c(model_lib, draws_before):
    """setstate in both from one tuple (odd counts leave a cached Gaussian), then compare."""
    py = random.Random(99)
    for _ in range(draws_before):
        py.gauss(0.0, 1.0)
    state = py.getstate()
    c = cm.rng_from_python(state)
    other = random.Random()
    other.setstate(state)
    c_draws = [model_lib.hpdob_rng_gauss(ctypes.byref(c), 0.0, 1.0) for _ in range(2_000)]
    assert [cm.bits(x) for x in c_draws] == [cm.bits(other.gauss(0.0, 1.0)) for _ in range(2_000)]
    assert cm.rng_to_python(c) == other.getstate()


def test_rng_state_is_memcpy_able(model_lib):
    """A byte copy of the state is a snapshot: both continue with the same draws."""
    a = seeded(model_lib, 5)
    model_lib.hpdob_rng_gauss(ctypes.byref(a), 0.0, 1.0)
    b = cm.Rng.from_buffer_copy(bytes(a))
    assert [model_lib.hpdob_rng_gauss(ctypes.byref(a), 0.0, 1.0) for _ in range(10)] == [
        model_lib.hpdob_rng_gauss(ctypes.byref(b), 0.0, 1.0) for _ in range(10)]


@pytest.mark.parametrize("seed", [0, 8, 2**31 - 1])
def test_make_rng_is_random_random_of_the_seed(model_lib, seed):
    sensor = cm.SensorParams(0, 0.1, seed)
    rng = cm.Rng()
    model_lib.hpdob_make_rng(ctypes.byref(sensor), ctypes.byref(rng))
    assert cm.rng_to_python(rng) == plant.make_rng(plant.SensorParams(0, 0.1, seed)).getstate()


TIES = [k + 0.5 for k in range(-6, 6)] + [-0.4, -0.5, -0.0, 0.0, 0.4, 2.5000000000000004, 2.4999999999999996,
                                            4503599627370495.5, 4503599627370497.0, -4503599627370495.5,
                                            1e300, -1e300, math.inf, -math.inf, math.nan]


@pytest.mark.parametrize("counts", [1, 4, 2000, 4096])
def test_encoder_quantisation_equals_python_round_on_ties_and_signed_zeros(model_lib, counts):
    """measure(): C99 rint under the default rounding mode is Python's round(x, 0) (half even)."""
    res = 2.0 * math.pi / counts
    sensor = cm.SensorParams(counts, 0.0, 0)
    q_m, qd_m = ctypes.c_double(), ctypes.c_double()
    for ratio in TIES:
        q = ratio * res
        model_lib.hpdob_measure(ctypes.byref(sensor), q, 1.0, None, ctypes.byref(q_m), ctypes.byref(qd_m))
        expected = plant.measure(plant.SensorParams(counts, 0.0, 0), q, 1.0, None)
        assert (cm.bits(q_m.value), cm.bits(qd_m.value)) == (cm.bits(expected[0]), cm.bits(expected[1])), ratio
    for ratio in TIES:  # the rounding of the ratio itself, ties exactly representable
        assert cm.bits(round(ratio, 0)) == cm.bits(_rint(ratio))


def _rint(x: float) -> float:
    """The C library's rint, called through ctypes (independent of the model library)."""
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    libm.rint.restype = ctypes.c_double
    libm.rint.argtypes = [ctypes.c_double]
    return libm.rint(x)
