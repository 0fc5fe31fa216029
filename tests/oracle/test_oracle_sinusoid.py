"""Sinusoidal disturbances: simulated steady error = analytic error transfer function.

Transfer functions (input: the sequence ``tau(k)``, z-transform ``T``), from the recurrences
``e(k+1) = (1 - g) e(k) + Delta_tau(k) - Delta_hat(k)``:

* DOb / predictor, eq. (9): ``z E = (1 - g) E + (z - 1) T``, so ``E/T = (z - 1)/(z - 1 + g)``;
  the predictor output is ``tau_hat_p = T - E_p = P(z) T``, ``P = g_p/(z - 1 + g_p)``.
* change model, eq. (18)/(19): ``Delta_hat = W(z) tau_hat_p``, ``W(z) = sum_j w_j z^{-j}``.
* HPDOb, eq. (20): ``(z - 1 + g_o) E_o = (z - 1) T - W(z) P(z) T``, so
  ``E_o/T = ((z - 1) - W(z) g_p/(z - 1 + g_p)) / (z - 1 + g_o)``.

For ``tau(k) = A sin(theta k + phi) + tau_c`` (``theta = 2 pi f Ts``), after the transients
(poles ``1 - g_o``, ``1 - g_p``) the error is ``A |H| sin(theta k + phi + arg H)`` with
``H = E/T(e^{j theta})`` and no constant part (``E/T(1) = 0`` since ``W(1) = 0``). The complex
``H`` (magnitude and phase) is fitted by least squares over an integer number of periods.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import paper_oracle as po
from oracle_harness import NominalCase, ObserverCase, core_params, make_scenario, run_core

NOMINAL = NominalCase("paper", 0.125, 0.045, 1e-4)
FREQUENCIES = [1.0, 10.0, 100.0, 1000.0, 2500.0]   # Hz; 2500 Hz = 4 samples per period
BURN_IN = 2000
MIN_WINDOW = 2000
AMPLITUDE = 1.0
PHASE = 0.4
OFFSET = 0.3
RTOL = 1e-6

OBSERVERS = [
    ObserverCase(0, 0.15, 0.15), ObserverCase(0, 1.0, 1.0), ObserverCase(0, 1.8, 1.8),
    ObserverCase(1, 0.15, 0.15), ObserverCase(1, 0.5, 1.2),
    ObserverCase(2, 0.15, 0.15), ObserverCase(2, 0.5, 1.2), ObserverCase(2, 1.5, 0.3),
]


def window(f: float):
    """Samples per period and the fit window (an integer number of periods)."""
    per = 1.0 / (f * NOMINAL.Ts)
    samples = round(per)
    assert abs(per - samples) < 1e-9, "choose frequencies with an integer period in samples"
    return samples, samples * max(1, math.ceil(MIN_WINDOW / samples))


@functools.lru_cache(maxsize=None)
def scenario(f: float):
    _, n_fit = window(f)
    k = np.arange(BURN_IN + n_fit)
    theta = 2.0 * np.pi * f * NOMINAL.Ts
    tau = AMPLITUDE * np.sin(theta * k + PHASE) + OFFSET
    return make_scenario(NOMINAL, tau), theta


def fitted(y, theta):
    """Fit over the last window; returns ``(H, offset, residual)`` normalised by ``AMPLITUDE``."""
    k = np.arange(len(y))[BURN_IN:]
    h, c, res = po.fit_sinusoid(y[BURN_IN:], theta, k, PHASE)
    return h / AMPLITUDE, c, res


def assert_tf(got: complex, expected: complex, offset: float, res, what: str):
    mag = abs(expected)
    assert abs(got - expected) <= RTOL * mag, (
        f"{what}: fitted H = {got:.12g}, analytic H = {expected:.12g}, "
        f"|diff|/|H| = {abs(got - expected) / mag:.2e}")
    assert abs(offset) <= RTOL * mag * AMPLITUDE, f"{what}: steady offset {offset:.3e}"
    assert np.max(np.abs(res)) <= RTOL * mag * AMPLITUDE, f"{what}: not a pure sinusoid"


@pytest.mark.parametrize("case", OBSERVERS, ids=[c.id for c in OBSERVERS])
@pytest.mark.parametrize("f", FREQUENCIES, ids=[f"{f:g}Hz" for f in FREQUENCIES])
def test_sinusoid_error_matches_transfer_function(f, case):
    sc, theta = scenario(f)
    run = run_core(core_params(NOMINAL, case), sc.x, sc.u)
    z = np.exp(1j * theta)
    weights = po.WEIGHTS_BY_ORDER[case.order]

    h, c, res = fitted(sc.tau - run.tau_hat, theta)
    expected = (po.dob_error_tf(z, case.g_o) if case.order == 0
                else po.hpdob_error_tf(z, case.g_o, case.g_p, weights))
    assert_tf(h, complex(expected), c, res, "E_o/T")

    if case.order:
        h, c, res = fitted(sc.tau - run.tau_hat_p, theta)
        assert_tf(h, complex(po.dob_error_tf(z, case.g_p)), c, res, "predictor E_p/T")
        h, c, res = fitted(run.delta_hat, theta)
        expected = po.change_model_tf(z, weights) * po.predictor_tf(z, case.g_p)
        assert_tf(h, complex(expected), c, res, "Delta_hat/T = W P")


def test_transfer_functions_small_angle():
    """Low-frequency behaviour of the analytic TFs (independent of any simulation):
    ``|E/T| ~ theta/g`` (DOb), ``~ theta^2 (1 + 1/g_p)/g_o`` (HPDOb1),
    ``~ theta^2 (1/2 + 1/g_p)/g_o`` (HPDOb2) as ``theta -> 0``; cf. the quadratic steady errors."""
    theta = 1e-4
    z = np.exp(1j * theta)
    g_o, g_p = 0.15, 0.3
    np.testing.assert_allclose(abs(po.dob_error_tf(z, g_o)), theta / g_o, rtol=1e-3)
    np.testing.assert_allclose(abs(po.hpdob_error_tf(z, g_o, g_p, po.HPDOB1_WEIGHTS)),
                               theta ** 2 * (1 + 1 / g_p) / g_o, rtol=1e-3)
    np.testing.assert_allclose(abs(po.hpdob_error_tf(z, g_o, g_p, po.HPDOB2_WEIGHTS)),
                               theta ** 2 * (0.5 + 1 / g_p) / g_o, rtol=1e-3)
