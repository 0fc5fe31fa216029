"""tune: its gain equals the largest admissible gain of a dense brute-force sweep, within the sweep's step."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hpdob_fmu.analysis import tuning
from hpdob_fmu.analysis.closed_loop import closed_loop_matrix, fast_mode_radius
from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import read_ssv

CASES = {
    "paper-wide-range": dict(ratio_min=0.5, ratio_max=2.0),
    "heavy-nominal": dict(ratio_min=1.0, ratio_max=4.0),
    "noise-budget": dict(ratio_min=0.5, ratio_max=2.0, qd_noise=1e-3, noise_budget=0.8),
    "jacobi": dict(ratio_min=0.5, ratio_max=1.5, schedules=("gauss-seidel", "jacobi")),
}


def brute_force(order, s, gains):
    """Largest gain of the grid meeting the same constraints, each checked from the loop matrix itself."""
    best = math.nan
    for g in gains:
        ok = True
        for schedule in s.schedules:
            for ratio in s.ratios():
                m = closed_loop_matrix(order, s.Jn / ratio, s.bn, s.Jn, s.bn, s.Ts, g, s.Kp, s.Kd, schedule)
                radius = float(np.max(np.abs(np.linalg.eigvals(m))))
                ok &= radius < 1.0 and fast_mode_radius(m, tuning.slow_distance(s)) <= 1.0 - s.margin
        if s.noise_budget is not None:
            ok &= tuning.predicted_noise(order, g, s) <= s.noise_budget
        if ok:
            best = g
    return best


@pytest.mark.parametrize("order", [0, 1, 2], ids=["DOb", "HPDOb1", "HPDOb2"])
@pytest.mark.parametrize("case", [c if c in ("paper-wide-range", "noise-budget") else pytest.param(c, marks=pytest.mark.slow)
                                  for c in CASES], ids=list(CASES))
def test_tune_equals_brute_force_within_the_grid_step(case, order):
    s = tuning.TuneSetup(0.125, 0.045, 1e-4, 100.0, 10.0, **dict(dict(n_ratios=5), **CASES[case]))
    gains = np.linspace(0.01, 1.99, 100)  # step 0.02
    expected = brute_force(order, s, gains)
    chosen = tuning.largest_gain(order, s)
    assert not math.isnan(expected)
    assert expected <= chosen < expected + 0.02 + 1e-12
    assert tuning.check_gain(order, chosen, s).admissible


def test_cli_reads_the_noise_report_and_writes_the_chosen_gains(tmp_path, capsys):
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"sensor": "qd", "sensor_noise_std": 1e-3}))
    dest = tmp_path / "tune"
    assert main(["tune", "--no-check", "--ratio", "0.5", "2", "--noise-report", str(report), "--noise-budget", "0.8",
                 "--dest", str(dest)]) == 0
    values = read_ssv(dest / "tuned.ssv")
    s = tuning.TuneSetup(0.125, 0.045, 1e-4, 100.0, 10.0, 0.5, 2.0, qd_noise=1e-3, noise_budget=0.8)
    assert values["HPDOb2.g_p"].value == values["HPDOb2.g_o"].value
    for order, key in ((0, "ConventionalDOb.g"), (2, "HPDOb2.g_o")):  # admissible, and 1e-4 more is not
        g = values[key].value
        assert tuning.admissible(order, [g, g * (1 + 1e-4)], s).tolist() == [True, False], key
    assert (dest / "report.md").is_file() and (dest / "tune.png").is_file()
    with pytest.raises(SystemExit) as exit_:
        main(["tune", "--no-check", "--ratio", "2", "0.5"])
    assert exit_.value.code == 2
    assert "--ratio" in capsys.readouterr().err
