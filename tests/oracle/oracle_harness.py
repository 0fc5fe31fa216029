"""Harness for the oracle tests: drive the core's public observer API and build test signals.

The core (:mod:`hpdob_fmu.core.observers`) is used only through ``make_observer_params``,
``start`` and ``step``; the reference maths lives in :mod:`paper_oracle`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hpdob_fmu.core.observers import make_observer_params, start, step
from paper_oracle import OracleRun, nominal_model


class ObserverCase(NamedTuple):
    """One observer configuration: ``order`` 0 (DOb), 1 (HPDOb1), 2 (HPDOb2)."""

    order: int
    g_o: float
    g_p: float

    @property
    def id(self) -> str:
        name = {0: "DOb", 1: "HPDOb1", 2: "HPDOb2"}[self.order]
        return f"{name}-g{self.g_o:g}" + (f"-gp{self.g_p:g}" if self.order else "")


class NominalCase(NamedTuple):
    """Nominal servo parameters and sampling period."""

    name: str
    Jn: float
    bn: float
    Ts: float


def core_params(nominal: NominalCase, case: ObserverCase):
    """``ObserverParams`` of the core for a test case."""
    g_p = case.g_p if case.order else None
    return make_observer_params(nominal.Jn, nominal.bn, nominal.Ts, case.g_o, g_p, order=case.order)


def run_core(params, x: np.ndarray, u: np.ndarray, tau_hat_start: float = 0.0,
             with_history: bool = False):
    """Feed ``x(0..N)`` and ``u(0..N-1)`` to the core with the docs/design.md section 2 timing.

    Returns an :class:`paper_oracle.OracleRun` (and the list of histories if asked).
    """
    n = len(x) - 1
    out = np.empty((5, n + 1))
    histories = []
    s = start(params, float(x[0, 0]), float(x[0, 1]), tau_hat_start)
    for k in range(n + 1):
        if k:
            s = step(params, s, float(x[k, 0]), float(x[k, 1]), float(u[k - 1]))
        assert s.k == k
        out[:, k] = (s.tau_hat, s.tau_hat_p, s.delta_hat, s.z, s.z_p)
        if with_history:
            histories.append(tuple(s.history))
    run = OracleRun(*out)
    return (run, histories) if with_history else run


def random_signals(n: int, seed: int):
    """Seeded random input ``u`` (N.m) and a random-walk-plus-white disturbance ``tau`` (N.m)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 1.0, n)
    tau = 0.3 + np.cumsum(rng.normal(0.0, 0.05, n)) + rng.normal(0.0, 0.2, n)
    return u, tau


def structured_signals(n: int, Ts: float):
    """Steps, a ramp, a sinusoid and a smoothed Coulomb-like term, deterministic."""
    t = np.arange(n) * Ts
    T = n * Ts
    u = 0.5 * (t >= 0.2 * T) + 0.3 * np.sin(2 * np.pi * 3.0 / T * t)
    tau = (0.2 + 0.8 * (t >= 0.4 * T) + 2.0 * t / T
           + 0.4 * np.sin(2 * np.pi * 7.0 / T * t + 0.3)
           + 0.25 * np.tanh(np.cos(2 * np.pi * 2.0 / T * t) / 0.05))
    return u, tau


def stabilising_feedback(model, x: np.ndarray, omega: float = 100.0) -> float:
    """Critically damped state feedback ``u = -Jn (omega^2 q + 2 omega qd)`` (``Jn = 1/B_C[1]``).

    It keeps the open-loop plant bounded; it never uses an observer output.
    """
    J = 1.0 / model.B_C[1]
    return float(-J * (omega * omega * x[0] + 2.0 * omega * x[1]))


def simulate_plant_with_feedback(model, x0, tau: np.ndarray, u_extra: np.ndarray | None = None,
                                 omega: float = 100.0):
    """Exact discrete plant, eq. (4), with ``u(k) = stabilising_feedback(x(k), omega) + u_extra(k)``.

    The feedback keeps ``|x|`` of order one, which bounds the round-off of eq. (8): ``tau_hat`` is
    the difference of ``z_hat`` and ``L^T x``, ``|L| ~ g Jn / Ts``, so the attainable agreement of
    two correct implementations is about ``eps g Jn max|x| / (Ts max|tau|)``. The observer error
    does not depend on ``u`` on the exact nominal plant. With ``omega Ts = 0.01`` the velocity
    excursions scale like ``tau / (Jn omega)``, so the conditioning ``~ g / (omega Ts)`` is the same
    for every ``Jn``, ``Ts``. Returns ``(x, u)``.
    """
    n = len(tau)
    u_extra = np.zeros(n) if u_extra is None else u_extra
    x = np.empty((n + 1, 2))
    u = np.empty(n)
    x[0] = x0
    for k in range(n):
        u[k] = stabilising_feedback(model, x[k], omega) + u_extra[k]
        x[k + 1] = model.A_D @ x[k] + model.B_D * u[k] - model.D_D * tau[k]
    return x, u


class Scenario(NamedTuple):
    """Exact discrete nominal plant run: ``x(0..N)``, ``u(0..N-1)`` and ``tau(0..N)``.

    ``tau(N)`` does not act on ``x`` (it acts over ``[t_N, t_{N+1}]``) but is what ``tau_hat(N)``
    estimates.
    """

    model: object
    x: np.ndarray
    u: np.ndarray
    tau: np.ndarray


X0 = (2e-3, -1e-2)


def make_scenario(nominal: NominalCase, tau: np.ndarray, u_extra: np.ndarray | None = None,
                  x0=X0) -> Scenario:
    """Plant of :func:`paper_oracle.nominal_model` under feedback (``omega Ts = 0.01``) and ``tau``."""
    model = nominal_model(nominal.Jn, nominal.bn, nominal.Ts)
    tau = np.array(tau, dtype=float)
    extra = None if u_extra is None else np.asarray(u_extra, dtype=float)[: len(tau) - 1]
    x, u = simulate_plant_with_feedback(model, x0, tau[:-1], extra, omega=0.01 / nominal.Ts)
    for a in (x, u, tau):
        a.setflags(write=False)
    return Scenario(model, x, u, tau)
