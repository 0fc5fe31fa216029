"""The vectorised offline path equals the per-sample core."""

import numpy as np
import pytest

from hpdob_fmu.core.errors import NonFiniteError, ParameterError
from hpdob_fmu.core.observers import make_observer_params, start, step
from hpdob_fmu.estimation.offline import estimate

ORDERS = [0, 1, 2, 3]
IDS = ["dob", "hpdob1", "hpdob2", "order3"]


def _record(seed: int, n: int = 6000):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-4
    q = np.sin(3 * t) + 1e-3 * rng.standard_normal(n)
    qd = 3 * np.cos(3 * t) + 1e-2 * rng.standard_normal(n)
    u = 0.5 * np.sin(7 * t) + 0.1 * rng.standard_normal(n)
    return q, qd, u


def _per_sample(p, q, qd, u, tau_hat_start):
    s = start(p, float(q[0]), float(qd[0]), tau_hat_start)
    rows = [(s.tau_hat, s.tau_hat_p, s.delta_hat)]
    for k in range(1, len(q)):
        s = step(p, s, float(q[k]), float(qd[k]), float(u[k]))
        rows.append((s.tau_hat, s.tau_hat_p, s.delta_hat))
    return np.array(rows).T, s


def _normwise(actual, expected):
    scale = np.max(np.abs(expected))
    return np.max(np.abs(actual - expected)) / scale if scale else np.max(np.abs(actual))


@pytest.mark.parametrize("order", ORDERS, ids=IDS)
def test_offline_equals_per_sample(order):
    q, qd, u = _record(seed=order)
    p = make_observer_params(0.125, 0.045, 1e-4, g_o=0.2, g_p=0.3, order=order)
    expected, final = _per_sample(p, q, qd, u, tau_hat_start=0.1)
    got, got_final = estimate(p, q, qd, u, tau_hat_start=0.1)
    for actual, reference in zip(got, expected):
        assert _normwise(actual, reference) <= 1e-12
    assert got_final.k == final.k == len(q) - 1
    np.testing.assert_allclose(got_final.history, final.history, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS, ids=IDS)
@pytest.mark.parametrize("split", [1, 2, 777, 5999], ids=lambda n: f"split{n}")
def test_chunks_continue_exactly(order, split):
    q, qd, u = _record(seed=10 + order)
    p = make_observer_params(0.125, 0.045, 1e-4, g_o=0.15, g_p=0.15, order=order)
    whole, whole_final = estimate(p, q, qd, u)
    first, state = estimate(p, q[:split], qd[:split], u[:split])
    second, final = estimate(p, q[split:], qd[split:], u[split:], state=state)
    for w, a, b in zip(whole, first, second):
        np.testing.assert_array_equal(np.concatenate((a, b)), w)
    assert final == whole_final


def test_offline_state_continues_in_the_per_sample_core():
    q, qd, u = _record(seed=4, n=300)
    p = make_observer_params(0.125, 0.045, 1e-4, g_o=0.15, g_p=0.15, order=2)
    _, state = estimate(p, q[:200], qd[:200], u[:200])
    expected, _ = _per_sample(p, q, qd, u, 0.0)
    for k in range(200, 300):
        state = step(p, state, float(q[k]), float(qd[k]), float(u[k]))
        assert abs(state.tau_hat - expected[0][k]) <= 1e-12 * np.max(np.abs(expected[0]))


@pytest.mark.parametrize("name", ["q", "qd", "u_prev"])
def test_non_finite_sample_is_named(name):
    q, qd, u = _record(seed=1, n=50)
    arrays = dict(q=q, qd=qd, u_prev=u)
    arrays[name] = arrays[name].copy()
    arrays[name][17] = np.nan
    p = make_observer_params(0.125, 0.045, 1e-4, g_o=0.15)
    with pytest.raises(NonFiniteError, match=rf"{name}\[17\] = nan"):
        estimate(p, **arrays)


def test_mismatched_lengths_are_refused():
    p = make_observer_params(0.125, 0.045, 1e-4, g_o=0.15)
    with pytest.raises(ParameterError, match="same length, got 3, 2, 3"):
        estimate(p, [0.0] * 3, [0.0] * 2, [0.0] * 3)
