"""tune's co-simulated check: through the sweep machinery, each run's fate equals the eigenvalues' verdict."""

from __future__ import annotations

import numpy as np

from conftest import MODELS
from hpdob_fmu.analysis import tuning
from hpdob_fmu.cli import main
from hpdob_fmu.core.ssv import ParameterValue, write_ssv
from hpdob_fmu.sweep.gain_check import agrees, run_check


def test_check_agrees_with_the_eigenvalues_on_a_stable_and_an_unstable_end(fmu_dir, tmp_path):
    s = tuning.TuneSetup(0.125, 0.045, 1e-4, 100.0, 10.0, 0.5, 4.0)
    tuned = tuning.largest_gain(2, s)
    # the DOb at g = 0.7: stable at Jn/J = 0.5, beyond its boundary (about 2 J/Jn = 0.5) at Jn/J = 4
    rows = run_check({"HPDOb2": tuned, "ConventionalDOb": 0.7}, Jn=s.Jn, bn=s.bn, b=s.bn, Kp=s.Kp, Kd=s.Kd,
                     ratios=(s.ratio_min, s.ratio_max), dest=tmp_path, stop_time=0.15, fmu_dir=fmu_dir,
                     log=lambda text: None)
    assert len(rows) == 4
    assert agrees(rows).all(), rows
    fates = {(r.observer, r.ratio): r.simulated_stable for r in rows}
    assert fates[("HPDOb2", 0.5)] and fates[("HPDOb2", 4.0)]
    assert fates[("ConventionalDOb", 0.5)] and not fates[("ConventionalDOb", 4.0)]
    assert np.isfinite([r.rms_estimation_error for r in rows if r.simulated_stable]).all()


def test_simulate_takes_the_tuned_ssv_like_the_same_start_values(fmu_dir, tmp_path):
    ssv = write_ssv(tmp_path / "tuned.ssv", {"Jn": ParameterValue(0.2, "kg.m2"), "HPDOb2.g_o": ParameterValue(0.3),
                                             "ConventionalDOb.g": ParameterValue(0.5)})
    common = ["simulate", str(MODELS / "hpdob2_g0.15.ssd"), "--fmu-dir", str(fmu_dir), "--stop-time", "0.05"]
    assert main(common + ["--parameters", str(ssv), "--output-file", str(tmp_path / "a.csv")]) == 0
    assert main(common + ["--start-values", "observer.Jn", "0.2", "controller.Jn", "0.2", "observer.g_o", "0.3",
                          "--output-file", str(tmp_path / "b.csv")]) == 0
    assert main(common + ["--output-file", str(tmp_path / "c.csv")]) == 0
    a, b, c = ((tmp_path / f"{x}.csv").read_text() for x in "abc")
    assert a == b and a != c
