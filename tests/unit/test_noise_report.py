"""``hpdob-fmu estimate --report``: the noise the analysis predicts equals the spread of the estimates
on a simulated noisy log, the steady windows and the step are found, and the lag at a step on a
noise-free log is the one of the DOb's error recursion tau_hat(k) = (1 - g) tau_hat(k-1) + g tau(k-1)."""

import json

import numpy as np
import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.discretization import zoh_servo
from test_estimate import _read, _write

J, B, TS, N = 0.125, 0.045, 1e-3, 4000
STEP_AT, BEFORE, AFTER = 2.0, 0.2, 0.5  # load torque [N.m] before and after the step
WINDOWS = [(0.3, 1.9), (2.3, 3.9)]


def _servo(qd_noise=0.0, q_noise=0.0, seed=0):
    """Exact nominal servo under a constant torque and a load step, with white sensor noise."""
    rng = np.random.default_rng(seed)
    m = zoh_servo(J, B, TS)
    t = np.arange(N) * TS
    tau = np.where(np.arange(N) >= round(STEP_AT / TS), AFTER, BEFORE)
    u = np.full(N, 0.3)
    q, qd = np.zeros(N), np.zeros(N)
    for k in range(N - 1):
        q[k + 1] = m.a11 * q[k] + m.a12 * qd[k] + m.b1 * (u[k] - tau[k])
        qd[k + 1] = m.a21 * q[k] + m.a22 * qd[k] + m.b2 * (u[k] - tau[k])
    return {"time": t, "q": q + q_noise * rng.standard_normal(N), "qd": qd + qd_noise * rng.standard_normal(N),
            "u": u}


def _run(tmp_path, log, *arguments):
    path = _write(tmp_path / "log.csv", log)
    out = tmp_path / "out.csv"
    report = tmp_path / "report"
    assert main(["estimate", str(path), *arguments, "--output-file", str(out), "--report", str(report)]) == 0
    header, values = _read(out)
    return [n.strip('"') for n in header.split(",")], values, json.loads((report / "report.json").read_text()), report


def _spread(values, time, windows):
    """Pooled standard deviation about each window's own mean (the test's own arithmetic)."""
    parts = [values[(time >= a - 1e-9) & (time <= b + 1e-9)] for a, b in windows]
    return np.sqrt(sum(((p - p.mean()) ** 2).sum() for p in parts) / sum(p.size for p in parts))


@pytest.mark.parametrize("qd_from_q", [False, True], ids=["measured_qd", "qd_from_q"])
def test_predicted_noise_is_the_spread_of_the_estimates(tmp_path, qd_from_q):
    if qd_from_q:
        log, extra, sensor, true_noise = _servo(q_noise=2e-7, seed=3), ["--qd-from-q"], "q", 2e-7
        log = {k: v for k, v in log.items() if k != "qd"}
    else:
        log, extra, sensor, true_noise = _servo(qd_noise=3e-4, seed=2), [], "qd", 3e-4
    steady = [f"{a}:{b}" for a, b in WINDOWS]
    names, values, report, _ = _run(tmp_path, log, "--observer", "dob,hpdob1,hpdob2", *extra, "--steady", *steady)
    assert report["sensor"] == sensor
    assert report["sensor_noise_std"] == pytest.approx(true_noise, rel=0.08)
    assert [o["label"] for o in report["observers"]] == ["dob", "hpdob1", "hpdob2"]
    for j, observer in enumerate(report["observers"], 1):
        measured = _spread(values[:, j], values[:, 0], WINDOWS)
        assert observer["std"] == pytest.approx(measured, rel=1e-9)
        # 3200 samples of coloured noise: the sample spread is within a few % of the true one
        assert observer["predicted_std"] == pytest.approx(measured, rel=0.12), names[j]
        for window, (a, b) in zip(observer["windows"], WINDOWS):
            assert window["mean"] == pytest.approx(BEFORE if b < STEP_AT else AFTER, abs=3 * measured / np.sqrt(50))
    stds = [o["predicted_std"] for o in report["observers"]]
    assert stds == sorted(stds)  # noise grows with the model order (paper section IV)


