"""The C model library's layouts, its repr of floats and its parameter messages against Python."""

from __future__ import annotations

import ctypes
import math
import random
import struct
import sys

import pytest

from hpdob_fmu.core import discretization, observers

from . import model_lib as cm


@pytest.mark.parametrize("name", sorted(cm.STRUCTS))
def test_ctypes_mirrors_have_the_c_sizes(model_lib, name):
    assert model_lib.hpdob_test_sizeof(name.encode()) == ctypes.sizeof(cm.STRUCTS[name])


def c_repr(lib, x: float) -> str:
    buf = ctypes.create_string_buffer(32)
    return lib.hpdob_repr(x, buf).decode()


SPECIAL = [0.0, -0.0, math.inf, -math.inf, math.nan, -math.nan, 1.0, -1.0, 0.1, 1 / 3, 2 / 3, 1e16, 1e15,
           9999999999999998.0, 1e-4, 1e-5, 0.00012345, 123456789012345678.0, 5e-324, -5e-324,
           sys.float_info.max, sys.float_info.min, 2.2250738585072014e-308, 1e22, 1e23, 1.5, 100.0, 1e100,
           1e-100, 0.3, 2.0, 1e-3, 0.015, 2.5e-07, 1234.5, -0.5, 6.283185307179586]


@pytest.mark.parametrize("x", SPECIAL, ids=repr)
def test_repr_of_special_values(model_lib, x):
    assert c_repr(model_lib, x) == repr(x)


def test_repr_of_every_power_of_two_and_its_neighbours(model_lib):
    # at a power of two the round-trip interval is asymmetric: the nearest 17 digits are not always
    # the shortest that read back (Python finds 16 digits for 2**-1017)
    values = []
    for e in range(-1074, 1024):
        p = math.ldexp(1.0, e)
        values += [p, math.nextafter(p, 0.0), math.nextafter(p, math.inf), -p]
    mismatches = [(x, c_repr(model_lib, x), repr(x)) for x in values if c_repr(model_lib, x) != repr(x)]
    assert mismatches == []


def test_repr_of_random_bit_patterns_and_decimals(model_lib):
    rng = random.Random(20261216)
    values = [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(40_000)]
    values += [rng.uniform(-10.0, 10.0) for _ in range(10_000)]
    values += [round(rng.uniform(-1e6, 1e6), rng.randrange(0, 8)) for _ in range(10_000)]
    values += [float(rng.randrange(-10**17, 10**17)) for _ in range(5_000)]
    values += [10.0 ** e for e in range(-320, 309)]
    mismatches = [(x, c_repr(model_lib, x), repr(x)) for x in values if c_repr(model_lib, x) != repr(x)]
    assert mismatches == []


def c_call(function, *args):
    why = cm.Reason()
    return cm.c_refusal(function(*args, ctypes.byref(why)), why)


VALUES = [-1.0, 0.0, -0.0, 1e-300, 0.5, 1.0, 1.9999999999999998, 2.0, 2.5, math.inf, -math.inf, math.nan, 1e308]


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_observer_gain_bound_messages_equal_python(model_lib, value):
    """g_o's open interval (0, 2): the open-interval wording, the finite wording."""
    out = cm.ObserverParams()
    for order, g_o, g_p in ((0, value, 0.5), (1, value, 0.5), (2, 0.5, value)):
        expected = cm.python_refusal(observers.make_observer_params, 0.125, 0.045, 1e-4, g_o, g_p, order)
        assert c_call(model_lib.hpdob_make_observer_params, 0.125, 0.045, 1e-4, g_o, g_p, order,
                      ctypes.byref(out)) == expected


@pytest.mark.parametrize("value", VALUES, ids=repr)
def test_positive_and_nonnegative_messages_equal_python(model_lib, value):
    out = cm.DiscreteServo()
    for args in ((value, 0.045, 1e-4), (0.125, value, 1e-4), (0.125, 0.045, value)):
        expected = cm.python_refusal(discretization.zoh_servo, *args)
        assert c_call(model_lib.hpdob_zoh_servo, *args, ctypes.byref(out)) == expected
