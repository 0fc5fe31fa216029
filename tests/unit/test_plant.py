"""Unit tests of the servo plant core: integrator vs closed forms, disturbance terms, sensor, validation.

Run as a script (``python tests/unit/test_plant.py``) to print the integration-error table quoted in
the docstring of :mod:`hpdob_fmu.core.plant`.
"""

import math
import random

import numpy as np
import pytest

from hpdob_fmu.core.errors import NonFiniteError, ParameterError, StepError
from hpdob_fmu.core.plant import (
    DEFAULT_N_SUBSTEPS,
    DisturbanceParams,
    PlantParams,
    SensorParams,
    advance,
    disturbance_torque,
    make_plant_params,
    make_rng,
    make_sensor_params,
    measure,
    nominal_disturbance,
)

J, B, TS = 0.125, 0.045, 1e-4  # paper section IV
STEPS = 20_000  # 2 s at Ts
BOUND = 1e-12  # asserted error bound, |error| <= BOUND * max(1, |x|), over STEPS steps at h = Ts
ALL_TERMS = DisturbanceParams(
    coulomb=0.1, coulomb_velocity=0.01, gravity=0.3, periodic_amplitude=0.2, periodic_frequency=2.0,
    step_load=0.1, step_time=0.5,
)


# --- closed-form solutions of J q'' + b q' = F (constant) and = F - A sin(w t + phi) -----------------


def constant_force_solution(t, q0, qd0, force, J=J, b=B):
    """Exact (q, qd) of ``J q'' + b q' = force`` (b > 0: exponential approach; b = 0: parabola)."""
    t = np.asarray(t, dtype=float)
    if b == 0.0:
        return q0 + qd0 * t + 0.5 * force / J * t**2, qd0 + force / J * t
    a = b / J
    v_inf = force / b
    em1 = np.expm1(-a * t)  # e^{-a t} - 1
    return q0 + v_inf * t - (qd0 - v_inf) * em1 / a, v_inf + (qd0 - v_inf) * (em1 + 1.0)


def periodic_force_solution(t, q0, qd0, u, amplitude, frequency, phase, J=J, b=B):
    """Exact (q, qd) of ``J q'' + b q' = u - amplitude sin(w t + phase)``: forced + free response."""
    t = np.asarray(t, dtype=float)
    a, w = b / J, 2.0 * math.pi * frequency
    m = -a * amplitude / (J * (a * a + w * w))  # v_p = u/b + m sin + n cos
    n = w * amplitude / (J * (a * a + w * w))

    def v_p(t):
        return u / b + m * np.sin(w * t + phase) + n * np.cos(w * t + phase)

    def v_p_integral(t):
        return u / b * t + (-m * np.cos(w * t + phase) + n * np.sin(w * t + phase)) / w

    c0 = qd0 - v_p(0.0)
    em1 = np.expm1(-a * t)
    return q0 + v_p_integral(t) - v_p_integral(0.0) - c0 * em1 / a, v_p(t) + c0 * (em1 + 1.0)


def simulate(p, q0, qd0, u, steps=STEPS, h=TS):
    """Advance ``steps`` steps of length ``h`` from t = 0; ``u`` is a number or a function of t."""
    q, qd = q0, qd0
    out = np.empty((steps + 1, 2))
    out[0] = q, qd
    for k in range(steps):
        t = k * h
        q, qd = advance(p, t, h, q, qd, u(t) if callable(u) else u)
        out[k + 1] = q, qd
    return out