def test_steady_windows_and_the_step_are_found(tmp_path):
    names, values, report, folder = _run(tmp_path, _servo(qd_noise=3e-4, seed=4), "--observer", "dob,hpdob2")
    assert report["windows_found"]
    windows = report["observers"][0]["windows"]
    covered = sum(w["stop"] - w["start"] for w in windows)
    assert covered > 0.8 * N * TS
    assert not any(w["start"] <= STEP_AT + 0.01 and w["stop"] >= STEP_AT for w in windows)  # no window over the step
    [step] = report["steps"]
    assert STEP_AT <= step["time"] <= STEP_AT + 3 * TS
    assert step["change"] == pytest.approx([AFTER - BEFORE] * 2, abs=0.01)
    dob_lag, hpdob2_lag = step["lag90"]
    assert hpdob2_lag < dob_lag  # the HPDOb tracks the step faster
    for figure in ("estimates.png", "zoom.png"):
        assert (folder / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (folder / "report.md").read_text()
    assert "| dob |" in table and "| hpdob2 |" in table and "lag 90 %" in table


@pytest.mark.parametrize("g", [0.15, 0.4])
def test_lag_of_the_dob_at_a_noise_free_step(tmp_path, g):
    _, _, report, _ = _run(tmp_path, _servo(), "--observer", "dob", "--g", str(g), "--steady",
                           *[f"{a}:{b}" for a, b in WINDOWS])
    fraction = 1 - (1 - g) ** np.arange(200)  # of the change, m samples after the step
    onset = np.flatnonzero(fraction > 0.05)[0]
    [step] = report["steps"]
    assert step["time"] == pytest.approx(STEP_AT + onset * TS, abs=1e-9)
    assert step["lag50"][0] == pytest.approx((np.flatnonzero(fraction >= 0.5)[0] - onset) * TS, abs=1e-12)
    assert step["lag90"][0] == pytest.approx((np.flatnonzero(fraction >= 0.9)[0] - onset) * TS, abs=1e-12)
    means = [w["mean"] for w in report["observers"][0]["windows"]]
    assert means == pytest.approx([BEFORE, AFTER], abs=1e-9)


@pytest.mark.parametrize("steady, message", [
    (["5:6"], "steady window '5:6' must be START:STOP with at least 2 samples of the log, which spans 0 s to 3.999 s"),
    (["a:b"], "steady window 'a:b' must be START:STOP in seconds"),
])
def test_bad_steady_window_is_refused(tmp_path, capsys, steady, message):
    path = _write(tmp_path / "log.csv", _servo())
    code = main(["estimate", str(path), "--observer", "dob", "--output-file", str(tmp_path / "out.csv"),
                 "--report", str(tmp_path / "report"), "--steady", *steady])
    assert code == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / "report").exists()
    assert (tmp_path / "out.csv").exists() == (steady == ["5:6"])  # the span is known after the pass only


# Accuracy on the four kinds of disturbance: the noise injected on qd is known, so the sensor's
# measured noise, and each estimate's noise against H2 gain x injected noise, must be within 10 %;
# a step must be found within one sample of where the analysis's step response says the estimate
# starts to move, with the analysis's lags; windows and steps must be absent where there are none.
QD_NOISE = 3e-4  # rad/s
KINDS = {
    "constant": lambda t: np.full(t.size, BEFORE),
    "step": lambda t: np.where(t >= STEP_AT, AFTER, BEFORE),
    "periodic": lambda t: BEFORE + 0.3 * np.sin(2 * np.pi * 0.5 * t),
    "ramp": lambda t: BEFORE + 0.25 * t,
    "periodic-and-step": lambda t: BEFORE + 0.3 * np.sin(2 * np.pi * 0.5 * t) + np.where(t >= STEP_AT, 0.3, 0.0),
}


