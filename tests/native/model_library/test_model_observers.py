"""ZOH, gain rule, change weights and the observers of the C model library against the Python core, bit for bit."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from hpdob_fmu.core import discretization, observers

from . import model_lib as cm

J_GRID = [1e-3, 0.125, 3.0]
TS_GRID = [1e-5, 1e-4, 1e-3, 0.1]
SWITCH = discretization._SERIES_BELOW


def b_grid(J: float, Ts: float) -> list[float]:
    """b = 0, tiny, a range, and b right at, below and above the series switch x = b Ts / J."""
    at_switch = SWITCH * J / Ts
    return [0.0, 1e-300, 1e-12, 0.045, 1.0, 50.0, at_switch, math.nextafter(at_switch, 0.0),
            math.nextafter(at_switch, math.inf), 0.999 * at_switch, 1.001 * at_switch, 1e3 * at_switch]


ZOH_CASES = [(J, b, Ts) for J in J_GRID for Ts in TS_GRID for b in b_grid(J, Ts)]


def c_zoh(lib, J, b, Ts) -> cm.DiscreteServo:
    out, why = cm.DiscreteServo(), cm.Reason()
    assert lib.hpdob_zoh_servo(J, b, Ts, ctypes.byref(out), ctypes.byref(why)) == 0, cm.text(why)
    return out


def test_the_grid_crosses_the_series_switch():
    xs = [(b / J) * Ts for J, b, Ts in ZOH_CASES]
    assert min(x for x in xs if x > 0) < SWITCH <= max(xs)
    assert any(x < SWITCH for x in xs if x > 0.9 * SWITCH) and any(x == 0.0 for x in xs)


@pytest.mark.parametrize("J, b, Ts", ZOH_CASES)
def test_zoh_equals_python(model_lib, J, b, Ts):
    c, py = c_zoh(model_lib, J, b, Ts), discretization.zoh_servo(J, b, Ts)
    assert [cm.bits(getattr(c, f)) for f in py._fields] == [cm.bits(v) for v in py]


@pytest.mark.parametrize("g", [1e-6, 0.05, 0.15, 1.0, 1.5, 1.9999])
@pytest.mark.parametrize("J, b, Ts", ZOH_CASES[::7])
def test_loop_coefficients_equal_python(model_lib, J, b, Ts, g):
    model = c_zoh(model_lib, J, b, Ts)
    out = cm.LoopCoefficients()
    model_lib.hpdob_loop_coefficients(ctypes.byref(model), g, ctypes.byref(out))
    py = observers.loop_coefficients(discretization.zoh_servo(J, b, Ts), g)
    assert [cm.bits(getattr(out, f)) for f in py._fields] == [cm.bits(v) for v in py]


@pytest.mark.parametrize("order", range(observers.MAX_ORDER + 1))
def test_change_weights_equal_python_exact_fractions(model_lib, order):
    w = (ctypes.c_double * (cm.MAX_ORDER + 1))()
    assert model_lib.hpdob_change_weights(order, w, None) == 0
    expected = observers.change_weights(order)
    assert [cm.bits(x) for x in w[: len(expected)]] == [cm.bits(x) for x in expected]
    assert list(w[len(expected):]) == [0.0] * (cm.MAX_ORDER + 1 - len(expected))


def test_change_weights_of_order_2_are_the_corrected_eq_19(model_lib):
    w = (ctypes.c_double * (cm.MAX_ORDER + 1))()
    model_lib.hpdob_change_weights(2, w, None)
    assert list(w[:3]) == [1.5, -2.0, 0.5]


def c_params(lib, Jn, bn, Ts, g_o, g_p, order) -> cm.ObserverParams:
    p, why = cm.ObserverParams(), cm.Reason()
    assert lib.hpdob_make_observer_params(Jn, bn, Ts, g_o, g_p, order, ctypes.byref(p), ctypes.byref(why)) == 0
    return p


def state_tuple(s: cm.ObserverState, order: int) -> tuple:
    """The C state as the Python ObserverState, floats as bytes."""
    return (s.k, *(cm.bits(getattr(s, f)) for f in ("z", "z_p", "tau_hat", "tau_hat_p", "delta_hat")),
            tuple(cm.bits(x) for x in s.history[:order]), cm.bits(s.q), cm.bits(s.qd))


def py_tuple(s: observers.ObserverState) -> tuple:
    return (s.k, *(cm.bits(x) for x in (s.z, s.z_p, s.tau_hat, s.tau_hat_p, s.delta_hat)),
            tuple(cm.bits(x) for x in s.history), cm.bits(s.q), cm.bits(s.qd))


def generated_inputs(seed: int, n: int):
    """A servo-like trajectory with noise: q a random walk, qd its noisy rate, u a noisy sinusoid."""
    rng = np.random.default_rng(seed)
    qd = np.cumsum(rng.normal(0.0, 0.05, n))
    q = np.cumsum(qd) * 1e-4 + rng.normal(0.0, 1e-6, n)
    u = 0.5 * np.sin(np.arange(n) * 1e-3) + rng.normal(0.0, 0.1, n)
    return q.tolist(), qd.tolist(), u.tolist()


@pytest.mark.parametrize("order", range(observers.MAX_ORDER + 1))
def test_observer_run_of_10k_samples_equals_python(model_lib, order):
    Jn, bn, Ts, g_o, g_p = 0.125, 0.045, 1e-4, 0.15, 0.3
    py_p = observers.make_observer_params(Jn, bn, Ts, g_o, g_p if order else None, order)
    p = c_params(model_lib, Jn, bn, Ts, g_o, g_p if order else g_o, order)
    assert [cm.bits(x) for x in p.weights[: len(py_p.weights)]] == [cm.bits(x) for x in py_p.weights]
    q, qd, u = generated_inputs(order, 10_000)
    s, why = cm.ObserverState(), cm.Reason()
    assert model_lib.hpdob_observer_start(ctypes.byref(p), q[0], qd[0], 0.0625, ctypes.byref(s), None) == 0
    py_s = observers.start(py_p, q[0], qd[0], 0.0625)
    assert state_tuple(s, order) == py_tuple(py_s)
    mismatches = []
    for k in range(1, len(q)):
        # out aliases s: the documented in-place use
        status = model_lib.hpdob_observer_step(ctypes.byref(p), ctypes.byref(s), q[k], qd[k], u[k - 1],
                                               ctypes.byref(s), ctypes.byref(why))
        assert status == 0, cm.text(why)
        py_s = observers.step(py_p, py_s, q[k], qd[k], u[k - 1])
        if state_tuple(s, order) != py_tuple(py_s):
            mismatches.append(k)
    assert mismatches == []
    assert abs(py_s.tau_hat) > 0.0  # the run did estimate something




BAD = [-1.0, 0.0, -0.0, 2.0, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("order", [0, 1, 2, 8])
@pytest.mark.parametrize("position", range(5), ids=["Jn", "bn", "Ts", "g_o", "g_p"])
@pytest.mark.parametrize("value", BAD, ids=repr)
def test_make_observer_params_refusals_equal_python(model_lib, order, position, value):
    args = [0.125, 0.045, 1e-4, 0.15, 0.3]
    args[position] = value
    expected = cm.python_refusal(observers.make_observer_params, *args, order)
    why = cm.Reason()
    status = model_lib.hpdob_make_observer_params(*args, order, ctypes.byref(cm.ObserverParams()), ctypes.byref(why))
    assert cm.c_refusal(status, why) == expected


@pytest.mark.parametrize("order", [-1, 9, 100])
def test_order_out_of_range_is_refused_as_python(model_lib, order):
    expected = cm.python_refusal(observers.make_observer_params, 0.125, 0.045, 1e-4, 0.15, 0.3, order)
    why = cm.Reason()
    status = model_lib.hpdob_make_observer_params(0.125, 0.045, 1e-4, 0.15, 0.3, order,
                                                  ctypes.byref(cm.ObserverParams()), ctypes.byref(why))
    assert cm.c_refusal(status, why) == expected


def test_a_model_whose_gain_norm_underflows_is_refused_as_python_divides_by_zero(model_lib):
    with pytest.raises(ZeroDivisionError) as exc:
        observers.make_observer_params(1e300, 0.0, 1e-300, 0.5)
    why = cm.Reason()
    status = model_lib.hpdob_make_observer_params(1e300, 0.0, 1e-300, 0.5, 0.5, 0,
                                                  ctypes.byref(cm.ObserverParams()), ctypes.byref(why))
    assert (status, cm.text(why)) == (2, str(exc.value))


NONFINITE = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("order", [0, 2])
@pytest.mark.parametrize("position", range(3), ids=["q0", "qd0", "tau_hat_start"])
@pytest.mark.parametrize("value", NONFINITE, ids=repr)
def test_start_refusals_equal_python(model_lib, order, position, value):
    p = c_params(model_lib, 0.125, 0.045, 1e-4, 0.15, 0.3, order)
    py_p = observers.make_observer_params(0.125, 0.045, 1e-4, 0.15, 0.3, order)
    args = [0.1, -0.2, 0.0]
    args[position] = value
    why = cm.Reason()
    status = model_lib.hpdob_observer_start(ctypes.byref(p), *args, ctypes.byref(cm.ObserverState()), ctypes.byref(why))
    assert cm.c_refusal(status, why) == cm.python_refusal(observers.start, py_p, *args)


@pytest.mark.parametrize("order", [0, 1, 3])
@pytest.mark.parametrize("args", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf),
                                  (1e308, 1e308, 0.0), (0.0, -1e308, 0.0)],
                         ids=["q nan", "qd inf", "u -inf", "q qd huge", "qd -huge"])
def test_step_refusals_equal_python_and_keep_the_state(model_lib, order, args):
    p = c_params(model_lib, 0.125, 0.045, 1e-4, 0.15, 0.3, order)
    py_p = observers.make_observer_params(0.125, 0.045, 1e-4, 0.15, 0.3, order)
    s, why = cm.ObserverState(), cm.Reason()
    model_lib.hpdob_observer_start(ctypes.byref(p), 0.1, 0.2, 0.0, ctypes.byref(s), None)
    for _ in range(3):
        model_lib.hpdob_observer_step(ctypes.byref(p), ctypes.byref(s), 0.1, 0.2, 0.3, ctypes.byref(s), None)
    py_s = observers.start(py_p, 0.1, 0.2, 0.0)
    for _ in range(3):
        py_s = observers.step(py_p, py_s, 0.1, 0.2, 0.3)
    before = bytes(s)
    status = model_lib.hpdob_observer_step(ctypes.byref(p), ctypes.byref(s), *args, ctypes.byref(s), ctypes.byref(why))
    expected = cm.python_refusal(observers.step, py_p, py_s, *args)
    assert expected[0] == "NonFiniteError"
    assert cm.c_refusal(status, why) == expected
    assert bytes(s) == before