def error_cases(n_substeps):
    """(name, q error, qd error): the maximum absolute errors of the measurement table."""
    t = np.arange(STEPS + 1) * TS
    rows = []
    p = make_plant_params(J, B, DisturbanceParams(step_load=0.3, step_time=-1.0), n_substeps)
    exact = np.column_stack(constant_force_solution(t, 0.2, -0.5, 1.0 - 0.3))
    rows.append(("constant u=1, load 0.3", np.abs(simulate(p, 0.2, -0.5, 1.0) - exact).max(axis=0)))
    d = DisturbanceParams(periodic_amplitude=0.5, periodic_frequency=5.0, periodic_phase=0.3)
    p = make_plant_params(J, B, d, n_substeps)
    exact = np.column_stack(periodic_force_solution(t, 0.1, 0.4, 0.2, 0.5, 5.0, 0.3))
    rows.append(("periodic 0.5 N.m 5 Hz, u=0.2", np.abs(simulate(p, 0.1, 0.4, 0.2) - exact).max(axis=0)))
    u = lambda t: 0.05 * math.sin(3.0 * t)  # noqa: E731
    fine = simulate(make_plant_params(J, B, ALL_TERMS, 64), 0.0, 0.0, u)
    p = make_plant_params(J, B, ALL_TERMS, n_substeps)
    rows.append(("all terms vs RK4 h/64", np.abs(simulate(p, 0.0, 0.0, u) - fine).max(axis=0)))
    sharp = ALL_TERMS._replace(coulomb_velocity=1e-3)
    fine = simulate(make_plant_params(J, B, sharp, 64), 0.0, 0.0, u)
    p = make_plant_params(J, B, sharp, n_substeps)
    rows.append(("same, coulomb_velocity=1e-3", np.abs(simulate(p, 0.0, 0.0, u) - fine).max(axis=0)))
    return [(name, e[0], e[1]) for name, e in rows]


# --- integrator -------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_substeps", [1, DEFAULT_N_SUBSTEPS, 4], ids=lambda n: f"n{n}")
@pytest.mark.parametrize("b", [B, 0.0], ids=["viscous", "frictionless"])
def test_constant_force_matches_closed_form(b, n_substeps):
    """Constant u and load: |error| <= 1e-12 (1 + |x|) over 2 s at h = Ts.

    Measured: 4e-14 with viscous friction (errors decay); 2e-12 absolute = 2e-13 relative without
    (qd ramps to 11 rad/s and the rounding of 20 000 increments accumulates undamped).
    """
    p = make_plant_params(J, b, DisturbanceParams(step_load=0.3, step_time=-1.0), n_substeps)
    t = np.arange(STEPS + 1) * TS
    exact = np.column_stack(constant_force_solution(t, 0.2, -0.5, 1.0 - 0.3, b=b))
    np.testing.assert_allclose(simulate(p, 0.2, -0.5, 1.0), exact, rtol=BOUND, atol=BOUND)


@pytest.mark.parametrize("n_substeps", [1, DEFAULT_N_SUBSTEPS], ids=lambda n: f"n{n}")
def test_periodic_load_matches_forced_solution(n_substeps):
    """Periodic load, 5 Hz: |error| <= 1e-12 over 2 s at h = Ts (measured ~3e-14)."""
    d = DisturbanceParams(periodic_amplitude=0.5, periodic_frequency=5.0, periodic_phase=0.3)
    t = np.arange(STEPS + 1) * TS
    exact = np.column_stack(periodic_force_solution(t, 0.1, 0.4, 0.2, 0.5, 5.0, 0.3))
    got = simulate(make_plant_params(J, B, d, n_substeps), 0.1, 0.4, 0.2)
    np.testing.assert_allclose(got, exact, rtol=0, atol=BOUND)


def test_default_substeps_match_fine_reference_with_all_terms():
    """Coulomb + gravity + periodic + step, default n_substeps vs RK4 with h/16: |error| <= 1e-12.

    (16 sub-steps agree with 128 to 1e-14; measured error of the default: 3e-14.)
    """
    u = lambda t: 0.05 * math.sin(3.0 * t)  # noqa: E731
    fine = simulate(make_plant_params(J, B, ALL_TERMS, 16), 0.0, 0.0, u)
    got = simulate(make_plant_params(J, B, ALL_TERMS), 0.0, 0.0, u)
    np.testing.assert_allclose(got, fine, rtol=0, atol=BOUND)


