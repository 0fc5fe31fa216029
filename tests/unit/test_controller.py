"""Unit tests of the controller core: reference trajectory, PD + disturbance feedback law, validation."""

import math

import numpy as np
import pytest

from hpdob_fmu.core.controller import (
    ControllerParams,
    ReferenceParams,
    control,
    make_controller_params,
    reference,
)
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.core.plant import (
    DisturbanceParams,
    advance,
    disturbance_torque,
    make_plant_params,
    nominal_disturbance,
)

REFERENCES = {
    "default": ReferenceParams(),
    "fast-short-blend": ReferenceParams(q_set=-0.3, t_track=0.5, track_amplitude=1.2, track_frequency=3.0,
                                        blend_time=0.1),
    "slow-long-blend": ReferenceParams(q_set=2.0, t_track=0.0, track_amplitude=-0.4, track_frequency=0.1,
                                       blend_time=4.0),
}


# --- reference trajectory ---------------------------------------------------------------------------


@pytest.mark.parametrize("t", [-1.0, 0.0, 1.0, math.nextafter(2.0, 0.0), 2.0], ids=lambda t: f"t={t!r}")
def test_regulation_phase_holds_the_set_point(t):
    assert reference(ReferenceParams(), t) == (1.0, 0.0, 0.0)


@pytest.mark.parametrize("r", REFERENCES.values(), ids=REFERENCES.keys())
@pytest.mark.parametrize("where", ["t_track", "blend_end"])
def test_reference_is_continuous_up_to_acceleration(r, where):
    """q_ref, qd_ref and qdd_ref are continuous where the pieces join (tracking start, blend end)."""
    t = r.t_track if where == "t_track" else r.t_track + r.blend_time
    eps = 1e-9
    below, above = np.array(reference(r, t - eps)), np.array(reference(r, t + eps))
    # a jump would be of the size of the motion (A w^2 for qdd); continuity leaves ~ jerk * 2 eps
    scale = max(1.0, abs(r.track_amplitude) * (2 * math.pi * r.track_frequency) ** 2)
    np.testing.assert_allclose(above, below, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("r", REFERENCES.values(), ids=REFERENCES.keys())
def test_tracking_starts_at_rest_with_zero_acceleration_and_jerk(r):
    """Quintic blend, x = tau / blend_time -> 0: q - q_set ~ 10 A w tau x^3, qd ~ 40 A w x^3,
    qdd ~ 120 A w x^2 / blend_time (so velocity, acceleration and jerk start at 0)."""
    x = 1e-3
    tau = x * r.blend_time
    q, qd, qdd = reference(r, r.t_track + tau)
    Aw = r.track_amplitude * 2 * math.pi * r.track_frequency
    leading = [10 * Aw * tau * x**3, 40 * Aw * x**3, 120 * Aw * x**2 / r.blend_time]
    np.testing.assert_allclose([q - r.q_set, qd, qdd], leading, rtol=5e-3)


@pytest.mark.parametrize("r", REFERENCES.values(), ids=REFERENCES.keys())
def test_finite_differences_of_reference_match_its_derivatives(r):
    """Central differences (h = 1e-5 s) at 400 random times through both phases and the blend.

    Truncation ~ h^2/6 * next derivative, rounding ~ 1e-16 |q| / h: measured <= 8e-8 (1 + max|.|)
    (fast-short-blend), asserted 1e-6 (1 + max|.|).  A missing factor or term would be O(1).
    """
    t = np.random.default_rng(5).uniform(-0.5, r.t_track + 2 * r.blend_time + 3.0, 400)
    t = t[np.abs(t - (r.t_track + r.blend_time)) > 1e-4]  # the jerk jumps at the end of the blend
    h = 1e-5
    x, plus, minus = (np.array([reference(r, v) for v in t + dt]) for dt in (0.0, h, -h))
    fd = (plus - minus) / (2 * h)
    for i, name in ((0, "qd_ref"), (1, "qdd_ref")):
        np.testing.assert_allclose(fd[:, i], x[:, i + 1], rtol=0, atol=1e-6 * (1 + np.abs(x[:, i + 1]).max()),
                                   err_msg=name)


def test_after_the_blend_the_reference_is_the_plain_sinusoid():
    r = ReferenceParams()
    w = 2 * math.pi * r.track_frequency
    for t in (r.t_track + r.blend_time, 4.2, 17.3):
        tau = t - r.t_track
        A = r.track_amplitude
        expected = (r.q_set + A * math.sin(w * tau), A * w * math.cos(w * tau), -A * w * w * math.sin(w * tau))
        np.testing.assert_allclose(reference(r, t), expected, rtol=1e-14, atol=1e-15)


def test_zero_frequency_or_amplitude_keeps_the_set_point():
    for r in (ReferenceParams(track_frequency=0.0), ReferenceParams(track_amplitude=0.0)):
        assert reference(r, 3.1) == (1.0, 0.0, 0.0)


# --- control law ------------------------------------------------------------------------------------


def test_control_at_start_is_the_step_of_the_pd_law():
    """Defaults, k = 0, plant at rest at q0 = 0: u = Jn Kp q_set (+ tau_hat)."""
    c = make_controller_params()
    assert control(c, 0, 0.0, 0.0, 0.0) == (12.5, 1.0, 0.0)
    assert control(c, 0, 0.0, 0.0, 0.3) == (12.8, 1.0, 0.0)
    assert control(c._replace(use_dob=False), 0, 0.0, 0.0, 0.3) == (12.5, 1.0, 0.0)


def test_control_law_against_hand_computed_value():
    """Blend over, t_k = 1 s = quarter period: q_ref = 1.5, qd_ref = 0, qdd_ref = -0.5 (pi/2)^2.

    u = 0.125 (-pi^2/8 + 100 (1.5 - 1.4) + 10 (0 - 0.2)) + 0.045 * 0.2 - 0.05 = 0.8047874312
    """
    r = ReferenceParams(q_set=1.0, t_track=0.0, track_amplitude=0.5, track_frequency=0.25, blend_time=0.5)
    c = make_controller_params(reference=r)
    u, q_ref, qd_ref = control(c, 10_000, 1.4, 0.2, -0.05)
    np.testing.assert_allclose(u, 0.125 * (-math.pi**2 / 8 + 10.0 - 2.0) + 0.009 - 0.05, rtol=1e-14)
    np.testing.assert_allclose(u, 0.8047874312, rtol=1e-10)
    np.testing.assert_allclose([q_ref, qd_ref], [1.5, 0.0], rtol=0, atol=1e-14)


@pytest.mark.parametrize("use_dob", [True, False], ids=["with-dob", "without-dob"])
def test_control_law_matches_its_formula(use_dob):
    r = REFERENCES["fast-short-blend"]
    c = make_controller_params(Kp=37.0, Kd=4.5, Jn=0.2, bn=0.01, Ts=1e-3, use_dob=use_dob, reference=r)
    k, q, qd, tau_hat = 543, -0.1, 0.8, 0.123
    q_ref, qd_ref, qdd_ref = reference(r, k * 1e-3)
    expected = 0.2 * (qdd_ref + 37.0 * (q_ref - q) + 4.5 * (qd_ref - qd)) + 0.01 * qd + use_dob * tau_hat
    u, got_q_ref, got_qd_ref = control(c, k, q, qd, tau_hat)
    np.testing.assert_allclose(u, expected, rtol=1e-14)
    assert (got_q_ref, got_qd_ref) == (q_ref, qd_ref)


def test_disabled_dob_ignores_even_a_nan_estimate():
    c = make_controller_params(use_dob=False)
    assert not math.isnan(control(c, 5, 0.1, 0.0, math.nan)[0])


@pytest.mark.parametrize("k", [0, 19_999, 20_000, 20_001, 123_456_789], ids=lambda k: f"k{k}")
def test_control_evaluates_the_reference_at_k_times_Ts(k):
    c = make_controller_params()
    _, q_ref, qd_ref = control(c, k, 0.0, 0.0, 0.0)
    assert (q_ref, qd_ref) == reference(c.reference, k * c.Ts)[:2]


def test_closed_loop_with_exact_disturbance_feedback_tracks_the_reference():
    """Paper scenario in miniature: the step is regulated by t_track and the sinusoid is tracked.

    Zero-delay loop (u(k) from x(k), held over the step) on the true servo with Coulomb friction and a
    periodic load, fed back with the exact nominal disturbance of the previous sample (what an ideal
    observer would give).
    """
    d = DisturbanceParams(coulomb=0.2, gravity=0.5, periodic_amplitude=0.3, periodic_frequency=1.0)
    p = make_plant_params(0.125, 0.045, d)
    c = make_controller_params(Jn=0.1, bn=0.03)
    q = qd = tau_dn = 0.0
    errors = []
    for k in range(40_000):
        t = k * c.Ts
        u, q_ref, _ = control(c, k, q, qd, tau_dn)
        errors.append(q_ref - q)
        q_new, qd_new = advance(p, t, c.Ts, q, qd, u)
        tau_dn = nominal_disturbance(0.125, 0.045, c.Jn, c.bn, qd, u, disturbance_torque(d, t, q, qd))
        q, qd = q_new, qd_new
    errors = np.abs(errors)
    assert errors[0] == 1.0
    assert errors[19_000:20_000].max() < 5e-3  # settled before t_track = 2 s
    assert errors[20_000:].max() < 5e-3  # tracking


# --- validation -------------------------------------------------------------------------------------


def test_defaults_are_the_paper_scenario():
    c = make_controller_params()
    assert isinstance(c, ControllerParams)
    assert c == ControllerParams()
    assert (c.Kp, c.Kd, c.Jn, c.bn, c.Ts, c.use_dob) == (100.0, 10.0, 0.125, 0.045, 1e-4, True)
    assert c.reference == ReferenceParams(q_set=1.0, t_track=2.0, track_amplitude=0.5, track_frequency=0.5,
                                          blend_time=1.0)


def test_valid_parameters_are_normalised():
    c = make_controller_params(Kp=1, Kd=0, Jn=2, bn=0, Ts=1, use_dob=0, reference=ReferenceParams(q_set=3))
    assert type(c.Kp) is float and type(c.reference.q_set) is float
    assert c.use_dob is False


CONTROLLER_BAD = [
    ("Kp", -1.0, ">= 0"), ("Kp", math.nan, "finite"), ("Kd", -0.5, ">= 0"), ("Kd", math.inf, "finite"),
    ("Jn", 0.0, "> 0"), ("Jn", -0.125, "> 0"), ("bn", -0.045, ">= 0"), ("Ts", 0.0, "> 0"),
    ("Ts", math.nan, "finite"), ("Ts", "fast", "not a number"), ("use_dob", "yes", "Boolean"),
    ("use_dob", 2, "Boolean"),
    ("q_set", math.nan, "finite"), ("t_track", -1.0, ">= 0"), ("t_track", math.inf, "finite"),
    ("track_amplitude", math.inf, "finite"), ("track_frequency", -0.5, ">= 0"),
    ("blend_time", 0.0, "> 0"), ("blend_time", -1.0, "> 0"),
]


@pytest.mark.parametrize(
    "name, value, bound", CONTROLLER_BAD, ids=[f"{n}={v!r}" for n, v, _ in CONTROLLER_BAD]
)
def test_validation_names_parameter_value_and_bound(name, value, bound):
    if name in ReferenceParams._fields:
        kwargs = {"reference": ReferenceParams(**{name: value})}
    else:
        kwargs = {name: value}
    with pytest.raises(ParameterError) as info:
        make_controller_params(**kwargs)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert f"{name} = {value!r}" in message and bound in message, message
