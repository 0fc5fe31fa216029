"""Unit tests of the observer core: parameter validation, coefficients, timing, state records."""

import math

import numpy as np
import pytest

from hpdob_fmu.core.errors import HpdobError, NonFiniteError, ParameterError, UsageError
from hpdob_fmu.core.observers import (
    MAX_ORDER,
    Observer,
    change_weights,
    make_observer_params,
    start,
    step,
)

PAPER = dict(Jn=0.125, bn=0.045, Ts=1e-4)


@pytest.mark.parametrize(
    "order, expected",
    [(0, ()), (1, (1.0, -1.0)), (2, (1.5, -2.0, 0.5)), (3, (5 / 3, -2.5, 1.0, -1 / 6))],
    ids=["dob", "eq18", "eq19-corrected", "third-order"],
)
def test_change_weights_are_backward_difference_taylor(order, expected):
    np.testing.assert_allclose(change_weights(order), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("order", range(1, MAX_ORDER + 1), ids=lambda n: f"order{n}")
def test_change_weights_are_exact_for_constants_and_ramps(order):
    """Every Taylor model of order >= 1 predicts no change of a constant and the exact change of a ramp.

    (The backward-difference Taylor model of eq. 13-14 is not exact for higher polynomials: its
    derivative estimates are first-order accurate; e.g. order 2 on t^2 at t = 10 predicts 20, not 21.)
    """
    w = np.array(change_weights(order))
    k = np.arange(order + 1)
    assert abs(w.sum()) < 1e-14
    np.testing.assert_allclose(w @ (10.0 - k), 1.0, rtol=1e-13)


def test_second_order_change_model_on_a_parabola():
    w = np.array(change_weights(2))
    np.testing.assert_allclose(w @ (10.0 - np.arange(3)) ** 2, 20.0, rtol=1e-14)


@pytest.mark.parametrize("g", [0.01, 0.15, 1.0, 1.99])
def test_gain_rule_places_the_error_pole(g):
    p = make_observer_params(**PAPER, g_o=g, g_p=g, order=1)
    for coefficients in (p.observer, p.predictor):
        ld = coefficients.l1 * p.model.b1 + coefficients.l2 * p.model.b2
        assert coefficients.l1 == coefficients.l2
        assert math.isclose(ld, g, rel_tol=1e-14)
        assert math.isclose(coefficients.a, 1.0 - g, rel_tol=1e-13, abs_tol=1e-15)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(Jn=0.0), "Jn = 0.0 must be > 0"),
        (dict(Jn=-1.0), "Jn = -1.0 must be > 0"),
        (dict(bn=-0.1), "bn = -0.1 must be >= 0"),
        (dict(Ts=0.0), "Ts = 0.0 must be > 0"),
        (dict(Ts=math.inf), "Ts = inf must be finite"),
        (dict(g_o=0.0), "g_o = 0.0 must satisfy 0 < g_o < 2"),
        (dict(g_o=2.0), "g_o = 2.0 must satisfy"),
        (dict(g_p=-0.5), "g_p = -0.5 must satisfy 0 < g_p < 2"),
        (dict(g_p=math.nan), "g_p = nan must be finite"),
        (dict(g_p=None), "g_p = None"),
        (dict(order=-1), "order = -1 must be an integer"),
        (dict(order=1.5), "order = 1.5 must be an integer"),
        (dict(Jn="heavy"), "Jn = 'heavy' is not a number"),
    ],
    ids=["Jn-zero", "Jn-negative", "bn-negative", "Ts-zero", "Ts-inf", "g_o-zero", "g_o-two",
         "g_p-negative", "g_p-nan", "g_p-missing", "order-negative", "order-float", "Jn-text"],
)
def test_bad_parameters_name_parameter_value_and_bound(kwargs, fragment):
    arguments = dict(PAPER, g_o=0.15, g_p=0.15, order=1)
    arguments.update(kwargs)
    with pytest.raises(ParameterError, match=fragment.replace("(", r"\(").replace(".", r"\.")) as info:
        make_observer_params(**arguments)
    assert isinstance(info.value, ValueError) and isinstance(info.value, HpdobError)


def test_dob_gain_is_called_g_in_messages():
    with pytest.raises(ParameterError, match=r"^g = 2\.5 must satisfy"):
        make_observer_params(**PAPER, g_o=2.5)


@pytest.mark.parametrize("order", [0, 1, 2])
def test_start_gives_tau_hat_start_and_zero_change(order):
    p = make_observer_params(**PAPER, g_o=0.3, g_p=0.2, order=order)
    s = start(p, 0.7, -1.1, tau_hat_start=0.25)
    assert s.k == 0 and s.tau_hat == 0.25 and s.delta_hat == 0.0
    assert len(s.history) == order
    if order:
        assert s.tau_hat_p == 0.25 and s.history == (0.25,) * order