def test_integrator_is_fourth_order():
    """Stiff-ish case (h b/J = 0.1): halving the sub-step divides the error by ~16 (RK4)."""
    h, J_fast, b_fast = 1e-2, 0.01, 0.1
    exact = np.array(constant_force_solution(20 * h, 0.0, 1.0, 0.5, J=J_fast, b=b_fast))
    errors = []
    for n in (1, 2, 4):
        p = make_plant_params(J_fast, b_fast, n_substeps=n)
        errors.append(np.abs(simulate(p, 0.0, 1.0, 0.5, steps=20, h=h)[-1] - exact).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 14.0) & (ratios < 18.0)), ratios


def test_acceleration_matches_disturbance_torque():
    """Over a tiny step the velocity change is (u - b qd - tau_d(t + h/2)) / J: advance and
    disturbance_torque use the same tau_d, including tau_in."""
    d = ALL_TERMS._replace(step_time=0.0)
    p = make_plant_params(J, B, d)
    t0, h, q, qd, u, tau_in = 0.3, 1e-6, 0.4, 0.02, 0.7, -0.2
    q1, qd1 = advance(p, t0, h, q, qd, u, tau_in)
    tau_mid = disturbance_torque(d, t0 + h / 2, (q + q1) / 2, (qd + qd1) / 2, tau_in)
    # tolerance: rounding of the differences, ~1e-16 * |x| / (h |x'|) = 2e-9
    np.testing.assert_allclose((qd1 - qd) / h, (u - B * (qd + qd1) / 2 - tau_mid) / J, rtol=1e-8)
    np.testing.assert_allclose((q1 - q) / h, (qd + qd1) / 2, rtol=1e-8)


def test_tau_in_is_a_load_like_u_negated():
    p = make_plant_params(J, B, ALL_TERMS)
    assert advance(p, 0.1, TS, 0.2, 0.3, 1.0, tau_in=0.4) == advance(p, 0.1, TS, 0.2, 0.3, 0.6)


@pytest.mark.parametrize(
    "t0, step_time",
    [(0.0, 0.25 * TS), (0.0, TS), (TS, TS), (0.0, 1e-20), (0.0, 0.5 * TS)],
    ids=["inside", "at-end", "at-start", "just-after-start", "midpoint"],
)
def test_step_load_starts_exactly_at_step_time(t0, step_time):
    """The step load acts from step_time on, also when step_time lies inside a step."""
    load, u, q0, qd0 = 0.4, 1.0, 0.1, -0.3
    p = make_plant_params(J, B, DisturbanceParams(step_load=load, step_time=step_time))
    got = advance(p, t0, TS, q0, qd0, u)
    before = max(0.0, min(step_time - t0, TS))  # part of the step without the load
    q_mid, qd_mid = constant_force_solution(before, q0, qd0, u)
    exact = constant_force_solution(TS - before, float(q_mid), float(qd_mid), u - load)
    # an unsplit step would be off by ~load * h / J / 6 = 5e-5 rad/s
    np.testing.assert_allclose(got, np.array(exact, dtype=float), rtol=0, atol=1e-14)


def test_step_load_timing_in_disturbance_torque():
    """On from step_time, where a time within 1e-9 s counts as reached (masters that add up time)."""
    d = DisturbanceParams(step_load=0.5, step_time=1.0)
    assert disturbance_torque(d, 1.0 - 2e-9, 0.0, 0.0) == 0.0
    assert disturbance_torque(d, 0.9999999999999062, 0.0, 0.0) == 0.5  # ecos's t of sample 10000 at 1e-4
    assert disturbance_torque(d, math.nextafter(1.0, 0.0), 0.0, 0.0) == 0.5
    assert disturbance_torque(d, 1.0, 0.0, 0.0) == 0.5
    assert disturbance_torque(d, 7.0, 0.0, 0.0) == 0.5


