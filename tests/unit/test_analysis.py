"""Unit tests of hpdob_fmu.analysis: transfer functions against the core observers, loop matrices,
stability boundaries and the ``analyze`` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from figure_checks import assert_clean, saved_figures

from hpdob_fmu.analysis import (
    SCHEDULES,
    closed_loop_matrix,
    critical_gain,
    critical_ratio,
    error_tf,
    estimate_tf,
    fast_mode_radius,
    frequency_grid,
    frequency_response,
    noise_tf,
    nyquist_gain,
    paper_configurations,
    predictor_tf,
    rms_gain,
    spectral_radius,
)
from hpdob_fmu.analysis.report import FILES
from hpdob_fmu.analysis.transfer import peak_gain
from hpdob_fmu.cli import main
from hpdob_fmu.core.discretization import zoh_servo
from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.core.observers import make_observer_params, start, step

J, B, TS, KP, KD = 0.125, 0.045, 1e-4, 100.0, 10.0
PLANT = dict(J=J, b=B, bn=B, Ts=TS, Kp=KP, Kd=KD)

OBSERVERS = [
    pytest.param(0, 0.15, 0.15, id="DOb-0.15"),
    pytest.param(0, 0.35, 0.35, id="DOb-0.35"),
    pytest.param(1, 0.15, 0.15, id="HPDOb1-0.15"),
    pytest.param(2, 0.15, 0.15, id="HPDOb2-0.15"),
    pytest.param(1, 0.1, 0.3, id="HPDOb1-go0.1-gp0.3"),
    pytest.param(3, 0.2, 0.25, id="HPDOb3"),
]


def params(order, g_o, g_p):
    return make_observer_params(J, B, TS, g_o, g_p, order=order)


def run_nominal(p, tau, u, noise_q=None, noise_qd=None):
    """Core observer on the exact ZOH nominal plant x(k+1) = A x + B u(k) - D tau(k); returns tau_hat."""
    m = p.model
    n = len(tau)
    noise_q = np.zeros(n) if noise_q is None else noise_q
    noise_qd = np.zeros(n) if noise_qd is None else noise_qd
    q, qd = 0.01, -0.2
    s = start(p, q + noise_q[0], qd + noise_qd[0])
    out = [s.tau_hat]
    for k in range(1, n):
        push = u[k - 1] - tau[k - 1]  # B u - D tau with D = B
        q, qd = m.a11 * q + m.a12 * qd + m.b1 * push, m.a21 * q + m.a22 * qd + m.b2 * push
        s = step(p, s, q + noise_q[k], qd + noise_qd[k], u[k - 1])
        out.append(s.tau_hat)
    return np.array(out)


def steady_sinusoid(response, omega_ts, k):
    """Steady output to cos(omega k Ts) of a system with complex gain ``response``."""
    return np.real(response * np.exp(1j * omega_ts * k))


N_SAMPLES, N_SETTLED = 900, 600


@pytest.mark.parametrize("order, g_o, g_p", OBSERVERS)
@pytest.mark.parametrize("f_hz", [3.0, 60.0, 700.0, 2500.0, 4900.0], ids=lambda f: f"{f:g}Hz")
def test_error_tf_matches_core_on_exact_nominal_plant(order, g_o, g_p, f_hz):
    p = params(order, g_o, g_p)
    k = np.arange(N_SAMPLES)
    w = 2.0 * math.pi * f_hz * TS
    tau = np.cos(w * k + 0.3)
    u = 0.4 * np.sin(2.0 * math.pi * 37.0 * TS * k) + 0.1  # any input: the error does not depend on it
    error = tau - run_nominal(p, tau, u)
    e_resp = frequency_response(error_tf(p), [f_hz])[0]
    expected = steady_sinusoid(e_resp * np.exp(0.3j), w, k)
    np.testing.assert_allclose(error[N_SETTLED:], expected[N_SETTLED:], rtol=0, atol=1e-9)
    # the amplitude of the simulated error is |E(e^{j w Ts})|
    amplitude = np.max(np.abs(error[N_SETTLED:]))
    assert amplitude <= abs(e_resp) + 1e-9
    if 1.0 / (N_SAMPLES - N_SETTLED) < f_hz * TS <= 0.07:  # a whole period, >= 14 samples per period
        assert amplitude == pytest.approx(abs(e_resp), rel=1e-3)


@pytest.mark.parametrize("order, g_o, g_p", OBSERVERS)
@pytest.mark.parametrize("channel", ["q", "qd"])
@pytest.mark.parametrize("f_hz", [20.0, 1000.0, 5000.0], ids=lambda f: f"{f:g}Hz")
def test_noise_tf_matches_core(order, g_o, g_p, channel, f_hz):
    p = params(order, g_o, g_p)
    k = np.arange(N_SAMPLES)
    w = 2.0 * math.pi * f_hz * TS
    noise = 1e-3 * np.cos(w * k)  # at 5000 Hz: (-1)^k
    zeros = np.zeros(N_SAMPLES)
    clean = run_nominal(p, zeros, zeros)
    noisy = run_nominal(p, zeros, zeros, **{f"noise_{channel}": noise})
    response = frequency_response(noise_tf(p, channel), [f_hz])[0]
    expected = 1e-3 * steady_sinusoid(response, w, k)
    np.testing.assert_allclose((noisy - clean)[N_SETTLED:], expected[N_SETTLED:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("order, g_o, g_p", OBSERVERS)
def test_constant_disturbance_gives_zero_error_and_ramp_error(order, g_o, g_p):
    p = params(order, g_o, g_p)
    e = error_tf(p)
    assert abs(e(1.0)) < 1e-12
    assert estimate_tf(p)(1.0) == pytest.approx(1.0, abs=1e-12)
    # ramp error: lim_{z->1} E(z)/(z - 1) = 1/g for the DOb (docs/design.md section 1.5: Ts*rate/g), 0 for the HPDOb
    quotient, remainder = np.polydiv(e.num, [1.0, -1.0])
    assert np.max(np.abs(remainder)) < 1e-12
    velocity_error = np.polyval(quotient, 1.0) / np.polyval(e.den, 1.0)
    assert velocity_error == pytest.approx(1.0 / g_o if order == 0 else 0.0, abs=1e-9)


@pytest.mark.parametrize("order, g_o, g_p", OBSERVERS)
def test_poles_are_the_error_poles_and_tf_tools_agree(order, g_o, g_p):
    p = params(order, g_o, g_p)
    expected = [1.0 - g_o] + ([] if order == 0 else [1.0 - g_p] + [0.0] * order)
    np.testing.assert_allclose(np.sort_complex(error_tf(p).poles()), np.sort_complex(expected), atol=1e-6)
    assert predictor_tf(p)(1.0) == pytest.approx(1.0)
    f = frequency_grid(TS, 7)
    _, h = error_tf(p).to_dlti().freqresp(w=2.0 * math.pi * f * TS)
    np.testing.assert_allclose(h, frequency_response(error_tf(p), f), rtol=1e-9, atol=1e-12)


def test_dob_error_tf_is_eq9():
    p = params(0, 0.25, 0.25)
    z = np.exp(0.7j)
    assert error_tf(p)(z) == pytest.approx((z - 1.0) / (z - 0.75), rel=1e-12)


@pytest.mark.parametrize("order, g_o, g_p", OBSERVERS[:4])
@pytest.mark.parametrize("channel", ["q", "qd"])
def test_rms_gain_is_the_impulse_response_energy(order, g_o, g_p, channel):
    p = params(order, g_o, g_p)
    n = 400
    impulse = np.zeros(n)
    impulse[1] = 1.0
    zeros = np.zeros(n)
    h = run_nominal(p, zeros, zeros, **{f"noise_{channel}": impulse}) - run_nominal(p, zeros, zeros)
    assert rms_gain(noise_tf(p, channel)) == pytest.approx(math.sqrt(np.sum(h**2)), rel=1e-9)


def test_noise_gains_hpdob_more_sensitive_than_dob():
    dob, hp1, hp2 = (params(o, 0.15, 0.15) for o in (0, 1, 2))
    l1 = dob.observer.l1
    # DOb at Nyquist, noise on q: |(c1 + l1 (1 + a)) / (1 + a)| = 2 l1 / (2 - g) since c1 = g l1
    assert nyquist_gain(noise_tf(dob, "q")) == pytest.approx(2.0 * l1 / (2.0 - 0.15), rel=1e-9)
    # HPDOb at Nyquist (g_p = g_o = g): T_hat/N = H_dob (1 + W(-1)/(-1 - a)), W(-1) = 2 (eq. 18), 4 (eq. 19)
    nyq = {name: nyquist_gain(noise_tf(p, "qd")) for name, p in (("dob", dob), ("hp1", hp1), ("hp2", hp2))}
    assert nyq["dob"] == pytest.approx(202.70, rel=1e-4)
    assert nyq["hp2"] == pytest.approx(nyq["dob"] * 2.15 / 1.85, rel=1e-9)  # HPDOb2 above the DOb at Nyquist
    assert nyq["hp1"] == pytest.approx(nyq["dob"] * 0.15 / 1.85, rel=1e-9)  # HPDOb1 has a notch there ...
    peaks = {name: peak_gain(noise_tf(p, "qd")) for name, p in (("dob", dob), ("hp1", hp1), ("hp2", hp2))}
    assert peaks["dob"][1] == pytest.approx(0.5 / TS)
    assert peaks["hp1"][0] == pytest.approx(395.6, rel=1e-3)  # ... but peaks near 1 kHz at twice the DOb's
    assert peaks["hp2"][0] == pytest.approx(471.4, rel=1e-3)
    rms = {name: rms_gain(noise_tf(p, "qd")) for name, p in (("dob", dob), ("hp1", hp1), ("hp2", hp2))}
    assert rms["dob"] < rms["hp1"] < rms["hp2"]
    assert rms["hp1"] / rms["dob"] == pytest.approx(1.4296, rel=1e-3)


def pd_gain_row(Jn, bn):
    return np.array([Jn * KP, Jn * KD - bn])


def test_pd_matrix_is_a_minus_bk():
    m = zoh_servo(J, B, TS)
    a = np.array([[m.a11, m.a12], [m.a21, m.a22]])
    b = np.array([[m.b1], [m.b2]])
    k = pd_gain_row(2.0 * J, B)[None, :]
    gs = closed_loop_matrix(None, J, B, 2.0 * J, B, TS, 0.0, KP, KD, "gauss-seidel")
    np.testing.assert_allclose(gs[:2, :2], a - b @ k, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(gs[2, :2], -k[0], rtol=1e-12)
    jac = closed_loop_matrix(None, J, B, 2.0 * J, B, TS, 0.0, KP, KD, "jacobi")
    expected = np.block([[a, np.zeros((2, 1)), b], [np.zeros((1, 3)), np.ones((1, 1))], [-k, np.zeros((1, 2))]])
    np.testing.assert_allclose(jac, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("schedule", SCHEDULES)
@pytest.mark.parametrize("order", [0, 1, 2], ids=["DOb", "HPDOb1", "HPDOb2"])
def test_nominal_plant_separates_observer_and_pd_poles(schedule, order):
    """With Jn = J, bn = b the observer estimates zero and its poles 1 - g add to the PD poles.

    Only poles away from 0 are compared: the shift registers make the eigenvalue 0 defective, so
    its computed copies scatter by ~eps^(1/m).
    """
    g = 0.3
    eig = np.linalg.eigvals(closed_loop_matrix(order, J, B, J, B, TS, g, KP, KD, schedule))
    pd = np.linalg.eigvals(closed_loop_matrix(None, J, B, J, B, TS, 0.0, KP, KD, schedule))
    for pole in [p for p in pd if abs(p) > 0.01] + [1.0 - g]:
        assert np.min(np.abs(eig - pole)) < 1e-7
    assert np.max(np.abs(eig)) == pytest.approx(np.max(np.abs(pd)), rel=1e-12)
    assert fast_mode_radius(closed_loop_matrix(order, J, B, J, B, TS, g, KP, KD, schedule)) == pytest.approx(1 - g)


@pytest.mark.parametrize("ratio", [2.0, 4.0, 8.0])
def test_dob_gauss_seidel_boundary_is_near_two_over_ratio(ratio):
    """Inner loop tau_hat(k) ~ (1 - g Jn/J) tau_hat(k-1): boundary g ~ 2 J / Jn."""
    assert critical_gain(0, ratio, **PLANT) == pytest.approx(2.0 / ratio, rel=0.01)


def test_critical_gain_and_ratio_agree_and_sentinels():
    ratio = critical_ratio(0, 0.35, **PLANT)
    assert ratio == pytest.approx(5.7009, rel=1e-4)
    assert critical_gain(0, ratio, **PLANT) == pytest.approx(0.35, rel=1e-6)
    assert math.isinf(critical_gain(0, 1.0, **PLANT))  # nominal inertia: stable for every g
    assert math.isinf(critical_ratio(None, 0.0, **PLANT))  # the PD loop alone
    assert math.isnan(critical_gain(0, 50.0, **PLANT, g_min=0.1))  # already unstable at g_min


def test_paper_configurations_margins():
    """DOb g=0.35 unstable but g=0.15 and HPDOb1 stable at Jn/J = 6 (Gauss-Seidel); PD radius exp(-5 Ts)."""
    radius = {s.name: spectral_radius(s.order, J, B, 6 * J, B, TS, s.g, s.Kp, s.Kd) for s in paper_configurations()}
    assert radius["DOb g=0.35"] > 1.0 > radius["DOb g=0.15"]
    assert radius["HPDOb1 g=0.15"] < 1.0 < radius["HPDOb2 g=0.15"]
    nominal = spectral_radius(None, J, B, J, B, TS, 0.0, KP, KD)
    assert nominal == pytest.approx(math.exp(-0.5 * KD * TS), rel=1e-7)  # ZOH: O(Ts^2) off exp(s Ts)


@pytest.mark.parametrize(
    "call",
    [
        lambda: closed_loop_matrix(0, J, B, J, B, TS, 0.2, KP, KD, "parallel"),
        lambda: closed_loop_matrix(0, J, B, J, B, TS, 2.5, KP, KD),
        lambda: closed_loop_matrix(None, J, B, -1.0, B, TS, 0.0, KP, KD),
        lambda: noise_tf(params(0, 0.2, 0.2), "u"),
        lambda: frequency_response(error_tf(params(0, 0.2, 0.2)), [6000.0]),
        lambda: critical_ratio(0, 0.2, **PLANT, ratio_min=5.0, ratio_max=1.0),
    ],
    ids=["schedule", "gain", "Jn", "channel", "above-nyquist", "ratio-range"],
)
def test_bad_arguments_raise_parameter_error(call):
    with pytest.raises(ParameterError):
        call()


def test_analyze_command_writes_files(tmp_path, capsys, monkeypatch):
    dest = tmp_path / "out"
    with saved_figures(monkeypatch) as figures:
        assert main(["analyze", "--dest", str(dest), "--resolution", "6"]) == 0
    assert_clean(figures, ["stability_map.png", "error_magnitude.png", "noise_gain.png"])
    for name in FILES:
        assert (dest / name).stat().st_size > 0, name
    numbers = json.loads((dest / "analysis.json").read_text())
    for key in ("parameters", "error_gain", "noise_gain_nyquist", "noise_peak_gain", "noise_rms_gain",
                "spectral_radius", "fast_mode_radius", "critical_ratio", "inertia_ratio_window",
                "stability_boundary"):
        assert key in numbers, key
    assert numbers["parameters"]["J"] == J
    assert set(numbers["spectral_radius"]) == set(SCHEDULES)
    assert len(numbers["critical_ratio"]["gauss-seidel"]) == 7
    assert numbers["critical_ratio"]["gauss-seidel"]["DOb g=0.35"] == pytest.approx(5.7009, rel=1e-4)
    header = (dest / "stability_boundary.csv").read_text().splitlines()[0]
    assert header == "schedule,observer,Jn_over_J,g_critical,status"
    out, err = capsys.readouterr()
    assert "analysis.json" in out
    assert [line.split(":")[1].split()[0] for line in err.splitlines()] == ["stability", "stability", "margins",
                                                                            "figures"]  # a line per stage


def test_analyze_command_reports_bad_parameters(tmp_path, capsys):
    assert main(["analyze", "--dest", str(tmp_path), "--J", "-1"]) == 1
    assert "J = -1.0" in capsys.readouterr().err
