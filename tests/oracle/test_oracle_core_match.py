"""The core's observers equal the independent matrix-form oracle.

On the exact discrete nominal plant ``x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k)`` (eq. 4) driven
by seeded random and by structured ``u``, ``tau``, the core (``start``/``step``) and
:func:`paper_oracle.run_observer` (eq. 5-8, 10-12, 15-19, 21 in matrix form) give the same
``tau_hat``, ``tau_hat_p``, ``delta_hat`` to ``max|diff| / max|oracle| <= 1e-12``.

Round-off bound: ``tau_hat = z_hat - L^T x`` (eq. 8) cancels ``|L^T x| ~ g Jn |x| / Ts``, so two
correct implementations agree to about ``eps g |L^T x| / |tau|``; the scenarios keep ``|x|`` small
by a feedback (it never uses the observer) so that 1e-12 is a meaningful bound.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import paper_oracle as po
from oracle_harness import (NominalCase, ObserverCase, core_params, make_scenario, random_signals,
                            run_core, structured_signals)

N_SAMPLES = 2000
RTOL = 1e-12
TAU_HAT_START = 0.7

NOMINALS = [
    NominalCase("paper", 0.125, 0.045, 1e-4),
    NominalCase("frictionless", 0.125, 0.0, 1e-4),
    NominalCase("heavy-slow", 2.0, 5.0, 1e-3),
    NominalCase("light-fast", 0.01, 0.001, 1e-5),
]
OBSERVERS = [
    ObserverCase(0, 0.05, 0.05), ObserverCase(0, 0.15, 0.15), ObserverCase(0, 0.5, 0.5),
    ObserverCase(0, 1.0, 1.0), ObserverCase(0, 1.9, 1.9),
    ObserverCase(1, 0.15, 0.15), ObserverCase(1, 0.35, 0.8), ObserverCase(1, 1.5, 0.1),
    ObserverCase(2, 0.15, 0.15), ObserverCase(2, 0.5, 1.2), ObserverCase(2, 1.9, 0.05),
]
SIGNALS = ["random", "structured"]


@functools.lru_cache(maxsize=None)
def scenario(nominal: NominalCase, kind: str):
    if kind == "random":
        u, tau = random_signals(N_SAMPLES + 1, seed=20240611)
    else:
        u, tau = structured_signals(N_SAMPLES + 1, nominal.Ts)
    return make_scenario(nominal, tau, u)


def both_runs(nominal: NominalCase, case: ObserverCase, kind: str):
    sc = scenario(nominal, kind)
    oracle = po.run_observer(sc.model, case.g_o, case.g_p, po.WEIGHTS_BY_ORDER[case.order],
                             sc.x, sc.u, TAU_HAT_START)
    core, histories = run_core(core_params(nominal, case), sc.x, sc.u, TAU_HAT_START,
                               with_history=True)
    return oracle, core, histories


def assert_normwise(got, ref, rtol, what):
    err = po.normwise_relative(got, ref)
    assert err <= rtol, f"{what}: max|diff|/max|oracle| = {err:.3e} > {rtol:.0e}"


@pytest.mark.parametrize("kind", SIGNALS)
@pytest.mark.parametrize("case", OBSERVERS, ids=[c.id for c in OBSERVERS])
@pytest.mark.parametrize("nominal", NOMINALS, ids=[n.name for n in NOMINALS])
def test_core_equals_matrix_oracle(nominal, case, kind):
    oracle, core, _ = both_runs(nominal, case, kind)
    assert_normwise(core.tau_hat, oracle.tau_hat, RTOL, "tau_hat")
    # the auxiliary variables carry no cancellation: they agree much closer
    assert_normwise(core.z, oracle.z, 1e-14, "z_hat")
    if case.order:
        assert_normwise(core.tau_hat_p, oracle.tau_hat_p, RTOL, "tau_hat_p")
        assert_normwise(core.delta_hat, oracle.delta_hat, RTOL, "delta_hat")
        assert_normwise(core.z_p, oracle.z_p, 1e-14, "z_p")
    else:
        # the conventional DOb reports no predictor and no change estimate
        np.testing.assert_array_equal(core.tau_hat_p, 0.0)
        np.testing.assert_array_equal(core.delta_hat, 0.0)


@pytest.mark.parametrize("case", [c for c in OBSERVERS if c.order],
                         ids=[c.id for c in OBSERVERS if c.order])
def test_history_and_start(case):
    """``history`` after sample ``k`` is ``(tau_hat_p(k-1), ..., tau_hat_p(k-N))``; start values."""
    nominal = NOMINALS[0]
    oracle, core, histories = both_runs(nominal, case, "random")
    order = case.order
    scale = np.max(np.abs(oracle.tau_hat_p))
    expected = np.array([[oracle.tau_hat_p[max(k - j, 0)] for j in range(1, order + 1)]
                         for k in range(len(histories))])
    np.testing.assert_allclose(np.array(histories), expected, rtol=0, atol=RTOL * scale)
    # docs/design.md section 2: tau_hat(0) = tau_hat_p(0) = tau_hat_start, Delta_hat(0) = 0
    np.testing.assert_allclose([core.tau_hat[0], core.tau_hat_p[0], core.delta_hat[0]],
                               [TAU_HAT_START, TAU_HAT_START, 0.0], rtol=0, atol=1e-12)
