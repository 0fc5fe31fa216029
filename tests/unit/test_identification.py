"""identify: exact on noise-free logs, 95 % intervals that cover the truth, clear refusals and warnings.

The logs come from the ServoPlant's core (:mod:`servo_logs`); the oracle is the truth the logs were
made with, never the fit.
"""

from __future__ import annotations

import numpy as np
import pytest

from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import read_ssv
from hpdob_fmu.estimation.identification import IdentificationError, identify

from servo_logs import TRUTH, servo_log, write_csv

NAMES = ("J", "b", "coulomb", "offset")


@pytest.mark.parametrize("gravity", [0.0, 0.3], ids=["no-gravity", "gravity"])
def test_noise_free_log_gives_the_truth_within_1e_6(gravity):
    truth = dict(TRUTH, gravity=gravity)
    result = identify([servo_log(truth)], gravity=bool(gravity))
    names = NAMES + (("gravity",) if gravity else ())
    for name in names:
        np.testing.assert_allclose(result.value(name), truth[name], rtol=1e-6, err_msg=name)
    assert result.warnings == ()


def test_several_logs_fit_together_exactly():
    logs = [servo_log(n=1500, name="a"), servo_log(n=1500, u=-0.8 * servo_log(n=1500).u, name="b")]
    result = identify(logs)
    for name in NAMES:
        np.testing.assert_allclose(result.value(name), TRUTH[name], rtol=1e-6, err_msg=name)
    assert result.rows_total == 2 * 1499


def coverage(seeds, noise=1e-3, counts=4096):
    """Fraction of seeds whose 95 % interval holds the truth, per parameter."""
    hits = np.zeros(len(NAMES))
    for seed in seeds:
        result = identify([servo_log(noise=noise, counts=counts, seed=seed)])
        hits += [e.low <= TRUTH[e.name] <= e.high for e in result.estimates[: len(NAMES)]]
    return hits / len(seeds)


def test_noisy_logs_intervals_hold_the_truth_ci_sample():
    # 12 seeds: each parameter covered in at least 9 (P(<= 8 of 12 | 95 %) < 0.2 %)
    assert np.all(coverage(range(1, 13)) >= 9 / 12)


@pytest.mark.slow
def test_noisy_logs_intervals_cover_95_percent():
    # 400 seeds: the binomial 99.9 % band of a 95 % coverage is [0.92, 0.975]
    cover = coverage(range(1, 401))
    assert np.all((cover >= 0.92) & (cover <= 0.98)), cover


def test_constant_velocity_is_refused_naming_the_parameters():
    log = servo_log(n=3000)
    log = log._replace(qd=np.full(3000, 0.5), u=np.full(3000, 0.0225))  # a steady run at constant torque
    with pytest.raises(IdentificationError, match=r"cannot separate .*J.*condition number"):
        identify([log])


def test_one_direction_is_refused_naming_coulomb_and_offset():
    n = 3000
    u = 0.2 + 0.1 * np.sin(np.arange(n) * 1e-3 * 2 * np.pi * 3.0) + 0.05 * np.sin(np.arange(n) * 1e-3 * 40.0)
    log = servo_log(n=n, u=u + 0.5)  # accelerates one way only: the velocity never reverses
    assert np.all(log.qd[10:] > 0)
    with pytest.raises(IdentificationError, match=r"cannot separate coulomb, offset .* keeps one sign"):
        identify([log])


def test_too_short_log_is_refused():
    with pytest.raises(IdentificationError, match=r"usable steps .* at least 80 are needed"):
        identify([servo_log(n=50)])


def test_cli_writes_table_and_ssv_and_refuses_nan_rows(tmp_path, capsys):
    log = servo_log()
    write_csv(log, tmp_path / "log.csv")
    assert main(["identify", str(tmp_path / "log.csv"), "--output-file", str(tmp_path / "servo.ssv")]) == 0
    values = read_ssv(tmp_path / "servo.ssv")
    np.testing.assert_allclose(values["ServoPlant.J"].value, TRUTH["J"], rtol=1e-6)
    np.testing.assert_allclose(values["bn"].value, TRUTH["b"], rtol=1e-6)
    np.testing.assert_allclose(values["ServoPlant.step_load"].value, TRUTH["offset"], rtol=1e-6)
    assert (tmp_path / "servo.png").is_file()
    assert "| J | 0.125 |" in capsys.readouterr().out
    lines = (tmp_path / "log.csv").read_text().splitlines()
    lines[100] = "0.099,nan,0.1,0.2"
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    assert main(["identify", str(tmp_path / "bad.csv"), "--output-file", str(tmp_path / "bad.ssv")]) == 1
    err = capsys.readouterr().err
    assert "not finite" in err and "bad.csv" in err
    assert not (tmp_path / "bad.ssv").exists()