def test_step_load_on_a_communication_point_reached_early_is_not_split():
    """A master whose t_k is 1e-13 s short of step_time integrates the same step as one with exact t_k."""
    p = make_plant_params(J, B, DisturbanceParams(step_load=0.5, step_time=1.0))
    exact = advance(p, 1.0, 1e-4, 0.1, 0.2, 0.3)
    early = advance(p, 0.9999999999999062, 1e-4, 0.1, 0.2, 0.3)
    np.testing.assert_allclose(early, exact, rtol=1e-12)
    before = advance(p, 1.0 - 1e-4, 1e-4, 0.1, 0.2, 0.3)  # ends on step_time: load off throughout
    off = advance(make_plant_params(J, B, DisturbanceParams()), 1.0 - 1e-4, 1e-4, 0.1, 0.2, 0.3)
    assert before == off


def test_zero_step_returns_state_and_negative_step_raises():
    p = make_plant_params(J, B, ALL_TERMS)
    assert advance(p, 0.0, 0.0, 0.1, 0.2, 5.0) == (0.1, 0.2)
    with pytest.raises(StepError, match=r"h = -0\.0001 must be >= 0"):
        advance(p, 0.0, -TS, 0.1, 0.2, 5.0)
    with pytest.raises(StepError, match="h = nan"):
        advance(p, 0.0, math.nan, 0.1, 0.2, 5.0)


@pytest.mark.parametrize("u, tau_in", [(math.nan, 0.0), (0.0, math.inf)], ids=["u-nan", "tau_in-inf"])
def test_non_finite_input_raises(u, tau_in):
    p = make_plant_params(J, B)
    with pytest.raises(NonFiniteError, match="not finite"):
        advance(p, 0.0, TS, 0.0, 0.0, u, tau_in)


