"""Oracle: the closed-loop stability boundary from the eigenvalues matches direct simulation.

For several inertia ratios ``Jn/J`` the boundary gain ``g_b`` of
:func:`hpdob_fmu.analysis.critical_gain` is computed from the spectral radius of the loop matrix.
Then the loop is simulated just inside (``0.95 g_b``) and just outside (``1.05 g_b``) by a direct
loop written here, independent of the matrix: the real plant discretised with ``scipy.linalg.expm``
(eq. 3), the core observer (:class:`hpdob_fmu.core.observers.Observer`) and the PD law of docs/design.md
section 3, in the Gauss-Seidel and the Jacobi schedule of docs/design.md section 4.  The stable side must
decay, the unstable side must grow at the rate of the spectral radius.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import paper_oracle as po
from hpdob_fmu.analysis import closed_loop_matrix, critical_gain, critical_ratio, spectral_radius
from hpdob_fmu.core.observers import Observer, make_observer_params

J, B, BN, TS, KP, KD = 0.125, 0.045, 0.045, 1e-4, 100.0, 10.0
PLANT = dict(J=J, b=B, bn=BN, Ts=TS, Kp=KP, Kd=KD)
STABLE_SAMPLES = 12_000  # the PD poles (|z| = 0.9995) decay by e^-6
BLOW_UP = 1e6


def direct_loop(order, g, ratio, schedule):
    """Regulation loop from q(0) = 1e-3; yields, per sample k, the signals at t_k and what is carried on.

    Yields ``(signals, carried)``: ``signals = (q(k), qd(k), tau_hat, u)`` as the controller used
    them, ``carried = (x(k+1), observer state after k, u_applied(k+1), controller output of t_k)``.
    """
    a, b = po.zoh(*po.continuous_model(J, B), TS)  # the real plant
    Jn = ratio * J
    observer = None if order is None else Observer(make_observer_params(Jn, BN, TS, g, g, order=order))

    def law(q, qd, tau_hat):  # docs/design.md section 3, regulation to 0
        return Jn * (KP * (0.0 - q) + KD * (0.0 - qd)) + BN * qd + tau_hat

    x = np.array([1e-3, 0.0])
    tau_hat = observer.start(*x) if observer else 0.0
    u_applied = 0.0  # torque applied over [t_{k-1}, t_k]
    u_out = 0.0  # Jacobi: controller output of t_{k-1}
    k = 0
    while True:
        q, qd = float(x[0]), float(x[1])
        if schedule == "gauss-seidel":
            if observer and k > 0:
                tau_hat = observer.step(q, qd, u_applied)
            u = law(q, qd, tau_hat)
            x = a @ x + b * u
            u_applied = u_out = u
            used = tau_hat
        else:
            used = tau_hat  # the observer output of t_{k-1}
            u = law(q, qd, used)
            tau_hat = observer.step(q, qd, u_applied) if observer and k > 0 else tau_hat
            x = a @ x + b * u_out  # applies the controller output of t_{k-1}
            u_applied, u_out = u_out, u
        yield (q, qd, used, u), (x, observer.state if observer else None, u_applied, u_out)
        k += 1


def simulate(order, g, ratio, schedule, n_samples):
    """Envelope ``max(|q|, |qd|, |tau_hat|, |u|)`` per sample, stopped once it grew by ``BLOW_UP``."""
    envelope = []
    for k, (signals, _) in enumerate(direct_loop(order, g, ratio, schedule)):
        envelope.append(max(abs(v) for v in signals))
        if k + 1 == n_samples or envelope[-1] > BLOW_UP * envelope[0]:
            return np.array(envelope)


def assert_decays(order, g, ratio, schedule):
    radius = spectral_radius(order, J, B, ratio * J, BN, TS, g, KP, KD, schedule)
    assert radius < 1.0 - 1e-4, radius
    envelope = simulate(order, g, ratio, schedule, STABLE_SAMPLES)
    assert len(envelope) == STABLE_SAMPLES
    assert np.max(envelope[-500:]) < 1e-2 * np.max(envelope[:500])


def assert_grows(order, g, ratio, schedule):
    radius = spectral_radius(order, J, B, ratio * J, BN, TS, g, KP, KD, schedule)
    assert radius > 1.005, radius
    n_samples = int(math.log(BLOW_UP) / math.log(radius) * 3) + 1000
    envelope = simulate(order, g, ratio, schedule, n_samples)
    assert envelope[-1] > BLOW_UP * envelope[0]  # it blew up before the horizon
    # growth per sample over the last four decades of the running maximum: the spectral radius
    peak = np.maximum.accumulate(envelope)
    end = len(peak) - 1
    start = int(np.flatnonzero(peak < peak[end] * 1e-4)[-1])
    rate = (peak[end] / peak[start]) ** (1.0 / (end - start))
    assert rate == pytest.approx(radius, rel=2e-3)


CASES = [
    pytest.param(schedule, order, ratio, id=f"{schedule}-{name}-Jn/J={ratio:g}")
    for schedule in ("gauss-seidel", "jacobi")
    for order, name in ((0, "DOb"), (1, "HPDOb1"), (2, "HPDOb2"))
    for ratio in (0.3, 2.0, 6.0)
    if not (schedule == "gauss-seidel" and order == 0 and ratio == 0.3)  # no boundary there
]


@pytest.mark.parametrize("side", ["inside", "outside"])
@pytest.mark.parametrize("schedule, order, ratio", CASES)
def test_boundary_in_gain_matches_simulation(schedule, order, ratio, side):
    g_boundary = critical_gain(order, ratio, schedule=schedule, **PLANT)
    assert 0.0 < 1.05 * g_boundary < 2.0
    if side == "inside":
        assert_decays(order, 0.95 * g_boundary, ratio, schedule)
    else:
        assert_grows(order, 1.05 * g_boundary, ratio, schedule)


@pytest.mark.parametrize("side", ["inside", "outside"])
@pytest.mark.parametrize(
    "schedule, order, g",
    [
        pytest.param("gauss-seidel", 0, 0.35, id="gauss-seidel-DOb-0.35"),
        pytest.param("gauss-seidel", 0, 0.15, id="gauss-seidel-DOb-0.15"),
        pytest.param("gauss-seidel", 1, 0.15, id="gauss-seidel-HPDOb1-0.15"),
        pytest.param("gauss-seidel", 2, 0.15, id="gauss-seidel-HPDOb2-0.15"),
        pytest.param("jacobi", 0, 0.15, id="jacobi-DOb-0.15"),
    ],
)
def test_boundary_in_inertia_ratio_matches_simulation(schedule, order, g, side):
    ratio = critical_ratio(order, g, schedule=schedule, **PLANT)
    assert math.isfinite(ratio)
    if side == "inside":
        assert_decays(order, g, 0.95 * ratio, schedule)
    else:
        assert_grows(order, g, 1.05 * ratio, schedule)


@pytest.mark.parametrize("schedule", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("order", [0, 1, 2], ids=["DOb", "HPDOb1", "HPDOb2"])
def test_matrix_powers_reproduce_the_direct_simulation(schedule, order):
    """Same loop, two routes: x_cl(k) = M^(k-1) x_cl(1) and the direct simulation give the same q, u."""
    g, ratio, n = 0.2, 3.0, 400
    m = closed_loop_matrix(order, J, B, ratio * J, BN, TS, g, KP, KD, schedule)
    loop = direct_loop(order, g, ratio, schedule)
    _, (x, s, u_applied, u_out) = next(loop)  # sample 0 (observer start, no advance)
    # layout of closed_loop_matrix: q, qd, observer fields, u(k-1) | u_applied(k), u_c(k-1)
    tail = [u_applied] if schedule == "gauss-seidel" else [u_applied, u_out]
    state = np.array([*x, s.z, s.z_p, s.tau_hat, s.tau_hat_p, s.delta_hat, *s.history, s.q, s.qd, *tail])
    for _ in range(n):
        (q, qd, _, u), _ = next(loop)
        np.testing.assert_allclose(state[:2], [q, qd], rtol=1e-9, atol=1e-15)
        state = m @ state
        u_matrix = state[-1]
        assert u_matrix == pytest.approx(u, rel=1e-8, abs=1e-13)