def _analysed(kind, qd_noise, seed=11):
    """The report's numbers for DOb g = 0.15 and HPDOb2 over the exact servo under the disturbance ``kind``."""
    from hpdob_fmu.core.observers import make_observer_params
    from hpdob_fmu.estimation.noise_report import analyse
    from hpdob_fmu.estimation.offline import estimate

    rng = np.random.default_rng(seed)
    m = zoh_servo(J, B, TS)
    t = np.arange(N) * TS
    tau, u = KINDS[kind](t), np.full(N, 0.3)
    q, qd = np.zeros(N), np.zeros(N)
    for k in range(N - 1):
        q[k + 1] = m.a11 * q[k] + m.a12 * qd[k] + m.b1 * (u[k] - tau[k])
        qd[k + 1] = m.a21 * q[k] + m.a22 * qd[k] + m.b2 * (u[k] - tau[k])
    qd = qd + qd_noise * rng.standard_normal(N)
    params = [make_observer_params(J, B, TS, 0.15, 0.15, order=order) for order in (0, 2)]
    u_prev = np.concatenate([[0.0], u[:-1]])
    estimates = [estimate(p, q, qd, u_prev)[0].tau_hat for p in params]
    return analyse([t, q, qd, *estimates], params), params


def _analysis_onset_and_lags(p):
    """Samples from the disturbance step to the estimate's first move past 5 %, then to 50 % and 90 %."""
    from scipy.signal import dstep

    from hpdob_fmu.analysis.transfer import estimate_tf

    tf = estimate_tf(p)
    y = np.ravel(dstep((tf.num, tf.den, TS), n=400)[1][0])
    start = int(np.flatnonzero(y > 0.05)[0])
    return start, int(np.flatnonzero(y[start:] >= 0.5)[0]), int(np.flatnonzero(y[start:] >= 0.9)[0])


@pytest.mark.parametrize("kind", list(KINDS)[:4])
def test_noise_measured_on_every_kind_of_disturbance(kind):
    numbers, params = _analysed(kind, QD_NOISE)
    assert numbers["sensor_noise_std"] == pytest.approx(QD_NOISE, rel=0.10)
    for o, p in zip(numbers["observers"], params):
        from hpdob_fmu.analysis.transfer import noise_tf, rms_gain

        assert o["noise_applicable"]
        assert o["noise_std"] == pytest.approx(rms_gain(noise_tf(p, "qd")) * QD_NOISE, rel=0.10), p.order
    if kind in ("constant", "step"):
        assert sum(w.stop - w.start for w in numbers["windows"]) > 0.8 * N
        assert kind == "constant" or not any(w.start <= round(STEP_AT / TS) < w.stop for w in numbers["windows"])
    else:
        assert numbers["windows"] == []  # the report says "no steady window"
    if kind != "step":
        assert numbers["steps"] == []


@pytest.mark.parametrize("kind, qd_noise", [("step", QD_NOISE), ("periodic-and-step", QD_NOISE),
                                            ("periodic-and-step", 0.0)],
                         ids=["step", "periodic-and-step", "periodic-and-step-noise-free"])
def test_step_found_within_a_sample_with_the_analysis_lags(kind, qd_noise):
    numbers, params = _analysed(kind, qd_noise)
    [step] = numbers["steps"]
    dob_start, dob_lag50, dob_lag90 = _analysis_onset_and_lags(params[0])
    assert abs(step.onset - (round(STEP_AT / TS) + dob_start)) <= 1  # the DOb moves first
    assert abs(step.lag50[0] / TS - dob_lag50) <= 1 and abs(step.lag90[0] / TS - dob_lag90) <= 1
    assert numbers["observers"][0]["lag50_analysis"] == pytest.approx(dob_lag50 * TS)
    change = AFTER - BEFORE
    assert step.change == pytest.approx([change, change], rel=0.05)
    assert step.lag90[1] < step.lag90[0]  # the HPDOb2 follows faster
    if qd_noise == 0.0:  # the differences follow the sinusoid: no noise figure, no steady window
        assert [o["noise_applicable"] for o in numbers["observers"]] == [False, False]
        assert numbers["windows"] == []
