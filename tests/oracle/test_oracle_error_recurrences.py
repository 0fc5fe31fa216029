"""The error recurrences eq. (9) and (20) hold to round-off.

Which ``tau`` is estimated
--------------------------
On the exact discrete nominal plant ``x(k+1) = A_D x(k) + B_D u(k) - D_D tau(k)`` (eq. 4),
``tau(k)`` is the disturbance acting over ``[t_k, t_{k+1}]``. Under the docs/design.md section 2 timing,
the observer at sample ``k`` advances ``z_hat`` from ``k-1`` with ``x(k-1)``, ``u(k-1)`` and
``Delta_hat(k-1)`` and outputs ``tau_hat(k) = z_hat(k) - L^T x(k)``. Eliminating ``z_hat`` with
``L^T (A_D x(k-1) + B_D u(k-1) - x(k)) = L^T D_D tau(k-1) = g tau(k-1)`` gives

    tau_hat(k) = (1 - g) tau_hat(k-1) + g tau(k-1) + Delta_hat(k-1),

so ``tau_hat(k)`` uses measurements that carry ``tau`` only up to ``tau(k-1)``, and it is the
estimate of ``tau(k)``: with the paper's ``z(k) = tau(k) + L^T x(k)`` (eq. 5/15) the error is
``e(k) = z(k) - z_hat(k) = tau(k) - tau_hat(k)`` and

    e(k+1) = (1 - g) e(k) + Delta_tau(k) - Delta_hat(k),   Delta_tau(k) = tau(k+1) - tau(k),

which is eq. (9) (``Delta_hat = 0``, DOb and predictor with ``g_p``) and eq. (20) (HPDOb, ``g_o``),
with ``e(0) = tau(0) - tau_hat_start``. The tests check these identities on the core's outputs
(and, as a self-check, on the oracle's) to round-off: ``max|residual| <= 1e-12 max|tau|``.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import paper_oracle as po
from oracle_harness import (NominalCase, ObserverCase, core_params, make_scenario, random_signals,
                            run_core, structured_signals)

N_SAMPLES = 2000
TOL = 1e-12
TAU_HAT_START = -0.4

NOMINALS = [NominalCase("paper", 0.125, 0.045, 1e-4), NominalCase("heavy-slow", 2.0, 5.0, 1e-3)]
OBSERVERS = [
    ObserverCase(0, 0.15, 0.15), ObserverCase(0, 0.8, 0.8), ObserverCase(0, 1.9, 1.9),
    ObserverCase(1, 0.15, 0.15), ObserverCase(1, 0.6, 1.7), ObserverCase(1, 1.2, 0.05),
    ObserverCase(2, 0.15, 0.15), ObserverCase(2, 0.6, 1.7), ObserverCase(2, 1.9, 0.3),
]
SOURCES = ["core", "oracle"]


@functools.lru_cache(maxsize=None)
def scenario(nominal: NominalCase, kind: str):
    if kind == "random":
        u, tau = random_signals(N_SAMPLES + 1, seed=7)
    else:
        u, tau = structured_signals(N_SAMPLES + 1, nominal.Ts)
    return make_scenario(nominal, tau, u)


def observer_run(source: str, nominal: NominalCase, case: ObserverCase, sc):
    if source == "core":
        return run_core(core_params(nominal, case), sc.x, sc.u, TAU_HAT_START)
    return po.run_observer(sc.model, case.g_o, case.g_p, po.WEIGHTS_BY_ORDER[case.order],
                           sc.x, sc.u, TAU_HAT_START)


def residual(e: np.ndarray, tau: np.ndarray, g: float, delta_hat: np.ndarray) -> np.ndarray:
    """``e(k+1) - (1 - g) e(k) - Delta_tau(k) + Delta_hat(k)`` for ``k = 0..N-1``."""
    return e[1:] - (1.0 - g) * e[:-1] - np.diff(tau) + delta_hat[:-1]


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize("kind", ["random", "structured"])
@pytest.mark.parametrize("case", OBSERVERS, ids=[c.id for c in OBSERVERS])
@pytest.mark.parametrize("nominal", NOMINALS, ids=[n.name for n in NOMINALS])
def test_error_recurrences(nominal, case, kind, source):
    sc = scenario(nominal, kind)
    run = observer_run(source, nominal, case, sc)
    scale = np.max(np.abs(sc.tau))
    e_o = sc.tau - run.tau_hat
    delta_hat = run.delta_hat if case.order else np.zeros_like(e_o)
    # start: e(0) = tau(0) - tau_hat_start
    np.testing.assert_allclose(e_o[0], sc.tau[0] - TAU_HAT_START, rtol=0, atol=TOL * scale)
    # eq. (9) for the DOb, eq. (20) for the HPDOb, with the observer's own Delta_hat
    np.testing.assert_allclose(residual(e_o, sc.tau, case.g_o, delta_hat), 0.0,
                               rtol=0, atol=TOL * scale, err_msg="eq. (9)/(20)")
    if case.order:
        # predictor: eq. (9) with g_p
        e_p = sc.tau - run.tau_hat_p
        np.testing.assert_allclose(residual(e_p, sc.tau, case.g_p, np.zeros_like(e_p)), 0.0,
                                   rtol=0, atol=TOL * scale, err_msg="predictor eq. (9)")
        # Delta_hat(k) = sum_j w_j tau_hat_p(k-j), corrected eq. (19) / eq. (18), history at start
        w = po.WEIGHTS_BY_ORDER[case.order]
        tp = run.tau_hat_p
        expected = sum(wj * tp[np.maximum(np.arange(len(tp)) - j, 0)] for j, wj in enumerate(w))
        np.testing.assert_allclose(run.delta_hat, expected, rtol=0,
                                   atol=1e-14 * np.max(np.abs(tp)), err_msg="eq. (18)/(19)")


@pytest.mark.parametrize("case", OBSERVERS, ids=[c.id for c in OBSERVERS])
def test_scalar_form_one_step_prediction(case):
    """``tau_hat(k) = (1 - g) tau_hat(k-1) + g tau(k-1) + Delta_hat(k-1)``: the estimate at ``k``
    uses the disturbance only up to ``tau(k-1)`` (derivation in the module docstring)."""
    nominal = NOMINALS[0]
    sc = scenario(nominal, "random")
    run = observer_run("core", nominal, case, sc)
    delta_hat = run.delta_hat if case.order else np.zeros_like(run.tau_hat)
    predicted = (1.0 - case.g_o) * run.tau_hat[:-1] + case.g_o * sc.tau[:-1] + delta_hat[:-1]
    np.testing.assert_allclose(run.tau_hat[1:], predicted, rtol=0,
                               atol=TOL * np.max(np.abs(sc.tau)))