# --- disturbance terms ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "d, t, q, qd, expected",
    [
        (DisturbanceParams(), 1.3, 0.7, 2.0, 0.0),
        (DisturbanceParams(coulomb=0.2, coulomb_velocity=0.05), 1.3, 0.7, 0.02, 0.2 * math.tanh(0.4)),
        (DisturbanceParams(gravity=0.8), 1.3, 0.7, 2.0, 0.8 * math.sin(0.7)),
        (
            DisturbanceParams(periodic_amplitude=0.3, periodic_frequency=2.5, periodic_phase=0.4),
            1.3, 0.7, 2.0, 0.3 * math.sin(2 * math.pi * 2.5 * 1.3 + 0.4),
        ),
        (DisturbanceParams(periodic_amplitude=0.3, periodic_frequency=0.0, periodic_phase=0.4),
         1.3, 0.7, 2.0, 0.3 * math.sin(0.4)),
        (DisturbanceParams(step_load=-0.6, step_time=1.0), 1.3, 0.7, 2.0, -0.6),
        (DisturbanceParams(step_load=-0.6, step_time=2.0), 1.3, 0.7, 2.0, 0.0),
    ],
    ids=["all-off", "coulomb", "gravity", "periodic", "periodic-dc", "step-on", "step-not-yet"],
)
def test_each_disturbance_term_matches_its_formula(d, t, q, qd, expected):
    np.testing.assert_allclose(disturbance_torque(d, t, q, qd), expected, rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(disturbance_torque(d, t, q, qd, tau_in=0.25), expected + 0.25, rtol=1e-15)


def test_terms_add_up():
    t, q, qd = 0.9, -0.4, 0.015
    d = ALL_TERMS
    terms = [
        d.coulomb * math.tanh(qd / d.coulomb_velocity),
        d.gravity * math.sin(q),
        d.periodic_amplitude * math.sin(2 * math.pi * d.periodic_frequency * t + d.periodic_phase),
        d.step_load,
    ]
    np.testing.assert_allclose(disturbance_torque(d, t, q, qd), sum(terms), rtol=1e-15)


def test_coulomb_friction_is_smooth_at_zero_velocity():
    """tanh sign: zero and odd at qd = 0, slope coulomb/coulomb_velocity, saturates at +-coulomb."""
    d = DisturbanceParams(coulomb=0.2, coulomb_velocity=0.01)
    tau = lambda qd: disturbance_torque(d, 0.0, 0.0, qd)  # noqa: E731
    assert tau(0.0) == 0.0
    assert tau(-0.003) == -tau(0.003)
    eps = 1e-7
    np.testing.assert_allclose((tau(eps) - tau(-eps)) / (2 * eps), 0.2 / 0.01, rtol=1e-9)
    np.testing.assert_allclose([tau(1.0), tau(-1.0)], [0.2, -0.2], rtol=1e-15)
    qd = np.linspace(-0.05, 0.05, 1001)
    assert np.all(np.diff([tau(v) for v in qd]) > 0.0)  # monotone, no jump


# --- sensor -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("counts", [4096, 1000, 3], ids=lambda c: f"{c}cpr")
def test_quantised_position_is_a_multiple_of_the_resolution(counts):
    s = make_sensor_params(encoder_counts=counts)
    res = 2 * math.pi / counts
    q = np.random.default_rng(1).uniform(-20.0, 20.0, 200)
    q_m = np.array([measure(s, v, 0.0, make_rng(s))[0] for v in q])
    np.testing.assert_allclose(q_m / res, np.round(q_m / res), rtol=0, atol=1e-9)
    assert np.all(np.abs(q_m - q) <= res / 2 * (1 + 1e-12))


def test_sensor_is_ideal_by_default_and_draws_no_random_numbers():
    rng = make_rng(SensorParams())
    before = rng.getstate()
    assert measure(SensorParams(), 0.123456789, -2.5, rng) == (0.123456789, -2.5)
    assert rng.getstate() == before


def test_velocity_noise_is_reproducible_with_a_seed():
    s = make_sensor_params(velocity_noise=0.01, seed=42)
    run = lambda rng: [measure(s, 0.0, 1.0, rng)[1] for _ in range(5)]  # noqa: E731
    first, second = run(make_rng(s)), run(make_rng(s))
    assert first == second
    assert run(make_rng(s._replace(seed=43))) != first
    assert measure(s, 0.7, 1.0, make_rng(s))[0] == 0.7  # position untouched


def test_velocity_noise_statistics():
    s = make_sensor_params(velocity_noise=0.02, seed=7)
    rng = make_rng(s)
    noise = np.array([measure(s, 0.0, 3.0, rng)[1] for _ in range(20_000)]) - 3.0
    assert abs(noise.mean()) < 4 * 0.02 / math.sqrt(noise.size)
    np.testing.assert_allclose(noise.std(), 0.02, rtol=0.03)


def test_rng_state_round_trip_reproduces_the_noise():
    """What an FMU's get/set state relies on: Random.getstate includes the cached Gaussian."""
    s = make_sensor_params(velocity_noise=1.0, seed=3)
    rng = make_rng(s)
    measure(s, 0.0, 0.0, rng)  # gauss caches its second value now
    saved = rng.getstate()
    ahead = [measure(s, 0.0, 0.0, rng)[1] for _ in range(3)]
    replay = random.Random()
    replay.setstate(saved)
    assert [measure(s, 0.0, 0.0, replay)[1] for _ in range(3)] == ahead


# --- nominal disturbance ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "Jn, bn", [(J, B), (0.1, 0.0), (0.25, 0.1)], ids=["exact-model", "light-frictionless", "heavy"]
)
def test_nominal_disturbance_reproduces_the_true_acceleration(Jn, bn):
    """Eq. (2) corrected (docs/design.md section 1.2): Jn qdd + bn qd = u - tau_dn with the true qdd."""
    qd, u, tau_d = 1.7, 0.9, -0.35
    qdd = (u - B * qd - tau_d) / J
    tau_dn = nominal_disturbance(J, B, Jn, bn, qd, u, tau_d)
    np.testing.assert_allclose(Jn * qdd + bn * qd, u - tau_dn, rtol=1e-14)
    np.testing.assert_allclose(tau_dn, (Jn / J) * (tau_d + B * qd - u) + u - bn * qd, rtol=1e-15)
    if (Jn, bn) == (J, B):
        np.testing.assert_allclose(tau_dn, tau_d, rtol=1e-14)


