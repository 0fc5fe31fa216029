"""The metric columns of one sweep cell (hpdob_fmu.sweep.metrics) against oracles written here.

Signals are built so that every metric is known in closed form: a constant-acceleration trajectory
with the disturbance that produces it (eq. 1), so that the nominal disturbance of eq. (2) is known
at every instant; the eigenvalue prediction is checked by the separation principle (with a perfect
nominal model the loop's poles are the PD poles and the observer's error poles ``1 - g``) and by
the ZOH PD loop built with ``scipy.linalg.expm``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from hpdob_fmu.core.errors import ParameterError
from hpdob_fmu.sweep.metrics import ESTIMATE_BOUND, METRIC_COLUMNS, TRACKING_BOUND, cell_metrics

J, B, TS, KP, KD = 0.125, 0.045, 1e-4, 100.0, 10.0


def make_cell(**changes):
    cell = {"plant.J": J, "plant.b": B, "observer.Jn": J, "observer.bn": B, "observer.g": 0.2,
            "observer.g_p": 0.2, "observer.g_o": 0.2, "controller.Jn": J, "controller.bn": B,
            "controller.Ts": TS, "controller.Kp": KP, "controller.Kd": KD, "controller.use_dob": True,
            "schedule": "gauss-seidel", "stop_time": 0.01, "status": "ok", "reason": "", "t_end": 0.01}
    cell.update({k.replace("__", "."): v for k, v in changes.items()})
    return cell


def constant_acceleration(n: int, a: float = 2.0, u: float = 1.5, tau_hat=None, wobble: float = 0.01):
    """Master-style rows (row k at t_k, outputs of the step that ended there) of ``q = a t^2 / 2``.

    The torque ``u`` is held throughout; the true disturbance is ``tau_d(t) = u - J a - b a t``, so
    that ``J q'' + b q' = u - tau_d``.  The reference read in row ``k + 1`` is ``q(t_k) + wobble (-1)^k``.
    """
    t = np.arange(n + 1) * TS
    rows = np.zeros(n + 1, dtype=[(c, float) for c in (
        "time", "plant.q", "plant.qd", "plant.u_applied", "plant.tau_d", "plant.q_true", "plant.qd_true",
        "controller.q_ref", "observer.tau_hat")])
    rows["time"] = t
    rows["plant.q"] = rows["plant.q_true"] = a * t**2 / 2
    rows["plant.qd"] = rows["plant.qd_true"] = a * t
    rows["plant.u_applied"] = u
    rows["plant.u_applied"][0] = 0.0
    rows["plant.tau_d"] = u - J * a - B * a * t
    rows["controller.q_ref"][1:] = a * t[:-1] ** 2 / 2 + wobble * (-1.0) ** np.arange(n)
    rows["observer.tau_hat"][1:] = 0.0 if tau_hat is None else tau_hat
    return rows


def test_errors_of_a_known_trajectory():
    n, a, u = 400, 2.0, 1.5
    m = cell_metrics(constant_acceleration(n, a, u), make_cell(), "ConventionalDOb")
    t = np.arange(n) * TS
    sampled = u - J * a - B * a * t  # tau_dn = tau_d with a perfect nominal model; tau_hat = 0
    mean = u - J * a - B * a * (t + TS / 2)  # its mean over [t_k, t_k + Ts] (linear in t)
    assert m["rms_tracking_error"] == pytest.approx(0.01, rel=1e-9)
    assert m["max_tracking_error"] == pytest.approx(0.01, rel=1e-9)
    assert m["rms_estimation_error_sampled"] == pytest.approx(math.sqrt(np.mean(sampled**2)), rel=1e-9)
    assert m["rms_estimation_error_mean"] == pytest.approx(math.sqrt(np.mean(mean**2)), rel=1e-7)
    assert math.isnan(m["t_divergence"])
    assert list(m) == list(METRIC_COLUMNS)


def test_nominal_mismatch_enters_the_reference():
    """With ``Jn = 3 J`` the reference is eq. (2): ``(Jn/J)(tau_d + b qd - u) + u - bn qd``."""
    n, a, u = 100, 2.0, 1.5
    rows = constant_acceleration(n, a, u)
    m = cell_metrics(rows, make_cell(observer__Jn=3 * J, controller__Jn=3 * J), "ConventionalDOb")
    t = np.arange(n) * TS
    tau_d, qd = u - J * a - B * a * t, a * t
    expected = 3 * (tau_d + B * qd - u) + u - B * qd  # = u - 3 J a - b a t
    assert m["rms_estimation_error_sampled"] == pytest.approx(math.sqrt(np.mean(expected**2)), rel=1e-9)


def test_divergence_time_is_the_first_sample_past_a_bound():
    n = 50
    tau_hat = np.zeros(n)
    tau_hat[17:] = 2 * ESTIMATE_BOUND
    m = cell_metrics(constant_acceleration(n, tau_hat=tau_hat), make_cell(), "ConventionalDOb")
    assert m["t_divergence"] == pytest.approx(17 * TS)
    rows = constant_acceleration(n, wobble=0.0)
    rows["controller.q_ref"][31:] += 2 * TRACKING_BOUND  # row k + 1 is the reference of sample k
    m = cell_metrics(rows, make_cell(), "ConventionalDOb")
    assert m["t_divergence"] == pytest.approx(30 * TS)
    rows["controller.q_ref"][11] = np.nan  # not finite counts as diverged
    assert cell_metrics(rows, make_cell(), "ConventionalDOb")["t_divergence"] == pytest.approx(10 * TS)


def test_a_run_stopped_early_is_measured_over_its_rows():
    full = constant_acceleration(200)
    short = full[:61]
    refused = make_cell(status="refused", t_end=60 * TS, reason="ServoPlant refused the step")
    m = cell_metrics(short, refused, "ConventionalDOb")
    t = np.arange(60) * TS
    sampled = 1.5 - J * 2.0 - B * 2.0 * t
    assert m["rms_estimation_error_sampled"] == pytest.approx(math.sqrt(np.mean(sampled**2)), rel=1e-9)
    assert m["t_divergence"] == pytest.approx(60 * TS)  # no bound crossed: the refused step's time
    none = cell_metrics(None, dict(refused, t_end=0.0), "ConventionalDOb")
    assert all(math.isnan(none[c]) for c in METRIC_COLUMNS[:4])
    assert none["t_divergence"] == 0.0
    assert none["eig_stable"] is True  # the prediction does not need a result


def test_no_observer_has_no_estimation_error():
    rows = constant_acceleration(20)
    m = cell_metrics(rows, make_cell(controller__use_dob=False), None)
    assert math.isnan(m["rms_estimation_error_sampled"]) and math.isnan(m["rms_estimation_error_mean"])
    assert m["rms_tracking_error"] == pytest.approx(0.01)


@pytest.mark.parametrize("fmu, g_o, g_p", [("ConventionalDOb", 0.3, None), ("HPDOb1", 0.3, 0.05),
                                            ("HPDOb2", 0.1, 0.4), ("HPDOb2", 0.35, 0.35)])
def test_eigen_prediction_with_a_perfect_nominal_model(fmu, g_o, g_p):
    """Separation: with ``Jn = J``, ``bn = b`` the observer's error poles are ``1 - g_o`` and ``1 - g_p``
    (eq. 9, 20), and the fastest of them is the fast-mode radius (the PD poles sit near ``z = 1``)."""
    cell = make_cell(observer__g=g_o, observer__g_o=g_o, observer__g_p=g_p if g_p is not None else g_o)
    m = cell_metrics(None, cell, fmu)
    poles = [1 - g_o] + ([] if g_p is None else [1 - g_p])
    assert m["eig_fast_radius"] == pytest.approx(max(abs(p) for p in poles), rel=1e-7)
    assert m["eig_stable"] is True


def test_eigen_prediction_of_the_pd_loop_uses_the_controller_nominal_values():
    Jn, bn = 0.4, 0.01
    cell = make_cell(controller__Jn=Jn, controller__bn=bn, controller__use_dob=False)
    m = cell_metrics(None, cell, None)
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, -B / J, 1.0 / J], [0.0, 0.0, 0.0]])
    e = expm(a_c * TS)
    a_d, b_d = e[:2, :2], e[:2, 2]
    k = np.array([Jn * KP, Jn * KD - bn])  # u = Jn (Kp (0 - q) + Kd (0 - qd)) + bn qd
    radius = max(abs(np.linalg.eigvals(a_d - np.outer(b_d, k))))
    assert m["eig_spectral_radius"] == pytest.approx(radius, rel=1e-9)


def test_eigen_prediction_crosses_the_documented_boundaries():
    """HPDOb2 at 0.15 becomes unstable at Jn/J = 5.0, the DOb at 0.35 at 5.70 (docs/paper.md)."""
    for fmu, g, boundary in (("HPDOb2", 0.15, 5.0), ("ConventionalDOb", 0.35, 5.70)):
        for ratio, stable in ((0.98 * boundary, True), (1.02 * boundary, False)):
            cell = make_cell(observer__g=g, observer__g_o=g, observer__g_p=g, observer__Jn=ratio * J,
                             controller__Jn=ratio * J)
            assert cell_metrics(None, cell, fmu)["eig_stable"] is stable, (fmu, ratio)
    jacobi = make_cell(observer__Jn=4.5 * J, controller__Jn=4.5 * J, schedule="jacobi")
    assert cell_metrics(None, jacobi, "HPDOb2")["eig_stable"] is False  # design.md section 4


def test_missing_parameter_or_observer_is_named():
    cell = make_cell()
    del cell["plant.J"]
    with pytest.raises(ParameterError, match="plant.J"):
        cell_metrics(None, cell, "ConventionalDOb")
    with pytest.raises(ParameterError, match="HPDOb3"):
        cell_metrics(None, make_cell(), "HPDOb3")