@pytest.mark.parametrize("order", [0, 1, 2])
def test_constant_inputs_at_rest_keep_the_estimate(order):
    """At rest with u = 0 and tau_hat_start = 0 the nominal plant is consistent: estimate stays 0."""
    p = make_observer_params(**PAPER, g_o=0.15, g_p=0.15, order=order)
    s = start(p, 0.3, 0.0)
    for _ in range(50):
        s = step(p, s, 0.3, 0.0, 0.0)
    assert abs(s.tau_hat) < 1e-12 and s.k == 50


def test_conventional_dob_is_hpdob_with_zero_change():
    """docs/design.md section 2: the DOb is the HPDOb with Delta_hat = 0.

    Both share the observer-loop coefficients for the same gain, and from the same observer state
    the HPDOb's z update is the DOb's own step plus exactly the stored Delta_hat(k-1) (one rounding,
    so equal to the bit), at every sample of a random run.
    """
    rng = np.random.default_rng(3)
    dob = make_observer_params(**PAPER, g_o=0.2, order=0)
    hp = make_observer_params(**PAPER, g_o=0.2, g_p=0.4, order=1)
    assert dob.observer == hp.observer
    s = start(hp, 0.0, 0.0)
    changes = []
    for q, qd, u in rng.standard_normal((30, 3)):
        as_dob = s._replace(z_p=0.0, tau_hat_p=0.0, delta_hat=0.0, history=())
        nxt = step(hp, s, q, qd, u)
        assert nxt.z == step(dob, as_dob, q, qd, u).z + s.delta_hat
        changes.append(s.delta_hat)
        s = nxt
    assert s.k == 30 and min(map(abs, changes[1:])) > 0.0  # the change term was at work throughout


def test_step_delta_uses_the_previous_samples():
    """Delta_hat(k) = 3/2 tau_p(k) - 2 tau_p(k-1) + 1/2 tau_p(k-2) with the stored history."""
    rng = np.random.default_rng(5)
    p = make_observer_params(**PAPER, g_o=0.15, g_p=0.3, order=2)
    s = start(p, 0.0, 0.0)
    taus = [s.tau_hat_p]
    for q, qd, u in rng.standard_normal((10, 3)):
        s = step(p, s, q, qd, u)
        taus.append(s.tau_hat_p)
    expected = 1.5 * taus[-1] - 2.0 * taus[-2] + 0.5 * taus[-3]
    assert math.isclose(s.delta_hat, expected, rel_tol=1e-12, abs_tol=1e-12)
    assert s.history == (taus[-2], taus[-3])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", ["q", "qd", "u_prev"])
def test_non_finite_input_is_refused_and_state_kept(which, bad):
    p = make_observer_params(**PAPER, g_o=0.15, g_p=0.15, order=2)
    s = step(p, start(p, 0.0, 0.0), 0.01, 0.1, 0.2)
    twin = step(p, start(p, 0.0, 0.0), 0.01, 0.1, 0.2)  # the same state, never offered the bad input
    hash(s)  # raises if any field is mutable: then a refused step could have changed it in place
    inputs = dict(q=0.02, qd=0.1, u_prev=0.2)
    inputs[which] = bad
    with pytest.raises(NonFiniteError, match=f"{which.replace('_prev', '')} = "):
        step(p, s, **inputs)
    assert s == twin
    assert step(p, s, 0.02, 0.1, 0.2) == step(p, twin, 0.02, 0.1, 0.2)  # the caller goes on as if never refused


def test_overflowing_estimate_is_refused():
    p = make_observer_params(**PAPER, g_o=0.15, order=0)
    s = start(p, 0.0, 0.0)
    with pytest.raises(NonFiniteError, match="sample 1: the estimate is not finite"):
        step(p, s, 1e308, 1e308, 0.0)


def test_wrapper_calls_the_pure_functions():
    p = make_observer_params(**PAPER, g_o=0.15, g_p=0.15, order=1)
    wrapper = Observer(p)
    with pytest.raises(UsageError, match="before Observer.start"):
        wrapper.step(0.0, 0.0, 0.0)
    assert wrapper.start(0.1, 0.2, 0.5) == 0.5
    s = start(p, 0.1, 0.2, 0.5)
    for q, qd, u in [(0.1, 0.3, 1.0), (0.2, 0.1, -1.0)]:
        s = step(p, s, q, qd, u)
        assert wrapper.step(q, qd, u) == s.tau_hat
    assert wrapper.state == s