# --- validation -------------------------------------------------------------------------------------


def test_valid_parameters_are_normalised():
    p = make_plant_params(1, 0, DisturbanceParams(coulomb=1, step_time=2), n_substeps=3.0)
    assert isinstance(p, PlantParams)
    assert (p.J, p.b, p.n_substeps) == (1.0, 0.0, 3)
    assert type(p.J) is float and type(p.disturbance.coulomb) is float and type(p.n_substeps) is int
    assert make_plant_params(J, B).disturbance == DisturbanceParams()
    assert make_plant_params(J, B).n_substeps == DEFAULT_N_SUBSTEPS


PLANT_BAD = [
    ("J", 0.0, "> 0"), ("J", -0.125, "> 0"), ("J", math.nan, "finite"), ("J", math.inf, "finite"),
    ("J", "heavy", "not a number"), ("b", -0.01, ">= 0"), ("b", math.nan, "finite"),
    ("n_substeps", 0, "1 <= n_substeps <= 10000"), ("n_substeps", -2, "1 <= n_substeps <= 10000"),
    ("n_substeps", 10_001, "1 <= n_substeps <= 10000"), ("n_substeps", 1.5, "integer"),
    ("n_substeps", True, "integer"), ("n_substeps", "2", "integer"),
    ("coulomb", -0.1, ">= 0"), ("coulomb_velocity", 0.0, "> 0"), ("coulomb_velocity", -1e-3, "> 0"),
    ("periodic_frequency", -1.0, ">= 0"), ("gravity", math.nan, "finite"),
    ("periodic_amplitude", math.inf, "finite"), ("periodic_phase", -math.inf, "finite"),
    ("step_load", math.nan, "finite"), ("step_time", math.inf, "finite"), ("coulomb", math.nan, "finite"),
]


@pytest.mark.parametrize("name, value, bound", PLANT_BAD, ids=[f"{n}={v!r}" for n, v, _ in PLANT_BAD])
def test_plant_validation_names_parameter_value_and_bound(name, value, bound):
    kwargs = dict(J=J, b=B, disturbance=DisturbanceParams(), n_substeps=2)
    if name in DisturbanceParams._fields:
        kwargs["disturbance"] = DisturbanceParams(**{name: value})
    else:
        kwargs[name] = value
    with pytest.raises(ParameterError) as info:
        make_plant_params(**kwargs)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert f"{name} = {value!r}" in message and bound in message, message


SENSOR_BAD = [
    ("encoder_counts", -1, ">= 0"), ("encoder_counts", 2.5, "integer"), ("velocity_noise", -0.1, ">= 0"),
    ("velocity_noise", math.nan, "finite"), ("seed", -1, ">= 0"), ("seed", 0.5, "integer"),
]


@pytest.mark.parametrize("name, value, bound", SENSOR_BAD, ids=[f"{n}={v!r}" for n, v, _ in SENSOR_BAD])
def test_sensor_validation_names_parameter_value_and_bound(name, value, bound):
    with pytest.raises(ParameterError) as info:
        make_sensor_params(**{name: value})
    message = str(info.value)
    assert f"{name} = {value!r}" in message and bound in message, message


if __name__ == "__main__":
    print(f"max |error| over {STEPS} steps of h = {TS} s (J = {J}, b = {B})")
    for n in (1, 2, 4):
        for name, eq, ev in error_cases(n):
            print(f"n_substeps={n}  {name:32s}  q {eq:.1e} rad   qd {ev:.1e} rad/s")
