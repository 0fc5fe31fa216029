"""Steady errors for polynomial disturbances, and the printed eq. (19) erratum.

All from the recurrences (see ``test_oracle_error_recurrences``), ``e = tau - tau_hat``,
``e(k+1) = (1 - g) e(k) + Delta_tau(k) - Delta_hat(k)``, ``Delta_hat = sum_j w_j tau_hat_p(k-j)``,
``tau_hat_p = tau - e_p`` with ``e_p`` obeying eq. (9) with ``g_p``:

* constant ``tau``: ``Delta_tau = 0`` and, after the transient, ``Delta_hat = (sum_j w_j) tau``.
  With ``sum w_j = 0`` (eq. 18, corrected eq. 19) every error decays to 0 like ``(1 - g)^k``.
  The printed eq. (19) weights ``3/2, -2, 3/2`` sum to 1, so ``Delta_hat -> tau`` and
  ``g_o e_o = -tau``: steady error ``-tau / g_o``.
* ramp ``tau(k) = tau0 + rate Ts k``: ``Delta_tau = rate Ts``. DOb/predictor: ``g e = rate Ts``,
  ``e = Ts rate / g``. HPDOb: ``e_p`` is constant, so ``Delta_hat`` is ``W`` applied to the ramp,
  ``sum_j w_j (-j) rate Ts = rate Ts`` for both ``(1, -1)`` and ``(3/2, -2, 1/2)``; hence
  ``Delta_tau - Delta_hat = 0`` and ``e_o -> 0``.
* quadratic ``tau(k) = tau0 + c k^2`` (``c = acc Ts^2 / 2``): ``Delta_tau = c (2k + 1)``; the DOb
  / predictor error tends to ``alpha k + beta`` with ``alpha = 2c/g``, ``beta = (c - alpha)/g``.
  HPDOb1: ``Delta_hat = c (2k - 1) - alpha_p``, so ``e_o -> 2c (1 + 1/g_p) / g_o``;
  HPDOb2: ``Delta_hat = 2ck - alpha_p``, so ``e_o -> c (1 + 2/g_p) / g_o``.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import paper_oracle as po
from oracle_harness import NominalCase, ObserverCase, core_params, make_scenario, run_core

N_SAMPLES = 3000
TAIL = 200          # samples checked at the end
STEADY_TOL = 1e-9   # relative to max|tau|

NOMINALS = [NominalCase("paper", 0.125, 0.045, 1e-4), NominalCase("heavy-slow", 2.0, 5.0, 1e-3)]
OBSERVERS = [
    ObserverCase(0, 0.05, 0.05), ObserverCase(0, 0.15, 0.15), ObserverCase(0, 1.0, 1.0),
    ObserverCase(0, 1.9, 1.9),
    ObserverCase(1, 0.15, 0.15), ObserverCase(1, 0.05, 0.5), ObserverCase(1, 1.0, 0.3),
    ObserverCase(1, 1.9, 1.9),
    ObserverCase(2, 0.15, 0.15), ObserverCase(2, 0.05, 0.5), ObserverCase(2, 1.0, 0.3),
    ObserverCase(2, 1.9, 1.9),
]
OBS_IDS = [c.id for c in OBSERVERS]
NOM_IDS = [n.name for n in NOMINALS]

TAU0 = 0.7
RATE = 10.0      # N.m/s
ACC = 20.0       # N.m/s^2


def u_extra(n: int) -> np.ndarray:
    return np.random.default_rng(99).normal(0.0, 0.5, n)


@functools.lru_cache(maxsize=None)
def scenario(nominal: NominalCase, shape: str):
    k = np.arange(N_SAMPLES + 1)
    t = k * nominal.Ts
    tau = {"constant": TAU0 + 0.0 * t,
           "ramp": TAU0 + RATE * t,
           "quadratic": TAU0 + 0.5 * ACC * t * t}[shape]
    return make_scenario(nominal, tau, u_extra(N_SAMPLES))


def core_errors(nominal, case, sc, tau_hat_start=0.0):
    run = run_core(core_params(nominal, case), sc.x, sc.u, tau_hat_start)
    return sc.tau - run.tau_hat, sc.tau - run.tau_hat_p, run


@pytest.mark.parametrize("case", OBSERVERS, ids=OBS_IDS)
@pytest.mark.parametrize("nominal", NOMINALS, ids=NOM_IDS)
def test_constant_disturbance_zero_steady_error(nominal, case):
    sc = scenario(nominal, "constant")
    e_o, e_p, _ = core_errors(nominal, case, sc)
    atol = STEADY_TOL * TAU0
    np.testing.assert_allclose(e_o[-TAIL:], 0.0, rtol=0, atol=atol)
    if case.order:
        np.testing.assert_allclose(e_p[-TAIL:], 0.0, rtol=0, atol=atol)


@pytest.mark.parametrize("case", OBSERVERS, ids=OBS_IDS)
@pytest.mark.parametrize("nominal", NOMINALS, ids=NOM_IDS)
def test_ramp_steady_error(nominal, case):
    """DOb: ``Ts rate / g``; HPDOb1/2: 0 (predictor: ``Ts rate / g_p``)."""
    sc = scenario(nominal, "ramp")
    e_o, e_p, _ = core_errors(nominal, case, sc)
    atol = STEADY_TOL * np.max(np.abs(sc.tau))
    expected = nominal.Ts * RATE / case.g_o if case.order == 0 else 0.0
    np.testing.assert_allclose(e_o[-TAIL:], expected, rtol=0, atol=atol)
    if case.order:
        np.testing.assert_allclose(e_p[-TAIL:], nominal.Ts * RATE / case.g_p, rtol=0, atol=atol)


@pytest.mark.parametrize("case", OBSERVERS, ids=OBS_IDS)
@pytest.mark.parametrize("nominal", NOMINALS, ids=NOM_IDS)
def test_quadratic_steady_error(nominal, case):
    """DOb error ``alpha k + beta`` grows; HPDOb1 ``2c(1 + 1/g_p)/g_o``; HPDOb2 ``c(1 + 2/g_p)/g_o``."""
    sc = scenario(nominal, "quadratic")
    e_o, _, _ = core_errors(nominal, case, sc)
    c = 0.5 * ACC * nominal.Ts ** 2
    k = np.arange(N_SAMPLES + 1)[-TAIL:]
    g_o, g_p = case.g_o, case.g_p
    if case.order == 0:
        alpha = 2.0 * c / g_o
        expected = alpha * k + (c - alpha) / g_o
    elif case.order == 1:
        expected = np.full(TAIL, 2.0 * c * (1.0 + 1.0 / g_p) / g_o)
    else:
        expected = np.full(TAIL, c * (1.0 + 2.0 / g_p) / g_o)
    np.testing.assert_allclose(e_o[-TAIL:], expected, rtol=1e-6,
                               atol=1e-12 * np.max(np.abs(sc.tau)))


HPDOB2_CASES = [c for c in OBSERVERS if c.order == 2]


@pytest.mark.parametrize("case", HPDOB2_CASES, ids=[c.id for c in HPDOB2_CASES])
@pytest.mark.parametrize("nominal", NOMINALS, ids=NOM_IDS)
def test_printed_eq19_is_biased_and_core_uses_corrected(nominal, case):
    """Printed eq. (19) (3/2, -2, 3/2): steady error ``-tau0/g_o`` for a constant disturbance;
    the corrected (3/2, -2, 1/2) gives 0, and the core's order 2 is the corrected one."""
    sc = scenario(nominal, "constant")
    printed = po.run_observer(sc.model, case.g_o, case.g_p, po.PRINTED_EQ19_WEIGHTS, sc.x, sc.u)
    corrected = po.run_observer(sc.model, case.g_o, case.g_p, po.HPDOB2_WEIGHTS, sc.x, sc.u)
    e_printed = sc.tau - printed.tau_hat
    e_corrected = sc.tau - corrected.tau_hat
    np.testing.assert_allclose(e_printed[-TAIL:], -TAU0 / case.g_o, rtol=1e-9)
    assert np.min(np.abs(e_printed[-TAIL:])) > 0.5 * TAU0  # of the order of the disturbance, or more
    np.testing.assert_allclose(e_corrected[-TAIL:], 0.0, rtol=0, atol=STEADY_TOL * TAU0)

    _, _, core = core_errors(nominal, case, sc)
    assert po.normwise_relative(core.tau_hat, corrected.tau_hat) <= 1e-12
    assert po.normwise_relative(core.tau_hat, printed.tau_hat) > 0.1
    np.testing.assert_allclose(core.delta_hat[-TAIL:], 0.0, rtol=0, atol=STEADY_TOL * TAU0)
